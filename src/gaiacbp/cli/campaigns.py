"""``gaiacbp sbc`` and ``gaiacbp pdet build``: campaigns on Dask (:mod:`gaiacbp.campaign`).

A campaign runs on a local cluster of one single-threaded worker per core (``--workers``), or
on a running Dask cluster (``--scheduler tcp://host:8786``); its folder (``--out``) holds one
file per batch and is resumed by running the same command again.
"""

import os
from pathlib import Path

from ._common import (
    UsageError,
    check_cluster,
    check_writable,
    cluster_options,
    dump,
    enable_x64,
    positive_int,
    probability,
)


def _load_model(args):
    from gaiacbp.config import load_model, models_dir

    # an absolute path: the campaign's manifest does not change with the working folder
    path = Path(args.model or (models_dir() / "inference" / "default.toml")).resolve()
    return load_model(path, [*(args.set or []), f"mock.r_max_pc={args.r_max}"])


def print_sbc(summary: dict, wall_s: float, ran: int) -> None:
    per = f", {wall_s / ran:.1f} s per replicate run" if ran else ""
    print(f"SBC: {summary['replicates']} replicates ({ran} run now), {wall_s:.0f} s{per}, "
          f"{summary['divergent_replicates']} with divergences")
    for name, s in summary.items():
        if not isinstance(s, dict):
            continue
        cov = "  ".join(
            f"{lev}: {c['coverage']:.3f} (nominal {c['nominal']}, ±{c['band_2sigma']:.3f}"
            f"{', ok' if c['within'] else ', OUTSIDE'})" for lev, c in s["coverage"].items())
        print(f"{name:>14}  {cov}  rank chi2 = {s['chi2']:.1f} / {s['chi2_dof']} dof")


def cmd_sbc(args) -> int:
    from gaiacbp.inference.sbc import replicate_results, run_sbc, summarize_sbc
    from gaiacbp.io import dumps_json

    check_cluster(args, "sbc")
    out = Path(args.out)
    check_writable(out, folder=True)
    model = _load_model(args)
    res = run_sbc(model, args.replicates, out, batch_size=args.batch_size, chains=args.chains,
                  warmup=args.warmup, samples=args.samples, seed=args.seed,
                  scheduler=args.scheduler, n_workers=args.workers, worker_setup=enable_x64,
                  progress=not args.json)
    replicates = replicate_results(res)
    summary = summarize_sbc(replicates)
    ran = sum(len(res.results[i]) for i in res.ran)
    summary["wall_s"] = res.wall_s
    # the layout of benchmarks/results/sbc_200.json
    (out / "sbc.json").write_text(dumps_json({"summary": summary, "replicates": replicates},
                                             indent=1) + "\n")
    if args.json:
        dump({**summary, "replicates_run": ran, "workers": args.workers or (
            None if args.scheduler else os.cpu_count()), "out": str(out)})
    else:
        print_sbc(summary, res.wall_s, ran)
        print(f"wrote {out / 'sbc.json'} ({len(res.results)} batches in {out})")
    return 0


def cmd_pdet_build(args) -> int:
    from gaiacbp.astrometry.detection import SURVEY_FAP
    from gaiacbp.config import load_model, models_dir
    from gaiacbp.io import write_table
    from gaiacbp.yields.injection import build_pdet_table

    check_cluster(args, "pdet build")
    if args.threshold is None and not args.nulls:
        raise UsageError("pdet build: give --threshold DCHI2 or --nulls N (null fits that "
                         "measure the threshold at --fap)")
    out = Path(args.out)
    check_writable(out)
    campaign = Path(args.campaign) if args.campaign else out.with_suffix(".campaign")
    check_writable(campaign, folder=True)
    if args.plot:
        check_writable(args.plot)
    path = Path(args.model or (models_dir() / "sahlmann2015.toml")).resolve()
    model = load_model(path, args.set or [])
    fap = SURVEY_FAP if args.fap is None else args.fap
    name = " ".join([path.name, *(f"--set {s}" for s in args.set or [])])
    table = build_pdet_table(model, args.injections, campaign, nulls=args.nulls or 0,
                             threshold=args.threshold, fap=fap, batch_size=args.batch_size,
                             seed=args.seed, scheduler=args.scheduler, n_workers=args.workers,
                             worker_setup=enable_x64, progress=not args.json, model_name=name)
    write_table(table, out)
    if args.plot:
        from gaiacbp.io import read_pdet_table
        from gaiacbp.plots import plot_pdet
        from gaiacbp.yields.pdet import table_detection

        plot_pdet(table_detection(read_pdet_table(out)), args.plot,
                  step_snr=model.gaia.snr_threshold,
                  title=f"P_det from {table.meta['injections']} injections "
                  f"({model.gaia.mission})")
    m = table.meta
    if args.json:
        dump({k: m[k] for k in ("mission", "injections", "recovered", "nulls",
                                "threshold_dchi2", "campaign_wall_s", "batches_run")}
             | {"out": str(out), "campaign": str(campaign)})
        return 0
    thr = m["threshold_dchi2"]
    err = f" ± {m['threshold_error']:.1f} (FAP {m['fap']:.2g}, {m['n_null']} nulls)" if m.get(
        "fap") else " (given)"
    print(f"P_det table: {m['injections']} injections, {m['recovered']} recovered at "
          f"Δχ² > {thr:.1f}{err}; campaign {m['campaign_wall_s']:.0f} s "
          f"({m['batches_run']} batches run now)")
    x_edges = m["x_edges"]
    for c, cv in enumerate(m["curves"]):
        print(f"  P_p/T {x_edges[c]:6.3f}-{x_edges[c + 1]:6.3f}: plateau {cv['plateau']:.3f}, "
              f"S/N at half plateau {cv['snr50']:6.1f}")
    print(f"wrote {out} (campaign in {campaign})")
    return 0


def add_commands(sub) -> None:
    s = sub.add_parser("sbc", help="simulation-based calibration campaign (Dask)")
    s.add_argument("--model", help="inference model file (default: "
                   "models/inference/default.toml)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a setting")
    s.add_argument("--replicates", type=positive_int, default=200,
                   help="mock catalogues drawn from the prior and fitted (default 200)")
    s.add_argument("--batch-size", type=positive_int, default=5,
                   help="replicates per task (the unit of resumption and of load balancing)")
    s.add_argument("--r-max", type=float, default=100.0, help="mock survey radius [pc]")
    s.add_argument("--chains", type=positive_int, default=2, help="chains per fit (default 2)")
    s.add_argument("--warmup", type=positive_int, default=300,
                   help="warm-up steps per chain (default 300)")
    s.add_argument("--samples", type=positive_int, default=500,
                   help="draws kept per chain (default 500)")
    s.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    s.add_argument("--out", required=True, help="campaign folder (resumed if it exists)")
    cluster_options(s)
    s.set_defaults(func=cmd_sbc)

    pdet = sub.add_parser("pdet", help="detection-probability tables from injection-recovery")
    psub = pdet.add_subparsers(dest="pdet_command", required=True)
    b = psub.add_parser("build", help="injection-recovery campaign → P_det(S/N, P_p/T) table")
    b.add_argument("--model", help="model file (default: models/sahlmann2015.toml): binary "
                   "population, mission, precision model, period ratio")
    b.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a setting")
    b.add_argument("--injections", type=positive_int, default=8192,
                   help="planets injected around binaries of the model's population (default "
                        "8192)")
    b.add_argument("--nulls", type=int, default=0,
                   help="planet-free binaries fitted to set the threshold at --fap")
    b.add_argument("--threshold", type=float, metavar="DCHI2",
                   help="detection threshold on the Δχ² of the planet's orbit (instead of nulls)")
    b.add_argument("--fap", type=probability, default=None,
                   help="false-alarm probability per binary of the threshold (default "
                   "SURVEY_FAP = 2.5e-6: < 1 false detection in the fiducial 200-pc survey)")
    b.add_argument("--batch-size", type=positive_int, default=1024,
                   help="systems per task (fitted in compiled chunks of 128)")
    b.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    b.add_argument("--out", required=True, help="the table (.ecsv)")
    b.add_argument("--plot", metavar="PNG", help="also draw P_det against S/N and P_p/T")
    b.add_argument("--campaign", help="campaign folder, resumed if it exists (default: OUT "
                   "with the suffix .campaign)")
    cluster_options(b)
    b.set_defaults(func=cmd_pdet_build)


__all__ = ["add_commands", "cmd_pdet_build", "cmd_sbc", "print_sbc"]
