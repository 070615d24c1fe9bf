"""Mutual inclinations (gaiacbp.population.inclination): the Fisher population density, its
closed-form
convolution with a Fisher measurement error, the node-ambiguity candidates, the orbit-normal
geometry and the Fisher sampler.

References are plain numpy/scipy. Normalisations use scipy ``quad`` with the density's peak as
a break point (``epsabs`` 1e-12); the measured-Φ density is checked against a brute-force
convolution on the sphere,

    p(Φ_o) = ∫_0^π dΦ p(Φ) p(Φ_o | Φ),   p(Φ_o | Φ) = sin Φ_o ∫_0^{2π} dψ C(κ_o)
             exp[κ_o (cos Φ cos Φ_o + sin Φ sin Φ_o cos ψ)],

the azimuth ψ by the trapezoid rule on a periodic grid (spectrally accurate for an analytic
periodic integrand: 2048 nodes resolve widths down to ~0.003 rad, far below the narrowest
kernel used, κ_o^-1/2 ≈ 0.035 rad) and Φ by composite Gauss–Legendre on the window where the
kernel is non-negligible (±14 σ_o, tail e^-98). Both are converged to ≲1e-10, so the 1e-6
tolerance asked for is met with margin and any wrong factor (sin Φ_o, 2π, a κ ↔ σ slip)
fails by orders of magnitude.
"""

import jax
import numpy as np
import pytest
from scipy import integrate, special

from gaiacbp.population import inclination as inc

log_fisher_phi = jax.jit(inc.log_fisher_phi)
log_measured = jax.jit(inc.log_measured_phi_density)
candidates = jax.jit(inc.mutual_inclination_candidates)
orbit_normal = jax.jit(inc.orbit_normal)
normal_angles = jax.jit(inc.normal_angles)
sample_fisher_about = jax.jit(inc.sample_fisher_about)

SIGMAS_DEG = (1.0, 5.0, 10.0, 30.0, 60.0, 120.0)


def kappa(sigma_deg):
    return 1.0 / np.deg2rad(sigma_deg) ** 2


def log_c(k):
    """ln C(κ) = ln κ − ln 4π − ln sinh κ, in a form that does not overflow."""
    return np.log(k) - np.log(2.0 * np.pi) - k - np.log1p(-np.exp(-2.0 * k))


def pop_density_phi(phi, sigma_deg):
    """Plain Fisher population density in Φ [per rad]: 2π C(κ) e^{κ cos Φ} sin Φ."""
    k = kappa(sigma_deg)
    return 2.0 * np.pi * np.exp(log_c(k) + k * np.cos(phi)) * np.sin(phi)


def brute_measured_density(phi_obs, sigma_deg, sigma_obs_deg, n_psi=2048, n_panel=40, n_gl=20):
    """p(Φ_o) by numerical integration over the true Φ (Gauss–Legendre) and azimuth ψ
    (trapezoid on the periodic grid)."""
    ko = kappa(sigma_obs_deg)
    half = 14.0 * np.deg2rad(sigma_obs_deg)
    lo, hi = max(0.0, phi_obs - half), min(np.pi, phi_obs + half)
    x, w = np.polynomial.legendre.leggauss(n_gl)
    edges = np.linspace(lo, hi, n_panel + 1)
    a, b = edges[:-1, None], edges[1:, None]
    phi = (0.5 * (a + b) + 0.5 * (b - a) * x).ravel()
    wphi = (0.5 * (b - a) * w).ravel()
    psi = np.arange(n_psi) * (2.0 * np.pi / n_psi)
    cosd = (np.cos(phi)[:, None] * np.cos(phi_obs)
            + np.sin(phi)[:, None] * np.sin(phi_obs) * np.cos(psi)[None, :])
    kernel = np.exp(log_c(ko) + ko * cosd)  # vMF measurement density on the sphere
    azimuth = kernel.mean(axis=1) * 2.0 * np.pi  # ∫ dψ
    p_phi_o_given_phi = np.sin(phi_obs) * azimuth
    return float(np.sum(wphi * pop_density_phi(phi, sigma_deg) * p_phi_o_given_phi))


def bessel_measured_density(phi_obs, sigma_deg, sigma_obs_deg):
    """The same with the azimuth in closed form, 2π I0(κ_o sin Φ sin Φ_o) (scipy ``ive``)."""
    ko = kappa(sigma_obs_deg)

    def f(phi):
        z = ko * np.sin(phi) * np.sin(phi_obs)
        log_az = np.log(2.0 * np.pi * special.ive(0, z)) + z
        return (pop_density_phi(phi, sigma_deg) * np.sin(phi_obs)
                * np.exp(log_c(ko) + ko * np.cos(phi) * np.cos(phi_obs) + log_az))

    val, _ = integrate.quad(f, 0.0, np.pi, points=[phi_obs], epsabs=0.0, epsrel=1e-12,
                            limit=400)
    return val


# --- the population density -------------------------------------------------------------

@pytest.mark.parametrize("sigma", SIGMAS_DEG)
def test_fisher_density_normalised(sigma):
    """∫_0^π p(Φ) dΦ = 1 (quad, break at the mode ≈ σ; tolerance 1e-9)."""
    peak = min(np.deg2rad(sigma), np.pi / 2)
    val, err = integrate.quad(lambda p: float(np.exp(log_fisher_phi(p, sigma))), 0.0, np.pi,
                              points=[peak, min(6 * peak, 3.0)], epsabs=1e-13, limit=400)
    assert val == pytest.approx(1.0, abs=1e-9)


def test_fisher_density_matches_plain_formula():
    phi = np.linspace(0.01, 3.1, 50)
    for s in SIGMAS_DEG:
        np.testing.assert_allclose(np.exp(log_fisher_phi(phi, s)), pop_density_phi(phi, s),
                                   rtol=1e-12, atol=1e-300)


def test_fisher_small_sigma_is_rayleigh():
    """For small σ_Φ the Fisher law in Φ is Rayleigh(σ): at σ = 1° the relative difference
    is O(σ²) ≈ 3e-4 near the mode; assert 2e-3 (a σ ↔ σ² or degree slip fails by >10×)."""
    s = np.deg2rad(1.0)
    phi = np.linspace(0.2, 3.0, 15) * s
    rayleigh = phi / s**2 * np.exp(-(phi**2) / (2 * s**2))
    np.testing.assert_allclose(np.exp(log_fisher_phi(phi, 1.0)), rayleigh, rtol=2e-3)


# --- the measured-Φ density ----------------------------------------------------------------

CASES = [(10.0, 2.0), (10.0, 10.0), (3.0, 8.0), (40.0, 15.0), (90.0, 30.0)]


@pytest.mark.parametrize(("sigma", "sigma_obs"), CASES)
def test_measured_density_normalised(sigma, sigma_obs):
    val, _ = integrate.quad(lambda p: float(np.exp(log_measured(p, sigma, sigma_obs))), 0.0,
                            np.pi, points=[np.deg2rad(max(sigma, sigma_obs))], epsabs=1e-13,
                            limit=400)
    assert val == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize(("sigma", "sigma_obs"), CASES)
def test_measured_density_is_the_convolution(sigma, sigma_obs):
    """Closed form = brute-force convolution on the sphere, 1e-6 relative (see module doc);
    the Bessel-azimuth variant (used as the reference in test_likelihood) agrees as well."""
    scale = np.deg2rad(np.hypot(sigma, sigma_obs))
    for phi_o in np.clip(np.array([0.3, 1.0, 2.0, 3.5]) * scale, 1e-3, np.pi - 0.05):
        closed = float(np.exp(log_measured(phi_o, sigma, sigma_obs)))
        brute = brute_measured_density(phi_o, sigma, sigma_obs)
        bessel = bessel_measured_density(phi_o, sigma, sigma_obs)
        assert closed == pytest.approx(brute, rel=1e-6), phi_o
        assert bessel == pytest.approx(brute, rel=1e-6), phi_o


def test_measured_density_tends_to_population():
    """σ_obs → 0: the convolution becomes the population density. The difference is
    O(σ_o²/σ²): at σ_o = 0.01°, σ = 10° ~1e-6; assert it shrinks with σ_o and is < 1e-4."""
    phi = np.deg2rad(np.array([2.0, 8.0, 15.0, 30.0]))
    pop = np.exp(log_fisher_phi(phi, 10.0))
    diffs = []
    for so in (1.0, 0.1, 0.01):
        diffs.append(np.max(np.abs(np.exp(log_measured(phi, 10.0, so)) / pop - 1.0)))
    assert diffs[0] > diffs[1] > diffs[2]
    assert diffs[2] < 1e-4
    assert diffs[0] > 1e-3  # the measurement error matters at σ_o = 1° (the test can fail)


@pytest.mark.parametrize("f_iso", [0.0, 0.1, 0.5, 1.0])
def test_isotropic_fraction_mixes(f_iso):
    """p = (1 − f) p_Fisher⊛ + f sin Φ_o / 2 (an isotropic normal stays isotropic when
    measured); 1e-12 relative."""
    phi = np.linspace(0.02, 3.1, 40)
    conv = np.exp(log_measured(phi, 10.0, 5.0, 0.0))
    want = (1.0 - f_iso) * conv + f_iso * np.sin(phi) / 2.0
    got = np.exp(log_measured(phi, 10.0, 5.0, f_iso))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    val, _ = integrate.quad(lambda p: float(np.exp(log_measured(p, 10.0, 5.0, f_iso))), 0.0,
                            np.pi, points=[0.2], epsabs=1e-13, limit=400)
    assert val == pytest.approx(1.0, abs=1e-9)


# --- geometry ---------------------------------------------------------------------------

def _random_angles(n, seed):
    rng = np.random.default_rng(seed)
    i = np.arccos(rng.uniform(-0.98, 0.98, n))
    node = rng.uniform(0.0, 2.0 * np.pi, n)
    return i, node


def _angle_between(a, b):
    """Angle between unit vectors, atan2 form (accurate near 0 and π)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _plain_normal(i, node):
    return np.stack([np.sin(i) * np.sin(node), -np.sin(i) * np.cos(node), np.cos(i)], -1)


def test_candidates_are_the_angles_between_normals():
    """Candidate 1 is the angle between the two normals, candidate 2 the angle with one node
    flipped by 180°; arccos costs √(2 ε) ≈ 2e-8 rad near 0, so 1e-7 rad."""
    i_b, n_b = _random_angles(500, 1)
    i_p, n_p = _random_angles(500, 2)
    # include near-coplanar pairs (small Φ) where a sign slip would be obvious
    i_p[:100] = i_b[:100] + 0.05
    n_p[:100] = n_b[:100] - 0.03
    c1, c2 = (np.asarray(c) for c in candidates(i_b, n_b, i_p, n_p))
    zb, zp = _plain_normal(i_b, n_b), _plain_normal(i_p, n_p)
    zp_flip = _plain_normal(i_p, n_p + np.pi)
    np.testing.assert_allclose(c1, _angle_between(zb, zp), atol=1e-7)
    np.testing.assert_allclose(c2, _angle_between(zb, zp_flip), atol=1e-7)
    # flipping the binary's node instead gives the same second candidate; both: the first
    np.testing.assert_allclose(c2, _angle_between(_plain_normal(i_b, n_b + np.pi), zp),
                               atol=1e-7)
    np.testing.assert_allclose(
        c1, _angle_between(_plain_normal(i_b, n_b + np.pi), zp_flip), atol=1e-7)
    assert np.max(np.abs(c1 - c2)) > 0.5  # the candidates differ (the test can fail)


def test_orbit_normal_matches_plain_and_is_unit():
    i, node = _random_angles(200, 3)
    n = np.asarray(orbit_normal(i, node))
    np.testing.assert_allclose(n, _plain_normal(i, node), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-14)


def test_normal_angles_inverts_orbit_normal():
    i, node = _random_angles(500, 4)
    i2, node2 = (np.asarray(x) for x in normal_angles(orbit_normal(i, node)))
    np.testing.assert_allclose(i2, i, atol=1e-12)
    np.testing.assert_allclose(node2, node, atol=1e-12)
    assert np.all((node2 >= 0) & (node2 < 2 * np.pi))
    # and the other way round for arbitrary unit vectors
    v = np.random.default_rng(5).normal(size=(500, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(np.asarray(orbit_normal(*normal_angles(v))), v, atol=1e-12)


# --- sampling ------------------------------------------------------------------------------

@pytest.mark.parametrize("k", [0.05, 1.0, 5.0, kappa(10.0), kappa(1.0)])
def test_sample_fisher_mean_cos(k):
    """E[cos θ] = coth κ − 1/κ, Var = 1 − 2 L/κ − L², about axes near the pole, the equator
    and elsewhere (both branches of the basis construction); mean within 4 standard errors,
    perpendicular components of the mean vector within 4 SE of 0, unit norm."""
    n = 20000
    axes = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, -0.5, 0.81], [0.0, 0.1, -0.995]])
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    lang = 1.0 / np.tanh(k) - 1.0 / k
    var = 1.0 - 2.0 * lang / k - lang**2
    keys = jax.random.split(jax.random.key(int(k * 1000) % 2**31), len(axes))
    for key, axis in zip(keys, axes, strict=True):
        s = np.asarray(sample_fisher_about(key, np.tile(axis, (n, 1)), k))
        np.testing.assert_allclose(np.linalg.norm(s, axis=-1), 1.0, atol=1e-12)
        w = s @ axis
        se = np.sqrt(var / n)
        assert abs(w.mean() - lang) < 4 * se, (axis, w.mean(), lang, se)
        perp = s - w[:, None] * axis
        # each perpendicular component has variance (1 − E[w²])/2
        se_perp = np.sqrt((1.0 - (var + lang**2)) / 2.0 / n)
        assert np.all(np.abs(perp.mean(axis=0)) < 4 * se_perp + 1e-15)


@pytest.mark.parametrize(("sigma", "sigma_obs", "f_iso"), [(10.0, 5.0, 0.0), (40.0, 15.0, 0.3)])
def test_normal_density_is_per_steradian(sigma, sigma_obs, f_iso):
    """The measured normal's density per steradian g = p(Φ_o)/(2π sin Φ_o) (1e-12), it
    integrates to 1 over the sphere, and the isotropic part is 1/(4π)."""
    phi = np.linspace(0.02, 3.1, 40)
    g = np.exp(np.asarray(inc.log_measured_normal_density(phi, sigma, sigma_obs, f_iso)))
    p = np.exp(np.asarray(log_measured(phi, sigma, sigma_obs, f_iso)))
    np.testing.assert_allclose(g, p / (2 * np.pi * np.sin(phi)), rtol=1e-12)
    g0 = np.exp(np.asarray(inc.log_measured_normal_density(phi, sigma, sigma_obs, 0.0)))
    np.testing.assert_allclose(g, (1 - f_iso) * g0 + f_iso / (4 * np.pi), rtol=1e-12)
    val, _ = integrate.quad(
        lambda x: 2 * np.pi * np.sin(x)
        * float(np.exp(inc.log_measured_normal_density(x, sigma, sigma_obs, f_iso))),
        0.0, np.pi, points=[np.deg2rad(sigma)], epsabs=1e-13, limit=400)
    assert val == pytest.approx(1.0, abs=1e-9)
