r"""Posterior samples of a detection's orbits from its epoch astrometry: NUTS and Laplace.

Given one system's along-scan data (t, ψ, f_AL, w, σ, mask:
:class:`gaiacbp.astrometry.epochs.EpochBatch`) and the cascade's best fit
(:func:`gaiacbp.astrometry.fitting.fit_cascade`: the binary's photocentre orbit and the planet's
reflex orbit, or the planet alone for a single star), draw the joint posterior of the five
astrometric parameters, the Thiele–Innes constants and (P, e, T_peri) of every orbit, and derive
what the population inference needs: planet mass, period, eccentricity, inclinations, nodes and
the two candidate mutual inclinations.

One method per file over a shared core:

* :mod:`gaiacbp.astrometry.posterior.core` — the model, its coordinates and the fitting prior
  (:class:`Bounds`, :func:`search_bounds`), :func:`log_posterior`, the cascade's fit as a start
  (:func:`cascade_start`), the mode (damped Newton), each draw's physical elements and
  interim-prior weight (:class:`PosteriorSamples`), and summaries of the draws
  (:func:`unwrap_nodes`, :func:`mutual_inclinations`, :func:`resample_indices`);
* :mod:`gaiacbp.astrometry.posterior.batch` — the batch set-up both methods share (starts,
  bounds, systems grouped by model and cut into chunks);
* :mod:`gaiacbp.astrometry.posterior.laplace` — :func:`laplace_posterior`, the Gaussian at the
  mode, marginal or conditional on the planet's period; when to use it and when NUTS;
* :mod:`gaiacbp.astrometry.posterior.nuts` — :func:`nuts_posterior`, NumPyro's NUTS on
  :func:`epoch_model`.

The detections' catalogue rows drawn from these samples:
:func:`gaiacbp.survey.detections.detection_table`.
"""

from .core import (
    Bounds,
    PosteriorSamples,
    cascade_start,
    epoch_data_dict,
    log_posterior,
    log_posterior_eta,
    mutual_inclinations,
    resample_indices,
    search_bounds,
    unwrap_nodes,
)
from .laplace import laplace_posterior
from .nuts import epoch_model, nuts_posterior

__all__ = [
    "Bounds",
    "PosteriorSamples",
    "cascade_start",
    "epoch_data_dict",
    "epoch_model",
    "laplace_posterior",
    "log_posterior",
    "log_posterior_eta",
    "mutual_inclinations",
    "nuts_posterior",
    "resample_indices",
    "search_bounds",
    "unwrap_nodes",
]
