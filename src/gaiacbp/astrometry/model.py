r"""The along-scan measurement model of a (binary) star with a circumbinary planet.

One Gaia field-of-view transit measures the abscissa w [mas] along the scan direction of
position angle ψ (along-scan unit vector (sin ψ, cos ψ) in (α*, δ)); with t [d] from J2017.5
and f_AL the along-scan parallax factor (astrometry.md)

.. math::
    w = (Δα^* + μ_{α^*} τ)\sin ψ + (Δδ + μ_δ τ)\cos ψ + ϖ f_{AL}
        + \sum_k \left[\sin ψ\,(B_k X_k + G_k Y_k) + \cos ψ\,(A_k X_k + F_k Y_k)\right],

τ = t / 365.25 [yr]. Per Keplerian k: X = cos E − e, Y = √(1 − e²) sin E with E from
M = E − e sin E (:mod:`.kepler`), M = 2π (t − T_peri)/P, and the Thiele–Innes constants of the
Gaia DR3 non-single-star convention (Halbwachs et al. 2023, A&A 674, A9; astrometry.md)

.. math::
    A = a(\cos ω\cos Ω − \sin ω\sin Ω\cos i),\quad B = a(\cos ω\sin Ω + \sin ω\cos Ω\cos i),\\
    F = −a(\sin ω\cos Ω + \cos ω\sin Ω\cos i),\quad G = −a(\sin ω\sin Ω − \cos ω\cos Ω\cos i).

Inverse (Campbell from Thiele–Innes, as in Binnendijk 1960, Properties of Double Stars, which
follows from the relations above; ``tests/astrometry/test_model.py`` checks the round trip):
A + G = a(1 + cos i) cos(ω + Ω), B − F = a(1 + cos i) sin(ω + Ω),
A − G = a(1 − cos i) cos(ω − Ω), −(B + F) = a(1 − cos i) sin(ω − Ω); with u = (A²+B²+F²+G²)/2,
v = AG − BF: a² = u + √((u + v)(u − v)), cos i = v/a². Astrometry alone cannot distinguish
(ω, Ω) from (ω + π, Ω + π) (both give the same A, B, F, G): :func:`campbell_from_thiele_innes`
returns the solution with Ω in [0, π); the other is equally valid.

Given the non-linear elements (P, e, T_peri) of each orbit the model is linear in the five
astrometric parameters and the four Thiele–Innes constants per orbit (:func:`design_matrix`,
columns in the order of :class:`Astrometry` then (A, B, F, G) per orbit).

A binary with a circumbinary planet (:class:`CircumbinarySystem`) is the five-parameter motion of
the system barycentre plus two Keplerians (science.md §4):

* the binary's photocentre orbit about the binary barycentre, of semimajor axis
  α = a_rel |f − β| (f = M₂/(M₁+M₂), β = L₂/(L₁+L₂)); the photocentre is at (β − f) r_rel, so it
  follows the primary when f > β and moves opposite to it when β > f (ω + π);
* the reflex orbit of the binary barycentre about the system barycentre,
  a_bary = a_p M_p/(M_bin + M_p), which the photocentre follows whatever β is.

Angle conventions of :class:`CircumbinarySystem`: ``omega_bin`` is the primary's argument of
periastron about the binary barycentre and ``omega_planet`` that of the binary barycentre's
reflex orbit (the radial-velocity convention for the star in both); nodes and inclinations are
those of the orbital planes (shared by both bodies of each orbit). A single star has M₂ = 0: no
binary orbit (α = 0).

Mass from the reflex orbit: a_bary [au] = a₀/ϖ and M_p³/(M_bin + M_p)² = a_bary³/P² (au, yr, M☉;
a_bary divided by ``KEPLER_AU`` = 0.99998741, the constant of Kepler's law in physics.orbits),
a cubic x³ − K x² − 2 K m x − K m² = 0 (K = a_bary³/P², m = M_bin) with exactly one real root
(x³/(m + x)² rises monotonically from 0 on x ≥ 0, and no x < 0 solves it), taken in closed form
by Cardano's formula with the cancellation-free pairing of its two cube roots
(:func:`planet_mass_from_reflex`).

Units: mas, mas/yr, days (t from J2017.5, TCB), radians, M☉; planet masses M_J (``_mj``).
"""

from collections.abc import Sequence
from typing import NamedTuple

import jax.numpy as jnp

from gaiacbp._jax import as_float
from gaiacbp.physics.constants import DAYS_PER_YEAR, KEPLER_AU, MJUP_IN_MSUN
from gaiacbp.physics.orbits import binary_signals, parallax_mas, semimajor_axis_au

from .kepler import orbit_xy

N_ASTROMETRIC = 5  # (Δα*, Δδ, ϖ, μα*, μδ)
N_THIELE_INNES = 4  # (A, B, F, G)


class Astrometry(NamedTuple):
    """The five astrometric parameters (Gaia's order), relative to a reference position.

    ``ra_offset_mas`` Δα* = Δα cos δ and ``dec_offset_mas`` Δδ [mas] at J2017.5,
    ``parallax_mas`` ϖ [mas], ``pmra_mas_yr`` μα* and ``pmdec_mas_yr`` μδ [mas/yr].
    """

    ra_offset_mas: float = 0.0
    dec_offset_mas: float = 0.0
    parallax_mas: float = 0.0
    pmra_mas_yr: float = 0.0
    pmdec_mas_yr: float = 0.0


class Keplerian(NamedTuple):
    """One Keplerian orbit on the sky in Campbell elements.

    ``period_day`` [d], ``ecc``, ``t_peri_day`` (time of periastron [d from J2017.5]),
    ``a_mas`` (angular semimajor axis of the moving light centre [mas]), ``omega`` (argument of
    periastron), ``node`` (position angle of the ascending node Ω) and ``inc`` (inclination)
    [rad], in the Gaia DR3 NSS convention (module docstring).
    """

    period_day: float
    ecc: float
    t_peri_day: float
    a_mas: float
    omega: float
    node: float
    inc: float


class ThieleInnes(NamedTuple):
    """Thiele–Innes constants A, B, F, G [mas] (Halbwachs et al. 2023 convention)."""

    A: float
    B: float
    F: float
    G: float


class Campbell(NamedTuple):
    """Geometric elements from Thiele–Innes: ``a_mas``, ``omega``, ``node`` in [0, π), ``inc``."""

    a_mas: float
    omega: float
    node: float
    inc: float


def thiele_innes(a_mas, omega, node, inc) -> ThieleInnes:
    """Thiele–Innes constants [mas] from a [mas], ω, Ω, i [rad] (DR3 NSS convention)."""
    a, w, n, i = (as_float(x) for x in (a_mas, omega, node, inc))
    cw, sw, cn, sn, ci = jnp.cos(w), jnp.sin(w), jnp.cos(n), jnp.sin(n), jnp.cos(i)
    return ThieleInnes(
        A=a * (cw * cn - sw * sn * ci),
        B=a * (cw * sn + sw * cn * ci),
        F=-a * (sw * cn + cw * sn * ci),
        G=-a * (sw * sn - cw * cn * ci),
    )


def campbell_from_thiele_innes(A, B, F, G) -> Campbell:
    """(a [mas], ω, Ω, i [rad]) from the Thiele–Innes constants.

    Ω is returned in [0, π) and ω in [0, 2π); (ω + π, Ω + π) is the other, equally valid
    solution (astrometry alone leaves each node ambiguous by 180°). i in [0, π]: i < 90° is
    motion with increasing position angle.
    """
    A, B, F, G = (as_float(x) for x in (A, B, F, G))
    u = 0.5 * (A * A + B * B + F * F + G * G)
    v = A * G - B * F
    a2 = u + jnp.sqrt(jnp.maximum((u + v) * (u - v), 0.0))
    a = jnp.sqrt(a2)
    cos_i = jnp.clip(v / jnp.where(a2 > 0.0, a2, 1.0), -1.0, 1.0)
    w_plus_n = jnp.arctan2(B - F, A + G)
    w_minus_n = jnp.arctan2(-(B + F), A - G)
    node = 0.5 * (w_plus_n - w_minus_n)
    omega = 0.5 * (w_plus_n + w_minus_n)
    # bring Ω into [0, π): shifting Ω by π shifts ω by π as well (the same A, B, F, G)
    shift = jnp.floor(node / jnp.pi)
    node = node - jnp.pi * shift
    omega = jnp.mod(omega - jnp.pi * shift, 2.0 * jnp.pi)
    return Campbell(a_mas=a, omega=omega, node=node, inc=jnp.arccos(cos_i))


def mean_anomaly(t_day, period_day, t_peri_day):
    """M = 2π (t − T_peri) / P [rad]."""
    return 2.0 * jnp.pi * (as_float(t_day) - as_float(t_peri_day)) / as_float(period_day)


def phase_from_t_peri(period_day, t_peri_day):
    """Mean anomaly at the reference epoch t = 0 (J2017.5): φ₀ = −2π T_peri / P, in [0, 2π)."""
    return jnp.mod(-2.0 * jnp.pi * as_float(t_peri_day) / as_float(period_day), 2.0 * jnp.pi)


def t_peri_from_phase(period_day, phase0):
    """T_peri [d] in (−P, 0] whose mean anomaly at t = 0 is ``phase0`` [rad]."""
    return -as_float(period_day) * jnp.mod(as_float(phase0), 2.0 * jnp.pi) / (2.0 * jnp.pi)


def astrometric_columns(t_day, psi, parallax_factor):
    """Design columns (…, n, 5) of (Δα*, Δδ, ϖ, μα*, μδ): sin ψ, cos ψ, f_AL, τ sin ψ, τ cos ψ."""
    t, psi, f = (as_float(x) for x in (t_day, psi, parallax_factor))
    s, c = jnp.sin(psi), jnp.cos(psi)
    tau = t / DAYS_PER_YEAR
    return jnp.stack([s, c, f, tau * s, tau * c], axis=-1)


def orbit_columns(t_day, psi, period_day, ecc, t_peri_day):
    """Design columns (…, n, 4) of (A, B, F, G): X cos ψ, X sin ψ, Y cos ψ, Y sin ψ."""
    psi = as_float(psi)
    x, y = orbit_xy(mean_anomaly(t_day, period_day, t_peri_day), ecc)
    s, c = jnp.sin(psi), jnp.cos(psi)
    return jnp.stack([x * c, x * s, y * c, y * s], axis=-1)


def design_matrix(t_day, psi, parallax_factor, orbits: Sequence = ()):
    """The linear model's design matrix (n, 5 + 4 k) for the non-linear elements ``orbits``.

    ``orbits`` is a sequence of (period_day, ecc, t_peri_day) triples (or :class:`Keplerian`s,
    of which only those three are used). Columns: :func:`astrometric_columns`, then
    :func:`orbit_columns` per orbit.
    """
    cols = [astrometric_columns(t_day, psi, parallax_factor)]
    for orb in orbits:
        p, e, tp = orb[0], orb[1], orb[2]
        cols.append(orbit_columns(t_day, psi, p, e, tp))
    return jnp.concatenate(cols, axis=-1)


def along_scan(t_day, psi, parallax_factor, astrometry: Astrometry,
               orbits: Sequence[Keplerian] = ()):
    """Noise-free along-scan abscissae w [mas] of the model in the module docstring."""
    w = astrometric_columns(t_day, psi, parallax_factor) @ jnp.stack(
        [as_float(x) for x in astrometry])
    for k in orbits:
        ti = thiele_innes(k.a_mas, k.omega, k.node, k.inc)
        cols = orbit_columns(t_day, psi, k.period_day, k.ecc, k.t_peri_day)
        w = w + cols @ jnp.stack(list(ti))
    return w


class CircumbinarySystem(NamedTuple):
    """A binary (or single star, ``m2`` = 0) with at most one circumbinary planet.

    Masses ``m1``, ``m2`` [M☉], ``m_planet_mj`` [M_J] (0: no planet); periods ``p_bin``,
    ``p_planet`` [d]; eccentricities ``e_bin``, ``e_planet``; angles ``inc_*``, ``node_*``,
    ``omega_*`` [rad] (conventions in the module docstring) and times of periastron
    ``t_peri_*`` [d from J2017.5]; ``distance`` [pc]; ``gmag`` (apparent G of the system);
    ``beta`` = L₂/(L₁+L₂) in G or ``delta_g`` = G₂ − G₁; proper motion ``pmra``, ``pmdec``
    [mas/yr]; sky position ``ra_deg``, ``dec_deg`` (for the scanning law).

    Fields left ``None`` are filled by :func:`gaiacbp.astrometry.simulate.complete_system`
    (isotropic orientations, uniform phases, photometry from the masses); the model functions
    need them all set. Fields may be arrays (a batch of systems).
    """

    m1: float
    m2: float = 0.0
    p_bin: float = 100.0
    e_bin: float = 0.0
    inc_bin: float | None = None
    node_bin: float | None = None
    omega_bin: float | None = None
    t_peri_bin: float | None = None
    m_planet_mj: float = 0.0
    p_planet: float = 1000.0
    e_planet: float = 0.0
    inc_planet: float | None = None
    node_planet: float | None = None
    omega_planet: float | None = None
    t_peri_planet: float | None = None
    distance: float = 100.0
    gmag: float | None = None
    beta: float | None = None
    delta_g: float | None = None
    pmra: float = 0.0
    pmdec: float = 0.0
    ra_deg: float = 0.0
    dec_deg: float = 0.0


class SystemOrbits(NamedTuple):
    """The model pieces of a :class:`CircumbinarySystem`: astrometry, binary and planet orbits."""

    astrometry: Astrometry
    binary: Keplerian
    planet: Keplerian


def reflex_semimajor_axis_mas(m_bin, m_planet_mj, p_planet_day, distance_pc):
    """a_bary = a_p M_p/(M_bin + M_p) [mas], Kepler's law with M_bin + M_p."""
    mp = as_float(m_planet_mj) * MJUP_IN_MSUN
    m_tot = as_float(m_bin) + mp
    return semimajor_axis_au(m_tot, p_planet_day) * mp / m_tot * parallax_mas(distance_pc)


def system_orbits(system: CircumbinarySystem) -> SystemOrbits:
    """Astrometry and the two Keplerians of a completed :class:`CircumbinarySystem` [mas]."""
    s = system
    if any(v is None for v in (s.inc_bin, s.node_bin, s.omega_bin, s.t_peri_bin, s.inc_planet,
                               s.node_planet, s.omega_planet, s.t_peri_planet, s.beta)):
        raise ValueError("system has unset fields; fill them with simulate.complete_system")
    m1, m2 = as_float(s.m1), as_float(s.m2)
    f = jnp.where(m2 > 0.0, m2 / jnp.where(m2 > 0.0, m1 + m2, 1.0), 0.0)
    beta = jnp.where(m2 > 0.0, as_float(s.beta), 0.0)
    sig = binary_signals(m1, m2, s.p_bin, s.distance, beta)
    alpha_mas = jnp.where(m2 > 0.0, jnp.abs(f - beta) * sig["a_rel_mas"], 0.0)
    omega_b = as_float(s.omega_bin) + jnp.where(beta > f, jnp.pi, 0.0)
    binary = Keplerian(as_float(s.p_bin), as_float(s.e_bin), as_float(s.t_peri_bin), alpha_mas,
                       omega_b, as_float(s.node_bin), as_float(s.inc_bin))
    a_bary = reflex_semimajor_axis_mas(m1 + m2, s.m_planet_mj, s.p_planet, s.distance)
    planet = Keplerian(as_float(s.p_planet), as_float(s.e_planet), as_float(s.t_peri_planet),
                       a_bary, as_float(s.omega_planet), as_float(s.node_planet),
                       as_float(s.inc_planet))
    astro = Astrometry(0.0 * m1, 0.0 * m1, parallax_mas(s.distance), as_float(s.pmra) + 0.0 * m1,
                       as_float(s.pmdec) + 0.0 * m1)
    return SystemOrbits(astro, binary, planet)


def system_along_scan(system: CircumbinarySystem, t_day, psi, parallax_factor):
    """Noise-free w [mas] of one completed system (barycentre motion + binary + planet)."""
    o = system_orbits(system)
    return along_scan(t_day, psi, parallax_factor, o.astrometry, (o.binary, o.planet))


def planet_mass_from_reflex(a0_mas, parallax_mas, period_day, m_bin):
    """Planet mass [M_J] from the reflex orbit's a₀ [mas], ϖ [mas], P [d] and M_bin [M☉].

    Solves M_p³/(M_bin + M_p)² = (a₀/ϖ)³/P[yr]² (the module docstring's cubic) in closed form;
    differentiable in every argument.
    """
    # Kepler's law in the units of physics.orbits: a[au] = KEPLER_AU (M P[yr]²)^(1/3)
    a_au = as_float(a0_mas) / as_float(parallax_mas) / KEPLER_AU
    p_yr = as_float(period_day) / DAYS_PER_YEAR
    m = as_float(m_bin)
    k_raw = a_au**3 / p_yr**2
    k = jnp.where(k_raw > 0.0, k_raw, 1.0)  # a₀ = 0 (no planet) handled at the end, NaN-free
    # x³ + a2 x² + a1 x + a0 = 0 with a2 = −K, a1 = −2Km, a0 = −Km²; x = y + K/3 gives y³ + p y + q
    p = -2.0 * k * m - k * k / 3.0
    q = -2.0 * k**3 / 27.0 - 2.0 * k * k * m / 3.0 - k * m * m
    disc = jnp.sqrt(jnp.maximum(q * q / 4.0 + p**3 / 27.0, 0.0))  # > 0: one real root
    u = jnp.cbrt(-q / 2.0 + disc)  # −q/2 > 0, no cancellation
    y = u - p / (3.0 * u)  # the other cube root is −p/(3u) (their product is −p/3)
    return jnp.where(k_raw > 0.0, y + k / 3.0, 0.0) / MJUP_IN_MSUN


__all__ = [
    "N_ASTROMETRIC",
    "N_THIELE_INNES",
    "Astrometry",
    "Campbell",
    "CircumbinarySystem",
    "Keplerian",
    "SystemOrbits",
    "ThieleInnes",
    "along_scan",
    "astrometric_columns",
    "campbell_from_thiele_innes",
    "design_matrix",
    "mean_anomaly",
    "orbit_columns",
    "phase_from_t_peri",
    "planet_mass_from_reflex",
    "reflex_semimajor_axis_mas",
    "system_along_scan",
    "system_orbits",
    "t_peri_from_phase",
    "thiele_innes",
]
