r"""The population likelihood: an inhomogeneous Poisson process with exact selection.

Hyperparameters Λ = (η, a, M_max, σ_Φ) (sample sites ``eta``, ``mass_slope``, ``mass_max_mj``,
``sigma_phi_deg``); the period ratio k, M_min, M_cap, the edge slope b and the isotropic fraction
are fixed by the model file. For detections i with hosts h(i) (Mandel, Farr & Gair 2019;
Loredo 2004):

.. math::
    \ln L(Λ) = −N_{exp}(Λ) + \sum_i \left[\ln η + \ln \int_{M_{lim,h(i)}}^{M_{cap}} p(M|Λ)\,
               N(M_i^{obs} | M, σ_{M,i}(M))\, dM + \ln p(n_{o,i} | σ_Φ)\right],
    \qquad N_{exp}(Λ) = η \sum_j S(M_{lim,j} | Λ).

* The selection term N_exp is :func:`gaiacbp.yields.selection.expected_yield` on the survey
  compressed once (:func:`gaiacbp.yields.selection.compress`) — the very function that computes
  the forecast — so an evaluation costs O(mass bins), not O(survey).
* The mass integral (the detection step 1[M ≥ M_lim] times the measurement density) is a
  Gauss–Legendre rule in ln M on the window [max(M_lim, M_min, M^obs − 6σ), min(M_cap,
  M^obs + 6σ)], split where the mass function has kinks: at the fixed M_turn once, when the
  data are prepared (the few windows straddling it get a second, lower window), and at the
  sampled M_max in every evaluation (two pieces per window).
* The mutual-inclination term is closed form (:mod:`gaiacbp.population.inclination`): the
  density per steradian of the measured planet normal, a Fisher measurement error convolved with
  the Fisher population; with unresolved nodes it is the mean over the two candidate normals.
  Φ does not enter the detection criterion, so it needs no selection term.
* The mass error is σ_M,i(M) = sqrt(σ_a,i² + (f_i M)²): an astrometric part σ_a (constant in M,
  since σ_M/M ≈ √2/(S/N) and S/N ∝ M) and a part f_i M from the binary's mass uncertainty.
  ``mass_err`` is σ at the measured mass and ``mass_frac_err_sys`` is f_i (0 if absent).
* The period carries no information on Λ while k is fixed (P_p = k P_bin exactly). With a
  period-ratio population (``planets.period_ratio_law = "powerlaw"``, γ =
  ``period_ratio_slope`` sampled) N_exp integrates over k
  (:func:`gaiacbp.yields.periods.period_expected_yield`, compressed by
  :func:`gaiacbp.yields.periods.compress_period_survey`) and each detection's term integrates
  over k through its measured period (:mod:`gaiacbp.inference.periods`).
* Detections given as posterior samples (M_s, Φ_s), s = 1..S, drawn under an interim prior
  uniform in M and isotropic in the orbit normal, replace the two integrals by the sample mean
  of the population density over the interim prior (Hogg, Myers & Bovy 2010):
  ln (1/S) Σ_s 1[M_s ≥ M_lim] p(M_s|Λ) · 4π p(n_s|σ_Φ) (:func:`log_sample_term`).

The mass function's upper end: a hard truncation at a free M_max makes the likelihood
discontinuous in M_max (NUTS then collapses to tiny steps). Our family keeps dN/dlnM continuous
in M and M_max — a power law M^a up to M_max, M^−b above (b fixed, up to a fixed M_cap) — see
:mod:`gaiacbp.population.massfunction` and the model files.

The likelihood receives prepared data (:mod:`gaiacbp.inference.data`: the compressed survey,
the detections, the fixed population) and never reads a configuration or a file; the NumPyro
model with its priors is :mod:`gaiacbp.inference.numpyro_model`.
"""


import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float
from gaiacbp.population.inclination import (
    LOG_4PI,
    log_measured_normal_density,
    log_population_normal_density,
)
from gaiacbp.population.massfunction import MassFunction, at_hyperparameters, log_pdf
from gaiacbp.yields.periods import PeriodSurvey, period_expected_yield
from gaiacbp.yields.selection import expected_yield

from .data import Detections, FixedPopulation, PopulationData
from .measurement import log_mass_integrand, split_at_mass_max
from .periods import log_mass_period_term, log_sample_period_term

N_GL: int = 24  # Gauss–Legendre nodes per piece (the mass window is split at the kinks)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(N_GL)


def _gl_logsumexp(log_f, a, b):
    """ln ∫_a^b exp(log_f(u)) du by Gauss–Legendre (a ≤ b; −inf on an empty interval)."""
    half = 0.5 * (b - a)
    u = 0.5 * (a + b)[..., None] + half[..., None] * _GL_X
    vals = log_f(u) + jnp.log(jnp.asarray(_GL_W))
    return jax.nn.logsumexp(vals, axis=-1) + jnp.log(jnp.maximum(half, 1e-300))


def _log_window(ln_lo, ln_hi, m_obs, err_abs, err_frac, mf: MassFunction, pdet=None):
    """ln ∫_window p(M|Λ) P_det(M) N(M^obs | M, σ(M)) dM for windows without a fixed kink
    inside: two Gauss–Legendre pieces split at M_max, so that each integrand is smooth.
    ``pdet`` = (ln M nodes, P_det) [n, B] of :func:`gaiacbp.yields.selection.
    smooth_detection_curve` (None: the step criterion, P_det = 1 in the window)."""
    k = jnp.clip(split_at_mass_max(jnp.log(as_float(mf.m_max)), mf), ln_lo, ln_hi)

    def log_f(u):
        out = log_mass_integrand(u, m_obs, err_abs, err_frac, mf)
        if pdet is not None:
            p = jax.vmap(jnp.interp)(u, pdet[0], pdet[1])
            out = out + jnp.log(jnp.maximum(p, 1e-300))
        return out

    return jnp.logaddexp(_gl_logsumexp(log_f, ln_lo, k), _gl_logsumexp(log_f, k, ln_hi))


def log_mass_term(det: Detections, mf: MassFunction):
    """ln ∫ p(M|Λ) P_det(M) N(M^obs | M, σ) dM per detection (P_det = 1[M ≥ M_lim] for the
    step criterion; the window, plus its part below M_turn where it straddles the
    turnover).

    Parameters
    ----------
    det : Detections
        Detections given as Gaussian summaries (:func:`gaiacbp.inference.data.prepare_data`):
        the mass windows ``ln_lo``, ``ln_hi`` (and ``x_ln_lo``, ``x_ln_hi`` below M_turn) in
        ln M [ln M_J], ``m_obs`` and ``m_err_abs`` [M_J], ``m_err_frac`` (dimensionless) and,
        for an injection–recovery P_det, each host's curve ``pdet_ln_m`` [ln M_J], ``pdet_p``.
    mf : MassFunction
        The mass function at the hyperparameters
        (:func:`gaiacbp.population.massfunction.at_hyperparameters`; masses [M_J]).

    Returns
    -------
    jax.Array, shape (n,)
        ln of the integral per detection row, padding rows included (:func:`log_likelihood`
        leaves them out): ln of a density of the measured mass M^obs [ln M_J⁻¹].
    """
    pdet = None if det.pdet_ln_m is None else (det.pdet_ln_m, det.pdet_p)
    main = _log_window(det.ln_lo, det.ln_hi, det.m_obs, det.m_err_abs, det.m_err_frac, mf,
                       pdet)
    if det.x_index is None:
        return main
    i = jnp.minimum(det.x_index, main.shape[0] - 1)
    lower = _log_window(det.x_ln_lo, det.x_ln_hi, det.m_obs[i], det.m_err_abs[i],
                        det.m_err_frac[i], mf, None if pdet is None else (pdet[0][i],
                                                                          pdet[1][i]))
    return jnp.logaddexp(main, jnp.full_like(main, -jnp.inf).at[det.x_index].set(
        lower, mode="drop"))


def log_phi_term(det: Detections, sigma_phi_deg, isotropic_fraction):
    """ln p(n_o | σ_Φ) per detection — the measured planet normal's density per steradian —
    the mean over the two candidates where nodes are unresolved.

    Parameters
    ----------
    det : Detections
        Detections given as Gaussian summaries: the candidates ``phi1``, ``phi2`` [rad], the
        orbit normal's error ``phi_err_deg`` [deg] and ``ambiguous`` (1.0: two candidates).
    sigma_phi_deg : float or jax.Array
        σ_Φ, the Fisher dispersion of the planet's orbit normal about the binary's [deg].
    isotropic_fraction : float
        f_iso, the fraction of planets with isotropic orbit normals (dimensionless).

    Returns
    -------
    jax.Array, shape (n,)
        ln p(n_o | σ_Φ, f_iso) per detection row, padding rows included [ln sr⁻¹].
    """
    l1 = log_measured_normal_density(det.phi1, sigma_phi_deg, det.phi_err_deg,
                                     isotropic_fraction)
    l2 = log_measured_normal_density(det.phi2, sigma_phi_deg, det.phi_err_deg,
                                     isotropic_fraction)
    both = jnp.logaddexp(l1, l2) - jnp.log(2.0)
    return jnp.where(det.ambiguous > 0, both, l1)


def log_sample_term(det: Detections, mf: MassFunction, sigma_phi_deg, isotropic_fraction):
    """ln (1/S) Σ_s P_det(M_s) p(M_s|Λ) 4π p(n_s|σ_Φ) per detection given as posterior
    samples (P_det = 1[M_lim ≤ M_s] for the step criterion; it is in ``sample_weight``): the
    population density over the interim prior (uniform in M, isotropic normal).

    Parameters
    ----------
    det : Detections
        Detections given as posterior samples, each [n, S]: ``mass_samples`` [M_J],
        ``phi_samples`` [rad] and ``sample_weight`` (P_det(M_s) 1[M_lim ≤ M_s ≤ M_cap],
        dimensionless; 0: the sample is left out).
    mf : MassFunction
        The mass function at the hyperparameters (masses [M_J]).
    sigma_phi_deg : float or jax.Array
        σ_Φ, the Fisher dispersion of the planet's orbit normal about the binary's [deg].
    isotropic_fraction : float
        f_iso, the fraction of planets with isotropic orbit normals (dimensionless).

    Returns
    -------
    jax.Array, shape (n,)
        ln of the sample mean per detection row, padding rows included: p(M_s|Λ) is a
        density per M_J and 4π p(n_s|σ_Φ) is dimensionless, so the term is [ln M_J⁻¹].
    """
    lp = _log_sample_weights(det, mf, sigma_phi_deg, isotropic_fraction)
    return jax.nn.logsumexp(lp, axis=-1) - jnp.log(det.mass_samples.shape[-1])


def _log_sample_weights(det: Detections, mf: MassFunction, sigma_phi_deg, isotropic_fraction):
    """ln of each sample's term of :func:`log_sample_term` [n, S] (−∞: left out)."""
    lp = (log_pdf(det.mass_samples, mf) + LOG_4PI
          + log_population_normal_density(det.phi_samples, sigma_phi_deg, isotropic_fraction))
    return jnp.where(det.sample_weight > 0, lp + jnp.log(jnp.where(det.sample_weight > 0,
                                                                   det.sample_weight, 1.0)),
                     -jnp.inf)


SAMPLE_ESS_MIN: float = 20.0  # effective samples per detection below which a fit warns


def sample_effective_sizes(params: dict, data: PopulationData, fixed: FixedPopulation):
    r"""Per detection given as posterior samples: the effective number of samples of its sample
    mean at hyperparameters ``params``, N_eff,i = (Σ_s w_s)² / Σ_s w_s², and the Monte-Carlo
    variance of the estimated ln L, Σ_i (1/N_eff,i − 1/S) (the delta method for the log of a
    sample mean; Talbot & Golomb 2023 ask for ≲ 1). Returns (N_eff [n], variance); padding rows
    have N_eff = S. The fixed-k model only.

    Parameters
    ----------
    params : dict
        The hyperparameters by sample site, scalars: ``mass_slope`` (a, dimensionless),
        ``mass_max_mj`` (M_max [M_J]) and ``sigma_phi_deg`` (σ_Φ [deg]) are read (``eta``
        does not enter the weights).
    data : PopulationData
        Prepared data (:func:`gaiacbp.inference.data.prepare_data`) whose detections are
        posterior samples.
    fixed : FixedPopulation
        The population settings that are not sampled
        (:func:`gaiacbp.inference.data.fixed_population`).

    Returns
    -------
    n_eff : jax.Array, shape (n,)
        Effective number of samples per detection row (a count; S for padding rows).
    variance : jax.Array
        The Monte-Carlo variance of the estimated ln L, summed over the detections, a scalar
        [nats²].
    """
    det = data.detections
    mf = at_hyperparameters(fixed.mass_function, params)
    lp = _log_sample_weights(det, mf, params["sigma_phi_deg"], fixed.isotropic_fraction)
    n_s = lp.shape[-1]
    n_eff = jnp.exp(2.0 * jax.nn.logsumexp(lp, axis=-1) - jax.nn.logsumexp(2.0 * lp, axis=-1))
    n_eff = jnp.where(det.weight > 0, n_eff, float(n_s))
    return n_eff, jnp.sum(jnp.where(det.weight > 0, 1.0 / n_eff - 1.0 / n_s, 0.0))


def log_likelihood(params: dict, data: PopulationData, fixed: FixedPopulation):
    """ln L(Λ) and N_exp(Λ) for hyperparameters ``params`` (a dict of the sample sites).

    Parameters
    ----------
    params : dict
        The hyperparameters by sample site, scalars (floats or JAX arrays): ``eta`` (η,
        planets per binary), ``mass_slope`` (a, the slope of dN/dlnM ∝ M^a, dimensionless),
        ``mass_max_mj`` (M_max [M_J]), ``sigma_phi_deg`` (σ_Φ [deg]) and, with a period-ratio
        population, ``period_ratio_slope`` (γ, the slope of dN/dlnk, dimensionless).
    data : PopulationData
        The compressed survey and the detections
        (:func:`gaiacbp.inference.data.prepare_data`); a
        :class:`~gaiacbp.yields.periods.PeriodSurvey` survey selects the period-ratio
        likelihood.
    fixed : FixedPopulation
        The population settings that are not sampled
        (:func:`gaiacbp.inference.data.fixed_population`).

    Returns
    -------
    log_l : jax.Array
        ln L(Λ), a scalar [nats]; padding rows (``weight`` 0) do not contribute.
    n_exp : jax.Array
        N_exp(Λ), the expected number of detected planets in the survey, a scalar.
    """
    if isinstance(data.survey, PeriodSurvey):
        return _log_likelihood_periods(params, data, fixed)
    mf = at_hyperparameters(fixed.mass_function, params)
    eta = as_float(params["eta"])
    n_exp = expected_yield(data.survey, eta, mf)[0]
    det = data.detections
    if det.mass_samples is not None:
        per_det = jnp.log(eta) + log_sample_term(det, mf, params["sigma_phi_deg"],
                                                 fixed.isotropic_fraction)
    else:
        per_det = (jnp.log(eta) + log_mass_term(det, mf)
                   + log_phi_term(det, params["sigma_phi_deg"], fixed.isotropic_fraction))
    return -n_exp + jnp.sum(jnp.where(det.weight > 0, per_det, 0.0)), n_exp


def _log_likelihood_periods(params: dict, data: PopulationData, fixed: FixedPopulation):
    """ln L with the period-ratio population: N_exp integrated over k
    (:func:`gaiacbp.yields.periods.period_expected_yield`) and each detection's term through its
    measured period (:mod:`gaiacbp.inference.periods`)."""
    mf = at_hyperparameters(fixed.mass_function, params)
    eta = as_float(params["eta"])
    gamma = as_float(params["period_ratio_slope"])
    n_exp = period_expected_yield(data.survey, eta, mf, gamma)
    det = data.detections
    pt = det.period
    if det.mass_samples is not None:
        per_det = jnp.log(eta) + log_sample_period_term(
            det, pt, mf, gamma, fixed.log_span, params["sigma_phi_deg"], fixed.isotropic_fraction)
    else:
        per_det = (jnp.log(eta)
                   + log_mass_period_term(det, pt, log_mass_term(det, mf), mf, gamma,
                                          fixed.log_span)
                   + log_phi_term(det, params["sigma_phi_deg"], fixed.isotropic_fraction))
    return -n_exp + jnp.sum(jnp.where(det.weight > 0, per_det, 0.0)), n_exp


__all__ = [
    "SAMPLE_ESS_MIN",
    "log_likelihood",
    "log_mass_term",
    "log_phi_term",
    "log_sample_term",
    "sample_effective_sizes",
]
