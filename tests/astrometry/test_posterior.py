"""Per-detection posteriors from epoch astrometry (gaiacbp.astrometry.posterior): the model
against a plain reference, the interim-prior weights, the detection table
(gaiacbp.survey.detections.detection_table), Laplace against NUTS and the coverage of the
Laplace intervals."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaiacbp.astrometry import posterior as post
from gaiacbp.astrometry.epochs import EpochBatch
from gaiacbp.astrometry.fitting import CascadeResult, ModelFit
from gaiacbp.astrometry.model import (
    CircumbinarySystem,
    design_matrix,
    reflex_semimajor_axis_mas,
    system_orbits,
    thiele_innes,
)
from gaiacbp.astrometry.posterior import core
from gaiacbp.astrometry.simulate import simulate_along_scan
from gaiacbp.inference.catalogue import detection_columns
from gaiacbp.survey.detections import detection_table

# ----------------------------------------------------------------------------- helpers


def synthetic_epochs(rng, n_pairs: int):
    """Pairs of transits (1.78 h apart) at random times over the DR4 window, random scan
    angles, parallax factors of a circular Earth orbit (benchmarks/coverage_epochs.py)."""
    t0 = np.sort(rng.uniform(-1070.0, 935.0, n_pairs))
    t = np.stack([t0, t0 + 0.074], 1).ravel()
    psi = np.repeat(rng.uniform(-np.pi, np.pi, n_pairs), 2)
    lam = np.deg2rad(280.0 + 360.0 * t / 365.25)
    ra, dec, eps = rng.uniform(0, 2 * np.pi), np.arcsin(rng.uniform(-1, 1)), np.deg2rad(23.44)
    b = np.stack([np.cos(lam), np.sin(lam) * np.cos(eps), np.sin(lam) * np.sin(eps)])
    p = np.array([-np.sin(ra), np.cos(ra), 0.0])
    q = np.array([-np.sin(dec) * np.cos(ra), -np.sin(dec) * np.sin(ra), np.cos(dec)])
    return t, psi, -(p @ b) * np.sin(psi) - (q @ b) * np.cos(psi)


def truth_result(system, is_binary):
    """A CascadeResult holding the true elements, a stand-in for the cascade's fit: ``two``
    the binary and the planet, ``one`` the planet alone for a single star (the binary alone
    for a binary, as the cascade's one-orbit model; only ``two`` is read then)."""
    o = system_orbits(system)

    def fit(orbs):
        lin = [np.asarray(o.astrometry, float)]
        lin += [np.asarray(thiele_innes(k.a_mas, k.omega, k.node, k.inc), float) for k in orbs]
        lin = np.concatenate([np.moveaxis(x, 0, -1) for x in lin], axis=-1)
        n = lin.shape[-1]
        return ModelFit(chi2=np.zeros(lin.shape[:-1]), linear=lin,
                        linear_cov=np.broadcast_to(np.eye(n), (*lin.shape, n)),
                        period_day=np.stack([np.asarray(k.period_day) for k in orbs], -1),
                        ecc=np.stack([np.asarray(k.ecc) for k in orbs], -1),
                        t_peri_day=np.stack([np.asarray(k.t_peri_day) for k in orbs], -1))

    two = fit([o.binary, o.planet])
    one = fit([o.binary] if is_binary else [o.planet])
    z = np.zeros(np.shape(o.planet.period_day))
    return CascadeResult(one, one, two, z, z, z, z), o


def simulate(key, system, epochs, snr):
    """Noisy abscissae with σ set so that the planet has the analytic S/N ``snr``."""
    t, psi, f = epochs
    a = float(reflex_semimajor_axis_mas(system.m1 + system.m2, system.m_planet_mj,
                                        system.p_planet, system.distance))
    sigma = a * np.sqrt(t.size) / snr
    sim = simulate_along_scan(key, system, t, psi, f, sigma_mas=sigma)
    return EpochBatch(t, psi, f, np.asarray(sim.w), np.asarray(sim.sigma),
                      np.ones(t.size, bool)), sim.system


# ----------------------------------------------------------------------------- model


def test_thiele_innes_volume_element():
    """dA dB dF dG = C a³ sin² i da dcos i dω dΩ (the interim weight's Jacobian): the ratio
    |det J| / (a³ sin² i) is one constant over random orbits, to 1e-9; with a² instead of a³ it
    would vary by the spread of a (a factor ~10 here)."""
    def ti(p):
        a, cos_i, w, n = p
        return jnp.stack(thiele_innes(a, w, n, jnp.arccos(cos_i)))

    rng = np.random.default_rng(1)
    pts = np.stack([rng.uniform(0.1, 2.0, 50), rng.uniform(-0.99, 0.99, 50),
                    rng.uniform(0, 2 * np.pi, 50), rng.uniform(0, 2 * np.pi, 50)], 1)
    det = np.abs(np.linalg.det(np.asarray(jax.jit(jax.vmap(jax.jacfwd(ti)))(jnp.asarray(pts)))))
    ratio = det / (pts[:, 0] ** 3 * (1 - pts[:, 1] ** 2))
    assert np.ptp(ratio) / np.mean(ratio) < 1e-9, ratio
    wrong = det / (pts[:, 0] ** 2 * (1 - pts[:, 1] ** 2))
    assert np.ptp(wrong) / np.mean(wrong) > 1.0


def test_log_posterior_matches_plain_reference():
    """ln p(θ) equals a plain NumPy Gaussian log-likelihood built from model.design_matrix with
    the unrotated Thiele–Innes constants and T_peri = −φ₀P/2π (an independent path through the
    phase rotation), plus the prior's constant; to 1e-9 relative."""
    rng = np.random.default_rng(2)
    t, psi, f = synthetic_epochs(rng, 40)
    sigma = rng.uniform(0.05, 0.1, t.size)
    w = rng.normal(0, 1, t.size)
    mask = np.ones(t.size, bool)
    mask[:3] = False
    data = post.epoch_data_dict(t, psi, f, w, sigma, mask)
    bounds = post.Bounds(jnp.log(jnp.array([2.0, 60.0])), jnp.log(jnp.array([6000.0, 6000.0])),
                         0.95)
    period, ecc, phi0 = np.array([37.0, 410.0]), np.array([0.2, 0.45]), np.array([1.0, -2.3])
    x_rot = rng.normal(0, 1, 13)
    hk = np.sqrt(ecc)[:, None] * np.stack([np.cos(phi0), np.sin(phi0)], 1)
    theta = np.concatenate([np.stack([np.log(period), hk[:, 0], hk[:, 1]], 1).ravel(), x_rot])
    # reference: unrotate (A', F') and (B', G') by φ₀
    x = x_rot.copy()
    for j in range(2):
        a, b, fc, g = x_rot[5 + 4 * j: 9 + 4 * j]
        c, s = np.cos(phi0[j]), np.sin(phi0[j])
        x[5 + 4 * j: 9 + 4 * j] = [a * c - fc * s, b * c - g * s, a * s + fc * c, b * s + g * c]
    tp = -phi0 * period / (2 * np.pi)
    d = np.asarray(design_matrix(t, psi, f, [(period[j], ecc[j], tp[j]) for j in range(2)]))
    r = ((w - d @ x) / sigma)[mask]
    ref = (-0.5 * np.sum(r**2) - np.sum(np.log(sigma[mask] * np.sqrt(2 * np.pi)))
           - np.sum(np.log(np.log(6000.0) - np.log([2.0, 60.0]))) - 2 * np.log(np.pi * 0.95))
    log_p = jax.jit(post.log_posterior, static_argnums=3)
    assert float(log_p(jnp.asarray(theta), data, bounds, 2)) == pytest.approx(ref, rel=1e-9)
    # outside the support: e ≥ e_max, or P below the range
    for i, value in ((1, 1.0), (3, np.log(30.0))):
        bad = theta.copy()
        bad[i] = value
        assert float(log_p(jnp.asarray(bad), data, bounds, 2)) == -np.inf


def test_numpyro_model_density_and_jacobian():
    """The NumPyro model's log density at z equals ln p(η = loc + L z) (the affine map's
    constant determinant aside), and ln p(η) = ln p(θ(η)) + ln|det ∂θ/∂η| with the determinant
    from jax.jacfwd — to 1e-9."""
    from numpyro.infer.util import log_density

    rng = np.random.default_rng(3)
    t, psi, f = synthetic_epochs(rng, 30)
    data = post.epoch_data_dict(t, psi, f, rng.normal(0, 1, t.size), np.full(t.size, 0.3),
                                np.ones(t.size, bool))
    bounds = post.Bounds(jnp.log(jnp.array([2.0])), jnp.log(jnp.array([6000.0])), 0.95)
    dim = 12
    loc = jnp.asarray(rng.normal(0, 0.5, dim))
    scale = jnp.asarray(np.tril(rng.normal(0, 0.1, (dim, dim))) + np.eye(dim))
    z = jnp.asarray(rng.normal(0, 1, dim))
    @jax.jit
    def values(z):
        lp_model, _ = log_density(partial(post.epoch_model, n_orb=1),
                                  (data, bounds, loc, scale), {}, {"z": z})
        eta = loc + scale @ z
        theta_fn = partial(core._theta_from_eta, bounds=bounds, n_orb=1)
        theta, log_jac = theta_fn(eta)
        det = jnp.linalg.det(jax.jacfwd(lambda e: theta_fn(e)[0])(eta))
        return (lp_model, post.log_posterior_eta(eta, data, bounds, 1), log_jac,
                jnp.log(jnp.abs(det)), post.log_posterior(theta, data, bounds, 1))

    lp_model, lp_eta, log_jac, log_det, lp_theta = (float(x) for x in values(z))
    assert lp_model == pytest.approx(lp_eta, rel=1e-9)
    assert log_jac == pytest.approx(log_det, rel=1e-9)
    assert lp_eta == pytest.approx(lp_theta + log_det, rel=1e-9)


# ----------------------------------------------------------------------------- interim prior


def test_interim_weights_give_uniform_mass_and_isotropic_normal():
    """Draws flat in the (rotated) Thiele–Innes constants inside a 4-ball of radius R, weighted
    by the interim weight and kept where a < R/√2 (there every inclination is inside the ball),
    have a uniform mass, a uniform cos i and a uniform node: weighted means of M, cos² i and
    cos 2Ω within 4 Monte-Carlo standard errors of the uniform values (M: its range's mid-point,
    1/3, 0). Unweighted, cos² i is far off (flat TI ∝ sin² i: ⟨cos² i⟩ = 1/5)."""
    rng = np.random.default_rng(4)
    n, radius = 100_000, 1.0
    v = rng.normal(size=(n, 4))
    v *= (radius * rng.uniform(size=(n, 1)) ** 0.25 / np.linalg.norm(v, axis=1, keepdims=True))
    theta = np.zeros((n, 12))
    theta[:, 0] = np.log(500.0)
    theta[:, 1:3] = [0.3, 0.4]  # e = 0.25
    theta[:, 5] = 10.0  # parallax [mas]
    theta[:, 8:12] = v
    der = jax.jit(jax.vmap(partial(core._derive, n_orb=1, m_bin=1.0)))(jnp.asarray(theta))
    a, inc = np.asarray(der["a_mas"][:, 1]), np.asarray(der["inc"][:, 1])
    node, mass = np.asarray(der["node"][:, 1]), np.asarray(der["mass_mj"])
    keep = a < radius / np.sqrt(2.0)
    lw = np.asarray(der["log_weight"])[keep]
    w = np.exp(lw - lw.max())
    w /= w.sum()
    ess = 1.0 / np.sum(w**2)
    m_lo, m_hi = 0.0, mass[keep].max()

    def check(x, target, sd):
        mean = np.sum(w * x)
        assert abs(mean - target) < 4.0 * sd / np.sqrt(ess), (mean, target, ess)

    check(mass[keep], 0.5 * (m_lo + m_hi), (m_hi - m_lo) / np.sqrt(12))
    check(np.cos(inc[keep]) ** 2, 1 / 3, np.sqrt(4 / 45))
    check(np.cos(2 * node[keep]), 0.0, np.sqrt(0.5))
    assert abs(np.mean(np.cos(inc[keep]) ** 2) - 1 / 3) > 0.1


def test_detection_table_format_and_node_mixture():
    """The table reads back through inference.catalogue.detection_columns; phi_samples take
    each candidate about half the time; resampling follows the weights (a draw with weight
    −∞ never appears)."""
    rng = np.random.default_rng(5)
    n, s = 3, 2000
    inc = np.stack([np.full((n, s), 1.0), np.full((n, s), 0.6)], -1) + rng.normal(0, 0.02,
                                                                                  (n, s, 2))
    node = np.stack([np.full((n, s), 0.3), np.full((n, s), 1.2)], -1) + rng.normal(0, 0.02,
                                                                                   (n, s, 2))
    node[0, :, 0] = np.mod(-0.01 + rng.normal(0, 0.02, s), np.pi)  # straddles 0/180°
    mass = rng.normal(2.0, 0.1, (n, s))
    log_w = np.zeros((n, s))
    mass[:, :10] = 99.0
    log_w[:, :10] = -np.inf
    nan = np.full((n, s, 2), np.nan)
    p = post.PosteriorSamples(
        period_day=np.stack([np.full((n, s), 50.0), rng.normal(400, 1, (n, s))], -1),
        ecc=np.full((n, s, 2), 0.2), t_peri_day=nan, linear=np.full((n, s, 13), np.nan),
        a_mas=nan, omega=nan, node=node, inc=inc, mass_mj=mass, log_weight=log_w,
        log_laplace_ratio=np.zeros((n, s)), is_binary=np.ones(n, bool), m_bin=np.ones(n),
        method="test", laplace_ess=np.ones(n), laplace_chi2_ratio=np.ones(n),
        hessian_ok=np.ones(n, bool), r_hat=nan[:, 0, 0],
        ess=nan[:, 0, 0], n_divergent=np.zeros(n, int))
    table = detection_table(p, ["a", "b", "c"], key=jax.random.key(0), n_samples=500)
    cols, host = detection_columns(table, np.array(["c", "b", "a"]))
    assert host.tolist() == [2, 1, 0]
    assert cols["mass_samples"].shape == cols["phi_samples"].shape == (3, 500)
    assert cols["period_samples"].shape == (3, 500)
    assert np.all(cols["mass_samples"] < 50.0)
    phi1, phi2 = (np.rad2deg(np.median(x, 1)) for x in post.mutual_inclinations(p))
    near1 = np.abs(cols["phi_samples"] - phi1[:, None]) < 5.0
    near2 = np.abs(cols["phi_samples"] - phi2[:, None]) < 5.0
    assert np.all(near1 | near2)
    frac = near1.mean(1)
    assert np.all(np.abs(frac - 0.5) < 0.1), frac  # binomial sd 0.022 for 500 draws
    # the node straddling 0/180° is summarised near 179.4°, not near 90°
    assert abs(float(table["node_bin"][0].value) - 179.4) < 1.0
    assert float(table["inc_planet"][0].value) == pytest.approx(np.rad2deg(0.6), abs=0.3)


# ----------------------------------------------------------------------------- sampling


def _single_star_batch(n, seed, snr_range=(20.0, 100.0), p_range=(100.0, 1500.0),
                       e_range=(0.1, 0.5)):
    """``n`` single stars with a planet (each its own epochs), simulated at S/N in range,
    periods log-uniform and eccentricities uniform in their ranges."""
    rng = np.random.default_rng(seed)
    keys = jax.random.split(jax.random.key(seed), n)
    n_pairs = 40
    out = {k: [] for k in ("t", "psi", "f", "w", "sigma", "snr", "system")}
    for i in range(n):
        snr = float(np.exp(rng.uniform(*np.log(snr_range))))
        system = CircumbinarySystem(
            m1=float(rng.uniform(0.7, 1.2)), m_planet_mj=float(np.exp(rng.uniform(0, 2.5))),
            p_planet=float(np.exp(rng.uniform(*np.log(p_range)))),
            e_planet=float(rng.uniform(*e_range)), distance=float(rng.uniform(20, 100)),
            inc_planet=float(np.arccos(rng.uniform(-1, 1))), pmra=5.0, pmdec=-3.0, beta=0.0)
        data, sys_c = simulate(keys[i], system, synthetic_epochs(rng, n_pairs), snr)
        for k, v in zip(("t", "psi", "f", "w", "sigma"), data[:5], strict=True):
            out[k].append(v)
        out["system"].append(sys_c)
        out["snr"].append(snr)
    stacked = jax.tree_util.tree_map(lambda *x: np.stack(x), *out["system"])
    data = EpochBatch(*(np.stack(out[k]) for k in ("t", "psi", "f", "w", "sigma")),
                      np.ones((n, 2 * n_pairs), bool))
    return data, stacked, np.asarray(out["snr"])


def test_laplace_coverage_single_stars():
    """48 single stars with a planet at S/N 20–100 (40 transit pairs each), started from the
    truth: the 90% intervals of the Laplace draws under the interim prior cover the true mass,
    period, eccentricity and inclination in ≥ 38 of 48 systems (expected 43.2 ± 2.1; 38 is
    2.5σ low), and the median standardised error of mass, period and inclination is within
    ±0.4 (its sd is ≈ 0.18). Intervals half as wide would cover ~59% (28 of 48) and fail. The
    eccentricity's median is biased upwards (z ≈ 0.6 here: e ≥ 0 and a prior reaching 0.95
    against injections in [0.1, 0.5], the Lucy & Sweeney 1971 bias), so only its coverage is
    tested."""
    n = 48
    data, systems, snr = _single_star_batch(n, seed=11)
    res, _ = truth_result(systems, is_binary=False)
    lap = post.laplace_posterior(data, res, is_binary=False, m_bin=np.asarray(systems.m1),
                                 key=jax.random.key(1), n_samples=2000, chunk_size=n)
    assert lap.mass_mj.shape == (n, 2000) and np.all(lap.hessian_ok)
    assert np.all(np.isnan(lap.period_day[:, :, 0]))  # no binary orbit
    truth = {"mass": np.asarray(systems.m_planet_mj), "period": np.asarray(systems.p_planet),
             "ecc": np.asarray(systems.e_planet), "inc": np.asarray(systems.inc_planet)}
    draws = {"mass": lap.mass_mj, "period": lap.period_day[..., 1], "ecc": lap.ecc[..., 1],
             "inc": lap.inc[..., 1]}
    idx = post.resample_indices(jax.random.key(2), lap.log_weight, 2000)
    for name, x in draws.items():
        xr = np.take_along_axis(x, idx, 1)
        lo, med, hi = np.percentile(xr, [5, 50, 95], axis=1)
        covered = np.sum((lo <= truth[name]) & (truth[name] <= hi))
        z = np.median((med - truth[name]) / xr.std(1))
        assert covered >= 38, (name, covered)
        if name != "ecc":  # e: biased upwards by the e ≥ 0 boundary (see the docstring)
            assert abs(z) < 0.4, (name, z)
    # a 10% host-mass error adds (2/3) × 10% to σ_M/M in quadrature (M_p³/M_bin² ∝ a³/P²,
    # M_p ≪ M_bin): the median of the sd ratio is within 5% of the expected ratio
    lap_m = post.laplace_posterior(data, res, is_binary=False, m_bin=np.asarray(systems.m1),
                                   m_bin_err=0.1 * np.asarray(systems.m1),
                                   key=jax.random.key(1), n_samples=2000, chunk_size=n)
    idx_m = post.resample_indices(jax.random.key(2), lap_m.log_weight, 2000)
    sd0 = np.take_along_axis(lap.mass_mj, idx, 1).std(1)
    sd1 = np.take_along_axis(lap_m.mass_mj, idx_m, 1).std(1)
    expect = np.sqrt(sd0**2 + (0.1 * 2.0 / 3.0 * np.median(lap.mass_mj, 1)) ** 2) / sd0
    assert np.median(sd1 / sd0 / expect) == pytest.approx(1.0, abs=0.05)
    # σ_M/M against the rule of thumb √2/(S/N): between 1 and 3 times it (measured ≈ 2 here:
    # the rule ignores the fitted period, eccentricity and phase)
    frac = np.take_along_axis(lap.mass_mj, idx, 1).std(1) / truth["mass"] * snr / np.sqrt(2)
    assert 1.0 < np.median(frac) < 3.0, np.median(frac)


def test_conditional_laplace_at_a_fixed_period_removes_the_partial_orbit_bias():
    """48 single stars with planets on orbits longer than the data (P = 1.2–3 × the ~2000-d
    span, e < 0.2, S/N 30–100, 40 transit pairs). The marginal Laplace masses (period free
    under the fitting prior, fitted at the truth) are low: median ln(M̂/M) = −0.35, z = −0.94.
    Conditional on the true period (``planet_period_day``, the fixed-k likelihood's term), with
    the fit started 30 % off in period, the draws hold the period there and the masses are
    unbiased: median ln(M̂/M) = 0.004 (asserted within ±0.1), z = 0.04 (within ±0.4). The
    mode is found afresh at the fixed period (circular start, x' by least squares, Newton):
    kept at the fitted period's linear parameters instead, Newton stalled far from it on
    epoch-mock detections (masses off by 10–100×). Their 90 % intervals still cover only 37
    of 48 (0.77; the marginal's 37, 25 at e = 0): the Gaussian in (h, k) of a partial arc is
    too narrow, a known shortfall; the coverage is asserted ≥ 32 so that it does not get worse."""
    n = 48
    data, systems, _ = _single_star_batch(n, seed=12, snr_range=(30.0, 100.0),
                                          p_range=(2400.0, 6000.0), e_range=(0.0, 0.2))
    res, _ = truth_result(systems, is_binary=False)
    p_true, truth = np.asarray(systems.p_planet), np.asarray(systems.m_planet_mj)
    m_bin = np.asarray(systems.m1)

    def summary(lap):
        idx = post.resample_indices(jax.random.key(2), lap.log_weight, 2000)
        m = np.take_along_axis(lap.mass_mj, idx, 1)
        lo, med, hi = np.percentile(m, [5, 50, 95], axis=1)
        return (np.sum((lo <= truth) & (truth <= hi)), np.median(np.log(med / truth)),
                np.median((med - truth) / m.std(1)))

    marginal = post.laplace_posterior(data, res, is_binary=False, m_bin=m_bin,
                                      key=jax.random.key(1), n_samples=2000, chunk_size=n,
                                      span_day=2005.0)
    assert summary(marginal)[1] < -0.2
    off = res.one._replace(period_day=res.one.period_day * 0.7)
    lap = post.laplace_posterior(data, res._replace(one=off, two=off), is_binary=False,
                                 m_bin=m_bin, key=jax.random.key(1), n_samples=2000,
                                 chunk_size=n, span_day=2005.0, planet_period_day=p_true)
    keep = np.isfinite(lap.log_weight)
    assert np.allclose(lap.period_day[..., 1][keep],
                       np.broadcast_to(p_true[:, None], keep.shape)[keep])
    covered, log_ratio, z = summary(lap)
    assert abs(log_ratio) < 0.1 and abs(z) < 0.4, (log_ratio, z)
    assert covered >= 32, covered


@pytest.mark.slow
@pytest.mark.parametrize("binary", [False, True])
def test_laplace_matches_nuts_high_snr(binary):
    """On a high-S/N system (planet S/N 150, e = 0.35, i = 60°, P = 700 d; with a binary of
    P = 90 d) the Laplace approximation and NUTS agree: posterior means of mass, period,
    inclination and parallax within 0.2 σ_NUTS, of the eccentricity within 0.4 σ_NUTS,
    standard deviations within 15%. NUTS: 2 chains × 1000 draws, ESS ≳ 400 (Monte-Carlo error
    of a mean ≈ 0.05 σ, of an sd ≈ 4%); at S/N 150 the posterior's departures from a Gaussian
    are a few per cent, except that e = h² + k² is skewed against the Gaussian in (h, k)
    (measured: the Laplace mean of e higher by 0.22 σ for the single star, 0.29 σ with the
    binary; every other mean within 0.17 σ, every sd within 6%)."""
    rng = np.random.default_rng(21)
    system = CircumbinarySystem(
        m1=1.0, m2=0.5 if binary else 0.0, p_bin=90.0, e_bin=0.2, inc_bin=1.2, node_bin=0.4,
        omega_bin=2.0, t_peri_bin=-30.0, beta=0.05, m_planet_mj=3.0, p_planet=700.0,
        e_planet=0.35, inc_planet=np.deg2rad(60.0), node_planet=1.0, omega_planet=0.7,
        t_peri_planet=-200.0, distance=50.0, pmra=10.0, pmdec=-4.0)
    data, sys_c = simulate(jax.random.key(5), system, synthetic_epochs(rng, 50), 150.0)
    res, _ = truth_result(jax.tree_util.tree_map(lambda x: np.asarray(x), sys_c), binary)
    m_bin = 1.5 if binary else 1.0
    lap = post.laplace_posterior(data, res, is_binary=binary, m_bin=m_bin,
                                 key=jax.random.key(1), n_samples=8000)
    nuts = post.nuts_posterior(data, res, is_binary=binary, m_bin=m_bin, key=jax.random.key(2),
                               num_warmup=500, num_samples=1000)
    assert nuts.r_hat < 1.02 and nuts.ess > 250 and nuts.n_divergent == 0
    pairs = {"mass": (lap.mass_mj, nuts.mass_mj),
             "period": (lap.period_day[:, 1], nuts.period_day[:, 1]),
             "ecc": (lap.ecc[:, 1], nuts.ecc[:, 1]), "inc": (lap.inc[:, 1], nuts.inc[:, 1]),
             "parallax": (lap.linear[:, 2], nuts.linear[:, 2])}
    keep = np.isfinite(lap.log_weight)
    for name, (a, b) in pairs.items():
        a = a[keep]
        tol = 0.4 if name == "ecc" else 0.2
        assert abs(a.mean() - b.mean()) < tol * b.std(), (name, a.mean(), b.mean(), b.std())
        assert abs(a.std() / b.std() - 1.0) < 0.15, (name, a.std(), b.std())
