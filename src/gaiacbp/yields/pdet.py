r"""The detection-probability table P_det(S/N, P_p/T) and a model file's detection model.

A table of ``gaiacbp pdet build`` (:mod:`gaiacbp.yields.injection`) holds P_det on a grid: S/N
levels s_b (P_det = ``p_det`` on [s_b, s_b+1), the last level to S/N → ∞, 0 below the lowest)
at nodes of x = P_p/T (interpolated linearly in ln x, held constant outside the nodes, 0 beyond
``x_max`` in its meta). :func:`gaiacbp.io.read_pdet_table` reads it (when a model file that
names it is loaded), :func:`table_detection` turns it into the
:class:`gaiacbp.yields.selection.DetectionModel` of the one selection code path, and
:func:`detection_model` gives the detection model of a model file's ``gaia.detection``:
``"step"`` (S/N ≥ ``snr_threshold`` and P_p ≤ T, the paper's) or ``"injection_recovery"`` (the
table at ``gaia.pdet_table``).
"""

import numpy as np

from gaiacbp.config import ModelConfig
from gaiacbp.io import PdetTable

from .selection import DetectionModel, step_detection


def table_detection(table: PdetTable) -> DetectionModel:
    """The :class:`DetectionModel` of a P_det table as read (:func:`gaiacbp.io.read_pdet_table`).

    Parameters
    ----------
    table : gaiacbp.io.PdetTable
        S/N levels, P_p/T nodes, P_det on their grid, ``x_max`` and the mission length [d].

    Returns
    -------
    DetectionModel
    """
    return DetectionModel(np.asarray(table.snr, float),
                          np.log(np.asarray(table.period_over_t, float)),
                          np.asarray(table.p_det, float), np.array(table.x_max),
                          np.array(table.duration_day))


def detection_model(model: ModelConfig) -> DetectionModel:
    """The detection model of ``model`` (``gaia.detection``, module docstring).

    Parameters
    ----------
    model : ModelConfig
        A loaded model; with ``gaia.detection = "injection_recovery"`` it holds its P_det table,
        read when the model was loaded (:func:`gaiacbp.config.load_model`), so this reads no
        file.

    Returns
    -------
    DetectionModel
        The step criterion (S/N ≥ ``gaia.snr_threshold``, P_p ≤ T) or the table's levels.
    """
    g = model.gaia
    if g.detection == "injection_recovery":
        return table_detection(g.pdet)
    return step_detection(g.snr_threshold, g.duration_day)


__all__ = ["detection_model", "table_detection"]
