r"""Mutual inclinations Φ between a binary's and its planet's orbits.

Population: the planet's orbit normal n follows a Fisher (von Mises–Fisher) distribution about
the binary's normal z with concentration κ = 1/σ_Φ² (σ_Φ in radians; ≈ Rayleigh in Φ for small
σ_Φ), plus optionally an isotropic fraction f_iso:

.. math:: p(n) = (1 − f_{iso})\, C(κ) e^{κ n·z} + f_{iso}/(4π),\qquad C(κ) = \frac{κ}{4π \sinh κ}.

Measurement: the measured normal n_o scatters about n with a Fisher error of concentration
κ_o = 1/σ_o². The convolution of two Fisher densities is closed form (Mardia & Jupp 2000,
§9.3.2), so the density of the measured mutual inclination Φ_o, with the planet's true
orientation integrated out, is exact — no quadrature:

.. math:: p(Φ_o | σ_Φ) = 2π \sin Φ_o \left[(1 − f_{iso}) \frac{C(κ) C(κ_o)}{C(R)}
          + \frac{f_{iso}}{4π}\right],\quad R = \sqrt{κ^2 + κ_o^2 + 2 κ κ_o \cos Φ_o}.

Astrometry alone leaves each orbit's node ambiguous by 180°, so a measurement gives two
candidate normals, at cos Φ_± = cos i_b cos i_p ± sin i_b sin i_p cos(Ω_b − Ω_p) from the
binary's. The likelihood of the pair is the mean of the two candidates' densities *per
steradian* (:func:`log_measured_normal_density`; the mapping between the candidates is a
reflection, which preserves solid angle) — not of their densities in Φ, which would weight each
candidate by its sin Φ.
"""

import math

import jax
import jax.numpy as jnp

from gaiacbp._jax import as_float

LOG_4PI = math.log(4.0 * math.pi)


def log_sinh_over_x(x):
    """ln(sinh x / x) for x > 0, stable for small and large x."""
    x = as_float(x)
    small = x < 1e-3
    xs = jnp.where(small, 1.0, x)
    big = xs + jnp.log1p(-jnp.exp(-2.0 * xs)) - jnp.log(2.0) - jnp.log(xs)
    return jnp.where(small, x * x / 6.0, big)


def log_fisher_norm(kappa):
    """ln C(κ) = ln κ − ln 4π − ln sinh κ (density on the unit sphere)."""
    return -LOG_4PI - log_sinh_over_x(kappa)


def kappa_from_sigma_deg(sigma_deg):
    """κ = 1/σ² with σ in radians.

    Parameters
    ----------
    sigma_deg : float or array
        Angular width σ [deg].

    Returns
    -------
    float or array
        Fisher concentration κ (dimensionless, σ converted to radians).
    """
    return 1.0 / jnp.deg2rad(as_float(sigma_deg)) ** 2


def log_fisher_phi(phi, sigma_deg):
    """ln p(Φ) of the Fisher population in Φ ∈ [0, π] [per radian].

    Parameters
    ----------
    phi : float or array
        Mutual inclination Φ [rad], in [0, π].
    sigma_deg : float or array
        Population width σ_Φ [deg].

    Returns
    -------
    float or array
        ln p(Φ), p per radian of Φ.
    """
    k = kappa_from_sigma_deg(sigma_deg)
    phi = as_float(phi)
    return jnp.log(2.0 * jnp.pi) + log_fisher_norm(k) + k * jnp.cos(phi) + jnp.log(jnp.sin(phi))


def log_population_normal_density(phi, sigma_phi_deg, isotropic_fraction=0.0):
    """ln p(n | σ_Φ, f_iso): the population's density per steradian of a planet normal n at
    angle Φ from the binary's normal, (1 − f_iso) C(κ) e^{κ cos Φ} + f_iso/(4π).

    Parameters
    ----------
    phi : float or array
        Angle Φ between the planet normal and the binary's normal [rad].
    sigma_phi_deg : float or array
        Population width σ_Φ [deg].
    isotropic_fraction : float or array, optional
        f_iso, in [0, 1] (default 0).

    Returns
    -------
    float or array
        ln p(n), p per steradian [sr⁻¹].
    """
    k = kappa_from_sigma_deg(sigma_phi_deg)
    f = as_float(isotropic_fraction)
    fisher = log_fisher_norm(k) + k * jnp.cos(as_float(phi))
    return jnp.logaddexp(jnp.log1p(-f) + fisher, jnp.log(f) - LOG_4PI)


def log_measured_normal_density(phi_obs, sigma_phi_deg, sigma_obs_deg, isotropic_fraction=0.0):
    """ln p(n_o | σ_Φ, f_iso): density per steradian of the measured planet normal n_o, at angle
    Φ_o from the binary's normal, for a Fisher measurement error σ_obs.

    Parameters
    ----------
    phi_obs : float or array
        Angle Φ_o between the measured planet normal and the binary's normal [rad].
    sigma_phi_deg : float or array
        Population width σ_Φ [deg].
    sigma_obs_deg : float or array
        Fisher measurement error σ_obs of the normal [deg].
    isotropic_fraction : float or array, optional
        f_iso, in [0, 1] (default 0).

    Returns
    -------
    float or array
        ln p(n_o), p per steradian [sr⁻¹].
    """
    k = kappa_from_sigma_deg(sigma_phi_deg)
    ko = kappa_from_sigma_deg(sigma_obs_deg)
    phi_obs = as_float(phi_obs)
    r = jnp.sqrt(k * k + ko * ko + 2.0 * k * ko * jnp.cos(phi_obs))
    log_conv = log_fisher_norm(k) + log_fisher_norm(ko) - log_fisher_norm(r)
    f = as_float(isotropic_fraction)
    return jnp.logaddexp(jnp.log1p(-f) + log_conv, jnp.log(f) - LOG_4PI)


def log_measured_phi_density(phi_obs, sigma_phi_deg, sigma_obs_deg, isotropic_fraction=0.0):
    """ln p(Φ_o | σ_Φ, f_iso) for a measurement of Fisher error σ_obs [per radian of Φ_o].

    Parameters
    ----------
    phi_obs : float or array
        Measured mutual inclination Φ_o [rad], in [0, π].
    sigma_phi_deg : float or array
        Population width σ_Φ [deg].
    sigma_obs_deg : float or array
        Fisher measurement error σ_obs of the normal [deg].
    isotropic_fraction : float or array, optional
        f_iso, in [0, 1] (default 0).

    Returns
    -------
    float or array
        ln p(Φ_o), p per radian of Φ_o.
    """
    phi_obs = as_float(phi_obs)
    return (jnp.log(2.0 * jnp.pi) + jnp.log(jnp.sin(phi_obs))
            + log_measured_normal_density(phi_obs, sigma_phi_deg, sigma_obs_deg,
                                          isotropic_fraction))


def mutual_inclination_candidates(i_b, node_b, i_p, node_p):
    """The two mutual inclinations [rad] allowed by the 180° node ambiguity (angles in rad):
    (Φ with the measured nodes, Φ with one node flipped).

    Parameters
    ----------
    i_b, node_b : float or array
        Inclination and node of the binary's orbit [rad].
    i_p, node_p : float or array
        Inclination and node of the planet's orbit [rad].

    Returns
    -------
    tuple of float or array
        (Φ_+, Φ_−) [rad], each in [0, π].
    """
    c = jnp.cos(i_b) * jnp.cos(i_p)
    s = jnp.sin(i_b) * jnp.sin(i_p) * jnp.cos(node_b - node_p)
    return jnp.arccos(jnp.clip(c + s, -1.0, 1.0)), jnp.arccos(jnp.clip(c - s, -1.0, 1.0))


def orbit_normal(inc, node):
    """Unit normal of an orbit of inclination ``inc`` and node ``node`` [rad] (sky frame).

    Parameters
    ----------
    inc : float or array
        Inclination [rad].
    node : float or array
        Node Ω [rad].

    Returns
    -------
    jax.Array
        Unit normals (sin i sin Ω, −sin i cos Ω, cos i), shape (..., 3).
    """
    return jnp.stack([jnp.sin(inc) * jnp.sin(node), -jnp.sin(inc) * jnp.cos(node),
                      jnp.cos(inc)], axis=-1)


def normal_angles(n):
    """(inclination, node) [rad] of unit normals ``n`` [..., 3]; node in [0, 2π).

    Parameters
    ----------
    n : array
        Unit normals in the frame of :func:`orbit_normal`, shape (..., 3).

    Returns
    -------
    tuple of jax.Array
        Inclination [rad] in [0, π] and node [rad] in [0, 2π), each of shape (...).
    """
    inc = jnp.arccos(jnp.clip(n[..., 2], -1.0, 1.0))
    node = jnp.mod(jnp.arctan2(n[..., 0], -n[..., 1]), 2.0 * jnp.pi)
    return inc, node


def sample_fisher_about(key, axis, kappa):
    """Unit vectors drawn from a Fisher distribution about unit vectors ``axis`` [..., 3].

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    axis : array
        Unit mean directions, shape (..., 3).
    kappa : float or array
        Concentration κ (dimensionless; :func:`kappa_from_sigma_deg`), broadcast to
        ``axis.shape[:-1]``.

    Returns
    -------
    jax.Array
        Unit vectors, of the shape of ``axis``.
    """
    k_w, k_psi = jax.random.split(key)
    shape = axis.shape[:-1]
    u = jax.random.uniform(k_w, shape, minval=1e-300, maxval=1.0)
    kappa = jnp.broadcast_to(as_float(kappa), shape)
    w = 1.0 + jnp.log(u + (1.0 - u) * jnp.exp(-2.0 * kappa)) / kappa  # cos of the offset
    psi = jax.random.uniform(k_psi, shape, maxval=2.0 * jnp.pi)
    # orthonormal basis (e1, e2) perpendicular to axis
    helper = jnp.where(jnp.abs(axis[..., 2:3]) < 0.9, jnp.array([0.0, 0.0, 1.0]),
                       jnp.array([1.0, 0.0, 0.0]))
    e1 = jnp.cross(axis, helper)
    e1 = e1 / jnp.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = jnp.cross(axis, e1)
    s = jnp.sqrt(jnp.clip(1.0 - w * w, 0.0, 1.0))
    return (w[..., None] * axis + s[..., None] * (jnp.cos(psi)[..., None] * e1
                                                  + jnp.sin(psi)[..., None] * e2))


def sample_isotropic(key, shape):
    """Unit vectors uniform on the sphere.

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    shape : tuple of int
        Shape of the batch.

    Returns
    -------
    jax.Array
        Unit vectors, shape (*shape, 3).
    """
    v = jax.random.normal(key, (*shape, 3))
    return v / jnp.linalg.norm(v, axis=-1, keepdims=True)


__all__ = [
    "LOG_4PI",
    "kappa_from_sigma_deg",
    "log_fisher_norm",
    "log_fisher_phi",
    "log_measured_normal_density",
    "log_measured_phi_density",
    "log_population_normal_density",
    "mutual_inclination_candidates",
    "normal_angles",
    "orbit_normal",
    "sample_fisher_about",
    "sample_isotropic",
]
