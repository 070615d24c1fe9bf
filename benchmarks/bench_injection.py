"""Throughput of injection–recovery campaigns (``gaiacbp pdet build``) on a local Dask cluster.

Reads finished campaign folders (or runs a small one) and reports, per campaign: systems, wall
time of the run that fitted them (the progress bar's total, given with ``--wall``, or the sum
over batches / workers), CPU seconds per system (each batch records its own), systems per
second, the extrapolated time for 10⁵ systems on this machine and on N workers, and what moves
per task (the pickled parameters in, the JSON result out).

    .venv/bin/python benchmarks/bench_injection.py /tmp/pdet-dr4.campaign --wall 1012
    .venv/bin/python benchmarks/bench_injection.py --run 2048 --workers 2   # a fresh campaign
    .venv/bin/python benchmarks/bench_injection.py --append /tmp/new.campaign --wall 700
"""

import argparse
import json
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

from _harness import machine_info, write_json

RESULTS = Path(__file__).resolve().parent / "results"


def summarize(folder: Path, wall_s: float | None, workers: int) -> dict:
    from gaiacbp.campaign import read_campaign

    manifest, batches = read_campaign(folder)
    n_sys = sum(len(b["snr"]) for b in batches.values())
    cpu = [b.get("cpu_s") for b in batches.values()]
    bw = [b.get("wall_s") for b in batches.values()]
    out_bytes = [len((folder / f"batch_{i:06d}.json").read_bytes()) for i in batches]
    if wall_s is None and all(w is not None for w in bw):
        wall_s = sum(bw) / workers
    rate = n_sys / wall_s if wall_s else None
    params = manifest["params"]
    return {
        "campaign": str(folder), "mission": params["settings"]["window"],
        "systems": n_sys, "batches": len(batches), "batch_size": params["n_systems"],
        "workers": workers, "wall_s": wall_s, "systems_per_s": rate,
        "hours_for_1e5": 1e5 / rate / 3600 if rate else None,
        "cpu_s_per_system": (sum(cpu) / n_sys) if all(c is not None for c in cpu) else None,
        "result_bytes_per_task": sum(out_bytes) / len(out_bytes),
        "params_bytes_per_task": len(pickle.dumps(params)),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", type=Path, help="finished campaign folders")
    ap.add_argument("--wall", type=float, nargs="*", help="wall time of each folder's run [s]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--run", type=int, metavar="N", help="run a fresh DR4 campaign of N systems")
    ap.add_argument("--append", action="store_true",
                    help="keep the campaigns already in results/injection.json (earlier runs)")
    args = ap.parse_args(argv)
    rows = []
    if args.run:
        from gaiacbp.cli.main import main as cli

        tmp = Path(tempfile.mkdtemp())
        t0 = time.perf_counter()
        rc = cli(["pdet", "build", "--set", "gaia.mission=dr4", "--injections", str(args.run),
                  "--threshold", "61", "--batch-size", "512", "--workers", str(args.workers),
                  "--out", str(tmp / "t.ecsv"), "--json"])
        if rc:
            sys.exit(rc)
        rows.append(summarize(tmp / "t.campaign", time.perf_counter() - t0, args.workers))
    walls = args.wall or [None] * len(args.folders)
    for folder, wall in zip(args.folders, walls, strict=True):
        rows.append(summarize(folder, wall, args.workers))
    for r in rows:
        print(json.dumps(r))
    out = RESULTS / "injection.json"
    if args.append and out.exists():
        rows = json.loads(out.read_text())["campaigns"] + rows
    write_json(out, {"machine": machine_info(), "load_avg": os.getloadavg()[0],
                     "campaigns": rows})


if __name__ == "__main__":
    main()
