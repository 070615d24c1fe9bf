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

**Written from epoch astrometry**: :func:`detection_table` turns the per-detection posterior
samples of :mod:`gaiacbp.astrometry.posterior` (drawn under the fitting prior, with the
interim-prior weight of each draw: :mod:`gaiacbp.astrometry.posterior.core`) into detection rows
with sample columns — resampled with those weights to equal-weight draws under the interim
prior, each node known modulo 180° so that ``phi_samples`` take either candidate Φ with
probability ½. Radians inside, degrees in the table (astropy units at that boundary only).
"""

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import astropy.units as u
import jax
import jax.numpy as jnp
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
from gaiacbp.population.inclination import orbit_normal
from gaiacbp.yields.forecast import survey_sigma_m

from .truth import truth_json

if TYPE_CHECKING:
    from gaiacbp.astrometry.posterior import PosteriorSamples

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


def _normal_sigma_deg(inc, node):
    """Fisher σ [deg] of orbit normals (…, S) about their mean: √(⟨θ²⟩/2), θ the offsets."""
    n = np.asarray(orbit_normal(inc, node))
    m = n.mean(axis=-2)
    m = m / np.linalg.norm(m, axis=-1, keepdims=True)
    theta = np.arccos(np.clip(np.sum(n * m[..., None, :], -1), -1.0, 1.0))
    return np.rad2deg(np.sqrt(0.5 * np.mean(theta**2, axis=-1)))


def _resampled(post: "PosteriorSamples", key, n_samples: int):
    """The draws' ln weights (n, S) and ``n_samples`` equal-weight draws per system, resampled
    with them (:func:`gaiacbp.astrometry.posterior.resample_indices`): Φ₁, Φ₂ [rad], Φ [deg]
    (either candidate with probability ½), the planet's mass [M_J], period [d] and
    eccentricity, inclinations and unwrapped nodes [rad] of both orbits."""
    from gaiacbp.astrometry.posterior import mutual_inclinations, resample_indices, unwrap_nodes

    batched = post.mass_mj.ndim == 2

    def b(x):
        return np.asarray(x) if batched else np.asarray(x)[None]

    k_r, k_c = jax.random.split(key)
    lw = b(post.log_weight)
    idx = resample_indices(k_r, lw, n_samples)

    def take(x):
        return np.take_along_axis(x, idx, axis=1)

    phi1, phi2 = (b(x) for x in mutual_inclinations(post))
    phi1, phi2 = take(phi1), take(phi2)
    flip = np.asarray(jax.random.uniform(k_c, phi1.shape)) < 0.5
    draws = {"phi1": phi1, "phi2": phi2, "phi": np.rad2deg(np.where(flip, phi2, phi1)),
             "mass": take(b(post.mass_mj)), "period": take(b(post.period_day)[..., 1]),
             "ecc": take(b(post.ecc)[..., 1]),
             "inc": [take(b(post.inc)[..., j]) for j in (0, 1)],
             "node": [take(unwrap_nodes(b(post.node)[..., j])) for j in (0, 1)]}
    return lw, draws


def detection_table(post: "PosteriorSamples", host_id, *, key, n_samples: int = 1000):
    """Detections in the format of :func:`read_detections`, from epoch-level posterior samples.

    One row per system of ``post`` (binaries only: a single star has no mutual inclination);
    ``host_id`` names the survey row of each. The draws are resampled with their
    ``log_weight`` to ``n_samples`` equal-weight joint draws under the interim prior
    (:mod:`gaiacbp.astrometry.posterior.core`). Columns: ``host_id``; 2-d ``mass_samples``
    [M_J], ``phi_samples`` [deg] (either candidate with probability ½), ``period_samples`` [d];
    summaries ``mass``, ``mass_err``, ``period``, ``period_err``, ``ecc``, ``ecc_err`` (the
    planet's; medians and standard deviations), ``inc_bin``, ``inc_planet`` (median) with
    ``inc_bin_err``, ``inc_planet_err`` (the Fisher σ of the orbit normal, as the catalogue's
    summary form reads them), ``inc_*_sd`` (the inclination's own standard deviation),
    ``node_bin``, ``node_planet`` in [0, 180) with ``node_*_err`` (circular standard deviation),
    ``nodes_resolved`` (False), ``phi`` (median of ``phi_samples``), ``phi_1``, ``phi_2`` and
    their standard deviations ``phi_1_err``, ``phi_2_err``, ``weight_ess`` (effective fraction
    of the interim weights) and ``method``.

    Parameters
    ----------
    post : :class:`~gaiacbp.astrometry.posterior.PosteriorSamples` of n binaries (or of one,
        without the leading axis).
    host_id : n survey ids (text).
    key : a JAX PRNG key (the resampling, and the candidate Φ of each sample).
    n_samples : equal-weight samples per detection.

    Returns
    -------
    An astropy ``QTable``, one row per system: masses in M_J, periods in d, angles in deg.

    Raises
    ------
    ValueError : a single star among the systems, or not one host id per system.
    """
    from gaiacbp.astrometry.posterior.core import circular_mean_mod_pi, ess_fraction

    isb = np.atleast_1d(post.is_binary)
    if not np.all(isb):
        raise ValueError(f"detection_table: systems {np.flatnonzero(~isb).tolist()} are single "
                         f"stars; the detection format needs a binary (a mutual inclination)")
    lw, d = _resampled(post, key, n_samples)
    mass, period, ecc, inc, node = d["mass"], d["period"], d["ecc"], d["inc"], d["node"]
    n_det = mass.shape[0]
    ids = np.atleast_1d(np.asarray(host_id))
    if ids.shape[0] != n_det:
        raise ValueError(f"detection_table: {ids.shape[0]} host ids for {n_det} systems")
    t = QTable()
    t["host_id"] = ids.astype(str)
    t["mass"] = np.median(mass, 1) * u.M_jup
    t["mass_err"] = np.std(mass, 1) * u.M_jup
    t["period"] = np.median(period, 1) * u.day
    t["period_err"] = np.std(period, 1) * u.day
    t["ecc"] = np.median(ecc, 1)
    t["ecc_err"] = np.std(ecc, 1)
    for j, name in enumerate(("bin", "planet")):
        mean_node, r = circular_mean_mod_pi(node[j], axis=1)
        t[f"inc_{name}"] = np.rad2deg(np.median(inc[j], 1)) * u.deg
        t[f"inc_{name}_err"] = _normal_sigma_deg(inc[j], node[j]) * u.deg
        t[f"inc_{name}_sd"] = np.rad2deg(np.std(inc[j], 1)) * u.deg
        t[f"node_{name}"] = np.rad2deg(mean_node) * u.deg
        t[f"node_{name}_err"] = np.rad2deg(0.5 * np.sqrt(-2.0 * np.log(np.clip(r, 1e-300, 1.0))))\
            * u.deg
    t["nodes_resolved"] = np.zeros(n_det, bool)
    t["phi"] = np.median(d["phi"], 1) * u.deg
    for j, p in enumerate((d["phi1"], d["phi2"]), start=1):
        t[f"phi_{j}"] = np.rad2deg(np.median(p, 1)) * u.deg
        t[f"phi_{j}_err"] = np.rad2deg(np.std(p, 1)) * u.deg
    t["weight_ess"] = np.asarray(ess_fraction(jnp.asarray(lw)))
    t["method"] = np.full(n_det, post.method)
    t["mass_samples"] = mass * u.M_jup
    t["phi_samples"] = d["phi"] * u.deg
    t["period_samples"] = period * u.day
    return t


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
           "detection_columns", "detection_table", "read_detections", "read_survey", "read_truth",
           "survey_columns", "survey_table", "write_mock"]
