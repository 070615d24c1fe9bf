r"""Orbit solutions of epoch astrometry, source by source: what ``gaiacbp epochs fit`` reports.

For each source — its transits (t, ψ, f_AL, w, σ) and its host, masses M₁, M₂ [M☉] (M₂ = 0: a
single star; unknown masses allowed) — :func:`solve_sources`

1. fits the cascade (:func:`.fitting.fit_cascade`): χ²₅, χ²₁, χ²₂ of the five-parameter,
   one-orbit and two-orbit models. The planet's detection statistic is the Δχ² of adding its
   orbit to the best model without it: Δχ² = χ²₁ − χ²₂ for a binary (the first orbit is the
   binary's photocentre orbit), χ²₅ − χ²₁ for a single star.
2. sets the threshold from null data, a parametric bootstrap: ``n_null`` copies of the source's
   transits with

   .. math:: w^*_n = m_0(t_n, ψ_n, f_n) + σ_n ε_n,\qquad ε_n \sim N(0, 1),

   m₀ the fitted model without the planet (the one-orbit model for a binary; for a single star
   m₀ = 0 serves, since every model contains the five astrometric parameters and least squares
   projects them out of each χ² exactly), fitted by the same cascade. The threshold x with
   P(Δχ²_null > x) = ``fap`` (default :data:`SURVEY_FAP`, < 1 false detection in the fiducial
   200-pc survey) comes from the exponential tail of the nulls
   (:func:`.fitting.false_alarm_threshold`, tail fraction max(0.1, 12/n_null) so that at least
   12 nulls define the tail); detected ⇔ Δχ² > x.
3. gives errors from the Laplace approximation (:func:`.posterior.laplace_posterior`) of the
   model reported — two orbits for a binary with a detected planet, one orbit otherwise (the
   binary's, or a single star's planet): standard deviations of the draws inside the prior's
   support (the fitting prior: uniform in ln P, e and φ₀, flat Thiele–Innes constants).
4. turns the orbits into physics: the planet's mass from its reflex orbit, M_p³/(M_host + M_p)² =
   (a₀/ϖ)³/P² (:func:`.model.planet_mass_from_reflex`, ϖ the fitted parallax); without host masses
   the orbit stays in angular units (a₀ in mas). The mutual inclination of the two orbits has two
   candidates, the nodes being known modulo 180°:
   cos Φ = cos i_b cos i_p ± sin i_b sin i_p cos(Ω_b − Ω_p)
   (:func:`gaiacbp.population.inclination.mutual_inclination_candidates`).

Compiled shapes. The cascade compiles once per (chunk, padded length, trial-period grid). All
sources of a call are padded to one width, max(128, :func:`.fitting.padded_length` of the
longest), fitted in chunks of 32 (the last filled with copies), and the grid is built for the
data span rounded up to the length of a Gaia data window (:func:`snapped_span`: 1040 d ≥ DR3's
34 months, 2010 d ≥ DR4's 66 months — the nominal 5 years too —, 3830 d ≥ DR5's; longer spans to
the next 1000 d), so that every source of a release shares one grid and repeated commands
reuse the persistent compilation cache. The longest trial period is ``p_max_span`` (3) × that
span, so a planet whose period is somewhat longer than the data span is still fitted.

Units: mas, mas/yr, days (t from J2017.5), M☉ for the host, M_J for planets, degrees in the
summaries.
"""

from collections.abc import Sequence
from typing import NamedTuple

import jax
import numpy as np

from gaiacbp.population.inclination import mutual_inclination_candidates

from .epochs import Epochs
from .fitting import (
    CascadeResult,
    FitConfig,
    false_alarm_threshold,
    fit_cascade,
    orbit_solution,
    padded_length,
)
from .model import design_matrix, planet_mass_from_reflex
from .posterior import EpochData, laplace_posterior, mutual_inclinations

CHUNK = 32  # systems per compiled cascade call
MIN_WIDTH = 128  # transits per padded row at least (most DR4 sources have fewer)
MIN_TRANSITS = 14  # the two-orbit model has 13 linear parameters
# Gaia's data windows, rounded up [d]: DR3 2014-07-25 to 2017-05-28 (1038 d), DR4 to 2020-01-20
# (2005.5 d, astrometry.scanning.WINDOWS), DR5 to 2025-01-15 (3826.6 d)
SPAN_LADDER_DAY = (1040.0, 2010.0, 3830.0)
N_PARAMS = {"five_param": 5, "one_orbit": 12, "two_orbits": 19}
# The default false-alarm probability per source: the fiducial 200-pc survey (the packaged
# Sahlmann et al. 2015 model) has N_bin = 37,813 accessible binaries
# (``run_forecast(load_model()).n_bin_acc_total``), so 2.5e-6 per binary expects 0.09 false
# detections in the whole survey. On DR4's scanning law the threshold this gives is
# Δχ² ≈ 60 (benchmarks/README.md, ``bench_epochs.py``: 10⁴ planet-free binaries).
SURVEY_FAP = 2.5e-6


def snapped_span(span_day: float) -> float:
    """The span [d] the trial periods are built for: ``span_day`` rounded up to the next of
    :data:`SPAN_LADDER_DAY`, beyond them to the next multiple of 1000 d."""
    for rung in SPAN_LADDER_DAY:
        if span_day <= rung:
            return rung
    return 1000.0 * float(np.ceil(span_day / 1000.0))


class Solution(NamedTuple):
    """One source's result: ``summary`` (JSON-ready dict, the keys of ``gaiacbp epochs fit``)
    and the reported model for plotting: ``epochs`` (the source's valid transits), ``linear``
    (5 + 4k) and ``orbits`` ((P, e, T_peri) per orbit) with their ``labels``."""

    summary: dict
    epochs: Epochs | None
    linear: np.ndarray | None
    orbits: list
    labels: list


def _valid(e: Epochs) -> np.ndarray:
    return (np.isfinite(e.t) & np.isfinite(e.psi) & np.isfinite(e.parallax_factor)
            & np.isfinite(e.w) & np.isfinite(e.sigma) & (e.sigma > 0))


def _rows(epochs: Sequence[Epochs], width: int):
    n = len(epochs)
    t, psi, f, w = (np.zeros((n, width)) for _ in range(4))
    s = np.ones((n, width))
    mask = np.zeros((n, width), bool)
    for i, e in enumerate(epochs):
        k = len(e.t)
        t[i, :k], psi[i, :k], f[i, :k], w[i, :k], s[i, :k] = e.t, e.psi, e.parallax_factor, \
            e.w, e.sigma
        mask[i, :k] = True
    return t, psi, f, w, s, mask


def _fit(t, psi, f, w, s, mask, is_binary, span, config) -> CascadeResult:
    """The cascade on rows padded to a multiple of :data:`CHUNK` (one compiled shape)."""
    n = t.shape[0]
    idx = np.concatenate([np.arange(n), np.full(-n % CHUNK, n - 1)]).astype(int)
    res = fit_cascade(t[idx], psi[idx], f[idx], w[idx], s[idx], mask[idx],
                      is_binary=np.asarray(is_binary)[idx], config=config, span_day=span,
                      chunk_size=CHUNK, bucket=False)
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], res)


def _take(res: CascadeResult, j: int) -> CascadeResult:
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[j], res)


def _std(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.std(x)) if x.size > 1 else float("nan")


def _orbit_dict(sol, j, slot, post, keep):
    """Best-fit elements of orbit ``sol`` (row j) with Laplace errors from draw slot ``slot``."""
    d = {"period_day": float(sol.period_day[j]), "period_err_day": float("nan"),
         "ecc": float(sol.ecc[j]), "ecc_err": float("nan"), "a0_mas": float(sol.a_mas[j]),
         "a0_err_mas": float("nan"), "inc_deg": float(np.degrees(sol.inc[j])),
         "inc_err_deg": float("nan"), "node_deg": float(np.degrees(sol.node[j]))}
    if post is not None:
        d["period_err_day"] = _std(post.period_day[keep, slot])
        d["ecc_err"] = _std(post.ecc[keep, slot])
        d["a0_err_mas"] = _std(post.a_mas[keep, slot])
        d["inc_err_deg"] = float(np.degrees(_std(post.inc[keep, slot])))
    return d


def solve_sources(epochs: Sequence[Epochs], m1=np.nan, m2=np.nan, *, key,
                  source_ids: Sequence[int] | None = None, n_null: int = 64,
                  fap: float = SURVEY_FAP, threshold: float | None = None,
                  config: FitConfig | None = None, n_samples: int = 2000) -> list[Solution]:
    """Fit, threshold and summarise every source (module docstring).

    ``epochs`` one :class:`~gaiacbp.astrometry.epochs.Epochs` per source; ``m1``, ``m2`` [M☉]
    scalars or one per source (NaN: unknown; ``m2`` > 0 makes the source a binary, anything
    else a single star); ``key`` a JAX PRNG key (null data and Laplace draws); ``threshold`` a
    fixed Δχ² threshold instead of null fits (then ``n_null`` is ignored). Returns one
    :class:`Solution` per source, in order; sources with fewer than 14 valid transits are not
    fitted (their summary says so).
    """
    n_src = len(epochs)
    ids = list(range(n_src)) if source_ids is None else [int(i) for i in source_ids]
    m1 = np.broadcast_to(np.asarray(m1, float), (n_src,))
    m2 = np.broadcast_to(np.asarray(m2, float), (n_src,))
    is_bin = np.nan_to_num(m2, nan=0.0) > 0
    m_host = m1 + np.where(is_bin, m2, 0.0)  # NaN when unknown
    if threshold is None and n_null < 10:
        raise ValueError(f"n_null={n_null}: at least 10 null fits are needed for a threshold")
    clean = [Epochs(*(np.asarray(a, float)[_valid(e)] for a in e)) for e in epochs]
    n_obs = np.array([len(e.t) for e in clean])
    fit_idx = np.flatnonzero(n_obs >= MIN_TRANSITS)
    out: list[Solution | None] = [None] * n_src
    for i in np.flatnonzero(n_obs < MIN_TRANSITS):
        out[i] = Solution(_empty_summary(ids[i], n_obs[i], m1[i], m2[i], is_bin[i],
                                         f"only {n_obs[i]} transits with astrometry; at least "
                                         f"{MIN_TRANSITS} are needed: not fitted"),
                          None, None, [], [])
    if fit_idx.size == 0:
        return out
    fitted = [clean[i] for i in fit_idx]
    width = max(MIN_WIDTH, padded_length(int(n_obs[fit_idx].max())))
    span = snapped_span(max(float(e.t.max() - e.t.min()) for e in fitted))
    rows = _rows(fitted, width)
    t, psi, f, w, s, mask = rows
    isb = is_bin[fit_idx]
    res = _fit(*rows, isb, span, config)
    k_null, k_post = jax.random.split(key)
    # --- thresholds from null data
    if threshold is None:
        eps = np.asarray(jax.random.normal(k_null, (fit_idx.size, n_null, width)))
        w0 = np.zeros((fit_idx.size, width))
        for j in np.flatnonzero(isb):
            orb = [(res.one.period_day[j, 0], res.one.ecc[j, 0], res.one.t_peri_day[j, 0])]
            w0[j] = np.asarray(design_matrix(t[j], psi[j], f[j], orb)) @ res.one.linear[j]
        wn = np.where(mask[:, None], w0[:, None] + s[:, None] * eps, 0.0)

        def rep(a):
            return np.repeat(a, n_null, axis=0)

        null = _fit(rep(t), rep(psi), rep(f), wn.reshape(-1, width), rep(s), rep(mask),
                    rep(isb), span, config)
        null_d = null.delta_chi2_planet.reshape(fit_idx.size, n_null)
        tail = min(0.5, max(0.1, 12.0 / n_null))
        thresholds = [false_alarm_threshold(null_d[j], fap, tail_fraction=tail)
                      for j in range(fit_idx.size)]
        thr = np.array([th.value for th in thresholds])
        thr_err = np.array([th.error for th in thresholds])
    else:
        thr = np.full(fit_idx.size, float(threshold))
        thr_err = np.zeros(fit_idx.size)
    keys = jax.random.split(k_post, fit_idx.size)
    for j, i in enumerate(fit_idx):
        out[i] = _summarise(j, ids[i], res, rows, isb[j], m1[i], m2[i], m_host[i], span,
                            thr[j], thr_err[j], fap if threshold is None else None,
                            0 if threshold is not None else n_null, keys[j], config, n_samples)
    return out


def _empty_summary(sid, n, m1, m2, is_bin, note):
    return {"source_id": int(sid), "n_transits": int(n),
            "host": _host(m1, m2, is_bin), "chi2": None, "reduced_chi2": None,
            "best_model": None, "delta_chi2_orbit": None, "delta_chi2": None,
            "threshold_delta_chi2": None, "threshold_err": None, "fap": None, "n_null": 0,
            "detected": False, "astrometry": None, "binary": None, "planet": None,
            "phi_deg": None, "phi_err_deg": None, "notes": [note]}


def _host(m1, m2, is_bin):
    if not np.isfinite(m1):
        return None
    return {"m1_msun": float(m1), "m2_msun": float(m2) if is_bin else 0.0}


def _summarise(j, sid, res, rows, is_bin, m1, m2, m_host, span, thr, thr_err, fap, n_null,
               key, config, n_samples) -> Solution:
    t, psi, f, w, s, mask = (a[j] for a in rows)
    n = int(mask.sum())
    chi2 = {"five_param": float(res.five.chi2[j]), "one_orbit": float(res.one.chi2[j]),
            "two_orbits": float(res.two.chi2[j])}
    d_planet = float(res.delta_chi2_planet[j])
    detected = bool(d_planet > thr)
    notes = []
    if is_bin:
        best = "two_orbits" if detected else "one_orbit"
    else:
        best = "one_orbit" if detected else "five_param"
    fit = {"five_param": res.five, "one_orbit": res.one, "two_orbits": res.two}[best]
    n_orb = {"five_param": 0, "one_orbit": 1, "two_orbits": 2}[best]
    lin = np.asarray(fit.linear[j])
    cov = np.asarray(fit.linear_cov[j])
    orbits = [(float(fit.period_day[j, k]), float(fit.ecc[j, k]), float(fit.t_peri_day[j, k]))
              for k in range(n_orb)]
    labels = (["binary", "planet"] if is_bin else ["planet"])[:n_orb]
    # --- Laplace errors of the reported model
    post, keep = None, None
    if n_orb > 0:
        data = EpochData(t, psi, f, w, s, mask)
        two_orbit = bool(is_bin and detected)
        post = laplace_posterior(data, _take(res, j), is_binary=two_orbit,
                                 m_bin=float(m_host) if np.isfinite(m_host) else 1.0, key=key,
                                 n_samples=n_samples, config=config, span_day=span)
        keep = np.isfinite(post.log_weight)
        if not bool(post.hessian_ok):
            notes.append("the Hessian at the best fit is not positive definite: the errors "
                         "are unreliable")
    binary = planet = phi = phi_err = None
    if is_bin:
        if detected:
            sol, k, slot = orbit_solution(res.two, 0), j, 0
        else:
            sol, k, slot = orbit_solution(res.one, 0), j, 1
        binary = _orbit_dict(sol, k, slot, post, keep)
        if not detected:
            notes.append(f"one orbit (P = {binary['period_day']:.4g} d): the binary's "
                         "photocentre orbit — or, for near-twins (flux ratio ≈ mass ratio), "
                         "the planet's; delta_chi2_orbit is its significance")
    if detected:
        sol = orbit_solution(res.two, 1) if is_bin else orbit_solution(res.one, 0)
        planet = _orbit_dict(sol, j, 1, post, keep)
        plx = float(lin[2])
        if np.isfinite(m_host):
            planet["mass_mj"] = float(planet_mass_from_reflex(planet["a0_mas"], plx,
                                                              planet["period_day"], m_host))
            planet["mass_err_mj"] = _std(post.mass_mj[keep])
            if plx <= 0:
                notes.append("the fitted parallax is not positive: no mass")
                planet["mass_mj"] = planet["mass_err_mj"] = float("nan")
        else:
            planet["mass_mj"] = planet["mass_err_mj"] = float("nan")
            notes.append("no host masses: the orbit in angular units (a0_mas); give "
                         "--m1/--m2 or --hosts for the planet's mass")
        if planet["period_day"] > float(t[mask].max() - t[mask].min()):
            notes.append("the planet's period exceeds the data span: period, a0 and mass are "
                         "only loosely constrained")
        if binary is not None:
            cands = np.degrees(np.asarray(mutual_inclination_candidates(
                np.radians(binary["inc_deg"]), np.radians(binary["node_deg"]),
                np.radians(planet["inc_deg"]), np.radians(planet["node_deg"]))))
            p1, p2 = (np.degrees(x[keep]) for x in mutual_inclinations(post))
            errs = np.array([_std(p1), _std(p2)])
            med = np.array([np.median(p1), np.median(p2)])
            phi = sorted(float(c) for c in cands)
            phi_err = [float(e) for e in errs[np.argsort(med)]]
    summary = {
        "source_id": int(sid), "n_transits": n, "host": _host(m1, m2, is_bin),
        "chi2": chi2,
        "reduced_chi2": chi2[best] / max(n - N_PARAMS[best], 1), "best_model": best,
        "delta_chi2_orbit": float(res.delta_chi2_orbit[j]), "delta_chi2": d_planet,
        "threshold_delta_chi2": float(thr), "threshold_err": float(thr_err), "fap": fap,
        "n_null": int(n_null), "detected": detected,
        "astrometry": {"parallax_mas": float(lin[2]),
                       "parallax_err_mas": float(np.sqrt(cov[2, 2])),
                       "pmra_mas_yr": float(lin[3]), "pmdec_mas_yr": float(lin[4])},
        "binary": binary, "planet": planet, "phi_deg": phi, "phi_err_deg": phi_err,
        "notes": notes,
    }
    return Solution(summary, Epochs(t[mask], psi[mask], f[mask], w[mask], s[mask]), lin, orbits,
                    labels)


__all__ = ["CHUNK", "MIN_TRANSITS", "SURVEY_FAP", "Solution", "snapped_span", "solve_sources"]
