r"""Selection with a period-ratio population: the expected yield integrated over k, exactly.

Binary j has the critical period ratio k_crit,j
(:func:`gaiacbp.population.periods.critical_period_ratio` of its e_bin and μ), the
detection-limit mass w_j = ln M_lim,j(k_crit,j) [ln M_J] at the stability
limit (:func:`gaiacbp.physics.orbits.mass_limit_mj`, exact) and, at fixed S/N threshold,

.. math:: M_{lim,j}(k) = M_{lim,j}(k_{crit,j})\,(k/k_{crit,j})^{-2/3}

(the signature a_1,p ∝ M_p P_p^{2/3} for M_p ≪ M_bin). With t = ln(k/k_crit) the planet is
detected when u = ln M_p ≥ w_j − 2t/3 and its period is covered, t ≤ τ_j = min(L, ln(T/(k_crit,j
P_bin,j))) (τ_j ≤ 0: no planet of binary j is ever detectable). The expected number of detections
is

.. math::
    N_{exp} = η \sum_j C_j,\qquad C_j = \int_0^{τ_j} p(t|γ)\, S(w_j − 2t/3 \,|\, Λ)\, dt,

with p(t|γ) = e^{γt}/Z(γ) (:mod:`gaiacbp.population.periods`) and S the mass function's survival
function (:mod:`gaiacbp.population.massfunction`).

**Closed form per binary.** Substituting v = w − 2t/3 and writing β = −3γ/2, everything reduces
to one function of the mass axis, on [u_min, u_cap] = [ln M_min, ln M_cap]:

.. math:: \hat Q(v) = \int_{u_{min}}^{v} e^{β(v'−v)} S(v')\, dv',\qquad
    Z\,C_j = \tfrac32\big[\hat Q^*(w_j) − e^{γτ_j}\hat Q^*(v_j)\big] + E(τ_j) − E(t_{m,j}),

with v_j = w_j − 2τ_j/3 (the limit at the largest accessible k), Q̂* = 0 below u_min and
Q̂*(v) = e^{β(u_cap−v)} Q̂(u_cap) above u_cap (S = 0 there); the last two terms are the part of
the range where every planet is detectable (v < u_min, S = 1): E(t) = ∫_0^t e^{γt'}dt' =
t exprel(γt), t_m,j = clip(3(w_j − u_min)/2, 0, τ_j). (A binary with v_j ≥ u_cap contributes 0.)

**Q̂ on the mass grid.** Q̂ is evaluated once per Λ at the centres c_g of the ln-mass bins of
:func:`gaiacbp.yields.selection.mass_grid`: the integral of e^{β(v−c_g)} S(v) over each half bin
from the Taylor series of the integrand at c_g (order 8: remainder (30 h/2)^9/9! ≈ 1e-16 for the
edge slope 30), except in the bin holding the free knot M_max, where S'' jumps and the halves are
integrated by Gauss–Legendre split at M_max; then a running sum. Its derivatives follow from
the recursion Q̂' = −βQ̂ + S, S' = −p, S^{(m)} = −s^{m−1} p (s the local slope of dN/dlnM); at
any point v in bin g, Q̂(v) = Σ_{n≤K} Q̂^{(n)}(c_g) (v − c_g)^n/n! — the Taylor series of
:mod:`gaiacbp.yields.selection`, exact to (s h/2)^{K+1}/(K+1)!.

**Compression.** The binaries enter through the points w_j, v_j and the factors e^{γτ_j}, e^{γ
t_cap,j} (t_cap = 3(w − u_cap)/2 for w > u_cap) and E(τ_j), E(t_m,j), which depend on γ. These are
entire functions of t on [0, L]: interpolated at R Chebyshev nodes t̂_r (barycentric Lagrange
weights ℓ_r(t), precomputed per binary), e^{γt} ≈ Σ_r ℓ_r(t) e^{γt̂_r} with an error ≈ 2 (|γ|L/4)^R
/R! (≲ 1e-10 for |γ| ≤ 6, L = ln 10, R = 20). So the survey compresses once into

* the w-points binned with moments (weight 1), the v-points binned with moments for each node r
  (weight ℓ_r(τ_j)), and the per-node sums Σ ℓ_r(t_cap,j) and Σ [ℓ_r(τ_j) − ℓ_r(t_m,j)],

and one evaluation costs O(R × bins), independent of the survey size:

.. math:: Z\,\frac{N_{exp}}{η} = \tfrac32\Big[\textstyle\sum_g T_g[\hat Q; A] + \hat Q(u_{cap})
    \sum_r e^{γ\hat t_r} c_r − \sum_r e^{γ\hat t_r} \sum_g T_g[\hat Q; B_r]\Big]
    + \sum_r E(\hat t_r)\, o_r .

The forecast and the mocks evaluate C_j per binary from the same coefficients (exact
exponentials instead of the interpolation; the two agree to ≲ 1e-9); the likelihood uses the
compressed form. :func:`cumulative_fraction` with t < τ_j gives the fraction detected with
k ≤ k_crit e^t, which the mocks invert to draw each detected planet's k.
"""

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float, exprel
from gaiacbp.config import ModelConfig
from gaiacbp.io import InputError
from gaiacbp.physics.orbits import mass_limit_mj
from gaiacbp.population.massfunction import MassFunction, local_slope, log_pdf_u, survival
from gaiacbp.population.periods import critical_period_ratio, log_norm

from .selection import N_MOMENTS, Survey, compress, mass_grid, pad_rows, padded_size

N_T_NODES: int = 20  # R: Chebyshev nodes in t = ln(k/k_crit) for the γ-dependent factors
N_HALF: int = 8  # Taylor order of e^{β(v−c)} S(v) integrated over half bins
_GL3_X, _GL3_W = np.polynomial.legendre.leggauss(3)
_FACT = np.array([math.factorial(n) for n in range(N_HALF + 1)], dtype=float)
# index matrices of the small Toeplitz products (entry 0 of the vector they index is 0):
# [k, n] → n − k + 1 for n ≥ k (f_n = Σ_k b_{n−k} S_k), [m, n] → n − m for n > m (Q̂^{(n)})
_TOEPLITZ = np.maximum(np.arange(N_HALF + 1)[None, :] - np.arange(N_HALF + 1)[:, None] + 1, 0)
_TOEPLITZ_Q = np.maximum(np.arange(N_MOMENTS + 1)[None, :] - np.arange(N_MOMENTS)[:, None], 0)


class PeriodGeometry(NamedTuple):
    """Per binary: what the selection over k needs (internal units)."""

    k_crit: jax.Array  # critical period ratio
    w: jax.Array  # ln M_lim(k_crit) [ln M_J]
    tau: jax.Array  # accessible range of t = ln(k/k_crit) (≤ 0: inaccessible)


def binary_geometry(m_bin, mu, e_bin, p_bin_day, distance_pc, sigma_m_uas, n_meas, *, rule,
                    log_span, snr_threshold, duration_day) -> PeriodGeometry:
    """k_crit, w = ln M_lim(k_crit P_bin) and τ = min(L, ln(T/(k_crit P_bin))) per binary."""
    k_c = critical_period_ratio(e_bin, mu, rule)
    p_crit = k_c * as_float(p_bin_day)
    m_lim = mass_limit_mj(m_bin, p_crit, distance_pc, sigma_m_uas, n_meas, snr_threshold)
    tau = jnp.minimum(as_float(log_span), jnp.log(as_float(duration_day) / p_crit))
    return PeriodGeometry(k_c, jnp.log(m_lim), tau)


class QhatCoefficients(NamedTuple):
    """Q̂ and its Taylor coefficients at the bin centres for one Λ (see the module docstring):
    anchored at u_min (Q̂, stable for γ ≤ 0) or at u_cap (Q̂⁺, stable for γ > 0)."""

    edges: jax.Array  # [G+1] ln M bin edges (u_min ... u_cap)
    coeffs: jax.Array  # [G, K+1] Q̂^{(n)}(c_g)/n!
    q_end: jax.Array  # Q̂(u_cap) (γ ≤ 0) or Q̂⁺(u_min) (γ > 0)
    upper: jax.Array  # True: the coefficients are those of Q̂⁺


def qhat_coefficients(edges, mf: MassFunction, gamma) -> QhatCoefficients:
    """Taylor coefficients of Q̂ (γ ≤ 0) or Q̂⁺ (γ > 0) at the bin centres, n = 0..K, for the
    mass function ``mf`` and slope γ (β = −3γ/2). Each anchor keeps the weights e^{β(v'−v)} of its
    integral ≤ 1, so that no large terms cancel: Q̂(v) = ∫_{u_min}^v, Q̂⁺(v) = ∫_v^{u_cap}
    e^{β(v'−v)} S(v') dv', with Q̂' = −βQ̂ + S and Q̂⁺' = −βQ̂⁺ − S."""
    edges = as_float(edges)
    gamma = as_float(gamma)
    beta = -1.5 * gamma
    lo, hi = edges[:-1], edges[1:]
    c = 0.5 * (lo + hi)

    # the bin holding the free knot M_max (where S'' jumps): its halves are integrated by
    # 3-point Gauss–Legendre split at M_max, so that every piece is smooth (one-hot masks and
    # sums rather than searchsorted, gathers and scatters: XLA fuses them)
    u_max = jnp.clip(jnp.log(as_float(mf.m_max)), edges[0], edges[-1])
    in_g = (lo <= u_max) & ((u_max < hi) | (jnp.arange(lo.shape[0]) == lo.shape[0] - 1))
    lo_g, hi_g, c_g = (jnp.sum(jnp.where(in_g, x, 0.0)) for x in (lo, hi, c))
    knot = jnp.clip(u_max, lo_g, hi_g)
    a_l, b_l = jnp.minimum(knot, c_g), jnp.maximum(knot, c_g)
    a = jnp.stack([lo_g, a_l, c_g, b_l])
    b = jnp.stack([a_l, c_g, b_l, hi_g])
    h = 0.5 * (b - a)
    v = (0.5 * (a + b)[:, None] + h[:, None] * _GL3_X).reshape(-1)
    # S at the centres and at those 12 nodes in one evaluation; p and the slope at the centres
    s_all = survival(jnp.exp(jnp.concatenate([c, v])), mf)
    s_val, s_kink = s_all[:c.shape[0]], s_all[c.shape[0]:].reshape(4, 3)
    p_val = jnp.exp(log_pdf_u(c, mf))
    slope = local_slope(c, mf)
    # S^{(k)}(c)/k!: S, then −s^{k−1} p / k! (k = 1..N_HALF): [G, N_HALF + 1] (products, few
    # kernels: the sums below are small matrix products)
    s_pow = jnp.cumprod(jnp.concatenate([jnp.ones_like(c)[:, None],
                                         jnp.broadcast_to(slope[:, None], (c.shape[0],
                                                                           N_HALF - 1))],
                                        axis=-1), axis=-1)
    s_ser = jnp.concatenate([s_val[:, None], -p_val[:, None] * s_pow / _FACT[1:]], axis=-1)
    # Taylor coefficients of e^{βδ} S(c + δ): f_n = Σ_k β^{n−k}/(n−k)! S_k, and their
    # integrals over the half bins [c − h/2, c] and [c, c + h/2]
    b_ser = jnp.cumprod(jnp.concatenate([jnp.ones(1), beta / np.arange(1, N_HALF + 1)]))
    f_ser = s_ser @ jnp.concatenate([jnp.zeros(1), b_ser])[_TOEPLITZ]
    half_w = 0.5 * (hi - lo)
    hw_pow = jnp.cumprod(jnp.broadcast_to(half_w[:, None], (c.shape[0], N_HALF + 1)), axis=-1)
    pieces_n = f_ser * hw_pow / np.arange(1, N_HALF + 2)
    right = jnp.sum(pieces_n, axis=-1)
    left = jnp.sum(pieces_n * (-1.0) ** np.arange(N_HALF + 1), axis=-1)
    pieces = h * jnp.sum(jnp.exp(beta * (v.reshape(4, 3) - c_g)) * s_kink * _GL3_W, axis=-1)
    left = jnp.where(in_g, pieces[0] + pieces[1], left)
    right = jnp.where(in_g, pieces[2] + pieces[3], right)
    upper = gamma > 0.0
    # the running sums in the stable direction only (the other one could overflow), both in
    # one cumulative sum
    beta_lo = jnp.where(upper, 0.0, beta)
    beta_up = jnp.where(upper, beta, 0.0)
    sc_lo = jnp.exp(beta_lo * (c - c[0])) * (left + right)
    sc_up = jnp.exp(beta_up * (c - c[-1])) * (left + right)
    cum = jnp.cumsum(jnp.stack([sc_lo, sc_up[::-1]]), axis=-1)
    q_lo = left + jnp.exp(-beta_lo * (c - c[0])) * (cum[0] - sc_lo)
    q_up = right + jnp.exp(-beta_up * (c - c[-1])) * (cum[1][::-1] - sc_up)
    q0 = jnp.where(upper, q_up, q_lo)
    q_end = jnp.where(upper, jnp.exp(-beta * (lo[0] - c[0])) * (q_up[0] + left[0]),
                      jnp.exp(-beta * (hi[-1] - c[-1])) * (q_lo[-1] + right[-1]))
    sign = jnp.where(upper, -1.0, 1.0)
    # Q̂^{(n)} = (−β)^n Q̂ ± Σ_{m<n} (−β)^{n−1−m} S^{(m)} (the recursion Q̂' = −βQ̂ ± S unrolled)
    nb = jnp.cumprod(jnp.concatenate([jnp.ones(1), jnp.full(N_MOMENTS, -beta)]))
    derivs = (q0[:, None] * nb + sign * (s_ser[:, :N_MOMENTS] * _FACT[:N_MOMENTS])
              @ jnp.concatenate([jnp.zeros(1), nb])[_TOEPLITZ_Q])
    return QhatCoefficients(edges, derivs / _FACT[:N_MOMENTS + 1], q_end, upper)


def qhat_at(v, q: QhatCoefficients):
    """Q̂(v) (or Q̂⁺(v)) for v in [u_min, u_cap] from the Taylor coefficients of its bin."""
    edges = q.edges
    n_bins = edges.shape[0] - 1
    g = jnp.clip(jnp.searchsorted(edges, v, side="right") - 1, 0, n_bins - 1)
    delta = v - 0.5 * (edges[g] + edges[g + 1])
    cf = q.coeffs[g]
    out = cf[..., -1]
    for n in range(N_MOMENTS - 1, -1, -1):
        out = out * delta + cf[..., n]
    return out


def _e_int(gamma, t):
    """E(t) = ∫_0^t e^{γt'} dt' = t exprel(γt)."""
    return t * exprel(gamma * t)


def cumulative_fraction(w, t, q: QhatCoefficients, gamma, log_span):
    """∫_0^t p(t'|γ) S(w − 2t'/3) dt' per binary (t ≥ 0; t = τ_j gives C_j): the fraction of
    binary j's planets that are detected and have k ≤ k_crit e^t."""
    gamma = as_float(gamma)
    t = jnp.maximum(as_float(t), 0.0)
    w = as_float(w)
    u_min, u_cap = q.edges[0], q.edges[-1]
    v = w - 2.0 * t / 3.0
    in_w = (w > u_min) & (w <= u_cap)
    in_v = (v > u_min) & (v <= u_cap)
    q_w = qhat_at(jnp.clip(w, u_min, u_cap), q)
    q_v = jnp.exp(gamma * t) * qhat_at(jnp.clip(v, u_min, u_cap), q)
    # Q̂ (γ ≤ 0): ∫_v^w = Q̂*(w) − e^{γt} Q̂*(v), Q̂* = e^{β(u_cap−·)} Q̂(u_cap) above u_cap
    cap = jnp.exp(1.5 * gamma * jnp.clip(w - u_cap, 0.0, 2.0 * as_float(log_span) / 3.0 + 1.0))
    s_lo = (jnp.where(in_w, q_w, jnp.where(w > u_cap, cap * q.q_end, 0.0))
            - jnp.where(in_v, q_v, 0.0))
    # Q̂⁺ (γ > 0): ∫_v^w = e^{γt} Q̂⁺(max(v, u_min)) e^{...} − Q̂⁺(w) (0 above u_cap)
    t_min = jnp.clip(1.5 * (w - u_min), 0.0, t)
    s_up = (jnp.where(in_v, q_v, jnp.where((v <= u_min) & (w > u_min),
                                           jnp.exp(gamma * t_min) * q.q_end, 0.0))
            - jnp.where(in_w, q_w, 0.0))
    t_m = jnp.clip(1.5 * (w - u_min), 0.0, t)
    one = jnp.where(v < u_min, _e_int(gamma, t) - _e_int(gamma, t_m), 0.0)
    total = jnp.where(v < u_cap, 1.5 * jnp.where(q.upper, s_up, s_lo) + one, 0.0)
    return total / jnp.exp(log_norm(gamma, log_span))


def chebyshev_nodes(log_span, n: int = N_T_NODES):
    """Chebyshev points of the first kind on [0, L] and their barycentric weights."""
    r = np.arange(n)
    theta = (2 * r + 1) * np.pi / (2 * n)
    nodes = 0.5 * log_span * (1.0 - np.cos(theta))
    bary = (-1.0) ** r * np.sin(theta)
    return nodes, bary


def _safe_diff(t, node):
    d = t - node
    return jnp.where(d == 0.0, 1e-300, d)  # t on a node (rounding only: first-kind nodes)


def _lagrange_denominator(t, nodes, bary):
    """Σ_s λ_s/(t − t̂_s) of the barycentric formula ℓ_r(t) = (λ_r/(t − t̂_r)) / Σ_s ...
    (a loop over the nodes: no [N, R] array for large surveys)."""
    return sum(bary[s] / _safe_diff(t, nodes[s]) for s in range(nodes.shape[0]))


def _lagrange_r(t, r, nodes, bary, den):
    """ℓ_r(t) given the denominator ``den`` of :func:`_lagrange_denominator`."""
    return bary[r] / _safe_diff(t, nodes[r]) / den


class PeriodSurvey(NamedTuple):
    """A survey compressed for the period-ratio selection (see the module docstring)."""

    a_counts: jax.Array  # [G] w-points per bin
    a_moments: jax.Array  # [G, K]
    b_counts: jax.Array  # [R, G] v-points per bin, weight ℓ_r(τ)
    b_moments: jax.Array  # [R, G, K]
    cap_w: jax.Array  # [R] Σ ℓ_r(t_cap) over binaries with w > u_cap
    min_w: jax.Array  # [R] Σ ℓ_r(t_m) over binaries with v ≤ u_min < w (the Q̂⁺ form)
    one_w: jax.Array  # [R] Σ ℓ_r(τ) − ℓ_r(t_m) over binaries reaching S = 1
    edges: jax.Array  # [G+1]
    t_nodes: jax.Array  # [R]
    log_span: jax.Array  # L = ln R (scalar)


def compress_periods(w, tau, valid, edges, log_span, *, weights=None) -> PeriodSurvey:
    """Compress binaries (w_j, τ_j), ``valid`` marking real rows, into a :class:`PeriodSurvey`
    on the ln-mass ``edges``; ``weights`` counts each binary fractionally. Jittable."""
    edges = as_float(edges)
    w, tau = as_float(w), as_float(tau)
    nodes_np, bary_np = chebyshev_nodes(float(log_span))
    nodes, bary = jnp.asarray(nodes_np), jnp.asarray(bary_np)
    u_min, u_cap = edges[0], edges[-1]
    wt = jnp.where(valid & (tau > 0.0), 1.0, 0.0)
    if weights is not None:
        wt = wt * as_float(weights)
    tau_c = jnp.clip(tau, 0.0, log_span)
    v = w - 2.0 * tau_c / 3.0
    wt = jnp.where(v < u_cap, wt, 0.0)  # the rest contribute nothing
    in_a = (w > u_min) & (w <= u_cap)
    a = compress(jnp.exp(jnp.where(in_a, w, u_min)), in_a, edges, weights=wt)
    in_b = (v > u_min) & (v <= u_cap)
    v_safe = jnp.exp(jnp.where(in_b, v, u_min))
    t_cap = jnp.clip(1.5 * (w - u_cap), 0.0, tau_c)
    t_m = jnp.clip(1.5 * (w - u_min), 0.0, tau_c)
    wt_cap = jnp.where(w > u_cap, wt, 0.0)
    wt_one = jnp.where(v < u_min, wt, 0.0)
    wt_m = jnp.where(t_m > 0.0, wt_one, 0.0)
    wt_min = jnp.where((v <= u_min) & (w > u_min), wt, 0.0)
    den_tau = _lagrange_denominator(tau_c, nodes, bary)
    den_cap = _lagrange_denominator(t_cap, nodes, bary)
    den_m = _lagrange_denominator(t_m, nodes, bary)

    def per_node(r):
        l_tau = _lagrange_r(tau_c, r, nodes, bary, den_tau)
        cs = compress(v_safe, in_b, edges, weights=wt * l_tau)
        cap = jnp.sum(wt_cap * _lagrange_r(t_cap, r, nodes, bary, den_cap))
        l_m = jnp.sum(wt_m * _lagrange_r(t_m, r, nodes, bary, den_m))
        l_min = jnp.sum(wt_min * _lagrange_r(t_m, r, nodes, bary, den_m))
        return cs.counts[0], cs.moments[0], cap, jnp.sum(wt_one * l_tau) - l_m, l_min

    b_counts, b_moments, cap_w, one_w, min_w = jax.lax.map(per_node,
                                                           jnp.arange(nodes.shape[0]))
    return PeriodSurvey(a.counts[0], a.moments[0], b_counts, b_moments, cap_w, min_w, one_w,
                        edges, nodes, as_float(log_span))


def _taylor_sum(counts, moments, coeffs):
    """Σ_g [counts_g Q̂(c_g) + Σ_n moments_{g,n} Q̂^{(n)}(c_g)/n!] (leading axes kept), as
    contractions (matrix products forward and backward: 4× faster than broadcast sums)."""
    return counts @ coeffs[:, 0] + jnp.einsum("...gk,gk->...", moments, coeffs[:, 1:])


def period_detection_sum(ps: PeriodSurvey, mf: MassFunction, gamma):
    """Σ_j C_j (η = 1) for a compressed survey: differentiable in γ and the mass function."""
    gamma = as_float(gamma)
    q = qhat_coefficients(ps.edges, mf, gamma)
    e_nodes = jnp.exp(gamma * ps.t_nodes)
    a_sum = _taylor_sum(ps.a_counts, ps.a_moments, q.coeffs)
    b_sum = e_nodes @ _taylor_sum(ps.b_counts, ps.b_moments, q.coeffs)
    s_lo = a_sum + q.q_end * (ps.cap_w @ e_nodes) - b_sum
    s_up = b_sum + q.q_end * (ps.min_w @ e_nodes) - a_sum
    total = 1.5 * jnp.where(q.upper, s_up, s_lo) + ps.one_w @ _e_int(gamma, ps.t_nodes)
    return total / jnp.exp(log_norm(gamma, ps.log_span))


def period_expected_yield(ps: PeriodSurvey, eta, mf: MassFunction, gamma):
    """N_exp = η Σ_j C_j on a compressed survey."""
    return as_float(eta) * period_detection_sum(ps, mf, gamma)


def detected_fractions(geom: PeriodGeometry, edges, mf: MassFunction, gamma, log_span):
    """C_j per binary (the forecast's r_det and the mocks' rates), from the same Q̂."""
    q = qhat_coefficients(edges, mf, gamma)
    return jnp.where(geom.tau > 0.0,
                     cumulative_fraction(geom.w, jnp.clip(geom.tau, 0.0, log_span), q, gamma,
                                         log_span), 0.0)

# --- host arrays of a model's survey (padded, jitted; the likelihood's and the mocks') -------


@partial(jax.jit, static_argnames=("rule", "log_span"))
def _geometry_jit(survey: Survey, *, rule, log_span, snr_threshold, duration_day):
    return binary_geometry(survey.m_bin, survey.mu, survey.e_bin, survey.p_bin, survey.distance,
                           survey.sigma_m_uas, survey.n_meas, rule=rule, log_span=log_span,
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
        survey[:7], (1.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.0), strict=True)))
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



__all__ = [
    "N_T_NODES",
    "PeriodGeometry",
    "PeriodSurvey",
    "QhatCoefficients",
    "binary_geometry",
    "chebyshev_nodes",
    "compress_period_survey",
    "compress_periods",
    "cumulative_fraction",
    "detected_fractions",
    "period_detection_sum",
    "period_geometry_padded",
    "period_expected_yield",
    "qhat_at",
    "qhat_coefficients",
]
