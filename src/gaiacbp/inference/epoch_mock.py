r"""Epoch-level mock catalogues: the detection list is what fits of Gaia's transits find.

:func:`draw_epoch_mock` draws the mock survey of :func:`gaiacbp.inference.mock.draw_survey` and
gives each binary a planet with probability η (mass from the mass function at the true Λ, the
whole of it; P_p = k P_bin; orbit normal Fisher-distributed about the binary's with σ_Φ, or
isotropic for the isotropic fraction; circular). Then, transit by transit:

* every planet-hosting binary whose planet the fitter can reach (P_p ≤ ``p_max_span`` T, the
  longest trial period of :func:`gaiacbp.astrometry.fitting.frequency_grid`; the others cannot
  be detected and are not fitted), and a random fraction ``null_fraction`` of the planet-free
  binaries, get a sky position (isotropic), transits from the scanning law over the mission's
  window (with the DR4 fraction of lost transits), noisy abscissae with the survey's σ_m per
  transit and the cascade fit: the path of the injection–recovery batches
  (:func:`gaiacbp.astrometry.observe.observe`, :func:`gaiacbp.astrometry.observe.search`);
* a source is detected by the rule of the P_det table (:func:`gaiacbp.astrometry.injection.
  recovered`): the two-orbit model above the Δχ² ``threshold`` and its inner orbit at the
  binary's known period (within 25 %); its outer orbit is the planet candidate — a planet at an
  alias period, or a false alarm of a planet-free binary, enters the list as the survey would
  see it;
* each detection gets posterior samples from the Laplace approximation of its two-orbit fit
  (:func:`gaiacbp.astrometry.posterior.laplace_posterior`, the host's mass with the mock's
  fractional error ``mock.binary_mass_frac_err``) **conditional on the planet's period at
  k × the fitted binary period**, as the population model has it, resampled to the
  catalogue's sample format (:func:`gaiacbp.survey.detections.detection_table`: mass, Φ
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

``keep_epochs``: the simulated transits of every fitted source are returned as a user of Gaia
would have them (:func:`epoch_outputs`): one bulk table of DR4 epoch astrometry in the
archive's format (:func:`gaiacbp.astrometry.epochs.archive_table`, per-CCD cells that combine
back into the simulated transits; its CCD draws from ``fold_in(k_sim, 1)``, so the rest of the
mock does not change) and the host table of those sources (:func:`hosts_table`), so that the
same mock can be refitted from files.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
from astropy.table import QTable, Table

from gaiacbp.astrometry.detection import snapped_span
from gaiacbp.astrometry.epochs import EpochBatch
from gaiacbp.astrometry.fitting import FitConfig, take_systems
from gaiacbp.astrometry.injection import recovered
from gaiacbp.astrometry.model import CircumbinarySystem
from gaiacbp.astrometry.observe import FIT_CHUNK, Observation, Search, observe, search
from gaiacbp.astrometry.posterior import laplace_posterior
from gaiacbp.astrometry.scanning import DR4_LOSS_FRACTION, WINDOWS
from gaiacbp.config import ModelConfig, fiducial_params
from gaiacbp.population.inclination import (
    kappa_from_sigma_deg,
    normal_angles,
    orbit_normal,
    sample_fisher_about,
    sample_isotropic,
)
from gaiacbp.population.massfunction import at_hyperparameters, quantile
from gaiacbp.survey.detections import LAPLACE_OVERSAMPLING, detection_table
from gaiacbp.yields.pdet import detection_model
from gaiacbp.yields.selection import detection_levels

from .catalogue import survey_table
from .mock import draw_survey, truth_model


def _planets(key, arrays: dict, params: dict, model: ModelConfig) -> dict:
    """Which binaries host a planet, and its true mass, period and orbit normal."""
    n = len(arrays["m1"])
    ks = jax.random.split(key, 5)
    mf = at_hyperparameters(model.planets.mass_function(), params)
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


def _sky_positions(key, n: int):
    """Isotropic sky positions (ra, dec) [deg] of ``n`` binaries."""
    ra = np.asarray(jax.random.uniform(key, (n,), minval=0.0, maxval=360.0))
    dec = np.degrees(np.arcsin(np.asarray(jax.random.uniform(jax.random.fold_in(key, 1), (n,),
                                                             minval=-1.0, maxval=1.0))))
    return ra, dec


def _fitted_systems(arrays: dict, pl: dict, rows) -> CircumbinarySystem:
    """The survey binaries ``rows`` with their planets (circular), as simulated."""
    a = {k: jnp.asarray(v[rows]) for k, v in arrays.items()}
    return CircumbinarySystem(
        m1=a["m1"], m2=a["m2"], p_bin=a["p_bin"], e_bin=a["e_bin"], inc_bin=a["inc_bin"],
        node_bin=a["node_bin"], m_planet_mj=jnp.asarray(pl["mass"][rows]),
        p_planet=jnp.asarray(pl["period"][rows]), e_planet=jnp.zeros(len(rows)),
        inc_planet=jnp.asarray(pl["inc"][rows]), node_planet=jnp.asarray(pl["node"][rows]),
        distance=a["distance"], gmag=a["gmag"], pmra=jnp.zeros(len(rows)),
        pmdec=jnp.zeros(len(rows)))


def _posterior_detections(key_post, key_tab, obs: Observation, found: Search, det_rows,
                          host_rows, arrays: dict, ids, model: ModelConfig, *, span: float,
                          n_samples: int):
    """The detection table of the detected systems ``det_rows`` (indices into the observed
    batch; ``host_rows`` their survey rows): conditional Laplace posteriors (module docstring)
    resampled to ``n_samples`` per detection, those outside the mass support removed. Returns
    (table, kept: a mask over ``det_rows``, the removed hosts' ids)."""
    fit_index = {r: i for i, r in enumerate(found.rows)}
    res_d = take_systems(found.result, [fit_index[r] for r in det_rows])
    e = obs.epochs
    data = EpochBatch(*(np.asarray(x)[det_rows] for x in e))
    m_bin = np.asarray(arrays["m1"] + arrays["m2"])[host_rows]
    p_fix = model.planets.period_ratio * np.asarray(res_d.two.period_day)[:, 0]
    post = laplace_posterior(data, res_d, is_binary=True, m_bin=m_bin,
                             m_bin_err=model.mock.binary_mass_frac_err * m_bin, key=key_post,
                             span_day=span, planet_period_day=p_fix,
                             n_samples=LAPLACE_OVERSAMPLING * n_samples, chunk_size=None)
    detections = detection_table(post, ids[host_rows], key=key_tab, n_samples=n_samples)
    inside = _within_support(detections, arrays, host_rows, model)
    rejected = [str(h) for h in np.asarray(detections["host_id"])[~inside]]
    return detections[inside], inside, rejected


def draw_epoch_mock(model: ModelConfig, key, *, threshold: float, null_fraction: float = 0.1,
                    n_samples: int = 1000, truth: dict | None = None, keep_epochs: bool = False,
                    progress: bool = False) -> dict:
    """An epoch-level mock catalogue (module docstring).

    Parameters
    ----------
    model : ModelConfig
        The forward model (fixed period ratio); its ``mock`` section sets the survey.
    key : jax.Array
        PRNG key: every draw of the mock comes from it.
    threshold : float
        Detection threshold on the Δχ² of the second orbit.
    null_fraction : float
        Fraction of the planet-free binaries that are simulated and fitted (false alarms).
    n_samples : int
        Posterior samples per detection.
    truth : dict, optional
        The true hyperparameters (default: the model's fiducial ones).
    keep_epochs : bool
        Also return the simulated transits of every fitted source (:func:`epoch_outputs`).
    progress : bool
        Show the cascade's progress bar.

    Returns
    -------
    dict
        ``survey`` and ``detections`` QTables (the formats of
        :func:`gaiacbp.inference.mock.draw_mock`, the detections with posterior samples),
        ``truth`` (a dict) and, with ``keep_epochs``, ``epochs`` (the DR4 archive-format
        table), ``transits`` ({source_id: Epochs}) and ``hosts`` (:func:`hosts_table`).
    """
    if model.planets.has_period_law:
        raise ValueError("epoch-level mocks place planets at the fixed planets.period_ratio")
    if not 0.0 <= null_fraction <= 1.0:
        raise ValueError(f"null_fraction = {null_fraction}: expected a fraction in [0, 1]")
    params = dict(fiducial_params(model) if truth is None else truth)
    k_s, k_p, k_null, k_sky, k_loss, k_sim, k_post, k_tab = jax.random.split(key, 8)
    arrays = draw_survey(model, k_s)
    n = len(arrays["m1"])
    pl = _planets(k_p, arrays, params, model)
    window = model.gaia.mission if model.gaia.mission in WINDOWS else "nominal"
    start, end = WINDOWS[window]
    span = snapped_span(end - start)
    reachable = pl["period"] <= FitConfig().p_max_span * span
    nulls = ~pl["host"] & (np.asarray(jax.random.uniform(k_null, (n,))) < null_fraction)
    rows = np.flatnonzero((pl["host"] & reachable) | nulls)
    ra, dec = _sky_positions(k_sky, n)
    obs = observe(k_loss, k_sim, _fitted_systems(arrays, pl, rows), ra[rows], dec[rows],
                  window=window, loss_fraction=DR4_LOSS_FRACTION,
                  sigma_m_uas=np.asarray(arrays["sigma_m"])[rows])
    found = search(obs.epochs, span_day=span, chunk_size=FIT_CHUNK, progress=progress)
    stats = {"dchi2_second": np.full(len(rows), np.nan), "p_inner": np.full(len(rows), np.nan),
             "p_bin": arrays["p_bin"][rows]}
    if found.result is not None:
        stats["dchi2_second"][found.rows] = found.result.delta_chi2_second
        stats["p_inner"][found.rows] = found.result.two.period_day[:, 0]
    found_mask = recovered(stats, threshold)
    det_rows = np.flatnonzero(found_mask)  # indices into rows
    survey = survey_table(arrays)
    ids = np.asarray(survey["id"])
    if det_rows.size:
        detections, inside, rejected = _posterior_detections(
            k_post, k_tab, obs, found, det_rows, rows[det_rows], arrays, ids, model, span=span,
            n_samples=n_samples)
        det_rows = det_rows[inside]
    else:
        detections, rejected = QTable(), []
    out = {"survey": survey, "detections": detections,
           "truth": _truth_record(model, params, pl, rows, det_rows, found_mask, nulls,
                                  reachable, ids, rejected, threshold=threshold,
                                  null_fraction=null_fraction)}
    if keep_epochs:
        out.update(epoch_outputs(jax.random.fold_in(k_sim, 1), obs, rows, arrays, ra, dec,
                                 mass_frac_err=model.mock.binary_mass_frac_err))
    return out


def _truth_record(model, params, pl, rows, det_rows, found, nulls, reachable, ids, rejected, *,
                  threshold, null_fraction) -> dict:
    """The mock's ``truth``: the true hyperparameters, the model, the counts and the detected
    systems' true planets."""
    n = len(pl["host"])
    hosts_all = int(pl["host"].sum())
    n_null_fit = int(nulls.sum())
    false = found & ~pl["host"][rows]
    true_rows = rows[det_rows]
    return {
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


def epoch_outputs(key, obs: Observation, rows, arrays: dict, ra, dec, *,
                  mass_frac_err: float = 0.0) -> dict:
    """The fitted sources' epochs as files would hold them (source_id = the survey row: id
    B000123 → 123): ``transits`` {source_id: :class:`~gaiacbp.astrometry.epochs.Epochs`}, as
    simulated; ``epochs``, those as one DR4 archive-format table (``key`` draws its CCDs,
    :func:`gaiacbp.astrometry.epochs.archive_table`); ``hosts`` (:func:`hosts_table`).
    ``rows``: the survey rows of the observed batch ``obs``; ``ra``, ``dec`` [deg] by row."""
    from gaiacbp.astrometry.epochs import archive_table

    w, sigma = obs.epochs.w, obs.epochs.sigma
    src = [int(r) for r in rows]
    transits = {s: e._replace(w=np.asarray(w[i, :len(e.t)], np.float64),
                              sigma=np.full(len(e.t), float(sigma[i, 0])))
                for i, (s, e) in enumerate(zip(src, obs.sources, strict=True))}
    positions = {s: (float(ra[s]), float(dec[s])) for s in src}
    gmag = {s: float(arrays["gmag"][s]) for s in src}
    return {"transits": transits,
            "epochs": archive_table(transits, positions, key=key, g_mag=gmag),
            "hosts": hosts_table(arrays, rows, mass_frac_err=mass_frac_err)}


def hosts_table(arrays: dict, rows, *, mass_frac_err: float = 0.0) -> Table:
    """The host table a user of the mock's epoch files would have, one row per source
    (``source_id`` = the survey row): ``m1``, ``m2`` [M☉], ``distance_pc`` [pc], ``gmag``
    [mag], and the binary orbit ``p_bin_day`` [d], ``e_bin`` where it is known — for every
    binary (m2 > 0), masked otherwise: the mock's survey is a list of known binaries, and its
    detection rule (:func:`gaiacbp.astrometry.injection.recovered`) takes the inner orbit at
    the binary's known period; ``m_bin_err`` [M☉], the error of the total mass the mock's
    posteriors carry (``mass_frac_err`` × (m1 + m2)). The columns ``gaiacbp epochs fit
    --hosts`` and ``gaiacbp search --hosts`` read."""
    import astropy.units as u
    from astropy.table import Column, MaskedColumn

    r = np.asarray(rows, dtype=np.int64)
    a = {k: np.asarray(arrays[k], dtype=np.float64)[r]
         for k in ("m1", "m2", "distance", "gmag", "p_bin", "e_bin")}
    unknown = ~(a["m2"] > 0)
    t = Table()
    t["source_id"] = Column(r)
    t["m1"] = Column(a["m1"], unit=u.M_sun)
    t["m2"] = Column(a["m2"], unit=u.M_sun)
    t["distance_pc"] = Column(a["distance"], unit=u.pc)
    t["gmag"] = Column(a["gmag"], unit=u.mag)
    t["p_bin_day"] = MaskedColumn(a["p_bin"], mask=unknown, unit=u.day)
    t["e_bin"] = MaskedColumn(a["e_bin"], mask=unknown)
    t["m_bin_err"] = Column(mass_frac_err * (a["m1"] + a["m2"]), unit=u.M_sun)
    return t


__all__ = ["draw_epoch_mock", "epoch_outputs", "hosts_table"]
