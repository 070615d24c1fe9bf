r"""Building the detection-probability table P_det(S/N, P_p/T) by injection–recovery.

:func:`build_pdet_table` runs an injection campaign (:mod:`gaiacbp.astrometry.injection` on
:mod:`gaiacbp.campaign`) over the model file's binary population, mission and precision model:
``injections`` planets on a grid log-uniform in the analytic S/N and in x = P_p/T, and ``nulls``
planet-free binaries (at the population's own periods) whose statistic under the detection rule
(a spurious orbit shorter than the binary's leaves the inner orbit elsewhere and is not a planet
candidate: the fraction f of the nulls whose inner orbit is at the binary's period, and the
Δχ² of their second orbit) set the detection threshold x at the false-alarm probability
``fap`` = f P(Δχ² > x | inner orbit at P_bin) (the tail of
:func:`gaiacbp.astrometry.fitting.false_alarm_threshold`; default
:data:`gaiacbp.astrometry.detection.SURVEY_FAP`, < 1 false detection in the fiducial 200-pc
survey), unless a ``threshold`` is given.

**The smooth, monotone function.** In each of ``n_x`` bins of ln x the recovered fraction is
fitted by maximum likelihood (binomial, unbinned in S/N) with a logistic curve in ln S/N,

.. math:: P_{det}(s) = \frac{ε}{1 + \exp[−(\ln s − \ln s_{50})/w]},

monotone in S/N by construction, with a plateau ε ≤ 1 (aliases of the scanning law and periods
beyond the time span keep some bright planets unfound) and its own S/N at half plateau s₅₀ and
width w per x bin. The table holds P_det on ``n_snr`` S/N levels (log-spaced over the injected
range; the value of level b is the curve at the geometric middle of [s_b, s_b+1), the last level
extends to S/N → ∞, and P_det = 0 below the lowest) at the x-bin centres, between which the
selection interpolates linearly in ln x; P_det = 0 beyond the largest injected x. The ECSV table
carries its provenance (model, mission, seed, injections, nulls, threshold and FAP, the fitted
curves and the binned counts) in its meta.

The table is read by :mod:`gaiacbp.yields.pdet`.
"""

import math
from pathlib import Path

import numpy as np
from astropy.table import Table

from gaiacbp.astrometry.detection import SURVEY_FAP
from gaiacbp.astrometry.fitting import false_alarm_threshold
from gaiacbp.astrometry.injection import (
    PERIOD_TOLERANCE,
    InjectionSettings,
    injection_batch,
    recovered,
)
from gaiacbp.campaign import run_campaign
from gaiacbp.config import ModelConfig
from gaiacbp.io import PDET_TABLE_KIND, InputError

N_X_BINS: int = 10  # bins in ln(P_p/T)
N_SNR_LEVELS: int = 48  # S/N levels of the step function


def injection_settings(model: ModelConfig, *, snr_range=(3.0, 100.0),
                       x_range=(0.02, 3.0)) -> InjectionSettings:
    """The injection campaign of ``model``: its binaries, mission window, S/N model and k."""
    g, p = model.gaia, model.planets
    if p.has_period_law:
        raise InputError("pdet build: the injections place planets at the fixed "
                         "planets.period_ratio; a model with period_ratio_law = 'powerlaw' is "
                         "not supported yet")
    return InjectionSettings(model.binaries, window=g.mission, duration_day=g.duration_day,
                             n_meas=g.n_meas, precision=g.precision, colour_term=g.colour_term,
                             precision_scale=g.precision_scale, period_ratio=p.period_ratio,
                             r_max_pc=model.forecast.r_max_pc,
                             snr_range=tuple(float(v) for v in snr_range),
                             x_range=tuple(float(v) for v in x_range))


def _logistic(ln_s, eps, mu, w):
    return eps / (1.0 + np.exp(np.clip(-(ln_s - mu) / w, -700.0, 700.0)))


def fit_logistic(ln_snr, found) -> tuple[float, float, float]:
    """Maximum-likelihood (ε, ln s₅₀, w) of the logistic curve for outcomes ``found``."""
    from scipy.optimize import minimize
    from scipy.special import expit

    ln_snr, found = np.asarray(ln_snr, float), np.asarray(found, bool)

    def unpack(th):
        return expit(th[0]), th[1], math.exp(th[2])

    def nll(th):
        p = np.clip(_logistic(ln_snr, *unpack(th)), 1e-12, 1.0 - 1e-12)
        return -np.sum(np.where(found, np.log(p), np.log1p(-p)))

    start = np.array([2.0, float(np.median(ln_snr)), math.log(0.2)])
    best = min((minimize(nll, start + [0.0, d, 0.0], method="Nelder-Mead",
                         options={"xatol": 1e-6, "fatol": 1e-8, "maxiter": 4000})
                for d in (-1.0, 0.0, 1.0)), key=lambda r: r.fun)
    return unpack(best.x)


def pdet_grid(snr, x, found, *, snr_range, x_range, n_x=N_X_BINS, n_snr=N_SNR_LEVELS):
    """The table's S/N levels, x nodes, P_det [n_x, n_snr], the fitted curves and counts."""
    ln_x_edges = np.linspace(math.log(x_range[0]), math.log(x_range[1]), n_x + 1)
    ln_s_edges = np.linspace(math.log(snr_range[0]), math.log(snr_range[1]), n_snr)
    ln_s_mid = np.append(0.5 * (ln_s_edges[1:] + ln_s_edges[:-1]), ln_s_edges[-1])
    idx = np.clip(np.searchsorted(ln_x_edges, np.log(x), side="right") - 1, 0, n_x - 1)
    prob, curves, counts = np.zeros((n_x, n_snr)), [], []
    coarse = np.linspace(ln_s_edges[0], ln_s_edges[-1], 9)
    for c in range(n_x):
        sel = idx == c
        if sel.sum() < 20:
            raise InputError(f"pdet: {sel.sum()} injections in x bin {c}; use more injections")
        eps, mu, w = fit_logistic(np.log(snr[sel]), found[sel])
        prob[c] = _logistic(ln_s_mid, eps, mu, w)
        curves.append({"plateau": eps, "snr50": math.exp(mu), "width_ln_snr": w})
        k = np.clip(np.searchsorted(coarse, np.log(snr[sel]), side="right") - 1, 0, 7)
        counts.append({"n_injected": np.bincount(k, minlength=8).tolist(),
                       "n_found": np.bincount(k, weights=found[sel], minlength=8).astype(
                           int).tolist()})
    return {"snr": np.exp(ln_s_edges), "x": np.exp(0.5 * (ln_x_edges[1:] + ln_x_edges[:-1])),
            "x_edges": np.exp(ln_x_edges), "prob": prob, "curves": curves, "counts": counts,
            "snr_coarse_edges": np.exp(coarse).tolist()}


def build_pdet_table(model: ModelConfig, injections: int, out_campaign: str | Path, *,
                     nulls: int = 0, threshold: float | None = None, fap: float = SURVEY_FAP,
                     batch_size: int = 1024, seed: int = 0, scheduler=None, n_workers=None,
                     worker_setup=None, progress=True, model_name: str = "") -> Table:
    """Run the injection campaign of ``model`` in ``out_campaign`` (resumable) and return the
    P_det table (module docstring). ``threshold`` (Δχ²) or ``nulls`` > 0 (the threshold at
    ``fap`` from that many null fits) is required."""
    if threshold is None and nulls <= 0:
        raise InputError("pdet build: give --threshold (Δχ²) or --nulls N to measure it")
    settings = injection_settings(model)
    n_inj = math.ceil(injections / batch_size)
    n_null = math.ceil(nulls / batch_size) if nulls > 0 else 0
    res = run_campaign(injection_batch, n_inj + n_null, out_campaign, seed=seed,
                       params={"settings": settings, "n_systems": batch_size,
                               "null_batches_from": n_inj},
                       scheduler=scheduler, n_workers=n_workers, worker_setup=worker_setup,
                       progress=progress, name="pdet")

    def stack(batches, key):
        return np.concatenate([np.asarray(b[key], float) for b in batches])

    inj, null = res.results[:n_inj], res.results[n_inj:]
    meta_thr = {}
    if threshold is None:  # the nulls' statistic under the detection rule (0 where it fails)
        n_cols = {k: stack(null, k) for k in ("dchi2_second", "p_inner", "p_bin")}
        passes = recovered(n_cols, -np.inf, period_tolerance=PERIOD_TOLERANCE)
        f_pass = float(np.mean(passes))
        if passes.sum() < 20:
            raise InputError(f"pdet build: only {passes.sum()} of {passes.size} nulls pass the "
                             "detection rule's period check; use more --nulls")
        # FAP = f_pass P(Δχ² > x | the rule's period check passes)
        thr = false_alarm_threshold(n_cols["dchi2_second"][passes], fap / f_pass,
                                    tail_fraction=max(0.1, 12.0 / passes.sum()))
        threshold = thr.value
        meta_thr = {"threshold_error": thr.error, "n_null": int(passes.size),
                    "null_pass_fraction": f_pass, "null_tail": {
                        "u": thr.u, "scale": thr.scale, "n_tail": thr.n_tail}}
    cols = {k: stack(inj, k) for k in ("snr", "x", "p_bin", "dchi2_second", "p_inner")}
    found = recovered(cols, threshold, period_tolerance=PERIOD_TOLERANCE)
    grid = pdet_grid(cols["snr"], cols["x"], found, snr_range=settings.snr_range,
                     x_range=settings.x_range)
    n_x, n_s = grid["prob"].shape
    table = Table({"period_over_T": np.repeat(grid["x"], n_s),
                   "snr": np.tile(grid["snr"], n_x), "p_det": grid["prob"].ravel()})
    table.meta.update({
        "kind": PDET_TABLE_KIND, "model": model_name, "title": model.title,
        "mission": model.gaia.mission, "duration_day": model.gaia.duration_day,
        "n_meas": model.gaia.n_meas, "precision": model.gaia.precision,
        "period_ratio": settings.period_ratio, "seed": seed, "injections": int(found.size),
        "nulls": int(nulls), "batch_size": batch_size, "threshold_dchi2": float(threshold),
        "fap": float(fap) if meta_thr else None, **meta_thr,
        "period_tolerance": PERIOD_TOLERANCE, "snr_range": list(settings.snr_range),
        "x_max": float(settings.x_range[1]), "x_edges": grid["x_edges"].tolist(),
        "recovered": int(found.sum()), "curves": grid["curves"], "counts": grid["counts"],
        "snr_coarse_edges": grid["snr_coarse_edges"],
        "campaign_wall_s": res.wall_s, "batches_run": len(res.ran),
        "batch_cpu_s": [b.get("cpu_s") for b in res.results],
        "batch_wall_s": [b.get("wall_s") for b in res.results],
        "levels": "p_det holds on [snr, next snr) at period_over_T (interpolated in ln x)"})
    return table


__all__ = [
    "N_SNR_LEVELS",
    "N_X_BINS",
    "build_pdet_table",
    "fit_logistic",
    "injection_settings",
    "pdet_grid",
]
