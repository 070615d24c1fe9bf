r"""The planet mass function: a broken power law in dN/dlnM with a soft or hard upper edge.

.. math::
    \frac{dN}{d\ln M} \propto \begin{cases}
        (M_{turn}/M_{max})^{a} (M/M_{turn})^{c} & M_{min} \le M < M_{turn}\quad\text{(turnover)}\\
        (M/M_{max})^{a} & M_{turn} \le M \le M_{max}\\
        (M/M_{max})^{-b} & M_{max} < M \le M_{cap}\quad\text{(upper edge)}
    \end{cases}

normalised on [M_min, M_cap]. ``slope`` a is the power law of Cumming et al. (2008)
(a = −0.31 for giant planets); ``turn_mj``/``turn_slope`` (M_turn, c) describe a low-mass
turnover (M_turn ≤ M_min: none); ``edge_slope`` b is the steepness above M_max. ``b = inf`` is a
hard truncation, as in Sahlmann et al. (2015) (f_p on [0.31, 30] M_J). A finite b keeps the
density continuous in M and in M_max, which a sampler needs: with a hard edge the likelihood is
discontinuous in M_max. Knots are clipped to M_min ≤ M_turn ≤ M_max ≤ M_cap.

Everything is closed form: each segment integrates as ∫_0^Δ e^{s t} dt = Δ exprel(sΔ), stable
at s → 0; the survival function S(M_lim) = 1 − Φ(M_lim)/Φ(M_cap) gives the fraction of planets
above a detection limit, and the quantile function inverts Φ segment by segment.
"""

from typing import NamedTuple

import jax.numpy as jnp

from gaiacbp._jax import as_float, exprel


class MassFunction(NamedTuple):
    """Parameters of the planet mass function (masses in M_J). Fields may be JAX arrays."""

    slope: float  # a: dN/dlnM ∝ M^a on [M_turn, M_max]
    m_min: float  # lower bound [M_J]
    m_max: float  # upper end of the power law [M_J]
    m_cap: float  # absolute upper bound of the density [M_J]
    edge_slope: float = float("inf")  # b: dN/dlnM ∝ M^-b above M_max (inf: hard truncation)
    turn_mj: float = 0.0  # M_turn: below it dN/dlnM ∝ M^c (≤ M_min: no turnover)
    turn_slope: float = 0.0  # c


def at_hyperparameters(mf: MassFunction, params) -> MassFunction:
    """``mf`` with the population hyperparameters ``params`` in place of its slope and M_max.

    Parameters
    ----------
    mf : MassFunction
        The model file's mass function (its M_min, M_cap, edge and turnover are kept).
    params : mapping
        ``mass_slope`` (a, dimensionless) and ``mass_max_mj`` (M_max [M_J]); floats or JAX
        arrays (sampled values).

    Returns
    -------
    MassFunction
    """
    return mf._replace(slope=params["mass_slope"], m_max=params["mass_max_mj"])


def _segments(mf: MassFunction):
    """Knots (ln M), slopes and log-densities at each segment's start."""
    u_min = jnp.log(as_float(mf.m_min))
    u_cap = jnp.log(as_float(mf.m_cap))
    u_max = jnp.clip(jnp.log(as_float(mf.m_max)), u_min, u_cap)
    u_turn = jnp.clip(jnp.log(jnp.maximum(as_float(mf.turn_mj), 1e-300)), u_min, u_max)
    a, c = as_float(mf.slope), as_float(mf.turn_slope)
    b = as_float(mf.edge_slope)
    hard = jnp.isinf(b)
    b_safe = jnp.where(hard, 1.0, b)
    lo = (u_min, u_turn, u_max)
    hi = (u_turn, u_max, u_cap)
    slopes = (c, a, -b_safe)
    ld_turn = a * (u_turn - u_max)
    start = (ld_turn + c * (u_min - u_turn), ld_turn, jnp.zeros_like(u_max))
    alive = (True, True, ~hard)
    return lo, hi, slopes, start, alive


def _cumulative(ln_m, mf: MassFunction):
    """Unnormalised Φ(M) = ∫_{M_min}^{M} dN/dlnM dlnM (dN/dlnM = 1 at M_max)."""
    total = 0.0
    for lo, hi, s, st, alive in zip(*_segments(mf), strict=True):
        d = jnp.clip(ln_m, lo, hi) - lo
        total = total + jnp.where(alive, jnp.exp(st) * d * exprel(s * d), 0.0)
    return total


def log_norm(mf: MassFunction):
    """ln Φ(M_cap): the log normalisation of dN/dlnM.

    Parameters
    ----------
    mf : MassFunction
        The mass function (masses [M_J]).

    Returns
    -------
    float or array
        ln Φ(M_cap) for dN/dlnM = 1 at M_max (dimensionless); an array where fields of ``mf``
        are arrays.
    """
    return jnp.log(_cumulative(jnp.log(as_float(mf.m_cap)), mf))


def survival(m_lim_mj, mf: MassFunction):
    """Fraction of planets with mass above ``m_lim_mj``: ∫_{M_lim}^{M_cap} f_p dM.

    Parameters
    ----------
    m_lim_mj : float or array
        Mass limit M_lim [M_J].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        S(M_lim), in [0, 1] (dimensionless).
    """
    ln_lim = jnp.log(as_float(m_lim_mj))
    total = _cumulative(jnp.log(as_float(mf.m_cap)), mf)
    return (total - _cumulative(ln_lim, mf)) / total


def cdf(m_mj, mf: MassFunction):
    """Fraction of planets below ``m_mj``.

    Parameters
    ----------
    m_mj : float or array
        Planet mass M [M_J].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        1 − S(M), in [0, 1] (dimensionless).
    """
    return 1.0 - survival(m_mj, mf)


def local_slope(ln_m, mf: MassFunction):
    """d ln(dN/dlnM) / d ln M at ``ln_m`` (c, a or −b by segment; 0 where the density is 0).

    Parameters
    ----------
    ln_m : float or array
        ln M [ln M_J].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        Dimensionless slope: c below M_turn, a on [M_turn, M_max], −b above M_max (0 there for
        a hard edge, ``edge_slope = inf``).
    """
    (lo1, lo2, lo3), _, (c, a, mb), _, (_, _, alive3) = _segments(mf)
    return jnp.where(ln_m < lo2, c, jnp.where(ln_m <= lo3, a, jnp.where(alive3, mb, 0.0)))


def log_pdf_lnm(m_mj, mf: MassFunction):
    """ln p(ln M): log density per unit ln M [−inf outside the support].

    Parameters
    ----------
    m_mj : float or array
        Planet mass M [M_J].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        ln p(ln M), p normalised per unit ln M on [M_min, M_cap] (−inf outside).
    """
    return log_pdf_u(jnp.log(as_float(m_mj)), mf)


def log_pdf_u(u, mf: MassFunction):
    """ln p(ln M) at u = ln M [ln M_J] (:func:`log_pdf_lnm` without taking the logarithm).

    Parameters
    ----------
    u : float or array
        u = ln M [ln M_J].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        ln p(ln M), p normalised per unit ln M on [M_min, M_cap] (−inf outside).
    """
    u = as_float(u)
    (lo1, lo2, lo3), (_, _, hi3), (c, a, mb), (st1, st2, st3), (_, _, alive3) = _segments(mf)
    lp = jnp.where(
        u < lo2, st1 + c * (u - lo1),
        jnp.where(u <= lo3, st2 + a * (u - lo2), jnp.where(alive3, st3 + mb * (u - lo3), -jnp.inf)),
    )
    inside = (u >= lo1) & (u <= hi3)
    return jnp.where(inside, lp - log_norm(mf), -jnp.inf)


def log_pdf(m_mj, mf: MassFunction):
    """ln p(M) per unit M_J.

    Parameters
    ----------
    m_mj : float or array
        Planet mass M [M_J].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        ln p(M), p in M_J⁻¹ (−inf outside [M_min, M_cap]).
    """
    return log_pdf_lnm(m_mj, mf) - jnp.log(as_float(m_mj))


def quantile(p, mf: MassFunction):
    """Inverse CDF [M_J] at probability ``p`` (for sampling by inversion).

    Parameters
    ----------
    p : float or array
        Probability, in [0, 1].
    mf : MassFunction
        The mass function.

    Returns
    -------
    float or array
        Planet mass M [M_J] in [M_min, M_cap] with cdf(M) = p.
    """
    p = as_float(p)
    lo, hi, slopes, start, alive = _segments(mf)
    target = p * _cumulative(hi[2], mf)
    result = lo[0]
    done = jnp.zeros_like(target, dtype=bool)
    base = 0.0
    for lo_s, hi_s, s, st, al in zip(lo, hi, slopes, start, alive, strict=True):
        d = hi_s - lo_s
        mass = jnp.where(al, jnp.exp(st) * d * exprel(s * d), 0.0)
        r = jnp.maximum(target - base, 0.0) / jnp.exp(st)
        safe_s = jnp.where(jnp.abs(s) < 1e-10, 1.0, s)
        x = jnp.where(jnp.abs(s) < 1e-10, r, jnp.log1p(jnp.maximum(safe_s * r, -1.0 + 1e-16))
                      / safe_s)
        here = (~done) & (target <= base + mass) & al
        result = jnp.where(here, lo_s + jnp.clip(x, 0.0, d), result)
        done = done | here
        base = base + mass
    result = jnp.where(done, result, hi[2])
    return jnp.exp(jnp.clip(result, lo[0], hi[2]))


__all__ = [
    "MassFunction",
    "at_hyperparameters",
    "cdf",
    "local_slope",
    "log_norm",
    "log_pdf",
    "log_pdf_lnm",
    "log_pdf_u",
    "quantile",
    "survival",
]
