"""Fitting a detection list: NUTS on the population model, InferenceData, summary, plots.

:func:`fit_catalogue` reads and validates the survey and detections, compresses the survey,
runs NUTS (:class:`gaiacbp.inference.sampler.NutsSampler`) and returns an ArviZ ``InferenceData``
with the groups posterior, sample_stats, prior, prior_predictive, posterior_predictive and
observed_data. :func:`summarize` gives mean, sd, 90% interval (5% and 95% quantiles), R-hat and
bulk ESS per sampled hyperparameter, and :func:`health_warnings` the convergence guards
(R-hat > 1.01, bulk ESS < 400, divergences).
"""

import sys
from dataclasses import dataclass

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp.config import ModelConfig

from .catalogue import read_detections, read_survey
from .data import fixed_population, prepare_data, survey_arrays
from .likelihood import SAMPLE_ESS_MIN, sample_effective_sizes
from .numpyro_model import resolve_priors
from .predictive import (
    batched_expected_yield,
    catalogue_statistics,
    histogram_edges,
    posterior_predictive,
    sample_prior,
)
from .sampler import NutsSampler

RHAT_MAX = 1.01
ESS_MIN = 400


def sampled_names(model: ModelConfig) -> list[str]:
    return [k for k, v in resolve_priors(model).items() if v[0] != "fixed"]


@dataclass
class FitResult:
    idata: az.InferenceData
    names: list[str]
    num_steps_mean: float
    divergences: int
    wall_s: float
    # detections given as posterior samples (fixed k): effective samples per detection and the
    # Monte-Carlo variance of ln L over posterior draws (None otherwise)
    sample_diagnostics: dict | None = None


def fit_catalogue(detections_path, survey_path, model: ModelConfig, *, chains=None,
                  warmup=None, samples=None, seed=0, progress_bar=True,
                  predictive_draws=None) -> FitResult:
    """Fit the population model to a detection list; see the module docstring.

    Parameters
    ----------
    detections_path : str or pathlib.Path
        The detection table (ECSV, FITS, or CSV in the documented units: masses [M_J],
        periods [d], angles [deg]; :func:`gaiacbp.inference.catalogue.read_detections`).
    survey_path : str or pathlib.Path
        The survey table (distances [pc], masses [M☉], periods [d], σ_m [µas] or G [mag];
        :func:`gaiacbp.inference.catalogue.read_survey`).
    model : gaiacbp.config.ModelConfig
        The model: priors, fixed population settings, detection model and ``[sampler]``.
    chains, warmup, samples : int, optional
        Number of chains, and warm-up and sampling iterations per chain (default: the
        model's ``[sampler]``).
    seed : int
        Seed of the JAX PRNG key (sampling, prior and predictive draws).
    progress_bar : bool
        Show NUTS's progress bar.
    predictive_draws : int, optional
        Number of prior draws and at most this many thinned posterior draws for the
        predictive checks (default: ``sampler.predictive_draws``).

    Returns
    -------
    FitResult
        ``idata``: the ArviZ ``InferenceData`` (posterior and prior in the hyperparameters'
        units: ``mass_max_mj`` [M_J], ``sigma_phi_deg`` [deg], ``eta`` in planets per binary,
        the slopes dimensionless; the predictive histograms with bins of mass [M_J], period
        [d] and Φ [deg]); ``names``: the sampled hyperparameters; ``num_steps_mean``: mean
        leapfrog steps per iteration; ``divergences``: divergent transitions; ``wall_s``: the
        sampler's wall time [s]; ``sample_diagnostics``: for detections given as posterior
        samples with a fixed k, :func:`sample_diagnostics` (else None).

    Raises
    ------
    gaiacbp.io.InputError
        If a table cannot be used (missing columns, wrong units, bad values, a host absent
        from the survey; one line naming the file, row and column), or the data cannot enter
        the likelihood (:func:`gaiacbp.inference.data.prepare_data`).
    """
    sm = model.sampler
    chains = chains or sm.chains
    warmup = warmup or sm.warmup
    samples = samples or sm.samples
    n_pred = predictive_draws or sm.predictive_draws
    s_cols = read_survey(survey_path, model)
    d_cols, host = read_detections(detections_path, s_cols["id"])
    survey = survey_arrays(s_cols)
    data = prepare_data(survey, host, d_cols, model, where=str(detections_path))
    if data.detections.period is not None:  # measured k/k_crit, for the predictive check
        d_cols = d_cols | {"ratio": np.asarray(d_cols["period"], dtype=float)
                           / np.asarray(data.detections.period.p_crit)[:len(host)]}
    names = sampled_names(model)
    k_run, k_prior, k_pp, k_ppc = jax.random.split(jax.random.key(seed), 4)
    run = NutsSampler(model, chains=chains, warmup=warmup, samples=samples).run(
        k_run, data, progress=progress_bar)

    # prior and prior predictive (counts) on the observed survey
    prior = sample_prior(k_prior, model, n_pred)
    n_exp_prior = batched_expected_yield(data.survey, prior, model)
    prior_pred = {"n_expected": n_exp_prior,
                  "n_detected": np.asarray(jax.random.poisson(k_pp, jnp.asarray(n_exp_prior)))}

    # posterior predictive: replicated catalogues at thinned posterior draws
    post = {k: v.reshape(-1) for k, v in run.samples.items()}
    total = len(post["eta"])
    pick = np.linspace(0, total - 1, min(n_pred, total)).astype(int)
    draws = {k: post[k][pick] for k in post}
    edges = histogram_edges(model)
    arrays = {"inc_bin": _survey_angle(s_cols, "inc_bin", k_ppc),
              "node_bin": _survey_angle(s_cols, "node_bin", k_ppc)}
    ppc = posterior_predictive(k_ppc, draws, survey, data.survey, arrays, model, edges)
    observed = catalogue_statistics(d_cols, edges)

    def with_chain(d):
        return {k: np.asarray(v)[None, ...] for k, v in d.items()}

    centres = {f"{k}_bin": np.sqrt(e[1:] * e[:-1]) if k != "phi" else 0.5 * (e[1:] + e[:-1])
               for k, e in edges.items()}
    dims = {"hist_mass": ["mass_bin"], "hist_period": ["period_bin"], "hist_phi": ["phi_bin"]}
    if "ratio" in edges:
        dims["hist_ratio"] = ["ratio_bin"]
    idata = az.from_dict(
        posterior=run.samples,
        sample_stats=run.stats,
        prior=with_chain({k: prior[k] for k in names}),
        prior_predictive=with_chain(prior_pred),
        posterior_predictive=with_chain(ppc),
        observed_data=observed,
        coords=centres, dims=dims,
        attrs={"model": model.source, "survey": str(survey_path),
               "detections": str(detections_path), "inference_library": "numpyro"},
    )
    diag = None
    if data.detections.mass_samples is not None and data.detections.period is None:
        diag = sample_diagnostics(draws, data, model, n_detections=len(host))
    return FitResult(idata, names, run.num_steps_mean, run.divergences, run.wall_s, diag)


def sample_diagnostics(draws: dict, data, model: ModelConfig, *, n_detections: int) -> dict:
    """Effective samples per detection (:func:`gaiacbp.inference.likelihood.
    sample_effective_sizes`) at the posterior mean of the hyperparameters, and the Monte-Carlo
    variance of ln L over the posterior draws ``draws`` (median and 95th percentile)."""
    fixed = fixed_population(model)
    full = {k: jnp.asarray(v) for k, v in draws.items()}
    mean = {k: jnp.mean(v) for k, v in full.items()}
    n_eff, _ = sample_effective_sizes(mean, data, fixed)
    n_eff = np.asarray(n_eff)[:n_detections]
    _, var = jax.vmap(lambda p: sample_effective_sizes(p, data, fixed))(full)
    var = np.asarray(var)
    return {"n_eff_min": float(n_eff.min()) if n_eff.size else None,
            "n_eff_median": float(np.median(n_eff)) if n_eff.size else None,
            "n_below_floor": int(np.sum(n_eff < SAMPLE_ESS_MIN)), "floor": SAMPLE_ESS_MIN,
            "n_eff": n_eff.tolist(),
            "lnl_mc_variance_median": float(np.median(var)),
            "lnl_mc_variance_q95": float(np.quantile(var, 0.95))}


def _survey_angle(cols: dict, name: str, key) -> np.ndarray:
    """The survey's binary orientation [rad]; isotropic draws where the survey has none."""
    if name in cols:
        return np.deg2rad(cols[name])
    n = len(cols["m1"])
    k_i, k_o = jax.random.split(key)
    if name == "inc_bin":
        return np.arccos(np.asarray(jax.random.uniform(k_i, (n,), minval=-1.0, maxval=1.0)))
    return np.asarray(jax.random.uniform(k_o, (n,), maxval=2.0 * np.pi))


def summarize(idata: az.InferenceData, names: list[str]) -> dict[str, dict[str, float]]:
    """Per hyperparameter: mean, sd, q05, q95, r_hat, ess_bulk.

    Parameters
    ----------
    idata : arviz.InferenceData
        A fit's result (:func:`fit_catalogue`), with a ``posterior`` group.
    names : list of str
        The hyperparameters to summarise (e.g. ``FitResult.names``).

    Returns
    -------
    dict of str to dict of str to float
        Per hyperparameter: ``mean``, ``sd`` and the 5 % and 95 % quantiles ``q05``, ``q95``
        over all chains, in the hyperparameter's units (``mass_max_mj`` [M_J],
        ``sigma_phi_deg`` [deg], ``eta`` in planets per binary, the slopes dimensionless);
        ``r_hat`` (dimensionless) and ``ess_bulk`` (bulk effective sample size, a number of
        draws).
    """
    out = {}
    for name in names:
        x = idata.posterior[name]
        flat = np.asarray(x).reshape(-1)
        out[name] = {
            "mean": float(flat.mean()),
            "sd": float(flat.std(ddof=1)),
            "q05": float(np.quantile(flat, 0.05)),
            "q95": float(np.quantile(flat, 0.95)),
            "r_hat": float(az.rhat(idata, var_names=[name])[name]),
            "ess_bulk": float(az.ess(idata, var_names=[name], method="bulk")[name]),
        }
    return out


def health_warnings(summary: dict, divergences: int, samples: dict | None = None) -> list[str]:
    """The convergence guards and, for sample catalogues, the Monte-Carlo guards of the
    per-detection sample means, as messages (empty when healthy).

    Parameters
    ----------
    summary : dict
        :func:`summarize`'s output (``r_hat`` and ``ess_bulk`` are read).
    divergences : int
        Number of divergent transitions.
    samples : dict, optional
        ``FitResult.sample_diagnostics`` (:func:`sample_diagnostics`: effective samples per
        detection, the Monte-Carlo variance of ln L [nats²]); None: no such guards.

    Returns
    -------
    list of str
        One message per guard that fails: R-hat > :data:`RHAT_MAX`, bulk ESS <
        :data:`ESS_MIN`, any divergence, detections with fewer than ``floor`` effective
        samples, a 95th-percentile Monte-Carlo variance of ln L above 1.
    """
    msgs = []
    if samples is not None and samples["n_below_floor"]:
        msgs.append(f"{samples['n_below_floor']} detections have fewer than {samples['floor']:g} "
                    f"effective posterior samples at the fitted hyperparameters (minimum "
                    f"{samples['n_eff_min']:.1f}): their sample means are noisy; give more "
                    "samples per detection")
    if samples is not None and samples["lnl_mc_variance_q95"] > 1.0:
        msgs.append(f"Monte-Carlo variance of ln L up to {samples['lnl_mc_variance_q95']:.2f} "
                    "(95th percentile over the posterior) > 1")
    for name, s in summary.items():
        if not s["r_hat"] <= RHAT_MAX:
            msgs.append(f"R-hat of {name} = {s['r_hat']:.3f} > {RHAT_MAX}: chains disagree")
        if not s["ess_bulk"] >= ESS_MIN:
            msgs.append(f"bulk ESS of {name} = {s['ess_bulk']:.0f} < {ESS_MIN}")
    if divergences:
        msgs.append(f"{divergences} divergent transitions")
    return msgs


def print_summary(summary: dict, result: FitResult, file=sys.stdout) -> None:
    """Print the summary table and the sampler's diagnostics.

    Parameters
    ----------
    summary : dict
        :func:`summarize`'s output: one row per hyperparameter, in its units.
    result : FitResult
        The fit (:func:`fit_catalogue`): leapfrog steps per iteration, divergences, wall
        time [s] and, where present, the posterior-sample diagnostics.
    file : file-like
        Where to print (default: standard output).

    Returns
    -------
    None
    """
    w = max([14, *(len(name) for name in summary)])  # period_ratio_slope: 18
    print(f"{'':>{w}} {'mean':>9} {'sd':>9} {'q05':>9} {'q95':>9} {'r_hat':>6} {'ess_bulk':>8}",
          file=file)
    for name, s in summary.items():
        print(f"{name:>{w}} {s['mean']:9.4g} {s['sd']:9.3g} {s['q05']:9.4g} {s['q95']:9.4g} "
              f"{s['r_hat']:6.3f} {s['ess_bulk']:8.0f}", file=file)
    print(f"NUTS: {result.num_steps_mean:.1f} steps per iteration, {result.divergences} "
          f"divergences, {result.wall_s:.1f} s", file=file)
    if (d := result.sample_diagnostics) is not None:
        print(f"posterior samples: effective samples per detection min {d['n_eff_min']:.1f}, "
              f"median {d['n_eff_median']:.0f} (floor {d['floor']:g}); Monte-Carlo variance "
              f"of ln L {d['lnl_mc_variance_median']:.3f} (median over the posterior), "
              f"{d['lnl_mc_variance_q95']:.3f} (95%)", file=file)


__all__ = ["ESS_MIN", "RHAT_MAX", "FitResult", "fit_catalogue", "health_warnings",
           "print_summary", "sample_diagnostics", "sampled_names", "summarize"]
