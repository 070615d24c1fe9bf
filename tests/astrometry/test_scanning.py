"""Gaia's scanning law against its definition, its invariants and the real DR4 transits.

The real transits are the 12 sources of the DR4 pre-release (tests/data/README.md). The law's
phases were fitted to the 6 sources of even rank in source_id (see the module docstring of
``gaiacbp.astrometry.scanning``); the agreement asserted for the other 6 is out of sample.
"""

from pathlib import Path

import numpy as np
import pytest
from astropy.table import Table

from gaiacbp.astrometry import scanning as sc
from gaiacbp.astrometry.epochs import Epochs

DATA = Path(__file__).resolve().parents[1] / "data" / "dr4_prerelease_transits.ecsv"


@pytest.fixture(scope="module")
def real():
    tab = Table.read(DATA, format="ascii.ecsv")
    cols = {name: np.asarray(tab[name]) for name in tab.colnames}
    cols["jd"] = cols["obs_time_tcb"] + tab.meta["time_origin_jd"]
    ids = np.unique(cols["source_id"])
    cols["ids"] = ids
    cols["ra_s"] = np.array([cols["ra0"][cols["source_id"] == i][0] for i in ids])
    cols["dec_s"] = np.array([cols["dec0"][cols["source_id"] == i][0] for i in ids])
    return cols


@pytest.fixture(scope="module")
def predicted(real):
    return sc.transits(real["ra_s"], real["dec_s"], law="gaia", window="dr4")


@pytest.fixture(scope="module")
def sky():
    """2000 isotropic sources over the nominal 5-yr window."""
    rng = np.random.default_rng(20140725)
    n = 2000
    ra = rng.uniform(0.0, 360.0, n)
    dec = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    tr = sc.transits(ra, dec, law="nominal", window="nominal")
    return ra, dec, np.bincount(tr.source, minlength=n)


def _dedupe(jd, fov):
    """Bright stars have duplicated detections (same field, same time): one transit each."""
    order = np.lexsort((jd, fov))
    jd, fov = jd[order], fov[order]
    keep = np.ones(len(jd), bool)
    keep[1:] = ~((fov[1:] == fov[:-1]) & (np.diff(jd) < 0.01))
    return order[keep]


def _match(real, predicted, k, source_id, tol_day=30.0 / 86400.0):
    """For each real transit of one source (with astrometry): the predicted transit of the
    same field within ``tol_day`` (index) or -1."""
    m = np.flatnonzero((real["source_id"] == source_id) & np.isfinite(real["scan_pos_angle"]))
    mp = np.flatnonzero(predicted.source == k)
    out = np.full(len(m), -1)
    for j, i in enumerate(m):
        c = mp[(predicted.fov[mp] == real["fov"][i])
               & (np.abs(predicted.jd[mp] - real["jd"][i]) < tol_day)]
        if len(c):
            out[j] = c[0]
    return m, out


def _ks(a, b):
    a, b = np.sort(a), np.sort(b)
    x = np.concatenate([a, b])
    return np.max(np.abs(np.searchsorted(a, x, "right") / len(a)
                         - np.searchsorted(b, x, "right") / len(b)))


# --- the definition ------------------------------------------------------------------------------


def test_precession_constant_from_loops():
    # Lindegren et al. 2012 Sect. 3.3 quote S ≈ 4.22 for K = 5.8 loops per year
    s = sc.precession_constant(5.8)
    assert s == pytest.approx(4.22, abs=0.005)
    # independent check of the inverse: K = 2π / ∮ dλ/dν dν by the trapezoid rule
    nu = np.linspace(0.0, 2.0 * np.pi, 200001)
    xi = np.radians(45.0)
    dlam = np.sin(xi) / (np.sqrt(s * s - np.cos(nu) ** 2) + np.cos(xi) * np.sin(nu))
    assert 2.0 * np.pi / np.trapezoid(dlam, nu) == pytest.approx(5.8, rel=1e-6)


def test_solar_aspect_angle_against_astropy_sun():
    from astropy.coordinates import get_body_barycentric, solar_system_ephemeris
    from astropy.time import Time

    track = sc.scan_track("gaia", "dr5")
    jd = np.linspace(sc.MISSION_START_JD + 0.1, sc.DR5_END_JD - 0.1, 500)
    z, x, y = sc.attitude(track, jd)
    t = Time(jd, format="jd", scale="tcb")
    with solar_system_ephemeris.set("builtin"):
        sun = (get_body_barycentric("sun", t) - get_body_barycentric("earth", t)).xyz.value.T
    sun /= np.linalg.norm(sun, axis=1)[:, None]
    angle = np.degrees(np.arccos(np.einsum("ij,ij->i", z, sun)))
    # nominal Sun: 0.005 deg (Mignard's formula) + aberration 20.5" + a margin
    assert np.max(np.abs(angle - 45.0)) < 0.02
    for a, b in ((x, y), (x, z), (y, z)):
        assert np.max(np.abs(np.einsum("ij,ij->i", a, b))) < 1e-12


def test_axis_moves_at_constant_speed_relative_to_sun():
    # the nominal law's defining property: |dz/dt| = S dλ☉/dt; in the EPSL the axis follows
    # the Sun, |dz/dt| = dλ☉/dt
    track = sc.scan_track("gaia", "dr4")
    rng = np.random.default_rng(1)
    jd = np.sort(rng.uniform(sc.MISSION_START_JD, sc.DR4_END_JD, 3000))
    h = 0.005
    seg = np.searchsorted(track.bounds, jd, side="right") - 1
    inside = (jd - h > track.bounds[seg]) & (jd + h < track.bounds[seg + 1])
    jd, seg = jd[inside], seg[inside]
    za, _, _ = sc.attitude(track, jd - h)
    zb, _, _ = sc.attitude(track, jd + h)
    ratio = np.linalg.norm(zb - za, axis=1) / (2 * h) / sc.sun_longitude(jd)[1]
    kinds = np.array([s.kind for s in track.segments])[seg]
    assert np.allclose(ratio[kinds != "epsl"], sc.PRECESSION_S, rtol=1e-5)
    assert np.allclose(ratio[kinds == "epsl"], 1.0, rtol=1e-5)


def test_precession_loops_per_year():
    # ν rebuilt from the attitude with DPAC's inverse formulas (sin ξ sin ν = k·z,
    # sin ξ cos ν = k·(s × z)): 5.8 loops per revolution of the Sun over the nominal law
    track = sc.scan_track("nominal", "nominal")
    jd = np.arange(sc.MISSION_START_JD, sc.MISSION_START_JD + 5 * 365.25, 0.5)
    z, _, _ = sc.attitude(track, jd)
    lam, _ = sc.sun_longitude(jd)
    eps = np.radians(sc.OBLIQUITY_J2000_ARCSEC / 3600.0)
    k = np.array([0.0, -np.sin(eps), np.cos(eps)])
    s = np.stack([np.cos(lam), np.sin(lam) * np.cos(eps), np.sin(lam) * np.sin(eps)], -1)
    nu = np.unwrap(np.arctan2(z @ k, np.cross(s, z) @ k))
    loops = (nu[-1] - nu[0]) / (np.unwrap(lam)[-1] - lam[0])
    assert loops == pytest.approx(5.8, abs=0.03)  # 29 loops; a partial one is < 0.03
    # and ~5.8 turns per Julian year, a 63-day precession period (Prusti et al. 2016)
    assert (nu[-1] - nu[0]) / (2 * np.pi) / 5.0 == pytest.approx(5.8, abs=0.05)


def test_inertial_spin_rate():
    track = sc.scan_track("gaia", "dr4")
    jd = np.linspace(sc.MISSION_START_JD + 1, sc.DR4_END_JD - 1, 400)
    dt = 1.0 / 86400.0
    z, x, y = sc.attitude(track, jd)
    _, x2, _ = sc.attitude(track, jd + dt)
    omega_z = np.einsum("ij,ij->i", (x2 - x) / (dt * 86400.0), y)  # rad/s about z
    rate = np.degrees(omega_z) * 3600.0
    assert np.allclose(rate, sc.GAIA_SPIN_RATE_ARCSEC_S, rtol=2e-5)


def test_fields_are_a_basic_angle_apart(predicted):
    # a source crossed by the preceding field is crossed by the following one Γ/ω later
    gap = np.radians(sc.BASIC_ANGLE_DEG) / (sc.GAIA_SPIN_RATE_ARCSEC_S / 3600 * np.pi / 180)
    d = []
    for k in np.unique(predicted.source):
        m = predicted.source == k
        j1, j2 = predicted.jd[m & (predicted.fov == 1)], predicted.jd[m & (predicted.fov == 2)]
        for t in j1:
            dt = (j2 - t) * 86400.0
            if np.any(np.abs(dt - gap) < 600):
                d.append(dt[np.argmin(np.abs(dt - gap))])
    assert len(d) > 300
    assert np.median(d) == pytest.approx(gap, abs=60.0)  # 106.5 min, ± the precession drift


# --- output ranges -------------------------------------------------------------------------------


def test_transit_ranges(predicted):
    assert np.all(predicted.psi > -np.pi) and np.all(predicted.psi <= np.pi)
    assert np.all(np.abs(predicted.across_scan) <= np.radians(sc.FOV_AC_WIDTH_DEG / 2))
    lo, hi = sc.WINDOWS["dr4"]
    assert np.all((predicted.jd >= lo) & (predicted.jd < hi))
    assert set(np.unique(predicted.fov)) == {1, 2}
    key = predicted.source * 1e5 + predicted.jd - lo
    assert np.all(np.diff(key) > 0)  # sorted by source, then time, no duplicates
    # the barycentric epoch differs from the time at Gaia by at most ~1.01 au of light time
    dt = (predicted.t + sc.REFERENCE_EPOCH_JD - predicted.jd) * 86400.0
    assert np.max(np.abs(dt)) < 1.03 * sc.AU_LIGHT_TIME_S


def test_parallax_factor_bounded():
    ra = np.linspace(0, 360, 60, endpoint=False)
    dec = np.zeros(60) + 23.44 * np.sin(np.radians(ra))  # near the ecliptic
    tr = sc.transits(ra, dec, window="dr4")
    f = np.max(np.abs(tr.parallax_factor))
    # f_AL = −a·b with b ≈ −r s (r ≤ 1.01 × aphelion 1.0167 au; the Sun's offset from the
    # barycentre < 0.0100 au) and the along-scan a ⟂ z, z·s = cos ξ: |f_AL| ≤ r sin ξ + 0.01
    assert f < 1.01 * 1.0167 * np.sin(np.radians(45.0)) + 0.0100
    assert f > 0.69  # and the bound is approached near the ecliptic


def test_chunking_does_not_change_transits(real):
    a = sc.transits(real["ra_s"][:4], real["dec_s"][:4], window="dr4", chunk=1)
    b = sc.transits(real["ra_s"][:4], real["dec_s"][:4], window="dr4")
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


# --- sky coverage --------------------------------------------------------------------------------


def test_sky_average_transit_count(sky):
    _, _, counts = sky
    # geometry: a field sweeps W × 2π per spin, two fields, over 4π: W × N_spins transits
    n_spins = 5 * 365.25 * sc.GAIA_SPIN_RATE_ARCSEC_S * 86400 / (360 * 3600)
    expected = np.radians(sc.FOV_AC_WIDTH_DEG) * n_spins  # 88.0
    assert counts.mean() == pytest.approx(expected, rel=0.03)  # sampling error ~1 %
    # ~70 per 5 yr once transits without usable data are removed (Prusti et al. 2016;
    # de Bruijne, Gaia EDR3 documentation Sect. 1.1.4); DR4's measured loss gives 72
    assert counts.mean() * (1 - sc.DR4_LOSS_FRACTION) == pytest.approx(70, rel=0.1)


def test_counts_largest_near_ecliptic_latitude_45(sky):
    ra, dec, counts = sky
    u, _, _ = sc.unit_vectors(ra, dec)
    eps = np.radians(sc.OBLIQUITY_J2000_ARCSEC / 3600.0)
    beta = np.degrees(np.abs(np.arcsin(-np.sin(eps) * u[:, 1] + np.cos(eps) * u[:, 2])))
    mean = [counts[(beta >= b) & (beta < b + 10)].mean() for b in range(0, 90, 10)]
    assert int(np.argmax(mean)) == 4  # |β| in [40, 50) deg
    assert mean[4] > 1.3 * mean[0] and mean[4] > 1.3 * mean[8]


# --- the real DR4 transits -----------------------------------------------------------------------


def test_parallax_factor_and_bary_correction_conventions(real):
    # f_AL = −(p·b) sin ψ − (q·b) cos ψ with b = Gaia's barycentric position: DR4's own
    # parallax factors to 0.003 (Gaia's Lissajous orbit about L2, ~0.002 au, is not modelled)
    ok = np.isfinite(real["scan_pos_angle"])
    u, p, q = sc.unit_vectors(real["ra0"][ok], real["dec0"][ok])
    b = sc.gaia_barycentric_position(real["jd"][ok])
    psi = np.radians(real["scan_pos_angle"][ok])
    f = -np.einsum("ij,ij->i", b, p) * np.sin(psi) - np.einsum("ij,ij->i", b, q) * np.cos(psi)
    assert np.max(np.abs(f - real["parallax_factor_al"][ok])) < 0.003
    # the light time to the barycentre, b·u/c, as DR4's obs_time_bary_corr (to 2 s of 500)
    dt = np.einsum("ij,ij->i", b, u) * sc.AU_LIGHT_TIME_S
    assert np.max(np.abs(dt - real["obs_time_bary_corr"][ok])) < 2.0


def test_transit_counts_per_source(real, predicted):
    tot_real = tot_pred = 0
    for k, sid in enumerate(real["ids"]):
        m = np.flatnonzero(real["source_id"] == sid)
        n_real = len(_dedupe(real["jd"][m], real["fov"][m]))
        n_pred = int(np.sum(predicted.source == k))
        # ±25 %: the scan circle moves ~1° per spin, so one fewer/more spin per pass
        assert 0.8 < n_real / n_pred < 1.25, (sid, n_real, n_pred)
        tot_real += n_real
        tot_pred += n_pred
    # in all: data gaps can only remove transits, and the edge mismatch of the model moves
    # as many in as out (binomial sd 0.7 %); the DR4 file holds 90-100 % of the prediction
    assert 0.90 < tot_real / tot_pred < 1.02


def test_dr4_loss_fraction_matches_the_data(real, predicted):
    n_used = int(np.sum(real["n_used_al"] > 0))  # transits with astrometry
    loss = 1 - n_used / len(predicted.jd)
    sd = np.sqrt(loss * (1 - loss) / len(predicted.jd))
    assert abs(loss - sc.DR4_LOSS_FRACTION) < 3 * sd


@pytest.mark.parametrize("half", ["fit", "validation"])
def test_real_transits_are_predicted(real, predicted, half):
    # individual transits: same field within 30 s; scan angle and parallax factor as DR4's
    ids = real["ids"][0::2] if half == "fit" else real["ids"][1::2]
    frac, dpsi, dfal, dt = [], [], [], []
    for sid in ids:
        k = int(np.flatnonzero(real["ids"] == sid)[0])
        m, match = _match(real, predicted, k, sid)
        hit = match >= 0
        frac.append(hit.mean())
        d = predicted.psi[match[hit]] - np.radians(real["scan_pos_angle"][m][hit])
        dpsi.append(np.degrees(np.angle(np.exp(1j * d))))
        dfal.append(predicted.parallax_factor[match[hit]] - real["parallax_factor_al"][m][hit])
        dt.append((predicted.jd[match[hit]] - real["jd"][m][hit]) * 86400.0)
    # ~10 % of the real transits lie up to 0.13° outside the nominal field edge of the model:
    # the precession phase of the nominal law is off by ~0.1° at times
    assert min(frac) > 0.8 and np.mean(frac) > 0.85
    assert np.max(np.abs(np.concatenate(dpsi))) < 0.3  # degrees
    assert np.max(np.abs(np.concatenate(dfal))) < 0.005
    assert np.std(np.concatenate(dt)) < 3.0  # seconds (spin phase fitted to 1 s rms)


def test_psi_and_parallax_factor_distributions(real, predicted):
    # per source, the two-sample KS distance between real and predicted ψ and f_AL stays
    # below the 1 % critical value 1.63 √((n + m)/(n m))
    for k, sid in enumerate(real["ids"]):
        m = (real["source_id"] == sid) & np.isfinite(real["scan_pos_angle"])
        mp = predicted.source == k
        n1, n2 = m.sum(), mp.sum()
        crit = 1.63 * np.sqrt((n1 + n2) / (n1 * n2))
        assert _ks(np.radians(real["scan_pos_angle"][m]), predicted.psi[mp]) < crit
        assert _ks(real["parallax_factor_al"][m], predicted.parallax_factor[mp]) < crit


def test_time_sampling(real, predicted):
    # the structure of the sampling: share of revisits within a day (the same pass: both
    # fields, consecutive spins) and the typical gap between passes
    fr, fp, gr, gp = [], [], [], []
    for k, sid in enumerate(real["ids"]):
        m = np.flatnonzero(real["source_id"] == sid)
        jr = np.sort(real["jd"][m][_dedupe(real["jd"][m], real["fov"][m])])
        jp = np.sort(predicted.jd[predicted.source == k])
        dr, dp = np.diff(jr), np.diff(jp)
        fr.append(np.mean(dr < 1.0))
        fp.append(np.mean(dp < 1.0))
        gr.append(np.median(dr[dr > 1.0]))
        gp.append(np.median(dp[dp > 1.0]))
    assert np.mean(fr) == pytest.approx(np.mean(fp), abs=0.05)
    assert np.median(gr) == pytest.approx(np.median(gp), rel=0.25)


def test_refit_on_the_validation_half_agrees(real):
    # the main segment's phases refitted to the other 6 sources: the same within the fit's
    # precision (ν from transits uniform over ±0.345° across scan: ~0.1°; Ω to seconds)
    seg, nxt = sc.GAIA_LAW.segments[2], sc.GAIA_LAW.segments[3]
    m = (np.isin(real["source_id"], real["ids"][1::2]) & np.isfinite(real["scan_pos_angle"])
         & (real["jd"] >= seg.start_jd) & (real["jd"] < nxt.start_jd))
    fit = sc.fit_phases("nsl", seg.start_jd, real["jd"][m], real["ra0"][m], real["dec0"][m],
                        real["fov"][m], n_grid=720)
    assert np.degrees(abs(fit.nu0 - seg.nu0)) < 0.3
    dom = np.angle(np.exp(1j * (fit.omega0 - seg.omega0)))
    assert abs(dom) / (sc.GAIA_SPIN_RATE_ARCSEC_S / 3600 * np.pi / 180) < 20.0  # seconds
    assert fit.inlier_fraction > 0.85
    assert fit.timing_rms_s < 3.0


# --- laws, windows, options ----------------------------------------------------------------------


def test_nominal_law_equals_gaia_law_in_main_segment():
    seg, nxt = sc.GAIA_LAW.segments[2], sc.GAIA_LAW.segments[3]
    jd = np.linspace(seg.start_jd + 1, nxt.start_jd - 1, 50)
    za, xa, _ = sc.attitude(sc.scan_track("gaia", "dr4"), jd)
    zb, xb, _ = sc.attitude(sc.scan_track("nominal", "dr4"), jd)
    assert np.max(np.abs(za - zb)) < 1e-7 and np.max(np.abs(xa - xb)) < 1e-6


def test_segment_continuation_is_continuous():
    law = sc.get_law("gaia")
    track = sc.scan_track(law, "dr4")
    for j in (1, 3):  # segments whose ν continues the previous one
        t = law.segments[j].start_jd
        za, _, _ = sc.attitude(track, np.array([t - 1e-6]))
        zb, _, _ = sc.attitude(track, np.array([t + 1e-6]))
        assert np.max(np.abs(za - zb)) < 1e-6


def test_loss_fraction_needs_a_key_and_drops_the_fraction(real):
    import jax

    with pytest.raises(ValueError, match="PRNG key"):
        sc.transits(real["ra_s"], real["dec_s"], loss_fraction=0.2)
    full = sc.transits(real["ra_s"], real["dec_s"])
    kept = sc.transits(real["ra_s"], real["dec_s"], loss_fraction=0.2, key=jax.random.key(3))
    again = sc.transits(real["ra_s"], real["dec_s"], loss_fraction=0.2, key=jax.random.key(3))
    np.testing.assert_array_equal(kept.jd, again.jd)
    n = len(full.jd)
    assert abs(len(kept.jd) / n - 0.8) < 4 * np.sqrt(0.16 / n)
    assert np.all(np.isin(kept.jd, full.jd))


def test_scan_epochs_containers(real):
    epochs, fovs = sc.scan_epochs(real["ra_s"][:2], real["dec_s"][:2], window="nominal")
    assert len(epochs) == len(fovs) == 2
    for e, f in zip(epochs, fovs, strict=True):
        assert isinstance(e, Epochs) and len(e.t) == len(f) > 30
        assert np.all(np.isnan(e.w)) and np.all(np.isnan(e.sigma))
        assert np.all(np.diff(e.t) > 0)
        lo, hi = sc.WINDOWS["nominal"]
        assert e.t.min() > lo - sc.REFERENCE_EPOCH_JD - 0.01
        assert e.t.max() < hi - sc.REFERENCE_EPOCH_JD + 0.01


def test_sub_window_gives_the_same_transits(real):
    # a window inside DR4 that starts in segment 3 and ends in segment 4: the same crossings
    lo, hi = 2457700.0, 2457900.0
    sub = sc.transits(real["ra_s"], real["dec_s"], window=(lo, hi))
    full = sc.transits(real["ra_s"], real["dec_s"], window="dr4")
    m = (full.jd >= lo) & (full.jd < hi)
    np.testing.assert_array_equal(sub.source, full.source[m])
    np.testing.assert_allclose(sub.jd, full.jd[m], rtol=0, atol=1e-9)
    np.testing.assert_allclose(sub.psi, full.psi[m], atol=1e-9)


def test_windows_nest(real):
    n = {w: len(sc.transits(real["ra_s"], real["dec_s"], window=w).jd)
         for w in ("nominal", "dr4", "dr5")}
    assert n["nominal"] < n["dr4"] < n["dr5"]
    # DR5 runs 10.5 yr against DR4's 5.5 yr: about twice the transits
    assert n["dr5"] / n["dr4"] == pytest.approx(10.47 / 5.49, rel=0.1)


@pytest.mark.parametrize("bad, match", [
    (dict(window="dr9"), "mission window"),
    (dict(law="dr3"), "scanning law"),
    (dict(window=(2457000.0, 2456999.0)), "end must be after start"),
    (dict(loss_fraction=1.0), "loss_fraction"),
])
def test_bad_arguments(bad, match):
    with pytest.raises(ValueError, match=match):
        sc.transits([10.0], [20.0], **bad)


def test_bad_law():
    seg = sc.Segment("nsl", sc.MISSION_START_JD, 0.0, 0.0)
    with pytest.raises(ValueError, match="segment kind"):
        sc.get_law(sc.ScanningLaw("x", (seg._replace(kind="spiral"),)))
    with pytest.raises(ValueError, match="must increase"):
        sc.get_law(sc.ScanningLaw("x", (seg, seg)))
    with pytest.raises(ValueError, match="first segment"):
        sc.get_law(sc.ScanningLaw("x", (seg._replace(nu0=None),)))
