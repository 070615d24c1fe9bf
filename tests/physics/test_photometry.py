"""Main-sequence photometry of gaiacbp.physics.photometry (science.md §5)."""

import numpy as np
import pytest

from gaiacbp.physics import photometry as ph


def hm93_log_mass(mv, piece):
    """Henry & McCarthy (1993) log M(M_V), written out from science.md §5 (plain numpy)."""
    mv = np.asarray(mv, dtype=float)
    if piece == "high":  # 0.50–2.0 M☉
        return 0.002456 * mv**2 - 0.09711 * mv + 0.4365
    if piece == "mid":  # 0.18–0.50 M☉
        return -0.1681 * mv + 1.4217
    return 0.005257 * mv**2 - 0.2351 * mv + 1.4124  # 0.08–0.18 M☉


# --- Henry & McCarthy (1993) ---------------------------------------------------------------

@pytest.mark.parametrize(
    ("mass", "piece", "mv_range"),
    [(1.0, "high", (1.45, 10.25)), (0.3, "mid", (10.25, 12.89)), (0.12, "low", (12.89, 17.59))],
)
def test_abs_vmag_inverts_henry_mccarthy(mass, piece, mv_range):
    mv = float(ph.abs_vmag(mass))
    # the returned M_V lies in the published M_V range of the piece (catches the wrong root)
    assert mv_range[0] < mv < mv_range[1]
    # forward evaluation reproduces log M; 1e-12 dex is float64 round-off of a quadratic root
    assert hm93_log_mass(mv, piece) == pytest.approx(np.log10(mass), abs=1e-12)


@pytest.mark.parametrize("boundary", ph.HM93_MASS_BREAKS)
def test_abs_vmag_continuous_at_range_boundaries(boundary):
    # Pieces switch where they cross, so M_V is continuous: the jump across each break is below
    # 1e-8 mag (|dM_V/dM| < 30 mag/M☉ over eps = 1e-10 M☉ on either side).
    eps = 1e-10
    jump = abs(float(ph.abs_vmag(boundary + eps)) - float(ph.abs_vmag(boundary - eps)))
    assert jump < 1e-8


def test_abs_vmag_breaks_near_published_range_limits():
    # the crossing points lie within 0.01 mag / 0.001 M☉ of the published 10.25 / 12.89 mag and
    # 0.50 / 0.18 M☉ limits (the size of the published mismatch, 0.006 and 0.004 mag)
    assert ph.HM93_MV_BREAKS[0] == pytest.approx(10.25, abs=0.01)
    assert ph.HM93_MV_BREAKS[1] == pytest.approx(12.89, abs=0.01)
    assert ph.HM93_MASS_BREAKS[0] == pytest.approx(0.18, abs=1e-3)
    assert ph.HM93_MASS_BREAKS[1] == pytest.approx(0.50, abs=1e-3)


@pytest.mark.parametrize(
    ("lo", "hi"), [(0.08, 0.18), (0.18, 0.50), (0.50, 2.0)]
)
def test_abs_vmag_decreases_with_mass_within_each_range(lo, hi):
    m = np.linspace(lo, hi, 400, endpoint=False)
    assert np.all(np.diff(np.asarray(ph.abs_vmag(m))) < 0)


def test_abs_vmag_decreases_with_mass_on_grid():
    # on a 0.08–2.0 grid (geometric, 300 nodes: spacing ≥ 1% in mass) brighter with mass everywhere
    m = np.geomspace(0.08, 2.0, 300)
    assert np.all(np.diff(np.asarray(ph.abs_vmag(m))) < 0)
    # end points of the published M_V ranges (printed to 2 decimals: abs 0.01)
    assert float(ph.abs_vmag(2.0)) == pytest.approx(1.45, abs=0.01)
    assert float(ph.abs_vmag(0.08)) == pytest.approx(17.59, abs=0.01)


def test_abs_vmag_monotonic_on_fine_grid_across_050():
    m = np.linspace(0.495, 0.505, 201)
    assert np.all(np.diff(np.asarray(ph.abs_vmag(m))) < 0)


def test_abs_vmag_clips_to_domain():
    assert float(ph.abs_vmag(0.05)) == float(ph.abs_vmag(0.08))
    assert float(ph.abs_vmag(3.0)) == float(ph.abs_vmag(2.0))


# --- Pecaut & Mamajek (2013) colours -------------------------------------------------------

PM13 = [(1.41, 0.449), (1.21, 0.579), (1.00, 0.713), (0.86, 0.853), (0.76, 1.030),
        (0.70, 1.272), (0.585, 1.766), (0.45, 2.173), (0.36, 2.420), (0.24, 2.831),
        (0.155, 3.278), (0.09, 4.50)]  # science.md §5, an independent copy


@pytest.mark.parametrize(("mass", "vi"), PM13)
def test_vi_colour_reproduces_nodes(mass, vi):
    # interpolation at a node returns the node (log10 round-off only: 1e-12)
    assert float(ph.vi_colour(mass)) == pytest.approx(vi, abs=1e-12)


@pytest.mark.parametrize(("mass", "vi"), PM13)
def test_vi_colour_continuous_at_nodes(mass, vi):
    # the steepest segment has |d(V−I)/dlogM| ≈ 10 mag/dex, so ±1e-9 M☉ moves V−I < 1e-7 mag
    for m in (mass - 1e-9, mass + 1e-9):
        assert float(ph.vi_colour(m)) == pytest.approx(vi, abs=1e-7)


def test_vi_colour_continuous_and_redder_with_lower_mass():
    m = np.geomspace(0.09, 1.41, 2001)  # step 0.14% in mass
    vi = np.asarray(ph.vi_colour(m))
    assert np.all(np.diff(vi) < 0)
    # a continuous piecewise-linear curve with slope ≤ 20 mag/dex moves < 0.015 mag per step
    assert np.max(np.abs(np.diff(vi))) < 0.015


def test_vi_colour_interpolates_linearly_in_log_mass():
    m = np.sqrt(1.00 * 0.86)  # log-midpoint of two nodes
    assert float(ph.vi_colour(m)) == pytest.approx(0.5 * (0.713 + 0.853), abs=1e-12)


# --- Jordi et al. (2010) -------------------------------------------------------------------

@pytest.mark.parametrize(
    ("x", "expected"),
    # hand-evaluated G − V = −0.0257 − 0.0924 x − 0.1623 x² + 0.0090 x³
    [(0.0, -0.0257), (1.0, -0.2714), (2.0, -0.7877), (0.5, -0.11135)],
)
def test_jordi_g_minus_v(x, expected):
    assert float(ph.g_minus_v(x)) == pytest.approx(expected, abs=1e-12)


# --- combined light and β ------------------------------------------------------------------

@pytest.mark.parametrize("m", [-1.0, 5.0, 12.3])
def test_add_equal_magnitudes(m):
    assert float(ph.add_magnitudes(m, m)) == pytest.approx(m - 2.5 * np.log10(2.0), abs=1e-12)


@pytest.mark.parametrize(("m1", "m2"), [(5.0, 7.5), (12.0, 4.0), (3.3, 3.31)])
def test_add_magnitudes_symmetric_and_flux_additive(m1, m2):
    a, b = float(ph.add_magnitudes(m1, m2)), float(ph.add_magnitudes(m2, m1))
    assert a == b
    flux = 10 ** (-0.4 * m1) + 10 ** (-0.4 * m2)
    assert a == pytest.approx(-2.5 * np.log10(flux), abs=1e-12)
    assert a < min(m1, m2)


def test_flux_ratio_from_delta_mag():
    assert float(ph.flux_ratio_from_delta_mag(0.0)) == 0.5
    # ΔG = 10 mag: β = 1/(1 + 10^4) ≈ 1e-4
    assert float(ph.flux_ratio_from_delta_mag(10.0)) == pytest.approx(1 / (1 + 1e4), rel=1e-13)
    assert float(ph.flux_ratio_from_delta_mag(20.0)) < 1e-8
    # swapping the components: β(−ΔG) = 1 − β(ΔG)
    for dg in (0.3, 2.0, 5.0):
        total = float(ph.flux_ratio_from_delta_mag(dg)) + float(ph.flux_ratio_from_delta_mag(-dg))
        assert total == pytest.approx(1.0, abs=1e-15)


def test_distance_modulus():
    assert float(ph.distance_modulus(10.0)) == 0.0
    assert float(ph.distance_modulus(100.0)) == pytest.approx(5.0, abs=1e-14)


def test_binary_photometry_solar_plus_half_solar():
    out = ph.binary_photometry(1.0, 0.5)
    beta, g = float(out["beta"]), float(out["G"])
    _, _, g1 = ph.star_photometry(1.0)
    _, _, g2 = ph.star_photometry(0.5)
    assert 0.0 < beta < 0.5
    assert g < float(g1)  # the system is brighter than its primary
    assert float(out["delta_g"]) == pytest.approx(float(g2) - float(g1), abs=1e-14)
    assert beta == pytest.approx(float(ph.flux_ratio_from_delta_mag(out["delta_g"])), rel=1e-14)
    # the system G is the flux sum of the components (float64 round-off)
    assert g == pytest.approx(-2.5 * np.log10(10 ** (-0.4 * g1) + 10 ** (-0.4 * g2)), abs=1e-12)
    # the system colour lies between the components' colours
    vi1, vi2 = float(ph.vi_colour(1.0)), float(ph.vi_colour(0.5))
    assert vi1 < float(out["VI"]) < vi2


def test_binary_photometry_twins():
    out = ph.binary_photometry(0.8, 0.8)
    assert float(out["beta"]) == 0.5
    mv = float(ph.abs_vmag(0.8))
    assert float(out["V"]) == pytest.approx(mv - 2.5 * np.log10(2.0), abs=1e-12)
