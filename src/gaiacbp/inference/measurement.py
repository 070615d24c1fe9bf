"""The measurement densities inside the per-detection likelihood terms (jittable, float64).

One implementation for the fixed-k mass windows (:mod:`gaiacbp.inference.likelihood`) and the
period-ratio terms (:mod:`gaiacbp.inference.periods`). The mass error model is
σ_M(M)² = σ_abs² + (f M)² (an absolute part and a fractional one).
"""

import math

import jax
import jax.numpy as jnp

from gaiacbp.population.massfunction import MassFunction, log_pdf_u

LOG_SQRT_2PI: float = 0.5 * math.log(2.0 * math.pi)


def log_gauss(x, mu, sigma):
    """ln N(x | μ, σ)."""
    return -0.5 * ((x - mu) / sigma) ** 2 - jnp.log(sigma) - LOG_SQRT_2PI


def log_mass_integrand(u, m_obs, err_abs, err_frac, mf: MassFunction):
    """ln p(u|Λ) + ln N(M^obs | e^u, σ_M(e^u)) at nodes u = ln M [..., U] (detection rows
    [...]): the integrand of every mass window. Written through σ_M², so that a node costs
    one exponential and one logarithm (no square root)."""
    m = jnp.exp(u)
    var = err_abs[..., None] ** 2 + (err_frac[..., None] * m) ** 2
    return (log_pdf_u(u, mf) - 0.5 * ((m_obs[..., None] - m) ** 2 / var + jnp.log(var))
            - LOG_SQRT_2PI)


def split_at_mass_max(u_max, mf: MassFunction):
    """The split point ln M_max of a mass quadrature, as its gradient should see it. A split
    point inside the window leaves the exact integral unchanged, and with a soft edge the
    integrand is continuous at M_max, so the derivative of the integral is the integral of the
    integrand's derivative: the split point is held constant (no backward pass through the
    nodes' positions). A hard edge (a jump at M_max, whose position then carries the derivative)
    keeps it."""
    edge = mf.edge_slope
    soft = isinstance(edge, int | float) and math.isfinite(edge)
    return jax.lax.stop_gradient(u_max) if soft else u_max


__all__ = ["LOG_SQRT_2PI", "log_gauss", "log_mass_integrand", "split_at_mass_max"]
