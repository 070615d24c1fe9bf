r"""The population likelihood: an inhomogeneous Poisson process with exact selection.

Hyperparameters Λ = (η, a, M_max, σ_Φ) (sample sites ``eta``, ``mass_slope``, ``mass_max_mj``,
``sigma_phi_deg``); the period ratio k, M_min, M_cap, the edge slope b and the isotropic fraction
are fixed by the model file. For detections i with hosts h(i) (Mandel, Farr & Gair 2019;
Loredo 2004):

.. math::
    \ln L(Λ) = −N_{exp}(Λ) + \sum_i \left[\ln η + \ln \int_{M_{lim,h(i)}}^{M_{cap}} p(M|Λ)\,
               N(M_i^{obs} | M, σ_{M,i}(M))\, dM + \ln p(n_{o,i} | σ_Φ)\right],
    \qquad N_{exp}(Λ) = η \sum_j S(M_{lim,j} | Λ).

* The selection term N_exp is :func:`gaiacbp.selection.expected_yield` on the survey compressed
  once (:func:`gaiacbp.selection.compress`) — the very function that computes the forecast — so
  an evaluation costs O(mass bins), not O(survey).
* The mass integral (the detection step 1[M ≥ M_lim] times the measurement density) is a
  Gauss–Legendre rule in ln M on the window [max(M_lim, M_min, M^obs − 6σ), min(M_cap,
  M^obs + 6σ)], split where the mass function has kinks: at the fixed M_turn once, when the
  data are prepared (the few windows straddling it get a second, lower window), and at the
  sampled M_max in every evaluation (two pieces per window).
* The mutual-inclination term is closed form (:mod:`gaiacbp.inclination`): the density per
  steradian of the measured planet normal, a Fisher measurement error convolved with the Fisher
  population; with unresolved nodes it is the mean over the two candidate normals. Φ does not
  enter the detection criterion, so it needs no selection term.
* The mass error is σ_M,i(M) = sqrt(σ_a,i² + (f_i M)²): an astrometric part σ_a (constant in M,
  since σ_M/M ≈ √2/(S/N) and S/N ∝ M) and a part f_i M from the binary's mass uncertainty.
  ``mass_err`` is σ at the measured mass and ``mass_frac_err_sys`` is f_i (0 if absent).
* The period carries no information on Λ while k is fixed (P_p = k P_bin exactly). With a
  period-ratio population (``planets.period_ratio_law = "powerlaw"``, γ =
  ``period_ratio_slope`` sampled) N_exp integrates over k
  (:func:`gaiacbp.yields.periods.period_expected_yield`, compressed by
  :func:`compress_period_survey`) and each detection's term integrates over k through its
  measured period (:mod:`gaiacbp.inference.periods`).
* Detections given as posterior samples (M_s, Φ_s), s = 1..S, drawn under an interim prior
  uniform in M and isotropic in the orbit normal, replace the two integrals by the sample mean
  of the population density over the interim prior (Hogg, Myers & Bovy 2010):
  ln (1/S) Σ_s 1[M_s ≥ M_lim] p(M_s|Λ) · 4π p(n_s|σ_Φ) (:func:`log_sample_term`).

The mass function's upper end: a hard truncation at a free M_max makes the likelihood
discontinuous in M_max (NUTS then collapses to tiny steps). Our family keeps dN/dlnM continuous
in M and M_max — a power law M^a up to M_max, M^−b above (b fixed, up to a fixed M_cap) — see
:mod:`gaiacbp.massfunction` and the model files.
"""

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist

from gaiacbp._jax import as_float
from gaiacbp.config import BASE_HYPERPARAMETERS, HYPERPARAMETERS, ModelConfig
from gaiacbp.io import InputError
from gaiacbp.population.inclination import (
    LOG_4PI,
    log_measured_normal_density,
    log_population_normal_density,
)
from gaiacbp.population.massfunction import MassFunction, log_pdf
from gaiacbp.yields.pdet import detection_model
from gaiacbp.yields.periods import (
    PeriodGeometry,
    PeriodSurvey,
    binary_geometry,
    compress_periods,
    period_expected_yield,
)
from gaiacbp.yields.selection import (
    CompressedSurvey,
    Levels,
    Survey,
    compress_levels_padded,
    expected_yield,
    mass_grid,
    pad_rows,
    padded_size,
    smooth_detection_curve,
    survey_levels_padded,
)

from .measurement import log_mass_integrand, split_at_mass_max
from .periods import (
    PERIOD_WINDOW_SIGMA,
    PeriodTerms,
    log_mass_period_term,
    log_sample_period_term,
)

N_GL: int = 24  # Gauss–Legendre nodes per piece (the mass window is split at the kinks)
X_PAD: int = 32  # padded data: the rows below M_turn come in multiples of this
WINDOW_SIGMA: float = 6.0  # measurement window half-width in σ_M (tail beyond: 2e-9)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(N_GL)


class Detections(NamedTuple):
    """Detections aligned with their hosts (internal units; angles in radians)."""

    ln_lo: jax.Array  # ln of the lower end of the mass window [ln M_J]
    ln_hi: jax.Array  # ln of the upper end
    m_obs: jax.Array  # measured mass [M_J]
    m_err_abs: jax.Array  # mass-independent part of the uncertainty [M_J]
    m_err_frac: jax.Array  # fractional part: σ_M(M) = sqrt(m_err_abs² + (m_err_frac M)²)
    phi1: jax.Array  # mutual-inclination candidate 1 [rad]
    phi2: jax.Array  # candidate 2 (equal to phi1 when nodes are resolved)
    phi_err_deg: jax.Array  # angular error of the measured orbit normal [deg]
    ambiguous: jax.Array  # 1.0 where the node ambiguity gives two candidates
    weight: jax.Array  # 1.0 for a detection, 0.0 for padding (fixed shapes: one compile)
    # posterior samples instead of the summaries above (None: summaries), each [n, S]
    mass_samples: jax.Array | None = None  # [M_J]
    phi_samples: jax.Array | None = None  # [rad]
    sample_weight: jax.Array | None = None  # P_det(M_s) 1[M_lim ≤ M_s ≤ M_cap] (0: left out)
    # windows straddling M_turn: [ln_lo, ln_hi] above is the part above M_turn, these rows the
    # part below (x_index: the detection; out of range for padding rows)
    x_index: jax.Array | None = None
    x_ln_lo: jax.Array | None = None
    x_ln_hi: jax.Array | None = None
    # the measured periods, for the period-ratio population (None: k fixed)
    period: PeriodTerms | None = None
    # an injection–recovery P_det: each host's curve P_det(M) as points (ln M, P) [n, B]
    # (None: the step criterion)
    pdet_ln_m: jax.Array | None = None
    pdet_p: jax.Array | None = None


class PopulationData(NamedTuple):
    """Everything the likelihood needs: the compressed survey and the detections."""

    survey: CompressedSurvey
    detections: Detections


class FixedPopulation(NamedTuple):
    """The population settings that are not sampled (from the model file)."""

    mass_function: MassFunction  # its slope and M_max are replaced by the sampled values
    isotropic_fraction: float
    log_span: float | None = None  # ln(k_max/k_crit) of the period-ratio population (else None)


def fixed_population(model: ModelConfig) -> FixedPopulation:
    p = model.planets
    if p.has_period_law:
        return FixedPopulation(p.mass_function(), p.isotropic_fraction,
                               math.log(p.period_ratio_span))
    return FixedPopulation(p.mass_function(), p.isotropic_fraction)


def model_hyperparameters(model: ModelConfig) -> tuple[str, ...]:
    """The hyperparameters of ``model``: η, a, M_max, σ_Φ, and γ (``period_ratio_slope``) when
    the period ratio is a population distribution."""
    return HYPERPARAMETERS if model.planets.has_period_law else BASE_HYPERPARAMETERS


def mass_function(params: dict, fixed: FixedPopulation) -> MassFunction:
    """The mass function at hyperparameters ``params`` (``mass_slope``, ``mass_max_mj``)."""
    return fixed.mass_function._replace(slope=params["mass_slope"], m_max=params["mass_max_mj"])


def fiducial_params(model: ModelConfig) -> dict[str, float]:
    """The hyperparameters of the model file's forward model (the paper's fiducial point)."""
    p = model.planets
    out = {"eta": p.occurrence, "mass_slope": p.mass_slope, "mass_max_mj": p.mass_max_mj,
           "sigma_phi_deg": p.sigma_phi_deg}
    if p.has_period_law:
        out["period_ratio_slope"] = p.period_ratio_slope
    return out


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
    turnover)."""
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
    the mean over the two candidates where nodes are unresolved."""
    l1 = log_measured_normal_density(det.phi1, sigma_phi_deg, det.phi_err_deg,
                                     isotropic_fraction)
    l2 = log_measured_normal_density(det.phi2, sigma_phi_deg, det.phi_err_deg,
                                     isotropic_fraction)
    both = jnp.logaddexp(l1, l2) - jnp.log(2.0)
    return jnp.where(det.ambiguous > 0, both, l1)


def log_sample_term(det: Detections, mf: MassFunction, sigma_phi_deg, isotropic_fraction):
    """ln (1/S) Σ_s P_det(M_s) p(M_s|Λ) 4π p(n_s|σ_Φ) per detection given as posterior
    samples (P_det = 1[M_lim ≤ M_s] for the step criterion; it is in ``sample_weight``): the
    population density over the interim prior (uniform in M, isotropic normal)."""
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
    have N_eff = S. The fixed-k model only."""
    det = data.detections
    mf = mass_function(params, fixed)
    lp = _log_sample_weights(det, mf, params["sigma_phi_deg"], fixed.isotropic_fraction)
    n_s = lp.shape[-1]
    n_eff = jnp.exp(2.0 * jax.nn.logsumexp(lp, axis=-1) - jax.nn.logsumexp(2.0 * lp, axis=-1))
    n_eff = jnp.where(det.weight > 0, n_eff, float(n_s))
    return n_eff, jnp.sum(jnp.where(det.weight > 0, 1.0 / n_eff - 1.0 / n_s, 0.0))


def log_likelihood(params: dict, data: PopulationData, fixed: FixedPopulation):
    """ln L(Λ) and N_exp(Λ) for hyperparameters ``params`` (a dict of the sample sites)."""
    if isinstance(data.survey, PeriodSurvey):
        return _log_likelihood_periods(params, data, fixed)
    mf = mass_function(params, fixed)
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
    mf = mass_function(params, fixed)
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


def prior_distribution(spec: tuple):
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
    forward model's value (a ``fixed`` prior)."""
    given = dict(model.priors)
    fid = fiducial_params(model)
    return {name: given.get(name, ("fixed", fid[name])) for name in model_hyperparameters(model)}


def population_model(data: PopulationData, fixed: FixedPopulation, priors: dict[str, tuple]):
    """NumPyro model: hyperparameters as sample sites, the likelihood through ``factor``."""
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


# --- data preparation ----------------------------------------------------------------------

def survey_arrays(cols: dict) -> Survey:
    """A :class:`Survey` from validated survey columns (σ_m already resolved)."""
    return Survey(
        m_bin=jnp.asarray(cols["m1"] + cols["m2"]),
        p_bin=jnp.asarray(cols["p_bin"]),
        distance=jnp.asarray(cols["distance"]),
        sigma_m=jnp.asarray(cols["sigma_m"]),
        n_meas=jnp.asarray(cols["n_meas"], dtype=float),
        mu=jnp.asarray(cols["m2"] / (cols["m1"] + cols["m2"])),
        e_bin=jnp.asarray(cols["e_bin"]) if "e_bin" in cols else None,
    )


def prepare_data(survey: Survey, host_index: np.ndarray, det_cols: dict, model: ModelConfig,
                 *, where: str = "detections", pad_to: int = 1) -> PopulationData:
    """Compress ``survey`` and align detections with their hosts (rows of ``survey``).

    ``det_cols`` holds ``mass``, ``mass_err`` [M_J] (optionally ``mass_frac_err_sys``, the part
    of the error proportional to the mass, e.g. from the binary's mass) and either ``phi``,
    ``phi_err`` [deg] or the orbit angles ``inc_bin``, ``node_bin``, ``inc_planet``,
    ``node_planet`` [deg] with ``inc_bin_err``, ``inc_planet_err`` and ``nodes_resolved`` — or
    posterior samples ``mass_samples`` [M_J] and ``phi_samples`` [deg] (2-d, detections × S),
    which are then used instead. With ``pad_to`` > 1 the detections are padded (weight 0) to a
    multiple of it, so that catalogues of similar size share one compiled sampler
    (simulation-based calibration).

    With a period-ratio population (``planets.period_ratio_law = "powerlaw"``) the survey needs
    ``mu`` and ``e_bin`` (:func:`survey_arrays`), the detections ``period`` and ``period_err``
    [d] (or posterior samples ``period_samples`` with the sample columns), and the survey is
    compressed for the selection integral over k (:func:`gaiacbp.yields.periods.compress_periods`).
    """
    g, p = model.gaia, model.planets
    if p.has_period_law:
        return _prepare_period_data(survey, host_index, det_cols, model, where=where,
                                    pad_to=pad_to)
    detection = detection_model(model)
    levels = survey_levels_padded(survey, period_ratio=p.period_ratio, detection=detection)
    acc_np = np.any(levels.weight > 0, axis=0)
    if not acc_np.any():
        p_max = float(detection.x_max) * g.duration_day / p.period_ratio
        raise InputError(
            f"survey has no accessible binary: none has P_bin <= {p_max:.1f} d (planet period "
            f"{p.period_ratio:g} x P_bin detectable in the {g.duration_yr:g}-yr mission)")
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    cs = compress_levels_padded(levels, edges)
    n = len(host_index)
    for i in range(n):
        if not acc_np[host_index[i]]:
            raise InputError(f"{where}: row {i + 1}: host's period is not accessible at k = "
                             f"{p.period_ratio:g} (no planet of this host can be detected)")
    host = np.asarray(host_index, int)
    m_lim_h = levels.m_lim[0][host] if n else np.zeros(0)  # P_det = 0 below the lowest level
    curve = None
    if levels.m_lim.shape[0] > 1:  # an injection–recovery P_det: its curve per host
        curve = smooth_detection_curve(Levels(levels.m_lim[:, host], levels.weight[:, host]))
    det, _ = _detections(det_cols, m_lim_h, p, where, pad_to, pdet=curve)
    return PopulationData(cs, det)


def _detections(det_cols: dict, m_lim_h, p, where: str, pad_to: int, *, sample_ok=None,
                window: dict | None = None, pdet=None):
    """:class:`Detections` of the detection columns with their hosts' limits ``m_lim_h``
    (per detection; per sample as [n, S] for samples under the period population, with
    ``sample_ok`` marking the samples inside the period support), padded to a multiple of
    ``pad_to``; returns it and the padded length. ``window`` (period population): the mass
    windows may be empty (the whole window in the band), and ``window`` receives their ends.
    ``pdet``: each host's P_det curve (ln M, P) [n, B] (injection–recovery), which weights the
    mass integral and the samples."""
    n = len(det_cols["mass"]) if "mass" in det_cols else len(m_lim_h)
    n_pad = max(pad_to, pad_to * -(-n // pad_to)) if pad_to > 1 else n
    dummy = {"ln_lo": 0.0, "ln_hi": 1.0, "m_obs": 1.5, "m_err_abs": 1.0, "m_err_frac": 0.0,
             "phi1": 0.5, "phi2": 0.5, "phi_err_deg": 10.0, "ambiguous": 0.0, "weight": 0.0}
    samples = extra = None
    if "mass_samples" in det_cols:
        cols = {k: np.full(n, v) for k, v in dummy.items()} | {"weight": np.ones(n)}
        samples = _sample_arrays(det_cols, m_lim_h, p, where, sample_ok=sample_ok)
        if pdet is not None:  # P_det(M_s) joins the samples' weights
            p_s = np.stack([np.interp(np.log(ms), u, pv) for ms, u, pv
                            in zip(samples[0], *pdet, strict=True)]) if n else samples[2]
            samples = (samples[0], samples[1], samples[2] * p_s)
    else:
        cols, extra = _summary_arrays(det_cols, m_lim_h, p, where, window=window)

    def pad(x, value):
        x = np.asarray(x, dtype=float)
        return jnp.asarray(np.concatenate([x, np.full((n_pad - n, *x.shape[1:]), value)]))

    det = Detections(**{k: pad(v, dummy[k]) for k, v in cols.items()})
    if extra is not None:  # padding rows: a dummy window, an index that is dropped
        index, x_lo, x_hi = extra
        n_x = len(index)
        n_x_pad = padded_size(n_x, X_PAD) if pad_to > 1 else n_x
        fill = np.full(n_x_pad - n_x, 1.0)
        det = det._replace(x_index=jnp.asarray(np.concatenate([index, fill * n_pad]), int),
                           x_ln_lo=jnp.asarray(np.concatenate([x_lo, 0.0 * fill])),
                           x_ln_hi=jnp.asarray(np.concatenate([x_hi, fill])))
    if pdet is not None and samples is None:  # padding rows: P_det = 1
        det = det._replace(pdet_ln_m=pad(pdet[0], 0.0), pdet_p=pad(pdet[1], 1.0))
    if samples is not None:  # padding rows: one valid dummy sample each (finite gradients)
        det = det._replace(mass_samples=pad(samples[0], 1.5), phi_samples=pad(samples[1], 0.5),
                           sample_weight=pad(samples[2], 1.0))
    return det, n_pad


@partial(jax.jit, static_argnames=("rule", "log_span"))
def _geometry_jit(survey: Survey, *, rule, log_span, snr_threshold, duration_day):
    return binary_geometry(survey.m_bin, survey.mu, survey.e_bin, survey.p_bin, survey.distance,
                           survey.sigma_m, survey.n_meas, rule=rule, log_span=log_span,
                           snr_threshold=snr_threshold, duration_day=duration_day)


_compress_periods_jit = jax.jit(compress_periods, static_argnums=(4,))


def period_geometry_padded(survey: Survey, model: ModelConfig):
    """k_crit, w = ln M_lim(k_crit) and τ of every survey binary (host arrays of the survey's
    length; padded, jitted path). The survey must carry ``mu`` and ``e_bin``."""
    p, g = model.planets, model.gaia
    n = survey.m_bin.shape[0]
    if survey.e_bin is None or survey.mu is None:
        raise InputError("survey: the period-ratio population needs each binary's eccentricity "
                         "(column 'e_bin') and mass ratio")
    n_pad = padded_size(n)
    padded = Survey(*(jnp.asarray(pad_rows(x, n_pad, v)) for x, v in zip(
        survey, (1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.0), strict=True)))
    geom = _geometry_jit(padded, rule=p.stability, log_span=math.log(p.period_ratio_span),
                         snr_threshold=g.snr_threshold, duration_day=g.duration_day)
    return PeriodGeometry(*(np.asarray(x)[:n] for x in geom))


def compress_period_survey(geom: PeriodGeometry, model: ModelConfig, *, weights=None):
    """:func:`gaiacbp.yields.periods.compress_periods` of host arrays (padded, jitted)."""
    p = model.planets
    n = len(geom.w)
    n_pad = padded_size(n)
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    wt = None if weights is None else jnp.asarray(pad_rows(weights, n_pad, 0.0))
    return _compress_periods_jit(jnp.asarray(pad_rows(geom.w, n_pad, 0.0)),
                                 jnp.asarray(pad_rows(geom.tau, n_pad, -1.0)),
                                 jnp.asarray(pad_rows(np.ones(n, bool), n_pad, False)), edges,
                                 math.log(p.period_ratio_span), weights=wt)


def _prepare_period_data(survey: Survey, host_index, det_cols: dict, model: ModelConfig, *,
                         where: str, pad_to: int) -> PopulationData:
    """:func:`prepare_data` for the period-ratio population (see :mod:`gaiacbp.inference.periods`
    for the windows and the band)."""
    p, g = model.planets, model.gaia
    geom = period_geometry_padded(survey, model)
    if not (geom.tau > 0).any():
        raise InputError(f"survey has no accessible binary: none has k_crit P_bin <= "
                         f"{g.duration_day:.1f} d (the {g.duration_yr:g}-yr mission)")
    cs = compress_period_survey(geom, model)
    n = len(host_index)
    for i in range(n):
        if not geom.tau[host_index[i]] > 0:
            raise InputError(f"{where}: row {i + 1}: host's stability limit k_crit P_bin = "
                             f"{geom.k_crit[host_index[i]] * survey.p_bin[host_index[i]]:.1f} d "
                             f"is beyond the {g.duration_yr:g}-yr mission (no planet of this "
                             f"host can be detected)")
    w_h, tau_h = geom.w[host_index], geom.tau[host_index]
    p_crit = geom.k_crit[host_index] * np.asarray(survey.p_bin)[host_index]
    pd = {"t_lo": 0.0, "t_hi": 0.1, "w": -10.0, "p_obs": math.exp(0.05), "p_err": 0.1,
          "p_crit": 1.0}
    if "mass_samples" in det_cols:
        if "period_samples" not in det_cols:
            raise InputError(f"{where}: missing column 'period_samples' (the period-ratio "
                             f"population needs period samples with the mass samples)")
        ps = (np.asarray(det_cols["period_samples"], dtype=float).reshape(n, -1) if n
              else np.ones((0, 1)))
        if n and ps.shape[1] != np.asarray(det_cols["mass_samples"]).reshape(n, -1).shape[1]:
            raise InputError(f"{where}: columns 'period_samples' and 'mass_samples' differ in "
                             f"their number of samples")
        t_s = np.log(ps / p_crit[:, None]) if n else np.zeros((0, 1))
        ok_t = (t_s >= 0.0) & (t_s <= tau_h[:, None])
        m_lim_s = np.exp(w_h[:, None] - 2.0 * t_s / 3.0)
        det, n_pad = _detections(det_cols, m_lim_s, p, where, pad_to, sample_ok=ok_t)
        ok = np.asarray(det.sample_weight)[:n] > 0
        first = np.argmax(ok, axis=1) if n else np.zeros(0, int)
        t_in = np.take_along_axis(t_s, first[:, None], axis=1) if n else t_s
        jac_in = -np.log(np.take_along_axis(ps, first[:, None], axis=1)) if n else t_s
        t_samples = np.where(ok, t_s, t_in)
        log_jac = np.where(ok, -np.log(ps), jac_in)
        rows = {k: np.full(n, v) for k, v in pd.items()}
        band = (np.zeros(0, int), np.zeros(0), np.zeros(0))
    else:
        p_obs = np.asarray(det_cols["period"], dtype=float)
        p_err = np.asarray(det_cols["period_err"], dtype=float)
        for i in np.flatnonzero(~(p_err > 0)):
            raise InputError(f"{where}: row {i + 1}, column 'period_err': {p_err[i]:g} d; the "
                             f"period-ratio population needs a period error > 0")
        p_lo = p_obs - PERIOD_WINDOW_SIGMA * p_err
        t_lo = np.where(p_lo > 0, np.log(np.maximum(p_lo, 1e-300) / p_crit), 0.0).clip(0.0)
        t_hi = np.minimum(tau_h, np.log((p_obs + PERIOD_WINDOW_SIGMA * p_err) / p_crit))
        for i in np.flatnonzero(~(t_lo < t_hi)):
            raise InputError(
                f"{where}: row {i + 1}, column 'period': {p_obs[i]:.6g} d is more than "
                f"{PERIOD_WINDOW_SIGMA:g} sigma outside the host's range [k_crit P_bin, "
                f"min({p.period_ratio_span:g} k_crit P_bin, T)] = [{p_crit[i]:.6g}, "
                f"{p_crit[i] * math.exp(tau_h[i]):.6g}] d")
        window: dict = {}
        det, n_pad = _detections(det_cols, np.exp(w_h - 2.0 * t_lo / 3.0), p, where, pad_to,
                                 window=window)
        b1 = np.clip(w_h - 2.0 * t_lo / 3.0, window["u0"], window["u1"])
        b0 = np.clip(w_h - 2.0 * t_hi / 3.0, window["u0"], window["u1"])
        for i in np.flatnonzero(~(b0 < window["u1"])):
            raise InputError(
                f"{where}: row {i + 1}, column 'mass': {det_cols['mass'][i]:g} M_J is more than "
                f"{WINDOW_SIGMA:g} sigma below the host's detection limit at every period the "
                f"measurement allows (>= {math.exp(w_h[i] - 2.0 * t_hi[i] / 3.0):.3g} M_J)")
        rows = {"t_lo": t_lo, "t_hi": t_hi, "w": w_h, "p_obs": p_obs, "p_err": p_err,
                "p_crit": p_crit}
        has_band = b1 > b0
        band = (np.flatnonzero(has_band), b0[has_band], b1[has_band])
        t_samples = log_jac = None

    def pad(x, value):
        x = np.asarray(x, dtype=float)
        return jnp.asarray(np.concatenate([x, np.full((n_pad - n, *x.shape[1:]), value)]))

    index, b_lo, b_hi = band
    n_b = len(index)
    # padded (pad_to > 1, e.g. SBC): powers of two from 32, so that few shapes need compiling
    n_b_pad = max(X_PAD, 1 << max(n_b - 1, 0).bit_length()) if pad_to > 1 else n_b
    fill = np.ones(n_b_pad - n_b)
    terms = PeriodTerms(
        **{k: pad(v, pd[k]) for k, v in rows.items()},
        b_index=jnp.asarray(np.concatenate([index, fill * n_pad]), int),
        b_lo=jnp.asarray(np.concatenate([b_lo, 0.0 * fill])),
        b_hi=jnp.asarray(np.concatenate([b_hi, 0.1 * fill])),
        t_samples=None if t_samples is None else pad(t_samples, 0.05),
        log_jac=None if log_jac is None else pad(log_jac, -0.05))
    return PopulationData(cs, det._replace(period=terms))


def _summary_arrays(det_cols: dict, m_lim_h, p, where: str, *, window: dict | None = None):
    """The Gaussian-summary columns of :class:`Detections` (mass window, errors, Φ candidates)
    and the windows' parts below M_turn (detection index, ln lower, ln upper end). With
    ``window`` (a dict), a window that the limit empties is kept (lower end = upper end) and
    ``window["u0"]``, ``window["u1"]`` receive ln of the measurement window's ends."""
    n = len(m_lim_h)
    m_obs = np.asarray(det_cols["mass"], dtype=float)
    m_err = np.asarray(det_cols["mass_err"], dtype=float)
    frac = np.asarray(det_cols.get("mass_frac_err_sys", np.zeros(n)), dtype=float)
    err_abs = np.sqrt(np.maximum(m_err**2 - (frac * m_obs) ** 2, 0.0))
    for i in np.flatnonzero(err_abs <= 0.0):
        raise InputError(f"{where}: row {i + 1}, column 'mass_err': {m_err[i]:g} M_J is not "
                         f"larger than mass_frac_err_sys x mass = {frac[i] * m_obs[i]:g} M_J")
    # window: ±6σ, with σ taken at the upper end for a mass-proportional term
    wide = np.hypot(err_abs, frac * (m_obs + WINDOW_SIGMA * m_err))
    lo = np.maximum.reduce([m_lim_h, np.full(n, p.mass_min_mj), m_obs - WINDOW_SIGMA * wide])
    hi = np.minimum(p.mass_cap_mj, m_obs + WINDOW_SIGMA * wide)
    if window is not None:
        lo0 = np.maximum(p.mass_min_mj, m_obs - WINDOW_SIGMA * wide)
        for i in np.flatnonzero(~(lo0 < hi)):
            raise InputError(f"{where}: row {i + 1}, column 'mass': {m_obs[i]:g} M_J is more "
                             f"than {WINDOW_SIGMA:g} sigma outside [{p.mass_min_mj:g}, "
                             f"{p.mass_cap_mj:g}] M_J")
        window["u0"], window["u1"] = np.log(lo0), np.log(hi)
        lo = np.minimum(lo, hi)
    for i in np.flatnonzero(~(lo < hi) & (window is None)):
        raise InputError(
            f"{where}: row {i + 1}, column 'mass': {m_obs[i]:g} M_J is more than "
            f"{WINDOW_SIGMA:g} sigma outside [host detection limit {m_lim_h[i]:.3g}, "
            f"{p.mass_cap_mj:g}] M_J"
        )
    if "phi" in det_cols:
        phi1 = np.deg2rad(det_cols["phi"])
        phi2 = phi1
        phi_err = np.asarray(det_cols["phi_err"], dtype=float)
        ambiguous = np.zeros(n)
    else:
        from gaiacbp.population.inclination import mutual_inclination_candidates

        rad = {k: np.deg2rad(det_cols[k]) for k in ("inc_bin", "node_bin", "inc_planet",
                                                    "node_planet")}
        c1, c2 = mutual_inclination_candidates(rad["inc_bin"], rad["node_bin"],
                                               rad["inc_planet"], rad["node_planet"])
        phi1, phi2 = np.asarray(c1), np.asarray(c2)
        phi_err = np.hypot(det_cols["inc_planet_err"], det_cols["inc_bin_err"])
        ambiguous = 1.0 - np.asarray(det_cols["nodes_resolved"], dtype=float)
    # keep Φ strictly inside (0, π) where its density has a sin Φ factor
    clip = 1e-9
    # windows straddling the fixed M_turn: the part below it becomes a row of its own
    turn = p.mass_turn_mj
    split = (lo < turn) & (turn < hi)
    extra = (np.flatnonzero(split), np.log(lo[split]), np.full(int(split.sum()), np.log(turn)))
    lo = np.where(split, turn, lo)
    return {"ln_lo": np.log(lo), "ln_hi": np.log(hi), "m_obs": m_obs, "m_err_abs": err_abs,
            "m_err_frac": frac, "phi1": np.clip(phi1, clip, np.pi - clip),
            "phi2": np.clip(phi2, clip, np.pi - clip), "phi_err_deg": phi_err,
            "ambiguous": ambiguous, "weight": np.ones(n)}, extra


def _sample_arrays(det_cols: dict, m_lim_h, p, where: str, *, sample_ok=None):
    """Posterior samples (mass, Φ [rad], weight): samples below the host's detection limit
    (``m_lim_h`` per detection, or per sample [n, S]), outside [M_min, M_cap] or, with
    ``sample_ok``, outside the period support get weight 0 (and a valid stand-in value, for
    finite gradients)."""
    n = len(m_lim_h)
    if n == 0:
        return np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 1))
    ms = np.asarray(det_cols["mass_samples"], dtype=float).reshape(n, -1)
    phi = np.deg2rad(np.asarray(det_cols["phi_samples"], dtype=float).reshape(n, -1))
    lim = np.asarray(m_lim_h, dtype=float)
    lo = np.maximum(lim, p.mass_min_mj)
    lo = lo[:, None] if lo.ndim == 1 else lo
    ok = (ms >= lo) & (ms <= p.mass_cap_mj)
    if sample_ok is not None:
        ok = ok & sample_ok
    for i in np.flatnonzero(~ok.any(axis=1)):
        what = ("is detectable at its period (above the host's limit there, with the period "
                "in the host's range)" if sample_ok is not None else
                f"lies in [host detection limit {np.min(lim[i]):.3g}, {p.mass_cap_mj:g}] M_J")
        raise InputError(f"{where}: row {i + 1}, column 'mass_samples': none of the "
                         f"{ms.shape[1]} samples {what}")
    first = np.argmax(ok, axis=1)
    stand_in = np.take_along_axis(ms, first[:, None], axis=1)
    return np.where(ok, ms, stand_in), phi, ok.astype(float)


__all__ = [
    "Detections",
    "FixedPopulation",
    "SAMPLE_ESS_MIN",
    "compress_period_survey",
    "PopulationData",
    "fiducial_params",
    "fixed_population",
    "log_likelihood",
    "log_mass_term",
    "log_phi_term",
    "log_sample_term",
    "mass_function",
    "model_hyperparameters",
    "period_geometry_padded",
    "population_model",
    "prepare_data",
    "prior_distribution",
    "resolve_priors",
    "sample_effective_sizes",
    "survey_arrays",
]
