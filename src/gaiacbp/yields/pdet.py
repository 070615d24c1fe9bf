r"""The detection-probability table P_det(S/N, P_p/T) and a model file's detection model.

A table of ``gaiacbp pdet build`` (:mod:`gaiacbp.yields.injection`) holds P_det on a grid: S/N
levels s_b (P_det = ``p_det`` on [s_b, s_b+1), the last level to S/N → ∞, 0 below the lowest)
at nodes of x = P_p/T (interpolated linearly in ln x, held constant outside the nodes, 0 beyond
``x_max`` in its meta). :func:`read_pdet_table` turns it into the
:class:`gaiacbp.yields.selection.DetectionModel` of the one selection code path, and
:func:`detection_model` gives the detection model of a model file's ``gaia.detection``:
``"step"`` (S/N ≥ ``snr_threshold`` and P_p ≤ T, the paper's) or ``"injection_recovery"`` (the
table at ``gaia.pdet_table``).
"""

import functools
import math
from pathlib import Path

import numpy as np

from gaiacbp.config import ModelConfig
from gaiacbp.io import InputError, read_table

from .selection import DetectionModel, step_detection

TABLE_KIND = "gaiacbp P_det table"

def read_pdet_table(path: str | Path, *, duration_day: float | None = None) -> DetectionModel:
    """A :class:`DetectionModel` from a table of :func:`build_pdet_table`. ``duration_day``
    (the model's T), when given, must match the table's mission length."""
    t = read_table(path)
    if t.meta.get("kind") != TABLE_KIND or not {"period_over_T", "snr", "p_det"} <= set(
            t.colnames):
        raise InputError(f"{path}: not a P_det table of gaiacbp pdet build (columns "
                         "period_over_T, snr, p_det and meta kind)")
    x = np.unique(np.asarray(t["period_over_T"], float))
    s = np.unique(np.asarray(t["snr"], float))
    if len(t) != x.size * s.size:
        raise InputError(f"{path}: {len(t)} rows is not a full grid of {x.size} x nodes × "
                         f"{s.size} S/N levels")
    order = np.lexsort((np.asarray(t["snr"]), np.asarray(t["period_over_T"])))
    prob = np.asarray(t["p_det"], float)[order].reshape(x.size, s.size)
    if np.any((prob < 0) | (prob > 1)) or not np.all(np.isfinite(prob)):
        raise InputError(f"{path}: p_det must lie in [0, 1]")
    if np.any(np.diff(prob, axis=1) < 0):
        raise InputError(f"{path}: p_det must not decrease with S/N (the mocks draw detected "
                         "planets level by level)")
    t_day = float(t.meta["duration_day"])
    if duration_day is not None and not math.isclose(t_day, duration_day, rel_tol=1e-6):
        raise InputError(f"{path}: built for a mission of {t_day:.1f} d "
                         f"({t.meta.get('mission')}), the model's is {duration_day:.1f} d")
    return DetectionModel(s, np.log(x), prob, np.array(float(t.meta["x_max"])),
                          np.array(t_day))


@functools.lru_cache(maxsize=8)
def _cached_table(path: str, mtime_ns: int, duration_day: float) -> DetectionModel:
    return read_pdet_table(path, duration_day=duration_day)


def detection_model(model: ModelConfig) -> DetectionModel:
    """The detection model of ``model`` (``gaia.detection``, module docstring); a table is
    read once per file version."""
    g = model.gaia
    if g.detection == "injection_recovery":
        return _cached_table(g.pdet_table, Path(g.pdet_table).stat().st_mtime_ns,
                             g.duration_day)
    return step_detection(g.snr_threshold, g.duration_day)


__all__ = ["TABLE_KIND", "detection_model", "read_pdet_table"]
