"""Batched orbit fits of along-scan astrometry: the 5-parameter → 1-orbit → 2-orbit cascade.

One file per step, over a shared core:

* ``core.py``: the settings (:class:`FitConfig`), the orbit coordinates u = (ln P, √e cos φ₀,
  √e sin φ₀), the design matrix and its weighted least squares (variable projection);
* ``periodogram.py``: the trial frequencies (:func:`frequency_grid`, :func:`trial_periods`), the
  Δχ² of an added orbit by a Schur complement, the periodogram and its peaks, the (e, φ₀) grid
  of the scan;
* ``levenberg_marquardt.py``: the refinement of all non-linear elements (Kaufman's
  variable-projection Jacobian);
* ``cascade.py``: the cascade itself (:func:`fit_cascade`, :func:`fit_epochs`; the models
  :class:`ModelFit`, :class:`CascadeResult`), its chunking (:func:`padded_length`,
  :func:`chunk_plan`) and the fitted orbits (:func:`orbit_solution`, :func:`planet_mass_mj`);
* ``threshold.py``: the Δχ² threshold from null fits (:func:`false_alarm_threshold`).
"""

from .cascade import (
    CascadeResult,
    ModelFit,
    OrbitSolution,
    chunk_plan,
    fit_cascade,
    fit_epochs,
    orbit_solution,
    pad_row_indices,
    padded_length,
    planet_mass_mj,
    take_systems,
)
from .core import FitConfig
from .periodogram import FrequencyGrid, frequency_grid, trial_periods
from .threshold import Threshold, false_alarm_threshold

__all__ = [
    "CascadeResult",
    "FitConfig",
    "FrequencyGrid",
    "ModelFit",
    "OrbitSolution",
    "Threshold",
    "chunk_plan",
    "false_alarm_threshold",
    "fit_cascade",
    "fit_epochs",
    "frequency_grid",
    "orbit_solution",
    "pad_row_indices",
    "padded_length",
    "planet_mass_mj",
    "take_systems",
    "trial_periods",
]
