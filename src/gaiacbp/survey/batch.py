"""The search's two campaigns, one shard per batch (:mod:`gaiacbp.campaign`, resumable on Dask).

* :func:`null_batch` — null fits for the pooled threshold: the shard's sources are fitted by
  the cascade, then ``n_per_source`` null copies of each (its fitted one-orbit model plus
  noise at its errors, :func:`gaiacbp.astrometry.detection.null_statistics`) are fitted again;
  the planet's Δχ² of every copy comes back with the source's number of transits.
* :func:`search_batch` — the search proper at the survey's threshold: the cascade, the
  detection rule, each source's own selection (:mod:`.selection`) and, for the sources that
  pass the rule, Laplace posterior samples in the catalogue's format
  (:func:`.detections.detection_table`). Each batch writes its arrays to ``parts/`` (the
  selection as ``part_000123.npz``, the detections as ``det_000123.ecsv``) before it returns
  its per-source numbers, so a batch on disk is complete.

Random draws come from :func:`gaiacbp.campaign.batch_key` of the campaign's seed and the batch
index only: a resumed or redistributed search gives bit-identical results.
"""

import os
from pathlib import Path

import jax
import numpy as np

from gaiacbp.astrometry.agis import gof_f2
from gaiacbp.astrometry.detection import fit_rows, fit_width, null_statistics
from gaiacbp.astrometry.epochs import EpochBatch, pad_epochs
from gaiacbp.astrometry.fitting import orbit_solution, take_systems
from gaiacbp.astrometry.injection import PERIOD_TOLERANCE
from gaiacbp.astrometry.posterior import laplace_posterior
from gaiacbp.campaign import batch_key

from .classify import binary_seen, classify, passes_rule
from .detections import LAPLACE_OVERSAMPLING, detection_table
from .selection import source_selection
from .shards import load_shard


def fit_shard(shards, index: int, span: float):
    """Shard ``index``: its ids, padded rows, hosts, binary flags and the cascade's fits."""
    ids, ep, host = load_shard(shards, index)
    rows = pad_epochs(ep, n_max=fit_width(max(len(e.t) for e in ep)))
    isb = np.ones(len(ids), bool)
    return ids, rows, host, isb, fit_rows(*rows, isb, span)


def null_batch(index: int, seed: int, *, shards: str, shard_of_batch: list, n_per_source: int,
               span: float) -> dict:
    """Null Δχ² of the sources of shard ``shard_of_batch[index]`` (module docstring)."""
    ids, rows, _, isb, res = fit_shard(shards, shard_of_batch[index], span)
    null = null_statistics(batch_key(seed, index), res, rows, isb, n_null=n_per_source,
                           span=span)
    return {"n_transits": np.asarray(res.n_obs).tolist(), "null_delta_chi2": null.tolist()}


def _orbit_table(res, ids, rows: EpochBatch, span: float) -> dict:
    """The per-source numbers of a fitted shard."""
    n = np.asarray(res.n_obs)
    inv_var = np.where(rows.mask, rows.sigma, np.inf) ** -2.0
    chi5 = np.asarray(res.five.chi2)
    orbit, binary, planet = (orbit_solution(res.one, 0), orbit_solution(res.two, 0),
                             orbit_solution(res.two, 1))
    return {
        "source_id": [int(s) for s in ids], "n_transits": n.tolist(),
        "chi2_five_param": chi5.tolist(), "uwe": np.sqrt(chi5 / np.maximum(n - 5, 1)).tolist(),
        "f2": np.asarray(gof_f2(chi5, n - 5)).tolist(),
        "delta_chi2_orbit": np.asarray(res.delta_chi2_orbit).tolist(),
        "delta_chi2_planet": np.asarray(res.delta_chi2_planet).tolist(),
        **{f"{name}_{k}": np.asarray(getattr(sol, field)).tolist()
           for name, sol in (("orbit", orbit), ("binary", binary), ("planet", planet))
           for k, field in (("period_day", "period_day"), ("ecc", "ecc"), ("a0_mas", "a_mas"))},
        "parallax_mas": np.asarray(res.two.linear[:, 2]).tolist(),
        # the transits' error as one number: (mean of 1/σ²)^(-1/2) [mas]
        "sigma_eff_mas": (np.sum(inv_var, 1) / n).__pow__(-0.5).tolist(),
        "span_day": span,
    }


def search_batch(index: int, seed: int, *, shards: str, parts: str, threshold: float,
                 span: float, n_samples: int, period_ratio: float | None = None,
                 period_tolerance: float = PERIOD_TOLERANCE) -> dict:
    """Search the sources of shard ``index`` at the Δχ² ``threshold`` (module docstring)."""
    ids, rows, host, isb, res = fit_shard(shards, index, span)
    out = _orbit_table(res, ids, rows, span)
    p_bin = np.asarray(host["p_bin_day"], float)
    ok = passes_rule(np.asarray(res.delta_chi2_planet), np.asarray(res.delta_chi2_orbit),
                     np.asarray(res.two.period_day[:, 0]), p_bin, threshold,
                     period_tolerance=period_tolerance)
    out["passes_rule"] = ok.tolist()
    out["classification"] = classify(ok, np.asarray(res.delta_chi2_orbit),
                                     np.asarray(res.one.period_day[:, 0]),
                                     np.asarray(res.two.period_day[:, 1]), threshold,
                                     span=data_spans(rows))
    orbits = np.stack([res.one.period_day[:, 0], res.one.ecc[:, 0], res.one.t_peri_day[:, 0]], 1)
    alpha = np.array(source_selection(rows, orbits, isb, threshold, span))
    seen = binary_seen(np.asarray(res.delta_chi2_orbit), orbits[:, 0],
                       np.asarray(res.two.period_day[:, 0]), p_bin, threshold)
    alpha[~seen] = np.inf  # no planet passes the rule where the binary's orbit does not show
    out["binary_seen"] = seen.tolist()
    parts = Path(parts)
    parts.mkdir(parents=True, exist_ok=True)
    tmp = parts / f"part_{index:06d}.tmp.npz"
    np.savez(tmp, source_id=np.asarray(ids, np.int64), alpha_lim=alpha)
    os.replace(tmp, parts / f"part_{index:06d}.npz")
    det = np.flatnonzero(ok)
    out["n_detections"] = int(det.size)
    if det.size:
        _write_detections(parts / f"det_{index:06d}.ecsv", rows, res, det, ids, host,
                          batch_key(seed, index), span, n_samples, period_ratio)
    return out


def data_spans(rows: EpochBatch) -> np.ndarray:
    """Each padded row's data span [d]."""
    t = np.where(rows.mask, rows.t, np.nan)
    return np.nanmax(t, 1) - np.nanmin(t, 1)


def _write_detections(path: Path, rows: EpochBatch, res, det, ids, host, key, span: float,
                      n_samples: int, period_ratio: float | None) -> None:
    """Laplace posterior samples of the detected sources ``det`` as a detection table: with a
    ``period_ratio`` k, conditional on the planet's period at k × the fitted binary period (what
    the fixed-k population model's per-detection term needs, as in the epoch-level mocks);
    without, marginal over the period (the period-ratio population)."""
    from gaiacbp.io import write_table

    k_post, k_tab = jax.random.split(key)
    data = EpochBatch(*(np.asarray(x)[det] for x in rows))
    m_bin = (np.asarray(host["m1"]) + np.asarray(host["m2"]))[det]
    fixed = (None if period_ratio is None
             else period_ratio * np.asarray(res.two.period_day)[det, 0])
    post = laplace_posterior(data, take_systems(res, det), is_binary=True, m_bin=m_bin,
                             m_bin_err=np.asarray(host["m_bin_err"])[det], key=k_post,
                             span_day=span, chunk_size=None, planet_period_day=fixed,
                             n_samples=LAPLACE_OVERSAMPLING * n_samples)
    table = detection_table(post, np.asarray([str(int(s)) for s in np.asarray(ids)[det]]),
                            key=k_tab, n_samples=n_samples)
    tmp = path.with_suffix(".tmp.ecsv")
    write_table(table, tmp)
    os.replace(tmp, path)


__all__ = ["data_spans", "fit_shard", "null_batch", "search_batch"]
