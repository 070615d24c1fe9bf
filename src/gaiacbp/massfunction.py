r"""The planet mass function: a power law in dN/dlnM with a soft or hard upper edge.

.. math::
    \frac{dN}{d\ln M} \propto \begin{cases}
        (M/M_{max})^{a} & M_{min} \le M \le M_{max}\\
        (M/M_{max})^{-b} & M_{max} < M \le M_{cap}
    \end{cases}

normalised on [M_min, M_cap]. The slope ``a`` is Cumming et al. (2008)'s parametrisation
(a = −0.31 for giant planets). ``b`` (``edge_slope``) is the steepness of the fall-off above
M_max: ``b = inf`` is the hard truncation of Sahlmann et al. (2015) (f_p on [0.31, 30] M_J); a
finite b keeps the density continuous in M and in M_max, which the sampler needs (a hard edge
makes the likelihood discontinuous in M_max). When M_max ≥ M_cap the density is a single
power law on [M_min, M_cap].

Everything is closed form: with Φ(M) the unnormalised cumulative mass function, the fraction of
planets above a detection limit is S(M_lim) = (Φ(M_cap) − Φ(M_lim)) / Φ(M_cap). Each segment
integrates as ∫ x^s dln x = x_0^s Δ exprel(s Δ), Δ = ln(x_1/x_0), stable at s → 0.
"""

from typing import NamedTuple

import jax.numpy as jnp

from ._jax import as_float, exprel


class MassFunction(NamedTuple):
    """Parameters of the planet mass function (masses in M_J). Fields may be JAX arrays."""

    slope: float  # a in dN/dlnM ∝ M^a below M_max
    m_min: float  # lower bound [M_J]
    m_max: float  # upper edge [M_J]: end of the power law
    m_cap: float  # absolute upper bound of the density [M_J]
    edge_slope: float = float("inf")  # b: dN/dlnM ∝ M^-b above M_max (inf: hard truncation)


def _seg(s, ln_lo, ln_hi):
    """∫_{ln_lo}^{ln_hi} e^{s (u − 0)} du for ln_hi ≥ ln_lo (0 if ln_hi ≤ ln_lo)."""
    d = jnp.maximum(ln_hi - ln_lo, 0.0)
    return jnp.exp(s * ln_lo) * d * exprel(s * d)


def _edge(mf: MassFunction):
    ln_min = jnp.log(as_float(mf.m_min))
    ln_cap = jnp.log(as_float(mf.m_cap))
    ln_max = jnp.clip(jnp.log(as_float(mf.m_max)), ln_min, ln_cap)
    return ln_min, ln_max, ln_cap


def _cumulative(ln_m, mf: MassFunction):
    """Unnormalised Φ(M) = ∫_{M_min}^{M} dN, in units where dN/dlnM = 1 at M_max."""
    ln_min, ln_max, ln_cap = _edge(mf)
    a = as_float(mf.slope)
    b = as_float(mf.edge_slope)
    u = jnp.clip(ln_m, ln_min, ln_cap)
    lower = _seg(a, ln_min - ln_max, jnp.minimum(u, ln_max) - ln_max)
    hard = jnp.isinf(b)
    b_safe = jnp.where(hard, 1.0, b)
    upper = _seg(-b_safe, 0.0, jnp.maximum(u, ln_max) - ln_max)
    return lower + jnp.where(hard, 0.0, upper)


def log_norm(mf: MassFunction):
    """ln Φ(M_cap): the log normalisation of dN/dlnM."""
    return jnp.log(_cumulative(jnp.log(as_float(mf.m_cap)), mf))


def survival(m_lim_mj, mf: MassFunction):
    """Fraction of planets with mass above ``m_lim_mj``: ∫_{M_lim}^{M_cap} f_p dM."""
    ln_lim = jnp.log(as_float(m_lim_mj))
    total = _cumulative(jnp.log(as_float(mf.m_cap)), mf)
    return (total - _cumulative(ln_lim, mf)) / total


def cdf(m_mj, mf: MassFunction):
    """Fraction of planets below ``m_mj``."""
    return 1.0 - survival(m_mj, mf)


def log_pdf_lnm(m_mj, mf: MassFunction):
    """ln p(ln M): log density per unit ln M [−inf outside the support]."""
    ln_m = jnp.log(as_float(m_mj))
    ln_min, ln_max, ln_cap = _edge(mf)
    a = as_float(mf.slope)
    b = as_float(mf.edge_slope)
    x = ln_m - ln_max
    hard = jnp.isinf(b)
    above = jnp.where(hard, -jnp.inf, -jnp.where(hard, 1.0, b) * x)
    lp = jnp.where(x <= 0.0, a * x, above)
    inside = (ln_m >= ln_min) & (ln_m <= ln_cap)
    return jnp.where(inside, lp - log_norm(mf), -jnp.inf)


def log_pdf(m_mj, mf: MassFunction):
    """ln p(M) per unit M_J."""
    return log_pdf_lnm(m_mj, mf) - jnp.log(as_float(m_mj))


def quantile(p, mf: MassFunction):
    """Inverse CDF [M_J] at probability ``p`` (for sampling by inversion)."""
    p = as_float(p)
    ln_min, ln_max, ln_cap = _edge(mf)
    a = as_float(mf.slope)
    b = as_float(mf.edge_slope)
    total = _cumulative(ln_cap, mf)
    lower_mass = _seg(a, ln_min - ln_max, 0.0)
    target = p * total
    # lower segment: ∫_{ln_min-ln_max}^{x} e^{a u} du = target
    x0 = ln_min - ln_max
    safe_a = jnp.where(jnp.abs(a) < 1e-8, 1.0, a)
    x_low = jnp.where(
        jnp.abs(a) < 1e-8,
        x0 + target,
        jnp.log(jnp.maximum(jnp.exp(a * x0) + safe_a * target, 1e-300)) / safe_a,
    )
    hard = jnp.isinf(b)
    bs = jnp.where(hard, 1.0, b)
    rest = jnp.maximum(target - lower_mass, 0.0)
    x_up = -jnp.log(jnp.maximum(1.0 - bs * rest, 1e-300)) / bs
    x = jnp.where(target <= lower_mass, x_low, jnp.where(hard, 0.0, x_up))
    return jnp.exp(jnp.clip(x + ln_max, ln_min, ln_cap))


__all__ = ["MassFunction", "cdf", "log_norm", "log_pdf", "log_pdf_lnm", "quantile", "survival"]
