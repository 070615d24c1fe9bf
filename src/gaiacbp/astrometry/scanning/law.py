"""Gaia's scanning law: its geometry, its segments as flown and the phases it gives at any time.

Attitude
--------
Gaia's attitude in heliotropic angles (Lindegren et al. 2012, A&A 538, A78, Sect. 3.3 and
App. A; Gaia Collaboration, Prusti et al. 2016, A&A 595, A1, Sect. 5.2; de Bruijne et al. 2010,
EAS 45, 331). With ``s`` the direction of the nominal Sun (ecliptic longitude λ☉, latitude 0),
``k`` the north ecliptic pole and ``e = k × s``::

    z  = cos ξ s + sin ξ (cos ν e + sin ν k)          spin axis
    u₁ = sin ν e − cos ν k,   u₂ = z × u₁            (so that sin ξ cos ν = k·(s × z))
    x  = sin Ω u₁ − cos Ω u₂,  y = z × x

ξ = 45° is the solar aspect angle, ν the precession (revolving) phase, Ω the spin phase; the
fields of view look along cos(Γ/2) x ± sin(Γ/2) y, preceding (+, ``fov`` 1) and following
(−, ``fov`` 2), Γ = 106.5° the basic angle. The nominal scanning law moves the spin axis at the
constant speed S λ̇☉ relative to the Sun and spins at a constant inertial rate ω about z::

    dν/dλ☉ = (√(S² − cos²ν) + cos ξ sin ν) / sin ξ        (reversed precession: the other root,
                                                          (cos ξ sin ν − √(S² − cos²ν)) / sin ξ)
    dΩ/dt  = ω − cos ξ dν/dt − sin ξ sin ν dλ☉/dt,

with S = 4.2207 from K = 5.8 precession loops per year of λ☉; the commanded spin rate is
59.9641857803″/s (period 6.004 h), the real one 59.96050″/s (below). During the
ecliptic-poles scanning law (EPSL) ν stays at 180° (the spin axis in the ecliptic).

Numerics: ν and ∫ sin ν dλ☉ are integrated with RK4 in λ☉ on a grid of 0.99 spin periods per
step, once per law and window (:func:`.track.scan_track`, cached), and cubic-Hermite
interpolated between grid points (:func:`_segment_grid`, :func:`_phases_at`).

The real scanning law
---------------------
The nominal law fixes neither the phases nor the mission's changes of law. :data:`GAIA_LAW`
is the scanning law as flown to the end of DR4, fitted (:func:`.phases.fit_phases`) to the real
transits of the 12 sources of the DR4 pre-release (``tests/data/README.md``;
``notebooks/05-epoch-astrometry.ipynb``, section 1): segments 3–5 and the spin rate on the 6
sources of even rank in source_id, validated on the other 6 (84–93 % of their real transits
predicted to ~1 s); the short segments 1–2 (41 transits) on all 12.

1. EPSL from the start of science operations, 2014-07-25T10:31:26 TCB, ν = 180°;
2. the nominal law from ν = 180° at 2014-08-23.05 (the end of the EPSL, fitted);
3. new precession and spin phases after a data-free month (none of the 12 sources has a
   transit between 2014-09-15 and 2014-10-05; the switch is put at 2014-09-25.0);
4. a step of the spin phase (−82°, ν unchanged) between 2017-02-08 and 2017-02-13, put at
   2017-02-10.5;
5. reversed precession from 2019-07-22.0, between the last forward transit (07-16) and the
   first reversed one (07-28): the scanning "in reverse" that followed the eclipse-avoidance
   manoeuvre of 2019-07-16 at the start of the mission extension (ESA; for about a year, to
   break a degeneracy of the calibration).

The spin phase each real transit implies drifts by −0.0885°/day against the commanded rate,
the same under forward and reversed precession; fitted, the spin rate is 59.96050″/s (6.1e-5
slower; residuals 1 s rms over 5 yr). After DR4's end the phases are extrapolated: DR5-window
transits are statistically representative, not a prediction of individual transits.
Individual transits: ~10 % of the real ones fall up to 0.13° outside the model's field edge (the
real precession phase departs from the nominal law by ~0.1° at times), balanced by as many
predicted ones missing — counts, ψ and f_AL distributions and time sampling are unaffected.

:func:`nominal_law` gives the textbook law as one segment from the mission start, with the
phases of segment 3 carried back.

Where the law is used: the precomputed track, Gaia's position and attitude (:mod:`.track`), the
transits it gives (:mod:`.crossings`), and the fit of its phases to real transits
(:mod:`.phases`).
"""

from functools import lru_cache
from typing import NamedTuple

import numpy as np

# --- mission constants ---------------------------------------------------------------------------
# Inertial spin rate about the SRS z axis [arcsec/s]: GPDB :Satellite:SCANRATE, the rate quoted
# for the commanded scanning law (ESA, "Gaia scanning law pointings"; Gaia EDR3 documentation
# Sect. 13.4.1, commanded_scan_law). Spin period 360*3600/59.9641857803 s = 6.0036 h.
SPIN_RATE_ARCSEC_S: float = 59.9641857803
# Solar aspect angle ξ [deg]: Gaia Collaboration, Prusti et al. 2016, Sect. 5.2 (GPDB
# :Satellite:SOLARASPECTANGLE_NOMINAL).
SOLAR_ASPECT_ANGLE_DEG: float = 45.0
# Basic angle Γ between the fields of view [deg]: Prusti et al. 2016, Sect. 3.2 (GPDB
# :Satellite:BASICANGLE_DEGREE); stars transit the preceding field (FoV1) first.
BASIC_ANGLE_DEG: float = 106.5
# Precession loops of the spin axis about the Sun per year of solar longitude, K = 5.8
# (Prusti et al. 2016, Sect. 5.2: "5.8 revolutions per year", period ~63 d; GPDB
# :Satellite:SPINAXIS_NUMBEROFLOOPSPERYEAR). S follows from K (:func:`precession_constant`).
PRECESSION_LOOPS_PER_YEAR: float = 5.8
# Across-scan width of one field of view incl. the gaps between CCDs [deg]: GPDB
# :Satellite:FOV_AC (as cloned in Gaia Sky, gaiasky.util.gaia.Satellite).
FOV_AC_WIDTH_DEG: float = 0.69079
# Obliquity of the J2000 ecliptic [arcsec] (IAU 1976, Lieske et al. 1977); the nominal Sun is
# defined in the ecliptic of J2000.
OBLIQUITY_J2000_ARCSEC: float = 84381.448
# Gaia's heliocentric distance over the Earth's: L2 lies ~1.5e6 km beyond the Earth,
# 1 + 1.5e6 km / 1.496e8 km = 1.010 (Prusti et al. 2016, Sect. 5.1).
L2_DISTANCE_FACTOR: float = 1.01
# Light time for 1 au [s]: (astropy.units.au / astropy.constants.c).to(u.s) (IAU 2012 au).
AU_LIGHT_TIME_S: float = 499.0047838361564

# --- times (Julian dates, TCB) -------------------------------------------------------------------
# astropy.time.Time('2014-07-25T10:31:26', scale='tcb').jd: start of science operations, the
# first time of the commanded scanning law (Gaia EDR3 documentation, Sect. 13.4.1).
MISSION_START_JD: float = 2456863.9384953706
# Time('2020-01-20T22:01:30', scale='tcb').jd: end of the DR4 data (Gaia DR4; the `scanninglaw`
# package's DR4 epoch, Boubert & Everall 2020 ff.).
DR4_END_JD: float = 2458869.417708333
# Time('2025-01-15T00:00:00', scale='tcb').jd: end of observations, the DR5 data.
DR5_END_JD: float = 2460690.5
# Time('J2000', scale='tt').jd: the zero point of the nominal-Sun formula (days from J2000.0).
J2000_JD: float = 2451545.0

WINDOWS: dict[str, tuple[float, float]] = {
    "nominal": (MISSION_START_JD, MISSION_START_JD + 5.0 * 365.25),  # 5 years (Prusti 2016)
    "dr4": (MISSION_START_JD, DR4_END_JD),  # 66 months
    "dr5": (MISSION_START_JD, DR5_END_JD),
}

_D2R = np.pi / 180.0
_XI = SOLAR_ASPECT_ANGLE_DEG * _D2R
_GAMMA = BASIC_ANGLE_DEG * _D2R
_ARCSEC_S_TO_RAD_DAY = _D2R / 3600.0 * 86400.0
# The commanded spin period, 6.0036 h [days].
SPIN_PERIOD_DAYS: float = 2.0 * np.pi / (SPIN_RATE_ARCSEC_S * _ARCSEC_S_TO_RAD_DAY)
# The grid step of the track: 0.99 spin periods, so that every crossing has a grid point
# nearer to it than half a period for any law whose spin rate is within 1 % of the commanded
_GRID_STEP = 0.99 * SPIN_PERIOD_DAYS
_EPS = OBLIQUITY_J2000_ARCSEC / 3600.0 * _D2R
_SIN_HALF_WIDTH = np.sin(0.5 * FOV_AC_WIDTH_DEG * _D2R)
_FOV_PHI = {1: 0.5 * _GAMMA, 2: -0.5 * _GAMMA}  # field azimuths in the SRS (preceding, following)
_KINDS = ("epsl", "nsl", "nsl_reversed")


def precession_constant(loops_per_year: float = PRECESSION_LOOPS_PER_YEAR,
                        xi: float = _XI) -> float:
    """S of the nominal law for K precession loops per revolution of λ☉.

    K = 2π / ∮ dλ☉/dν dν, i.e. the mean of sin ξ / (√(S² − cos²ν) + cos ξ sin ν) over ν is 1/K;
    solved by bisection. K = 5.8 gives S = 4.2207 (Lindegren et al. 2012 quote S ≈ 4.22).

    Parameters
    ----------
    loops_per_year : float
        K, precession loops of the spin axis about the Sun per revolution of λ☉.
    xi : float
        Solar aspect angle ξ [rad].

    Returns
    -------
    float
        S (dimensionless: the spin axis's speed relative to the Sun in units of λ̇☉).
    """
    nu = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)

    def mean_dlam(s):
        return np.mean(np.sin(xi) / (np.sqrt(s * s - np.cos(nu) ** 2) + np.cos(xi) * np.sin(nu)))

    lo, hi = 1.0 + 1e-9, 50.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mean_dlam(mid) > 1.0 / loops_per_year else (lo, mid)
    return 0.5 * (lo + hi)


PRECESSION_S: float = precession_constant()


def sun_longitude(jd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ecliptic longitude λ☉ [rad] of the nominal Sun and its rate [rad/day] at TCB Julian dates.

    The low-precision apparent solar longitude that defines the nominal Sun of the Gaia
    scanning law (F. Mignard, GAIA-CA-TN-OCA-FM-037; as implemented in Gaia Sky's ``NslSun``):
    equinox and ecliptic of J2000, aberration included, accurate to 0.005° in 1980–2020::

        λ = L₀ − κ + L₁ d + 2e sin M + (5/2) e² sin M cos M,   M = M₀ + M₁ d,

    L₀ = 280.4665°, L₁ = 0.98560903°/d, M₀ = 357.529°, M₁ = 0.98560020°/d, e = 0.01671,
    κ = 20.49122″ (aberration), d = days from J2000.0.

    Parameters
    ----------
    jd : array_like
        TCB Julian dates [d].

    Returns
    -------
    lon : numpy.ndarray
        λ☉ [rad], not wrapped.
    rate : numpy.ndarray
        dλ☉/dt [rad/day].
    """
    d = np.asarray(jd, dtype=np.float64) - J2000_JD
    e = 0.01671
    mean_lon = 280.4665 - 20.49122 / 3600.0 + 0.98560903 * d  # deg
    m = (357.529 + 0.98560020 * d) * _D2R
    lon = mean_lon * _D2R + 2.0 * e * np.sin(m) + 2.5 * e * e * np.sin(m) * np.cos(m)
    rate = 0.98560903 * _D2R + 0.98560020 * _D2R * (2.0 * e * np.cos(m)
                                                    + 2.5 * e * e * np.cos(2.0 * m))
    return lon, rate


def _dnu_dlam(nu, kind: str, s: float = PRECESSION_S):
    if kind == "epsl":
        return np.zeros_like(nu)
    root = np.sqrt(s * s - np.cos(nu) ** 2)
    sign = 1.0 if kind == "nsl" else -1.0
    return (sign * root + np.cos(_XI) * np.sin(nu)) / np.sin(_XI)


# --- laws ----------------------------------------------------------------------------------------


class Segment(NamedTuple):
    """One stretch of a scanning law: ``kind`` from ``start_jd`` (TCB) on, with the precession
    and spin phases ν₀, Ω₀ [rad] at ``start_jd``; ``None`` continues the previous segment's."""

    kind: str  # "epsl" (ν fixed), "nsl" (nominal precession) or "nsl_reversed"
    start_jd: float
    nu0: float | None
    omega0: float | None


class ScanningLaw(NamedTuple):
    """A piecewise scanning law: segments in time order, each running until the next starts,
    and the inertial spin rate [arcsec/s]."""

    name: str
    segments: tuple[Segment, ...]
    spin_rate_arcsec_s: float = SPIN_RATE_ARCSEC_S


# The inertial spin rate of the real mission [arcsec/s], fitted to the real transits (the
# spin phase each transit implies drifts by -0.0885 deg/day against the commanded rate, the
# same in the forward and the reversed precession; residuals 0.016 deg rms = 1 s of time over
# 2014-2020): 6.1e-5 slower than the commanded design value SPIN_RATE_ARCSEC_S.
GAIA_SPIN_RATE_ARCSEC_S: float = 59.96049951512327

# Phases of the real mission, fitted to the DR4 transits with `fit_phases` (notebooks/
# 05-epoch-astrometry.ipynb, section 1). Segments 3-5 and the spin rate: fitted to the 6
# sources of even rank in source_id (430 transits), validated on the other 6; the two short
# early segments (41 transits in all) are fitted to all 12 sources, with ν = 180° in the EPSL
# (spin axis in the ecliptic) and the switch to the NSL at the time that maximises the
# transits on the scan circle (2014-08-23.05). ν: most transits with |z·u| < sin(W/2), then
# least squares of z·u over them; Ω: fitted to the spin phase each transit implies (transit
# epoch = mean time of its AF CCDs). Other switches: middles of the data-free stretches.
GAIA_LAW = ScanningLaw("gaia", (
    Segment("epsl", MISSION_START_JD, np.pi, 4.6896419237203295),
    Segment("nsl", 2456892.55, None, 0.7361612689343188),  # ν continues the EPSL's 180°
    Segment("nsl", 2456922.5, 1.85136891236081, 3.9298641180905705),  # after 2014-09-15..10-05
    Segment("nsl", 2457794.0, None, 2.8515594072617976),  # spin-phase step 2017-02-08..02-13
    Segment("nsl_reversed", 2458686.5, 3.5775759007379766, 4.207408840475638),  # 2019-07-22
), GAIA_SPIN_RATE_ARCSEC_S)


def _omega_rate(law: ScanningLaw) -> float:
    return law.spin_rate_arcsec_s * _ARCSEC_S_TO_RAD_DAY


@lru_cache(maxsize=16)
def resolve_law(law: ScanningLaw) -> ScanningLaw:
    """``law`` with every ``None`` phase replaced by the previous segment's phase at the switch.

    Parameters
    ----------
    law : ScanningLaw
        Segments in time order (the first with both phases), spin rate within 1 % of
        :data:`SPIN_RATE_ARCSEC_S`.

    Returns
    -------
    ScanningLaw
        The same law with every phase given, in [0, 2π) [rad] after the first segment (cached).

    Raises
    ------
    ValueError
        If a segment's kind is unknown, the starts do not increase, the first segment lacks a
        phase or the spin rate is not within 1 % of Gaia's.
    """
    segs = list(law.segments)
    if not segs:
        raise ValueError(f"scanning law {law.name!r} has no segments")
    for seg in segs:
        if seg.kind not in _KINDS:
            raise ValueError(f"scanning law {law.name!r}: unknown segment kind {seg.kind!r}, "
                             f"expected one of {_KINDS}")
    starts = [seg.start_jd for seg in segs]
    if any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
        raise ValueError(f"scanning law {law.name!r}: segment starts must increase")
    if segs[0].nu0 is None or segs[0].omega0 is None:
        raise ValueError(f"scanning law {law.name!r}: the first segment needs both phases")
    if not abs(law.spin_rate_arcsec_s / SPIN_RATE_ARCSEC_S - 1.0) < 0.01:
        raise ValueError(f"scanning law {law.name!r}: spin rate {law.spin_rate_arcsec_s}″/s is "
                         f"not within 1 % of Gaia's {SPIN_RATE_ARCSEC_S}″/s")
    rate = _omega_rate(law)
    out = [Segment(segs[0].kind, float(segs[0].start_jd), float(segs[0].nu0),
                   float(segs[0].omega0))]
    for seg in segs[1:]:
        prev = out[-1]
        nu0, omega0 = seg.nu0, seg.omega0
        if nu0 is None or omega0 is None:
            g = _segment_grid(prev, prev.start_jd, seg.start_jd)
            nu_end, om_end = _phases_at(g, prev, np.array([seg.start_jd]), rate)
            nu0 = float(nu_end[0]) if nu0 is None else nu0
            omega0 = float(om_end[0]) if omega0 is None else omega0
        out.append(Segment(seg.kind, float(seg.start_jd), float(nu0) % (2 * np.pi),
                           float(omega0) % (2 * np.pi)))
    return ScanningLaw(law.name, tuple(out), float(law.spin_rate_arcsec_s))


def nominal_law(nu0: float | None = None, omega0: float | None = None,
                start_jd: float = MISSION_START_JD,
                spin_rate_arcsec_s: float = GAIA_SPIN_RATE_ARCSEC_S) -> ScanningLaw:
    """The textbook nominal law as one segment from ``start_jd``.

    By default its phases are those of segment 3 of :data:`GAIA_LAW` (2014-09-25 to
    2017-02-10) carried back to ``start_jd``, so that the two laws agree over that stretch.

    Parameters
    ----------
    nu0, omega0 : float, optional
        Precession and spin phases ν₀, Ω₀ [rad] at ``start_jd``; default carried back from
        :data:`GAIA_LAW` (each one that is not given).
    start_jd : float
        Start of the segment, TCB Julian date; default :data:`MISSION_START_JD`.
    spin_rate_arcsec_s : float
        Inertial spin rate [arcsec/s]; default :data:`GAIA_SPIN_RATE_ARCSEC_S`.

    Returns
    -------
    ScanningLaw
        ``"nominal"``: one ``"nsl"`` segment.
    """
    gaia = resolve_law(GAIA_LAW)
    main = gaia.segments[2]
    if nu0 is None or omega0 is None:
        g = _segment_grid(main, start_jd, main.start_jd)
        back_nu, back_om = _phases_at(g, main, np.array([start_jd]), _omega_rate(gaia))
        nu0 = float(back_nu[0]) if nu0 is None else nu0
        omega0 = float(back_om[0]) if omega0 is None else omega0
    return ScanningLaw("nominal", (Segment("nsl", float(start_jd), float(nu0), float(omega0)),),
                       float(spin_rate_arcsec_s))


def get_law(law: "str | ScanningLaw") -> ScanningLaw:
    """``"gaia"`` (:data:`GAIA_LAW`), ``"nominal"`` or a :class:`ScanningLaw`, resolved.

    Parameters
    ----------
    law : str or ScanningLaw
        ``"gaia"``, ``"nominal"`` (:func:`nominal_law` with its defaults) or a law.

    Returns
    -------
    ScanningLaw
        The law with every phase given (:func:`resolve_law`).
    """
    if isinstance(law, ScanningLaw):
        return resolve_law(law)
    if law == "gaia":
        return resolve_law(GAIA_LAW)
    if law == "nominal":
        return _nominal_cached()
    raise ValueError(f"unknown scanning law {law!r}: expected 'gaia', 'nominal' or a ScanningLaw")


@lru_cache(maxsize=1)
def _nominal_cached() -> ScanningLaw:
    return resolve_law(nominal_law())


def get_window(window: "str | tuple[float, float]") -> tuple[float, float]:
    """``"nominal"``, ``"dr4"``, ``"dr5"`` or (start, end) TCB Julian dates.

    Parameters
    ----------
    window : str or (float, float)
        A name of :data:`WINDOWS` or (start_jd, end_jd), TCB Julian dates with end > start.

    Returns
    -------
    (float, float)
        Start and end of the window, TCB Julian dates.
    """
    if isinstance(window, str):
        try:
            return WINDOWS[window]
        except KeyError:
            raise ValueError(f"unknown mission window {window!r}: expected one of "
                             f"{sorted(WINDOWS)} or (start_jd, end_jd)") from None
    start, end = (float(x) for x in window)
    if not end > start:
        raise ValueError(f"mission window ({start}, {end}): end must be after start")
    return start, end


# --- integration of the law's phases on a grid -----------------------------------------------


class _SegmentGrid(NamedTuple):
    kind: str
    jd: np.ndarray  # grid times, step _GRID_STEP, from the segment start
    lam_dot: np.ndarray
    nu: np.ndarray
    nu_dot: np.ndarray  # dν/dt [rad/day]
    c2: np.ndarray  # ∫ sin ν dλ☉ from the segment start
    c2_dot: np.ndarray


def _rk4(kind: str, lam: np.ndarray, nu0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ν and ∫ sin ν dλ☉ along the solar longitudes ``lam`` (RK4 in λ☉), for start phases nu0."""
    nu = np.empty((len(lam),) + np.shape(nu0))
    c2 = np.zeros_like(nu)
    nu[0] = nu0
    for i in range(len(lam) - 1):
        dl = lam[i + 1] - lam[i]
        y = nu[i]
        y2 = y + 0.5 * dl * (k1 := _dnu_dlam(y, kind))
        y3 = y + 0.5 * dl * (k2 := _dnu_dlam(y2, kind))
        y4 = y + dl * (k3 := _dnu_dlam(y3, kind))
        nu[i + 1] = y + dl / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + _dnu_dlam(y4, kind))
        c2[i + 1] = c2[i] + dl / 6.0 * (np.sin(y) + 2.0 * np.sin(y2) + 2.0 * np.sin(y3)
                                        + np.sin(y4))
    return nu, c2


def _segment_grid(seg: Segment, jd_from: float, jd_to: float, nu0=None) -> _SegmentGrid:
    """RK4 in λ☉ over a grid of one spin period per step covering [jd_from, jd_to] (either side
    of the segment start: a backward grid extrapolates the segment's law before its start).
    ``nu0`` (an array) integrates many start phases at once (arrays gain a trailing axis)."""
    h = _GRID_STEP
    nu0 = seg.nu0 if nu0 is None else np.asarray(nu0, dtype=np.float64)
    n_back = int(np.ceil(max(seg.start_jd - jd_from, 0.0) / h))
    n_fwd = int(np.ceil(max(jd_to - seg.start_jd, 0.0) / h))
    jd_f = seg.start_jd + h * np.arange(n_fwd + 1)
    jd_b = seg.start_jd - h * np.arange(n_back + 1)
    nu_f, c2_f = _rk4(seg.kind, sun_longitude(jd_f)[0], nu0)
    nu_b, c2_b = _rk4(seg.kind, sun_longitude(jd_b)[0], nu0)
    jd = np.concatenate([jd_b[::-1][:-1], jd_f])
    nu = np.concatenate([nu_b[::-1][:-1], nu_f])
    c2 = np.concatenate([c2_b[::-1][:-1], c2_f])
    lam_dot = sun_longitude(jd)[1].reshape((-1,) + (1,) * (nu.ndim - 1))
    nu_dot = _dnu_dlam(nu, seg.kind) * lam_dot
    return _SegmentGrid(seg.kind, jd, lam_dot, nu, nu_dot, c2, np.sin(nu) * lam_dot)


def _hermite(grid: _SegmentGrid, jd: np.ndarray, f: np.ndarray, fdot: np.ndarray) -> np.ndarray:
    h = _GRID_STEP
    i = np.clip(np.floor((jd - grid.jd[0]) / h).astype(np.int64), 0, len(grid.jd) - 2)
    tau = ((jd - grid.jd[i]) / h).reshape(i.shape + (1,) * (f.ndim - 1))
    t2, t3 = tau * tau, tau * tau * tau
    return ((2 * t3 - 3 * t2 + 1) * f[i] + (t3 - 2 * t2 + tau) * h * fdot[i]
            + (-2 * t3 + 3 * t2) * f[i + 1] + (t3 - t2) * h * fdot[i + 1])


def _phases_at(grid: _SegmentGrid, seg: Segment, jd: np.ndarray, rate: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """ν(t) and Ω(t) [rad] inside one segment (Ω unwrapped); ``rate`` the spin rate [rad/day]."""
    nu = _hermite(grid, jd, grid.nu, grid.nu_dot)
    c2 = _hermite(grid, jd, grid.c2, grid.c2_dot)
    omega = (seg.omega0 + rate * (jd - seg.start_jd) - np.cos(_XI) * (nu - seg.nu0)
             - np.sin(_XI) * c2)
    return nu, omega

