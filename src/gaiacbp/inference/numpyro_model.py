"""The NumPyro model of the population hyperparameters: priors as sample sites, the likelihood
(:func:`gaiacbp.inference.likelihood.log_likelihood`) through ``numpyro.factor``.

A model file's ``[priors]`` name a family per hyperparameter (``uniform``, ``loguniform``,
``normal``, ``truncnormal``); a hyperparameter without a prior is held at the forward model's
value (:func:`gaiacbp.config.fiducial_params`) as a deterministic site.
"""

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from gaiacbp.config import ModelConfig, fiducial_params, model_hyperparameters

from .data import FixedPopulation, PopulationData
from .likelihood import log_likelihood


def prior_distribution(spec: tuple):
    """The NumPyro distribution of a prior ``(family, *values)`` of a model file.

    Parameters
    ----------
    spec : tuple
        ``("uniform", low, high)``, ``("loguniform", low, high)``, ``("normal", loc,
        scale)`` or ``("truncnormal", loc, scale, low, high)``, the values in the units of
        the hyperparameter the prior is for (``eta``: planets per binary; ``mass_slope``,
        ``period_ratio_slope``: dimensionless; ``mass_max_mj``: M_J; ``sigma_phi_deg``: deg).

    Returns
    -------
    numpyro.distributions.Distribution

    Raises
    ------
    ValueError
        If the family is none of these (a ``fixed`` prior has no distribution: it is a
        deterministic site, see :func:`population_model`).
    """
    fam, *v = spec
    if fam == "uniform":
        return dist.Uniform(v[0], v[1])
    if fam == "loguniform":
        return dist.LogUniform(v[0], v[1])
    if fam == "normal":
        return dist.Normal(v[0], v[1])
    if fam == "truncnormal":
        return dist.TruncatedNormal(v[0], v[1], low=v[2], high=v[3])
    raise ValueError(f"no distribution for prior family {fam!r}")


def resolve_priors(model: ModelConfig) -> dict[str, tuple]:
    """Priors of every hyperparameter; those the model file does not set are fixed at the
    forward model's value (a ``fixed`` prior).

    Parameters
    ----------
    model : gaiacbp.config.ModelConfig
        The model: its ``[priors]`` and, for the hyperparameters without one, its forward
        model's values (:func:`gaiacbp.config.fiducial_params`).

    Returns
    -------
    dict of str to tuple
        One prior ``(family, *values)`` per hyperparameter of the model
        (:func:`gaiacbp.config.model_hyperparameters`: ``eta``, ``mass_slope``,
        ``mass_max_mj``, ``sigma_phi_deg`` and, with a period-ratio population,
        ``period_ratio_slope``), in that order; ``("fixed", value)`` where the model file
        sets none. Values in the hyperparameter's units (``mass_max_mj`` [M_J],
        ``sigma_phi_deg`` [deg]; ``eta`` in planets per binary; the slopes dimensionless).
    """
    given = dict(model.priors)
    fid = fiducial_params(model)
    return {name: given.get(name, ("fixed", fid[name])) for name in model_hyperparameters(model)}


def population_model(data: PopulationData, fixed: FixedPopulation, priors: dict[str, tuple]):
    """NumPyro model: hyperparameters as sample sites, the likelihood through ``factor``.

    Parameters
    ----------
    data : PopulationData
        The compressed survey and the detections
        (:func:`gaiacbp.inference.data.prepare_data`).
    fixed : FixedPopulation
        The population settings that are not sampled
        (:func:`gaiacbp.inference.data.fixed_population`).
    priors : dict of str to tuple
        One prior per hyperparameter (:func:`resolve_priors`): a sample site for each
        family of :func:`prior_distribution`, a deterministic site for ``("fixed",
        value)``. Values in the hyperparameter's units (``mass_max_mj`` [M_J],
        ``sigma_phi_deg`` [deg]).

    Returns
    -------
    None
        The model's sites: one per hyperparameter, the deterministic ``n_expected``
        (N_exp(Λ), the expected number of detections) and the factor ``log_likelihood``
        (ln L(Λ)).

    Raises
    ------
    ValueError
        If a prior's family is unknown (:func:`prior_distribution`).
    """
    params = {}
    for name in priors:
        spec = priors[name]
        if spec[0] == "fixed":
            params[name] = numpyro.deterministic(name, jnp.asarray(spec[1]))
        else:
            params[name] = numpyro.sample(name, prior_distribution(spec))
    log_l, n_exp = log_likelihood(params, data, fixed)
    numpyro.deterministic("n_expected", n_exp)
    numpyro.factor("log_likelihood", log_l)


__all__ = ["population_model", "prior_distribution", "resolve_priors"]
