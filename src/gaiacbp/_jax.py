"""Small JAX helpers shared by the numerical modules (private)."""

import jax.numpy as jnp


def as_float(x):
    """Return ``x`` as a JAX array of the default floating type (float64 when x64 is on)."""
    return jnp.asarray(x, dtype=jnp.result_type(float))


def exprel(x):
    """(exp(x) - 1) / x with the removable singularity at 0 filled in (gradient-safe)."""
    x = as_float(x)
    small = jnp.abs(x) < 1e-8
    safe = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0 + 0.5 * x, jnp.expm1(safe) / safe)
