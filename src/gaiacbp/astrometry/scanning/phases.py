"""The phases of a scanning-law segment fitted to observed transits.

:func:`fit_phases` fits a segment's precession and spin phases ν₀, Ω₀ at its start (and,
optionally, the spin rate) to the real transits of known sources: the spin axis must put each
transit on the scan circle (|z·u| < sin(W/2)), and the field's azimuth must reach the source at
the transit's time. The phases of :data:`.law.GAIA_LAW` and its spin rate were fitted this way to
the transits of the 12 sources of the DR4 pre-release (``tests/data/README.md``;
``notebooks/05-epoch-astrometry.ipynb``, section 1; the segments and their validation:
:mod:`.law`).
"""

from typing import NamedTuple

import numpy as np

from .crossings import _wrap, unit_vectors
from .law import (
    _ARCSEC_S_TO_RAD_DAY,
    _FOV_PHI,
    _KINDS,
    _SIN_HALF_WIDTH,
    GAIA_SPIN_RATE_ARCSEC_S,
    Segment,
    _hermite,
    _phases_at,
    _segment_grid,
    sun_longitude,
)
from .track import _frame


class PhaseFit(NamedTuple):
    """Result of :func:`fit_phases` (angles in rad)."""

    nu0: float
    omega0: float
    spin_rate_arcsec_s: float
    inlier_fraction: float  # transits with |z·u| < sin(W/2)
    across_scan_rms_deg: float  # rms of asin(z·u) over the inliers
    timing_rms_s: float  # rms of the spin-phase residuals over the inliers, as time


def _zeta(kind: str, start_jd: float, jd: np.ndarray, u: np.ndarray, nus: np.ndarray,
          block: int = 256) -> np.ndarray:
    """z·u at the transit times ``jd`` for each start phase in ``nus``: (len(jd), len(nus))."""
    lam, _ = sun_longitude(jd)
    out = np.empty((len(jd), len(nus)))
    for b0 in range(0, len(nus), block):
        g = _segment_grid(Segment(kind, start_jd, 0.0, 0.0), float(jd.min()), float(jd.max()),
                          nu0=nus[b0:b0 + block])
        z, _, _ = _frame(lam[:, None], _hermite(g, jd, g.nu, g.nu_dot))
        out[:, b0:b0 + block] = np.einsum("ijk,ik->ij", z, u)
    return out


def _search_nu0(kind: str, start_jd: float, jd: np.ndarray, u: np.ndarray, n_grid: int) -> float:
    """ν₀ [rad] of :func:`fit_phases`: a grid of ``n_grid`` phases over [0, 2π), then two finer
    local grids (41 phases each), each time the phase with the most inliers and, among those,
    the least mean (z·u)² over its inliers."""
    step = 2.0 * np.pi / n_grid
    grid, best = np.arange(n_grid) * step, 0.0
    for width in (None, 2.0 * step, 0.05 * step):
        if width is not None:
            grid = best + np.linspace(-width, width, 41)
        zg = _zeta(kind, start_jd, jd, u, grid)
        inl = np.abs(zg) < _SIN_HALF_WIDTH
        cnt = inl.sum(0)
        ss = np.where(inl, zg * zg, 0.0).sum(0) / np.maximum(cnt, 1)
        top = np.flatnonzero(cnt >= cnt.max())
        best = grid[top[int(np.argmin(ss[top]))]]
    return float(best % (2.0 * np.pi))


def _fit_spin(need, dt, rate, spin_rate_arcsec_s, fit_spin_rate):
    """Ω₀ of :func:`fit_phases` from the Ω₀ ``need`` [rad] each inlier implies at ``dt`` [d]
    from the start: their circular mean or, with ``fit_spin_rate``, a straight line through
    them unwrapped in time order, whose slope corrects the spin ``rate`` [rad/day].
    Returns (Ω₀ [rad], spin rate [arcsec/s], spin rate [rad/day], residuals [rad])."""
    omega0 = float(np.angle(np.mean(np.exp(1j * need))))
    if fit_spin_rate:
        order = np.argsort(dt)
        y = np.unwrap(need[order])
        a = np.stack([np.ones_like(y), dt[order]], -1)
        (omega0, slope), *_ = np.linalg.lstsq(a, y, rcond=None)
        spin_rate_arcsec_s = float((rate + slope) / _ARCSEC_S_TO_RAD_DAY)
        resid = _wrap(need - omega0 - slope * dt)
        rate = rate + slope
    else:
        resid = _wrap(need - omega0)
    return omega0, spin_rate_arcsec_s, rate, resid


def fit_phases(kind: str, start_jd: float, jd, ra, dec, fov, *, nu0: float | None = None,
               spin_rate_arcsec_s: float = GAIA_SPIN_RATE_ARCSEC_S, fit_spin_rate: bool = False,
               n_grid: int = 1440) -> PhaseFit:
    """Fit a segment's precession and spin phases at ``start_jd`` to observed transits.

    ``jd`` are the transit times (TCB at Gaia), ``fov`` their fields (1, 2) and (ra, dec) [deg]
    the source of each transit. ν₀ (unless given): a grid search over [0, 2π) for the most
    transits with |z·u| < sin(W/2), refined on two finer local grids by the least squares of
    z·u over the inliers among the phases that keep the most inliers. Ω₀ (and, with
    ``fit_spin_rate``, the spin rate): the spin phase each inlier implies, unwrapped in time
    order, fitted by a straight line (a constant: its circular mean).

    Parameters
    ----------
    kind : str
        The segment's kind: ``"epsl"``, ``"nsl"`` or ``"nsl_reversed"``.
    start_jd : float
        The segment's start, TCB Julian date, where ν₀ and Ω₀ hold.
    jd : array_like, (n,)
        Transit times, TCB Julian dates at Gaia.
    ra, dec : array_like, (n,)
        Position [deg] (ICRS) of the source of each transit.
    fov : array_like of int, (n,)
        Field of view of each transit: 1 preceding, 2 following.
    nu0 : float, optional
        ν₀ [rad], held fixed; default fitted.
    spin_rate_arcsec_s : float
        Inertial spin rate [arcsec/s]; the start of its fit with ``fit_spin_rate``.
    fit_spin_rate : bool
        Fit the spin rate too.
    n_grid : int
        Phases of the first, global grid search for ν₀.

    Returns
    -------
    PhaseFit
        ν₀ and Ω₀ [rad] (Ω₀ in [0, 2π)), the spin rate [arcsec/s], the fraction of transits on
        the scan circle, the rms across-scan angle [deg] and timing residual [s] of those.

    Raises
    ------
    ValueError
        If ``kind`` is unknown, the inputs do not have one entry per transit (or none), or no
        transit lies on the fitted scan circle.
    """
    if kind not in _KINDS:
        raise ValueError(f"fit_phases: unknown segment kind {kind!r}, expected one of {_KINDS}")
    jd = np.asarray(jd, dtype=np.float64)
    fov = np.asarray(fov)
    u, _, _ = unit_vectors(ra, dec)
    if not (u.shape[0] == jd.shape[0] == fov.shape[0]) or jd.shape[0] == 0:
        raise ValueError("fit_phases: jd, ra, dec and fov need one entry per transit")
    if nu0 is None:
        nu0 = _search_nu0(kind, start_jd, jd, u, n_grid)
    seg = Segment(kind, float(start_jd), float(nu0), 0.0)
    rate = spin_rate_arcsec_s * _ARCSEC_S_TO_RAD_DAY
    g = _segment_grid(seg, float(jd.min()), float(jd.max()))
    nu_t, omega_t = _phases_at(g, seg, jd, rate)
    z, u1, u2 = _frame(sun_longitude(jd)[0], nu_t)
    zeta = np.einsum("ij,ij->i", z, u)
    inl = np.abs(zeta) < _SIN_HALF_WIDTH
    if not np.any(inl):
        raise ValueError("fit_phases: no transit lies on the fitted scan circle")
    beta = np.arctan2(np.einsum("ij,ij->i", u2, u), np.einsum("ij,ij->i", u1, u))
    phi = np.where(fov == 1, _FOV_PHI[1], _FOV_PHI[2])
    need = (0.5 * np.pi + beta - phi - omega_t)[inl]  # the Ω₀ each transit implies
    dt = jd[inl] - start_jd
    omega0, spin_rate_arcsec_s, rate, resid = _fit_spin(need, dt, rate, spin_rate_arcsec_s,
                                                        fit_spin_rate)
    return PhaseFit(float(nu0), float(omega0) % (2.0 * np.pi), float(spin_rate_arcsec_s),
                    float(inl.mean()),
                    float(np.degrees(np.sqrt(np.mean(np.arcsin(zeta[inl]) ** 2)))),
                    float(np.sqrt(np.mean(resid**2)) / rate * 86400.0))
