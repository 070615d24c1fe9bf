"""Coverage of the per-detection posteriors drawn from epoch astrometry.

Injection → cascade fit → posterior, for binaries with a circumbinary planet (and a fraction of
single stars with a planet) at analytic planet S/N = a_bary √N / σ between 20 and 100:

* systems from ``astrometry.simulate.draw_systems`` (masses, mass ratios, binary eccentricities,
  distances, proper motions); planet periods log-uniform in [50, 1500] d, period ratios
  P_p/P_bin log-uniform in [3, 8], planet masses log-uniform in [0.5, 15] M_J, e_p uniform in
  [0, 0.5), orientations isotropic, positions isotropic on the sky;
* transits from the scanning law as flown to the end of DR4 (``astrometry.scanning``;
  ``--sampling synthetic`` instead: pairs of transits at random times and scan angles over the
  DR4 window, parallax factors of a circular Earth orbit); the per-transit σ is set so that the
  planet's S/N hits a target drawn log-uniform in [20, 100] (the binary's photocentre orbit is
  then as physical as its masses and flux ratio make it);
* fit: ``fitting.fit_cascade`` (default FitConfig); posteriors: ``posterior.laplace_posterior``
  for all, ``posterior.nuts_posterior`` for the first ``--nuts`` systems.

Reported: the fraction of 90% central intervals that contain the truth for the planet's mass,
period, eccentricity and inclination and for Φ, under the interim prior of the detection
format (weighted draws) and under the fitting prior; Φ is scored against the candidate whose
node difference matches the true one modulo 360° (the fitted nodes are known modulo 180°; the
candidate nearer to the truth is scored too); bias as the median of (posterior median − truth)/σ;
catastrophic fits (planet period off by more than 5%) counted apart; and the errors against S/N,
σ × (S/N/20) per S/N bin and a power-law fit, beside the rules of thumb of Sahlmann et al. (2015)
(σ_M/M = √2/(S/N), orbit-normal error 10° × 20/(S/N), period error 0.2% × 20/(S/N)).

    .venv/bin/python benchmarks/coverage_epochs.py                    # 240 injections, ~20 min
    .venv/bin/python benchmarks/coverage_epochs.py --cache c.pkl      # stages kept for reruns
    .venv/bin/python benchmarks/coverage_epochs.py --n 40 --nuts 4    # a quick look
"""

import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import os  # noqa: E402
import time  # noqa: E402

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _harness import machine_info, write_json  # noqa: E402

from gaiacbp.astrometry import posterior as post_mod  # noqa: E402
from gaiacbp.astrometry.epochs import EpochBatch  # noqa: E402
from gaiacbp.astrometry.fitting import fit_cascade  # noqa: E402
from gaiacbp.astrometry.model import reflex_semimajor_axis_mas, system_orbits  # noqa: E402
from gaiacbp.astrometry.simulate import draw_systems, simulate_along_scan  # noqa: E402
from gaiacbp.inference.catalogue import _normal_sigma_deg  # noqa: E402
from gaiacbp.population.inclination import orbit_normal  # noqa: E402

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
SNR_BINS = (20.0, 30.0, 50.0, 100.0)
# Sahlmann et al. (2015) rules of thumb at S/N = 20 (inference.md §5 quotes them)
RULES_AT_20 = {"mass_frac": np.sqrt(2.0) / 20.0, "period_frac": 0.002, "normal_deg": 10.0}


# ----------------------------------------------------------------------------- injections


def synthetic_epochs(rng, n: int, n_pairs=(30, 60), window=(-1070.0, 935.0)):
    """(t, ψ, f_AL) lists: pairs of transits (the two fields, 1.78 h apart) at random times and
    scan angles; f_AL of Gaia at 1.01 au on a circular orbit (λ☉ = 100° at J2017.5)."""
    eps = np.deg2rad(23.4393)
    out = []
    for _ in range(n):
        m = rng.integers(*n_pairs)
        t0 = np.sort(rng.uniform(*window, m))
        t = np.stack([t0, t0 + 106.5 / 360.0 * 0.25016], 1).ravel()
        psi = np.repeat(rng.uniform(-np.pi, np.pi, m), 2)
        ra, dec = rng.uniform(0, 2 * np.pi), np.arcsin(rng.uniform(-1, 1))
        lam = np.deg2rad(100.0 + 360.0 * t / 365.25) + np.pi  # Gaia opposite the Sun
        b = 1.01 * np.stack([np.cos(lam), np.sin(lam) * np.cos(eps), np.sin(lam) * np.sin(eps)])
        p = np.array([-np.sin(ra), np.cos(ra), 0.0])
        q = np.array([-np.sin(dec) * np.cos(ra), -np.sin(dec) * np.sin(ra), np.cos(dec)])
        f = -(p @ b) * np.sin(psi) - (q @ b) * np.cos(psi)
        out.append((t, psi, f))
    return out


def scan_law_epochs(rng, n: int):
    from gaiacbp.astrometry.scanning import scan_epochs

    ra = rng.uniform(0, 360, n)
    dec = np.rad2deg(np.arcsin(rng.uniform(-1, 1, n)))
    eps, _ = scan_epochs(ra, dec)
    return [(e.t, e.psi, e.parallax_factor) for e in eps], ra, dec


def pad(epochs):
    n_max = max(len(e[0]) for e in epochs)
    arr = [np.stack([np.pad(e[j], (0, n_max - len(e[j]))) for e in epochs]) for j in range(3)]
    mask = np.stack([np.arange(n_max) < len(e[0]) for e in epochs])
    return (*arr, mask)


def draw_injections(seed: int, n: int, *, sampling: str, single_fraction: float,
                    snr=(20.0, 100.0)):
    """Systems, their epochs and noisy abscissae, and the truth (module docstring)."""
    rng = np.random.default_rng(seed)
    key = jax.random.key(seed)
    k_sys, k_sim = jax.random.split(key)
    s = draw_systems(k_sys, n, single_fraction=single_fraction)

    def logu(lo, hi):
        return np.exp(rng.uniform(np.log(lo), np.log(hi), n))

    p_p, ratio, m_p, target = logu(50.0, 1500.0), logu(3.0, 8.0), logu(0.5, 15.0), logu(*snr)
    e_p = rng.uniform(0.0, 0.5, n)
    if sampling == "scan":
        epochs, ra, dec = scan_law_epochs(rng, n)
    else:
        epochs = synthetic_epochs(rng, n)
        ra = dec = np.zeros(n)
    t, psi, f, mask = pad(epochs)
    s = s._replace(p_planet=jnp.asarray(p_p), p_bin=jnp.asarray(p_p / ratio),
                   m_planet_mj=jnp.asarray(m_p), e_planet=jnp.asarray(e_p),
                   ra_deg=jnp.asarray(ra), dec_deg=jnp.asarray(dec))
    n_obs = mask.sum(1)
    m_bin = np.asarray(s.m1 + s.m2)
    a_bary = np.asarray(reflex_semimajor_axis_mas(m_bin, m_p, p_p, s.distance))
    sigma = a_bary * np.sqrt(n_obs) / target
    sim = simulate_along_scan(k_sim, s, t, psi, f, sigma_mas=jnp.asarray(sigma)[:, None])
    orb = system_orbits(sim.system)
    is_bin = np.asarray(s.m2) > 0
    nb = np.asarray(orbit_normal(orb.binary.inc, orb.binary.node))
    npl = np.asarray(orbit_normal(orb.planet.inc, orb.planet.node))
    truth = {"mass": m_p, "period": p_p, "ecc": e_p, "inc": np.asarray(orb.planet.inc),
             "node": np.asarray(orb.planet.node), "inc_bin": np.asarray(orb.binary.inc),
             "node_bin": np.asarray(orb.binary.node), "p_bin": np.asarray(s.p_bin),
             "phi": np.arccos(np.clip(np.sum(nb * npl, -1), -1, 1)), "snr": target,
             "n_obs": n_obs, "is_binary": is_bin, "m_bin": m_bin}
    data = EpochBatch(t, psi, f, np.asarray(sim.w), np.asarray(sim.sigma), mask)
    return data, truth


# ----------------------------------------------------------------------------- scoring


def weighted_quantiles(x, log_w, qs):
    """Quantiles ``qs`` of rows of draws ``x`` (n, S) with log weights (NaN/−∞: dropped)."""
    lw = np.where(np.isfinite(log_w) & np.isfinite(x), log_w, -np.inf)
    w = np.exp(lw - np.max(lw, 1, keepdims=True))
    order = np.argsort(np.where(np.isfinite(x), x, np.inf), 1)
    xs, ws = np.take_along_axis(x, order, 1), np.take_along_axis(w, order, 1)
    c = np.cumsum(ws, 1)
    c = (c - 0.5 * ws) / c[:, -1:]
    return np.stack([[np.interp(q, ci, xi) for ci, xi in zip(c, xs, strict=True)] for q in qs])


def weighted_sd(x, log_w):
    lw = np.where(np.isfinite(log_w) & np.isfinite(x), log_w, -np.inf)
    w = np.exp(lw - np.max(lw, 1, keepdims=True))
    x0 = np.where(np.isfinite(x), x, 0.0)
    m = np.sum(w * x0, 1) / np.sum(w, 1)
    return np.sqrt(np.sum(w * (x0 - m[:, None]) ** 2, 1) / np.sum(w, 1))


def phi_candidates(post, truth):
    """(Φ of the matching candidate, Φ of the nearer candidate) draws (n, S) [rad]."""
    phi1, phi2 = post_mod.mutual_inclinations(post)
    nb = post_mod.unwrap_nodes(post.node[..., 0])
    npl = post_mod.unwrap_nodes(post.node[..., 1])
    d_fit = np.nanmedian(nb - npl, 1)
    d_true = truth["node_bin"] - truth["node"]
    match = np.where((np.cos(d_true - d_fit) > 0)[:, None], phi1, phi2)
    near1 = np.abs(np.nanmedian(phi1, 1) - truth["phi"]) <= np.abs(np.nanmedian(phi2, 1)
                                                                    - truth["phi"])
    nearer = np.where(near1[:, None], phi1, phi2)
    return match, nearer


def score(post, truth, rows, weighted: bool):
    """Coverage, bias and errors of ``rows`` (indices) of ``post`` against ``truth``."""
    lw = post.log_weight[rows] if weighted else np.where(np.isfinite(post.log_weight[rows]),
                                                         0.0, -np.inf)
    quantities = {"mass": post.mass_mj[rows], "period": post.period_day[rows, :, 1],
                  "ecc": post.ecc[rows, :, 1], "inc": np.rad2deg(post.inc[rows, :, 1])}
    tr = {"mass": truth["mass"][rows], "period": truth["period"][rows],
          "ecc": truth["ecc"][rows], "inc": np.rad2deg(truth["inc"][rows])}
    isb = truth["is_binary"][rows]
    if np.any(isb):
        sub = post._replace(node=post.node[rows], inc=post.inc[rows])
        t_sub = {k: v[rows] for k, v in truth.items()}
        match, nearer = phi_candidates(sub, t_sub)
        quantities["phi"] = np.where(isb[:, None], np.rad2deg(match), np.nan)
        quantities["phi_nearer"] = np.where(isb[:, None], np.rad2deg(nearer), np.nan)
        tr["phi"] = tr["phi_nearer"] = np.rad2deg(truth["phi"][rows])
    out = {}
    for name, x in quantities.items():
        ok = np.all(np.isfinite(x), 1) if name.startswith("phi") else np.ones(len(rows), bool)
        if name.startswith("phi"):
            ok &= isb
        q05, q50, q95 = weighted_quantiles(x[ok], lw[ok], (0.05, 0.5, 0.95))
        sd = weighted_sd(x[ok], lw[ok])
        t = tr[name][ok]
        cov = (q05 <= t) & (t <= q95)
        z = (q50 - t) / sd
        out[name] = {"n": int(ok.sum()), "coverage90": float(np.mean(cov)),
                     "coverage90_binomial_sd": float(np.sqrt(0.09 / max(ok.sum(), 1))),
                     "bias_median_z": float(np.median(z)), "median_abs_z": float(
                         np.median(np.abs(z))), "sd": sd, "median": q50, "rows": rows[ok]}
    return out


def errors_vs_snr(post, truth, rows):
    """σ_M/M, σ_P/P, σ_i, the normal's Fisher σ and σ_Φ against S/N (interim weights)."""
    lw = post.log_weight[rows]
    snr = truth["snr"][rows]
    m = post.mass_mj[rows]
    p = post.period_day[rows, :, 1]
    med_m = weighted_quantiles(m, lw, (0.5,))[0]
    med_p = weighted_quantiles(p, lw, (0.5,))[0]
    inc, node = post.inc[rows, :, 1], post_mod.unwrap_nodes(post.node[rows, :, 1])
    idx = post_mod.resample_indices(jax.random.key(7), lw, 1000)
    inc_r, node_r = (np.take_along_axis(x, idx, 1) for x in (inc, node))
    errs = {"mass_frac": weighted_sd(m, lw) / med_m, "period_frac": weighted_sd(p, lw) / med_p,
            "inc_deg": np.rad2deg(weighted_sd(inc, lw)),
            "normal_deg": _normal_sigma_deg(inc_r, node_r)}
    isb = truth["is_binary"][rows]
    if np.any(isb):
        t_sub = {k: v[rows] for k, v in truth.items()}
        sub = post._replace(node=post.node[rows], inc=post.inc[rows])
        match, _ = phi_candidates(sub, t_sub)
        e_phi = np.full(len(rows), np.nan)
        e_phi[isb] = np.rad2deg(weighted_sd(match[isb], lw[isb]))
        errs["phi_deg"] = e_phi
    out = {}
    for name, e in errs.items():
        ok = np.isfinite(e) & (e > 0)
        slope, icpt = np.polyfit(np.log(snr[ok] / 20.0), np.log(e[ok]), 1)
        bins = []
        for lo, hi in zip(SNR_BINS[:-1], SNR_BINS[1:], strict=True):
            sel = ok & (snr >= lo) & (snr < hi)
            scaled = e[sel] * snr[sel] / 20.0
            bins.append({"snr": [lo, hi], "n": int(sel.sum()),
                         "median_err": float(np.median(e[sel])) if sel.any() else None,
                         "median_err_x_snr_over_20": float(np.median(scaled))
                         if sel.any() else None})
        out[name] = {"fit_at_snr20": float(np.exp(icpt)), "fit_slope": float(slope),
                     "rule_at_snr20": RULES_AT_20.get(name), "bins": bins}
    return out


def compare(lap, nuts, rows):
    """Laplace against NUTS on the same systems: mean difference in NUTS σ, sd ratio."""
    out = {}
    pairs = {"mass": (lap.mass_mj, nuts.mass_mj), "period": (lap.period_day[..., 1],
                                                            nuts.period_day[..., 1]),
             "ecc": (lap.ecc[..., 1], nuts.ecc[..., 1]),
             "inc": (np.rad2deg(lap.inc[..., 1]), np.rad2deg(nuts.inc[..., 1]))}
    for name, (a, b) in pairs.items():
        a, b = a[rows], b[rows]
        keep = np.isfinite(lap.log_weight[rows])
        ma = np.array([np.mean(x[k]) for x, k in zip(a, keep, strict=True)])
        sa = np.array([np.std(x[k]) for x, k in zip(a, keep, strict=True)])
        mb, sb = b.mean(1), b.std(1)
        out[name] = {"median_abs_mean_diff_in_sd": float(np.median(np.abs(ma - mb) / sb)),
                     "max_abs_mean_diff_in_sd": float(np.max(np.abs(ma - mb) / sb)),
                     "median_sd_ratio": float(np.median(sa / sb)),
                     "sd_ratio_range": [float(np.min(sa / sb)), float(np.max(sa / sb))]}
    return out


def _strip(d):
    """JSON-able copy (arrays of per-system values dropped from the score dicts)."""
    return {k: {kk: vv for kk, vv in v.items() if kk not in ("sd", "median", "rows")}
            for k, v in d.items()}


def print_table(title, sc):
    print(f"\n{title}")
    print(f"{'quantity':<12}{'n':>5}{'cover90':>9}{'±':>6}{'bias z':>9}{'med|z|':>8}")
    for name, v in sc.items():
        print(f"{name:<12}{v['n']:>5}{v['coverage90']:>9.3f}{v['coverage90_binomial_sd']:>6.3f}"
              f"{v['bias_median_z']:>9.3f}{v['median_abs_z']:>8.3f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=240, help="injections")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--single-fraction", type=float, default=0.2)
    ap.add_argument("--sampling", choices=("scan", "synthetic"), default="scan")
    ap.add_argument("--nuts", type=int, default=12, help="systems also sampled by NUTS")
    ap.add_argument("--nuts-warmup", type=int, default=300)
    ap.add_argument("--nuts-samples", type=int, default=500)
    ap.add_argument("--laplace-samples", type=int, default=4000)
    ap.add_argument("--nuts-max-tree-depth", type=int, default=8)
    ap.add_argument("--chunk", type=int, default=40)
    ap.add_argument("--cache", default=None,
                    help="pickle of the stages (injections, fits, posteriors): stages found "
                         "there are not recomputed")
    ap.add_argument("--json", default=os.path.join(RESULTS, "coverage_epochs.json"))
    args = ap.parse_args(argv)
    info = machine_info()
    print(f"# {info['device']}, {info['cpu_count']} cores, load {info['load_avg_1min']:.1f}")
    import pickle

    stages = {}
    if args.cache is not None and os.path.exists(args.cache):
        with open(args.cache, "rb") as fh:
            stages = pickle.load(fh)
        print(f"read stages {sorted(stages)} from {args.cache}")

    def save(**kw):
        stages.update(kw)
        if args.cache is not None:
            with open(args.cache, "wb") as fh:
                pickle.dump(stages, fh)

    timings = stages.get("timings", {})
    if "truth" not in stages:
        t0 = time.perf_counter()
        data, truth = draw_injections(args.seed, args.n, sampling=args.sampling,
                                      single_fraction=args.single_fraction)
        timings["inject_s"] = time.perf_counter() - t0
        save(data=data, truth=truth, timings=timings)
    data, truth = stages["data"], stages["truth"]
    isb = truth["is_binary"]
    print(f"{args.n} injections ({isb.sum()} binaries), N transits "
          f"{np.percentile(truth['n_obs'], [5, 50, 95]).astype(int).tolist()} (5/50/95%), "
          f"sampling {args.sampling}; {timings['inject_s']:.0f} s")

    if "res" not in stages:
        t0 = time.perf_counter()
        res = fit_cascade(data.t, data.psi, data.parallax_factor, data.w, data.sigma, data.mask,
                          is_binary=isb, chunk_size=args.chunk, progress=True)
        timings["cascade_s"] = time.perf_counter() - t0
        save(res=res, timings=timings)
    res = stages["res"]
    print(f"cascade: {timings['cascade_s']:.0f} s")

    if "lap" not in stages:
        t0 = time.perf_counter()
        lap = post_mod.laplace_posterior(data, res, is_binary=isb, m_bin=truth["m_bin"],
                                         key=jax.random.key(args.seed + 1),
                                         n_samples=args.laplace_samples, chunk_size=args.chunk)
        timings["laplace_s"] = time.perf_counter() - t0
        save(lap=lap, timings=timings)
    lap = stages["lap"]
    print(f"laplace: {timings['laplace_s']:.0f} s")

    p_fit = np.nanmedian(lap.period_day[..., 1], 1)
    good = np.abs(p_fit / truth["period"] - 1.0) < 0.05
    p_bin_fit = np.full(args.n, np.nan)
    p_bin_fit[isb] = np.median(lap.period_day[isb, :, 0], 1)
    good_bin = ~isb | (np.abs(p_bin_fit / truth["p_bin"] - 1.0) < 0.05)
    catastrophic = ~(good & good_bin)
    rows_all, rows_good = np.arange(args.n), np.flatnonzero(~catastrophic)
    print(f"catastrophic fits (period off > 5%): {catastrophic.sum()} of {args.n}")

    lap_is = lap._replace(log_weight=lap.log_weight + lap.log_laplace_ratio)
    gaussian = lap.laplace_chi2_ratio < 1.5
    rows_gauss = np.flatnonzero(~catastrophic & gaussian)
    rows_curved = np.flatnonzero(~catastrophic & ~gaussian)
    print(f"Laplace χ² ratio < 1.5 (Gaussian-like): {gaussian.sum()} of {args.n}")
    results = {"laplace_interim_all": score(lap, truth, rows_all, True),
               "laplace_interim_good": score(lap, truth, rows_good, True),
               "laplace_fitprior_good": score(lap, truth, rows_good, False),
               "laplace_is_interim_good": score(lap_is, truth, rows_good, True),
               "laplace_interim_good_chi2ratio_lt_1.5": score(lap, truth, rows_gauss, True),
               "laplace_interim_good_chi2ratio_ge_1.5": score(lap, truth, rows_curved, True)}
    errs = errors_vs_snr(lap, truth, rows_good)

    nuts_res = None
    if args.nuts > 0:
        n_n = min(args.nuts, args.n)
        if "nuts" not in stages or stages["nuts"].mass_mj.shape[0] != n_n:
            t0 = time.perf_counter()
            sub = EpochBatch(*(np.asarray(a)[:n_n] for a in data))
            res_sub = jax.tree_util.tree_map(lambda x: np.asarray(x)[:n_n], res)
            nuts = post_mod.nuts_posterior(sub, res_sub, is_binary=isb[:n_n],
                                           m_bin=truth["m_bin"][:n_n],
                                           key=jax.random.key(args.seed + 2),
                                           num_warmup=args.nuts_warmup,
                                           num_samples=args.nuts_samples,
                                           max_tree_depth=args.nuts_max_tree_depth,
                                           progress=True)
            timings["nuts_s"] = time.perf_counter() - t0
            timings["nuts_per_system_s"] = timings["nuts_s"] / n_n
            save(nuts=nuts, timings=timings)
        nuts = stages["nuts"]
        print(f"nuts ({n_n} systems): {timings['nuts_s']:.0f} s; R-hat max "
              f"{np.nanmax(nuts.r_hat):.3f}, ESS min {np.nanmin(nuts.ess):.0f}, divergences "
              f"{int(nuts.n_divergent.sum())}")
        t_sub = {k: v[:n_n] for k, v in truth.items()}
        rows_n = np.flatnonzero(~catastrophic[:n_n])
        nuts_res = {"n": n_n, "interim_good": score(nuts, t_sub, rows_n, True),
                    "laplace_interim_same": score(lap, truth, rows_n, True),
                    "laplace_vs_nuts": compare(lap, nuts, rows_n),
                    "r_hat_max": float(np.nanmax(nuts.r_hat)),
                    "ess_min": float(np.nanmin(nuts.ess)),
                    "divergences": int(nuts.n_divergent.sum())}

    print_table("Laplace, interim prior (all fits)", results["laplace_interim_all"])
    print_table("Laplace, interim prior (non-catastrophic)", results["laplace_interim_good"])
    print_table("Laplace, fitting prior (non-catastrophic)", results["laplace_fitprior_good"])
    print_table("Laplace + importance weights, interim prior (non-catastrophic)",
                results["laplace_is_interim_good"])
    print_table("Laplace, interim prior, χ² ratio < 1.5",
                results["laplace_interim_good_chi2ratio_lt_1.5"])
    print_table("Laplace, interim prior, χ² ratio ≥ 1.5",
                results["laplace_interim_good_chi2ratio_ge_1.5"])
    if nuts_res:
        print_table(f"NUTS, interim prior ({nuts_res['n']} systems)", nuts_res["interim_good"])
        print_table("Laplace on the same systems", nuts_res["laplace_interim_same"])
        print("\nLaplace vs NUTS (|Δmean|/sd_NUTS median, max; sd ratio median, range)")
        for k, v in nuts_res["laplace_vs_nuts"].items():
            print(f"  {k:<8}{v['median_abs_mean_diff_in_sd']:.3f} "
                  f"{v['max_abs_mean_diff_in_sd']:.3f}  {v['median_sd_ratio']:.3f} "
                  f"{v['sd_ratio_range']}")
    print("\nerrors vs S/N (non-catastrophic, interim prior): fit err = A (S/N/20)^slope")
    for k, v in errs.items():
        rule = v["rule_at_snr20"]
        print(f"  {k:<12} A = {v['fit_at_snr20']:.4g} (rule {rule}), slope {v['fit_slope']:.2f};"
              " median err×(S/N/20) per bin: "
              + ", ".join(f"{b['snr'][0]:.0f}-{b['snr'][1]:.0f}: "
                          f"{b['median_err_x_snr_over_20']:.4g} (n={b['n']})"
                          for b in v["bins"] if b["n"]))
    print(f"\ntimings: {', '.join(f'{k} {v:.1f}' for k, v in timings.items())}")
    print(f"Laplace χ² ratio median {np.nanmedian(lap.laplace_chi2_ratio):.2f}, "
          f"90% {np.nanpercentile(lap.laplace_chi2_ratio, 90):.2f}")
    print(f"Laplace ESS (exact/Laplace) median {np.nanmedian(lap.laplace_ess):.3f}; Hessian "
          f"positive definite {int(lap.hessian_ok.sum())}/{args.n}")

    per_system = {k: np.asarray(v).tolist() for k, v in truth.items()}
    per_system.update(catastrophic=catastrophic.tolist(), laplace_ess=lap.laplace_ess.tolist(),
                      laplace_chi2_ratio=lap.laplace_chi2_ratio.tolist(),
                      delta_chi2_planet=np.asarray(res.delta_chi2_planet).tolist())
    payload = {"machine": info, "args": vars(args), "timings_s": timings,
               "n_catastrophic": int(catastrophic.sum()),
               "coverage": {k: _strip(v) for k, v in results.items()},
               "errors_vs_snr": errs, "rules_at_snr20": RULES_AT_20,
               "nuts": None if nuts_res is None else {
                   **{k: v for k, v in nuts_res.items() if k not in
                      ("interim_good", "laplace_interim_same")},
                   "interim_good": _strip(nuts_res["interim_good"]),
                   "laplace_interim_same": _strip(nuts_res["laplace_interim_same"])},
               "per_system": per_system}
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    write_json(args.json, payload)


if __name__ == "__main__":
    main()
