"""The fitting cascade on Gaia's scanning law: exact linear algebra, recovery, optimality, nulls.

One batch of 16 simulated systems (binaries with and without a planet, single stars with and
without one) at sky positions with 60–96 DR4 transits is fitted once per session (one
compilation) and shared by the tests below.
"""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaiacbp.astrometry.fitting import (
    FitConfig,
    chunk_plan,
    core,
    false_alarm_threshold,
    fit_cascade,
    frequency_grid,
    orbit_solution,
    padded_length,
    periodogram,
    planet_mass_mj,
    trial_periods,
)
from gaiacbp.astrometry.model import CircumbinarySystem, system_orbits
from gaiacbp.astrometry.scanning import transits
from gaiacbp.astrometry.simulate import simulate_along_scan
from gaiacbp.physics.orbits import snr

N_MAX = 96


def dr4_epochs(n, seed=0):
    """Transit geometry of ``n`` sky positions with 60–96 DR4 transits, padded to N_MAX."""
    rng = np.random.default_rng(seed)
    ra = rng.uniform(0, 360, 8 * n)
    dec = np.degrees(np.arcsin(rng.uniform(-1, 1, 8 * n)))
    tr = transits(ra, dec, window="dr4")
    counts = np.bincount(tr.source, minlength=8 * n)
    chosen = np.flatnonzero((counts >= 60) & (counts <= N_MAX))[:n]
    assert chosen.size == n
    t, psi, f = (np.zeros((n, N_MAX)) for _ in range(3))
    mask = np.zeros((n, N_MAX), bool)
    for row, src in enumerate(chosen):
        sel = tr.source == src
        k = sel.sum()
        t[row, :k], psi[row, :k], f[row, :k] = tr.t[sel], tr.psi[sel], tr.parallax_factor[sel]
        mask[row, :k] = True
    return t, psi, f, mask, ra[chosen], dec[chosen]


# 16 systems: 0–5 binary + planet, 6–9 binary, 10–12 single + planet, 13–15 single. Planet
# periods avoid ~180 d: Gaia revisits a field every ~6 months, so a half-year orbit is seen at
# few phases and its eccentricity (hence a₀ and the mass) is poorly constrained
M1 = np.array([1.0, 0.9, 1.2, 0.8, 1.1, 1.0, 1.0, 0.7, 1.2, 0.9, 1.0, 0.8, 1.2, 1.0, 0.9, 1.1])
M2 = np.array([0.5, 0.3, 0.6, 0.4, 0.2, 0.7, 0.5, 0.3, 0.4, 0.6, 0, 0, 0, 0, 0, 0])
P_BIN = np.array([35.0, 60.0, 90.0, 25.0, 150.0, 45.0, 30.0, 70.0, 120.0, 250.0] + [100.0] * 6)
M_P = np.array([6.0, 8.0, 5.0, 10.0, 4.0, 7.0, 0, 0, 0, 0, 3.0, 5.0, 2.0, 0, 0, 0])
P_PL = np.array([250.0, 420.0, 700.0, 230.0, 1000.0, 300.0, 1, 1, 1, 1, 500.0, 260.0, 900.0,
                 1, 1, 1])
DIST = np.array([40.0, 35.0, 50.0, 30.0, 45.0, 40.0, 80.0, 60.0, 100.0, 150.0, 30.0, 25.0, 40.0,
                 50.0, 60.0, 70.0])
IS_BIN = M2 > 0
HAS_PL = M_P > 0


@pytest.fixture(scope="module")
def batch():
    t, psi, f, mask, ra, dec = dr4_epochs(16)
    key = jax.random.key(2024)
    n = 16
    systems = CircumbinarySystem(
        m1=M1, m2=M2, p_bin=P_BIN, e_bin=np.linspace(0.0, 0.5, n), m_planet_mj=M_P,
        p_planet=P_PL, e_planet=np.where(HAS_PL, 0.15, 0.0), distance=DIST,
        pmra=np.linspace(-40, 40, n), pmdec=np.linspace(30, -30, n), ra_deg=ra, dec_deg=dec)
    sim = simulate_along_scan(key, systems, t, psi, f)
    # row 16: system 2 again, its transits shuffled among NaN padding in a longer row
    width = 120
    arrays = [np.zeros((n + 1, width)) for _ in range(5)]
    full_mask = np.zeros((n + 1, width), bool)
    for a, v in zip(arrays, (t, psi, f, np.asarray(sim.w), np.asarray(sim.sigma)), strict=True):
        a[:n, :N_MAX] = v
    full_mask[:n, :N_MAX] = mask
    rng = np.random.default_rng(0)
    k = mask[2].sum()
    perm = rng.permutation(k)
    pos = np.sort(rng.choice(width, k, replace=False))
    for a, v in zip(arrays, (t, psi, f, np.asarray(sim.w), np.asarray(sim.sigma)), strict=True):
        a[n] = np.nan
        a[n, pos] = v[2, :k][perm]
    full_mask[n, pos] = True
    is_bin = np.append(IS_BIN, True)
    res = fit_cascade(*arrays, full_mask, is_binary=is_bin, chunk_size=n + 1)
    orbits = jax.tree_util.tree_map(np.asarray, jax.jit(jax.vmap(system_orbits))(sim.system))
    return {"t": t, "psi": psi, "f": f, "mask": mask, "sim": sim, "res": res, "orbits": orbits}


def numpy_xy(t, p, e, tp):
    """X = cos E − e, Y = √(1 − e²) sin E with E from Newton's method run to convergence."""
    m = 2 * np.pi * (t - tp) / p
    E = m + e * np.sin(m)
    for _ in range(60):
        E = E - (E - e * np.sin(E) - m) / (1 - e * np.cos(E))
    return np.cos(E) - e, np.sqrt(1 - e * e) * np.sin(E)


def numpy_design(t, psi, f, orbits):
    """An independent NumPy design matrix: 5 astrometric columns, then X cos ψ, X sin ψ,
    Y cos ψ, Y sin ψ per (P, e, T_peri)."""
    s, c, tau = np.sin(psi), np.cos(psi), t / 365.25
    cols = [s, c, f, tau * s, tau * c]
    for p, e, tp in orbits:
        x, y = numpy_xy(t, p, e, tp)
        cols += [x * c, x * s, y * c, y * s]
    return np.stack(cols, axis=1)


def numpy_wls(d, w, sigma):
    dw = d / sigma[:, None]
    x, *_ = np.linalg.lstsq(dw, w / sigma, rcond=None)
    r = (w - d @ x) / sigma
    return r @ r, x, np.linalg.inv(dw.T @ dw)


def row(b, i):
    m = b["mask"][i]
    return (b["t"][i][m], b["psi"][i][m], b["f"][i][m], np.asarray(b["sim"].w)[i][m],
            np.asarray(b["sim"].sigma)[i][m])


def true_orbits(b, i):
    return jax.tree_util.tree_map(lambda x: float(x[i]), b["orbits"])


def numpy_thiele_innes(k):
    """A, B, F, G of a Keplerian (the Halbwachs et al. 2023 convention), in NumPy."""
    cw, sw, cn, sn, ci = (np.cos(k.omega), np.sin(k.omega), np.cos(k.node), np.sin(k.node),
                          np.cos(k.inc))
    return k.a_mas * np.array([cw * cn - sw * sn * ci, cw * sn + sw * cn * ci,
                               -(sw * cn + cw * sn * ci), -(sw * sn - cw * cn * ci)])


# --- the cascade on the batch --------------------------------------------------------------


def test_chi2_never_rises_along_the_cascade(batch):
    r = batch["res"]
    assert np.all(r.delta_chi2_orbit >= -1e-8 * r.five.chi2)
    assert np.all(r.delta_chi2_second >= -1e-8 * r.one.chi2)
    np.testing.assert_array_equal(r.n_obs[:16], batch["mask"].sum(1))
    np.testing.assert_allclose(r.delta_chi2_planet[:16],
                               np.where(IS_BIN, r.delta_chi2_second[:16], r.delta_chi2_orbit[:16]))


def test_linear_parameters_and_covariance_are_exact_least_squares(batch):
    # at the fitted non-linear elements the linear part is ordinary WLS: compare with numpy
    r = batch["res"]
    for i in (0, 7, 11):
        t, psi, f, w, s = row(batch, i)
        for fit, k in ((r.five, 0), (r.one, 1), (r.two, 2)):
            orbs = [(fit.period_day[i, j], fit.ecc[i, j], fit.t_peri_day[i, j])
                    for j in range(k)]
            chi2, x, cov = numpy_wls(numpy_design(t, psi, f, orbs), w, s)
            np.testing.assert_allclose(fit.chi2[i], chi2, rtol=1e-8)
            np.testing.assert_allclose(fit.linear[i], x, rtol=1e-6,
                                       atol=1e-8 * np.max(np.abs(x)))
            np.testing.assert_allclose(fit.linear_cov[i], cov, rtol=1e-6,
                                       atol=1e-9 * np.max(np.abs(cov)))


def test_fit_is_at_least_as_good_as_the_truth(batch):
    # the global optimum lies at or below χ² at the true non-linear elements (linear part
    # refitted): a fit that stopped in a side minimum fails this
    r = batch["res"]
    for i in np.flatnonzero(HAS_PL | IS_BIN):
        t, psi, f, w, s = row(batch, i)
        o = true_orbits(batch, i)
        orbs = [(o.binary.period_day, o.binary.ecc, o.binary.t_peri_day),
                (o.planet.period_day, o.planet.ecc, o.planet.t_peri_day)]
        if IS_BIN[i] and HAS_PL[i]:
            used, fit = orbs, r.two
        elif IS_BIN[i]:
            used, fit = orbs[:1], r.one
        else:
            used, fit = orbs[1:], r.one
        chi2_true = numpy_wls(numpy_design(t, psi, f, used), w, s)[0]
        assert fit.chi2[i] <= chi2_true + 1e-6, (i, fit.chi2[i], chi2_true)


def test_recovers_binary_and_planet_periods_and_planet_mass(batch):
    r = batch["res"]
    sysc = batch["sim"].system
    m_bin = np.asarray(sysc.m1) + np.asarray(sysc.m2)
    mass = planet_mass_mj(r, np.append(m_bin, m_bin[2]), is_binary=np.append(IS_BIN, True))
    for i in np.flatnonzero(HAS_PL):
        o = true_orbits(batch, i)
        sigma = float(np.asarray(batch["sim"].sigma)[i, 0])
        sn = float(snr(o.planet.a_mas, sigma, r.n_obs[i]))
        assert sn > 20  # these planets are well above any detection threshold
        planet = orbit_solution(r.two, 1) if IS_BIN[i] else orbit_solution(r.one, 0)
        p_fit = planet.period_day[i]
        # period: σ_P/P ~ P/(π T S/N) ≲ 1% for P ≲ T at S/N ≥ 20; 5% allows for P ~ T/2
        assert abs(p_fit / o.planet.period_day - 1) < 0.05, (i, p_fit, o.planet.period_day)
        # mass ∝ a₀ (M_p ≪ M_bin): σ_a/a ≈ 1/√(Δχ²) ≲ 10% here (Δχ² ≳ 100); a 25% bound
        assert abs(mass[i] / M_P[i] - 1) < 0.25, (i, mass[i], M_P[i])
        # Δχ² should be the planet signal's power left after the model without it,
        # ||P⊥ s/σ||², plus noise: the cross term 2 sᵀn/σ² has sd 2√(Δχ²) and the extra
        # parameters and the search add ~χ²₆ ≲ 25; allow 4 sd + 25
        t, psi, f, _, s = row(batch, i)
        base = [(o.binary.period_day, o.binary.ecc, o.binary.t_peri_day)] if IS_BIN[i] else []
        dw = numpy_design(t, psi, f, base) / s[:, None]
        pl_true = (o.planet.period_day, o.planet.ecc, o.planet.t_peri_day)
        sig = numpy_design(t, psi, f, [pl_true])[:, 5:] @ numpy_thiele_innes(o.planet) / s
        left = sig - dw @ np.linalg.lstsq(dw, sig, rcond=None)[0]
        expect = left @ left
        assert abs(r.delta_chi2_planet[i] - expect) < 4 * np.sqrt(expect) + 25, (
            i, r.delta_chi2_planet[i], expect)
        if IS_BIN[i]:
            b = orbit_solution(r.two, 0)
            assert abs(b.period_day[i] / o.binary.period_day - 1) < 0.005
            np.testing.assert_allclose(b.a_mas[i], o.binary.a_mas, rtol=0.05)


def test_orbit_orientation_of_a_strong_single_star_planet(batch):
    i = 11  # 5 M_J at 25 pc around a single 0.8 M☉ star
    o = true_orbits(batch, i)
    sol = orbit_solution(batch["res"].one, 0)
    # inclination and node (mod π) within 0.15 rad: a₀/σ_a ~ S/N ≳ 100 here
    assert abs(sol.inc[i] - o.planet.inc) < 0.15
    dn = np.angle(np.exp(2j * (sol.node[i] - o.planet.node))) / 2
    assert abs(dn) < 0.15


def test_planet_free_systems_stay_below_any_sensible_threshold(batch):
    # the null Δχ² after a search over ~10³ trials has median ~15–20 and a tail falling as
    # ~e^{−x/2}: Δχ² > 60 would have probability ~10⁻⁷ per system
    r = batch["res"]
    null = r.delta_chi2_planet[:16][~HAS_PL]
    assert np.all(null < 60), null
    # and the binaries' orbits themselves are found (α ≫ σ for all of them here)
    for i in np.flatnonzero(IS_BIN & ~HAS_PL):
        o = true_orbits(batch, i)
        assert abs(r.one.period_day[i, 0] / o.binary.period_day - 1) < 0.005


def test_eccentric_one_year_binary_is_not_a_planet():
    """A planet-free binary at P ≈ 1 yr, e = 0.58 (tests/data/README.md): its circular
    periodogram peaks a grid step off its period, where the old one-orbit fit stalled at
    e ≈ 0.05 (χ²₁ = 302 for 147 transits) and the second orbit took the eccentricity's
    harmonic, Δχ² = 105 — a false detection at any survey threshold."""
    d = np.load(Path(__file__).resolve().parents[1] / "data" / "null_binary_eccentric_one_year.npz")
    r = fit_cascade(d["t_day"], d["psi"], d["parallax_factor"], d["w_mas"], d["sigma_mas"])
    assert abs(r.one.period_day[0] / d["p_bin_day"] - 1) < 0.01
    assert abs(r.one.ecc[0] - d["e_bin"]) < 0.05
    assert r.one.chi2 < d["t_day"].size + 3 * np.sqrt(2 * d["t_day"].size)
    assert r.delta_chi2_planet < 45


def test_two_orbit_model_is_hierarchical_and_ordered(batch):
    # inner orbit first; the periods differ by at least planet_min_ratio (P-type stability)
    p = batch["res"].two.period_day
    assert np.all(p[:, 0] < p[:, 1])
    assert np.all(p[:, 1] >= FitConfig().planet_min_ratio * p[:, 0] * (1 - 1e-9))


def test_padding_and_transit_order_do_not_matter(batch):
    # row 16 is system 2 with shuffled transits among NaN padding: sums in another order agree
    # to ~1e-12 relative, so the whole cascade must follow the same path
    r = batch["res"]
    np.testing.assert_allclose(r.two.chi2[16], r.two.chi2[2], rtol=1e-8)
    np.testing.assert_allclose(r.two.period_day[16], r.two.period_day[2], rtol=1e-8)
    np.testing.assert_allclose(r.two.linear[16], r.two.linear[2], rtol=1e-6, atol=1e-9)


# --- pieces ------------------------------------------------------------------------------------


def toy(n=80, seed=3):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(-900, 900, n))
    psi = rng.uniform(-np.pi, np.pi, n)
    f = 0.8 * np.sin(2 * np.pi * t / 365.25) * np.cos(psi) + 0.3 * np.sin(psi)
    sigma = rng.uniform(0.05, 0.1, n)
    w = rng.normal(0, 1, n) * sigma + 0.3 * np.sin(psi + 2 * np.pi * t / 77.0)
    return t, psi, f, w, sigma


def test_schur_complement_delta_chi2_equals_a_refit():
    t, psi, f, w, sigma = toy()
    data = {"t": jnp.asarray(t), "psi": jnp.asarray(psi), "f": jnp.asarray(f),
            "w": jnp.asarray(w), "sw": jnp.asarray(1 / sigma)}
    held = jnp.asarray([np.log(300.0), 0.3, 0.4])  # a held orbit in the base model
    base = periodogram._base(data, [held])
    p_h, e_h, phi_h = (float(v) for v in core._u_to_elements(held))
    orb_h = (p_h, e_h, -phi_h * p_h / (2 * np.pi))
    chi2_base = numpy_wls(numpy_design(t, psi, f, [orb_h]), w, sigma)[0]
    np.testing.assert_allclose(base.chi2, chi2_base, rtol=1e-10)
    trials = [(77.0, 0.0, 0.0), (77.0, 0.4, -20.0), (13.3, 0.8, 5.0), (2000.0, 0.2, 100.0)]
    xs, ys = zip(*(numpy_xy(t, *trial) for trial in trials), strict=True)
    got = periodogram._added_dchi2(base, jnp.asarray(np.stack(xs)), jnp.asarray(np.stack(ys)))
    for k, trial in enumerate(trials):
        chi2 = numpy_wls(numpy_design(t, psi, f, [orb_h, trial]), w, sigma)[0]
        np.testing.assert_allclose(got[k], chi2_base - chi2, rtol=1e-7, atol=1e-7)


def test_linearised_held_orbit_equals_a_refit_with_derivative_columns():
    # linearize=True adds (∂D/∂u) x̂ of the held orbit to the base: compare with a NumPy refit
    # whose derivative columns come from central differences (step 1e-6: error ~1e-12 · D‴)
    t, psi, f, w, sigma = toy()
    data = {"t": jnp.asarray(t), "psi": jnp.asarray(psi), "f": jnp.asarray(f),
            "w": jnp.asarray(w), "sw": jnp.asarray(1 / sigma)}
    held = np.array([np.log(77.5), 0.3, -0.2])

    def orbit_cols(u):
        p, e, phi0 = np.exp(u[0]), u[1] ** 2 + u[2] ** 2, np.arctan2(u[2], u[1])
        return numpy_design(t, psi, f, [(p, e, -phi0 * p / (2 * np.pi))])[:, 5:]

    d_held = np.concatenate([numpy_design(t, psi, f, []), orbit_cols(held)], axis=1)
    x = numpy_wls(d_held, w, sigma)[1]
    h = 1e-6
    deriv = [(orbit_cols(held + h * e) - orbit_cols(held - h * e)) @ x[5:] / (2 * h)
             for e in np.eye(3)]
    d_lin = np.concatenate([d_held, np.stack(deriv, axis=1)], axis=1)
    base = periodogram._base(data, [jnp.asarray(held)], linearize=True)
    chi2_lin = numpy_wls(d_lin, w, sigma)[0]
    np.testing.assert_allclose(base.chi2, chi2_lin, rtol=1e-7)
    trial = (300.0, 0.2, 40.0)
    x_t, y_t = numpy_xy(t, *trial)
    got = periodogram._added_dchi2(base, jnp.asarray(x_t[None]), jnp.asarray(y_t[None]))[0]
    cols = numpy_design(t, psi, f, [trial])[:, 5:]
    chi2 = numpy_wls(np.concatenate([d_lin, cols], axis=1), w, sigma)[0]
    np.testing.assert_allclose(got, chi2_lin - chi2, rtol=1e-6, atol=1e-6)


def test_periodogram_peaks_at_the_injected_period_and_matches_refits():
    t, psi, f, w, sigma = toy()
    data = {"t": jnp.asarray(t), "psi": jnp.asarray(psi), "f": jnp.asarray(f),
            "w": jnp.asarray(w), "sw": jnp.asarray(1 / sigma)}
    g = frequency_grid(1800.0)
    nu, power, _ = periodogram._periodogram(data, periodogram._base(data, []), g.nu0, g.dnu,
                                            g.n_uniform, g.tail, 512)
    nu, power = np.asarray(nu), np.asarray(power)
    assert abs(1 / nu[np.argmax(power)] / 77.0 - 1) < 0.01
    chi2_5 = numpy_wls(numpy_design(t, psi, f, []), w, sigma)[0]
    for k in (0, 17, 1000, g.n_uniform - 1, nu.size - 1):  # block edges and the tail included
        chi2 = numpy_wls(numpy_design(t, psi, f, [(1 / nu[k], 0.0, 0.0)]), w, sigma)[0]
        np.testing.assert_allclose(power[k], chi2_5 - chi2, rtol=1e-6, atol=1e-6)


def test_held_orbit_periodogram_from_the_shared_five_parameter_gram_equals_refits():
    # a search with a held (linearised) orbit reuses the five-parameter search's S₅ and removes
    # only its own further basis columns: the same Δχ² as computing S from scratch, and as the
    # direct Schur complement (checked against NumPy refits by the tests above)
    t, psi, f, w, sigma = toy()
    w = w + 0.4 * np.cos(psi + 2 * np.pi * t / 410.0)  # a second signal for the held orbit
    data = {"t": jnp.asarray(t), "psi": jnp.asarray(psi), "f": jnp.asarray(f),
            "w": jnp.asarray(w), "sw": jnp.asarray(1 / sigma)}
    g = frequency_grid(1800.0)
    _, _, gram5 = periodogram._periodogram(data, periodogram._base(data, []), g.nu0, g.dnu,
                                           g.n_uniform, g.tail, 128)
    held = jnp.asarray([np.log(77.3), 0.2, -0.1])
    base = periodogram._base(data, [held], linearize=True)
    nu, shared, none = periodogram._periodogram(data, base, g.nu0, g.dnu, g.n_uniform, g.tail,
                                                128, gram5)
    assert none is None
    _, direct, _ = periodogram._periodogram(data, base, g.nu0, g.dnu, g.n_uniform, g.tail, 128)
    shared, direct = np.asarray(shared), np.asarray(direct)
    assert abs(nu[np.argmax(shared)] - 1 / 410.0) <= g.dnu  # within a grid step
    np.testing.assert_allclose(shared, direct, rtol=1e-9, atol=1e-9 * direct.max())
    for k in (0, 127, 128, g.n_uniform - 1, nu.size - 1):  # block edges and the tail
        x_t, y_t = np.cos(2 * np.pi * nu[k] * t), np.sin(2 * np.pi * nu[k] * t)
        ref = periodogram._added_dchi2(base, jnp.asarray(x_t[None]), jnp.asarray(y_t[None]))[0]
        np.testing.assert_allclose(shared[k], ref, rtol=1e-7, atol=1e-7)


def test_peaks_are_local_maxima_in_frequency():
    nu = jnp.asarray([0.5, 0.1, 0.2, 0.3, 0.4])  # unsorted on purpose
    power = jnp.asarray([1.0, 5.0, 4.0, 6.0, 2.0])  # in frequency order: 5, 4, 6, 2, 1
    idx = np.asarray(periodogram._peaks(nu, power, jnp.ones(5, bool), 2))
    assert set(nu[idx].tolist()) == {0.1, 0.3}


def test_frequency_grid():
    cfg = FitConfig()
    span = 2000.0
    g = frequency_grid(span, cfg)
    assert g.dnu == pytest.approx(1 / (cfg.oversample * span))
    p = trial_periods(span, cfg)
    assert p.min() >= cfg.p_min_day and p.min() < cfg.p_min_day * 1.01
    assert p.max() == pytest.approx(cfg.p_max_span * span)
    assert np.all(np.diff(p) > 0)
    # at least oversample trials per 1/T everywhere in frequency
    assert np.max(np.diff(np.sort(1 / p))) <= g.dnu * (1 + 1e-9)


def test_padded_length_ladder():
    assert [padded_length(n) for n in (10, 33, 50, 64, 65, 97, 129, 193, 257)] == [
        32, 48, 64, 64, 96, 128, 192, 256, 384]


def test_chunk_plan_sorts_by_length_and_fills_all_but_the_last_chunk():
    n_obs = np.array([100, 20, 70, 30, 40, 90, 60, 50, 33, 65])
    plan = chunk_plan(n_obs, 4, 120)
    sel = [list(s) for s, _ in plan]
    assert sel == [[1, 3, 8, 4], [7, 6, 9, 2], [5, 0]]  # ascending n_obs, one part-filled
    # padded_length of each chunk's longest, also beyond the row width (padded_length(100) =
    # 128 > 120: fit_cascade pads the rows), so that a call compiles only the ladder's widths
    assert [w for _, w in plan] == [48, 96, 128]
    assert sorted(np.concatenate(sel)) == list(range(10))
    flat = chunk_plan(n_obs, 4, 120, bucket=False)
    assert [list(s) for s, _ in flat] == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert {w for _, w in flat} == {120}


def test_input_validation():
    t, psi, f, w, sigma = toy(n=10)
    with pytest.raises(ValueError, match="fewer than 14"):
        fit_cascade(t, psi, f, w, sigma)
    with pytest.raises(ValueError, match="share a shape"):
        fit_cascade(t, psi[:-1], f, w, sigma)


def test_false_alarm_threshold_on_a_known_tail():
    # Δχ² ~ 10 + Exp(scale 2): P(> x) = exp(−(x − 10)/2), so x(fap) = 10 − 2 ln fap
    rng = np.random.default_rng(1)
    x = 10 + rng.exponential(2.0, 20000)
    for fap in (1e-3, 1e-6):
        th = false_alarm_threshold(x, fap, tail_fraction=0.1)
        truth = 10 - 2 * np.log(fap)
        assert abs(th.value - truth) < 4 * th.error + 0.05, (th, truth)
        assert th.error > 0
    # empirical branch for fap above the tail fraction
    th = false_alarm_threshold(x, 0.5)
    assert th.value == pytest.approx(np.quantile(x, 0.5)) and th.error == 0.0
    # observed exceedances at fap = 1e-3 follow the binomial (20 expected, 5σ ≈ 22)
    th = false_alarm_threshold(x, 1e-3)
    assert abs(th.n_above - 20) < 5 * np.sqrt(20)
