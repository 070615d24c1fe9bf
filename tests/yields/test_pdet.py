"""P_det from injection–recovery: the table, its detection model, and the one selection path
(forecast, mocks, likelihood) with a P_det that is not the step."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from astropy.table import Table
from scipy import stats

from gaiacbp.config import ConfigError, load_model, models_dir
from gaiacbp.io import PDET_TABLE_KIND, InputError, read_pdet_table
from gaiacbp.physics.orbits import mass_limit_mj
from gaiacbp.population.massfunction import survival
from gaiacbp.yields.injection import fit_logistic, pdet_grid
from gaiacbp.yields.pdet import detection_model, table_detection
from gaiacbp.yields.selection import (
    compress,
    compress_levels,
    detection_levels,
    detection_probability,
    detection_sum,
    level_increments,
    mass_grid,
    mass_limits,
    step_detection,
)

T_DAY = 5.0 * 365.25


def logistic_table(path, *, plateau=(1.0, 0.9, 0.6), snr50=(12.0, 15.0, 30.0), width=0.25,
                   x=(0.1, 0.5, 1.2), x_max=2.0, duration_day=T_DAY, n_snr=40):
    """A P_det table in the layout of gaiacbp pdet build, from known logistic curves."""
    s = np.exp(np.linspace(np.log(3.0), np.log(100.0), n_snr))
    mid = np.append(np.sqrt(s[1:] * s[:-1]), s[-1])
    prob = np.stack([e / (1 + np.exp(-(np.log(mid) - np.log(s50)) / width))
                     for e, s50 in zip(plateau, snr50, strict=True)])
    t = Table({"period_over_T": np.repeat(x, n_snr), "snr": np.tile(s, len(x)),
               "p_det": prob.ravel()})
    t.meta.update({"kind": PDET_TABLE_KIND, "x_max": x_max, "duration_day": duration_day,
                   "mission": "nominal"})
    t.write(path, format="ascii.ecsv", overwrite=True)
    return s, np.asarray(x), prob


@pytest.fixture
def table_path(tmp_path):
    path = tmp_path / "pdet.ecsv"
    logistic_table(path)
    return path


@pytest.fixture
def model():
    return load_model(models_dir() / "sahlmann2015.toml")


def _binaries(n, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.8, 2.2, n), np.exp(rng.uniform(np.log(5.0), np.log(600.0), n)),
            rng.uniform(10.0, 200.0, n), rng.uniform(20.0, 60.0, n), np.full(n, 70.0))


def test_step_detection_is_the_step_criterion_exactly(model):
    """One level of weight 1[P_p ≤ T]: the same M_lim, accessibility and compressed survey."""
    m_bin, p_bin, d, sig, n_meas = _binaries(3000)
    det = step_detection(20.0, T_DAY)
    lv = detection_levels(m_bin, p_bin, d, sig, n_meas, period_ratio=6.0, detection=det)
    m_lim, acc = mass_limits(m_bin, p_bin, d, sig, n_meas, period_ratio=6.0, snr_threshold=20.0,
                             duration_day=T_DAY)
    np.testing.assert_allclose(lv.m_lim[0], m_lim, rtol=1e-14)
    np.testing.assert_array_equal(lv.weight[0], np.asarray(acc, float))
    edges = mass_grid(0.31, 30.0, breaks_mj=(0.9474,))
    mf = model.planets.mass_function()
    a = detection_sum(compress(m_lim, acc, edges), mf)
    b = detection_sum(compress_levels(lv, edges), mf)
    np.testing.assert_allclose(b, a, rtol=1e-13)


def test_table_reads_as_a_monotone_detection_model(table_path):
    s, x, prob = logistic_table(table_path)
    det = table_detection(read_pdet_table(table_path, duration_day=T_DAY))
    np.testing.assert_allclose(det.snr, s)
    np.testing.assert_allclose(np.exp(det.log_x), x)
    np.testing.assert_allclose(det.prob, prob)
    # linear in ln x between nodes, constant outside them, zero beyond x_max
    inc = np.asarray(level_increments(det, np.array([0.05, 0.1, np.sqrt(0.05), 1.9, 2.1])
                                      * T_DAY))
    p = np.cumsum(inc, axis=0)[-1]
    np.testing.assert_allclose(p[[0, 1]], prob[0, -1])
    np.testing.assert_allclose(p[2], prob[0, -1] + 0.5 * (prob[1, -1] - prob[0, -1]))
    np.testing.assert_allclose(p[3], prob[2, -1])
    assert p[4] == 0.0
    assert np.all(inc >= 0)


def test_table_errors(tmp_path):
    path = tmp_path / "t.ecsv"
    s, x, prob = logistic_table(path)
    with pytest.raises(InputError, match="built for a mission of"):
        read_pdet_table(path, duration_day=10.5 * 365.25)
    bad = Table.read(path)
    bad["p_det"][5] = 0.0  # a dip: not monotone in S/N
    bad.write(path, overwrite=True)
    with pytest.raises(InputError, match="must not decrease with S/N"):
        read_pdet_table(path)
    other = Table({"a": [1.0]})
    other.write(tmp_path / "o.ecsv", format="ascii.ecsv")
    with pytest.raises(InputError, match="not a P_det table"):
        read_pdet_table(tmp_path / "o.ecsv")


def _powerlaw_integral(lo, hi, knots, slopes):
    """∫_lo^hi dN/dlnM d ln M for a continuous piecewise power law in M (numpy, exact)."""
    total = 0.0
    log_c = 0.0  # ln dN/dlnM at the start of each piece (continuity)
    for (a, b), s in zip(zip(knots[:-1], knots[1:], strict=True), slopes, strict=True):
        x0, x1 = max(lo, a), min(hi, b)
        if x1 > x0:
            u0, u1 = math.log(x0 / a), math.log(x1 / a)
            total += math.exp(log_c) * ((math.exp(s * u1) - math.exp(s * u0)) / s if s
                                        else u1 - u0)
        log_c += s * math.log(b / a)
    return total


def test_compressed_selection_with_a_table_matches_brute_force(model, table_path):
    """Σ_j ∫ p(M|Λ) P_det(S/N_j(M), x_j) dM with exact power-law integrals, binary by binary
    and level by level, against the compressed levels (Abel summation): relative error
    ≤ 1e-6."""
    det = table_detection(read_pdet_table(table_path))
    m_bin, p_bin, d, sig, n_meas = _binaries(40, seed=3)
    lv = detection_levels(m_bin, p_bin, d, sig, n_meas, period_ratio=6.0, detection=det)
    p = model.planets
    mf = p.mass_function()
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    got = float(detection_sum(compress_levels(lv, edges), mf)[0])
    knots = (p.mass_min_mj, p.mass_turn_mj, p.mass_max_mj)
    slopes = (p.mass_turn_slope, p.mass_slope)
    norm = _powerlaw_integral(knots[0], knots[-1], knots, slopes)
    p_level = np.cumsum(np.asarray(lv.weight), axis=0)  # P_det on each level, per binary
    brute = 0.0
    for j in range(len(m_bin)):
        ends = [*np.asarray(lv.m_lim[:, j]).tolist(), np.inf]
        for b in range(len(ends) - 1):
            brute += p_level[b, j] * _powerlaw_integral(ends[b], ends[b + 1], knots, slopes)
    brute /= norm
    assert 0.0 < brute < len(m_bin)
    assert got == pytest.approx(brute, rel=1e-6)


def test_detection_probability_is_the_step_function_of_the_levels(table_path):
    det = table_detection(read_pdet_table(table_path))
    m_bin, p_bin, d, sig, n_meas = _binaries(5, seed=1)
    lv = detection_levels(m_bin, p_bin, d, sig, n_meas, period_ratio=6.0, detection=det)
    p_pl = 6.0 * p_bin
    x = p_pl / T_DAY
    for m in (0.3, 1.0, 3.0, 10.0):
        got = np.asarray(detection_probability(m, lv))
        snr = np.array([20.0 * m / float(mass_limit_mj(mb, pp, dd, ss, nn, 20.0))
                        for mb, pp, dd, ss, nn in zip(m_bin, p_pl, d, sig, n_meas, strict=True)])
        b = np.searchsorted(np.asarray(det.snr), snr, side="right") - 1
        col = np.array([np.interp(np.log(xx), det.log_x, det.prob[:, max(bb, 0)])
                        for xx, bb in zip(x, b, strict=True)])
        want = np.where((b >= 0) & (x <= float(det.x_max)), col, 0.0)
        np.testing.assert_allclose(got, want, atol=0.02)  # S/N ∝ M only for M ≪ M_bin


def test_mock_masses_follow_p_times_pdet(model, table_path):
    """Detected planets of one host: masses distributed as p(M|Λ) P_det(M) (the level mixture
    of the mocks), a KS test against the exact CDF."""
    from gaiacbp.config import fiducial_params
    from gaiacbp.inference.data import fixed_population
    from gaiacbp.inference.mock import _detected_planets
    from gaiacbp.population.massfunction import at_hyperparameters

    det = table_detection(read_pdet_table(table_path))
    lv = detection_levels(np.array([1.6]), np.array([60.0]), np.array([80.0]), np.array([40.0]),
                          np.array([70.0]), period_ratio=6.0, detection=det)
    mf = at_hyperparameters(fixed_population(model).mass_function, fiducial_params(model))
    n = 20_000
    _, mass, *_ = _detected_planets(jax.random.key(2), n, jnp.ones(1), mf, 10.0, 0.0,
                                    (jnp.asarray(lv.m_lim), jnp.asarray(lv.weight)),
                                    jnp.zeros(1), jnp.zeros(1), n_pad=n)
    m_lim = np.asarray(lv.m_lim[:, 0])
    w = np.asarray(lv.weight[:, 0])
    s_b = np.asarray(survival(jnp.asarray(m_lim), mf))
    norm = np.sum(w * s_b)

    def cdf(m):
        m = np.atleast_1d(m)
        s_m = np.asarray(survival(jnp.asarray(m), mf))
        # ∫_{M ≤ m} Σ_b w_b 1[M ≥ M_b] p(M) = Σ_b w_b max(S(M_b) − S(m), 0)
        return np.sum(w[:, None] * np.maximum(s_b[:, None] - s_m[None], 0.0), 0) / norm

    res = stats.kstest(np.asarray(mass), cdf)
    assert res.pvalue > 1e-3, res


def test_fit_logistic_recovers_known_curve():
    rng = np.random.default_rng(4)
    ln_s = rng.uniform(np.log(3.0), np.log(100.0), 6000)
    p = 0.85 / (1 + np.exp(-(ln_s - np.log(15.0)) / 0.3))
    found = rng.uniform(size=ln_s.size) < p
    eps, mu, w = fit_logistic(ln_s, found)
    assert eps == pytest.approx(0.85, abs=0.03)
    assert math.exp(mu) == pytest.approx(15.0, rel=0.05)
    assert w == pytest.approx(0.3, rel=0.15)
    grid = pdet_grid(np.exp(ln_s), rng.uniform(0.02, 3.0, ln_s.size), found,
                     snr_range=(3.0, 100.0), x_range=(0.02, 3.0), n_x=3, n_snr=20)
    assert grid["prob"].shape == (3, 20)
    assert np.all(np.diff(grid["prob"], axis=1) >= 0)


def test_model_files_name_their_detection(tmp_path, table_path):
    with pytest.raises(ConfigError, match="needs gaia.pdet_table"):
        load_model(models_dir() / "sahlmann2015.toml", ["gaia.detection=injection_recovery"])
    with pytest.raises(ConfigError, match="no such file"):
        load_model(models_dir() / "sahlmann2015.toml",
                   ["gaia.detection=injection_recovery", "gaia.pdet_table=nope.ecsv"])
    with pytest.raises(ConfigError, match="fixed period ratio"):
        load_model(models_dir() / "inference" / "periods.toml",
                   ["gaia.detection=injection_recovery", f"gaia.pdet_table={table_path}"])
    # a relative path is relative to the file that sets it
    (tmp_path / "m.toml").write_text(
        f'extends = "{models_dir() / "sahlmann2015.toml"}"\n[gaia]\n'
        'detection = "injection_recovery"\npdet_table = "pdet.ecsv"\n')
    m = load_model(tmp_path / "m.toml")
    assert m.gaia.pdet_table == str(table_path.resolve())
    det = detection_model(m)
    assert det.prob.shape == (3, 40)
    assert float(det.x_max) == 2.0


def test_likelihood_with_a_flat_table_equals_the_step(tmp_path):
    """The step criterion written as a two-level table (P_det = 1 above S/N 20 for P_p ≤ T)
    gives the step's N_exp and log-likelihood through the table path (levels, weights, the
    P_det curve in the mass integral and in the posterior samples' weights)."""
    from gaiacbp.config import fiducial_params
    from gaiacbp.inference.catalogue import detection_columns, survey_columns
    from gaiacbp.inference.data import fixed_population, prepare_data, survey_arrays
    from gaiacbp.inference.likelihood import log_likelihood
    from gaiacbp.inference.mock import draw_mock

    path = models_dir() / "inference" / "default.toml"
    step = load_model(path, ["mock.r_max_pc=60", "mock.posterior_samples=64"])
    t_day = step.gaia.duration_day
    table = Table({"period_over_T": [0.5, 0.5, 1.0, 1.0], "snr": [20.0, 40.0, 20.0, 40.0],
                   "p_det": [1.0, 1.0, 1.0, 1.0]})
    table.meta.update({"kind": PDET_TABLE_KIND, "x_max": 1.0, "duration_day": t_day})
    table.write(tmp_path / "flat.ecsv", format="ascii.ecsv")
    flat = load_model(path, ["mock.r_max_pc=60", "mock.posterior_samples=64",
                             "gaia.detection=injection_recovery",
                             f"gaia.pdet_table={tmp_path / 'flat.ecsv'}"])
    mock = draw_mock(step, jax.random.key(5))
    assert len(mock["detections"]) > 3
    s_cols = survey_columns(mock["survey"], step)
    params = fiducial_params(step) | {"mass_slope": 0.3, "mass_max_mj": 8.0}
    for samples in (False, True):
        d = mock["detections"].copy()
        if not samples:
            d.remove_columns(["mass_samples", "phi_samples"])
        d_cols, host = detection_columns(d, s_cols["id"])
        out = [log_likelihood(params, prepare_data(survey_arrays(s_cols), host, d_cols, m),
                              fixed_population(m)) for m in (step, flat)]
        assert float(out[1][1]) == pytest.approx(float(out[0][1]), rel=1e-12)  # N_exp
        assert float(out[1][0]) == pytest.approx(float(out[0][0]), rel=1e-10, abs=1e-9)


def test_injection_recovery_decision():
    """recovered(): the two-orbit model above the threshold, its inner orbit at the known P_bin
    (within the tolerance); the outer orbit's period is not checked."""
    from gaiacbp.astrometry.injection import recovered

    stats_ = {"dchi2_second": [100.0, 100.0, 100.0, 20.0, np.nan, 100.0],
              "p_bin": [100.0] * 5 + [1.5],  # the last below the fitter's shortest period
              "p_inner": [110.0, 130.0, 90.0, 100.0, np.nan, 1.5]}
    np.testing.assert_array_equal(recovered(stats_, 60.0),
                                  [True, False, True, False, False, False])
