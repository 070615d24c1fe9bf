"""Dynamical stability criteria of gaiacbp.physics.stability (science.md §4)."""

import numpy as np
import pytest

from gaiacbp.physics import orbits, stability


def test_holman_wiegert_kepler16(kepler16):
    mu = float(orbits.fractional_mass(kepler16["m1"], kepler16["m2"]))
    assert mu == pytest.approx(0.227, abs=5e-4)  # science.md quotes μ = 0.227 (3 decimals)
    ac = float(stability.holman_wiegert_ac(kepler16["e_bin"], 0.227))
    # the brief's value a_c/a_bin ≈ 2.88 is given to 2 decimals: ours is 2.8796
    assert ac == pytest.approx(2.88, abs=0.01)


def test_holman_wiegert_circular_massless_limit():
    # e = 0, μ = 0 leaves the constant term of HW99 eq. 3 (exact to round-off)
    assert float(stability.holman_wiegert_ac(0.0, 0.0)) == pytest.approx(1.60, rel=1e-14)


def test_holman_wiegert_reference_formula():
    # plain-numpy HW99 eq. 3 on a grid; rtol 1e-13 is float64 round-off on O(1) sums
    e, mu = np.meshgrid(np.linspace(0.0, 0.7, 8), np.linspace(0.0, 0.5, 6))
    ref = (1.60 + 5.10 * e - 2.22 * e**2 + 4.12 * mu - 4.27 * e * mu - 5.09 * mu**2
           + 4.61 * e**2 * mu**2)
    np.testing.assert_allclose(np.asarray(stability.holman_wiegert_ac(e, mu)), ref, rtol=1e-13)


@pytest.mark.parametrize(("e", "mu"), [(0.0, 0.0), (0.159, 0.227), (0.5, 0.4)])
def test_holman_wiegert_period_ratio(e, mu):
    # Kepler's third law for a massless planet: P_c/P_bin = (a_c/a_bin)^{3/2}; round-off only
    ac = float(stability.holman_wiegert_ac(e, mu))
    ratio = float(stability.holman_wiegert_period_ratio(e, mu))
    assert ratio == pytest.approx(ac**1.5, rel=1e-14)


def test_p_crit_paper():
    p = np.array([1.0, 41.1, 304.0])
    np.testing.assert_allclose(np.asarray(stability.p_crit_paper(p)), 4.5 * p, rtol=1e-15)
    assert stability.PCRIT_RATIO_PAPER == 4.5


def test_kepler16b_is_outside_both_critical_orbits(kepler16):
    # Kepler-16b (228.8 d) is dynamically stable (Doyle et al. 2011) but close to the limit:
    # both criteria must put P_crit below its period and within a factor 1.3 of it.
    p_bin, p_pl = kepler16["p_bin"], kepler16["p_planet"]
    mu = float(orbits.fractional_mass(kepler16["m1"], kepler16["m2"]))
    p_hw = p_bin * float(stability.holman_wiegert_period_ratio(kepler16["e_bin"], mu))
    p_rule = float(stability.p_crit_paper(p_bin))
    for p_crit in (p_hw, p_rule):
        assert p_crit < p_pl < 1.3 * p_crit
