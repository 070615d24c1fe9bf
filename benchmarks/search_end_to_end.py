"""The road a user takes, end to end, over several seeds: an epoch-level mock written as DR4
archive files → ``gaiacbp search`` → ``gaiacbp fit`` of the search's outputs.

Per seed: ``gaiacbp mock --level epochs --write-epochs --null-fraction 1`` (every binary of the
survey simulated and written, so that the search sees the whole survey; a mock already in the
work folder is reused, the search is run afresh), ``gaiacbp search`` with
the pooled threshold, and ``gaiacbp fit S/detections.ecsv --survey S/survey.ecsv`` with the
default inference model. Printed and stored (``benchmarks/results/search_end_to_end.json``): the
agreement of the search's detection list with the mock's own, the pooled threshold, and whether
each hyperparameter's truth lies inside its 90 % interval.

    python benchmarks/search_end_to_end.py [--seeds 1 2 3] [--r-max 40] [--nulls 1024]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "search_end_to_end.json"
NAMES = ("eta", "mass_slope", "mass_max_mj", "sigma_phi_deg")


def run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gaiacbp.cli.main", *cmd], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def one_seed(seed: int, work: Path, r_max: float, threshold: float, nulls: int) -> dict:
    from astropy.table import Table

    m, s = work / f"mock_{seed}", work / f"search_{seed}"
    t_mock = 0.0  # a mock already in the work folder is reused
    if not (m / "truth.json").exists():
        t_mock = run(["mock", "--level", "epochs", "--write-epochs", "--null-fraction", "1",
                      "--set", f"mock.r_max_pc={r_max}", "--threshold", str(threshold),
                      "--seed", str(seed), "--out", str(m), "--json"])
    t_search = run(["search", str(m / "epochs"), "--hosts", str(m / "hosts.ecsv"), "--out",
                    str(s), "--nulls", str(nulls), "--seed", str(seed), "--no-plots",
                    "--json"])
    report = json.loads((s / "report.json").read_text())
    mock_det = {str(int(h[1:])) for h in Table.read(m / "detections.ecsv")["host_id"]}
    det_path = s / "detections.ecsv"
    found = set(Table.read(det_path)["host_id"].astype(str)) if det_path.exists() else set()
    n_src = report["n_searched"]
    agree = n_src - len(mock_det ^ found)
    t_fit = run(["fit", str(det_path), "--survey", str(s / "survey.ecsv"), "--truth",
                 str(m / "truth.json"), "--out", str(s / "post.nc"), "--seed", str(seed),
                 "--json"])
    import arviz as az

    post = az.from_netcdf(s / "post.nc").posterior
    truth = json.loads((m / "truth.json").read_text())["hyperparameters"]
    inside = {}
    for k in NAMES:
        lo, hi = np.quantile(np.asarray(post[k]).ravel(), [0.05, 0.95])
        inside[k] = {"truth": truth[k], "q05": float(lo), "q95": float(hi),
                     "inside": bool(lo <= truth[k] <= hi)}
    return {"seed": seed, "n_sources": n_src, "mock_detections": len(mock_det),
            "search_detections": len(found), "both": len(mock_det & found),
            "agreement_fraction": agree / n_src, "threshold": report["threshold"]["value"],
            "threshold_err": report["threshold"]["error"], "inside_90": inside,
            "wall_s": {"mock": t_mock, "search": t_search, "fit": t_fit}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--r-max", type=float, default=40.0)
    ap.add_argument("--threshold", type=float, default=60.0,
                    help="the mock's detection threshold (Δχ²)")
    ap.add_argument("--nulls", type=int, default=1024)
    ap.add_argument("--work", default="/tmp/gaiacbp_search_e2e")
    a = ap.parse_args()
    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    for seed in a.seeds:
        shutil.rmtree(work / f"search_{seed}", ignore_errors=True)
    rows = []
    for seed in a.seeds:
        r = one_seed(seed, work, a.r_max, a.threshold, a.nulls)
        rows.append(r)
        ins = " ".join(f"{k} {'in' if v['inside'] else 'OUT'}" for k, v in r["inside_90"].items())
        print(f"seed {seed}: {r['n_sources']} sources, detections mock {r['mock_detections']} "
              f"search {r['search_detections']} (both {r['both']}), agreement "
              f"{r['agreement_fraction']:.4f}, threshold {r['threshold']:.1f} ± "
              f"{r['threshold_err']:.1f}; {ins}", flush=True)
    n_in = sum(v["inside"] for r in rows for v in r["inside_90"].values())
    n_all = sum(len(r["inside_90"]) for r in rows)
    summary = {"r_max_pc": a.r_max, "seeds": a.seeds, "inside_90": n_in, "of": n_all,
               "load_avg_1min": os.getloadavg()[0], "rows": rows}
    RESULTS.write_text(json.dumps(summary, indent=1) + "\n")
    print(f"truths inside their 90% intervals: {n_in} of {n_all}; wrote {RESULTS}")


if __name__ == "__main__":
    main()
