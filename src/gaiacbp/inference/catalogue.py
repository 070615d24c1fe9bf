"""Survey and detection catalogues: the data model of inference.md §1.

**Survey** (one row per searched binary): ``id``, ``distance`` [pc], ``m1``, ``m2`` [M☉],
``p_bin`` [d], ``n_meas`` and either ``sigma_m`` [µas] or ``gmag`` (σ_m then follows from the
model's precision model; an optional ``vi`` column gives the colour term); optionally
``inc_bin``, ``node_bin`` [deg] and ``e_bin`` (the binary's eccentricity, in [0, 1)). A model
with a period-ratio population and the Holman & Wiegert stability limit needs ``e_bin``: a
survey without it is refused unless the model file sets ``planets.assume_e_bin``.

**Detections** (one row per detected planet): ``host_id``, ``mass``, ``mass_err`` [M_J]
(optionally ``mass_frac_err_sys``: the fraction of the mass that is a mass-proportional error),
``period``, ``period_err`` [d] and either ``phi``, ``phi_err`` [deg] (mutual inclination) or
the orbit angles ``inc_bin``, ``inc_bin_err``, ``node_bin``, ``inc_planet``, ``inc_planet_err``,
``node_planet`` [deg] with ``nodes_resolved`` (bool; false: each node is known modulo 180°).
Or, instead of the Gaussian summaries, **per-detection posterior samples**: 2-d columns
``mass_samples`` [M_J] and ``phi_samples`` [deg] of shape (detections, S), S joint draws of
(M_p, Φ) per detection from its posterior under an *interim prior uniform in M_p and isotropic
in the planet's orbit normal* (p(Φ) ∝ sin Φ); node ambiguities are part of the samples. A
third 2-d column ``period_samples`` [d] (interim prior uniform in P) carries the period: the
period-ratio population needs it. When
sample columns are present they are used and the summaries (optional then) are not; ``mass``
and ``phi`` default to the samples' medians for the predictive checks.

ECSV (default) or FITS, with units (CSV too: no units, columns in the units above). Refused,
with a message naming file, row and column: missing columns, missing or wrong units, NaNs,
non-positive masses, periods or distances, a host id absent from the survey, duplicate ids.

**Written from epoch astrometry**: :func:`gaiacbp.survey.detections.detection_table` turns
epoch-level posterior samples into detection rows with sample columns (the search and the
epoch-level mocks write their detections with it).
"""

import json
import math
from pathlib import Path

import astropy.units as u
import numpy as np
from astropy.table import QTable

from gaiacbp.config import SCHEMA, ModelConfig
from gaiacbp.io import (
    Column,
    InputError,
    bool_column,
    check_unique,
    columns_from_table,
    read_table,
    write_table,
)
from gaiacbp.yields.forecast import survey_sigma_m

from .truth import truth_json

SURVEY_COLUMNS = [
    Column("id", text=True),
    Column("distance", "pc", positive=True),
    Column("m1", "solMass", positive=True),
    Column("m2", "solMass", positive=True),
    Column("p_bin", "day", positive=True),
    Column("n_meas", None, positive=True),
    Column("sigma_m", "uas", required=False, positive=True),
    Column("gmag", "mag", required=False),
    Column("vi", "mag", required=False),
    Column("inc_bin", "deg", required=False),
    Column("node_bin", "deg", required=False),
    Column("e_bin", None, required=False, nonneg=True),
]

DETECTION_COLUMNS = [
    Column("host_id", text=True),
    Column("mass", "jupiterMass", positive=True),
    Column("mass_err", "jupiterMass", positive=True),
    Column("mass_frac_err_sys", None, required=False, nonneg=True),
    Column("period", "day", positive=True),
    Column("period_err", "day", nonneg=True),
]
PHI_COLUMNS = [Column("phi", "deg", nonneg=True), Column("phi_err", "deg", positive=True)]
SAMPLE_COLUMNS = [
    Column("mass_samples", "jupiterMass", positive=True),
    Column("phi_samples", "deg", nonneg=True),
]
PERIOD_SAMPLE_COLUMN = Column("period_samples", "day", required=False, positive=True)
ANGLE_COLUMNS = [
    Column("inc_bin", "deg"), Column("inc_bin_err", "deg", nonneg=True),
    Column("node_bin", "deg"),
    Column("inc_planet", "deg"), Column("inc_planet_err", "deg", positive=True),
    Column("node_planet", "deg"),
]


def _as_ids(values) -> np.ndarray:
    """Ids as text (FITS returns text columns as bytes)."""
    return np.asarray([v.decode() if isinstance(v, bytes) else str(v)
                       for v in np.asarray(values).tolist()])


def _is_csv(where: str) -> bool:
    """CSV files carry no units: their columns are taken in the documented units."""
    return where.lower().endswith(".csv")


def read_survey(path: str | Path, model: ModelConfig) -> dict[str, np.ndarray]:
    """Validated survey columns of a file (σ_m resolved from G where needed)."""
    return survey_columns(read_table(path), model, str(path))


def survey_columns(table, model: ModelConfig, where: str = "survey") -> dict[str, np.ndarray]:
    """Validated survey columns of an astropy table."""
    if len(table) == 0:
        raise InputError(f"{where}: the survey has no rows")
    cols = columns_from_table(table, SURVEY_COLUMNS, where, unitless_ok=_is_csv(where))
    cols["id"] = _as_ids(cols["id"])
    check_unique(cols["id"], "id", where)
    if "sigma_m" not in cols:
        if "gmag" not in cols:
            raise InputError(f"{where}: missing column 'sigma_m' (or 'gmag')")
        cols["sigma_m"] = np.asarray(survey_sigma_m(cols["gmag"], cols.get("vi"), model.gaia))
    if "alpha_lim" in table.colnames:
        cols["selection"] = _source_selection(table, where)
    p = model.planets
    if "e_bin" in cols:
        for i in np.flatnonzero(~(cols["e_bin"] < 1.0)):
            raise InputError(f"{where}: row {i + 1}, column 'e_bin': {cols['e_bin'][i]:g}; "
                             f"expected an eccentricity in [0, 1)")
    elif p.has_period_law:
        if p.stability == "holman_wiegert" and p.assume_e_bin is None:
            raise InputError(
                f"{where}: missing column 'e_bin': the period-ratio population places planets "
                f"above each binary's Holman & Wiegert (1999) stability limit, which needs the "
                f"binary's eccentricity; add the column, or set planets.assume_e_bin in the "
                f"model file (or planets.stability = \"paper\" for k_crit = 4.5)")
        cols["e_bin"] = np.full(len(cols["id"]), p.assume_e_bin or 0.0)
    return cols


def _source_selection(table, where: str):
    """The survey's own per-source selection (``alpha_lim`` [mas], (n, C, B), and its period
    nodes in the meta; :mod:`gaiacbp.yields.source_selection`), validated."""
    from gaiacbp.yields.source_selection import SourceSelection

    col = table["alpha_lim"]
    unit = getattr(col, "unit", None)
    if unit is None:
        raise InputError(f"{where}: column 'alpha_lim' has no unit; expected mas")
    try:
        a = np.asarray(getattr(col, "value", col), float) * u.Unit(unit).to(u.mas)
    except (u.UnitConversionError, ValueError):
        raise InputError(f"{where}: column 'alpha_lim' has unit {unit}, which does not "
                         f"convert to mas") from None
    meta = table.meta.get("selection") or {}
    log_x = np.asarray(meta.get("log_x", []), float)
    duration = meta.get("duration_day")
    if a.ndim != 3 or log_x.size != a.shape[1] or not log_x.size or duration is None:
        raise InputError(f"{where}: column 'alpha_lim' needs shape (sources, periods, levels) "
                         f"and the meta 'selection' with its 'log_x' and 'duration_day' (as "
                         f"gaiacbp search writes them)")
    bad = ~(a > 0)  # NaN or ≤ 0; +inf (never reached) is allowed
    if bad.any():
        r = int(np.argwhere(bad)[0][0])
        raise InputError(f"{where}: row {r + 1}, column 'alpha_lim': expected signatures > 0 "
                         f"[mas] (inf: never reached)")
    with np.errstate(invalid="ignore"):  # inf − inf between unreached levels
        down = np.diff(a, axis=2) < 0
    if down.any():
        r = int(np.argwhere(down)[0][0])
        raise InputError(f"{where}: row {r + 1}, column 'alpha_lim': not ascending in level")
    return SourceSelection(log_x, a, float(duration))


def read_detections(path: str | Path, survey_ids: np.ndarray
                    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Validated detection columns of a file and the survey row of each detection's host."""
    return detection_columns(read_table(path), survey_ids, str(path))


def detection_columns(table, survey_ids: np.ndarray, where: str = "detections"
                      ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Validated detection columns of an astropy table and each host's survey row."""
    if "mass_samples" in table.colnames or "phi_samples" in table.colnames:
        return _sample_detection_columns(table, survey_ids, where)
    angles = "phi" not in table.colnames
    spec = DETECTION_COLUMNS + (ANGLE_COLUMNS if angles else PHI_COLUMNS)
    if len(table) == 0:
        return {c.name: np.zeros(0) for c in spec} | {"nodes_resolved": np.zeros(0, bool)}, \
            np.zeros(0, dtype=int)
    cols = columns_from_table(table, spec, where, unitless_ok=_is_csv(where))
    cols["host_id"] = _as_ids(cols["host_id"])
    if angles:
        if "nodes_resolved" not in table.colnames:
            raise InputError(f"{where}: missing column 'nodes_resolved' (or give 'phi')")
        cols["nodes_resolved"] = bool_column(table, "nodes_resolved", where)
    return cols, _hosts(table, cols, survey_ids, where)


def _sample_detection_columns(table, survey_ids, where):
    """Detections given as posterior samples (see the module docstring)."""
    summary = [c for c in DETECTION_COLUMNS if c.name in ("host_id", "period", "period_err")]
    optional = [Column(c.name, c.unit, required=False, positive=c.positive, nonneg=c.nonneg)
                for c in DETECTION_COLUMNS + PHI_COLUMNS if c not in summary]
    spec = summary + SAMPLE_COLUMNS + [PERIOD_SAMPLE_COLUMN] + optional
    if len(table) == 0:
        return {c.name: np.zeros((0, 1) if c in SAMPLE_COLUMNS else 0) for c in spec}, \
            np.zeros(0, dtype=int)
    for c in [*SAMPLE_COLUMNS, PERIOD_SAMPLE_COLUMN]:
        if c.name in table.colnames and np.ndim(table[c.name]) != 2:
            raise InputError(f"{where}: column {c.name!r}: expected a 2-d column (detections x "
                             f"samples), got shape {np.shape(table[c.name])}")
    cols = columns_from_table(table, spec, where, unitless_ok=_is_csv(where))
    for name in ("phi_samples", "period_samples"):
        if name in cols and cols["mass_samples"].shape != cols[name].shape:
            raise InputError(f"{where}: columns 'mass_samples' {cols['mass_samples'].shape} "
                             f"and {name!r} {cols[name].shape} differ in shape")
    bad = np.flatnonzero((cols["phi_samples"] > 180.0).any(axis=1))
    if len(bad):
        raise InputError(f"{where}: row {bad[0] + 1}, column 'phi_samples': a mutual "
                         f"inclination above 180 deg")
    cols["host_id"] = _as_ids(cols["host_id"])
    cols.setdefault("mass", np.median(cols["mass_samples"], axis=1))
    cols.setdefault("phi", np.median(cols["phi_samples"], axis=1))
    return cols, _hosts(table, cols, survey_ids, where)


def _hosts(table, cols, survey_ids, where) -> np.ndarray:
    """Each detection's survey row (ids checked for duplicates and presence)."""
    if "id" in table.colnames:
        check_unique(_as_ids(table["id"]), "id", where)
    index = {v: i for i, v in enumerate(survey_ids.tolist())}
    host = np.empty(len(table), dtype=int)
    for i, h in enumerate(cols["host_id"].tolist()):
        if h not in index:
            raise InputError(f"{where}: row {i + 1}, column 'host_id': {h!r} is not in the survey")
        host[i] = index[h]
    return host


# ----------------------------------------------------------------------------- writing


# --- mock catalogues: the survey table, the files of a mock, its truth ----------------------

MOCK_UNITS = {"mass": u.M_jup, "mass_err": u.M_jup, "period": u.day, "period_err": u.day,
              "inc_bin": u.deg, "inc_bin_err": u.deg, "node_bin": u.deg, "inc_planet": u.deg,
              "inc_planet_err": u.deg, "node_planet": u.deg, "mass_samples": u.M_jup,
              "phi_samples": u.deg, "period_samples": u.day}


def survey_table(arrays: dict) -> QTable:
    """The survey table of a mock (ids ``B000000`` …, units) from
    :func:`gaiacbp.inference.mock.draw_survey` arrays."""
    st = QTable()
    st["id"] = np.array([f"B{i:06d}" for i in range(len(arrays["m1"]))])
    st["distance"] = arrays["distance"] * u.pc
    st["m1"] = arrays["m1"] * u.M_sun
    st["m2"] = arrays["m2"] * u.M_sun
    st["p_bin"] = arrays["p_bin"] * u.day
    st["gmag"] = arrays["gmag"] * u.mag
    st["sigma_m"] = arrays["sigma_m"] * u.uas
    st["n_meas"] = arrays["n_meas"].astype(int)
    st["inc_bin"] = np.rad2deg(arrays["inc_bin"]) * u.deg
    st["node_bin"] = np.rad2deg(arrays["node_bin"]) * u.deg
    st["e_bin"] = arrays["e_bin"]
    return st


def write_mock(mock: dict, out_dir: str | Path) -> list[Path]:
    """Write ``survey.ecsv``, ``detections.ecsv`` and ``truth.json`` into ``out_dir``.

    ``truth.json`` is strictly valid JSON (:func:`gaiacbp.inference.truth.truth_json`): the
    true hyperparameters, the fixed population settings (``fixed``), the model file
    (``model``) and all its settings (``settings``), the counts and the detected planets' true
    values. JSON has no infinity, so an infinite setting is written as ``null``: above all
    ``"mass_edge_slope": null`` (in ``fixed`` and as ``planets.mass_edge_slope`` in ``settings``)
    means a slope of +∞, the hard upper mass edge of the paper's model. Read it back with
    :func:`gaiacbp.inference.catalogue.read_truth`, which restores the infinities.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_table(mock["survey"], out / "survey.ecsv")
    write_table(mock["detections"], out / "detections.ecsv")
    (out / "truth.json").write_text(truth_json(mock["truth"]))
    return [out / "survey.ecsv", out / "detections.ecsv", out / "truth.json"]


def _null_is_infinite(key: str) -> bool:
    sec, _, name = key.partition(".")
    s = SCHEMA.get(sec, {}).get(name)
    return s is not None and s.kind is float and not s.optional


def read_truth(path: str | Path) -> dict:
    """Read a mock's ``truth.json``; ``null`` settings that cannot be unset become ``inf``."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    try:
        data = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{p}: not valid JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or not isinstance(data.get("hyperparameters"), dict):
        raise InputError(f"{p}: not a mock's truth.json (no 'hyperparameters')")
    settings = data.get("settings") or {}
    for key, v in settings.items():
        if v is None and _null_is_infinite(key):
            settings[key] = math.inf
    fixed = data.get("fixed") or {}
    for key, v in fixed.items():  # the fixed population settings: numbers, none optional
        if v is None:
            fixed[key] = math.inf
    return data


__all__ = ["DETECTION_COLUMNS", "MOCK_UNITS", "SAMPLE_COLUMNS", "SURVEY_COLUMNS",
           "detection_columns", "read_detections", "read_survey", "read_truth",
           "survey_columns", "survey_table", "write_mock"]
