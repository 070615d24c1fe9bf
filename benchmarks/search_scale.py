"""``gaiacbp search`` at scale: wall time and peak memory for N sources on this machine.

The input is an epoch-level mock's bulk DR4 Parquet file (``gaiacbp mock --level epochs
--write-epochs``) replicated with new source ids up to N sources (the replicas differ in their
ids only), with its hosts table replicated alike; the search runs with its defaults (pooled
threshold from 2048 null fits) on a local cluster of ``--workers`` single-threaded workers.
Peak memory is the largest sum of the resident sets of the command and its workers, sampled
every 0.5 s. Stored in ``benchmarks/results/search_scale.json``.

    python benchmarks/search_scale.py MOCK_DIR --sources 10000 [--workers 2]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results" / "search_scale.json"


def replicate(mock: Path, n: int, work: Path) -> tuple[Path, Path]:
    import pyarrow as pa
    import pyarrow.parquet as pq
    from astropy.table import Table, vstack

    src = pq.read_table(mock / "epochs" / "epochs.parquet")
    hosts = Table.read(mock / "hosts.ecsv")
    ids = np.unique(np.asarray(src["source_id"]))
    copies = int(np.ceil(n / ids.size))
    out = work / "epochs.parquet"
    work.mkdir(parents=True, exist_ok=True)
    writer = None
    h_rows = []
    for c in range(copies):
        keep = ids[: n - c * ids.size] if (c + 1) * ids.size > n else ids
        t = src.filter(pa.compute.is_in(src["source_id"], pa.array(keep)))
        t = t.set_column(0, "source_id", pa.array(np.asarray(t["source_id"]) + c * 10**7))
        writer = writer or pq.ParquetWriter(out, t.schema)
        writer.write_table(t)
        h = hosts[np.isin(hosts["source_id"], keep)]
        h["source_id"] = h["source_id"] + c * 10**7
        h_rows.append(h)
    writer.close()
    hp = work / "hosts.ecsv"
    vstack(h_rows).write(hp, overwrite=True)
    return out, hp


def peak_rss(proc: subprocess.Popen, peak: list) -> None:
    import psutil

    p = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            rss = p.memory_info().rss + sum(c.memory_info().rss
                                            for c in p.children(recursive=True))
            peak[0] = max(peak[0], rss)
        except psutil.Error:
            pass
        time.sleep(0.5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mock")
    ap.add_argument("--sources", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--work", default="/tmp/gaiacbp_search_scale")
    ap.add_argument("--nulls", type=int, default=2048)
    a = ap.parse_args()
    work = Path(a.work) / str(a.sources)
    epochs, hosts = replicate(Path(a.mock), a.sources, work)
    out = work / "search"
    shutil.rmtree(out, ignore_errors=True)  # a fresh search, not a resumed one
    cmd = [sys.executable, "-m", "gaiacbp.cli.main", "search", str(epochs), "--hosts",
           str(hosts), "--out", str(out), "--workers", str(a.workers), "--nulls", str(a.nulls),
           "--no-plots", "--json"]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    peak = [0]
    th = threading.Thread(target=peak_rss, args=(proc, peak))
    th.start()
    out_text = proc.communicate()[0]
    th.join()
    wall = time.perf_counter() - t0
    report = json.loads(out_text)
    stages = {p.name: json.loads((p / "campaign.json").read_text()) for p in
              (out / "nulls", out / "campaign") if (p / "campaign.json").exists()}
    row = {"sources": a.sources, "workers": a.workers, "wall_s": wall,
           "peak_rss_gb": peak[0] / 2**30, "n_searched": report["n_searched"],
           "threshold": report["threshold"]["value"],
           "threshold_err": report["threshold"]["error"], "n_nulls": a.nulls,
           "batches": {k: v["n_batches"] for k, v in stages.items()},
           "load_avg_1min_start": load0, "load_avg_1min_end": os.getloadavg()[0]}
    print(json.dumps(row, indent=1))
    old = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
    RESULTS.write_text(json.dumps([*old, row], indent=1) + "\n")


if __name__ == "__main__":
    main()
