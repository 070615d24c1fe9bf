"""Astrometric signals of gaiacbp.physics.orbits (science.md §4)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from gaiacbp.physics import orbits
from gaiacbp.physics.constants import KEPLER_AU, MJUP_IN_MSUN


@pytest.fixture
def k16_signals(kepler16):
    k = kepler16
    return orbits.binary_signals(k["m1"], k["m2"], k["p_bin"], k["distance"], k["beta"])


# --- Kepler-16 worked example (science.md §4) ----------------------------------------------

def test_kepler16_relative_orbit(k16_signals):
    # printed "≈ 3.7 mas" (2 significant figures): ours 3.678, within the rounding interval
    assert abs(float(k16_signals["a_rel_mas"]) - 3.7) <= 0.05


def test_kepler16_primary_orbit(k16_signals):
    # printed "≈ 834 µas"; ours is 835.2 µas. The paper's 834 is reproduced to 0.15 % (the
    # difference comes from the paper's rounding of d or of its constants), so rtol 2e-3.
    assert float(k16_signals["a_bin1_uas"]) == pytest.approx(834.0, rel=2e-3)
    assert float(k16_signals["f"]) == pytest.approx(0.2026 / (0.6897 + 0.2026), rel=1e-14)


def test_kepler16_photocentre_orbit(k16_signals):
    # printed "≈ 778 µas" (3 significant figures): ours 778.2
    assert abs(float(k16_signals["alpha_uas"]) - 778.0) <= 0.5
    # α = a_rel (f − β) exactly
    a_rel_uas = float(k16_signals["a_rel_mas"]) * 1000
    expected = a_rel_uas * (float(k16_signals["f"]) - 0.0155)
    assert float(k16_signals["alpha_uas"]) == pytest.approx(expected, rel=1e-14)


def test_kepler16_binary_snr(kepler16, k16_signals):
    # printed "S/N ≈ 240" (2 significant figures); ours 244.7, which rounds to 240
    s = float(orbits.snr(k16_signals["alpha_uas"], kepler16["sigma_m"], kepler16["n_meas"]))
    assert float(f"{s:.2g}") == 240.0
    assert 235.0 <= s < 245.0


def test_kepler16_planet_signature(kepler16):
    k = kepler16
    a1p = float(orbits.planet_signature_uas(k["m1"] + k["m2"], k["m_planet_mj"], k["p_planet"],
                                            k["distance"]))
    # printed "≈ 4.1 µas" (2 significant figures): ours 4.115
    assert abs(a1p - 4.1) <= 0.05
    # undetectable: far below thr σ/√N at S/N 20 with N_m = 89, σ = 30 µas (63.6 µas)
    assert a1p < float(orbits.required_signature_uas(k["sigma_m"], k["n_meas"], 20.0))


# --- Kepler's law and unit conversions -----------------------------------------------------

def test_kepler_one_solar_mass_one_year():
    # by construction a(1 M☉, 1 yr) = KEPLER_AU; round-off only
    assert float(orbits.semimajor_axis_au(1.0, 365.25)) == pytest.approx(KEPLER_AU, rel=1e-14)
    assert float(orbits.semimajor_axis_au(1.0, 365.25)) == pytest.approx(1.0, abs=2e-5)


def test_kepler_scaling():
    # a ∝ (M P²)^{1/3}: 8 × mass doubles a; 8 × period quadruples it
    a0 = float(orbits.semimajor_axis_au(1.0, 100.0))
    assert float(orbits.semimajor_axis_au(8.0, 100.0)) == pytest.approx(2 * a0, rel=1e-14)
    assert float(orbits.semimajor_axis_au(1.0, 800.0)) == pytest.approx(4 * a0, rel=1e-14)


def test_parallax_and_angles():
    assert float(orbits.parallax_mas(10.0)) == 100.0
    # 1 au at 1 pc is 1 arcsec = 1e6 µas by definition of the parsec
    assert float(orbits.au_to_uas(1.0, 1.0)) == pytest.approx(1e6, rel=1e-15)


# --- detection-limit mass ------------------------------------------------------------------

M_BIN = np.array([0.7, 1.0, 1.6, 2.6])
P_PLANET = np.array([10.0, 60.0, 300.0, 1800.0])
DIST = np.array([10.0, 50.0, 200.0])


@pytest.mark.parametrize("sigma", [30.0, 300.0])
def test_mass_limit_solves_defining_equation(sigma):
    m, p, d = np.meshgrid(M_BIN, P_PLANET, DIST, indexing="ij")
    n_meas, thr = 70, 20.0
    m_lim = np.asarray(orbits.mass_limit_mj(m, p, d, sigma, n_meas, thr))
    target = thr * sigma / np.sqrt(n_meas)
    # plain-numpy a_1,p(M_lim) with M_p in Kepler's law (independent of the module's helpers)
    mp = m_lim * MJUP_IN_MSUN
    a_p = KEPLER_AU * ((m + mp) * (p / 365.25) ** 2) ** (1 / 3)
    a1p = a_p * mp / (m + mp) * (1000.0 / d) * 1000.0
    # the Newton solve is converged to machine precision: 1e-10 relative is a loose bound
    np.testing.assert_allclose(a1p, target, rtol=1e-10)
    np.testing.assert_allclose(
        np.asarray(orbits.planet_signature_uas(m, m_lim, p, d)), target, rtol=1e-10
    )
    if sigma == 300.0:
        # the grid reaches heavy limits, where M_p in the total mass matters: at least a few
        # points between 10 and 500 M_J
        assert np.sum((m_lim > 10) & (m_lim < 500)) >= 5


def test_mass_limit_heavy_planets_differ_from_light_planet_formula():
    # a 1 M☉ binary at 200 pc with σ = 30 µas, P_p = 60 d: M_lim ≈ 52 M_J (u = M_p/M_bin ≈ 0.05).
    # Dropping M_p from the total mass would underestimate it by (1 + u)^{2/3} − 1 ≈ 3.3 %:
    # the exact relation must hold to round-off, and differ from the light-planet one by > 3 %.
    m_lim = float(orbits.mass_limit_mj(1.0, 60.0, 200.0, 30.0, 70))
    assert 10.0 < m_lim < 500.0
    target = 20 * 30.0 / np.sqrt(70)
    c_scale = float(orbits.au_to_uas(orbits.semimajor_axis_au(1.0, 60.0), 200.0))
    light = target / c_scale / MJUP_IN_MSUN  # M_p = target / C (M_bin = 1) ignoring M_p
    u = m_lim * MJUP_IN_MSUN
    assert m_lim / light == pytest.approx((1 + u) ** (2 / 3), rel=1e-12)
    assert m_lim / light - 1 > 0.03


def test_mass_limit_extreme_limits_converge():
    # far beyond the physical range (u = M_lim/M_bin from 1e-6 to 1e8) the solve still holds
    for sigma in (1e-3, 1e3, 1e5):
        m_lim = orbits.mass_limit_mj(1.0, 10.0, 200.0, sigma, 70)
        a1p = float(orbits.planet_signature_uas(1.0, m_lim, 10.0, 200.0))
        assert a1p == pytest.approx(20 * sigma / np.sqrt(70), rel=1e-10)


def test_mass_limit_monotonic():
    d = np.linspace(5.0, 200.0, 40)
    m_d = np.asarray(orbits.mass_limit_mj(1.0, 200.0, d, 100.0, 70))
    assert np.all(np.diff(m_d) > 0)  # farther → heavier limit
    p = np.geomspace(5.0, 3000.0, 40)
    m_p = np.asarray(orbits.mass_limit_mj(1.0, p, 100.0, 100.0, 70))
    assert np.all(np.diff(m_p) < 0)  # longer period → lighter limit
    # more measurements and a lower threshold lower the limit
    assert float(orbits.mass_limit_mj(1.0, 200.0, 100.0, 100.0, 140)) < float(
        orbits.mass_limit_mj(1.0, 200.0, 100.0, 100.0, 70)
    )
    assert float(orbits.mass_limit_mj(1.0, 200.0, 100.0, 100.0, 70, 10.0)) < float(
        orbits.mass_limit_mj(1.0, 200.0, 100.0, 100.0, 70, 20.0)
    )


# --- S/N and coverage ----------------------------------------------------------------------

def test_snr_linear_in_signal_and_sqrt_n():
    base = float(orbits.snr(10.0, 50.0, 70))
    assert base == pytest.approx(10.0 * np.sqrt(70) / 50.0, rel=1e-15)
    assert float(orbits.snr(30.0, 50.0, 70)) == pytest.approx(3 * base, rel=1e-14)
    assert float(orbits.snr(10.0, 50.0, 280)) == pytest.approx(2 * base, rel=1e-14)
    assert float(orbits.snr(10.0, 100.0, 70)) == pytest.approx(base / 2, rel=1e-14)


def test_required_signature_is_snr_threshold():
    req = orbits.required_signature_uas(40.0, 77, 20.0)
    assert float(orbits.snr(req, 40.0, 77)) == pytest.approx(20.0, rel=1e-14)


def test_orbit_coverage():
    t = 5 * 365.25
    assert float(orbits.orbit_coverage(300.0, t)) == 1.0
    assert float(orbits.orbit_coverage(t, t)) == 1.0
    assert float(orbits.orbit_coverage(2 * t, t)) == 0.5
    np.testing.assert_allclose(
        np.asarray(orbits.orbit_coverage(np.array([100.0, 4000.0, 8000.0]), t)),
        np.minimum(1.0, t / np.array([100.0, 4000.0, 8000.0])),
        rtol=1e-15,
    )


# --- photocentre track ---------------------------------------------------------------------

def test_photocentre_track(kepler16):
    k = kepler16
    t = jnp.linspace(0.0, 5 * 365.25, 257)
    track = orbits.photocentre_track(t, k["m1"], k["m2"], k["p_bin"], k["distance"], k["beta"],
                                     k["m_planet_mj"], k["p_planet"])
    for i in (0, 1):
        np.testing.assert_allclose(
            np.asarray(track["total"][i]),
            np.asarray(track["binary"][i] + track["planet"][i]),
            rtol=0, atol=1e-12,  # µas; a sum of two O(1e3) numbers in float64
        )
    alpha = float(orbits.binary_signals(k["m1"], k["m2"], k["p_bin"], k["distance"],
                                        k["beta"])["alpha_uas"])
    a1p = float(orbits.planet_signature_uas(k["m1"] + k["m2"], k["m_planet_mj"], k["p_planet"],
                                            k["distance"]))
    r_bin = np.hypot(*map(np.asarray, track["binary"]))
    r_pl = np.hypot(*map(np.asarray, track["planet"]))
    np.testing.assert_allclose(r_bin, alpha, rtol=1e-13)  # circular: radius = α, round-off
    np.testing.assert_allclose(r_pl, a1p, rtol=1e-13)
    # after one binary period the binary track returns to its start (period check)
    one = orbits.photocentre_track(k["p_bin"], k["m1"], k["m2"], k["p_bin"], k["distance"],
                                   k["beta"], k["m_planet_mj"], k["p_planet"])
    assert float(one["binary"][0]) == pytest.approx(alpha, rel=1e-12)
    assert abs(float(one["binary"][1])) < 1e-9 * alpha


# --- gradients -----------------------------------------------------------------------------
# check_grads compares forward- and reverse-mode derivatives with central finite differences;
# float64 default tolerances (≈1e-5 relative for eps = 1e-4 steps, well above the O(eps²)
# truncation error on these smooth functions).

def test_grad_alpha(kepler16):
    k = kepler16

    def alpha(m1, m2, p, d, beta):
        return orbits.binary_signals(m1, m2, p, d, beta)["alpha_uas"]

    args = (k["m1"], k["m2"], k["p_bin"], k["distance"], k["beta"])
    check_grads(alpha, args, order=2, modes=("fwd", "rev"))


def test_grad_planet_signature(kepler16):
    k = kepler16
    args = (k["m1"] + k["m2"], k["m_planet_mj"], k["p_planet"], k["distance"])
    check_grads(orbits.planet_signature_uas, args, order=2, modes=("fwd", "rev"))


def test_grad_snr():
    check_grads(orbits.snr, (50.0, 30.0, 70.0), order=2, modes=("fwd", "rev"))


@pytest.mark.parametrize(("m_bin", "p", "d", "sigma"), [(1.0, 200.0, 60.0, 30.0),
                                                        (1.2, 10.0, 200.0, 300.0)])
def test_grad_mass_limit(m_bin, p, d, sigma):
    # light (≈1 M_J) and heavy (≈1e2 M_J) limits, wrt distance, period and σ
    def f(d, p, sigma):
        return orbits.mass_limit_mj(m_bin, p, d, sigma, 70)

    check_grads(f, (d, p, sigma), order=1, modes=("fwd", "rev"))
    # implicit-function check: with a_1,p ∝ M_p (M_bin+M_p)^{-2/3} P^{2/3} / d, the limit obeys
    # dln M/dln d = dln M/dln σ = 1/(1 − (2/3) M/(M_bin+M)) and dln M/dln P = −(2/3) of that
    m = float(f(d, p, sigma))
    mp = m * MJUP_IN_MSUN
    k = 1.0 / (1.0 - (2.0 / 3.0) * mp / (m_bin + mp))
    g_d, g_p, g_s = jax.grad(f, argnums=(0, 1, 2))(d, p, sigma)
    assert float(g_d) * d / m == pytest.approx(k, rel=1e-10)
    assert float(g_s) * sigma / m == pytest.approx(k, rel=1e-10)
    assert float(g_p) * p / m == pytest.approx(-2.0 / 3.0 * k, rel=1e-10)
