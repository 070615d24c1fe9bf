r"""Mock Gaia catalogues (inference.md §5): a survey, its detections and the truth.

Given true hyperparameters Λ and a PRNG key:

1. the survey: N ~ Poisson(ρ (4π/3) r_max³ f_bin) binaries from the binary population,
   distances uniform in volume out to ``mock.r_max_pc`` (not at shell edges), isotropic
   orientations, σ_m from their G magnitudes;
2. planets: Poisson(η) per binary (the Poisson process the likelihood assumes), masses from
   the mass function, P_p = k P_bin, orbit normals from the Fisher distribution about the
   binary's (or isotropic, with probability f_iso);
3. detection: :func:`gaiacbp.selection.is_detected` — the same step criterion as the forecast
   and the likelihood;
4. measurements of each detected planet, at its S/N = a_1,p √N_m / σ_m:
   fractional mass error sqrt((√2/(S/N))² + ((2/3) σ_Mbin/M_bin)²) (M_p ∝ M_bin^{2/3} at fixed
   a_1,p), orbit-normal error 10° × 20/(S/N) as a Fisher scatter of the normal, the binary's
   normal 0.5°, fractional period error 0.002 × 20/(S/N). With ``nodes_resolved = false`` both
   nodes are reported modulo 180°.
"""

import json
from pathlib import Path

import astropy.units as u
import jax
import jax.numpy as jnp
import numpy as np
from astropy.table import QTable

from .config import ModelConfig
from .forecast import survey_sigma_m
from .inclination import (
    kappa_from_sigma_deg,
    normal_angles,
    orbit_normal,
    sample_fisher_about,
    sample_isotropic,
)
from .io import write_table
from .likelihood import fiducial_params
from .massfunction import MassFunction, quantile
from .orbits import planet_signature_uas, snr
from .photometry import distance_modulus
from .population import draw_binaries, draw_distances
from .selection import Survey, compress, expected_yield, is_detected, mass_grid
from .selection import survey_mass_limits


def draw_mock(model: ModelConfig, key, truth: dict | None = None) -> dict:
    """Draw a mock catalogue; returns ``survey`` and ``detections`` QTables and ``truth``."""
    truth = dict(fiducial_params(model) if truth is None else truth)
    b, p, g, mk = model.binaries, model.planets, model.gaia, model.mock
    keys = jax.random.split(key, 12)
    n_exp_bin = b.density_pc3 * 4.0 / 3.0 * np.pi * mk.r_max_pc**3 * b.binary_fraction
    n_bin = int(jax.random.poisson(keys[0], n_exp_bin))
    bins = draw_binaries(keys[1], b, n_bin)
    d = draw_distances(keys[2], mk.r_max_pc, n_bin)
    gmag = bins["abs_g"] + distance_modulus(d)
    sig = survey_sigma_m(gmag, bins["vi"], g)
    cos_ib = jax.random.uniform(keys[3], (n_bin,), minval=-1.0, maxval=1.0)
    node_b = jax.random.uniform(keys[4], (n_bin,), maxval=2.0 * np.pi)
    survey = Survey(bins["m1"] + bins["m2"], bins["p_bin"], d, sig,
                    jnp.full(n_bin, float(g.n_meas)))
    m_lim, acc = survey_mass_limits(survey, period_ratio=p.period_ratio,
                                    snr_threshold=g.snr_threshold, duration_day=g.duration_day)
    # planets: Poisson(eta) per binary
    counts = np.asarray(jax.random.poisson(keys[5], truth["eta"], (n_bin,)))
    host = np.repeat(np.arange(n_bin), counts)
    n_pl = len(host)
    mf = MassFunction(truth["mass_slope"], p.mass_min_mj, truth["mass_max_mj"], p.mass_cap_mj,
                      p.mass_edge_slope)
    m_true = np.asarray(quantile(jax.random.uniform(keys[6], (n_pl,)), mf))
    i_b = np.arccos(np.asarray(cos_ib))
    z_b = orbit_normal(jnp.asarray(i_b[host]), jnp.asarray(np.asarray(node_b)[host]))
    n_fisher = sample_fisher_about(keys[7], z_b, kappa_from_sigma_deg(truth["sigma_phi_deg"]))
    iso = jax.random.uniform(keys[8], (n_pl,)) < p.isotropic_fraction
    n_p = jnp.where(iso[:, None], sample_isotropic(keys[9], (n_pl,)), n_fisher)
    phi_true = np.arccos(np.clip(np.asarray(jnp.sum(n_p * z_b, axis=-1)), -1.0, 1.0))
    det = np.asarray(is_detected(m_true, np.asarray(m_lim)[host], np.asarray(acc)[host]))
    h = host[det]
    nd = len(h)
    p_true = p.period_ratio * np.asarray(bins["p_bin"])[h]
    a1p = planet_signature_uas(np.asarray(survey.m_bin)[h], m_true[det], p_true,
                               np.asarray(d)[h])
    s_n = np.asarray(snr(a1p, np.asarray(sig)[h], g.n_meas))
    # measurements
    k_m, k_p, k_n, k_b = jax.random.split(keys[10], 4)
    frac = np.sqrt((mk.mass_frac_err_snr / s_n) ** 2 + (2.0 / 3.0 * mk.binary_mass_frac_err) ** 2)
    m_true_d = m_true[det]
    m_err = frac * m_true_d
    m_obs = m_true_d + m_err * np.asarray(jax.random.normal(k_m, (nd,)))
    p_err = mk.period_frac_err_at_snr20 * 20.0 / s_n * p_true
    p_obs = p_true + p_err * np.asarray(jax.random.normal(k_p, (nd,)))
    sig_n = mk.incl_err_deg_at_snr20 * 20.0 / s_n
    n_obs = sample_fisher_about(k_n, n_p[det], kappa_from_sigma_deg(sig_n))
    zb_obs = sample_fisher_about(k_b, z_b[det], kappa_from_sigma_deg(mk.binary_incl_err_deg))
    inc_p, node_p = (np.rad2deg(np.asarray(x)) for x in normal_angles(n_obs))
    inc_bo, node_bo = (np.rad2deg(np.asarray(x)) for x in normal_angles(zb_obs))
    if not mk.nodes_resolved:
        node_p, node_bo = np.mod(node_p, 180.0), np.mod(node_bo, 180.0)
    ids = np.array([f"B{i:06d}" for i in range(n_bin)])

    st = QTable()
    st["id"] = ids
    st["distance"] = np.asarray(d) * u.pc
    st["m1"] = np.asarray(bins["m1"]) * u.M_sun
    st["m2"] = np.asarray(bins["m2"]) * u.M_sun
    st["p_bin"] = np.asarray(bins["p_bin"]) * u.day
    st["gmag"] = np.asarray(gmag) * u.mag
    st["sigma_m"] = np.asarray(sig) * u.uas
    st["n_meas"] = np.full(n_bin, g.n_meas)
    st["inc_bin"] = np.rad2deg(i_b) * u.deg
    st["node_bin"] = np.rad2deg(np.asarray(node_b)) * u.deg
    dt = QTable()
    dt["id"] = np.array([f"P{i:05d}" for i in range(nd)])
    dt["host_id"] = ids[h]
    dt["mass"] = m_obs * u.M_jup
    dt["mass_err"] = m_err * u.M_jup
    dt["period"] = p_obs * u.day
    dt["period_err"] = p_err * u.day
    dt["inc_bin"] = inc_bo * u.deg
    dt["inc_bin_err"] = np.full(nd, mk.binary_incl_err_deg) * u.deg
    dt["node_bin"] = node_bo * u.deg
    dt["inc_planet"] = inc_p * u.deg
    dt["inc_planet_err"] = sig_n * u.deg
    dt["node_planet"] = node_p * u.deg
    dt["nodes_resolved"] = np.full(nd, mk.nodes_resolved)
    dt["snr"] = s_n

    cs = compress(m_lim, acc, mass_grid(p.mass_min_mj, p.mass_cap_mj))
    n_expected = float(expected_yield(cs, truth["eta"], mf)[0])
    truth_out = {
        "hyperparameters": {k: float(v) for k, v in truth.items()},
        "fixed": {"mass_min_mj": p.mass_min_mj, "mass_cap_mj": p.mass_cap_mj,
                  "mass_edge_slope": p.mass_edge_slope, "period_ratio": p.period_ratio,
                  "isotropic_fraction": p.isotropic_fraction},
        "model": model.source,
        "n_binaries": n_bin,
        "n_planets": n_pl,
        "n_detected": nd,
        "n_expected": n_expected,
        "detections": [
            {"id": str(dt["id"][i]), "host_id": str(ids[h[i]]), "mass_mj": float(m_true_d[i]),
             "period_day": float(p_true[i]), "phi_deg": float(np.rad2deg(phi_true[det][i])),
             "snr": float(s_n[i])}
            for i in range(nd)
        ],
    }
    return {"survey": st, "detections": dt, "truth": truth_out}


def write_mock(mock: dict, out_dir: str | Path) -> list[Path]:
    """Write ``survey.ecsv``, ``detections.ecsv`` and ``truth.json`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_table(mock["survey"], out / "survey.ecsv")
    write_table(mock["detections"], out / "detections.ecsv")
    (out / "truth.json").write_text(json.dumps(mock["truth"], indent=1))
    return [out / "survey.ecsv", out / "detections.ecsv", out / "truth.json"]


__all__ = ["draw_mock", "write_mock"]
