r"""Epoch-level mock catalogues: the detection list is what fits of Gaia's transits find.

:func:`draw_epoch_mock` draws the mock survey of :func:`gaiacbp.inference.mock.draw_survey` and
gives each binary a planet with probability η (mass from the mass function at the true Λ, the
whole of it; P_p = k P_bin; orbit normal Fisher-distributed about the binary's with σ_Φ, or
isotropic for the isotropic fraction; circular). Then, transit by transit:

* every planet-hosting binary whose planet the fitter can reach (P_p ≤ ``p_max_span`` T, the
  longest trial period of :func:`gaiacbp.astrometry.fitting.frequency_grid`; the others cannot
  be detected and are not fitted), and a random fraction ``null_fraction`` of the planet-free
  binaries, get a sky position (isotropic), transits from the scanning law over the mission's
  window (:func:`gaiacbp.astrometry.scanning.transits`, with the DR4 fraction of lost transits),
  noisy abscissae with the survey's σ_m per transit (:mod:`gaiacbp.astrometry.simulate`) and the
  cascade fit (:func:`gaiacbp.astrometry.fitting.fit_cascade`);
* a source is detected by the rule of the P_det table (:func:`gaiacbp.astrometry.injection.
  recovered`): the two-orbit model above the Δχ² ``threshold`` and its inner orbit at the
  binary's known period (within 25 %); its outer orbit is the planet candidate — a planet at an
  alias period, or a false alarm of a planet-free binary, enters the list as the survey would
  see it;
* each detection gets posterior samples from the Laplace approximation of its two-orbit fit
  (:func:`gaiacbp.astrometry.posterior.laplace_posterior`, the host's mass with the mock's
  fractional error ``mock.binary_mass_frac_err``) **conditional on the planet's period at
  k × the fitted binary period**, as the population model has it, resampled to the
  catalogue's sample format (:func:`gaiacbp.astrometry.posterior.detection_table`: mass, Φ
  (either node candidate) and period samples under the interim prior; the period samples are
  then that one value; :data:`LAPLACE_OVERSAMPLING` Laplace draws per sample).

Why conditional: the per-detection term of the fixed-k likelihood is p(data | M, Φ, P = k P_bin).
The marginal posterior over P under the fitting prior (uniform in ln P up to 3 T) answers a
different population model, and the two differ where the data do not fix the period: orbits
longer than the span, fitted from part of an arc, where mass and period trade along it. On 40
such detections of a 100-pc mock (P_p = 1–4 T) the marginal Laplace masses were low by a
median of 11 % and covered their 90 % intervals at 0.65; the conditional ones are low by 0.5 %
and cover at 0.90 (50 %: 0.65).

A detection whose mass samples all lie outside the population's support (above M_cap: a brown
dwarf or a star as far as the fit can tell, mostly long-period orbits fitted from part of an
orbit) leaves the list, as a planet survey's mass cut would; the truth counts them
(``n_rejected``). This cut is on measured masses and not part of P_det.

False alarms: the fitted fraction f of the planet-free binaries contributes its detections as
they come; the expected number over all of them, (false alarms in the subsample)/f, is reported
in the truth (``n_false_expected``). At the survey's false-alarm probability (2.5e-6 per binary)
it is ≪ 1 for surveys within 200 pc.

``keep_epochs``: the simulated transits of every fitted source are returned as an epoch table
(:func:`gaiacbp.astrometry.epochs.epochs_table`), so that the same mock can be refitted.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
from astropy.table import QTable

from gaiacbp.astrometry.detection import MIN_TRANSITS, snapped_span
from gaiacbp.astrometry.epochs import pad_epochs
from gaiacbp.astrometry.fitting import FitConfig, fit_cascade
from gaiacbp.astrometry.injection import FIT_CHUNK, recovered
from gaiacbp.astrometry.model import CircumbinarySystem
from gaiacbp.astrometry.posterior import EpochData, detection_table, laplace_posterior
from gaiacbp.astrometry.scanning import DR4_LOSS_FRACTION, WINDOWS, split_transits, transits
from gaiacbp.astrometry.simulate import simulate_along_scan
from gaiacbp.config import ModelConfig
from gaiacbp.population.inclination import (
    kappa_from_sigma_deg,
    normal_angles,
    orbit_normal,
    sample_fisher_about,
    sample_isotropic,
)
from gaiacbp.population.massfunction import quantile
from gaiacbp.yields.pdet import detection_model
from gaiacbp.yields.selection import detection_levels

from .likelihood import fiducial_params, fixed_population, mass_function
from .mock import draw_survey, survey_table, truth_model

# Laplace draws per catalogue sample: the catalogue's equal-weight samples are resampled from
# draws weighted by the interim prior, so that most of them are distinct
LAPLACE_OVERSAMPLING = 4


def _planets(key, arrays: dict, params: dict, model: ModelConfig) -> dict:
    """Which binaries host a planet, and its true mass, period and orbit normal."""
    n = len(arrays["m1"])
    ks = jax.random.split(key, 5)
    mf = mass_function(params, fixed_population(model))
    host = np.asarray(jax.random.uniform(ks[0], (n,)) < params["eta"])
    mass = np.asarray(quantile(jax.random.uniform(ks[1], (n,)), mf))
    z_b = orbit_normal(jnp.asarray(arrays["inc_bin"]), jnp.asarray(arrays["node_bin"]))
    n_f = sample_fisher_about(ks[2], z_b, kappa_from_sigma_deg(params["sigma_phi_deg"]))
    iso = jax.random.uniform(ks[3], (n,)) < model.planets.isotropic_fraction
    n_p = jnp.where(iso[:, None], sample_isotropic(ks[4], (n,)), n_f)
    inc_p, node_p = (np.asarray(v) for v in normal_angles(n_p))
    phi = np.arccos(np.clip(np.sum(np.asarray(n_p) * np.asarray(z_b), -1), -1.0, 1.0))
    return {"host": host, "mass": np.where(host, mass, 0.0), "inc": inc_p, "node": node_p,
            "phi": phi, "period": model.planets.period_ratio * arrays["p_bin"]}


def _within_support(detections, arrays: dict, host_rows, model: ModelConfig) -> np.ndarray:
    """Detections with at least one mass sample inside the population's support, [max(M_lim
    at the lowest S/N level, M_min), M_cap] (the likelihood's condition)."""
    p = model.planets
    a = {k: np.asarray(v)[host_rows] for k, v in arrays.items()}
    lv = detection_levels(a["m1"] + a["m2"], a["p_bin"], a["distance"], a["sigma_m"],
                          a["n_meas"], period_ratio=p.period_ratio,
                          detection=detection_model(model))
    lo = np.maximum(np.asarray(lv.m_lim[0]), p.mass_min_mj)[:, None]
    ms = np.asarray(getattr(detections["mass_samples"], "value", detections["mass_samples"]))
    return np.any((ms >= lo) & (ms <= p.mass_cap_mj), axis=1)


def draw_epoch_mock(model: ModelConfig, key, *, threshold: float, null_fraction: float = 0.1,
                    n_samples: int = 1000, truth: dict | None = None, keep_epochs: bool = False,
                    progress: bool = False) -> dict:
    """An epoch-level mock catalogue (module docstring): ``survey`` and ``detections`` QTables
    (the formats of :func:`gaiacbp.inference.mock.draw_mock`, the detections with posterior
    samples), ``truth`` (a dict) and, with ``keep_epochs``, ``epochs`` (a table)."""
    if model.planets.has_period_law:
        raise ValueError("epoch-level mocks place planets at the fixed planets.period_ratio")
    if not 0.0 <= null_fraction <= 1.0:
        raise ValueError(f"null_fraction = {null_fraction}: expected a fraction in [0, 1]")
    params = dict(fiducial_params(model) if truth is None else truth)
    g, mk = model.gaia, model.mock
    k_s, k_p, k_null, k_sky, k_loss, k_sim, k_post, k_tab = jax.random.split(key, 8)
    arrays = draw_survey(model, k_s)
    n = len(arrays["m1"])
    pl = _planets(k_p, arrays, params, model)
    window = g.mission if g.mission in WINDOWS else "nominal"
    start, end = WINDOWS[window]
    span = snapped_span(end - start)
    reachable = pl["period"] <= FitConfig().p_max_span * span
    nulls = ~pl["host"] & (np.asarray(jax.random.uniform(k_null, (n,))) < null_fraction)
    rows = np.flatnonzero((pl["host"] & reachable) | nulls)
    ra = np.asarray(jax.random.uniform(k_sky, (n,), minval=0.0, maxval=360.0))
    dec = np.degrees(np.arcsin(np.asarray(jax.random.uniform(jax.random.fold_in(k_sky, 1), (n,),
                                                             minval=-1.0, maxval=1.0))))
    tr = transits(ra[rows], dec[rows], window=window, loss_fraction=DR4_LOSS_FRACTION,
                  key=k_loss)
    epochs = split_transits(tr, len(rows))
    batch = pad_epochs(epochs)
    t, psi, f, mask = batch.t, batch.psi, batch.parallax_factor, batch.mask
    a = {k: jnp.asarray(v[rows]) for k, v in arrays.items()}
    system = CircumbinarySystem(
        m1=a["m1"], m2=a["m2"], p_bin=a["p_bin"], e_bin=a["e_bin"], inc_bin=a["inc_bin"],
        node_bin=a["node_bin"], m_planet_mj=jnp.asarray(pl["mass"][rows]),
        p_planet=jnp.asarray(pl["period"][rows]), e_planet=jnp.zeros(len(rows)),
        inc_planet=jnp.asarray(pl["inc"][rows]), node_planet=jnp.asarray(pl["node"][rows]),
        distance=a["distance"], gmag=a["gmag"], pmra=jnp.zeros(len(rows)),
        pmdec=jnp.zeros(len(rows)))
    sigma = np.asarray(arrays["sigma_m"])[rows] / 1000.0
    sim = simulate_along_scan(k_sim, system, t, psi, f, sigma_mas=jnp.asarray(sigma)[:, None])
    w = np.asarray(sim.w)
    n_obs = mask.sum(1)
    fit_ok = n_obs >= MIN_TRANSITS
    stats = {"dchi2_second": np.full(len(rows), np.nan), "p_inner": np.full(len(rows), np.nan),
             "p_bin": arrays["p_bin"][rows]}
    res = None
    if fit_ok.any():
        ok = np.flatnonzero(fit_ok)
        res = fit_cascade(t[ok], psi[ok], f[ok], w[ok], np.broadcast_to(sigma[ok, None],
                                                                         t[ok].shape),
                          mask[ok], is_binary=True, span_day=span, chunk_size=FIT_CHUNK,
                          progress=progress)
        stats["dchi2_second"][ok] = res.delta_chi2_second
        stats["p_inner"][ok] = res.two.period_day[:, 0]
    found = recovered(stats, threshold)
    det_rows = np.flatnonzero(found)  # indices into rows
    survey = survey_table(arrays)
    ids = np.asarray(survey["id"])
    if det_rows.size:
        ok_index = {r: i for i, r in enumerate(np.flatnonzero(fit_ok))}
        sub = [ok_index[r] for r in det_rows]
        res_d = type(res)(*(type(x)(*(np.asarray(y)[sub] for y in x)) if hasattr(x, "_fields")
                            else np.asarray(x)[sub] for x in res))
        data = EpochData(t[det_rows], psi[det_rows], f[det_rows], w[det_rows],
                         np.broadcast_to(sigma[det_rows, None], t[det_rows].shape),
                         mask[det_rows])
        m_bin = np.asarray(arrays["m1"] + arrays["m2"])[rows[det_rows]]
        n_draws = LAPLACE_OVERSAMPLING * n_samples
        p_fix = model.planets.period_ratio * np.asarray(res_d.two.period_day)[:, 0]
        post = laplace_posterior(data, res_d, is_binary=True, m_bin=m_bin,
                                 m_bin_err=mk.binary_mass_frac_err * m_bin, key=k_post,
                                 span_day=span, planet_period_day=p_fix,
                                 n_samples=n_draws, chunk_size=None)
        detections = detection_table(post, ids[rows[det_rows]], key=k_tab, n_samples=n_samples)
        inside = _within_support(detections, arrays, rows[det_rows], model)
        rejected = [str(h) for h in np.asarray(detections["host_id"])[~inside]]
        detections = detections[inside]
        det_rows = det_rows[inside]
    else:
        detections, rejected = QTable(), []
    hosts_all = int(pl["host"].sum())
    n_null_fit = int(nulls.sum())
    false = found & ~pl["host"][rows]
    true_rows = rows[det_rows]
    out_truth = {
        "hyperparameters": {k: float(v) for k, v in params.items()},
        **truth_model(model), "level": "epochs", "threshold_dchi2": float(threshold),
        "null_fraction": null_fraction, "n_binaries": n, "n_planets": hosts_all,
        "n_fitted_hosts": int((pl["host"] & reachable).sum()), "n_fitted_nulls": n_null_fit,
        "n_detected": int(found.sum()), "n_false": int(false.sum()),
        "n_rejected": len(rejected), "rejected_host_ids": rejected,
        "n_false_expected": (float(false.sum()) / null_fraction if null_fraction > 0
                             else math.nan),
        "planets": [{"host_id": str(ids[r]), "is_planet": bool(pl["host"][r]),
                     "mass_mj": float(pl["mass"][r]), "period_day": float(pl["period"][r]),
                     "phi_deg": float(np.rad2deg(pl["phi"][r]))} for r in true_rows],
    }
    out = {"survey": survey, "detections": detections, "truth": out_truth}
    if keep_epochs:
        from gaiacbp.astrometry.epochs import epochs_table

        src = [int(r) for r in rows]  # source_id = the survey row (id B000123 → 123)
        out["epochs"] = epochs_table(
            {s: e._replace(w=w[i, :len(e.t)], sigma=np.full(len(e.t), sigma[i]))
             for i, (s, e) in enumerate(zip(src, epochs, strict=True))},
            {s: (float(ra[s]), float(dec[s])) for s in src})
    return out


__all__ = ["draw_epoch_mock"]
