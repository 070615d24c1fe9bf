"""Inference: from a detection list to posteriors of the population hyperparameters.

Catalogues in and out (``catalogue``), the data prepared for the likelihood (``data``: the
compressed survey, the detections aligned with their hosts), the likelihood whose selection term
is the forecast's expected yield (``likelihood``; each detection's mass integrand in
``measurement``, its period terms in ``periods``), the NumPyro model and its priors
(``numpyro_model``), the NUTS driver compiled once per data shape
(``sampler``), the fit of a catalogue to InferenceData (``fit``), mock Gaia catalogues (``mock``),
prior- and posterior-predictive checks (``predictive``) and simulation-based calibration (``sbc``).
Inference imports every stage below it (physics, population, config, yields); only ``plots`` and
``cli`` stand above it.
"""

from .catalogue import (
    detection_columns,
    read_detections,
    read_survey,
    read_truth,
    survey_columns,
    write_mock,
)
from .data import (
    Detections,
    FixedPopulation,
    PopulationData,
    fixed_population,
    prepare_data,
    survey_arrays,
)
from .fit import FitResult, fit_catalogue, health_warnings, print_summary, summarize
from .likelihood import log_likelihood
from .mock import draw_mock, padded_survey, replicate
from .numpyro_model import population_model, resolve_priors
from .predictive import (
    PAPER_TOTAL,
    catalogue_statistics,
    paper_prior_predictive,
    posterior_predictive,
    sample_prior,
)
from .sampler import NutsResult, NutsSampler
from .sbc import run_replicate, run_sbc, sbc_batch, summarize_sbc

__all__ = [
    "PAPER_TOTAL", "Detections", "FitResult", "FixedPopulation", "NutsResult", "NutsSampler",
    "PopulationData", "catalogue_statistics", "detection_columns",
    "draw_mock",
    "fit_catalogue", "fixed_population", "health_warnings", "log_likelihood",
    "paper_prior_predictive", "padded_survey", "population_model", "posterior_predictive",
    "prepare_data", "print_summary", "read_detections", "read_survey", "read_truth", "replicate",
    "resolve_priors", "run_replicate", "run_sbc", "sample_prior", "sbc_batch", "summarize",
    "summarize_sbc", "survey_arrays", "survey_columns", "write_mock",
]
