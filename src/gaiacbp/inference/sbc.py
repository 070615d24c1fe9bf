r"""Simulation-based calibration (Talts et al. 2018) of the population inference.

One replicate: draw Λ* from the prior, a mock catalogue at Λ*
(:func:`gaiacbp.inference.mock.draw_mock`), fit it
(:class:`gaiacbp.inference.sampler.NutsSampler`), and record for each hyperparameter the rank of Λ*
among L thinned posterior draws and whether Λ* lies inside the central 50% and 90% intervals. Over
many replicates the ranks are uniform on {0, …, L} and the intervals cover at their nominal rates
when the inference is calibrated; :func:`summarize_sbc` reports the coverages with their binomial
2σ bands and a χ² test of rank uniformity.

A campaign (:func:`run_sbc`, ``gaiacbp sbc``) runs the replicates in batches on Dask
(:mod:`gaiacbp.campaign`): :func:`sbc_batch` is one batch, and replicate r always uses the key
``fold_in(key(seed), r)``, whatever the batch size, the number of workers or the order of
completion. Each worker builds its sampler once (:func:`cached_sampler`) and reuses it for all
its replicates.
"""

import functools
import math

import jax
import numpy as np

from gaiacbp.config import ModelConfig

from .catalogue import detection_columns, survey_columns
from .data import prepare_data, survey_arrays
from .mock import draw_mock
from .numpyro_model import resolve_priors
from .predictive import sample_prior
from .sampler import NutsSampler

LEVELS = (0.5, 0.9)
# detections are padded to the first class that holds them (beyond the last, to its multiples)
PAD_CLASSES = (128, 512, 1024)


def run_replicate(key, model: ModelConfig, sampler: NutsSampler, *, n_rank=100):
    """One SBC replicate with ``sampler`` (reused across replicates: it compiles once per
    padding class); returns truth, ranks, coverage flags and sampler diagnostics.

    Parameters
    ----------
    key : jax.Array
        A JAX PRNG key (split for the prior draw, the mock and the fit).
    model : gaiacbp.config.ModelConfig
        The model: priors, mock generator and likelihood.
    sampler : NutsSampler
        The sampler of ``model`` (:func:`cached_sampler`).
    n_rank : int
        Number L of thinned posterior draws the truth is ranked among.

    Returns
    -------
    dict
        ``truth``: Λ* per hyperparameter, in its units (``eta`` planets per binary,
        ``mass_max_mj`` [M_J], ``sigma_phi_deg`` [deg], the slopes dimensionless);
        ``n_detected``: the mock's number of detections; ``divergences``; ``steps_mean``:
        mean leapfrog steps per iteration; per sampled hyperparameter, ``ranks`` (the number
        of the L thinned draws below Λ*, in {0, …, L}) and ``inside`` (``"0.5"``, ``"0.9"``:
        whether Λ* lies inside the central 50 % and 90 % intervals).

    Raises
    ------
    gaiacbp.io.InputError
        If the mock survey would not fit in memory
        (:func:`gaiacbp.inference.mock.draw_mock`).
    """

    k_prior, k_mock, k_fit = jax.random.split(key, 3)
    names = [k for k, v in resolve_priors(model).items() if v[0] != "fixed"]
    prior = sample_prior(k_prior, model, 1)
    truth = {k: float(v[0]) for k, v in prior.items()}
    mock = draw_mock(model, k_mock, truth=truth)
    s_cols = survey_columns(mock["survey"], model)
    d_cols, host = detection_columns(mock["detections"], s_cols["id"])
    # three padding classes keep the number of sampler compilations small
    pad = next(c for c in PAD_CLASSES if len(host) <= c or c == PAD_CLASSES[-1])
    data = prepare_data(survey_arrays(s_cols), host, d_cols, model, pad_to=pad)
    run = sampler.run(k_fit, data, progress=False)
    post = run.samples
    out = {"truth": truth, "n_detected": int(len(d_cols["mass"])),
           "divergences": run.divergences, "steps_mean": run.num_steps_mean,
           "ranks": {}, "inside": {}}
    for name in names:
        x = np.asarray(post[name]).reshape(-1)
        thin = x[np.linspace(0, len(x) - 1, n_rank).astype(int)]
        out["ranks"][name] = int(np.sum(thin < truth[name]))
        out["inside"][name] = {
            f"{lev:g}": bool(np.quantile(x, 0.5 - lev / 2) <= truth[name]
                             <= np.quantile(x, 0.5 + lev / 2))
            for lev in LEVELS
        }
    return out


def summarize_sbc(results: list[dict], *, n_rank=100, n_hist=10) -> dict:
    """Coverage per level with binomial 2σ bands, and rank-histogram χ² per hyperparameter.

    Parameters
    ----------
    results : list of dict
        :func:`run_replicate` results (e.g. ``replicate_results`` of a campaign); at least
        one.
    n_rank : int
        L, the number of thinned draws the replicates ranked the truth among (ranks in
        {0, …, L}).
    n_hist : int
        Number of bins of the rank histogram.

    Returns
    -------
    dict
        ``replicates``, ``divergent_replicates`` (replicates with any divergence) and, per
        hyperparameter: ``coverage`` (per level ``"0.5"``, ``"0.9"``: the fraction
        ``coverage`` of replicates inside, ``nominal``, the binomial 2σ half-width
        ``band_2sigma`` and ``within``), ``rank_hist`` (counts per bin), ``chi2`` and
        ``chi2_dof`` = ``n_hist`` − 1, and ``uniform_at_1pct`` (χ² below the 1 % critical
        value of 9 degrees of freedom; None unless ``n_hist`` is 10).
    """
    n = len(results)
    names = list(results[0]["ranks"])
    summary = {"replicates": n, "divergent_replicates": int(sum(r["divergences"] > 0
                                                                 for r in results))}
    for name in names:
        ranks = np.array([r["ranks"][name] for r in results])
        hist = np.histogram(ranks, bins=n_hist, range=(0, n_rank + 1))[0]
        expected = n / n_hist
        chi2 = float(np.sum((hist - expected) ** 2 / expected))
        cov = {}
        for lev in LEVELS:
            k = sum(r["inside"][name][f"{lev:g}"] for r in results)
            band = 2.0 * math.sqrt(lev * (1 - lev) / n)
            cov[f"{lev:g}"] = {"coverage": k / n, "nominal": lev, "band_2sigma": band,
                               "within": abs(k / n - lev) <= band}
        summary[name] = {"coverage": cov, "rank_hist": hist.tolist(), "chi2": chi2,
                         "chi2_dof": n_hist - 1,
                         # χ²(9) 99th percentile: 21.67
                         "uniform_at_1pct": chi2 < 21.67 if n_hist == 10 else None}
    return summary


@functools.lru_cache(maxsize=4)
def cached_sampler(model: ModelConfig, chains: int, warmup: int, samples: int) -> NutsSampler:
    """The :class:`NutsSampler` of these settings, built once per process: a Dask worker
    compiles it once (per padding class) for all the batches it runs."""
    return NutsSampler(model, chains=chains, warmup=warmup, samples=samples)


def sbc_batch(index: int, seed: int, *, model: ModelConfig, replicates: int, batch_size: int,
              chains: int, warmup: int, samples: int, n_rank: int = 100) -> list[dict]:
    """Batch ``index`` of an SBC campaign (a task of :func:`gaiacbp.campaign.run_campaign`):
    replicates ``index * batch_size`` to ``min((index + 1) * batch_size, replicates) - 1``,
    replicate r with key ``fold_in(key(seed), r)``; one :func:`run_replicate` result per
    replicate, with its number under ``"replicate"``.

    Parameters
    ----------
    index : int
        The batch's number (from 0).
    seed : int
        The campaign's seed.
    model : gaiacbp.config.ModelConfig
        The model of the replicates.
    replicates : int
        Number of replicates of the whole campaign.
    batch_size : int
        Replicates per batch.
    chains, warmup, samples : int
        Chains, and warm-up and sampling iterations per chain, of each fit.
    n_rank : int
        Number L of thinned posterior draws the truth is ranked among.

    Returns
    -------
    list of dict
        One :func:`run_replicate` result per replicate of the batch, with ``"replicate"``.

    Raises
    ------
    RuntimeError
        If JAX runs without float64 (``jax_enable_x64`` off on the worker).
    """
    if not jax.config.jax_enable_x64:
        raise RuntimeError("sbc_batch needs float64: switch on jax_enable_x64 on the workers "
                           "(run_campaign(..., worker_setup=...), as run_sbc does)")
    sampler = cached_sampler(model, chains, warmup, samples)
    base = jax.random.key(seed)
    stop = min((index + 1) * batch_size, replicates)
    return [{"replicate": r, **run_replicate(jax.random.fold_in(base, r), model, sampler,
                                             n_rank=n_rank)}
            for r in range(index * batch_size, stop)]


def _enable_x64():
    jax.config.update("jax_enable_x64", True)


def run_sbc(model: ModelConfig, replicates: int, out, *, batch_size: int = 5, chains: int = 2,
            warmup: int = 300, samples: int = 500, seed: int = 0, n_rank: int = 100,
            scheduler: str | None = None, n_workers: int | None = None,
            worker_setup=_enable_x64, progress: bool = True):
    """An SBC campaign of ``replicates`` in batches of ``batch_size`` (:func:`sbc_batch`) on a
    local Dask cluster of ``n_workers`` (default: one per core) or the cluster at
    ``scheduler``, stored in the folder ``out`` and resumed from it. ``worker_setup`` runs on
    each worker first (default: float64). Returns the :class:`gaiacbp.campaign.CampaignResult`;
    ``replicate_results(result)`` flattens its batches for :func:`summarize_sbc`.

    Parameters
    ----------
    model : gaiacbp.config.ModelConfig
        The model of the replicates.
    replicates : int
        Number of replicates.
    out : str or pathlib.Path
        The campaign's folder (created; a campaign stored there is resumed).
    batch_size : int
        Replicates per batch (one Dask task).
    chains, warmup, samples : int
        Chains, and warm-up and sampling iterations per chain, of each fit.
    seed : int
        The campaign's seed (replicate r uses ``fold_in(key(seed), r)``).
    n_rank : int
        Number L of thinned posterior draws the truth is ranked among.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); None: a local cluster.
    n_workers : int, optional
        Workers of the local cluster (default: one per core).
    worker_setup : callable
        Run on each worker before its first batch (default: switch on float64).
    progress : bool
        Show a progress bar.

    Returns
    -------
    gaiacbp.campaign.CampaignResult
        ``results``: one list of :func:`run_replicate` results per batch, in batch order.

    Raises
    ------
    gaiacbp.io.InputError
        From :func:`gaiacbp.campaign.run_campaign`: no batch (``replicates`` < 1), ``out``
        exists and is not a folder, or ``out`` holds another campaign (different settings),
        an unreadable manifest or batch files without a manifest.
    """
    from gaiacbp.campaign import run_campaign

    params = {"model": model, "replicates": replicates, "batch_size": batch_size,
              "chains": chains, "warmup": warmup, "samples": samples, "n_rank": n_rank}
    n_batches = -(-replicates // batch_size)
    return run_campaign(sbc_batch, n_batches, out, seed=seed, params=params,
                        scheduler=scheduler, n_workers=n_workers, worker_setup=worker_setup,
                        progress=progress, name="sbc")


def replicate_results(campaign) -> list[dict]:
    """The replicates of an SBC campaign's batches, in replicate order."""
    return [r for batch in campaign.results for r in batch]


__all__ = ["LEVELS", "cached_sampler", "replicate_results", "run_replicate", "run_sbc",
           "sbc_batch", "summarize_sbc"]
