"""The along-scan model, Thiele–Innes ↔ Campbell, the circumbinary system and the simulator."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from gaiacbp.astrometry.kepler import orbit_xy
from gaiacbp.astrometry.model import (
    Astrometry,
    CircumbinarySystem,
    Keplerian,
    along_scan,
    campbell_from_thiele_innes,
    design_matrix,
    phase_from_t_peri,
    planet_mass_from_reflex,
    system_along_scan,
    system_orbits,
    t_peri_from_phase,
    thiele_innes,
)
from gaiacbp.astrometry.simulate import (
    complete_system,
    draw_systems,
    simulate_along_scan,
    transit_sigma_mas,
)
from gaiacbp.physics.orbits import binary_signals, planet_signature_uas
from gaiacbp.physics.photometry import binary_photometry, distance_modulus
from gaiacbp.physics.precision import sigma_m


def toy_epochs(n=70, span=1800.0, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(-span / 2, span / 2, n))
    psi = rng.uniform(-np.pi, np.pi, n)
    f = 0.9 * np.sin(2 * np.pi * t / 365.25) * np.cos(psi) + 0.4 * np.sin(psi)
    return t, psi, f


# --- Thiele–Innes ---------------------------------------------------------------------------


def random_angles(n, seed=1):
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.1, 5.0, n), rng.uniform(0, 2 * np.pi, n),
            rng.uniform(0, 2 * np.pi, n), np.arccos(rng.uniform(-1, 1, n)))


def test_thiele_innes_invariants():
    a, w, node, inc = random_angles(200)
    A, B, F, G = (np.asarray(x) for x in thiele_innes(a, w, node, inc))
    # A G − B F = a² cos i and A² + B² + F² + G² = a² (1 + cos² i) (Binnendijk 1960)
    np.testing.assert_allclose(A * G - B * F, a**2 * np.cos(inc), atol=1e-12)
    np.testing.assert_allclose(A**2 + B**2 + F**2 + G**2, a**2 * (1 + np.cos(inc) ** 2),
                               rtol=1e-12)


def test_campbell_round_trip_up_to_the_node_ambiguity():
    a, w, node, inc = random_angles(500)
    c = campbell_from_thiele_innes(*thiele_innes(a, w, node, inc))
    np.testing.assert_allclose(c.a_mas, a, rtol=1e-10)
    np.testing.assert_allclose(c.inc, inc, atol=1e-7)
    assert np.all((c.node >= 0) & (c.node < np.pi))
    # either (ω, Ω) or (ω + π, Ω + π), both mod 2π
    flip = np.abs(np.angle(np.exp(1j * (np.asarray(c.node) - node)))) > np.pi / 2
    dw = np.angle(np.exp(1j * (np.asarray(c.omega) - w - np.pi * flip)))
    dn = np.angle(np.exp(1j * (np.asarray(c.node) - node - np.pi * flip)))
    assert np.max(np.abs(dw)) < 1e-7 and np.max(np.abs(dn)) < 1e-7
    # and the returned solution reproduces the constants exactly
    back = np.stack(thiele_innes(c.a_mas, c.omega, c.node, c.inc))
    np.testing.assert_allclose(back, np.stack(thiele_innes(a, w, node, inc)), atol=1e-10)


def test_face_on_orbit_geometry():
    # i = 0: a circle of radius a traced with increasing position angle (north through east);
    # at periastron (X = 1 − e, Y = 0) the position angle is ω + Ω
    a, w, node = 2.0, 0.4, 1.1
    A, B, F, G = thiele_innes(a, w, node, 0.0)
    x, y = (np.asarray(v) for v in orbit_xy(np.linspace(0, 2 * np.pi, 64), 0.0))
    ra, dec = B * x + G * y, A * x + F * y
    np.testing.assert_allclose(np.hypot(ra, dec), a, rtol=1e-12)
    pa = np.unwrap(np.arctan2(ra, dec))
    assert np.all(np.diff(pa) > 0)
    np.testing.assert_allclose(pa[0] % (2 * np.pi), w + node, atol=1e-12)


# --- the along-scan model -----------------------------------------------------------------


def test_five_parameter_terms():
    t, psi, f = toy_epochs()
    w = along_scan(t, psi, f, Astrometry(0.3, -0.2, 5.0, 10.0, -4.0))
    tau = t / 365.25
    expect = (0.3 + 10.0 * tau) * np.sin(psi) + (-0.2 - 4.0 * tau) * np.cos(psi) + 5.0 * f
    np.testing.assert_allclose(w, expect, atol=1e-12)


def test_model_is_the_design_matrix_times_the_linear_parameters():
    t, psi, f = toy_epochs()
    astro = Astrometry(0.1, 0.2, 3.0, -7.0, 2.0)
    orbs = [Keplerian(57.0, 0.3, -20.0, 1.5, 0.4, 2.0, 1.0),
            Keplerian(700.0, 0.1, 100.0, 0.2, 3.0, 0.5, 2.0)]
    lin = np.concatenate([np.array(astro)] + [np.array(thiele_innes(k.a_mas, k.omega, k.node,
                                                                    k.inc)) for k in orbs])
    d = design_matrix(t, psi, f, orbs)
    assert d.shape == (70, 13)
    np.testing.assert_allclose(d @ lin, along_scan(t, psi, f, astro, orbs), atol=1e-12)


def test_orbit_projection_along_scan():
    # the orbit term is the sky offset (Δα*, Δδ) projected on (sin ψ, cos ψ)
    t, psi, f = toy_epochs()
    k = Keplerian(90.0, 0.5, 13.0, 2.0, 1.0, 0.3, 0.8)
    A, B, F, G = thiele_innes(k.a_mas, k.omega, k.node, k.inc)
    x, y = orbit_xy(2 * np.pi * (t - k.t_peri_day) / k.period_day, k.ecc)
    dra, ddec = B * x + G * y, A * x + F * y
    w = along_scan(t, psi, f, Astrometry(), [k])
    np.testing.assert_allclose(w, dra * np.sin(psi) + ddec * np.cos(psi), atol=1e-12)


def test_phase_conversions():
    p, tp = 123.0, np.array([-100.0, -3.0, 0.0, 50.0, 400.0])
    phi = phase_from_t_peri(p, tp)
    back = t_peri_from_phase(p, phi)
    # the same periastron passage, modulo whole periods
    assert np.allclose(np.angle(np.exp(2j * np.pi * (back - tp) / p)), 0.0, atol=1e-12)
    assert np.all((back > -p) & (back <= 0))


# --- the circumbinary system ----------------------------------------------------------------


def kepler16_system(kepler16, **kw):
    k = kepler16
    base = dict(m1=k["m1"], m2=k["m2"], p_bin=k["p_bin"], e_bin=k["e_bin"], inc_bin=1.5,
                node_bin=0.3, omega_bin=0.7, t_peri_bin=-5.0, m_planet_mj=k["m_planet_mj"],
                p_planet=k["p_planet"], inc_planet=1.5, node_planet=0.31, omega_planet=2.0,
                t_peri_planet=-60.0, distance=k["distance"], beta=k["beta"], gmag=11.5)
    base.update(kw)
    return CircumbinarySystem(**base)


def test_kepler16_orbit_sizes(kepler16):
    # science.md §4: α ≈ 778 µas, a_1,p ≈ 4.1 µas; the model must use physics' numbers
    orbits = system_orbits(kepler16_system(kepler16))
    sig = binary_signals(kepler16["m1"], kepler16["m2"], kepler16["p_bin"],
                         kepler16["distance"], kepler16["beta"])
    np.testing.assert_allclose(orbits.binary.a_mas * 1000, sig["alpha_uas"], rtol=1e-12)
    assert abs(orbits.binary.a_mas * 1000 - 778) < 5
    a1p = planet_signature_uas(kepler16["m1"] + kepler16["m2"], kepler16["m_planet_mj"],
                               kepler16["p_planet"], kepler16["distance"])
    np.testing.assert_allclose(orbits.planet.a_mas * 1000, a1p, rtol=1e-12)
    assert abs(orbits.planet.a_mas * 1000 - 4.1) < 0.1
    np.testing.assert_allclose(orbits.astrometry.parallax_mas, 1000 / kepler16["distance"])
    # f > β: the photocentre follows the primary, ω unchanged
    np.testing.assert_allclose(orbits.binary.omega, 0.7)


def test_photocentre_flips_when_the_secondary_dominates_the_light(kepler16):
    f = kepler16["m2"] / (kepler16["m1"] + kepler16["m2"])
    bright = system_orbits(kepler16_system(kepler16, beta=f + 0.1))
    np.testing.assert_allclose(bright.binary.omega, 0.7 + np.pi)
    # |f − β| = 0.1
    a_rel = binary_signals(kepler16["m1"], kepler16["m2"], kepler16["p_bin"],
                           kepler16["distance"], 0.0)["a_rel_mas"]
    np.testing.assert_allclose(bright.binary.a_mas, 0.1 * a_rel, rtol=1e-12)


def test_single_star_has_no_binary_orbit(kepler16):
    orbits = system_orbits(kepler16_system(kepler16, m2=0.0, beta=0.3))
    assert float(orbits.binary.a_mas) == 0.0
    a1p = planet_signature_uas(kepler16["m1"], kepler16["m_planet_mj"], kepler16["p_planet"],
                               kepler16["distance"])
    np.testing.assert_allclose(orbits.planet.a_mas * 1000, a1p, rtol=1e-12)


def test_unset_fields_are_refused(kepler16):
    with pytest.raises(ValueError, match="complete_system"):
        system_orbits(CircumbinarySystem(m1=1.0, m2=0.5))


@pytest.mark.parametrize("m_bin, m_p_mj", [(0.3, 0.1), (1.0, 1.0), (1.5, 30.0),
                                           (0.8, 3000.0)])
def test_planet_mass_inverts_the_reflex_orbit(m_bin, m_p_mj):
    for p_day, d_pc in [(5.0, 10.0), (700.0, 150.0), (5000.0, 40.0)]:
        a0 = planet_signature_uas(m_bin, m_p_mj, p_day, d_pc) / 1000
        got = planet_mass_from_reflex(a0, 1000 / d_pc, p_day, m_bin)
        np.testing.assert_allclose(got, m_p_mj, rtol=1e-10)


def test_planet_mass_cubic_against_numpy_roots_and_gradient():
    from gaiacbp.physics.constants import KEPLER_AU, MJUP_IN_MSUN

    a0, plx, p_day, m = 0.8, 12.0, 900.0, 1.3
    k = (a0 / plx / KEPLER_AU) ** 3 / (p_day / 365.25) ** 2
    roots = np.roots([1.0, -k, -2 * k * m, -k * m * m])
    real = roots[np.abs(roots.imag) < 1e-12].real
    assert real.size == 1  # the cubic has one real root
    np.testing.assert_allclose(planet_mass_from_reflex(a0, plx, p_day, m) * MJUP_IN_MSUN,
                               real[0], rtol=1e-12)
    check_grads(planet_mass_from_reflex, (a0, plx, p_day, m), order=1, modes=["fwd", "rev"],
                eps=1e-6)
    assert float(planet_mass_from_reflex(0.0, plx, p_day, m)) == 0.0
    assert np.isfinite(jax.grad(planet_mass_from_reflex)(0.0, plx, p_day, m))


# --- simulation -----------------------------------------------------------------------------


def test_complete_system_fills_what_is_missing():
    key = jax.random.key(3)
    complete = jax.jit(complete_system)
    s = complete(key, CircumbinarySystem(m1=jnp.full(20000, 1.0), m2=0.6, p_bin=100.0,
                                         p_planet=600.0, distance=50.0))
    n = 20000
    # isotropic: cos i ~ U(−1, 1) has mean 0 and variance 1/3; nodes, ω ~ U(0, 2π);
    # T_peri ~ U(−P, 0). 5σ bounds on the sample means (σ = sd/√n)
    tol = 5 / np.sqrt(n)
    assert abs(np.mean(np.cos(s.inc_bin))) < tol / np.sqrt(3)
    assert abs(np.var(np.cos(s.inc_planet)) - 1 / 3) < 5 * np.sqrt(4 / 45 / n)
    for ang in (s.node_bin, s.omega_bin, s.node_planet, s.omega_planet):
        assert abs(np.mean(ang) / np.pi - 1) < tol * 2 / np.sqrt(3)
    assert np.all((s.t_peri_bin <= 0) & (s.t_peri_bin >= -100.0))
    assert abs(np.mean(s.t_peri_planet) / -300.0 - 1) < tol * 2 / np.sqrt(3)
    # photometry from the masses
    phot = binary_photometry(1.0, 0.6)
    np.testing.assert_allclose(s.beta[0], phot["beta"])
    np.testing.assert_allclose(s.gmag[0], phot["G"] + distance_modulus(50.0))
    # the same key gives the same system, another key another
    again = complete(key, CircumbinarySystem(m1=jnp.full(20000, 1.0), m2=0.6, p_bin=100.0,
                                             p_planet=600.0, distance=50.0))
    np.testing.assert_array_equal(again.node_bin, s.node_bin)
    other = complete_system(jax.random.key(4), CircumbinarySystem(m1=1.0, m2=0.6))
    assert float(other.node_bin) != float(s.node_bin[0])


def test_delta_g_and_single_star_photometry():
    s = complete_system(jax.random.key(0), CircumbinarySystem(m1=1.0, m2=0.5, delta_g=2.5))
    np.testing.assert_allclose(s.beta, 1 / (1 + 10**1.0))
    single = complete_system(jax.random.key(0), CircumbinarySystem(m1=1.0, m2=0.0, distance=10.0))
    assert float(single.beta) == 0.0


def test_noise_is_gaussian_with_the_precision_model(kepler16):
    t, psi, f = toy_epochs(n=400)
    system = kepler16_system(kepler16, gmag=14.0)
    sims = [simulate_along_scan(jax.random.key(i), system, t, psi, f) for i in range(25)]
    sig = transit_sigma_mas(14.0)
    np.testing.assert_allclose(sig, sigma_m(14.0) / 1000)
    z = np.concatenate([(np.asarray(s.w) - np.asarray(s.signal)) / sig for s in sims])
    n = z.size  # 10⁴ normal deviates: mean within 5/√n, variance within 5 √(2/n)
    assert abs(z.mean()) < 5 / np.sqrt(n)
    assert abs(z.var() - 1) < 5 * np.sqrt(2 / n)
    np.testing.assert_allclose(sims[0].sigma, sig)
    # explicit σ overrides the model
    s = simulate_along_scan(jax.random.key(0), system, t, psi, f, sigma_mas=0.5)
    np.testing.assert_allclose(s.sigma, 0.5)


def test_batched_simulation_matches_one_by_one():
    systems = draw_systems(jax.random.key(5), 4, m_planet_mj=(1.0, 10.0), single_fraction=0.5)
    epochs = [toy_epochs(seed=i) for i in range(4)]
    t, psi, f = (np.stack([e[j] for e in epochs]) for j in range(3))
    batch = simulate_along_scan(jax.random.key(9), systems, t, psi, f, sigma_mas=0.1)
    one_signal = jax.jit(system_along_scan)
    for i in range(4):
        one = jax.tree_util.tree_map(lambda x, i=i: x[i], batch.system)
        np.testing.assert_allclose(batch.signal[i], one_signal(one, t[i], psi[i], f[i]),
                                   atol=1e-12)
    assert np.all(np.asarray(systems.m2)[np.asarray(systems.m2) <= 0] == 0.0)
