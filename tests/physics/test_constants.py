"""Constants of gaiacbp.physics.constants against astropy (science.md §2)."""

import astropy.constants as c
import astropy.units as u
import numpy as np
import pytest

from gaiacbp.physics import constants

# The constants are stored as printed floats of the astropy expressions; recomputing them must
# agree to float64 round-off. 1e-12 relative leaves room for last-digit differences between
# evaluation orders while catching any change of constant, unit or year length (the smallest
# plausible error, e.g. 365.2422 d instead of 365.25 d, is ~1e-4 in KEPLER_AU).
RTOL = 1e-12


def test_mjup_in_msun_matches_astropy():
    expected = (c.M_jup / c.M_sun).decompose().value
    assert constants.MJUP_IN_MSUN == pytest.approx(expected, rel=RTOL)


def test_kepler_au_matches_astropy():
    expected = (
        (c.G * c.M_sun * (365.25 * u.day) ** 2 / (4 * np.pi**2)) ** (1 / 3) / c.au
    ).decompose().value
    assert constants.KEPLER_AU == pytest.approx(expected, rel=RTOL)
    # a 1 M☉, 1 Julian-year orbit is 1 au to the 1e-5 level (G M☉ and au are not defined
    # consistently with a 365.25 d year; the residual 1.26e-5 is physical, not a bug)
    assert abs(constants.KEPLER_AU - 1.0) < 2e-5


def test_year_and_angle_units_match_astropy():
    # exact unit definitions: any mismatch is a wrong constant, so compare with rel 1e-15
    assert constants.DAYS_PER_YEAR == pytest.approx(u.yr.to(u.day), rel=1e-15)
    assert constants.UAS_PER_MAS == pytest.approx(u.mas.to(u.uas), rel=1e-15)
