"""Benchmark the yield forecast and the selection term of the likelihood (CPU or whatever JAX uses).

Measures, each case in a fresh Python subprocess so that its peak resident memory is its own:

* ``fiducial`` — ``run_forecast(load_model())`` (the packaged Sahlmann et al. 2015 model):
  time of the first call (tracing + XLA compilation + one run) and the median time per call
  after compilation (host-side planning included, as a user sees it).
* ``survey N`` — a synthetic survey of N binaries (``draw_binaries`` over the full period law,
  distances uniform in volume to 200 pc, σ_m from ``survey_sigma_m`` with the fiducial Gaia
  settings):

  - ``compress``: M_lim and the ln-mass compression, done once (jitted);
  - ``yield+grad (compressed)``: ``jax.jit(jax.value_and_grad(expected_yield))`` with respect to
    (η, mass slope a, M_max) on the precompressed survey — the cost of one likelihood
    selection term inside a sampler;
  - ``yield+grad (recompress)``: ``survey_expected_yield`` and its gradient with respect to the
    period ratio k, which redoes M_lim and the compression at every call (O(N)).

  ``draw survey`` reports the (eager, op-by-op) drawing time in the compile column.
  Compile time is the first call; per-evaluation time is the median of ``--repeats`` calls
  (≥ 10) after it, each ended with ``block_until_ready``. Peak memory is the process's maximum
  resident set (``resource.getrusage``); "ΔRSS" is that peak minus the resident set measured
  after importing JAX and gaiacbp, so it is what the case itself added (XLA allocates outside
  Python's allocator, so tracemalloc would not see it).

Usage::

    .venv/bin/python benchmarks/bench_forecast.py                   # all cases, a table
    .venv/bin/python benchmarks/bench_forecast.py --sizes 10000 100000 --repeats 20
    .venv/bin/python benchmarks/bench_forecast.py --json results.json  # also JSON ("-": stdout)

This is not a test: it prints numbers and never fails on a timing.
"""

import jax

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import jax.numpy as jnp  # noqa: E402
from _harness import block, machine_info, peak_rss_mb, rss_mb, run_worker, time_calls, write_json  # noqa: E402

DEFAULT_SIZES = (10_000, 100_000, 1_000_000)


# --------------------------------------------------------------------------- worker cases
def bench_fiducial(repeats: int) -> list[dict]:
    from gaiacbp.config import load_model
    from gaiacbp.yields.forecast import run_forecast

    base = rss_mb()
    model = load_model()
    out = {}

    def call():
        out["fc"] = run_forecast(model)
        return jnp.asarray(out["fc"].total_detected)

    first, med, times = time_calls(call, repeats)
    fc = out["fc"]
    return [{
        "case": "fiducial run_forecast",
        "n": int(fc.n_sample.sum()),
        "compile_s": first,
        "eval_s": med,
        "eval_min_s": min(times),
        "peak_rss_mb": peak_rss_mb(),
        "delta_rss_mb": peak_rss_mb() - base,
        "value": fc.total_detected,
        "note": f"N_det = {fc.total_detected:.1f} ± {fc.total_detected_mc_err:.1f}",
    }]


def bench_survey(n: int, repeats: int, seed: int = 0) -> list[dict]:
    from gaiacbp.config import load_model
    from gaiacbp.physics.photometry import distance_modulus
    from gaiacbp.population.binaries import draw_binaries, draw_distances
    from gaiacbp.population.massfunction import MassFunction
    from gaiacbp.yields.forecast import survey_sigma_m
    from gaiacbp.yields.selection import (
        Survey,
        compress,
        expected_yield,
        mass_grid,
        survey_expected_yield,
        survey_mass_limits,
    )

    base = rss_mb()
    model = load_model()
    g, p = model.gaia, model.planets
    rows = []

    # -- the survey: N binaries over the whole period law, uniform in volume within 200 pc
    t0 = time.perf_counter()
    k_bin, k_d = jax.random.split(jax.random.key(seed))
    bins = draw_binaries(k_bin, model.binaries, n)
    dist = draw_distances(k_d, model.forecast.r_max_pc, n)
    sig = survey_sigma_m(bins["abs_g"] + distance_modulus(dist), bins["vi"], g)
    survey = Survey(m_bin=bins["m1"] + bins["m2"], p_bin=bins["p_bin"], distance=dist,
                    sigma_m_uas=sig, n_meas=jnp.full(n, float(g.n_meas)))
    survey = block(survey)
    del bins
    t_draw = time.perf_counter() - t0
    rows.append({"case": "draw survey (eager)", "n": n, "compile_s": t_draw, "eval_s": None,
                 "peak_rss_mb": peak_rss_mb(), "delta_rss_mb": peak_rss_mb() - base,
                 "note": "draw_binaries + draw_distances + survey_sigma_m, op by op"})
    # M_max is a free parameter here, so it must not be a fixed edge of the grid
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj)
    kw = {"snr_threshold": g.snr_threshold, "duration_day": g.duration_day}

    # -- compression, once
    @jax.jit
    def compress_survey(s, k):
        m_lim, acc = survey_mass_limits(s, period_ratio=k, **kw)
        return compress(m_lim, acc, edges)

    first, med, _ = time_calls(lambda: compress_survey(survey, p.period_ratio), repeats)
    cs = compress_survey(survey, p.period_ratio)
    rows.append({"case": "compress (M_lim + bins)", "n": n, "compile_s": first, "eval_s": med,
                 "peak_rss_mb": peak_rss_mb(), "delta_rss_mb": peak_rss_mb() - base,
                 "note": f"{edges.shape[0] - 1} ln-mass bins, {cs.moments.shape[-1]} moments"})

    # -- expected yield + gradient wrt (eta, a, M_max) on the compressed survey
    def n_exp(theta, cs):
        eta, slope, m_max = theta
        mf = MassFunction(slope, p.mass_min_mj, m_max, p.mass_cap_mj, p.mass_edge_slope)
        return expected_yield(cs, eta, mf)[0]

    vg = jax.jit(jax.value_and_grad(n_exp))
    theta = jnp.array([p.occurrence, p.mass_slope, p.mass_max_mj])
    first, med, _ = time_calls(lambda: vg(theta, cs), repeats)
    val, grad = vg(theta, cs)
    rows.append({"case": "yield+grad (compressed)", "n": n, "compile_s": first, "eval_s": med,
                 "peak_rss_mb": peak_rss_mb(), "delta_rss_mb": peak_rss_mb() - base,
                 "value": float(val), "grad": [float(x) for x in grad],
                 "note": f"N_exp = {float(val):.2f}; d/d(eta, a, M_max) = "
                         + ", ".join(f"{float(x):.3g}" for x in grad)})

    # -- survey_expected_yield + gradient wrt the period ratio (recompresses every call)
    mf = p.mass_function()

    def n_exp_k(k, s):
        return survey_expected_yield(s, p.occurrence, mf, period_ratio=k, edges=edges, **kw)

    vgk = jax.jit(jax.value_and_grad(n_exp_k))
    k0 = jnp.asarray(p.period_ratio)
    first, med, _ = time_calls(lambda: vgk(k0, survey), repeats)
    val_k, grad_k = vgk(k0, survey)
    rows.append({"case": "yield+grad (recompress)", "n": n, "compile_s": first, "eval_s": med,
                 "peak_rss_mb": peak_rss_mb(), "delta_rss_mb": peak_rss_mb() - base,
                 "value": float(val_k), "grad": [float(grad_k)],
                 "note": f"N_exp = {float(val_k):.2f}; dN/dk = {float(grad_k):.3g}"})
    return rows


# --------------------------------------------------------------------------- driver

def _fmt_table(rows: list[dict]) -> str:
    head = ("case", "N", "compile [s]", "per eval [ms]", "peak RSS [MB]", "ΔRSS [MB]", "")
    lines = []
    for r in rows:
        per_eval = "–" if r["eval_s"] is None else f"{1e3 * r['eval_s']:.2f}"
        lines.append((r["case"], f"{r['n']:,}", f"{r['compile_s']:.2f}", per_eval,
                      f"{r['peak_rss_mb']:.0f}", f"{r['delta_rss_mb']:.0f}", r.get("note", "")))
    widths = [max(len(h), *(len(x[i]) for x in lines)) for i, h in enumerate(head)]
    align = ["<", ">", ">", ">", ">", ">", "<"]

    def fmt(cells):
        return "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, align, widths, strict=True))

    out = [fmt(head), "  ".join("-" * w for w in widths)]
    out += [fmt(x) for x in lines]
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES),
                    help="survey sizes (number of binaries), default: %(default)s")
    ap.add_argument("--repeats", type=int, default=15,
                    help="timed calls after the first one, median reported (>= 10)")
    ap.add_argument("--skip-fiducial", action="store_true", help="skip run_forecast(load_model())")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON ('-': stdout)")
    ap.add_argument("--size", type=int, help=argparse.SUPPRESS)  # internal: one survey worker
    ap.add_argument("--fiducial", action="store_true", help=argparse.SUPPRESS)  # internal worker
    args = ap.parse_args(argv)
    if args.repeats < 10:
        ap.error("--repeats must be >= 10")

    if args.size is not None or args.fiducial:  # worker mode: one case, JSON on the last line
        jax.devices()  # start the XLA backend before the baseline RSS is taken
        rows = bench_fiducial(args.repeats) if args.fiducial else bench_survey(args.size,
                                                                              args.repeats)
        print(json.dumps(rows))
        return

    machine = machine_info()
    print("gaiacbp forecast / selection benchmark — "
          f"{machine['device']}, {machine['cpu_count']} CPU cores, jax {machine['jax']}, "
          f"float64={machine['x64']}; median of {args.repeats} calls; "
          f"each case in a fresh process; load average {machine['load_avg_1min']}", flush=True)
    rows: list[dict] = []
    jobs = ([] if args.skip_fiducial else [["--fiducial"]]) + [["--size", str(n)]
                                                                 for n in args.sizes]
    for job in jobs:
        print(f"  running {' '.join(job)} ...", file=sys.stderr, flush=True)
        rows += run_worker(__file__, [*job, "--repeats", str(args.repeats)])
    print(_fmt_table(rows))
    if args.json:
        write_json(args.json, {"machine": machine, "repeats": args.repeats, "results": rows})


if __name__ == "__main__":
    main()
