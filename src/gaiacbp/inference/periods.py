r"""Per-detection likelihood terms of the period-ratio population (measured periods used).

With k = P_p/P_bin a population distribution (:mod:`gaiacbp.population.periods`), detection i
around host h contributes, in u = ln M and t = ln(k/k_crit,h),

.. math::
    T_i = \iint_{u ≥ w_h − 2t/3,\; 0 ≤ t ≤ τ_h} f_i(u)\, g_i(t)\, du\, dt,\qquad
    f_i(u) = p(u|Λ)\,N(M_i^{obs} | e^u, σ_{M,i}(e^u)),\quad
    g_i(t) = p(t|γ)\,N(P_i^{obs} | k_{crit,h} P_{bin,h} e^t, σ_{P,i}),

the detection step of :mod:`gaiacbp.yields.periods` (M ≥ M_lim,h(k_crit)(k/k_crit)^{−2/3}, period
covered) times the two measurement densities. Nothing assumes σ_P small: the integral runs over
the whole window of k that the period measurement allows. On the windows
t ∈ [t_lo, t_hi] (P^obs ± 6σ_P inside [k_crit P_bin, min(R k_crit P_bin, T)]) and
u ∈ [U_0, U_1] (M^obs ± 6σ_M, as for the fixed-k model), the cut u = m(t) = w − 2t/3 crosses the
mass window in the band B_0 = m(t_hi) ≤ u ≤ B_1 = m(t_lo) (clipped to [U_0, U_1]); above the
band every t of the window is detectable, below it none. So, with G(a, b) = ∫_a^b g dt,

.. math::
    T_i = G(t_{lo}, t_{hi}) \int_{B_1}^{U_1} f_i\,du
          + \int_{B_0}^{B_1} f_i(u)\, G\big(\tfrac32 (w − u), t_{hi}\big)\, du .

* the first mass integral is the fixed-k model's window
  (:func:`gaiacbp.inference.likelihood.log_mass_term`: Gauss–Legendre in ln M split at M_turn and
  M_max) with its lower end at B_1;
* G(t_lo, t_hi): Gauss–Legendre in t (:data:`N_T` nodes; g is smooth inside its support);
* the band (only for detections whose band is not empty: those near the detection limit):
  Gauss–Legendre in u split at M_turn, M_max, M^obs and the cut through P^obs
  (5 × :data:`N_B` nodes), and
  G(3(w−u)/2, t_hi) at every node from one Chebyshev interpolant of g on the period window,
  integrated exactly (:data:`N_CHEB` points; :func:`log_band`).

The same code covers the rule-of-thumb period errors (a band ≤ 0.016 wide in ln M) and period
errors of tens of per cent, where the period window is the host's whole range of k.

Detections given as posterior samples (M_s, P_s, Φ_s) drawn under an interim prior uniform in
M, in P and isotropic in the orbit normal: ln (1/S) Σ_s 1[detectable] p(M_s|Λ) p(t_s|γ)/P_s ·
4π p(n_s|σ_Φ), with t_s = ln(P_s/(k_crit P_bin)) (:func:`log_sample_period_term`).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float
from gaiacbp.population.inclination import LOG_4PI, log_population_normal_density
from gaiacbp.population.massfunction import MassFunction, log_pdf
from gaiacbp.population.periods import log_norm

from .measurement import log_gauss, log_mass_integrand, split_at_mass_max

N_T: int = 24  # Gauss–Legendre nodes in t over the period window (2e-11 for a ±6σ Gaussian)
N_B: int = 12  # Gauss–Legendre nodes in u per piece of the band (5 pieces)
# Chebyshev points for G(a, t_hi) in the band: for a Gaussian over ±6σ the antiderivative's
# largest error is 1.3e-7 of G(t_lo, t_hi) with 32 points (3e-5 with 24, 3e-13 with 48); the
# reference test's largest |Δ ln T_i| stays 2-3e-8, and the band costs two thirds of 48 points
N_CHEB: int = 32
PERIOD_WINDOW_SIGMA: float = 6.0  # period window half-width in σ_P
_NODES = {n: tuple(np.polynomial.legendre.leggauss(n)) for n in (N_T, N_B)}


def _chebyshev_antiderivative(n: int):
    """Points x_k (first kind) and the matrix taking f(x_k) to the Chebyshev coefficients of
    P(x) = ∫_1^x of f's interpolant (so that ∫_x^1 = −P(x))."""
    from numpy.polynomial import chebyshev

    x = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    mat = np.stack([chebyshev.chebint(chebyshev.chebfit(x, np.eye(n)[k], n - 1), lbnd=1)
                    for k in range(n)], axis=-1)
    return x, mat


_CHEB_X, _CHEB_INT = _chebyshev_antiderivative(N_CHEB)


class PeriodTerms(NamedTuple):
    """The period part of the detections (rows aligned with
    :class:`gaiacbp.inference.data.Detections`)."""

    t_lo: jax.Array  # period window in t = ln(k/k_crit)
    t_hi: jax.Array
    w: jax.Array  # host's ln M_lim(k_crit) [ln M_J]
    p_obs: jax.Array  # measured period [d]
    p_err: jax.Array  # its error [d]
    p_crit: jax.Array  # host's k_crit P_bin [d]
    # band rows (detections near the limit): detection index (out of range: padding), [B_0, B_1]
    b_index: jax.Array
    b_lo: jax.Array
    b_hi: jax.Array
    # posterior samples (None: Gaussian summaries): t_s and the interim-prior Jacobian −ln P_s
    t_samples: jax.Array | None = None
    log_jac: jax.Array | None = None


def _gl(log_f, a, b, n):
    """ln ∫_a^b exp(log_f(x)) dx by n-point Gauss–Legendre (a ≤ b)."""
    x, w = _NODES[n]
    half = 0.5 * (b - a)
    pts = 0.5 * (a + b)[..., None] + half[..., None] * x
    return (jax.nn.logsumexp(log_f(pts) + jnp.log(jnp.asarray(w)), axis=-1)
            + jnp.log(jnp.maximum(half, 1e-300)))


def _log_g(t, p_obs, p_err, p_crit, gamma, log_span):
    """ln g(t) = ln p(t|γ) + ln N(P^obs | k_crit P_bin e^t, σ_P) (inside the support)."""
    return (gamma * t - log_norm(gamma, log_span)
            + log_gauss(p_obs[..., None], p_crit[..., None] * jnp.exp(t), p_err[..., None]))


def log_period_window(pt: PeriodTerms, gamma, log_span):
    """ln G(t_lo, t_hi) per detection."""
    gamma = as_float(gamma)
    return _gl(lambda t: _log_g(t, pt.p_obs, pt.p_err, pt.p_crit, gamma, log_span),
               pt.t_lo, pt.t_hi, N_T)


def _chebyshev_series(x, coef):
    """Σ_m c_m T_m(x) by Clenshaw's recurrence (x [..., U], c [..., M]): every step is
    elementwise on [..., U], so XLA fuses the loop and never forms the table of T_m(x)."""
    b1 = b2 = jnp.zeros(jnp.broadcast_shapes(x.shape, coef.shape[:-1] + (1,)))
    for m in range(coef.shape[-1] - 1, 0, -1):
        b1, b2 = 2.0 * x * b1 - b2 + coef[..., m, None], b1
    return x * b1 - b2 + coef[..., 0, None]


def _log_tail_parts(log_span, gamma, t_a, t_lo, t_hi, p_obs, p_err, p_crit):
    """ln G(a, t_hi) = ln ∫_a^{t_hi} g dt at a = ``t_a`` [n_b, U] (rows [n_b]) and its two
    derivatives, d/dγ = ∫_a t g dt / G − d ln Z/dγ and d/da = −g(a)/G: g at :data:`N_CHEB`
    Chebyshev points of [t_lo, t_hi] (scaled by its maximum), the antiderivatives of the
    interpolants of g and t g (the fixed matrix :data:`_CHEB_INT`), both series at once by
    Clenshaw."""
    mid, half = 0.5 * (t_hi + t_lo), 0.5 * (t_hi - t_lo)
    t_c = mid[:, None] + half[:, None] * _CHEB_X
    lg = _log_g(t_c, p_obs, p_err, p_crit, gamma, log_span)
    top = jnp.max(lg, axis=-1, keepdims=True)
    v = jnp.exp(lg - top)
    coef = jnp.stack([v, t_c * v]) @ _CHEB_INT.T  # [2, n_b, N_CHEB + 1]: P with P(1) = 0
    x = jnp.clip((t_a - mid[:, None]) / jnp.maximum(half[:, None], 1e-300), -1.0, 1.0)
    s, s_t = -_chebyshev_series(x, coef)  # ∫_x^1 of the interpolants of g and t g
    ok = s > 1e-300
    s_safe = jnp.where(ok, s, 1.0)
    log_half = jnp.log(jnp.maximum(half, 1e-300))[:, None]
    log_tail = jnp.log(jnp.where(ok, s, 1e-300)) + log_half + top
    d_log_z = jax.jvp(lambda g: log_norm(g, log_span), (gamma,), (jnp.ones_like(gamma),))[1]
    d_gamma = jnp.where(ok, s_t / s_safe, t_a) - d_log_z
    g_a = jnp.exp(_log_g(t_a, p_obs, p_err, p_crit, gamma, log_span) - top)
    d_a = jnp.where(ok, -g_a / (s_safe * jnp.exp(log_half)), 0.0)
    return log_tail, d_gamma, d_a


@jax.custom_vjp
def _log_tail(log_span, gamma, t_a, t_lo, t_hi, p_obs, p_err, p_crit):
    """ln G(a, t_hi) (:func:`_log_tail_parts`), differentiable in γ and a by its closed-form
    derivatives: the backward pass is elementwise instead of Clenshaw's recurrence reversed
    (the span and the rows are data: zero cotangents)."""
    return _log_tail_parts(log_span, gamma, t_a, t_lo, t_hi, p_obs, p_err, p_crit)[0]


def _log_tail_fwd(log_span, gamma, t_a, *rows):
    log_tail, d_gamma, d_a = _log_tail_parts(log_span, gamma, t_a, *rows)
    return log_tail, (d_gamma, d_a, log_span, rows)


def _log_tail_bwd(res, ct):
    d_gamma, d_a, log_span, rows = res
    return (jnp.zeros_like(log_span), jnp.sum(ct * d_gamma), ct * d_a,
            *(jnp.zeros_like(r) for r in rows))


_log_tail.defvjp(_log_tail_fwd, _log_tail_bwd)


def log_band(det, pt: PeriodTerms, mf: MassFunction, gamma, log_span):
    """ln ∫_{B_0}^{B_1} f(u) G(3(w − u)/2, t_hi) du for the band rows (``pt.b_index``).

    G(a, t_hi) for every a at once from one Chebyshev interpolant of g on [t_lo, t_hi]
    (:func:`_log_tail`; error ≲ 1.3e-7 of G for a Gaussian over ±6σ); the u-integral by
    Gauss–Legendre on pieces split at M_turn, M_max, M^obs and where the cut crosses P^obs
    (5 × :data:`N_B`)."""
    gamma = as_float(gamma)
    n = det.m_obs.shape[0]
    i = jnp.minimum(pt.b_index, n - 1)
    m_obs, e_abs, e_frac = det.m_obs[i], det.m_err_abs[i], det.m_err_frac[i]
    w, t_lo, t_hi = pt.w[i], pt.t_lo[i], pt.t_hi[i]
    p_obs, p_err, p_crit = pt.p_obs[i], pt.p_err[i], pt.p_crit[i]
    lo, hi = pt.b_lo, pt.b_hi
    # pieces: the kinks of p(u), the peak of f, and u* where the cut crosses the measured
    # period (the middle of G's rise from 0 to G(t_lo, t_hi) across the band)
    u_star = w - 2.0 * jnp.log(p_obs / p_crit) / 3.0
    knots = jnp.stack([jnp.log(jnp.maximum(as_float(mf.turn_mj), 1e-300)) + 0.0 * lo,
                       split_at_mass_max(jnp.log(as_float(mf.m_max)), mf) + 0.0 * lo,
                       jnp.log(m_obs), u_star], axis=-1)
    knots = jnp.sort(jnp.clip(knots, lo[:, None], hi[:, None]), axis=-1)
    ends = jnp.concatenate([lo[:, None], knots, hi[:, None]], axis=-1)  # [n_b, 6]
    a, b = ends[:, :-1, None], ends[:, 1:, None]  # 5 pieces
    x_b, w_b = _NODES[N_B]
    u = (0.5 * (a + b) + 0.5 * (b - a) * x_b).reshape(lo.shape[0], -1)  # [n_b, 5 N_B]
    log_wu = jnp.log(jnp.maximum(0.5 * (b - a) * w_b, 1e-300)).reshape(lo.shape[0], -1)
    # G(a(u), t_hi) at the lower end a(u) of the detectable periods
    t_a = jnp.clip(1.5 * (w[:, None] - u), t_lo[:, None], t_hi[:, None])
    log_g_int = _log_tail(log_span, gamma, t_a, t_lo, t_hi, p_obs, p_err, p_crit)
    vals = log_mass_integrand(u, m_obs, e_abs, e_frac, mf) + log_g_int + log_wu
    return jax.nn.logsumexp(vals, axis=-1)


def log_mass_period_term(det, pt: PeriodTerms, log_main, mf: MassFunction, gamma, log_span):
    """ln T_i per detection: ``log_main`` (ln ∫_{B_1}^{U_1} f du, the fixed-k mass window with
    its lower end at B_1) + ln G(t_lo, t_hi), plus the band where there is one."""
    main = log_main + log_period_window(pt, gamma, log_span)
    if pt.b_index.shape[0] == 0:
        return main
    band = log_band(det, pt, mf, gamma, log_span)
    return jnp.logaddexp(main, jnp.full_like(main, -jnp.inf).at[pt.b_index].set(
        band, mode="drop"))


def log_sample_period_term(det, pt: PeriodTerms, mf: MassFunction, gamma, log_span,
                           sigma_phi_deg, isotropic_fraction):
    """ln (1/S) Σ_s 1[detectable] p(M_s|Λ) p(t_s|γ)/P_s 4π p(n_s|σ_Φ) per detection given as
    posterior samples (interim prior uniform in M and P, isotropic normal); ``sample_weight``
    holds the detectability and support of each sample (data only)."""
    gamma = as_float(gamma)
    lp = (log_pdf(det.mass_samples, mf) + gamma * pt.t_samples - log_norm(gamma, log_span)
          + pt.log_jac + LOG_4PI
          + log_population_normal_density(det.phi_samples, sigma_phi_deg, isotropic_fraction))
    lp = jnp.where(det.sample_weight > 0, lp, -jnp.inf)
    return jax.nn.logsumexp(lp, axis=-1) - jnp.log(det.mass_samples.shape[-1])


__all__ = [
    "N_B",
    "N_CHEB",
    "N_T",
    "PERIOD_WINDOW_SIGMA",
    "PeriodTerms",
    "log_band",
    "log_mass_period_term",
    "log_period_window",
    "log_sample_period_term",
]
