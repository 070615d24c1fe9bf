r"""Prior and posterior predictive checks.

* :func:`sample_prior` — hyperparameters drawn from the model file's priors.
* :func:`paper_prior_predictive` — the forecast as a prior-predictive check: over the
  forecast's own synthetic population (each sampled binary weighted by the number of real
  binaries it stands for), N_exp(Λ) = η Σ_j w_j S(M_lim,j | Λ) is
  :func:`gaiacbp.yields.selection.expected_yield` — so at the fiducial point it *is* the forecast's
  ``total_detected`` — and the drawn count is Poisson(N_exp). Reports the quantiles and where
  the paper's 516 falls (mid-rank: P(N < 516) + ½ P(N = 516)).
* :func:`catalogue_statistics` / :func:`posterior_predictive` — replicated catalogues drawn
  with the mock generator (:mod:`gaiacbp.inference.mock`) on the observed survey at posterior draws,
  summarised as the detected count and histograms of measured mass, period and Φ.
"""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp.config import BASE_HYPERPARAMETERS, ModelConfig, fiducial_params, model_hyperparameters
from gaiacbp.population.inclination import mutual_inclination_candidates
from gaiacbp.population.massfunction import at_hyperparameters
from gaiacbp.population.periods import min_critical_ratio
from gaiacbp.yields.forecast import forecast_edges, run_forecast
from gaiacbp.yields.periods import (
    PeriodGeometry,
    PeriodSurvey,
    compress_period_survey,
    period_expected_yield,
)
from gaiacbp.yields.selection import Levels, compress_levels, expected_yield, padded_size

from .data import fixed_population
from .mock import PAD, padded_survey, replicate
from .numpyro_model import prior_distribution, resolve_priors

PAPER_TOTAL = 516.0  # Sahlmann et al. (2015), Table 1: detections within 200 pc


def sample_prior(key, model: ModelConfig, n: int) -> dict[str, np.ndarray]:
    """``n`` draws of every hyperparameter from its prior (fixed ones repeated). The four of
    the fixed-k model use the keys they always had; γ (``period_ratio_slope``) one folded in.

    Parameters
    ----------
    key : jax.Array
        A JAX PRNG key.
    model : gaiacbp.config.ModelConfig
        The model whose priors are drawn from (:func:`gaiacbp.inference.numpyro_model.
        resolve_priors`).
    n : int
        Number of draws.

    Returns
    -------
    dict of str to numpy.ndarray
        Per hyperparameter of the model, shape (n,): ``eta`` (planets per binary),
        ``mass_slope`` (a, dimensionless), ``mass_max_mj`` (M_max [M_J]),
        ``sigma_phi_deg`` (σ_Φ [deg]) and, with a period-ratio population,
        ``period_ratio_slope`` (γ, dimensionless).
    """
    out = {}
    names = model_hyperparameters(model)
    keys = list(jax.random.split(key, len(BASE_HYPERPARAMETERS)))
    keys += [jax.random.fold_in(key, i) for i in range(len(keys), len(names))]
    for name, k in zip(names, keys, strict=True):
        spec = resolve_priors(model)[name]
        if spec[0] == "fixed":
            out[name] = np.full(n, spec[1])
        else:
            out[name] = np.asarray(prior_distribution(spec).sample(k, (n,)))
    return out


@jax.jit
def _batched_yield(cs, eta, slope, m_max, fixed):
    def one(e, a, m):
        return expected_yield(cs, e, at_hyperparameters(fixed.mass_function,
                                                        {"mass_slope": a, "mass_max_mj": m}))[0]

    return jax.vmap(one)(eta, slope, m_max)


@jax.jit
def _batched_period_yield(ps, eta, slope, m_max, gamma, fixed):
    def one(e, a, m, g):
        return period_expected_yield(ps, e, at_hyperparameters(
            fixed.mass_function, {"mass_slope": a, "mass_max_mj": m}), g)

    return jax.lax.map(lambda x: one(*x), (eta, slope, m_max, gamma), batch_size=64)


def batched_expected_yield(cs, params: dict, model: ModelConfig) -> np.ndarray:
    """N_exp for a batch of hyperparameter draws on a compressed survey (a
    :class:`gaiacbp.yields.periods.PeriodSurvey` for the period-ratio population)."""
    names = ("eta", "mass_slope", "mass_max_mj")
    if isinstance(cs, PeriodSurvey):
        names += ("period_ratio_slope",)
        return np.asarray(_batched_period_yield(cs, *(jnp.asarray(params[k], dtype=float)
                                                      for k in names), fixed_population(model)))
    return np.asarray(_batched_yield(cs, *(jnp.asarray(params[k], dtype=float)
                                           for k in names),
                                     fixed_population(model)))


def mid_rank_quantile(samples: np.ndarray, value: float) -> float:
    """P(X < value) + ½ P(X = value) over ``samples``."""
    s = np.asarray(samples)
    return float(np.mean(s < value) + 0.5 * np.mean(s == value))


def paper_prior_predictive(model: ModelConfig, *, draws: int = 2000, seed: int = 0) -> dict:
    """The forecast's population under the prior: expected and drawn detection counts.

    Parameters
    ----------
    model : gaiacbp.config.ModelConfig
        The model: its forecast (:func:`gaiacbp.yields.forecast.run_forecast`) and priors.
    draws : int
        Number of prior draws.
    seed : int
        Seed of the JAX PRNG key of the prior and Poisson draws.

    Returns
    -------
    dict
        ``fiducial_expected``: N_exp at the forward model's hyperparameters;
        ``forecast_total_detected``: the forecast's total; ``quantiles`` and
        ``expected_quantiles``: the 5 %, 50 % and 95 % quantiles (keys ``"0.05"``,
        ``"0.5"``, ``"0.95"``) of the drawn and of the expected counts;
        ``paper_516_quantile``: the mid-rank of :data:`PAPER_TOTAL` among the drawn counts (a
        probability); ``n_expected``, ``n_drawn``: the counts per draw, shape (draws,);
        ``prior``: the hyperparameter draws (:func:`sample_prior`). Counts are numbers of
        detected planets.

    Raises
    ------
    gaiacbp.io.InputError
        If the forecast's sample would not fit in memory
        (:func:`gaiacbp.yields.forecast.check_forecast_memory`).
    ValueError
        If no binary of the model is accessible (no planet period fits in the mission).
    """
    fc, sample = run_forecast(model, return_sample=True)
    weights = (fc.n_bin_acc / fc.n_sample)[sample["shell"]]
    if model.planets.has_period_law:  # the same population, compressed for the k integral
        geom = PeriodGeometry(sample["k_crit"], np.log(sample["m_lim"]), sample["tau"])
        cs = compress_period_survey(geom, model, weights=weights)
    else:
        cs = compress_levels(Levels(jnp.asarray(sample["level_m_lim"]),
                                    jnp.asarray(sample["level_weight"])),
                             forecast_edges(model), weights=jnp.asarray(weights))
    fid = fiducial_params(model)
    fid_exp = float(batched_expected_yield(cs, {k: np.array([v]) for k, v in fid.items()},
                                           model)[0])
    k_p, k_n = jax.random.split(jax.random.key(seed))
    prior = sample_prior(k_p, model, draws)
    n_exp = batched_expected_yield(cs, prior, model)
    n_drawn = np.asarray(jax.random.poisson(k_n, jnp.asarray(n_exp)))
    qs = (0.05, 0.5, 0.95)
    return {
        "fiducial_expected": fid_exp,
        "forecast_total_detected": fc.total_detected,
        "quantiles": {f"{q:g}": float(np.quantile(n_drawn, q)) for q in qs},
        "expected_quantiles": {f"{q:g}": float(np.quantile(n_exp, q)) for q in qs},
        "paper_516_quantile": mid_rank_quantile(n_drawn, PAPER_TOTAL),
        "n_expected": n_exp,
        "n_drawn": n_drawn,
        "prior": prior,
    }


def histogram_edges(model: ModelConfig) -> dict[str, np.ndarray]:
    """Bins of the predictive summaries: mass [M_J], period [d], Φ [deg], and for the
    period-ratio population the measured k/k_crit."""
    p, b, g = model.planets, model.binaries, model.gaia
    k_lo = min_critical_ratio(p.stability) if p.has_period_law else p.period_ratio
    edges = {
        "mass": np.geomspace(p.mass_min_mj, p.mass_cap_mj, 25),
        "period": np.geomspace(k_lo * b.p_min_day, g.duration_day * 1.05, 25),
        "phi": np.linspace(0.0, 180.0, 37),  # both candidates: the second may exceed 90°
    }
    if p.has_period_law:  # measured P/(k_crit P_bin): errors may put it a little outside
        edges["ratio"] = np.geomspace(0.8, 1.25 * p.period_ratio_span, 25)
    return edges


def phi_candidates_deg(cols: dict):
    """The two Φ candidates [deg] of detections given as angles (or Φ twice); jittable."""
    if "phi" in cols:
        return cols["phi"], cols["phi"]
    rad = [jnp.deg2rad(jnp.asarray(cols[k], dtype=float))
           for k in ("inc_bin", "node_bin", "inc_planet", "node_planet")]
    c1, c2 = (jnp.rad2deg(c) for c in mutual_inclination_candidates(*rad))
    resolved = jnp.asarray(cols.get("nodes_resolved", jnp.zeros(c1.shape, bool)), dtype=bool)
    return c1, jnp.where(resolved, c1, c2)


def _histogram(x, edges, weight):
    """Weighted counts in ``edges`` (NumPy's convention: the last bin is closed); rows of
    weight 0 never contribute, whatever their value."""
    nb = edges.shape[0] - 1
    idx = jnp.searchsorted(edges, x, side="right") - 1
    idx = jnp.where(x == edges[-1], nb - 1, idx)
    inside = (idx >= 0) & (idx < nb)
    return jax.ops.segment_sum(jnp.where(inside, weight, 0.0), jnp.clip(idx, 0, nb - 1),
                               num_segments=nb)


def _statistics(cols: dict, weight, edges: dict) -> dict:
    c1, c2 = phi_candidates_deg(cols)
    out = {
        "n_detected": jnp.sum(weight).astype(int),
        "hist_mass": _histogram(cols["mass"], edges["mass"], weight),
        "hist_period": _histogram(cols["period"], edges["period"], weight),
        "hist_phi": 0.5 * (_histogram(c1, edges["phi"], weight)
                           + _histogram(c2, edges["phi"], weight)),
    }
    if "ratio" in edges:
        out["hist_ratio"] = _histogram(cols["ratio"], edges["ratio"], weight)
    return out


def catalogue_statistics(cols: dict, edges: dict) -> dict[str, np.ndarray]:
    """Count and histograms (mass, period, Φ with ½ weight per candidate, and the measured
    k/k_crit, column ``ratio``, with a period-ratio population) of a catalogue.

    Parameters
    ----------
    cols : dict of array_like
        Detection columns, one entry per detection, as plain numbers: ``mass`` [M_J],
        ``period`` [d], and ``phi`` [deg] or the orbit angles ``inc_bin``, ``node_bin``,
        ``inc_planet``, ``node_planet`` [deg] with ``nodes_resolved``; ``ratio``
        (dimensionless) where ``edges`` has it.
    edges : dict of str to numpy.ndarray
        Bin edges (:func:`histogram_edges`): ``mass`` [M_J], ``period`` [d], ``phi`` [deg]
        and, with a period-ratio population, ``ratio`` (dimensionless).

    Returns
    -------
    dict of str to numpy.ndarray
        ``n_detected`` (the number of detections) and the counts per bin ``hist_mass``,
        ``hist_period``, ``hist_phi`` (each candidate Φ with weight ½) and, where ``edges``
        has ``ratio``, ``hist_ratio``.
    """
    n = len(cols["mass"])
    stats = _statistics({k: jnp.asarray(v) for k, v in cols.items()
                         if k in ("mass", "period", "phi", "inc_bin", "node_bin", "inc_planet",
                                  "node_planet", "nodes_resolved", "ratio")},
                        jnp.ones(n), {k: jnp.asarray(e) for k, e in edges.items()})
    return {k: np.asarray(v) for k, v in stats.items()}


@partial(jax.jit, static_argnames=("planets", "mock", "n_pad", "batch"))
def _replicate_statistics(keys, params, n_det, sv, edges, *, planets, mock, n_pad, batch):
    def one(a):
        obs, mask = replicate(a[0], a[1], a[2], sv, planets=planets, mock=mock, n_pad=n_pad)
        return _statistics(obs, mask.astype(float), edges)

    return jax.lax.map(one, (keys, params, n_det), batch_size=batch)


def posterior_predictive(key, draws: dict, survey, cs, arrays: dict, model: ModelConfig,
                         edges: dict, *, batch: int = 20) -> dict[str, np.ndarray]:
    """Replicated-catalogue statistics at each posterior draw (arrays with a leading draw axis).

    ``cs`` is the survey compressed (``PopulationData.survey``): each replicate's count is
    Poisson(N_exp) with N_exp from :func:`batched_expected_yield`; then one compiled pass draws
    and summarises the replicates, ``batch`` at a time (:func:`gaiacbp.inference.mock.replicate`).

    Parameters
    ----------
    key : jax.Array
        A JAX PRNG key.
    draws : dict of str to array_like
        Posterior draws of every hyperparameter of the model (fixed ones too), each of shape
        (n,): ``eta`` (planets per binary), ``mass_slope`` (dimensionless), ``mass_max_mj``
        [M_J], ``sigma_phi_deg`` [deg] and, with a period-ratio population,
        ``period_ratio_slope`` (dimensionless).
    survey : gaiacbp.yields.selection.Survey
        The observed survey in internal units (masses [M☉], periods [d], distances [pc],
        σ_m [µas]).
    cs : gaiacbp.yields.selection.CompressedSurvey or gaiacbp.yields.periods.PeriodSurvey
        The same survey compressed (``PopulationData.survey``).
    arrays : dict
        The binaries' orientations ``inc_bin``, ``node_bin`` [rad], one per binary.
    model : gaiacbp.config.ModelConfig
        The model: planet population and measurement rules (``[mock]``).
    edges : dict of str to numpy.ndarray
        Bin edges (:func:`histogram_edges`: mass [M_J], period [d], Φ [deg], ratio).
    batch : int
        Replicates drawn per step of the compiled loop.

    Returns
    -------
    dict of str to numpy.ndarray
        :func:`catalogue_statistics`' keys, each with a leading axis of length n (one
        replicate per draw): ``n_detected`` and the counts per bin.
    """
    sv = padded_survey(survey, arrays, model)
    n = len(draws["eta"])
    k_n, k_r = jax.random.split(key)
    n_det = jax.random.poisson(k_n, jnp.asarray(batched_expected_yield(cs, draws, model)))
    params = {name: jnp.asarray(draws[name], dtype=float)
              for name in model_hyperparameters(model)}
    n_pad = padded_size(int(jnp.max(n_det)), PAD)
    stats = _replicate_statistics(jax.random.split(k_r, n), params, n_det, sv,
                                  {k: jnp.asarray(e) for k, e in edges.items()},
                                  planets=model.planets, mock=model.mock, n_pad=n_pad,
                                  batch=max(1, min(batch, n)))
    return {k: np.asarray(v) for k, v in stats.items()}


__all__ = [
    "PAPER_TOTAL",
    "batched_expected_yield",
    "catalogue_statistics",
    "histogram_edges",
    "mid_rank_quantile",
    "paper_prior_predictive",
    "phi_candidates_deg",
    "posterior_predictive",
    "sample_prior",
]
