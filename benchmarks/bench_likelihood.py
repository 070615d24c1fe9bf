"""Benchmark the population likelihood and a full NUTS fit (CPU or whatever JAX uses).

Measures, each case in a fresh Python subprocess so that its peak resident memory is its own:

* ``survey N`` — ``jax.jit(jax.value_and_grad(log_likelihood))`` with respect to the four
  hyperparameters (η, a, M_max, σ_Φ), on a survey of N binaries
  (``gaiacbp.inference.mock.draw_survey`` at
  a radius holding N binaries on average, truncated to exactly N, ``survey_of``) compressed once
  by ``prepare_data``, with a fixed set of 500 detections. The detections come from one mock
  catalogue (``draw_mock``, 200 pc, seed 0, η = 0.5 so that it holds > 2000 of them); their host
  binaries are copied into the first survey rows ("re-hosted"), so every detection is
  consistent with its host's detection limit. The evaluation cost should not grow with N: the
  survey enters only through its ln-mass compression.
* ``detections K`` — the same on a survey of 4·10⁴ binaries with the first K of those detections:
  the per-detection part (a Gauss–Legendre mass integral and the closed-form Φ term) is what a
  likelihood evaluation costs.
* ``fit`` — ``gaiacbp.inference.fit.fit_catalogue`` on a fiducial mock of the paper's 200-pc survey
  (``models/inference/default.toml``, seed 0), with the model file's sampler settings (4 chains;
  1000 warm-up / 1000 draws for ``default.toml``, 500/500 for ``periods.toml``; ``--fit-draws W
  S`` sets others), chains in parallel on 4 XLA CPU devices as in ``gaiacbp fit``
  (``XLA_FLAGS`` is set at the top of this file, before JAX starts). Reported: the wall time
  of the whole ``fit_catalogue`` call and its parts — NUTS and the posterior predictive are
  timed by wrapping ``gaiacbp.inference.sampler.NutsSampler.run`` and
  ``gaiacbp.inference.fit.posterior_predictive`` (in this worker process only) with timers that
  wait for their results, and XLA compile time comes from ``jax.monitoring`` —, bulk ESS per
  hyperparameter and per second (of NUTS, and of the whole call), mean leapfrog steps per
  iteration, divergences and the largest R-hat.

Compile time is the first call; per-evaluation time is the median of ``--repeats`` calls (≥ 10)
after it, each ended with ``block_until_ready``. Peak memory is the process's maximum resident
set (``resource.getrusage``); "ΔRSS" is that peak minus the resident set after importing JAX and
gaiacbp, so it is what the case itself added.

Usage::

    .venv/bin/python benchmarks/bench_likelihood.py                  # all cases, a table
    .venv/bin/python benchmarks/bench_likelihood.py --skip-fit --repeats 30
    .venv/bin/python benchmarks/bench_likelihood.py --sizes 10000 --counts 50 500 --skip-fit
    .venv/bin/python benchmarks/bench_likelihood.py --json results.json  # also JSON ("-": stdout)

This is not a test: it prints numbers and never fails on a timing.
"""

import os

# parallel chains as in the CLI (gaiacbp.cli.inference.request_cpu_devices): before JAX starts
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + " --xla_force_host_platform_device_count=4").strip()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _harness import block, machine_info, peak_rss_mb, rss_mb, run_worker, time_calls, write_json  # noqa: E402

DEFAULT_SIZES = (10_000, 100_000, 1_000_000)
DEFAULT_COUNTS = (50, 200, 500, 2000)
COUNT_SURVEY = 40_000  # survey size of the detection-count sweep
N_DET_FIXED = 500  # detections of the survey-size sweep
MOCK_ETA = 0.5  # occurrence of the detection pool's mock (5x fiducial: > 2000 detections)
CHAIN_DEVICES = 4  # XLA CPU devices requested above


# --------------------------------------------------------------------------- helpers




class _CompileClock:
    """Total XLA backend compile time seen by ``jax.monitoring`` while active."""

    def __init__(self):
        self.seconds, self.count, self._on = 0.0, 0, False
        jax.monitoring.register_event_duration_secs_listener(self._listen)

    def _listen(self, event, duration, **_):
        if self._on and event == "/jax/core/compile/backend_compile_duration":
            self.seconds += duration
            self.count += 1

    def __enter__(self):
        self.seconds, self.count, self._on = 0.0, 0, True
        return self

    def __exit__(self, *exc):
        self._on = False


MODEL_FILE = "default.toml"  # under models/inference/ (``--model``: e.g. periods.toml)


def _inference_model(overrides=()):
    from gaiacbp.config import load_model, models_dir

    return load_model(models_dir() / "inference" / MODEL_FILE, list(overrides))


def _detection_pool(model):
    """Detections of one 200-pc mock at η = MOCK_ETA and their hosts' survey columns."""
    from gaiacbp.config import fiducial_params
    from gaiacbp.inference.catalogue import detection_columns, survey_columns
    from gaiacbp.inference.mock import draw_mock

    mock = draw_mock(model, jax.random.key(0),
                     truth={**fiducial_params(model), "eta": MOCK_ETA})
    s_cols = survey_columns(mock["survey"], model)
    d_cols, host = detection_columns(mock["detections"], s_cols["id"])
    return s_cols, d_cols, host


def _rehosted_data(n_survey: int, n_det: int, model, pool):
    """A survey of ``n_survey`` binaries whose first ``n_det`` rows are the pool's hosts, and
    the prepared likelihood data (``prepare_data``) with the pool's first ``n_det`` detections.
    Returns (data, seconds to draw the survey, seconds of ``prepare_data``)."""
    from gaiacbp.inference.data import prepare_data
    from gaiacbp.inference.mock import draw_survey, survey_of

    s_pool, d_pool, h_pool = pool
    if n_det > len(h_pool):
        raise SystemExit(f"the detection pool has only {len(h_pool)} detections (< {n_det})")
    if n_det > n_survey:
        raise SystemExit(f"{n_det} detections need a survey of at least as many binaries")
    b = model.binaries
    # a radius that holds 5% more than n_survey binaries on average (> 5σ), then truncate
    r_max = (1.05 * n_survey / (b.density_pc3 * b.binary_fraction * 4.0 / 3.0 * math.pi)) ** (1 / 3)
    t0 = time.perf_counter()
    arrays = draw_survey(_inference_model([f"mock.r_max_pc={r_max}"]), jax.random.key(1))
    if len(arrays["m1"]) < n_survey:
        raise SystemExit(f"drew {len(arrays['m1'])} < {n_survey} binaries")
    arrays = {k: np.array(v[:n_survey]) for k, v in arrays.items()}
    t_draw = time.perf_counter() - t0
    hosts = h_pool[:n_det]
    for k in ("m1", "m2", "p_bin", "distance", "sigma_m", "n_meas", "e_bin"):
        arrays[k][:n_det] = np.asarray(s_pool[k], dtype=float)[hosts]
    d_cols = {k: np.asarray(v)[:n_det] for k, v in d_pool.items()}
    t0 = time.perf_counter()
    data = prepare_data(survey_of(arrays), np.arange(n_det), d_cols, model)
    block(data)
    return data, t_draw, time.perf_counter() - t0


# --------------------------------------------------------------------------- worker cases
def bench_likelihood(n_survey: int, n_det: int, repeats: int, sweep: str) -> list[dict]:
    import jax.numpy as jnp

    from gaiacbp.config import fiducial_params
    from gaiacbp.inference.data import fixed_population
    from gaiacbp.inference.likelihood import log_likelihood

    base = rss_mb()
    model = _inference_model(["mock.r_max_pc=200"])
    pool = _detection_pool(model)
    data, t_draw, t_prep = _rehosted_data(n_survey, n_det, model, pool)
    fixed = fixed_population(model)
    params = {k: jnp.asarray(v) for k, v in fiducial_params(model).items()}
    vg = jax.jit(jax.value_and_grad(lambda th, d: log_likelihood(th, d, fixed), has_aux=True))
    first, med, times = time_calls(lambda: vg(params, data), repeats)
    (log_l, n_exp), grad = vg(params, data)
    note = (f"ln L = {float(log_l):.2f}, N_exp = {float(n_exp):.1f}; "
            f"prepare_data {t_prep:.2f} s, draw survey {t_draw:.2f} s")
    return [{
        "case": f"lnL+grad ({sweep})",
        "n_survey": n_survey,
        "n_det": n_det,
        "compile_s": first,
        "eval_s": med,
        "eval_min_s": min(times),
        "prepare_s": t_prep,
        "draw_survey_s": t_draw,
        "peak_rss_mb": peak_rss_mb(),
        "delta_rss_mb": peak_rss_mb() - base,
        "log_l": float(log_l),
        "n_exp": float(n_exp),
        "grad": {k: float(v) for k, v in grad.items()},
        "note": note,
    }]


def _timed_phase(fn, phases: dict, name: str, clock: "_CompileClock"):
    """``fn`` wrapped to add its wall time (results waited for) and XLA compile time to
    ``phases[name]``."""

    def wrapper(*args, **kwargs):
        c0 = clock.seconds
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        block(out.samples if hasattr(out, "samples") else out)
        ph = phases.setdefault(name, {"wall_s": 0.0, "compile_s": 0.0})
        ph["wall_s"] += time.perf_counter() - t0
        ph["compile_s"] += clock.seconds - c0
        return out

    return wrapper


def bench_fit(draws: tuple[int, int] | None, seed: int = 0) -> list[dict]:
    import gaiacbp.inference.fit as fit_module
    from gaiacbp.inference.catalogue import write_mock
    from gaiacbp.inference.fit import fit_catalogue, health_warnings, summarize
    from gaiacbp.inference.mock import draw_mock
    from gaiacbp.inference.sampler import NutsSampler

    base = rss_mb()
    clock = _CompileClock()
    model = _inference_model(["mock.r_max_pc=200"])
    chains = model.sampler.chains
    warmup, samples = draws or (model.sampler.warmup, model.sampler.samples)
    mock = draw_mock(model, jax.random.key(seed))
    # instrumentation (this process only): time fit_catalogue's NUTS run and its posterior
    # predictive separately, waiting for their results
    phases: dict = {}
    NutsSampler.run = _timed_phase(NutsSampler.run, phases, "nuts", clock)
    fit_module.posterior_predictive = _timed_phase(fit_module.posterior_predictive, phases,
                                                   "posterior_predictive", clock)
    with tempfile.TemporaryDirectory(prefix="gaiacbp-bench-") as tmp:
        survey_path, det_path, _ = write_mock(mock, tmp)
        t0 = time.perf_counter()
        with clock:
            res = fit_catalogue(det_path, survey_path, model, chains=chains,
                                warmup=warmup, samples=samples, seed=seed,
                                progress_bar=False)
        total = time.perf_counter() - t0
        compile_total = clock.seconds
    summary = summarize(res.idata, res.names)
    ess = {k: s["ess_bulk"] for k, s in summary.items()}
    r_hat = max(s["r_hat"] for s in summary.values())
    warnings = health_warnings(summary, res.divergences)
    worst = min(ess, key=ess.get)
    nuts = phases["nuts"]
    ppc = phases.get("posterior_predictive", {"wall_s": float("nan"), "compile_s": float("nan")})
    return [{
        "case": "fit_catalogue (NUTS)",
        "n_survey": mock["truth"]["n_binaries"],
        "n_det": mock["truth"]["n_detected"],
        "chains": chains, "warmup": warmup, "samples": samples,
        "parallel_chains": jax.local_device_count() >= chains,
        "compile_s": compile_total,
        "eval_s": None,
        "fit_total_s": total,
        "nuts_wall_s": nuts["wall_s"],
        "nuts_compile_s": nuts["compile_s"],
        "nuts_wall_s_reported": res.wall_s,
        "ppc_wall_s": ppc["wall_s"],
        "ppc_compile_s": ppc["compile_s"],
        "predictive_draws": model.sampler.predictive_draws,
        "ess_bulk": ess,
        "ess_per_s_total": {k: v / total for k, v in ess.items()},
        "ess_per_s_nuts": {k: v / nuts["wall_s"] for k, v in ess.items()},
        "num_steps_mean": res.num_steps_mean,
        "divergences": res.divergences,
        "r_hat_max": r_hat,
        "warnings": warnings,
        "peak_rss_mb": peak_rss_mb(),
        "delta_rss_mb": peak_rss_mb() - base,
        "note": (f"fit_catalogue {total:.1f} s, of which NUTS {nuts['wall_s']:.1f} s; "
                 f"{res.num_steps_mean:.1f} steps/iter, {res.divergences} divergences, max "
                 f"R-hat {r_hat:.3f}; min bulk ESS {ess[worst]:.0f} ({worst})"),
    }]


# --------------------------------------------------------------------------- driver

def _fmt_table(rows: list[dict]) -> str:
    head = ("case", "survey N", "detections", "compile [s]", "per eval [ms]", "peak RSS [MB]",
            "ΔRSS [MB]", "")
    lines = []
    for r in rows:
        per_eval = "–" if r["eval_s"] is None else f"{1e3 * r['eval_s']:.3f}"
        lines.append((r["case"], f"{r['n_survey']:,}", f"{r['n_det']:,}", f"{r['compile_s']:.2f}",
                      per_eval, f"{r['peak_rss_mb']:.0f}", f"{r['delta_rss_mb']:.0f}",
                      r.get("note", "")))
    widths = [max(len(h), *(len(x[i]) for x in lines)) for i, h in enumerate(head)]
    align = ["<", ">", ">", ">", ">", ">", ">", "<"]

    def fmt(cells):
        return "  ".join(f"{c:{a}{w}}" for c, a, w in zip(cells, align, widths, strict=True))

    out = [fmt(head), "  ".join("-" * w for w in widths)]
    out += [fmt(x) for x in lines]
    return "\n".join(out)


def _fmt_fit(r: dict) -> str:
    names = list(r["ess_bulk"])
    w = max(len(n) for n in names)
    other = r["fit_total_s"] - r["nuts_wall_s"] - r["ppc_wall_s"]
    out = [f"full fit: {r['n_det']} detections on {r['n_survey']:,} binaries (200-pc fiducial "
           f"mock), {r['chains']} chains x {r['warmup']}/{r['samples']}, "
           f"{'parallel' if r['parallel_chains'] else 'vectorised'} chains",
           f"  fit_catalogue wall {r['fit_total_s']:.1f} s (XLA compile {r['compile_s']:.1f} s "
           f"in all):",
           f"    NUTS                  {r['nuts_wall_s']:7.1f} s (compile "
           f"{r['nuts_compile_s']:.1f} s; FitResult.wall_s says {r['nuts_wall_s_reported']:.1f} s)",
           f"    posterior predictive  {r['ppc_wall_s']:7.1f} s (compile "
           f"{r['ppc_compile_s']:.1f} s; {r['predictive_draws']} replicated catalogues)",
           f"    the rest              {other:7.1f} s (reading, prepare_data, prior predictive, "
           "InferenceData)",
           f"  mean NUTS steps per iteration {r['num_steps_mean']:.2f}, divergences "
           f"{r['divergences']}, max R-hat {r['r_hat_max']:.4f}",
           f"  {'hyperparameter':<{w}}  bulk ESS  ESS/s (NUTS)  ESS/s (whole call)"]
    out += [f"  {n:<{w}}  {r['ess_bulk'][n]:8.0f}  {r['ess_per_s_nuts'][n]:12.1f}  "
            f"{r['ess_per_s_total'][n]:18.1f}" for n in names]
    out += [f"  WARNING: {m}" for m in r["warnings"]]
    return "\n".join(out)


def main(argv=None) -> None:
    global MODEL_FILE
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="*", default=list(DEFAULT_SIZES),
                    help=f"survey sizes with {N_DET_FIXED} detections (none: skip), "
                         "default: %(default)s")
    ap.add_argument("--counts", type=int, nargs="*", default=list(DEFAULT_COUNTS),
                    help=f"detection counts on a {COUNT_SURVEY:,}-binary survey (none: skip), "
                         "default: %(default)s")
    ap.add_argument("--repeats", type=int, default=20,
                    help="timed calls after the first one, median reported (>= 10)")
    ap.add_argument("--skip-fit", action="store_true", help="skip the full NUTS fit")
    ap.add_argument("--fit-draws", type=int, nargs=2, metavar=("WARMUP", "SAMPLES"),
                    help="warm-up and draws per chain of the full fit (default: the model "
                         "file's [sampler] settings)")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON ('-': stdout)")
    ap.add_argument("--model", default="default.toml",
                    help="inference model under models/inference/ (default: %(default)s; "
                         "periods.toml: the period-ratio population)")
    # internal worker modes
    ap.add_argument("--worker-survey", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--worker-det", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--worker-sweep", default="", help=argparse.SUPPRESS)
    ap.add_argument("--worker-fit", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.repeats < 10:
        ap.error("--repeats must be >= 10")
    MODEL_FILE = args.model

    if args.worker_fit or args.worker_survey is not None:  # one case, JSON on the last line
        jax.devices()  # start the XLA backend before the baseline RSS is taken
        if args.worker_fit:
            rows = bench_fit(args.fit_draws)
        else:
            rows = bench_likelihood(args.worker_survey, args.worker_det, args.repeats,
                                    args.worker_sweep)
        print(json.dumps(rows))
        return

    machine = machine_info()
    print(f"gaiacbp likelihood / fit benchmark ({args.model}) — "
          f"{machine['device']} x {machine['n_devices']}, {machine['cpu_count']} CPU cores, "
          f"jax {machine['jax']}, float64={machine['x64']}; median of {args.repeats} calls; "
          f"each case in a fresh process; load average {machine['load_avg_1min']}", flush=True)
    jobs = [["--worker-survey", str(n), "--worker-det", str(N_DET_FIXED),
             "--worker-sweep", "survey size"] for n in args.sizes]
    jobs += [["--worker-survey", str(COUNT_SURVEY), "--worker-det", str(k),
              "--worker-sweep", "detections"] for k in args.counts]
    if not args.skip_fit:
        jobs.append(["--worker-fit"] + (["--fit-draws", *map(str, args.fit_draws)]
                                        if args.fit_draws else []))
    rows: list[dict] = []
    for job in jobs:
        print(f"  running {' '.join(job)} ...", file=sys.stderr, flush=True)
        rows += run_worker(__file__, [*job, "--repeats", str(args.repeats), "--model",
                                      args.model])
    like = [r for r in rows if r["eval_s"] is not None]
    fits = [r for r in rows if r["eval_s"] is None]
    if like:
        print(_fmt_table(like))
    for r in fits:
        print(_fmt_fit(r))
    load_end = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    print(f"load average at the end: {load_end}")
    if args.json:
        write_json(args.json, {"machine": machine, "load_avg_end": load_end,
                               "repeats": args.repeats, "results": rows})


if __name__ == "__main__":
    main()
