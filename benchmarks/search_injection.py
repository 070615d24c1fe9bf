"""The check of the search's per-source selection: planets injected into the searched sources'
own epochs (:mod:`gaiacbp.survey.injection`), the recovered fraction against the P_det each
source's own selection predicts, in bins of mass and period (binomial 2σ of the prediction).

    python benchmarks/search_injection.py SEARCH_DIR [SEARCH_DIR ...] [--repeats 4]

SEARCH_DIR: the output folder of a ``gaiacbp search`` (its shards and threshold are reused).
Stored in ``benchmarks/results/search_injection.json``.
"""

import argparse
import json
import os
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "search_injection.json"
MASS_EDGES = [0.1, 0.5, 1.0, 2.0, 4.0, 8.0, 30.0]
PERIOD_EDGES = [2.0, 100.0, 400.0, 1000.0, 2100.0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("searches", nargs="+")
    ap.add_argument("--repeats", type=int, default=4, help="injections per source")
    a = ap.parse_args()
    from gaiacbp.astrometry.detection import snapped_span
    from gaiacbp.campaign import run_campaign
    from gaiacbp.cli._common import enable_x64
    from gaiacbp.survey.injection import compare_bins, injection_batch

    rows = {k: [] for k in ("mass_mj", "period_day", "predicted", "recovered", "alpha_mas",
                            "period_recovered", "delta_chi2_over_threshold", "p_inner_day",
                            "p_outer_day", "p_bin_day")}
    wall = 0.0
    for s in map(Path, a.searches):
        index = json.loads((s / "shards" / "shards.json").read_text())
        thr = json.loads((s / "report.json").read_text())["threshold"]["value"]
        span = snapped_span(index["span_day"])
        n = index["n_shards"]
        res = run_campaign(injection_batch, n * a.repeats, s / "injections", seed=7,
                           params={"shards": str(s / "shards"), "threshold": thr, "span": span,
                                   "shard_count": n},
                           worker_setup=enable_x64, name=f"injections {s.name}")
        wall += res.wall_s
        for r in res.results:
            for k in rows:
                rows[k] += r[k]
    bins = compare_bins(rows["mass_mj"], rows["period_day"], rows["predicted"],
                        rows["recovered"], mass_edges=MASS_EDGES, period_edges=PERIOD_EDGES)
    n_in = sum(b["within"] for b in bins)
    for b in bins:
        print(f"M {b['mass_mj'][0]:5.1f}-{b['mass_mj'][1]:5.1f} MJ, P {b['period_day'][0]:6.0f}-"
              f"{b['period_day'][1]:6.0f} d: n {b['n']:4d}, recovered {b['recovered']:.3f}, "
              f"predicted {b['predicted']:.3f} ± {b['band_2sigma']:.3f}"
              f"{'' if b['within'] else '  OUTSIDE'}")
    tot_r, tot_p = float(np.mean(rows["recovered"])), float(np.mean(rows["predicted"]))
    # why the predicted ones were missed: Δχ² below the threshold, the inner orbit not the
    # binary's, or the outer orbit not at the injected period
    arr = {k: np.asarray(v, float) for k, v in rows.items()}
    likely = (arr["predicted"] > 0.9) & (arr["recovered"] == 0)
    why = {"n_predicted_above_0.9": int((arr["predicted"] > 0.9).sum()),
           "missed": int(likely.sum()),
           "recovered_outer_period_off": int(((arr["predicted"] > 0.9) & (arr["recovered"] == 1)
                                              & (arr["period_recovered"] == 0)).sum()),
           "missed_below_threshold": int((likely & (arr["delta_chi2_over_threshold"] <= 1)).sum()),
           "missed_inner_not_binary": int((likely & (np.abs(np.log(
               arr["p_inner_day"] / arr["p_bin_day"])) > np.log(1.25))).sum())}
    print(json.dumps(why))
    print(f"{len(rows['predicted'])} injections: recovered {tot_r:.3f}, predicted {tot_p:.3f}; "
          f"{n_in} of {len(bins)} bins within 2σ; {wall:.0f} s")
    RESULTS.write_text(json.dumps({"searches": a.searches, "repeats": a.repeats,
                                   "n": len(rows["predicted"]), "recovered": tot_r,
                                   "predicted": tot_p, "bins_within": n_in,
                                   "bins": bins, "missed": why, "wall_s": wall,
                                   "load_avg_1min": os.getloadavg()[0]}, indent=1) + "\n")


if __name__ == "__main__":
    main()
