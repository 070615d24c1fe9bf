r"""Kepler's equation M = E − e sin E, solved for the eccentric anomaly E in JAX.

The solver is vectorised (any broadcastable shapes of M and e), jittable (no data-dependent
loops: a closed-form starter and a fixed number of corrections) and differentiable through the
implicit-function theorem (``jax.custom_jvp``):

.. math::
    \frac{∂E}{∂M} = \frac{1}{1 − e\cos E},\qquad \frac{∂E}{∂e} = \frac{\sin E}{1 − e\cos E}.

Method (Markley 1995, Celest. Mech. Dyn. Astron. 63, 101, eqs. 5–20; the same scheme as Brandt
et al. 2021, AJ 162, 186, and jaxoplanet's ``core/kepler.py``): M is reduced to [0, π] by the
symmetries E(−M) = −E(M) and E(M + 2π) = E(M) + 2π; a cubic-root starter E₁ (accurate to
≲ 10⁻³ rad for every e < 1) is followed by Markley's fifth-order correction

.. math::
    δ_3 = −\frac{f_0}{f_1 − f_0 f_2 / (2 f_1)},\quad
    δ_4 = −\frac{f_0}{f_1 + δ_3 f_2/2 + δ_3^2 f_3/6},\quad
    δ_5 = −\frac{f_0}{f_1 + δ_4 f_2/2 + δ_4^2 f_3/6 − δ_4^3 f_2/24},

f₀ = E − e sin E − M, f₁ = 1 − e cos E, f₂ = e sin E, f₃ = e cos E. We apply it twice: once
already gives ~10⁻¹⁵ for moderate e, the second pass keeps |ΔE| < 10⁻¹² up to e = 0.99
(``tests/astrometry/test_kepler.py`` measures it on a dense grid). sin E and cos E are
evaluated once, at the starter, and carried through each correction δ by rotation (Taylor
series of cos δ and sin δ): :func:`orbit_xy` uses them, so an element costs one sine and one
cosine, not three pairs (the orbit fits evaluate it ~10⁵ times per source).

Why written here: jaxoplanet is not a dependency of gaiacbp, and its solver returns the true
anomaly's sine and cosine, whereas the astrometric model needs the eccentric anomaly itself
(X = cos E − e, Y = √(1 − e²) sin E, :func:`orbit_xy`). The solver is 40 lines; a dependency for
it would not pay.
"""

import jax
import jax.numpy as jnp

from gaiacbp._jax import as_float

_TWO_PI = 2.0 * jnp.pi
_N_CORRECTIONS = 2


def _starter(m, e):
    """Markley (1995) eqs. (5)–(9) starter for M in [0, π]."""
    pi2 = jnp.pi * jnp.pi
    alpha = (3.0 * pi2 + 1.6 * jnp.pi * (jnp.pi - m) / (1.0 + e)) / (pi2 - 6.0)
    d = 3.0 * (1.0 - e) + alpha * e
    q = 2.0 * alpha * d * (1.0 - e) - m * m
    r = 3.0 * alpha * d * (d - 1.0 + e) * m + m * m * m
    w = (jnp.abs(r) + jnp.sqrt(q * q * q + r * r)) ** (2.0 / 3.0)
    return (2.0 * r * w / (w * w + w * q + q * q) + m) / d


def _correction(E, sin_e, cos_e, m, e):
    """Markley's fifth-order correction δ₅ (eqs. 15–20), from E and its sine and cosine."""
    f2 = e * sin_e
    f3 = e * cos_e
    f0 = E - f2 - m
    f1 = 1.0 - f3
    d3 = -f0 / (f1 - 0.5 * f0 * f2 / f1)
    d4 = -f0 / (f1 + 0.5 * d3 * f2 + d3 * d3 * f3 / 6.0)
    return -f0 / (f1 + 0.5 * d4 * f2 + d4 * d4 * f3 / 6.0 - d4 * d4 * d4 * f2 / 24.0)


def _rotate(sin_e, cos_e, d):
    """sin and cos of E + d from those of E, for a correction |d| ≲ 10⁻³: Taylor series of
    cos d and sin d to d⁷ (remainder < 10⁻²⁸ there), so that the solver evaluates one sine and
    one cosine, at the starter, instead of one pair per correction and one for the result."""
    d2 = d * d
    cd = 1.0 - 0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    return sin_e * cd + cos_e * sd, cos_e * cd - sin_e * sd


def _solve(mean_anomaly, ecc):
    """(E, sin E, cos E) for M = ``mean_anomaly``, e = ``ecc`` (module docstring)."""
    m_full, e = jnp.broadcast_arrays(as_float(mean_anomaly), as_float(ecc))
    turns = jnp.floor(m_full / _TWO_PI)
    m = m_full - _TWO_PI * turns  # [0, 2π)
    high = m > jnp.pi
    m = jnp.where(high, _TWO_PI - m, m)  # [0, π]
    E = _starter(m, e)
    sin_e, cos_e = jnp.sin(E), jnp.cos(E)
    for _ in range(_N_CORRECTIONS):
        d = _correction(E, sin_e, cos_e, m, e)
        E = E + d
        sin_e, cos_e = _rotate(sin_e, cos_e, d)
    E = jnp.where(high, _TWO_PI - E, E)
    return E + _TWO_PI * turns, jnp.where(high, -sin_e, sin_e), cos_e


@jax.custom_jvp
def eccentric_anomaly(mean_anomaly, ecc):
    """E solving M = E − e sin E [rad], for mean anomaly ``mean_anomaly`` [rad], 0 ≤ e < 1.

    Broadcasts its arguments; E carries M's winding number (E − M is 2π-periodic in M).
    Differentiable in both arguments (implicit-function JVP). Accuracy |ΔE| < 10⁻¹² for
    e ≤ 0.99 in float64.
    """
    return _solve(mean_anomaly, ecc)[0]


def _tangent_e(e, sin_e, cos_e, tangents):
    """dE = (dM + sin E de) / (1 − e cos E), broadcast to E's shape."""
    dm, de = tangents
    e_b = jnp.broadcast_to(as_float(e), sin_e.shape)
    dm = jnp.broadcast_to(as_float(dm), sin_e.shape)
    de = jnp.broadcast_to(as_float(de), sin_e.shape)
    return (dm + sin_e * de) / (1.0 - e_b * cos_e)


@eccentric_anomaly.defjvp
def _eccentric_anomaly_jvp(primals, tangents):
    m, e = primals
    E = eccentric_anomaly(m, e)
    return E, _tangent_e(e, jnp.sin(E), jnp.cos(E), tangents)


@jax.custom_jvp
def _sin_cos_e(mean_anomaly, ecc):
    """(sin E, cos E) of :func:`eccentric_anomaly`, from the solver's own sine and cosine."""
    _, sin_e, cos_e = _solve(mean_anomaly, ecc)
    return sin_e, cos_e


@_sin_cos_e.defjvp
def _sin_cos_e_jvp(primals, tangents):
    m, e = primals
    sin_e, cos_e = _sin_cos_e(m, e)
    d_anom = _tangent_e(e, sin_e, cos_e, tangents)
    return (sin_e, cos_e), (cos_e * d_anom, -sin_e * d_anom)


def orbit_xy(mean_anomaly, ecc):
    """Elliptical rectangular coordinates (X, Y) of a unit orbit, in the orbital plane.

    X = cos E − e, Y = √(1 − e²) sin E (periastron along +X); the Thiele–Innes constants turn
    them into sky offsets (:mod:`gaiacbp.astrometry.model`).
    """
    e = as_float(ecc)
    sin_e, cos_e = _sin_cos_e(mean_anomaly, e)
    return cos_e - e, jnp.sqrt(1.0 - e * e) * sin_e


__all__ = ["eccentric_anomaly", "orbit_xy"]
