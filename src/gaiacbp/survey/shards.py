"""The search's input, streamed once into shards: bounded memory whatever the input's size.

:func:`write_shards` reads the epoch files source by source
(:func:`gaiacbp.astrometry.epochs.iter_sources`), matches each source with its row of the
hosts table and writes every :data:`SHARD_SIZE` matched sources as one ``shard_000123.npz``
(transits concatenated, with offsets, and the hosts' columns), each written whole (a temporary
file, then a rename). ``shards.json`` records what was read: the input files (name, size,
modification time), the sources, those in the epochs but not in the hosts table and the reverse,
those with too few transits to be fitted, and the data span. A rerun on the same input reuses
the shards; a different input in the same folder is refused.
"""

import json
import os
from pathlib import Path

import numpy as np

from gaiacbp.astrometry.detection import MIN_TRANSITS
from gaiacbp.astrometry.epochs import Epochs, epoch_files, iter_sources
from gaiacbp.io import InputError, dumps_json

from .hosts import Hosts

SHARD_SIZE: int = 256  # sources per shard (one batch of the campaign)
INDEX = "shards.json"
HOST_FIELDS = ("m1", "m2", "distance_pc", "gmag", "p_bin_day", "e_bin", "m_bin_err")


def input_fingerprint(inputs) -> list[dict]:
    """Each epoch file the ``inputs`` name: path, size [bytes] and modification time [ns]."""
    out = []
    for path in inputs:
        for f in epoch_files(path):
            st = f.stat()
            out.append({"path": str(Path(f).resolve()), "size": st.st_size,
                        "mtime_ns": st.st_mtime_ns})
    return out


def _save(path: Path, arrays: dict) -> None:
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _shard_arrays(block: list, hosts: Hosts, index: dict) -> dict:
    ep = [e for e, _ in block]
    rows = np.array([index[i.source_id] for _, i in block], int)
    lengths = np.array([len(e.t) for e in ep])
    out = {"source_id": np.array([i.source_id for _, i in block], np.int64),
           "offsets": np.concatenate([[0], np.cumsum(lengths)]),
           "ra": np.array([i.ra0 for _, i in block]), "dec": np.array([i.dec0 for _, i in block])}
    for k in Epochs._fields:
        out[k] = np.concatenate([np.asarray(getattr(e, k), float) for e in ep])
    for k in HOST_FIELDS:
        out[k] = np.asarray(getattr(hosts, k), float)[rows]
    return out


def write_shards(inputs, hosts: Hosts, folder: str | Path, *, skip_bad: bool = False,
                 progress: bool = True) -> dict:
    """Stream the epoch files ``inputs`` into shards in ``folder`` (module docstring) and return
    the index (also in ``folder``/``shards.json``)."""
    folder = Path(folder)
    fingerprint = input_fingerprint(inputs)
    path = folder / INDEX
    if path.exists():
        have = json.loads(path.read_text())
        if have.get("inputs") == fingerprint and have.get("complete"):
            return have
        if have.get("inputs") != fingerprint:
            raise InputError(f"{folder}: holds the shards of other input files; use another "
                             f"--out, or delete it to start afresh")
    folder.mkdir(parents=True, exist_ok=True)
    index = hosts.index()
    seen, no_host, few = set(), [], []
    block, n_shards, span = [], 0, [np.inf, -np.inf]
    from tqdm import tqdm

    bar = tqdm(desc="reading epochs", unit="source", disable=not progress)
    for path_in in inputs:
        for e, info in iter_sources(path_in, skip_bad=skip_bad):
            bar.update()
            sid = int(info.source_id)
            if sid not in index:
                no_host.append(sid)
                continue
            seen.add(sid)
            if len(e.t) < MIN_TRANSITS:
                few.append([sid, len(e.t)])
                continue
            span = [min(span[0], float(np.min(e.t))), max(span[1], float(np.max(e.t)))]
            block.append((e, info))
            if len(block) == SHARD_SIZE:
                _save(folder / f"shard_{n_shards:06d}.npz", _shard_arrays(block, hosts, index))
                n_shards, block = n_shards + 1, []
    bar.close()
    if block:
        _save(folder / f"shard_{n_shards:06d}.npz", _shard_arrays(block, hosts, index))
        n_shards += 1
    n_searched = sum(len(np.load(folder / f"shard_{i:06d}.npz")["source_id"])
                     for i in range(n_shards))
    out = {"inputs": fingerprint, "n_shards": n_shards, "n_searched": n_searched,
           "n_read": len(seen) + len(no_host), "not_in_hosts": no_host,
           "hosts_without_epochs": [int(s) for s in hosts.source_id if int(s) not in seen],
           "too_few_transits": few, "min_transits": MIN_TRANSITS,
           "span_day": span[1] - span[0] if n_shards else float("nan"), "complete": True}
    path.write_text(dumps_json(out, indent=1) + "\n")
    return out


def load_shard(folder: str | Path, i: int) -> tuple[np.ndarray, list[Epochs], dict]:
    """Shard ``i``: source ids, their :class:`Epochs` and their hosts' columns."""
    with np.load(Path(folder) / f"shard_{i:06d}.npz") as z:
        d = {k: z[k] for k in z.files}
    off = d["offsets"]
    ep = [Epochs(*(d[k][off[j]:off[j + 1]] for k in Epochs._fields))
          for j in range(len(d["source_id"]))]
    return d["source_id"], ep, {k: d[k] for k in (*HOST_FIELDS, "ra", "dec")}


__all__ = ["INDEX", "SHARD_SIZE", "input_fingerprint", "load_shard", "write_shards"]
