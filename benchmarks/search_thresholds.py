"""The search's pooled threshold against per-source bootstraps (the ``gaiacbp epochs fit`` way).

For ``--sources`` sources of a finished search (spread over its shards), each source's own
threshold from ``--per-source`` null copies of it (:func:`gaiacbp.astrometry.detection.
null_statistics`, the exponential tail of :func:`gaiacbp.astrometry.fitting.
false_alarm_threshold` at the search's FAP), beside the search's pooled threshold and its
classes. Printed per source with its number of transits and binary period, and summarised:
the spread of the per-source thresholds against their own errors (a χ² about the pooled value)
says whether one pooled threshold describes the sources. Stored in
``benchmarks/results/search_thresholds.json``.

    python benchmarks/search_thresholds.py SEARCH_DIR [--sources 16] [--per-source 64]
"""

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "search_thresholds.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("search")
    ap.add_argument("--sources", type=int, default=16)
    ap.add_argument("--per-source", type=int, default=64)
    a = ap.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    from gaiacbp.astrometry.detection import (
        fit_rows,
        fit_width,
        null_statistics,
        snapped_span,
    )
    from gaiacbp.astrometry.epochs import pad_epochs
    from gaiacbp.astrometry.fitting import false_alarm_threshold
    from gaiacbp.survey.shards import load_shard

    s = Path(a.search)
    index = json.loads((s / "shards" / "shards.json").read_text())
    report = json.loads((s / "report.json").read_text())
    pooled = report["threshold"]
    span = snapped_span(index["span_day"])
    picks = []
    per_shard = int(np.ceil(a.sources / index["n_shards"]))
    for i in range(index["n_shards"]):
        ids, ep, host = load_shard(s / "shards", i)
        step = max(1, len(ids) // per_shard)
        picks += [(ids[j], ep[j], host["p_bin_day"][j]) for j in range(0, len(ids), step)]
    picks = picks[: a.sources]
    ep = [p[1] for p in picks]
    rows = pad_epochs(ep, n_max=fit_width(max(len(e.t) for e in ep)))
    isb = np.ones(len(ep), bool)
    t0 = time.perf_counter()
    res = fit_rows(*rows, isb, span)
    null = null_statistics(jax.random.key(11), res, rows, isb, n_null=a.per_source, span=span)
    wall = time.perf_counter() - t0
    tail = min(0.5, max(0.1, 12.0 / a.per_source))
    out = []
    for j, (sid, e, p_bin) in enumerate(picks):
        th = false_alarm_threshold(null[j], pooled["fap"], tail_fraction=tail)
        out.append({"source_id": int(sid), "n_transits": len(e.t), "p_bin_day": float(p_bin),
                    "threshold": th.value, "error": th.error})
        print(f"{int(sid):>20d} {len(e.t):4d} transits, P_bin {p_bin:8.1f} d: "
              f"{th.value:6.1f} ± {th.error:5.1f}")
    v = np.array([r["threshold"] for r in out])
    err = np.array([r["error"] for r in out])
    chi2 = float(np.sum(((v - pooled["value"]) / np.hypot(err, pooled["error"])) ** 2))
    all_nulls = false_alarm_threshold(null, pooled["fap"], tail_fraction=max(0.1, 12 / null.size))
    summary = {"pooled": pooled, "per_source_mean": float(v.mean()),
               "per_source_sd": float(v.std(ddof=1)), "per_source_median_error":
               float(np.median(err)), "chi2_about_pooled": chi2, "dof": len(v),
               "these_nulls_pooled": {"value": all_nulls.value, "error": all_nulls.error},
               "null_fits": int(null.size), "wall_s": wall,
               "load_avg_1min": os.getloadavg()[0], "sources": out}
    print(f"pooled {pooled['value']:.1f} ± {pooled['error']:.1f} ({pooled['n_null']} nulls); "
          f"per source mean {v.mean():.1f}, sd {v.std(ddof=1):.1f}, median error "
          f"{np.median(err):.1f}; χ² about pooled {chi2:.1f} / {len(v)}; these "
          f"{null.size} nulls pooled: {all_nulls.value:.1f} ± {all_nulls.error:.1f}")
    RESULTS.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
