r"""The check of each source's own selection: planets injected into the searched sources' epochs.

:func:`injection_batch` takes the sources of one shard of a search, adds to each source's
*observed* abscissae the signal of one circular planet — period log-uniform from
:data:`K_MIN` × the binary's period (the hosts table's, else the fitted one; a circumbinary
planet is the outer orbit) to the data span (sources where that range is empty get none),
orientation isotropic, periastron and phase uniform,
signature α log-uniform over [½, 4] × the signature at which the source's own curve reaches
½ at that period — and runs the search on the result: the cascade, the detection rule at the
survey's threshold. It returns, per injection, the planet (α [mas], mass [M_J] from the host's
mass and distance, period [d]), whether it was recovered — whether the source enters the
detection list, the rule passed, which is what the selection's P_det is the probability of
(whether the outer orbit is also at the injected period, within 25 %, is reported beside it) —
and the P_det that the source's own selection predicts
(:func:`gaiacbp.survey.selection.detection_curve` at its λ₁ interpolated in ln P; 0 where the
binary's orbit does not show in the data, :func:`.classify.binary_seen`). Binned in
mass and period, the recovered fraction is compared with the mean prediction
(``benchmarks/search_injection.py``).
"""

import math

import jax
import numpy as np

from gaiacbp.astrometry.detection import fit_rows
from gaiacbp.astrometry.injection import PERIOD_TOLERANCE
from gaiacbp.astrometry.model import orbit_columns, planet_mass_from_reflex, thiele_innes
from gaiacbp.campaign import batch_key

from .batch import data_spans, fit_shard
from .classify import binary_seen, passes_rule
from .selection import detection_curve, period_nodes, unit_noncentralities

K_MIN: float = 3.0  # the shortest injected period, in binary periods


def _planets(key, n: int, p_bin, data_span):
    ks = jax.random.split(key, 6)

    def u(k):
        return np.asarray(jax.random.uniform(k, (n,)))

    p_lo = np.maximum(K_MIN * np.asarray(p_bin, float), period_nodes(2000.0)[0])
    period = np.exp(np.log(p_lo) + u(ks[0]) * (np.log(data_span) - np.log(p_lo)))
    return {"period": period, "inc": np.arccos(1 - 2 * u(ks[1])),
            "omega": 2 * math.pi * u(ks[2]), "node": math.pi * u(ks[3]),
            "phase": u(ks[4]), "scale": np.exp(math.log(0.5) + u(ks[5]) * math.log(8.0))}


def _interp_lambda(lam1, period, span: float) -> np.ndarray:
    """λ₁ [n, K] at each source's injected period (linear in ln P between the nodes)."""
    lx = np.log(period_nodes(span))
    out = np.empty((lam1.shape[0], lam1.shape[2]))
    for j in range(lam1.shape[0]):
        for k in range(lam1.shape[2]):
            out[j, k] = np.interp(np.log(period[j]), lx, lam1[j, :, k])
    return out


def injection_batch(index: int, seed: int, *, shards: str, threshold: float, span: float,
                    shard_count: int) -> dict:
    """One injection into every source of shard ``index`` mod ``shard_count`` (module
    docstring; batch ``index`` draws its planets from its own key)."""
    ids, rows, host, isb, base = fit_shard(shards, index % shard_count, span)
    n = len(ids)
    orbits = np.stack([base.one.period_day[:, 0], base.one.ecc[:, 0],
                       base.one.t_peri_day[:, 0]], 1)
    data_span = data_spans(rows)
    p_bin = np.where(np.isfinite(host["p_bin_day"]), host["p_bin_day"], orbits[:, 0])
    pl = _planets(batch_key(seed, index), n, p_bin, data_span)
    lam = _interp_lambda(unit_noncentralities(rows, orbits, isb, span), pl["period"], span)
    alpha50 = np.empty(n)
    pred_at = np.empty(n)
    grid = np.linspace(-6.0, 6.0, 481)
    for j in range(n):
        u0 = 0.5 * math.log(threshold / max(np.median(lam[j]), 1e-300))
        curve = np.maximum.accumulate(detection_curve(lam[j], threshold, u0 + grid))
        alpha50[j] = math.exp(np.interp(0.5, curve, u0 + grid)) if curve[-1] > 0.5 else math.inf
        alpha = pl["scale"][j] * alpha50[j]
        pred_at[j] = float(detection_curve(lam[j], threshold, np.array([math.log(alpha)]))[0])
    alpha = pl["scale"] * alpha50
    ti = np.stack(thiele_innes(np.where(np.isfinite(alpha), alpha, 0.0), pl["omega"],
                               pl["node"], pl["inc"]), -1)
    cols = np.asarray(orbit_columns(rows.t, rows.psi, pl["period"][:, None], 0.0,
                                    (pl["phase"] * pl["period"])[:, None]))
    w = rows.w + np.where(rows.mask, np.einsum("nwj,nj->nw", cols, ti), 0.0)
    res = fit_rows(rows.t, rows.psi, rows.parallax_factor, w, rows.sigma, rows.mask, isb, span)
    ok = passes_rule(np.asarray(res.delta_chi2_planet), np.asarray(res.delta_chi2_orbit),
                     np.asarray(res.two.period_day[:, 0]), host["p_bin_day"], threshold)
    near = np.abs(np.log(np.asarray(res.two.period_day[:, 1]) / pl["period"])) <= math.log(
        PERIOD_TOLERANCE)
    seen = binary_seen(np.asarray(base.delta_chi2_orbit), orbits[:, 0],
                       np.asarray(base.two.period_day[:, 0]), host["p_bin_day"], threshold)
    pred_at = np.where(seen, pred_at, 0.0)
    plx = 1e3 / np.asarray(host["distance_pc"])
    mass = np.asarray(planet_mass_from_reflex(alpha, plx, pl["period"],
                                              np.asarray(host["m1"]) + np.asarray(host["m2"])))
    # no injection where no outer planet fits in the span, or where the search found one
    keep = np.isfinite(alpha) & (K_MIN * p_bin < data_span) & ~passes_rule(
        np.asarray(base.delta_chi2_planet), np.asarray(base.delta_chi2_orbit),
        np.asarray(base.two.period_day[:, 0]), host["p_bin_day"], threshold)
    return {"source_id": [int(s) for s in np.asarray(ids)[keep]],
            "alpha_mas": alpha[keep].tolist(), "mass_mj": mass[keep].tolist(),
            "period_day": pl["period"][keep].tolist(), "predicted": pred_at[keep].tolist(),
            "recovered": ok[keep].tolist(), "period_recovered": (ok & near)[keep].tolist(),
            "delta_chi2_over_threshold": (np.asarray(res.delta_chi2_planet)[keep]
                                          / threshold).tolist(),
            "p_inner_day": np.asarray(res.two.period_day[:, 0])[keep].tolist(),
            "p_outer_day": np.asarray(res.two.period_day[:, 1])[keep].tolist(),
            "p_bin_day": p_bin[keep].tolist(), "n_skipped": int((~keep).sum())}


def compare_bins(mass, period, predicted, recovered, *, mass_edges, period_edges) -> list[dict]:
    """Per (mass, period) bin: injections, recovered fraction, mean predicted P_det and the
    binomial 2σ of the prediction; whether the two agree within it."""
    out = []
    mass, period = np.asarray(mass), np.asarray(period)
    for i in range(len(mass_edges) - 1):
        for j in range(len(period_edges) - 1):
            sel = ((mass >= mass_edges[i]) & (mass < mass_edges[i + 1])
                   & (period >= period_edges[j]) & (period < period_edges[j + 1]))
            n = int(sel.sum())
            if n < 10:
                continue
            p = float(np.mean(np.asarray(predicted)[sel]))
            f = float(np.mean(np.asarray(recovered)[sel]))
            band = 2.0 * math.sqrt(max(p * (1 - p), 1.0 / n) / n)
            out.append({"mass_mj": [float(mass_edges[i]), float(mass_edges[i + 1])],
                        "period_day": [float(period_edges[j]), float(period_edges[j + 1])],
                        "n": n, "recovered": f, "predicted": p, "band_2sigma": band,
                        "within": abs(f - p) <= band})
    return out


__all__ = ["K_MIN", "compare_bins", "injection_batch"]
