"""The search's outputs, from its batches: what ``gaiacbp fit`` and a person read.

* ``survey.ecsv`` — one row per searched binary, the columns of
  :data:`gaiacbp.inference.catalogue.SURVEY_COLUMNS`: ``id`` (the source_id), ``distance``,
  ``m1``, ``m2``, ``p_bin`` (the hosts table's, else the fitted orbit's; ``p_bin_from`` says
  which), ``e_bin`` (likewise), ``n_meas`` (transits), ``sigma_m`` (the transits' error as one
  number, (mean 1/σ²)^(−1/2)), ``gmag`` — and the source's own selection, ``alpha_lim`` [mas]
  (n, C, B) with its period nodes in the meta (``selection``: ``log_x``, ``duration_day``),
  which the likelihood uses in place of the model's detection model
  (:mod:`gaiacbp.yields.source_selection`);
* ``detections.ecsv`` — the sources that pass the detection rule, with posterior samples
  (:func:`.detections.detection_table`; conditional on P_p = k P_bin for a fixed-k model), those
  the model's likelihood cannot take (no mass sample in its support, a host where no planet
  is detectable) listed in the report instead (:func:`within_support`);
* ``candidates.ecsv`` — every searched source: its Δχ², the threshold and its error, UWE and
  F2 of the five-parameter model, its classification (:mod:`.classify`), whether it passes the
  rule, whether its binary shows (:func:`.classify.binary_seen`; if not, its own selection is
  0) and is in the detections, and the fitted orbits;
* ``report.json`` — counts, the sources not searched and why, the threshold with its classes.
"""

import math
from pathlib import Path

import astropy.units as u
import numpy as np
from astropy.table import QTable, vstack

from gaiacbp.io import dumps_json, read_table, write_table

from .classify import CLASSES
from .selection import N_LEVELS, N_ORIENTATIONS, PLANET_DOF, period_nodes

ORBIT_COLUMNS = {  # candidates.ecsv: batch key → unit
    "orbit_period_day": u.day, "orbit_ecc": None, "orbit_a0_mas": u.mas,
    "binary_period_day": u.day, "binary_ecc": None, "binary_a0_mas": u.mas,
    "planet_period_day": u.day, "planet_ecc": None, "planet_a0_mas": u.mas,
    "parallax_mas": u.mas,
}


def _column(results, key, dtype=float):
    return np.asarray([x for r in results for x in r[key]], dtype=dtype)


def candidates_table(results, threshold: dict) -> QTable:
    """``candidates.ecsv`` (module docstring) from the search batches' results."""
    t = QTable()
    t["source_id"] = _column(results, "source_id", np.int64)
    t["n_transits"] = _column(results, "n_transits", int)
    t["delta_chi2_orbit"] = _column(results, "delta_chi2_orbit")
    t["delta_chi2_planet"] = _column(results, "delta_chi2_planet")
    t["threshold"] = np.full(len(t), threshold["value"])
    t["threshold_err"] = np.full(len(t), threshold["error"])
    t["uwe"] = _column(results, "uwe")
    t["f2"] = _column(results, "f2")
    t["classification"] = _column(results, "classification", str)
    t["passes_rule"] = _column(results, "passes_rule", bool)
    t["binary_seen"] = _column(results, "binary_seen", bool)
    for key, unit in ORBIT_COLUMNS.items():
        t[key] = _column(results, key) * (unit or 1)
    return t


def survey_table(results, hosts, parts: Path, span: float) -> QTable:
    """``survey.ecsv`` (module docstring): the searched sources with their own selection."""
    sid = _column(results, "source_id", np.int64)
    row = hosts.index()
    r = np.array([row[int(s)] for s in sid], int)
    p_fit = _column(results, "orbit_period_day")
    e_fit = _column(results, "orbit_ecc")
    p_host, e_host = hosts.p_bin_day[r], hosts.e_bin[r]
    alpha = {}
    for f in sorted(parts.glob("part_*.npz")):
        with np.load(f) as z:
            alpha.update(zip(z["source_id"].tolist(), z["alpha_lim"], strict=True))
    t = QTable()
    t["id"] = sid.astype(str)
    t["distance"] = hosts.distance_pc[r] * u.pc
    t["m1"] = hosts.m1[r] * u.M_sun
    t["m2"] = hosts.m2[r] * u.M_sun
    t["p_bin"] = np.where(np.isfinite(p_host), p_host, p_fit) * u.day
    t["p_bin_from"] = np.where(np.isfinite(p_host), "hosts", "fit")
    t["e_bin"] = np.clip(np.where(np.isfinite(e_host), e_host, e_fit), 0.0, 0.99)
    t["n_meas"] = _column(results, "n_transits", int)
    t["sigma_m"] = (1e3 * _column(results, "sigma_eff_mas")) * u.uas
    t["gmag"] = hosts.gmag[r] * u.mag
    # float32: 7 digits are plenty for a P_det level, and the table is ~3x smaller
    t["alpha_lim"] = np.stack([alpha[int(s)] for s in sid]).astype(np.float32) * u.mas
    t.meta["selection"] = {
        "log_x": np.log(period_nodes(span) / span).tolist(), "duration_day": span,
        "levels": N_LEVELS, "orientations": N_ORIENTATIONS, "dof": PLANET_DOF,
        "alpha_lim": "signature [mas] at which the source's P_det reaches (b+0.5)/levels, at "
                     "planet periods duration_day * exp(log_x); inf: never"}
    return t


def detections_table(parts: Path) -> QTable:
    """The batches' detections, in batch order."""
    tables = [read_table(f) for f in sorted(parts.glob("det_*.ecsv"))]
    return QTable(vstack(tables)) if tables else QTable()


def within_support(det: QTable, survey: QTable, model) -> np.ndarray:
    """Detections the population ``model``'s likelihood can take: a mass sample inside
    [max(M_min, the host's lowest limit), M_cap] and a host that can have a detectable planet —
    with a fixed k, the host's own selection at P_p = k P_bin reaches some planet; with a
    period-ratio law, the host's stability limit k_crit P_bin lies within the mission."""
    if not len(det):
        return np.zeros(0, bool)
    from gaiacbp.yields.selection import Survey

    p = model.planets
    ms = np.asarray(getattr(det["mass_samples"], "value", det["mass_samples"]), float)
    row = {str(i): j for j, i in enumerate(survey["id"])}
    r = np.array([row[str(h)] for h in det["host_id"]], int)
    m1, m2 = (survey[k].to_value(u.M_sun)[r] for k in ("m1", "m2"))
    p_bin, dist = survey["p_bin"].to_value(u.day)[r], survey["distance"].to_value(u.pc)[r]
    lo = np.full(len(det), p.mass_min_mj)
    if p.has_period_law:
        from gaiacbp.yields.periods import period_geometry_padded

        sv = Survey(*(np.asarray(x, float) for x in (
            m1 + m2, p_bin, dist, survey["sigma_m"].to_value(u.uas)[r],
            np.asarray(survey["n_meas"], float)[r], m2 / (m1 + m2),
            np.asarray(survey["e_bin"], float)[r])))
        reach = np.asarray(period_geometry_padded(sv, model).tau) > 0
    else:
        from gaiacbp.yields.source_selection import SourceSelection, source_levels

        sel = SourceSelection(np.asarray(survey.meta["selection"]["log_x"]),
                              survey["alpha_lim"].to_value(u.mas)[r],
                              survey.meta["selection"]["duration_day"])
        lv = source_levels(m1 + m2, p.period_ratio * p_bin, dist, sel)
        lo = np.maximum(lo, np.asarray(lv.m_lim)[0])
        reach = np.asarray(lv.weight).sum(0) > 0
    return reach & np.any((ms >= lo[:, None]) & (ms <= p.mass_cap_mj), axis=1)


def write_outputs(out: Path, results, index: dict, hosts, threshold: dict, span: float,
                  settings, model, *, wall_s: dict) -> dict:
    """Write the four outputs into ``out`` and return the report."""
    parts = out / "parts"
    cand = candidates_table(results, threshold)
    survey = survey_table(results, hosts, parts, span)
    survey.meta["threshold"] = {k: threshold[k] for k in ("value", "error", "fap", "n_null")}
    survey.meta["detections_period_ratio"] = settings.period_ratio
    det = detections_table(parts)
    inside = within_support(det, survey, model)
    outside = [str(h) for h in np.asarray(det["host_id"])[~inside]] if len(det) else []
    det = det[inside] if len(det) else det
    cand["in_detections"] = np.isin(cand["source_id"].astype(str),
                                    np.asarray(det["host_id"]).astype(str) if len(det) else [])
    write_table(cand, out / "candidates.ecsv")
    write_table(survey, out / "survey.ecsv")
    if len(det):
        write_table(det, out / "detections.ecsv")
    counts = {c: int(np.sum(cand["classification"] == c)) for c in CLASSES}
    report = {
        "n_read": index["n_read"], "n_searched": len(cand), "classes": counts,
        "n_detections": len(det), "threshold": threshold, "span_day": span,
        "outside_mass_support": outside,
        "model": model.source,
        "detections_period_ratio": settings.period_ratio,
        "not_in_hosts": index["not_in_hosts"],
        "hosts_without_epochs": index["hosts_without_epochs"],
        "too_few_transits": index["too_few_transits"],
        "files": {k: str(out / f) for k, f in (
            ("survey", "survey.ecsv"), ("candidates", "candidates.ecsv"),
            ("detections", "detections.ecsv" if len(det) else None)) if f},
        "wall_s": {k: (v if math.isfinite(v) else None) for k, v in wall_s.items()},
    }
    (out / "report.json").write_text(dumps_json(report, indent=1) + "\n")
    return report


__all__ = ["candidates_table", "detections_table", "survey_table", "within_support",
           "write_outputs"]
