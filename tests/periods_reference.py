"""Plain references of the period-ratio population for the tests (numpy only; no gaiacbp
selection or mass-function code): the piecewise-power-law dN/dlnM, its survival function and
the detected fraction C_j = ∫_0^{τ_j} p(t|γ) S(w_j − 2t/3) dt by Gauss–Legendre on each smooth
piece (error ≪ 1e-12)."""

import math

import numpy as np

L = math.log(10.0)  # ln of the period-ratio span of models/inference/periods.toml


def plain_segments(a, m_max, p):
    """(lo, hi, slope, ln density at lo) of the model's unnormalised dN/dlnM, plain numbers."""
    u_min, u_cap = math.log(p.mass_min_mj), math.log(p.mass_cap_mj)
    u_max = min(max(math.log(m_max), u_min), u_cap)
    u_t = min(max(math.log(p.mass_turn_mj), u_min), u_max)
    c, b = p.mass_turn_slope, p.mass_edge_slope
    return [(u_min, u_t, c, a * (u_t - u_max) + c * (u_min - u_t)),
            (u_t, u_max, a, a * (u_t - u_max)), (u_max, u_cap, -b, 0.0)]


def plain_survival(u, a, m_max, p):
    """S(u) = ∫_u^{u_cap} dN/dlnM / ∫ dN/dlnM, closed form per segment (numpy)."""
    segs = plain_segments(a, m_max, p)

    def part(lo, s, st, x):
        d = np.clip(x, lo, None) - lo
        return np.exp(st) * (np.expm1(s * d) / s if abs(s) > 1e-12 else d)

    u = np.asarray(u, dtype=float)
    below = np.zeros_like(u)
    for lo, hi, s, st in segs:
        below = below + part(lo, s, st, np.minimum(u, hi))
    total = sum(part(lo, s, st, hi) for lo, hi, s, st in segs)
    out = 1.0 - below / total
    return np.where(u <= segs[0][0], 1.0, np.where(u >= segs[-1][1], 0.0, out))


_X64, _W64 = np.polynomial.legendre.leggauss(64)


def reference_fractions(w, tau, params, p):
    """C_j per binary: 64-point Gauss–Legendre on each smooth piece of [0, τ_j] (numpy,
    vectorised over binaries: the pieces are cut at the kinks, padded with empty ones)."""
    g, a, m_max = params["period_ratio_slope"], params["mass_slope"], params["mass_max_mj"]
    z = L if abs(g) < 1e-12 else math.expm1(g * L) / g
    knots = np.array([k for k, *_ in plain_segments(a, m_max, p)] + [math.log(p.mass_cap_mj)])
    w, tau = np.asarray(w, dtype=float), np.maximum(np.asarray(tau, dtype=float), 0.0)
    cuts = np.clip(1.5 * (w[:, None] - knots[None, :]), 0.0, tau[:, None])
    cuts = np.sort(np.concatenate([np.zeros((len(w), 1)), cuts, tau[:, None]], axis=1), axis=1)
    lo, hi = cuts[:, :-1, None], cuts[:, 1:, None]
    t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * _X64
    f = np.exp(g * t) * plain_survival(w[:, None, None] - 2 * t / 3, a, m_max, p)
    return np.sum(0.5 * (hi - lo)[..., 0] * np.sum(_W64 * f, axis=-1), axis=-1) / z
