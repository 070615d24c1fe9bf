"""``gaiacbp search``: a circumbinary-planet search of Gaia DR4 epoch astrometry
(:mod:`gaiacbp.survey`), from the epoch files and a hosts table to the survey, its detections,
every source's classification, a report and figures — what ``gaiacbp fit`` then takes."""

from pathlib import Path

from ._common import (
    check_cluster,
    check_writable,
    cluster_options,
    dump,
    enable_x64,
    positive_int,
    probability,
)


def cmd_search(args) -> int:
    from gaiacbp.config import load_model, models_dir
    from gaiacbp.io import InputError
    from gaiacbp.survey import SearchSettings, run_search

    check_cluster(args, "search")
    out = Path(args.out)
    check_writable(out, folder=True)
    if args.fap is not None and args.threshold is not None:
        raise InputError("search: give --fap (the pooled threshold's) or --threshold, not both")
    fap = {} if args.fap is None else {"fap": args.fap}
    settings = SearchSettings(threshold=args.threshold, n_nulls=args.nulls,
                              n_samples=args.samples, seed=args.seed, skip_bad=args.skip_bad,
                              **fap)
    settings.check()
    model = load_model(args.model or (models_dir() / "inference" / "default.toml"))
    inputs = list(args.inputs)
    if args.from_archive:
        from gaiacbp.survey import read_hosts
        from gaiacbp.survey.fetch import fetch_epochs

        ids = read_hosts(args.hosts).source_id
        inputs.append(str(fetch_epochs(ids, args.from_archive, url=args.archive_url,
                                       progress=not args.json)))
    elif args.archive_url:
        raise InputError("search: --archive-url needs --from-archive CACHE")
    if not inputs:
        raise InputError("search: give the epoch files (files, folders or globs) to search, "
                         "or --from-archive CACHE")
    report = run_search(inputs, args.hosts, out, model, settings, scheduler=args.scheduler,
                        n_workers=args.workers, worker_setup=enable_x64,
                        progress=not args.json)
    figures = _figures(out) if not args.no_plots else []
    if args.json:
        dump({**report, "figures": [str(f) for f in figures]})
        return 0
    _print_report(report, figures)
    return 0


def _figures(out: Path) -> list[Path]:
    from gaiacbp.io import read_table
    from gaiacbp.plots import plot_search_candidate, plot_search_summary

    cand = read_table(out / "candidates.ecsv")
    det_path = out / "detections.ecsv"
    det = read_table(det_path) if det_path.exists() else None
    paths = [plot_search_summary(cand, det, out / "search_summary.png")]
    for row in det if det is not None else []:
        paths.append(plot_search_candidate(row, out / "candidates" / f"{row['host_id']}.png"))
    return paths


def _print_report(r: dict, figures) -> None:
    thr = r["threshold"]
    how = (f"pooled from {thr['n_null']} null fits, FAP {thr['fap']:.2g}" if thr["n_null"]
           else "fixed")
    print(f"searched {r['n_searched']} of {r['n_read']} sources read; threshold Δχ² > "
          f"{thr['value']:.1f} ± {thr['error']:.1f} ({how})")
    for name, n in r["classes"].items():
        print(f"  {name:>22}: {n}")
    print(f"  {'detections':>22}: {r['n_detections']} (with posterior samples)")
    if r["outside_mass_support"]:
        print(f"  not in detections.ecsv: {len(r['outside_mass_support'])} that pass the rule but "
              f"that the model cannot take (no mass sample in its support, or no detectable "
              f"planet at its host; listed in report.json)")
    for key, what in (("not_in_hosts", "sources in the epochs but not in the hosts table"),
                      ("hosts_without_epochs", "hosts without epochs"),
                      ("too_few_transits", "sources with too few transits to fit")):
        if r[key]:
            print(f"  not searched: {len(r[key])} {what} (listed in report.json)")
    for k, f in r["files"].items():
        print(f"wrote {f} ({k})")
    for f in figures[:1]:
        print(f"wrote {f} (+{len(figures) - 1} candidate figures)")


def add_commands(sub) -> None:
    s = sub.add_parser("search", help="search DR4 epoch astrometry for circumbinary planets: "
                       "epoch files + hosts table -> survey, detections, candidates")
    s.add_argument("inputs", nargs="*", metavar="INPUT",
                   help="DR4 epoch files in any archive format (per-source DataLink files, "
                   "folders, globs, bulk multi-source files)")
    s.add_argument("--hosts", required=True, help="hosts table (ECSV/FITS/CSV): source_id, "
                   "m1, m2 [Msun], distance_pc (or parallax_mas), gmag and, where known, "
                   "p_bin_day, e_bin and m_bin_err [Msun]")
    s.add_argument("--out", required=True, help="output folder (new or empty; an interrupted "
                   "search in it is resumed)")
    s.add_argument("--from-archive", metavar="CACHE",
                   help="fetch each host's EPOCH_ASTROMETRY product from the Gaia archive "
                   "(astroquery's DataLink) into the folder CACHE (a rerun fetches only what "
                   "is missing), then search it")
    s.add_argument("--archive-url", metavar="URL",
                   help="--from-archive: the archive's address (default ESA's, "
                   "https://gea.esac.esa.int/)")
    s.add_argument("--model", help="the population model the detections are for (default "
                   "models/inference/default.toml): a fixed k gives posteriors conditional on "
                   "P_p = k P_bin, a period-ratio law marginal ones; its mass support")
    s.add_argument("--fap", type=probability, default=None,
                   help="false-alarm probability per source of the pooled threshold "
                   "(default 2.5e-6: < 0.1 false detections in the fiducial 200-pc survey)")
    s.add_argument("--threshold", type=float, metavar="DCHI2",
                   help="a fixed Δχ² threshold instead of pooled null fits")
    s.add_argument("--nulls", type=positive_int, default=2048,
                   help="pooled null fits of the threshold (default 2048)")
    s.add_argument("--samples", type=positive_int, default=1000,
                   help="posterior samples per detection (default 1000)")
    s.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    s.add_argument("--skip-bad", action="store_true",
                   help="report a bad source of a bulk file and go on (default: refuse)")
    s.add_argument("--no-plots", action="store_true", help="write no figures")
    cluster_options(s)
    s.set_defaults(func=cmd_search)


__all__ = ["add_commands", "cmd_search"]
