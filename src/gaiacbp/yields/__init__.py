"""Yields: which planets Gaia detects, and how many.

``selection`` is the one detection probability and expected yield of the project: detection-limit
masses per binary, the compressed survey and the exact, deterministic integral of the mass function
above each limit. The forecast (``forecast``, the paper's Table 1 by shells), the mocks and the
likelihood all call it; ``calibration`` fits the mass function to the paper's table through the
same code. Detection is a :class:`~gaiacbp.yields.selection.DetectionModel`: the paper's step
criterion, or P_det(S/N, P_p/T) from injection–recovery (``pdet``: the table and a model file's
detection model; ``injection``: building the table, not imported here since it loads the
epoch-level fitter). Yields imports ``physics``, ``population``, ``astrometry`` and ``config``,
never ``inference``.
"""

from .calibration import calibrate_mass_function
from .forecast import Forecast, ShellPlan, forecast_edges, plan_shells, run_forecast, survey_sigma_m
from .pdet import detection_model, table_detection
from .selection import (
    CompressedSurvey,
    DetectionModel,
    Levels,
    Survey,
    compress,
    compress_levels,
    compress_levels_padded,
    detection_levels,
    detection_probability,
    detection_sum,
    expected_yield,
    mass_grid,
    mass_limits,
    pad_rows,
    padded_size,
    step_detection,
    survey_expected_yield,
    survey_mass_limits,
)

__all__ = [
    "CompressedSurvey", "DetectionModel", "Forecast", "Levels", "ShellPlan", "Survey",
    "calibrate_mass_function", "compress", "compress_levels", "compress_levels_padded",
    "detection_levels", "detection_model", "detection_probability", "detection_sum",
    "expected_yield", "forecast_edges", "mass_grid", "mass_limits", "pad_rows",
    "padded_size", "plan_shells", "run_forecast", "table_detection",
    "step_detection", "survey_expected_yield", "survey_mass_limits", "survey_sigma_m",
]
