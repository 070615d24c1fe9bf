"""Kepler's equation: accuracy against bisection, symmetries, gradients, geometry of (X, Y)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from gaiacbp.astrometry.kepler import eccentric_anomaly, orbit_xy


def bisection_reference(m, e, n_iter=200):
    """E − e sin E − M is increasing in E and changes sign on [M − 1, M + 1] (|e sin E| ≤ e < 1):
    bisection halves the bracket to machine precision in ~55 steps; 200 leave it there."""
    lo, hi = m - 1.0, m + 1.0
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        neg = mid - e * np.sin(mid) - m < 0.0
        lo, hi = np.where(neg, mid, lo), np.where(neg, hi, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("e", [0.0, 0.05, 0.3, 0.6, 0.9, 0.97, 0.99])
def test_accuracy_against_bisection(e):
    # the solver promises |ΔE| < 1e-12 for e ≤ 0.99; the grid is dense near the hard M ≈ 0
    m = np.concatenate([np.linspace(-13.0, 13.0, 20001), np.geomspace(1e-10, 0.5, 2000)])
    E = np.asarray(eccentric_anomaly(m, e))
    assert np.max(np.abs(E - bisection_reference(m, e))) < 1e-12


@pytest.mark.parametrize("e", [0.0, 0.3, 0.85, 0.99])
def test_orbit_xy_uses_the_sine_and_cosine_of_the_solved_anomaly(e):
    # the solver carries sin E and cos E through its corrections by rotation (one sine and
    # cosine per element): they must equal the functions evaluated at the returned E
    m = np.concatenate([np.linspace(-13.0, 13.0, 20001), np.geomspace(1e-10, 0.5, 2000)])
    E = np.asarray(eccentric_anomaly(m, e))
    x, y = (np.asarray(v) for v in orbit_xy(m, e))
    np.testing.assert_allclose(x, np.cos(E) - e, rtol=0, atol=2e-15)
    np.testing.assert_allclose(y, np.sqrt(1 - e * e) * np.sin(E), rtol=0, atol=2e-15)


def test_symmetries_and_limits():
    m = np.linspace(-6.0, 6.0, 101)
    e = 0.7
    E = eccentric_anomaly(m, e)
    np.testing.assert_allclose(eccentric_anomaly(-m, e), -E, atol=1e-13)
    np.testing.assert_allclose(eccentric_anomaly(m + 2 * np.pi, e), E + 2 * np.pi, atol=1e-12)
    np.testing.assert_allclose(eccentric_anomaly(m, 0.0), m, atol=1e-14)
    # E = M at periastron and apastron for any e
    np.testing.assert_allclose(eccentric_anomaly(np.array([0.0, np.pi]), 0.95), [0.0, np.pi],
                               atol=1e-13)


def test_broadcasting_jit_vmap():
    m = jnp.linspace(0.0, 6.0, 7)[:, None]
    e = jnp.array([0.1, 0.5, 0.9])[None, :]
    direct = eccentric_anomaly(m, e)
    assert direct.shape == (7, 3)
    jitted = jax.jit(eccentric_anomaly)(m, e)
    vmapped = jax.vmap(eccentric_anomaly, in_axes=(0, None))(m[:, 0], e[0])
    np.testing.assert_allclose(jitted, direct, atol=1e-15)
    np.testing.assert_allclose(vmapped, direct, atol=1e-15)


@pytest.mark.parametrize("m, e, order", [(0.3, 0.1, 2), (2.0, 0.5, 2), (-4.0, 0.8, 2),
                                         (0.05, 0.95, 1)])
def test_gradients(m, e, order):
    # forward and reverse mode against central differences (eps = 1e-5, error ~ eps² E‴).
    # Second order is checked where E‴ is moderate; near M = 0 at e = 0.95, 1 − e cos E ≈ 0.1
    # makes the finite differences of the second derivative too coarse (the analytic second
    # derivative is tested below instead)
    check_grads(eccentric_anomaly, (m, e), order=order, modes=["fwd", "rev"], eps=1e-5,
                atol=1e-6, rtol=1e-6)
    check_grads(lambda a, b: jnp.stack(orbit_xy(a, b)), (m, e), order=order,
                modes=["fwd", "rev"], eps=1e-5, atol=1e-6, rtol=1e-6)


def test_second_derivative_is_the_analytic_one():
    # d²E/dM² = −e sin E / (1 − e cos E)³ (differentiate 1/(1 − e cos E) along E(M))
    for m, e in [(0.05, 0.95), (1.0, 0.99), (3.0, 0.3)]:
        E = eccentric_anomaly(m, e)
        d2 = jax.grad(jax.grad(eccentric_anomaly))(m, e)
        np.testing.assert_allclose(d2, -e * np.sin(E) / (1 - e * np.cos(E)) ** 3, rtol=1e-11)


def test_implicit_derivatives_are_the_analytic_ones():
    m, e = 1.3, 0.6
    E = eccentric_anomaly(m, e)
    dm, de = jax.grad(eccentric_anomaly, argnums=(0, 1))(m, e)
    np.testing.assert_allclose(dm, 1.0 / (1.0 - e * np.cos(E)), rtol=1e-13)
    np.testing.assert_allclose(de, np.sin(E) / (1.0 - e * np.cos(E)), rtol=1e-13)


def test_orbit_xy_is_an_ellipse_with_the_focus_at_the_origin():
    m = np.linspace(0.0, 2 * np.pi, 50)
    e = 0.45
    x, y = (np.asarray(v) for v in orbit_xy(m, e))
    # centred ellipse (x + e)² + y²/(1 − e²) = 1; focal distance r = 1 − e cos E
    np.testing.assert_allclose((x + e) ** 2 + y**2 / (1 - e * e), 1.0, atol=1e-13)
    E = np.asarray(eccentric_anomaly(m, e))
    np.testing.assert_allclose(np.hypot(x, y), 1.0 - e * np.cos(E), atol=1e-13)
    # Kepler's second law: equal areas in equal times (dA/dM = √(1 − e²)/2 for a unit orbit)
    mm = np.linspace(0.0, 2 * np.pi, 200001)
    xx, yy = (np.asarray(v) for v in orbit_xy(mm, e))
    darea = 0.5 * (xx * np.gradient(yy, mm) - yy * np.gradient(xx, mm))
    np.testing.assert_allclose(darea[1:-1], 0.5 * np.sqrt(1 - e * e), rtol=1e-6)
