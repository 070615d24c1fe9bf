"""Population: what Gaia's targets and their planets are, before anyone looks.

The synthetic FGK binary population within the survey volume (``binaries``: primary masses, mass
ratios, periods, distances and photometry), the planet mass function (``massfunction``: turnover,
power law, soft or hard upper edge) and the mutual-inclination distribution with the measured
orbit-normal densities (``inclination``) and the period-ratio law above each binary's stability
limit (``periods``, imported as ``gaiacbp.population.periods``). Densities are plain functions of
their parameters; draws take explicit PRNG keys. Population imports ``physics`` and nothing later.
"""

from .binaries import (
    BinaryPopulation,
    draw_binaries,
    draw_distances,
    draw_eccentricity,
    draw_mass_ratio,
    draw_primary_mass,
    period_fraction,
)
from .inclination import (
    LOG_4PI,
    kappa_from_sigma_deg,
    log_fisher_phi,
    log_measured_normal_density,
    log_measured_phi_density,
    log_population_normal_density,
    mutual_inclination_candidates,
    normal_angles,
    orbit_normal,
    sample_fisher_about,
    sample_isotropic,
)
from .massfunction import (
    MassFunction,
    at_hyperparameters,
    cdf,
    local_slope,
    log_norm,
    log_pdf,
    log_pdf_lnm,
    log_pdf_u,
    quantile,
    survival,
)

__all__ = [
    "LOG_4PI", "BinaryPopulation", "MassFunction", "at_hyperparameters", "cdf", "draw_binaries",
    "draw_distances",
    "draw_eccentricity", "draw_mass_ratio", "draw_primary_mass", "kappa_from_sigma_deg",
    "local_slope",
    "log_fisher_phi", "log_measured_normal_density", "log_measured_phi_density", "log_norm",
    "log_pdf", "log_pdf_lnm", "log_pdf_u", "log_population_normal_density",
    "mutual_inclination_candidates",
    "normal_angles", "orbit_normal", "period_fraction", "quantile", "sample_fisher_about",
    "sample_isotropic", "survival",
]
