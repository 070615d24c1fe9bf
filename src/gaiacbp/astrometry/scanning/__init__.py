"""Gaia's scanning law: when, at which scan angle and with which parallax factor a source is seen.

* ``law.py``: the law's geometry and constants (heliotropic angles, the nominal Sun, the
  precession constant), its segments (:class:`Segment`, :class:`ScanningLaw`, the law as flown
  :data:`GAIA_LAW`, :func:`nominal_law`, :func:`get_law`), the mission windows
  (:data:`WINDOWS`, :func:`get_window`) and the integration of its phases;
* ``track.py``: the law precomputed over a window (:class:`Track`, :func:`scan_track`), Gaia's
  barycentric position and its attitude (:func:`attitude`);
* ``crossings.py``: the field-of-view transits of sources (:class:`Transits`,
  :func:`transits`, :func:`scan_epochs`, :func:`split_transits`) and the DR4 fraction of lost
  transits (:data:`DR4_LOSS_FRACTION`);
* ``phases.py``: a segment's phases fitted to real transits (:func:`fit_phases`).
"""

from ..epochs import REFERENCE_EPOCH_JD
from .crossings import (
    DR4_LOSS_FRACTION,
    Transits,
    scan_epochs,
    split_transits,
    transits,
    unit_vectors,
)
from .law import (
    AU_LIGHT_TIME_S,
    BASIC_ANGLE_DEG,
    DR4_END_JD,
    DR5_END_JD,
    FOV_AC_WIDTH_DEG,
    GAIA_LAW,
    GAIA_SPIN_RATE_ARCSEC_S,
    J2000_JD,
    L2_DISTANCE_FACTOR,
    MISSION_START_JD,
    OBLIQUITY_J2000_ARCSEC,
    PRECESSION_LOOPS_PER_YEAR,
    PRECESSION_S,
    SOLAR_ASPECT_ANGLE_DEG,
    SPIN_PERIOD_DAYS,
    SPIN_RATE_ARCSEC_S,
    WINDOWS,
    ScanningLaw,
    Segment,
    get_law,
    get_window,
    nominal_law,
    precession_constant,
    resolve_law,
    sun_longitude,
)
from .phases import PhaseFit, fit_phases
from .track import Track, attitude, gaia_barycentric_position, scan_track

__all__ = [
    "AU_LIGHT_TIME_S",
    "BASIC_ANGLE_DEG",
    "DR4_END_JD",
    "DR4_LOSS_FRACTION",
    "DR5_END_JD",
    "FOV_AC_WIDTH_DEG",
    "GAIA_LAW",
    "GAIA_SPIN_RATE_ARCSEC_S",
    "J2000_JD",
    "L2_DISTANCE_FACTOR",
    "MISSION_START_JD",
    "OBLIQUITY_J2000_ARCSEC",
    "PRECESSION_LOOPS_PER_YEAR",
    "PRECESSION_S",
    "REFERENCE_EPOCH_JD",
    "SOLAR_ASPECT_ANGLE_DEG",
    "SPIN_PERIOD_DAYS",
    "SPIN_RATE_ARCSEC_S",
    "WINDOWS",
    "PhaseFit",
    "ScanningLaw",
    "Segment",
    "Track",
    "Transits",
    "attitude",
    "fit_phases",
    "gaia_barycentric_position",
    "get_law",
    "get_window",
    "nominal_law",
    "precession_constant",
    "resolve_law",
    "scan_epochs",
    "scan_track",
    "split_transits",
    "sun_longitude",
    "transits",
    "unit_vectors",
]
