"""Gaia single-measurement precision models and mission configurations (science.md §3)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from gaiacbp.physics import precision
from gaiacbp.physics.precision import get_mission, sigma_m

# Holl et al. (2023) Fig. 3 "EDR3 adjusted" per-CCD σ_AL [mas], copied from science.md §3 (an
# independent copy of the table: the test fails if the module's table drifts from the document)
HOLL_G = [4, 5, 6, 7, 8.2, 8.4, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
HOLL_CCD_MAS = [.40, .35, .15, .17, .23, .13, .13, .135, .125, .13, .15, .23, .36, .63, 1.05,
                2.05, 4.1]


def paper2015_reference(g, vi=None):
    """Plain-numpy σ_m [µas] of science.md §3 (the paper2015 formula, written out again)."""
    g = np.asarray(g, dtype=float)
    z = np.maximum(10 ** (0.4 * (12 - 15)), 10 ** (0.4 * (g - 15)))
    c = 1.0 if vi is None else 0.986 + (1 - 0.986) * np.asarray(vi, dtype=float)
    return 4.2396 * np.sqrt(9.3 + 658.1 * z + 4.568 * z**2) * c


# --- paper2015 -----------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("g", "printed", "tol"),
    [
        # science.md prints 30.23 (2 decimals) for the floor: abs 0.005 is its rounding interval
        (12.0, 30.23, 0.005),
        # "≈70" (ours 69.92): the printed integer's rounding interval
        (14.0, 70.0, 0.5),
        (14.0, 69.92, 0.005),
        # "≈174" (ours 174.35)
        (16.0, 174.0, 0.5),
        (16.0, 174.35, 0.005),
    ],
)
def test_paper2015_printed_values(g, printed, tol):
    assert abs(float(sigma_m(g)) - printed) <= tol


def test_paper2015_matches_reference_formula():
    # same formula, same float64 operations up to ordering: 1e-12 relative is round-off
    g = np.linspace(5.0, 21.0, 33)
    np.testing.assert_allclose(np.asarray(sigma_m(g)), paper2015_reference(g), rtol=1e-12)
    vi = np.linspace(0.3, 3.0, 33)
    np.testing.assert_allclose(
        np.asarray(sigma_m(g, vi)), paper2015_reference(g, vi), rtol=1e-12
    )


def test_paper2015_bright_floor_is_constant():
    # the floor gates z at G = 12: every brighter star gets exactly the G = 12 value
    floor = float(sigma_m(12.0))
    bright = np.asarray(sigma_m(jnp.array([3.0, 6.0, 9.0, 11.0, 11.999])))
    np.testing.assert_allclose(bright, floor, rtol=1e-15)
    # and just fainter than the floor the precision degrades
    assert float(sigma_m(12.01)) > floor


@pytest.mark.parametrize("vi", [0.0, 0.7, 1.0, 2.5])
@pytest.mark.parametrize("g", [10.0, 14.0, 18.0])
def test_paper2015_colour_term_multiplies(g, vi):
    # c(V−I) = 0.986 + 0.014 (V−I) multiplies the colourless value; c(1) = 1 exactly
    ratio = float(sigma_m(g, vi)) / float(sigma_m(g))
    assert ratio == pytest.approx(0.986 + 0.014 * vi, rel=1e-13)
    assert float(precision.colour_factor(vi)) == pytest.approx(0.986 + 0.014 * vi, rel=1e-15)
    assert float(precision.colour_factor(None)) == 1.0


def test_paper2015_monotonic_faintward():
    g = np.linspace(12.0, 21.0, 901)[1:]  # strictly above the floor
    assert np.all(np.diff(np.asarray(sigma_m(g))) > 0)


def test_scale_multiplies():
    assert float(sigma_m(15.0, scale=2.0)) == pytest.approx(2.0 * float(sigma_m(15.0)), rel=1e-15)


@pytest.mark.parametrize("vi", [None, 1.2])
def test_paper2015_gradient_wrt_g(vi):
    # forward- and reverse-mode up to 2nd order against finite differences at G = 14 (away from
    # the floor kink at G = 12); check_grads's float64 default tolerances apply
    check_grads(lambda g: sigma_m(g, vi), (14.0,), order=2, modes=("fwd", "rev"))
    # the analytic derivative: dσ/dG = σ · ln10 · 0.4 z (658.1 + 2·4.568 z) / (2 (9.3 + …))
    z = 10 ** (0.4 * (14.0 - 15.0))
    poly = 9.3 + 658.1 * z + 4.568 * z**2
    c = 1.0 if vi is None else 0.986 + 0.014 * vi
    expected = 4.2396 * c * (658.1 + 2 * 4.568 * z) * 0.4 * np.log(10) * z / (2 * np.sqrt(poly))
    assert float(jax.grad(lambda g: sigma_m(g, vi))(14.0)) == pytest.approx(expected, rel=1e-12)


# --- dr3_empirical -------------------------------------------------------------------------

def test_dr3_empirical_at_table_nodes():
    # per transit = per-CCD / √8, mas → µas; exact arithmetic on the nodes, rtol 1e-13
    got = np.asarray(sigma_m(np.array(HOLL_G, dtype=float), model="dr3_empirical"))
    expected = np.array(HOLL_CCD_MAS) / np.sqrt(8.0) * 1000.0
    np.testing.assert_allclose(got, expected, rtol=1e-13)


@pytest.mark.parametrize("i", range(len(HOLL_G) - 1))
def test_dr3_empirical_interpolates_linearly(i):
    # at a quarter of the way between nodes: linear interpolation of the per-CCD value
    g = HOLL_G[i] + 0.25 * (HOLL_G[i + 1] - HOLL_G[i])
    ccd = HOLL_CCD_MAS[i] + 0.25 * (HOLL_CCD_MAS[i + 1] - HOLL_CCD_MAS[i])
    got = float(sigma_m(g, model="dr3_empirical"))
    assert got == pytest.approx(ccd / np.sqrt(8.0) * 1000.0, rel=1e-12)
    # and it lies between the neighbouring node values
    lo, hi = sorted(HOLL_CCD_MAS[i:i + 2])
    assert lo * 1000 / np.sqrt(8) - 1e-9 <= got <= hi * 1000 / np.sqrt(8) + 1e-9


def test_dr3_empirical_held_constant_outside_table():
    first, last = HOLL_CCD_MAS[0], HOLL_CCD_MAS[-1]
    assert float(sigma_m(2.0, model="dr3_empirical")) == pytest.approx(
        first * 1000 / np.sqrt(8), rel=1e-13
    )
    assert float(sigma_m(21.0, model="dr3_empirical")) == pytest.approx(
        last * 1000 / np.sqrt(8), rel=1e-13
    )


def test_dr3_empirical_ignores_colour():
    assert float(sigma_m(15.0, 2.0, model="dr3_empirical")) == float(
        sigma_m(15.0, model="dr3_empirical")
    )


# --- perryman2014 --------------------------------------------------------------------------

@pytest.mark.parametrize("g", [6.0, 10.0, 12.0])
def test_perryman2014_bright_value(g):
    # science.md prints 34.2 µas at G ≤ 12 (1 decimal: abs 0.05 is its rounding interval)
    assert abs(float(sigma_m(g, model="perryman2014")) - 34.2) <= 0.05


def test_perryman2014_reference_formula():
    g = np.linspace(8.0, 20.0, 25)
    z = 10 ** (0.4 * (np.maximum(g, 12.0) - 15.0))
    ref = np.sqrt((53000 * z + 310 * z**2) / 9 + 20.0**2 + 20.0**2)
    np.testing.assert_allclose(np.asarray(sigma_m(g, model="perryman2014")), ref, rtol=1e-12)


# --- model selection and missions ----------------------------------------------------------

def test_unknown_model_raises_naming_choices():
    with pytest.raises(ValueError, match="gaia_dr9") as info:
        sigma_m(14.0, model="gaia_dr9")
    for name in ("paper2015", "dr3_empirical", "perryman2014"):
        assert name in str(info.value)


@pytest.mark.parametrize(
    ("name", "duration_yr", "n_meas"),
    [("nominal", 5.0, 70), ("dr4", 5.5, 77), ("dr5", 10.5, 147)],
)
def test_missions(name, duration_yr, n_meas):
    mission = get_mission(name)
    assert mission.name == name
    assert mission.duration_yr == duration_yr
    assert mission.n_meas == n_meas
    assert mission.duration_day == pytest.approx(duration_yr * 365.25, rel=1e-15)


def test_scaled_n_meas_is_70_per_5yr():
    assert precision.scaled_n_meas(5.0) == 70
    assert precision.scaled_n_meas(10.0) == 140
    assert precision.scaled_n_meas(2.5) == 35


def test_get_mission_unknown_raises_naming_choices():
    with pytest.raises(ValueError, match="dr7") as info:
        get_mission("dr7")
    for name in ("nominal", "dr4", "dr5"):
        assert name in str(info.value)
