r"""The survey's Δχ² threshold from pooled null fits: one null distribution, not 64 per source.

``gaiacbp epochs fit`` sets each source's threshold from 64 null copies of that source
(:mod:`gaiacbp.astrometry.detection`, step 2). A survey instead pools the nulls: null copies of
sources spread evenly over the input (:func:`null_plan`: every k-th shard, so that the nulls
sample the survey's range of transit counts, spans and binary periods), all fitted by the same
cascade; their Δχ² go into one exponential-tail fit (:func:`gaiacbp.astrometry.fitting.
false_alarm_threshold`) at the survey's false-alarm probability, with its error. 2048 pooled
nulls give a tail of 205 values where one source's 64 give 12.

Whether the null distribution depends on the source is measured, not assumed: the pooled nulls
are also split by number of transits (terciles), and each class's threshold is reported with its
error beside the pooled one (``report.json``). ``benchmarks/search_thresholds.py`` compares the
pooled threshold with per-source bootstraps.
"""

import math

import numpy as np

from gaiacbp.astrometry.fitting import false_alarm_threshold

DEFAULT_NULLS: int = 2048


def null_plan(n_shards: int, n_sources: int, n_nulls: int, shard_size: int) -> tuple[list, int]:
    """(the shards whose sources get null copies, null copies per source): ``n_nulls`` or more
    nulls from shards spread evenly over the input."""
    per_source = max(1, math.ceil(n_nulls / max(n_sources, 1)))
    n_batches = min(n_shards, max(1, math.ceil(n_nulls / (per_source * shard_size))))
    shards = sorted({int(i * n_shards // n_batches) for i in range(n_batches)})
    return shards, per_source


def _tail(n: int) -> float:
    return min(0.5, max(0.1, 12.0 / max(n, 1)))


def pooled_threshold(n_transits, null_delta_chi2, fap: float) -> dict:
    """The pooled threshold (module docstring) from null Δχ² [n, per-source] of sources with
    ``n_transits`` [n]: ``value``, ``error``, the tail model and the thresholds of the transit
    terciles."""
    nt = np.asarray(n_transits, float)
    d = np.asarray(null_delta_chi2, float).reshape(nt.size, -1)
    thr = false_alarm_threshold(d, fap, tail_fraction=_tail(d.size))
    out = {"value": thr.value, "error": thr.error, "fap": fap, "n_null": thr.n_null,
           "n_tail": thr.n_tail, "tail_start": thr.u, "tail_scale": thr.scale, "classes": []}
    edges = np.quantile(nt, [0.0, 1 / 3, 2 / 3, 1.0])
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (nt >= lo) & (nt <= hi)
        if sel.sum() * d.shape[1] < 60:
            continue
        t = false_alarm_threshold(d[sel], fap, tail_fraction=_tail(d[sel].size))
        out["classes"].append({"n_transits": [float(lo), float(hi)], "value": t.value,
                               "error": t.error, "n_null": t.n_null})
    return out


__all__ = ["DEFAULT_NULLS", "null_plan", "pooled_threshold"]
