r"""Mock Gaia catalogues (inference.md §5): a survey, its detections and the truth.

Given true hyperparameters Λ and a PRNG key:

1. the survey (:func:`draw_survey`): N ~ Poisson(ρ (4π/3) r_max³ f_bin) binaries from the
   binary population, distances uniform in volume out to ``mock.r_max_pc`` (not at shell
   edges), isotropic orientations, σ_m from their G magnitudes;
2. the detected planets (:func:`draw_detected`): planets arrive as a Poisson process of rate η
   per binary (the process the likelihood assumes), with masses from the mass function,
   P_p = k P_bin and orbit normals Fisher-distributed about the binary's (isotropic with
   probability f_iso). By Poisson thinning, binary j has Poisson(λ_j = η S(M_lim,j)) *detected*
   planets, with masses from the mass function above M_lim,j — the step criterion, the same
   levels (:func:`gaiacbp.yields.selection.detection_levels`) as in the forecast and the
   likelihood; with an injection–recovery P_det, λ_j = η Σ_b ΔP_b S(M_lim,b,j) and each planet's
   level is drawn before its mass — and Poisson(η − λ_j) undetected ones, which are only
   counted. The detected ones are drawn as their total n ~ Poisson(Σ_j λ_j) and n hosts drawn
   independently with probabilities λ_j / Σ λ (inverse CDF): the same joint law as
   independent Poisson counts per binary, at O(n log N) instead of N Poisson draws;
3. measurements of each detected planet at its S/N = a_1,p √N_m / σ_m (:func:`measure`):
   mass error σ_M(M) = sqrt(σ_a² + (f M)²) with the astrometric part σ_a = √2 M/(S/N) (constant
   in M, as S/N ∝ M) and f = (2/3) σ_Mbin/M_bin (M_p ∝ M_bin^{2/3} at fixed a_1,p); the table
   gives ``mass_err`` = σ_M at the measured mass and ``mass_frac_err_sys`` = f;
   orbit-normal error 10° × 20/(S/N) as a Fisher scatter of the normal, the binary's
   normal 0.5°, fractional period error 0.002 × 20/(S/N). With ``nodes_resolved = false`` both
   nodes are reported modulo 180°. With ``mock.posterior_samples = S`` > 0 each detection also
   carries S posterior samples of (M_p, Φ) (:func:`_posterior_samples`), the sample format of
   :mod:`gaiacbp.inference.catalogue`.

With a period-ratio population (``planets.period_ratio_law = "powerlaw"``) the rates are
λ_j = η C_j, C_j the detected fraction integrated over k (:mod:`gaiacbp.yields.periods`); each
detected planet's t = ln(k/k_crit) is drawn first, by inverting the host's cumulative detected
fraction in t, then its mass above the host's limit at that k, M_lim(k_crit)(k/k_crit)^{−2/3};
P_p = k P_bin. The survey carries ``e_bin`` (drawn by the binary population), and posterior
samples gain ``period_samples`` (N(P^obs, σ_P) above 0, a key of their own).

The same functions draw the posterior-predictive catalogues of :mod:`gaiacbp.inference.predictive`.
Arrays are padded to fixed sizes so that each stage compiles once per size class.
"""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from astropy.table import QTable
from jax.scipy.special import ndtr, ndtri

from gaiacbp.config import MockConfig, ModelConfig, PlanetConfig, fiducial_params
from gaiacbp.io import check_memory
from gaiacbp.physics.orbits import planet_signature_uas, snr
from gaiacbp.physics.photometry import distance_modulus
from gaiacbp.population.binaries import draw_binaries, draw_distances
from gaiacbp.population.inclination import (
    kappa_from_sigma_deg,
    mutual_inclination_candidates,
    normal_angles,
    orbit_normal,
    sample_fisher_about,
    sample_isotropic,
)
from gaiacbp.population.massfunction import at_hyperparameters, cdf, quantile, survival
from gaiacbp.yields.forecast import survey_sigma_m
from gaiacbp.yields.periods import (
    PeriodGeometry,
    compress_period_survey,
    cumulative_fraction,
    detected_fractions,
    period_expected_yield,
    period_geometry_padded,
    qhat_coefficients,
)
from gaiacbp.yields.selection import (
    SURVEY_PAD,
    Levels,
    Survey,
    compress_levels_padded,
    expected_yield,
    mass_grid,
    pad_levels,
    pad_rows,
    padded_size,
)
from gaiacbp.yields.source_selection import survey_levels

from .catalogue import MOCK_UNITS, survey_table

PAD = 256  # detections are padded to a multiple of this
# peak memory per survey binary of draw_mock (float64, CPU): the slope of the peak resident set
# between 2·10^6 and 9·10^6 binaries (mock.r_max_pc = 600 and 1000) is 334 bytes
BYTES_PER_BINARY = 350


def _pad(n: int, unit: int = PAD) -> int:
    return padded_size(n, unit)


@partial(jax.jit, static_argnames=("binaries", "gaia", "r_max_pc", "n"))
def _survey_arrays(key, *, binaries, gaia, r_max_pc: float, n: int):
    b, g = binaries, gaia
    k_b, k_d, k_i, k_o = jax.random.split(key, 4)
    bins = draw_binaries(k_b, b, n)
    d = draw_distances(k_d, r_max_pc, n)
    gmag = bins["abs_g"] + distance_modulus(d)
    return {
        "m1": bins["m1"], "m2": bins["m2"], "p_bin": bins["p_bin"], "distance": d,
        "gmag": gmag, "sigma_m": survey_sigma_m(gmag, bins["vi"], g),
        "n_meas": jnp.full(n, float(g.n_meas)),
        "inc_bin": jnp.arccos(jax.random.uniform(k_i, (n,), minval=-1.0, maxval=1.0)),
        "node_bin": jax.random.uniform(k_o, (n,), maxval=2.0 * jnp.pi),
        "e_bin": bins["e_bin"],
    }


def draw_survey(model: ModelConfig, key) -> dict[str, np.ndarray]:
    """A mock survey: arrays ``m1``, ``m2`` [M☉], ``p_bin`` [d], ``distance`` [pc], ``gmag``,
    ``sigma_m`` [µas], ``n_meas``, ``inc_bin``, ``node_bin`` [rad], ``e_bin``."""
    b, mk = model.binaries, model.mock
    k_n, k_s = jax.random.split(key)
    n_exp = b.density_pc3 * 4.0 / 3.0 * math.pi * mk.r_max_pc**3 * b.binary_fraction
    check_memory(n_exp * BYTES_PER_BINARY, f"the mock survey would hold ~{n_exp:.3g} binaries",
                 f"mock.r_max_pc = {mk.r_max_pc:g}")
    n = int(jax.random.poisson(k_n, n_exp))
    arrays = _survey_arrays(k_s, binaries=model.binaries, gaia=model.gaia,
                            r_max_pc=model.mock.r_max_pc, n=_pad(n, SURVEY_PAD))
    return {k: np.asarray(v)[:n] for k, v in arrays.items()}


def survey_of(arrays: dict) -> Survey:
    m_bin = arrays["m1"] + arrays["m2"]
    e_bin = jnp.asarray(arrays["e_bin"]) if "e_bin" in arrays else None
    return Survey(jnp.asarray(m_bin), jnp.asarray(arrays["p_bin"]),
                  jnp.asarray(arrays["distance"]), jnp.asarray(arrays["sigma_m"]),
                  jnp.asarray(arrays["n_meas"], dtype=float),
                  mu=jnp.asarray(arrays["m2"] / m_bin), e_bin=e_bin)


@jax.jit
def _period_rates(eta, mf, gamma, log_span, w, tau, valid, edges):
    """The period-ratio population's rates λ_j = η C_j (C_j: the detected fraction over k,
    :func:`gaiacbp.yields.periods.detected_fractions`) and the expected undetected count."""
    c = detected_fractions(PeriodGeometry(None, w, tau), edges, mf, gamma, log_span)
    c = jnp.where(valid, c, 0.0)
    return eta * c, eta * jnp.sum(jnp.where(valid, 1.0 - c, 0.0))


def _draw_t(key, w, tau, mf, gamma, log_span, edges):
    """t = ln(k/k_crit) of detected planets of hosts (w, τ): inverse CDF of the detected
    fraction C(w, t)/C(w, τ) (:func:`gaiacbp.yields.periods.cumulative_fraction`), by 60
    bisections (resolution 2^-60 τ)."""
    q = qhat_coefficients(edges, mf, gamma)

    def frac(t):
        return cumulative_fraction(w, t, q, gamma, log_span)

    target = jax.random.uniform(key, w.shape) * frac(tau)

    def halve(_, lh):
        lo, hi = lh
        mid = 0.5 * (lo + hi)
        up = frac(mid) < target
        return jnp.where(up, mid, lo), jnp.where(up, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 60, halve, (jnp.zeros_like(tau), jnp.maximum(tau, 0.0)))
    return 0.5 * (lo + hi)


@jax.jit
def _detection_rates(eta, mf, level_m_lim, level_weight, valid):
    """Each binary's rate λ_j = η Σ_b ΔP_b S(M_lim,b,j) of detected planets (the step
    criterion: one level, λ_j = η S(M_lim,j) where the period is covered), and the expected
    number of undetected ones."""
    s = jnp.sum(level_weight * survival(level_m_lim, mf), axis=0)
    return eta * s, eta * jnp.sum(jnp.where(valid, 1.0 - s, 0.0))


@partial(jax.jit, static_argnames=("n_pad",))
def _detected_planets(key, n_det, rate, mf, sigma_phi_deg, f_iso, levels, inc_b, node_b, *,
                      n_pad, period=None):
    """Hosts, masses and orbit normals of detected planets; with ``period`` = (w, τ, γ, L,
    edges) of the period-ratio population, each planet's t = ln(k/k_crit) first (from a key of
    its own) and its mass above the host's limit at that k. With several S/N levels
    (``levels`` = (M_lim,b, ΔP_b) [B, n], an injection–recovery P_det) each planet's level b is
    drawn first (∝ ΔP_b S(M_lim,b), a key of its own), then its mass above M_lim,b: the
    mixture Σ_b ΔP_b S(M_lim,b) p(M | M ≥ M_lim,b) ∝ p(M) P_det(M). Returns host, mass,
    normals, t."""
    k_h, k_m, k_f, k_i, k_s = jax.random.split(key, 5)
    # hosts by inverse CDF of the rates; the first n_det rows are real (sorted by host)
    cum = jnp.cumsum(rate)
    real = jnp.arange(n_pad) < n_det
    u = jnp.sort(jnp.where(real, jax.random.uniform(k_h, (n_pad,)), 2.0)) * cum[-1]
    host = jnp.minimum(jnp.searchsorted(cum, u, side="right"), rate.shape[0] - 1)
    level_m_lim, level_weight = levels
    if period is None and level_m_lim.shape[0] == 1:
        t = jnp.zeros(n_pad)
        m_lim_h = level_m_lim[0, host]
    elif period is None:
        t = jnp.zeros(n_pad)
        lm, lw = level_m_lim[:, host], level_weight[:, host]  # [B, n_pad]
        cum_b = jnp.cumsum(lw * survival(lm, mf), axis=0)
        u_b = jax.random.uniform(jax.random.fold_in(key, 11), (n_pad,)) * cum_b[-1]
        b = jnp.minimum(jnp.sum(cum_b <= u_b, axis=0), lm.shape[0] - 1)
        m_lim_h = jnp.take_along_axis(lm, b[None], axis=0)[0]
    else:
        w, tau, gamma, log_span, edges = period
        t = _draw_t(jax.random.fold_in(key, 7), w[host], tau[host], mf, gamma, log_span, edges)
        m_lim_h = jnp.exp(w[host] - 2.0 * t / 3.0)
    c_lo = cdf(m_lim_h, mf)
    u = c_lo + (1.0 - c_lo) * jax.random.uniform(k_m, (n_pad,))
    mass = quantile(u, mf)
    z_b = orbit_normal(inc_b[host], node_b[host])
    n_f = sample_fisher_about(k_f, z_b, kappa_from_sigma_deg(sigma_phi_deg))
    iso = jax.random.uniform(k_i, (n_pad,)) < f_iso
    n_p = jnp.where(iso[:, None], sample_isotropic(k_s, (n_pad,)), n_f)
    return host, mass, n_p, z_b, t


def draw_detected(key, survey: Survey, arrays: dict, params: dict, model: ModelConfig,
                  levels: Levels | None = None) -> dict:
    """Detected planets of ``survey`` under hyperparameters ``params`` (true values).

    Returns ``host`` (survey row), ``mass`` [M_J], ``period`` [d], ``normal`` (orbit normal),
    ``binary_normal``, ``phi`` [rad] and the count of undetected planets ``n_undetected``.
    """
    p = model.planets
    sv = padded_survey(survey, arrays, model, levels)
    mf = at_hyperparameters(model.planets.mass_function(), params)
    k_c, k_p = jax.random.split(key)
    rate, rate_undetected, period = _rates(params, mf, sv, model.planets)
    k_d, k_u = jax.random.split(k_c)
    n_det = jax.random.poisson(k_d, jnp.sum(rate))
    n_undet = jax.random.poisson(k_u, rate_undetected)
    total = int(n_det)
    host, mass, n_p, z_b, t = _detected_planets(
        k_p, n_det, rate, mf, params["sigma_phi_deg"], p.isotropic_fraction,
        (sv["level_m_lim"], sv["level_weight"]), sv["inc_bin"], sv["node_bin"],
        n_pad=_pad(total), period=period)
    host = np.asarray(host)[:total]
    n_p, z_b = np.asarray(n_p)[:total], np.asarray(z_b)[:total]
    phi = np.arccos(np.clip(np.sum(n_p * z_b, axis=-1), -1.0, 1.0))
    out = {"host": host, "mass": np.asarray(mass)[:total], "normal": n_p, "binary_normal": z_b,
           "phi": phi, "n_undetected": int(n_undet)}
    if period is None:
        out["period"] = p.period_ratio * np.asarray(survey.p_bin)[host]
    else:  # k = k_crit e^t
        k_crit = np.asarray(sv["k_crit"])[host]
        out["period_ratio"] = k_crit * np.exp(np.asarray(t)[:total])
        out["k_crit"] = k_crit
        out["period"] = out["period_ratio"] * np.asarray(survey.p_bin)[host]
    return out


def _rates(params: dict, mf, sv: dict, p: PlanetConfig):
    """Detected-planet rates per binary, the expected undetected count, and the period
    arguments of :func:`_detected_planets` (None for a fixed k), for the planet population
    ``p``."""
    if not p.has_period_law:
        return (*_detection_rates(params["eta"], mf, sv["level_m_lim"], sv["level_weight"],
                                  sv["valid"]), None)
    log_span = math.log(p.period_ratio_span)
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    gamma = jnp.asarray(params["period_ratio_slope"], dtype=float)
    rate, undetected = _period_rates(params["eta"], mf, gamma, log_span, sv["w"], sv["tau"],
                                     sv["valid"], edges)
    return rate, undetected, (sv["w"], sv["tau"], gamma, log_span, edges)


@partial(jax.jit, static_argnames=("mock",))
def _measure_core(key, m_bin, distance, sigma_m, n_meas, mass, period, normal, bnormal, *,
                  mock: MockConfig):
    mk = mock
    a1p = planet_signature_uas(m_bin, mass, period, distance)
    s_n = snr(a1p, sigma_m, n_meas)
    k_m, k_p, k_n, k_b = jax.random.split(key, 4)
    err_abs = mk.mass_frac_err_snr / s_n * mass  # astrometric: constant in M (S/N ∝ M)
    f_sys = 2.0 / 3.0 * mk.binary_mass_frac_err  # from the binary's mass: ∝ M
    m_obs = mass + jnp.hypot(err_abs, f_sys * mass) * jax.random.normal(k_m, mass.shape)
    p_err = mk.period_frac_err_at_snr20 * 20.0 / s_n * period
    sig_n = mk.incl_err_deg_at_snr20 * 20.0 / s_n
    n_obs = sample_fisher_about(k_n, normal, kappa_from_sigma_deg(sig_n))
    zb_obs = sample_fisher_about(k_b, bnormal, kappa_from_sigma_deg(mk.binary_incl_err_deg))
    inc_p, node_p = (jnp.rad2deg(x) for x in normal_angles(n_obs))
    inc_b, node_b = (jnp.rad2deg(x) for x in normal_angles(zb_obs))
    if not mk.nodes_resolved:  # astrometry alone: each node known modulo 180°
        node_p, node_b = jnp.mod(node_p, 180.0), jnp.mod(node_b, 180.0)
    shape = mass.shape
    return {
        "mass": m_obs, "mass_err": jnp.hypot(err_abs, f_sys * m_obs),
        "mass_frac_err_sys": jnp.full(shape, f_sys),
        "period": period + p_err * jax.random.normal(k_p, shape), "period_err": p_err,
        "inc_bin": inc_b, "inc_bin_err": jnp.full(shape, mk.binary_incl_err_deg),
        "node_bin": node_b, "inc_planet": inc_p,
        "inc_planet_err": sig_n, "node_planet": node_p, "snr": s_n,
    }


N_GRID = 256  # mass grid of the per-detection posterior sampler (cells of 1/16 σ_M)
POST_BYTES_PER_SAMPLE = 8 * 12  # float64 arrays per drawn sample (M, Φ, P, normals, keys)


@partial(jax.jit, static_argnames=("n_samples", "resolved"))
def _posterior_samples(key, obs: dict, *, n_samples: int, resolved: bool):
    """Draws of (M_p [M_J], Φ [deg]) from each detection's posterior under the interim prior
    of the sample format (uniform in M, isotropic orbit normal): M on a fine grid over
    ±8σ of ∝ N(M^obs | M, σ_M(M)); the planet and binary normals Fisher-distributed about the
    measured ones; with unresolved nodes either candidate Φ with probability ½."""
    k_g, k_j, k_n, k_b, k_c = jax.random.split(key, 5)
    m_obs, m_err, f = obs["mass"], obs["mass_err"], obs["mass_frac_err_sys"]
    n, shape = m_obs.shape[0], (m_obs.shape[0], n_samples)
    sig_a = jnp.sqrt(jnp.maximum(m_err**2 - (f * m_obs) ** 2, 1e-300))
    half = 8.0 * jnp.hypot(sig_a, f * (m_obs + 8.0 * m_err))
    lo = jnp.maximum(m_obs - half, 1e-6)
    width = m_obs + half - lo
    grid = lo[:, None] + width[:, None] * (jnp.arange(N_GRID) + 0.5) / N_GRID
    sig = jnp.hypot(sig_a[:, None], f[:, None] * grid)
    log_w = -0.5 * ((m_obs[:, None] - grid) / sig) ** 2 - jnp.log(sig)
    cum = jnp.cumsum(jnp.exp(log_w - jnp.max(log_w, axis=1, keepdims=True)), axis=1)
    cell = jax.vmap(partial(jnp.searchsorted, side="right"))(
        cum, jax.random.uniform(k_g, shape) * cum[:, -1:])  # inverse CDF over the grid cells
    cell = jnp.minimum(cell, N_GRID - 1)
    mass = lo[:, None] + width[:, None] * (cell + jax.random.uniform(k_j, shape)) / N_GRID

    def about(k, inc, node, err):
        axis = orbit_normal(jnp.deg2rad(inc), jnp.deg2rad(node))
        return sample_fisher_about(k, jnp.broadcast_to(axis[:, None, :], (n, n_samples, 3)),
                                   kappa_from_sigma_deg(err)[:, None])

    n_p = about(k_n, obs["inc_planet"], obs["node_planet"], obs["inc_planet_err"])
    z_b = about(k_b, obs["inc_bin"], obs["node_bin"], obs["inc_bin_err"])
    c1, c2 = mutual_inclination_candidates(*normal_angles(z_b), *normal_angles(n_p))
    phi = c1 if resolved else jnp.where(jax.random.uniform(k_c, shape) < 0.5, c1, c2)
    return mass, jnp.rad2deg(phi)


@partial(jax.jit, static_argnames=("n_samples",))
def _period_samples(key, period, period_err, *, n_samples: int):
    """Posterior draws of the period [d] under an interim prior uniform in P > 0: N(P^obs, σ_P)
    truncated at 0, by inversion."""
    shape = (period.shape[0], n_samples)
    sig = jnp.maximum(period_err, 1e-300)[:, None]
    lo = ndtr(-period[:, None] / sig)
    u = lo + (1.0 - lo) * jax.random.uniform(key, shape)
    return jnp.maximum(period[:, None] + sig * ndtri(jnp.clip(u, 1e-300, 1.0 - 1e-16)), 1e-12)


def measure(key, planets: dict, survey: Survey, model: ModelConfig) -> dict:
    """Noisy measurements of detected planets (see the module docstring); arrays per planet."""
    h = planets["host"]
    nd = len(h)
    n_pad = _pad(nd)
    unit = np.array([0.0, 0.0, 1.0])

    def host_col(x, value=1.0):
        return pad_rows(np.asarray(x)[h], n_pad, value)

    out = _measure_core(
        key, host_col(survey.m_bin), host_col(survey.distance), host_col(survey.sigma_m_uas),
        host_col(survey.n_meas), pad_rows(planets["mass"], n_pad, 1.0),
        pad_rows(planets["period"], n_pad, 1.0),
        np.concatenate([np.asarray(planets["normal"]).reshape(-1, 3),
                        np.tile(unit, (n_pad - nd, 1))]),
        np.concatenate([np.asarray(planets["binary_normal"]).reshape(-1, 3),
                        np.tile(unit, (n_pad - nd, 1))]),
        mock=model.mock)
    order = ("mass", "mass_err", "mass_frac_err_sys", "period", "period_err", "inc_bin",
             "inc_bin_err", "node_bin", "inc_planet", "inc_planet_err", "node_planet", "snr")
    n_post = model.mock.posterior_samples
    if n_post > 0:  # a key of its own: the measurements do not depend on this setting
        check_memory(POST_BYTES_PER_SAMPLE * len(out["mass"]) * n_post, f"{n_post} posterior "
                     f"samples of each detection", f"mock.posterior_samples = {n_post}")
        out["mass_samples"], out["phi_samples"] = _posterior_samples(
            jax.random.fold_in(key, 1), out, n_samples=n_post,
            resolved=model.mock.nodes_resolved)
        # the period: draws of N(P^obs, σ_P) above 0 (interim prior uniform in P), from a key
        # of their own (the mass and Φ samples are those of a catalogue without them)
        out["period_samples"] = _period_samples(jax.random.fold_in(key, 2), out["period"],
                                                out["period_err"], n_samples=n_post)
        order += ("mass_samples", "phi_samples", "period_samples")
    out = {k: np.asarray(out[k])[:nd] for k in order}
    out["nodes_resolved"] = np.full(nd, model.mock.nodes_resolved)
    return out


def padded_survey(survey: Survey, arrays: dict, model: ModelConfig,
                  levels: Levels | None = None) -> dict:
    """The survey's per-binary arrays padded to a multiple of SURVEY_PAD rows (padding rows are
    inaccessible), for :func:`draw_detected` and :func:`replicate`.

    Parameters
    ----------
    survey : Survey
        The survey in internal units (masses [M☉], periods [d], distances [pc], σ_m [µas]).
    arrays : dict
        The binaries' orientations ``inc_bin``, ``node_bin`` [rad], one per binary (as from
        :func:`draw_survey`).
    model : gaiacbp.config.ModelConfig
        The model: its detection model and planet population.
    levels : Levels, optional
        The survey's M_lim,b [M_J] and ΔP_b (:func:`survey_levels`), if already computed;
        ignored with a period-ratio population.

    Returns
    -------
    dict of str to jax.Array
        Padded to a multiple of :data:`~gaiacbp.yields.selection.SURVEY_PAD` binaries:
        ``level_m_lim`` [M_J] and ``level_weight`` (dimensionless), each [B, N] (with a
        period-ratio population: M_lim(k_crit) and 1[τ > 0], B = 1); ``valid`` (False for
        padding rows); ``inc_bin``, ``node_bin`` [rad]; ``m_bin`` [M☉], ``distance`` [pc],
        ``sigma_m`` [µas], ``n_meas``, ``p_bin`` [d]; with a period-ratio population also
        ``k_crit`` (dimensionless), ``w`` = ln M_lim(k_crit) [ln M_J] and ``tau``, the
        accessible range of t = ln(k/k_crit) (dimensionless; ≤ 0: inaccessible).
    """
    geom = None
    if model.planets.has_period_law:  # k_crit, w = ln M_lim(k_crit), τ per binary
        geom = period_geometry_padded(survey, model)
        levels = Levels(np.exp(geom.w)[None], (geom.tau > 0)[None].astype(float))
    elif levels is None:
        levels = survey_levels(survey, model)
    n = levels.m_lim.shape[1]
    n_sv = _pad(n, SURVEY_PAD)
    padded = pad_levels(levels, n_sv)
    sv = {"level_m_lim": padded.m_lim, "level_weight": padded.weight}
    cols = {"valid": (np.ones(n, bool), False),
            "inc_bin": (arrays["inc_bin"], 0.0), "node_bin": (arrays["node_bin"], 0.0),
            "m_bin": (survey.m_bin, 1.0), "distance": (survey.distance, 1.0),
            "sigma_m": (survey.sigma_m_uas, 1.0), "n_meas": (survey.n_meas, 1.0),
            "p_bin": (survey.p_bin, 1.0)}
    if geom is not None:
        cols |= {"k_crit": (geom.k_crit, 4.5), "w": (geom.w, 0.0), "tau": (geom.tau, -1.0)}
    return sv | {k: jnp.asarray(pad_rows(v, n_sv, fill)) for k, (v, fill) in cols.items()}


def replicate(key, params: dict, n_det, sv: dict, *, planets: PlanetConfig, mock: MockConfig,
              n_pad: int):
    """``n_det`` detected planets and their measurements on a padded survey
    (:func:`padded_survey`), jittable and vmappable: drawn by the same functions as
    :func:`draw_detected` and :func:`measure`, in ``n_pad`` ≥ ``n_det`` rows with a mask of the
    real ones. (The caller draws n_det ~ Poisson(N_exp).) ``planets`` and ``mock`` are the
    model's sections (``model.planets``, ``model.mock``). Returns (columns, mask).

    Parameters
    ----------
    key : jax.Array
        A JAX PRNG key.
    params : dict
        The true hyperparameters by name, scalars: ``eta`` (planets per binary),
        ``mass_slope`` (a, dimensionless), ``mass_max_mj`` (M_max [M_J]), ``sigma_phi_deg``
        (σ_Φ [deg]) and, with a period-ratio population, ``period_ratio_slope`` (γ,
        dimensionless).
    n_det : int or jax.Array
        Number of detected planets to draw (≤ ``n_pad``).
    sv : dict
        The padded survey (:func:`padded_survey`).
    planets : gaiacbp.config.PlanetConfig
        ``model.planets``.
    mock : gaiacbp.config.MockConfig
        ``model.mock``, the measurement rules.
    n_pad : int
        Number of rows drawn.

    Returns
    -------
    columns : dict of str to jax.Array
        Each of ``n_pad`` rows: ``mass``, ``mass_err`` [M_J], ``mass_frac_err_sys``
        (dimensionless), ``period``, ``period_err`` [d], ``inc_bin``, ``inc_bin_err``,
        ``node_bin``, ``inc_planet``, ``inc_planet_err``, ``node_planet`` [deg], ``snr``,
        ``nodes_resolved`` and, with a period-ratio population, ``ratio``, the measured
        P/(k_crit P_bin) (dimensionless).
    mask : jax.Array of bool, shape (n_pad,)
        True for the ``n_det`` real rows.
    """
    p = planets
    k_p, k_m = jax.random.split(key)
    mf = at_hyperparameters(p.mass_function(), params)
    rate, _, period = _rates(params, mf, sv, p)
    host, mass, n_p, z_b, t = _detected_planets(
        k_p, n_det, rate, mf, params["sigma_phi_deg"], p.isotropic_fraction,
        (sv["level_m_lim"], sv["level_weight"]), sv["inc_bin"], sv["node_bin"], n_pad=n_pad,
        period=period)
    k_true = p.period_ratio if period is None else sv["k_crit"][host] * jnp.exp(t)
    obs = _measure_core(k_m, sv["m_bin"][host], sv["distance"][host], sv["sigma_m"][host],
                        sv["n_meas"][host], mass, k_true * sv["p_bin"][host], n_p, z_b,
                        mock=mock)
    obs["nodes_resolved"] = jnp.full(n_pad, mock.nodes_resolved)
    if period is not None:  # measured k/k_crit (the posterior-predictive histogram)
        obs["ratio"] = obs["period"] / (sv["k_crit"][host] * sv["p_bin"][host])
    return obs, jnp.arange(n_pad) < n_det


def truth_model(model: ModelConfig) -> dict:
    """What ``truth.json`` says of the model that drew a mock: the fixed population settings,
    the model file and every setting."""
    p = model.planets
    return {
        "fixed": {"mass_min_mj": p.mass_min_mj, "mass_cap_mj": p.mass_cap_mj,
                  "mass_edge_slope": p.mass_edge_slope, "mass_turn_mj": p.mass_turn_mj,
                  "mass_turn_slope": p.mass_turn_slope, "period_ratio": p.period_ratio,
                  "isotropic_fraction": p.isotropic_fraction}
                 | ({"period_ratio_law": p.period_ratio_law,
                     "period_ratio_span": p.period_ratio_span, "stability": p.stability}
                    if p.has_period_law else {}),
        "model": model.source,
        "model_title": model.title,
        "settings": model.as_dict(),  # every setting of the model that drew the mock
    }


def draw_mock(model: ModelConfig, key, truth: dict | None = None) -> dict:
    """Draw a mock catalogue; returns ``survey`` and ``detections`` QTables and ``truth``.

    Parameters
    ----------
    model : gaiacbp.config.ModelConfig
        The model: binary population, planet population, detection model and the
        measurement rules of ``[mock]`` (``mock.r_max_pc`` [pc], ...).
    key : jax.Array
        A JAX PRNG key.
    truth : dict, optional
        The true hyperparameters by name: ``eta`` (planets per binary), ``mass_slope`` (a,
        dimensionless), ``mass_max_mj`` (M_max [M_J]), ``sigma_phi_deg`` (σ_Φ [deg]) and,
        with a period-ratio population, ``period_ratio_slope`` (γ, dimensionless); default:
        the model's forward-model values (:func:`gaiacbp.config.fiducial_params`).

    Returns
    -------
    dict
        ``survey``: an astropy ``QTable`` with units (:func:`survey_table`: ``id``,
        ``distance`` [pc], ``m1``, ``m2`` [M☉], ``p_bin`` [d], ``gmag`` [mag], ``sigma_m``
        [µas], ``n_meas``, ``inc_bin``, ``node_bin`` [deg], ``e_bin``); ``detections``: a
        ``QTable`` with ``id``, ``host_id``, ``mass``, ``mass_err`` [M_J],
        ``mass_frac_err_sys``, ``period``, ``period_err`` [d], the orbit angles and their
        errors [deg], ``snr``, ``nodes_resolved`` and, with ``mock.posterior_samples`` > 0,
        ``mass_samples`` [M_J], ``phi_samples`` [deg], ``period_samples`` [d]; ``truth``: a
        dict with the ``hyperparameters``, the model (:func:`truth_model`), ``n_binaries``,
        ``n_planets``, ``n_detected``, ``n_expected`` (N_exp at the truth) and the detected
        planets' true values (``mass_mj`` [M_J], ``period_day`` [d], ``phi_deg`` [deg],
        ``snr``).

    Raises
    ------
    gaiacbp.io.InputError
        If the mock survey would not fit in memory (:func:`gaiacbp.io.check_memory`; the
        message names ``mock.r_max_pc``).
    """
    truth = dict(fiducial_params(model) if truth is None else truth)
    p = model.planets
    k_s, k_p, k_m = jax.random.split(key, 3)
    arrays = draw_survey(model, k_s)
    survey = survey_of(arrays)
    levels = None if p.has_period_law else survey_levels(survey, model)
    planets = draw_detected(k_p, survey, arrays, truth, model, levels)
    obs = measure(k_m, planets, survey, model)
    n_bin, nd = len(arrays["m1"]), len(planets["host"])
    st = survey_table(arrays)
    ids = np.asarray(st["id"])
    dt = QTable()
    dt["id"] = np.array([f"P{i:05d}" for i in range(nd)])
    dt["host_id"] = ids[planets["host"]]
    for k, v in obs.items():
        dt[k] = v * MOCK_UNITS[k] if k in MOCK_UNITS else v

    mf = at_hyperparameters(model.planets.mass_function(), truth)
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    if p.has_period_law:  # the likelihood's compressed N_exp
        ps = compress_period_survey(period_geometry_padded(survey, model), model)
        n_expected = float(period_expected_yield(ps, truth["eta"], mf,
                                                 truth["period_ratio_slope"]))
    else:
        n_expected = float(expected_yield(compress_levels_padded(levels, edges), truth["eta"],
                                          mf)[0])
    truth_out = {
        "hyperparameters": {k: float(v) for k, v in truth.items()},
        **truth_model(model),
        "n_binaries": n_bin,
        "n_planets": nd + planets["n_undetected"],
        "n_detected": nd,
        "n_expected": n_expected,
        "detections": [
            {"id": str(dt["id"][i]), "host_id": str(ids[planets["host"][i]]),
             "mass_mj": float(planets["mass"][i]), "period_day": float(planets["period"][i]),
             "phi_deg": float(np.rad2deg(planets["phi"][i])), "snr": float(obs["snr"][i])}
            | ({"period_ratio": float(planets["period_ratio"][i]),
                "k_crit": float(planets["k_crit"][i])} if p.has_period_law else {})
            for i in range(nd)
        ],
    }
    return {"survey": st, "detections": dt, "truth": truth_out}


__all__ = ["draw_detected", "draw_mock", "draw_survey", "measure", "padded_survey",
           "replicate", "survey_of", "truth_model"]
