"""Benchmark the epoch-level orbit fits: speed, memory, null Δχ², the detection threshold, S/N.

Transit geometry from Gaia's scanning law as flown (``gaiacbp.astrometry.scanning.transits``,
DR4 window, isotropic sky positions); systems from ``gaiacbp.astrometry.simulate.draw_systems``
(population masses, distances uniform in volume within 200 pc, σ from the paper2015 precision
model at the system's G). Cases, each heavy one in a fresh Python process so that its peak
resident memory is its own:

* ``single`` — one system's full cascade (5 parameters → 1 orbit → 2 orbits with both period
  searches) after compilation, pinned to one core with XLA's multi-threading off: first call
  and median of ``--repeats`` calls.
* ``nulls`` — planet-free binaries (P_bin log-uniform 10–500 d, e ~ U(0, 0.6)) and single
  stars, fitted in one batch with ``fit_cascade`` (chunks of ``--chunk``, bucketed by transit
  count): wall and CPU time, per system, peak RSS, the load average. Their Δχ²_planet gives the
  false-alarm threshold: FAP = 1/(10 N_bin), N_bin the accessible binaries of the fiducial
  200-pc forecast (``run_forecast``), so that the survey expects < 0.1 false detections;
  ``false_alarm_threshold`` extrapolates the exponential tail of the top 10% of the nulls. The
  extrapolation is checked on held-out nulls: the tail fitted to one half predicts the
  thresholds at FAP = 10⁻² and 10⁻³, whose exceedances in the other half are counted, and the
  other way round, so that every null is counted once (binomial errors).
* ``snr`` — binaries with a planet at P_p = 6 P_bin (P_bin 10–150 d), the planet mass set for
  an analytic S/N = a₁,ₚ √N / σ log-uniform in 3–100 (capped at 80 M_J): Δχ²_planet against
  (S/N)², the fit Δχ² ≈ c (S/N)² + d, and the recovered planet period and mass errors in S/N
  bins.

Usage::

    .venv/bin/python benchmarks/bench_epochs.py                          # ~15 min on 2 cores
    .venv/bin/python benchmarks/bench_epochs.py --n-null 2000 --n-single 500 --n-snr 100
    .venv/bin/python benchmarks/bench_epochs.py --json benchmarks/results/epochs.json

This is not a test: it prints numbers and never fails on a timing.
"""

import os
import sys

if "--worker" in sys.argv and "single" in sys.argv:  # one core, before JAX starts
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + " --xla_cpu_multi_thread_eigen=false").strip()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _harness import machine_info, peak_rss_mb, rss_mb, run_worker, time_calls, write_json  # noqa: E402

WINDOW = "dr4"


def sky_epochs(n: int, seed: int):
    """Padded DR4 transit geometry of ``n`` isotropic sky positions: t, ψ, f_AL, mask."""
    from gaiacbp.astrometry.scanning import transits

    rng = np.random.default_rng(seed)
    ra = rng.uniform(0.0, 360.0, n)
    dec = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    tr = transits(ra, dec, window=WINDOW)
    counts = np.bincount(tr.source, minlength=n)
    n_max = int(counts.max())
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    col = np.arange(tr.source.size) - start[tr.source]
    t, psi, f = (np.zeros((n, n_max)) for _ in range(3))
    mask = np.zeros((n, n_max), bool)
    t[tr.source, col], psi[tr.source, col] = tr.t, tr.psi
    f[tr.source, col] = tr.parallax_factor
    mask[tr.source, col] = True
    return t, psi, f, mask, ra, dec


def _systems(key, n, ra, dec, **kw):
    from gaiacbp.astrometry.simulate import draw_systems

    s = draw_systems(key, n, **kw)
    return s._replace(ra_deg=ra, dec_deg=dec)


# --------------------------------------------------------------------------- worker cases


def bench_single(repeats: int) -> dict:
    from gaiacbp.astrometry.fitting import fit_cascade
    from gaiacbp.astrometry.model import CircumbinarySystem
    from gaiacbp.astrometry.simulate import simulate_along_scan

    t, psi, f, mask, ra, dec = sky_epochs(64, seed=11)
    i = int(np.argmin(np.abs(mask.sum(1) - 90)))  # a typical source (~90 DR4 transits)
    m = mask[i]
    system = CircumbinarySystem(m1=1.0, m2=0.5, p_bin=50.0, e_bin=0.2, m_planet_mj=5.0,
                                p_planet=300.0, e_planet=0.1, distance=60.0, pmra=20.0,
                                pmdec=-10.0, ra_deg=ra[i], dec_deg=dec[i])
    sim = simulate_along_scan(jax.random.key(0), system, t[i][m], psi[i][m], f[i][m])
    args = (t[i][m], psi[i][m], f[i][m], np.asarray(sim.w), np.asarray(sim.sigma))
    first, med, times = time_calls(lambda: fit_cascade(*args, chunk_size=1), repeats)
    c0 = time.process_time()
    res = fit_cascade(*args, chunk_size=1)
    cpu = time.process_time() - c0  # one thread: the CPU time a quiet core would take
    return {"case": "single", "n_obs": int(m.sum()), "compile_s": first, "eval_s": med,
            "eval_min_s": min(times), "eval_cpu_s": cpu, "peak_rss_mb": peak_rss_mb(),
            "p_fit_day": res.two.period_day.tolist(), "delta_chi2_planet":
                float(res.delta_chi2_planet),
            "load_avg_1min": os.getloadavg()[0]}


def bench_nulls(n_bin: int, n_single: int, chunk: int, seed: int) -> dict:
    from gaiacbp.astrometry.fitting import fit_cascade
    from gaiacbp.astrometry.simulate import simulate_along_scan

    base = rss_mb()
    n = n_bin + n_single
    t, psi, f, mask, ra, dec = sky_epochs(n, seed)
    k_sys, k_sim = jax.random.split(jax.random.key(seed))
    single = np.arange(n) >= n_bin
    systems = _systems(k_sys, n, ra, dec, p_bin_day=(10.0, 500.0), e_bin_max=0.6)
    systems = systems._replace(m2=np.where(single, 0.0, np.asarray(systems.m2)))
    sim = simulate_along_scan(k_sim, systems, t, psi, f)
    load0 = os.getloadavg()[0]
    w0, c0 = time.perf_counter(), time.process_time()
    res = fit_cascade(t, psi, f, np.asarray(sim.w), np.asarray(sim.sigma), mask,
                      is_binary=~single, chunk_size=chunk, progress=True)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    p_true = np.asarray(systems.p_bin)
    found = np.abs(res.one.period_day[:, 0] / p_true - 1) < 0.01
    return {"case": "nulls", "n_bin": n_bin, "n_single": n_single, "chunk": chunk,
            "n_obs_quantiles": np.quantile(mask.sum(1), [0, 0.05, 0.5, 0.95, 1]).tolist(),
            "wall_s": wall, "cpu_s": cpu, "peak_rss_mb": peak_rss_mb(),
            "delta_rss_mb": peak_rss_mb() - base, "load_avg_start": load0,
            "load_avg_end": os.getloadavg()[0],
            "binary_period_found_fraction": float(found[~single].mean()),
            "dchi2_binaries": res.delta_chi2_planet[~single].tolist(),
            "dchi2_singles": res.delta_chi2_planet[single].tolist(),
            "ecc_outer_binaries": res.two.ecc[~single, 1].tolist()}


def bench_snr(n: int, chunk: int, seed: int) -> dict:
    from gaiacbp.astrometry.fitting import fit_cascade, planet_mass_mj
    from gaiacbp.astrometry.model import reflex_semimajor_axis_mas
    from gaiacbp.astrometry.simulate import simulate_along_scan, transit_sigma_mas

    t, psi, f, mask, ra, dec = sky_epochs(n, seed)
    k_sys, k_snr, k_sim, k_c = jax.random.split(jax.random.key(seed), 4)
    systems = _systems(k_sys, n, ra, dec, p_bin_day=(10.0, 150.0), e_bin_max=0.6,
                       m_planet_mj=1.0, period_ratio=6.0, e_planet_max=0.3)
    # σ and N per system, then the planet mass for a target S/N (a₁,ₚ ∝ M_p M_tot^(-2/3))
    from gaiacbp.astrometry.simulate import complete_system

    filled = complete_system(k_c, systems)
    sigma = np.asarray(transit_sigma_mas(filled.gmag))
    n_obs = mask.sum(1)
    m_bin = np.asarray(filled.m1) + np.asarray(filled.m2)
    a1 = np.asarray(reflex_semimajor_axis_mas(m_bin, 1.0, filled.p_planet, filled.distance))
    target = np.exp(np.asarray(jax.random.uniform(k_snr, (n,), minval=np.log(3.0),
                                                  maxval=np.log(100.0))))
    m_p = np.minimum(target / (a1 * np.sqrt(n_obs) / sigma), 80.0)
    filled = filled._replace(m_planet_mj=m_p)
    a_p = np.asarray(reflex_semimajor_axis_mas(m_bin, m_p, filled.p_planet, filled.distance))
    snr = a_p * np.sqrt(n_obs) / sigma
    sim = simulate_along_scan(k_sim, filled, t, psi, f)
    w0 = time.perf_counter()
    res = fit_cascade(t, psi, f, np.asarray(sim.w), np.asarray(sim.sigma), mask,
                      is_binary=True, chunk_size=chunk, progress=True)
    wall = time.perf_counter() - w0
    mass = planet_mass_mj(res, m_bin)
    return {"case": "snr", "n": n, "wall_s": wall, "snr": snr.tolist(),
            "dchi2": res.delta_chi2_planet.tolist(), "p_true": np.asarray(filled.p_planet).tolist(),
            "p_fit": res.two.period_day[:, 1].tolist(), "m_true": m_p.tolist(),
            "m_fit": mass.tolist(), "p_bin_true": np.asarray(filled.p_bin).tolist(),
            "p_bin_fit": res.two.period_day[:, 0].tolist()}


# --------------------------------------------------------------------------- analysis


def accessible_binaries() -> float:
    """N_bin of the fiducial 200-pc forecast (the packaged Sahlmann et al. 2015 model)."""
    from gaiacbp.config import load_model
    from gaiacbp.yields.forecast import run_forecast

    return float(run_forecast(load_model()).n_bin_acc_total)


def threshold_summary(nulls: dict, n_bin_survey: float) -> dict:
    from gaiacbp.astrometry.fitting import false_alarm_threshold

    d = np.asarray(nulls["dchi2_binaries"])
    fap = 1.0 / (10.0 * n_bin_survey)
    th = false_alarm_threshold(d, fap)
    # two-fold check of the extrapolation: the tail fitted to one half predicts the thresholds
    # at FAP 1e-2 and 1e-3, whose exceedances are counted in the other half, and vice versa,
    # so that every null is counted once
    halves = (d[: d.size // 2], d[d.size // 2:])
    holdout = []
    for p in (1e-2, 1e-3):
        fits = [false_alarm_threshold(h, p) for h in halves]
        observed = sum(int(np.sum(halves[1 - k] > fits[k].value)) for k in (0, 1))
        holdout.append({"fap": p, "threshold": [f.value for f in fits], "expected": p * d.size,
                        "observed": observed,
                        "observed_fap": observed / d.size,
                        "binomial_sd": float(np.sqrt(d.size * p * (1 - p)))})
    levels = [20.0, 30.0, 40.0, th.value]
    exceed = {f"{x:.1f}": int(np.sum(d > x)) for x in levels}
    ds = np.asarray(nulls["dchi2_singles"])
    th_s = false_alarm_threshold(ds, fap) if ds.size >= 200 else None
    return {"n_bin_survey": n_bin_survey, "fap": fap, "threshold": th._asdict(),
            "expected_false_detections": fap * n_bin_survey,
            "holdout": holdout, "exceedances": exceed,
            "quantiles": dict(zip(("50%", "90%", "99%", "99.9%", "max"),
                                  np.quantile(d, [0.5, 0.9, 0.99, 0.999, 1.0]).tolist(),
                                  strict=True)),
            "singles_threshold": None if th_s is None else th_s._asdict(),
            "ecc_at_bound_fraction": float(np.mean(np.asarray(nulls["ecc_outer_binaries"])
                                                   > 0.94))}


def snr_summary(snr_case: dict, threshold: float) -> dict:
    s = np.asarray(snr_case["snr"])
    d = np.asarray(snr_case["dchi2"])
    sel = s > 5
    # least squares Δχ² = c S² + d over S/N > 5, and through the origin
    a = np.stack([s[sel] ** 2, np.ones(sel.sum())], 1)
    (c, d0), *_ = np.linalg.lstsq(a, d[sel], rcond=None)
    ratio = d[sel] / s[sel] ** 2
    c0 = float(np.sum(d[sel] * s[sel] ** 2) / np.sum(s[sel] ** 4))
    p_err = np.abs(np.asarray(snr_case["p_fit"]) / np.asarray(snr_case["p_true"]) - 1)
    m_err = np.asarray(snr_case["m_fit"]) / np.asarray(snr_case["m_true"]) - 1
    bins = []
    for lo, hi in ((3, 5), (5, 10), (10, 20), (20, 40), (40, 200)):
        b = (s >= lo) & (s < hi)
        if not b.any():
            continue
        bins.append({"snr": [lo, hi], "n": int(b.sum()),
                     "detected": float(np.mean(d[b] > threshold)),
                     "p_within_5pc": float(np.mean(p_err[b] < 0.05)),
                     "median_abs_dp_over_p": float(np.median(p_err[b])),
                     "median_abs_dm_over_m": float(np.median(np.abs(m_err[b]))),
                     "p68_abs_dm_over_m": float(np.quantile(np.abs(m_err[b]), 0.68)),
                     "median_dm_over_m": float(np.median(m_err[b]))})
    snr_thr = float(np.sqrt(max(threshold - d0, 0.0) / c))
    return {"c": float(c), "d": float(d0), "c_through_origin": c0,
            "ratio_quantiles_16_50_84": np.quantile(ratio, [0.16, 0.5, 0.84]).tolist(),
            "snr_at_threshold": snr_thr, "bins": bins}


# --------------------------------------------------------------------------- driver


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n-null", type=int, default=10_000, help="planet-free binaries")
    ap.add_argument("--n-single", type=int, default=2_000, help="planet-free single stars")
    ap.add_argument("--n-snr", type=int, default=400, help="binaries with planets (S/N study)")
    ap.add_argument("--chunk", type=int, default=128, help="systems per compiled batch")
    ap.add_argument("--repeats", type=int, default=10, help="timed single-system calls")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--skip-single", action="store_true")
    ap.add_argument("--only-single", action="store_true",
                    help="time the single system only (for a quiet moment)")
    ap.add_argument("--n-bin-survey", type=float, default=None,
                    help="accessible binaries of the survey (default: run the fiducial forecast)")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON ('-': stdout)")
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:  # worker mode: one case, JSON on the last line
        kind, *rest = args.worker
        jax.devices()
        if kind == "single":
            out = bench_single(args.repeats)
        elif kind == "nulls":
            out = bench_nulls(int(rest[0]), int(rest[1]), args.chunk, args.seed)
        else:
            out = bench_snr(int(rest[0]), args.chunk, args.seed + 1000)
        print(json.dumps([out]))
        return

    info = machine_info()
    print(f"# {info['device']}, {info['cpu_count']} CPU cores, load {info['load_avg_1min']:.2f}, "
          f"jax {info['jax']}, x64={info['x64']}")
    here = os.path.abspath(__file__)
    results = {"machine": info}
    if not args.skip_single:
        r = run_worker(here, ["--worker", "single", "--repeats", str(args.repeats)])[0]
        results["single"] = r
        print(f"single system ({r['n_obs']} transits, one core): compile {r['compile_s']:.1f} s, "
              f"per cascade {1e3 * r['eval_s']:.1f} ms wall (min {1e3 * r['eval_min_s']:.1f}), "
              f"{1e3 * r.get('eval_cpu_s', float('nan')):.1f} ms CPU, "
              f"load {r['load_avg_1min']:.2f}")
    if args.only_single:
        if args.json:
            write_json(args.json, results)
        return
    r = run_worker(here, ["--worker", "nulls", str(args.n_null), str(args.n_single),
                          "--chunk", str(args.chunk), "--seed", str(args.seed)])[0]
    results["nulls"] = {k: v for k, v in r.items() if not k.startswith(("dchi2", "ecc_"))}
    n_sys = args.n_null + args.n_single
    print(f"nulls: {n_sys} systems in {r['wall_s']:.0f} s wall / {r['cpu_s']:.0f} s CPU "
          f"({1e3 * r['wall_s'] / n_sys:.1f} ms wall per system), peak RSS "
          f"{r['peak_rss_mb']:.0f} MB, load {r['load_avg_start']:.2f} → {r['load_avg_end']:.2f}; "
          f"binary orbit found for {100 * r['binary_period_found_fraction']:.1f}%")
    n_bin_survey = args.n_bin_survey or accessible_binaries()
    th = threshold_summary(r, n_bin_survey)
    results["threshold"] = th
    t = th["threshold"]
    print(f"threshold: N_bin = {n_bin_survey:.0f}, FAP = {th['fap']:.2e} per binary → "
          f"Δχ² > {t['value']:.1f} ± {t['error']:.1f} (tail above {t['u']:.1f}, scale "
          f"{t['scale']:.2f}, {t['n_tail']} of {t['n_null']} nulls; {t['n_above']} nulls above)")
    for h in th["holdout"]:
        print(f"  held-out check FAP {h['fap']:.0e}: thresholds "
              + " / ".join(f"{x:.1f}" for x in h["threshold"])
              + f", {h['observed']} above vs {h['expected']:.1f} ± {h['binomial_sd']:.1f} "
              f"expected (observed FAP {h['observed_fap']:.2e})")
    print(f"  null quantiles: {th['quantiles']}")
    if th["singles_threshold"]:
        print(f"  single stars: Δχ² > {th['singles_threshold']['value']:.1f} at the same FAP")
    r = run_worker(here, ["--worker", "snr", str(args.n_snr), "--chunk", str(args.chunk),
                          "--seed", str(args.seed)])[0]
    sn = snr_summary(r, t["value"])
    results["snr"] = {"n": r["n"], "wall_s": r["wall_s"], **sn}
    results["snr_raw"] = {k: r[k] for k in ("snr", "dchi2", "p_true", "p_fit", "m_true",
                                            "m_fit")}
    print(f"Δχ² ≈ c (S/N)² + d over S/N > 5: c = {sn['c']:.3f}, d = {sn['d']:.1f} "
          f"(through the origin c = {sn['c_through_origin']:.3f}; Δχ²/(S/N)² 16–50–84%: "
          + ", ".join(f"{x:.3f}" for x in sn["ratio_quantiles_16_50_84"])
          + f"); the threshold is S/N ≈ {sn['snr_at_threshold']:.1f}")
    for b in sn["bins"]:
        print(f"  S/N {b['snr'][0]}–{b['snr'][1]} (n={b['n']}): detected {b['detected']:.2f}, "
              f"P within 5% {b['p_within_5pc']:.2f}, median |ΔP/P| {b['median_abs_dp_over_p']:.4f},"
              f" median |ΔM/M| {b['median_abs_dm_over_m']:.3f} (68%: "
              f"{b['p68_abs_dm_over_m']:.3f}, bias {b['median_dm_over_m']:+.3f})")
    results["load_avg_end"] = os.getloadavg()[0]
    print(f"# load at the end {results['load_avg_end']:.2f}")
    if args.json:
        write_json(args.json, results)


if __name__ == "__main__":
    main()
