"""The scanning law precomputed over a mission window: Gaia's attitude and barycentric position.

The phases ν, Ω of a law (:mod:`.law`) are integrated once per law and window on a grid of 0.99
spin periods per step and cached (:func:`scan_track`): a :class:`Track` holds every segment's
grid, the spin axes z and their rates dz/dt at the grid times (which :mod:`.crossings` screens
sources with) and Gaia's position on a half-day grid. :func:`attitude` gives the axes of the
scanning reference system at any time, from the heliotropic angles of :mod:`.law`.

Gaia's position: b = b☉ + 1.01 (b⊕ − b☉) — Gaia orbits L2, ~1.5 × 10⁶ km beyond the Earth
(1.5e6 km / 1 au = 0.010), from astropy's built-in solar-system ephemeris (offline); the
Lissajous orbit about L2 (~3 × 10⁵ km) is not modelled and limits f_AL to ~0.002
(:func:`gaia_barycentric_position`).
"""

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .law import (
    _EPS,
    _XI,
    L2_DISTANCE_FACTOR,
    ScanningLaw,
    Segment,
    _omega_rate,
    _phases_at,
    _segment_grid,
    _SegmentGrid,
    get_law,
    get_window,
    sun_longitude,
)


def _frame(lam: np.ndarray, nu: np.ndarray):
    """Spin axis z and the azimuth basis (u₁, u₂) in ICRS, shape (..., 3)."""
    ce, se = np.cos(_EPS), np.sin(_EPS)
    cl, sl = np.cos(lam), np.sin(lam)
    s = np.stack([cl, sl * ce, sl * se], axis=-1)
    k = np.array([0.0, -se, ce])
    e = np.stack([-sl, cl * ce, cl * se], axis=-1)  # k × s
    cn, sn = np.cos(nu)[..., None], np.sin(nu)[..., None]
    z = np.cos(_XI) * s + np.sin(_XI) * (cn * e + sn * k)
    u1 = sn * e - cn * k
    u2 = np.cross(z, u1)
    return z, u1, u2


def _axis_and_rate(g: _SegmentGrid) -> tuple[np.ndarray, np.ndarray]:
    """z and dz/dt = ν̇ sin ξ (cos ν k − sin ν e) + λ̇☉ (k × z) on a segment grid."""
    lam, _ = sun_longitude(g.jd)
    z, u1, _ = _frame(lam, g.nu)
    k = np.array([0.0, -np.sin(_EPS), np.cos(_EPS)])
    zdot = -np.sin(_XI) * g.nu_dot[:, None] * u1 + g.lam_dot[:, None] * np.cross(k, z)
    return z, zdot


class Track(NamedTuple):
    """A scanning law precomputed over a mission window (see :func:`scan_track`)."""

    law: ScanningLaw
    window: tuple[float, float]
    segments: tuple[Segment, ...]  # those overlapping the window
    bounds: np.ndarray  # (n_seg + 1,) segment boundaries clipped to the window [JD]
    grids: tuple[_SegmentGrid, ...]
    grid_z: np.ndarray  # (n_grid, 3) spin axes at all grid times of all segments
    grid_zdot: np.ndarray  # (n_grid, 3) their rates dz/dt [rad/day]
    grid_seg: np.ndarray  # (n_grid,) segment index of each grid row
    grid_jd: np.ndarray  # (n_grid,)
    max_axis_speed: float  # max |dz/dt| [rad/day]
    rate: float  # inertial spin rate [rad/day]
    gaia_jd: np.ndarray  # uniform grid for Gaia's barycentric position
    gaia_pos: np.ndarray  # (n, 3) [au], ICRS


@lru_cache(maxsize=8)
def _scan_track_cached(law: ScanningLaw, window: tuple[float, float]) -> Track:
    start, end = window
    segs = law.segments
    starts = [s.start_jd for s in segs]
    if start < starts[0]:
        raise ValueError(f"mission window starts at JD {start} before the scanning law "
                         f"{law.name!r} (JD {starts[0]})")
    keep = [i for i, s in enumerate(segs)
            if s.start_jd < end and (i + 1 == len(segs) or segs[i + 1].start_jd > start)]
    used = tuple(segs[i] for i in keep)
    bounds = np.array([max(s.start_jd, start) for s in used] + [end])
    grids = tuple(_segment_grid(s, bounds[j], bounds[j + 1]) for j, s in enumerate(used))
    zs, zdots, seg_of, jds = [], [], [], []
    for j, g in enumerate(grids):
        z, zdot = _axis_and_rate(g)
        zs.append(z)
        zdots.append(zdot)
        seg_of.append(np.full(len(g.jd), j))
        jds.append(g.jd)
    zdot = np.concatenate(zdots)
    speed = float(np.max(np.linalg.norm(zdot, axis=1)))
    step = 0.5  # days; linear interpolation error of the orbit < 1e-5 au
    gaia_jd = np.arange(start - step, end + 2 * step, step)
    return Track(law, (start, end), used, bounds, grids, np.concatenate(zs), zdot,
                 np.concatenate(seg_of), np.concatenate(jds), 1.05 * speed, _omega_rate(law),
                 gaia_jd,
                 gaia_barycentric_position(gaia_jd))


def scan_track(law: "str | ScanningLaw" = "gaia", window: "str | tuple" = "dr4") -> Track:
    """The scanning law precomputed over a mission window, once (cached per law and window).

    Parameters
    ----------
    law : str or ScanningLaw
        ``"gaia"`` (as flown, default), ``"nominal"`` or a law (:func:`.law.get_law`).
    window : str or (float, float)
        ``"nominal"``, ``"dr4"`` (default), ``"dr5"`` or (start_jd, end_jd), TCB Julian dates
        (:func:`.law.get_window`); it may not start before the law.

    Returns
    -------
    Track
        The segments overlapping the window with their grids, the grid's spin axes and their
        rates [rad/day], the spin rate [rad/day] and Gaia's position [au] on a half-day grid.
    """
    return _scan_track_cached(get_law(law), get_window(window))


def gaia_barycentric_position(jd: np.ndarray) -> np.ndarray:
    """Gaia's barycentric position [au] (ICRS), b☉ + 1.01 (b⊕ − b☉), at TCB Julian dates.

    astropy's built-in ephemeris (ERFA epv00; works offline). TCB is used as given: TCB − TDB
    (~20 s in 2017) moves the Earth by 600 km, far below the Lissajous orbit ignored here.

    Parameters
    ----------
    jd : array_like
        TCB Julian dates [d].

    Returns
    -------
    numpy.ndarray, (n, 3) for n dates
        Gaia's barycentric position [au], ICRS.
    """
    import astropy.units as u
    from astropy.coordinates import get_body_barycentric, solar_system_ephemeris
    from astropy.time import Time

    t = Time(np.asarray(jd, dtype=np.float64), format="jd", scale="tcb")
    with solar_system_ephemeris.set("builtin"):
        earth = get_body_barycentric("earth", t).xyz.to_value(u.au).T
        sun = get_body_barycentric("sun", t).xyz.to_value(u.au).T
    return sun + L2_DISTANCE_FACTOR * (earth - sun)


def _interp_gaia(track: Track, jd: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(jd, track.gaia_jd, track.gaia_pos[:, i]) for i in range(3)], -1)


def _segment_of(track: Track, jd: np.ndarray) -> np.ndarray:
    last = len(track.segments) - 1
    return np.clip(np.searchsorted(track.bounds, jd, side="right") - 1, 0, last)


def _nu_omega(track: Track, jd: np.ndarray, seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ν and Ω at times ``jd``, each evaluated with the law of segment ``seg``."""
    nu = np.empty_like(jd)
    omega = np.empty_like(jd)
    for j, (s, g) in enumerate(zip(track.segments, track.grids, strict=True)):
        m = seg == j
        if np.any(m):
            nu[m], omega[m] = _phases_at(g, s, jd[m], track.rate)
    return nu, omega


def attitude(track: Track, jd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spin axis z, x axis and y axis of the scanning reference system at TCB Julian dates.

    Parameters
    ----------
    track : Track
        The law over its window (:func:`scan_track`).
    jd : array_like
        TCB Julian dates [d] at Gaia.

    Returns
    -------
    z, x, y : numpy.ndarray, (n, 3)
        Unit vectors in ICRS; the fields of view look along cos(Γ/2) x ± sin(Γ/2) y.
    """
    jd = np.atleast_1d(np.asarray(jd, dtype=np.float64))
    nu, omega = _nu_omega(track, jd, _segment_of(track, jd))
    lam, _ = sun_longitude(jd)
    z, u1, u2 = _frame(lam, nu)
    so, co = np.sin(omega)[..., None], np.cos(omega)[..., None]
    x = so * u1 - co * u2
    return z, x, np.cross(z, x)
