"""Transits: when, at which scan angle and with which parallax factor a source is seen.

Transits
--------
A source in direction ``u`` lies on the scan great circle when |z·u| < sin(W/2), W = 0.69079°
the across-scan width of a field, and a field f passes over it when its azimuth about z
reaches the field, Ω(t) = π/2 + β(t) − φ_f (mod 2π), β = atan2(u₂·u, u₁·u), φ_f = ±Γ/2. The
scan position angle ψ is the position angle (north through east) of the along-scan direction
``a = z × u`` (the direction in which the field sweeps over the source), as DR4's
``scan_pos_angle``: the along-scan unit vector is (sin ψ, cos ψ) in (α*, δ). The along-scan
parallax factor is f_AL = −(p·b) sin ψ − (q·b) cos ψ, with p, q the local east and north and
``b`` Gaia's barycentric position in au; since a ⟂ z and z·s = cos ξ, |f_AL| ≤ |b| sin ξ.
Both conventions were checked on the real DR4 transits: with DR4's own ψ and times the formula
gives DR4's ``parallax_factor_al`` to 0.003 (0.001 rms), and the predicted transits have DR4's
ψ to 0.2° (``tests/astrometry/test_scanning.py``).

Epoch times are barycentric, as DR4's ``obs_time_tcb + obs_time_bary_corr``:
t_B = t + (b·u) × 499.005 s (DR4's correction to 1.3 s), with Gaia's position b
(:func:`.track.gaia_barycentric_position`).

Numerics: per source, the grid spin axes of the track (:func:`.track.scan_track`) are screened
with one float32 matrix product (|z·u| < sin(W/2) + v_max h/2 catches every crossing, then a
bound with dz/dt), and each candidate's crossing time is found by two Newton steps on the spin
phase (< 1e-4 s). About 1 ms per source for the DR4 window on one core.

Transit losses: none by default; every crossing inside the window is returned. The real
mission loses transits to data gaps (decontaminations, refocusing, micrometeoroid hits, the
2019 manoeuvre), on-board detection and AGIS's rejections; ``loss_fraction`` drops that fraction
of transits at random (an explicit PRNG key is required). :data:`DR4_LOSS_FRACTION` = 0.178 is
measured on the 12 real sources: transits with astrometry in DR4 over those this law predicts.
Sky-averaged, the law gives W × N_spin = 88 transits per source in the nominal 5 years; with
DR4's losses 72, the ~70 quoted for the mission (Prusti et al. 2016).
"""

from typing import NamedTuple

import numpy as np

from ..epochs import REFERENCE_EPOCH_JD, Epochs
from .law import (
    _EPS,
    _FOV_PHI,
    _GRID_STEP,
    _SIN_HALF_WIDTH,
    _XI,
    AU_LIGHT_TIME_S,
    SPIN_PERIOD_DAYS,
    ScanningLaw,
    sun_longitude,
)
from .track import Track, _interp_gaia, _nu_omega, attitude, scan_track


class Transits(NamedTuple):
    """Field-of-view transits of many sources, flat and sorted by (source, time)."""

    source: np.ndarray  # index into the input positions
    jd: np.ndarray  # TCB Julian date at Gaia (field centre)
    t: np.ndarray  # barycentric epoch, days (TCB) since J2017.5
    psi: np.ndarray  # scan position angle [rad], in (-π, π]
    parallax_factor: np.ndarray  # along-scan parallax factor f_AL
    fov: np.ndarray  # 1 preceding, 2 following
    across_scan: np.ndarray  # across-scan angle of the source from the scan plane [rad]


def unit_vectors(ra_deg, dec_deg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source direction u, local east p and north q (ICRS), shape (n, 3), from degrees.

    Parameters
    ----------
    ra_deg, dec_deg : array_like
        Right ascension and declination [deg], ICRS.

    Returns
    -------
    u, p, q : numpy.ndarray, (n, 3)
        Unit vectors: the direction, and the directions of increasing α and δ there.
    """
    ra = np.radians(np.atleast_1d(np.asarray(ra_deg, dtype=np.float64)))
    dec = np.radians(np.atleast_1d(np.asarray(dec_deg, dtype=np.float64)))
    cr, sr, cd, sd = np.cos(ra), np.sin(ra), np.cos(dec), np.sin(dec)
    u = np.stack([cd * cr, cd * sr, sd], -1)
    p = np.stack([-sr, cr, np.zeros_like(ra)], -1)
    q = np.stack([-sd * cr, -sd * sr, cd], -1)
    return u, p, q


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _crossings(track: Track, au: np.ndarray, bu: np.ndarray, ku: np.ndarray, jd: np.ndarray,
               seg: np.ndarray, phi: np.ndarray, n_iter: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Newton steps on the spin phase from ``jd`` to the nearest crossing of the field at
    azimuth ``phi``; returns the crossing times and z·u there. From a grid point (at most half
    a spin period away) one step leaves 0.5 s, two leave < 1e-4 s.

    The source enters through its components a = u_x,
    b = cos ε u_y + sin ε u_z, k·u = −sin ε u_y + cos ε u_z, so that s·u = cos λ a + sin λ b,
    e·u = −sin λ a + cos λ b; with z = (cos ξ, sin ξ cos ν, sin ξ sin ν), u₁ = (0, sin ν,
    −cos ν) and u₂ = z × u₁ = (−sin ξ, cos ξ cos ν, cos ξ sin ν) in the basis (s, e, k).
    """
    cx, sx = np.cos(_XI), np.sin(_XI)
    for _ in range(n_iter):
        nu, omega = _nu_omega(track, jd, seg)
        lam, _ = sun_longitude(jd)
        cl, sl = np.cos(lam), np.sin(lam)
        su, eu = cl * au + sl * bu, cl * bu - sl * au
        cn, sn = np.cos(nu), np.sin(nu)
        ek = cn * eu + sn * ku
        beta = np.arctan2(cx * ek - sx * su, sn * eu - cn * ku)
        jd = jd - _wrap(omega - beta - 0.5 * np.pi + phi) / track.rate
    nu, _ = _nu_omega(track, jd, seg)
    lam, _ = sun_longitude(jd)
    cl, sl = np.cos(lam), np.sin(lam)
    zu = cx * (cl * au + sl * bu) + sx * (np.cos(nu) * (cl * bu - sl * au) + np.sin(nu) * ku)
    return jd, zu


def transits(ra, dec, *, law: "str | ScanningLaw" = "gaia", window: "str | tuple" = "dr4",
             loss_fraction: float = 0.0, key=None, chunk: int = 1024) -> Transits:
    """Every field-of-view transit of the sources at (ra, dec) [deg] in a mission window.

    Parameters
    ----------
    ra, dec : array_like, degrees (ICRS).
    law : ``"gaia"`` (as flown, default), ``"nominal"`` or a :class:`.law.ScanningLaw`.
    window : ``"nominal"`` (5 yr), ``"dr4"`` (to 2020-01-20), ``"dr5"`` (to 2025-01-15) or
        (start_jd, end_jd) in TCB.
    loss_fraction : fraction of transits dropped at random (dead time, data gaps); 0 keeps all.
    key : JAX PRNG key, required when ``loss_fraction > 0``.
    chunk : sources screened per matrix product (memory ~ 8 × chunk × grid bytes).

    Returns
    -------
    :class:`Transits` — times (TCB JD at Gaia and barycentric days since J2017.5), scan angles
    ψ [rad], parallax factors, fields of view, across-scan offsets; sorted by source and time.
    """
    if not 0.0 <= loss_fraction < 1.0:
        raise ValueError(f"loss_fraction = {loss_fraction}: expected 0 <= loss_fraction < 1")
    if loss_fraction > 0.0 and key is None:
        raise ValueError("loss_fraction > 0 needs an explicit PRNG key (jax.random.key)")
    track = scan_track(law, window)
    u, p, q = unit_vectors(ra, dec)
    if u.shape[0] == 0:
        e = np.zeros(0)
        return Transits(np.zeros(0, np.int64), e, e, e, e, np.zeros(0, np.int64), e)
    half_step = 0.5 * _GRID_STEP
    margin = track.max_axis_speed * half_step
    cut = np.float32(_SIN_HALF_WIDTH + margin + 1e-6)  # float32 screening: error ~1e-7
    ce, se = np.cos(_EPS), np.sin(_EPS)
    au, bu, ku = u[:, 0], ce * u[:, 1] + se * u[:, 2], ce * u[:, 2] - se * u[:, 1]
    grid_z = track.grid_z.astype(np.float32)
    srcs, jds, fovs = [], [], []
    for c0 in range(0, u.shape[0], chunk):
        uc = u[c0:c0 + chunk]
        zeta = grid_z @ uc.T.astype(np.float32)  # (n_grid, n_chunk)
        np.abs(zeta, out=zeta)
        gi, si = np.nonzero(zeta < cut)
        # keep those whose |z·u| can reach the field within half a step (curvature < 2e-4)
        reach = np.abs(np.einsum("ij,ij->i", track.grid_zdot[gi], uc[si])) * half_step
        near = zeta[gi, si] - reach - 2e-4 < _SIN_HALF_WIDTH
        del zeta
        gi, si = gi[near], si[near] + c0
        gi, si = np.concatenate([gi, gi]), np.concatenate([si, si])
        fov = np.repeat(np.array([1, 2]), len(gi) // 2)
        phi = np.where(fov == 1, _FOV_PHI[1], _FOV_PHI[2])
        seg = track.grid_seg[gi]
        jd, zu = _crossings(track, au[si], bu[si], ku[si], track.grid_jd[gi], seg, phi)
        ok = ((np.abs(zu) < _SIN_HALF_WIDTH) & (jd >= track.bounds[seg])
              & (jd < track.bounds[seg + 1]))
        srcs.append(si[ok])
        jds.append(jd[ok])
        fovs.append(fov[ok])
    src, jd, fov = np.concatenate(srcs), np.concatenate(jds), np.concatenate(fovs)
    order = np.lexsort((jd, fov, src))
    src, jd, fov = src[order], jd[order], fov[order]
    keep = np.ones(len(src), bool)  # the same crossing found from two grid points
    keep[1:] = ~((src[1:] == src[:-1]) & (fov[1:] == fov[:-1])
                 & (np.diff(jd) < 0.25 * SPIN_PERIOD_DAYS))
    if loss_fraction > 0.0:
        import jax

        keep &= np.asarray(jax.random.uniform(key, (len(src),))) >= loss_fraction
    src, jd, fov = src[keep], jd[keep], fov[keep]
    order = np.lexsort((jd, src))
    src, jd, fov = src[order], jd[order], fov[order]
    z, _, _ = attitude(track, jd)
    uu, pp, qq = u[src], p[src], q[src]
    # ψ of a = z × u: a·p = z·(u × p) = z·q, a·q = z·(u × q) = −z·p
    psi = np.arctan2(np.einsum("ij,ij->i", z, qq), -np.einsum("ij,ij->i", z, pp))
    b = _interp_gaia(track, jd)
    bp, bq = np.einsum("ij,ij->i", b, pp), np.einsum("ij,ij->i", b, qq)
    fal = -bp * np.sin(psi) - bq * np.cos(psi)
    t = jd + np.einsum("ij,ij->i", b, uu) * AU_LIGHT_TIME_S / 86400.0 - REFERENCE_EPOCH_JD
    ac = np.arcsin(np.clip(np.einsum("ij,ij->i", z, uu), -1.0, 1.0))
    return Transits(src, jd, t, psi, fal, fov, ac)


def split_transits(tr: Transits, n_sources: int) -> list[Epochs]:
    """One :class:`~gaiacbp.astrometry.epochs.Epochs` per source from :func:`transits` (w and
    sigma NaN: geometry only).

    Parameters
    ----------
    tr : Transits
        From :func:`transits`, sorted by source.
    n_sources : int
        Number of sources (``tr.source`` < ``n_sources``).

    Returns
    -------
    list of Epochs
        Per source, in index order: t [d since J2017.5], ψ [rad] and f_AL of its transits in
        time order (none for a source without transits).
    """
    cuts = np.searchsorted(tr.source, np.arange(n_sources + 1))
    out = []
    for i in range(n_sources):
        sl = slice(cuts[i], cuts[i + 1])
        nan = np.full(cuts[i + 1] - cuts[i], np.nan)
        out.append(Epochs(tr.t[sl], tr.psi[sl], tr.parallax_factor[sl], nan, nan.copy()))
    return out


def scan_epochs(ra, dec, *, law: "str | ScanningLaw" = "gaia", window: "str | tuple" = "dr4",
                loss_fraction: float = 0.0, key=None) -> tuple[list[Epochs], list[np.ndarray]]:
    """Per-source :class:`~gaiacbp.astrometry.epochs.Epochs` (geometry only) and field-of-view
    labels from the scanning law.

    A thin wrapper of :func:`transits`; see there for the arguments.

    Parameters
    ----------
    ra, dec : array_like, degrees (ICRS).
    law, window, loss_fraction, key
        As in :func:`transits`.

    Returns
    -------
    epochs : list of Epochs
        Per source (:func:`split_transits`).
    fov : list of numpy.ndarray
        Per source, the field of view of each transit (1 preceding, 2 following).
    """
    tr = transits(ra, dec, law=law, window=window, loss_fraction=loss_fraction, key=key)
    n = np.atleast_1d(np.asarray(ra)).shape[0]
    cuts = np.searchsorted(tr.source, np.arange(n + 1))
    return split_transits(tr, n), [tr.fov[cuts[i]:cuts[i + 1]] for i in range(n)]


# Fraction of the transits predicted by GAIA_LAW in the DR4 window that have no astrometry in
# DR4 (no CCD used by AGIS): 1 - 850/1034 for the 12 pre-release sources (binomial sd 0.012);
# 984 distinct transits are in the file (5 % lost outright), 134 of them without astrometry.
# notebooks/05-epoch-astrometry.ipynb, section 1; tests/astrometry/test_scanning.py checks it.
DR4_LOSS_FRACTION: float = 0.178
