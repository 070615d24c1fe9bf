r"""The likelihood of the period-ratio population (gaiacbp.inference.periods and the data it is
given) against a plain 2-d reference; mocks, catalogues, configuration and the command line.

  agree with the compressed evaluation to 1e-6 relative (the issue's target; measured ≲ 1e-8).
* **Likelihood.** The reference per-detection term is the 2-d integral
  ∫∫ p(u|Λ) N(M^obs | e^u, σ_M(e^u)) p(t|γ) N(P^obs | k_crit P_bin e^t, σ_P) du dt over
  u ≥ w − 2t/3, 0 ≤ t ≤ τ, by composite Gauss–Legendre over ±12σ_P and ±18σ_M (the module
  stops at ±6σ: neglected tails ≲ 2e-9), with every kink a break point. Asserted: 1e-6 absolute per
  detection term (in nats) and 1e-6 relative on ln L. The catalogue includes detections whose
  detection band is not empty (near the limit) and detections with period errors inflated to
  10 % and 40 % of the period, so that the integral over k runs over the host's whole range.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer.util import log_density
from periods_reference import L, plain_segments, reference_fractions

from gaiacbp.config import ConfigError, fiducial_params, load_model, models_dir
from gaiacbp.inference.catalogue import detection_columns, survey_columns
from gaiacbp.inference.data import fixed_population, prepare_data, survey_arrays
from gaiacbp.inference.likelihood import log_likelihood, log_mass_term
from gaiacbp.inference.mock import draw_mock
from gaiacbp.inference.numpyro_model import population_model, resolve_priors
from gaiacbp.inference.periods import log_mass_period_term
from gaiacbp.io import InputError
from gaiacbp.population.massfunction import at_hyperparameters
from gaiacbp.yields.periods import period_geometry_padded

MODEL_PATH = models_dir() / "inference" / "periods.toml"
ll_jit = jax.jit(log_likelihood)
grad_ll = jax.jit(jax.grad(lambda q, d, f: log_likelihood(q, d, f)[0]))


@jax.jit
def period_terms(jp, det, fixed):
    """ln T_i per detection (the mass and period part of each detection's term)."""
    mf = at_hyperparameters(fixed.mass_function, jp)
    return log_mass_period_term(det, det.period, log_mass_term(det, mf), mf,
                                jp["period_ratio_slope"], fixed.log_span)


MOCK_SETS = ["mock.r_max_pc=60", "sampler.predictive_draws=20"]
N_SURVEY = 400


# --- the likelihood against a plain 2-d reference --------------------------------------------

def _setup(seed=2):
    model = load_model(MODEL_PATH, MOCK_SETS)
    truth = {**fiducial_params(model), "eta": 0.6}
    mock = draw_mock(model, jax.random.key(seed), truth=truth)
    st, dt = mock["survey"], mock["detections"].copy()
    # 28 detections (the reference is slow): the 14 of lowest S/N (near the limit: non-empty
    # bands) and 14 of the rest
    order = np.argsort(dt["snr"])
    dt = dt[np.sort(np.concatenate([order[:14], order[14::max(1, (len(dt) - 14) // 14)][:14]]))]
    is_host = np.isin(np.asarray(st["id"]), np.asarray(dt["host_id"]))
    keep = np.union1d(np.arange(N_SURVEY), np.flatnonzero(is_host))
    st = st[keep]
    # inflated period errors: 10% and 40% of the period for two detections each, one of each
    # near the limit (a band) and one far above it
    pe = dt["period_err"].value.copy()
    rank = np.argsort(dt["snr"])
    for i, f in zip((rank[0], rank[1], rank[-1], rank[-2]), (0.1, 0.4, 0.1, 0.4), strict=True):
        pe[i] = f * dt["period"].value[i]
    dt["period_err"] = pe * dt["period_err"].unit
    s_cols = survey_columns(st, model)
    d_cols, host = detection_columns(dt, s_cols["id"])
    data = prepare_data(survey_arrays(s_cols), host, d_cols, model)
    geom = period_geometry_padded(survey_arrays(s_cols), model)
    return {"model": model, "mock": mock, "s_cols": s_cols, "d_cols": d_cols, "host": host,
            "data": data, "geom": geom, "fixed": fixed_population(model), "truth": truth}


@pytest.fixture(scope="module")
def setup():
    return _setup()


def plain_log_dn_dlnm(u, a, m_max, p):
    segs = plain_segments(a, m_max, p)
    out = np.full_like(np.asarray(u, dtype=float), -np.inf)
    for lo, hi, s, st in segs:
        sel = (u >= lo) & (u <= hi)
        out = np.where(sel, st + s * (u - lo), out)
    return out


_X24, _W24 = np.polynomial.legendre.leggauss(24)


def _composite(lo, hi, panels):
    """Nodes and weights of ``panels`` equal 24-point Gauss–Legendre panels on each [lo, hi]
    (arrays of any shape; empty pieces get zero weights): shapes [..., panels * 24]."""
    edges = lo[..., None] + (hi - lo)[..., None] * np.linspace(0, 1, panels + 1)
    a, b = edges[..., :-1, None], edges[..., 1:, None]
    x = 0.5 * (a + b) + 0.5 * (b - a) * _X24
    wt = 0.5 * (b - a) * _W24
    return x.reshape(*lo.shape, -1), wt.reshape(*lo.shape, -1)


def _pieces(lo, hi, cuts):
    """Sorted break points ``cuts`` (clipped to [lo, hi]) → piece ends, [..., n + 1]."""
    c = np.clip(np.asarray(cuts, dtype=float), lo[..., None], hi[..., None])
    return np.sort(np.concatenate([lo[..., None], c, hi[..., None]], axis=-1), axis=-1)


def reference_terms(params, s):
    """Per detection, ln T_i: the 2-d integral of the module docstring by composite
    Gauss–Legendre (numpy): t over [P^obs ± 12σ_P] ∩ [0, τ] cut at t^obs and wherever the cut
    u = w − 2t/3 crosses a kink of the mass density, the mass window's end or M^obs (4 panels ×
    24 points per piece); at each t, u over [max(u_lo, w − 2t/3), u_hi] (M^obs ± 18 σ_M) cut at
    M_turn, M_max and M^obs (2 panels × 24 points per piece). Every piece is smooth."""
    p = s["model"].planets
    a, m_max, g = params["mass_slope"], params["mass_max_mj"], params["period_ratio_slope"]
    segs = plain_segments(a, m_max, p)
    norm = sum(np.exp(st) * (np.expm1(sl * (hi - lo)) / sl if abs(sl) > 1e-12 else hi - lo)
               for lo, hi, sl, st in segs)
    z = L if abs(g) < 1e-12 else math.expm1(g * L) / g
    knots_u = np.array([segs[1][0], segs[2][0]])
    d, geom, host = s["d_cols"], s["geom"], s["host"]
    out = []
    for i in range(len(host)):
        h = host[i]
        w, tau, p_crit = geom.w[h], geom.tau[h], geom.k_crit[h] * s["s_cols"]["p_bin"][h]
        m_obs, m_err, f = d["mass"][i], d["mass_err"][i], d["mass_frac_err_sys"][i]
        sig_a = math.sqrt(m_err**2 - (f * m_obs) ** 2)
        p_obs, p_err = d["period"][i], d["period_err"][i]
        u_lo = max(segs[0][0], math.log(max(m_obs - 18 * m_err, 1e-3)))
        u_hi = min(segs[2][1], math.log(m_obs + 18 * m_err))
        t_lo = max(0.0, math.log((p_obs - 12 * p_err) / p_crit)) if p_obs > 12 * p_err else 0.0
        t_hi = min(tau, math.log((p_obs + 12 * p_err) / p_crit))
        u_marks = [*knots_u, u_lo, u_hi, math.log(m_obs)]
        t_cuts = [math.log(p_obs / p_crit), *(1.5 * (w - u) for u in u_marks)]
        t_ends = _pieces(np.array(t_lo), np.array(t_hi), t_cuts)
        t, wt = _composite(t_ends[:-1], t_ends[1:], 4)
        t, wt = t.reshape(-1), wt.reshape(-1)
        gt = (np.exp(g * t) / z * np.exp(-0.5 * ((p_obs - p_crit * np.exp(t)) / p_err) ** 2)
              / (p_err * math.sqrt(2 * math.pi)))
        lo_u = np.clip(w - 2 * t / 3, u_lo, u_hi)
        u_ends = _pieces(lo_u, np.full_like(lo_u, u_hi),
                         np.broadcast_to([*knots_u, math.log(m_obs)], (len(t), 3)))
        u, wu = _composite(u_ends[..., :-1], u_ends[..., 1:], 2)
        u, wu = u.reshape(len(t), -1), wu.reshape(len(t), -1)
        m = np.exp(u)
        sd = np.hypot(sig_a, f * m)
        fu = (np.exp(plain_log_dn_dlnm(u, a, m_max, p)) / norm
              * np.exp(-0.5 * ((m_obs - m) / sd) ** 2) / (sd * math.sqrt(2 * math.pi)))
        out.append(math.log(np.sum(wt * gt * np.sum(wu * fu, axis=-1))))
    return np.array(out)


def test_setup_covers_the_regimes(setup):
    pt = setup["data"].detections.period
    n = len(setup["host"])
    assert n == 28
    assert 5 <= pt.b_index.shape[0] < n  # detections near the limit, and clear ones
    rel = setup["d_cols"]["period_err"] / setup["d_cols"]["period"]
    assert (rel >= 0.39).sum() == 2 and (rel < 0.01).sum() == n - 4
    # wide period windows reach the host's support, and one of them has a band
    assert np.any((np.asarray(pt.t_lo)[:n] == 0.0) & (rel > 0.3))
    assert np.any(rel[np.asarray(pt.b_index)] > 0.3)


@pytest.mark.parametrize("which", ["truth", "other"])
def test_likelihood_terms_match_reference(setup, which):
    params = dict(setup["truth"]) if which == "truth" else {
        "eta": 0.2, "mass_slope": 0.5, "mass_max_mj": 8.0, "sigma_phi_deg": 20.0,
        "period_ratio_slope": 1.5}
    jp = {k: jnp.asarray(v) for k, v in params.items()}
    mine = np.asarray(period_terms(jp, setup["data"].detections, setup["fixed"]))
    ref = reference_terms(params, setup)
    diff = np.abs(mine - ref)
    print(f"\nmax |Δ ln T_i| = {diff.max():.1e} over {len(ref)} detections", end="")
    np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-6)


def test_log_likelihood_and_numpyro_density(setup):
    """ln L = −N_exp + Σ (ln η + ln T_i + Φ term); the NumPyro model's log density is ln L plus
    the log prior (uniform/log-uniform: plain formulas)."""
    model, data, fixed = setup["model"], setup["data"], setup["fixed"]
    params = dict(setup["truth"])
    jp = {k: jnp.asarray(v) for k, v in params.items()}
    log_l, n_exp = (float(x) for x in ll_jit(jp, data, fixed))
    priors = resolve_priors(model)
    assert set(priors) == {"eta", "mass_slope", "mass_max_mj", "sigma_phi_deg",
                           "period_ratio_slope"}
    log_joint, trace = log_density(population_model, (data, fixed, priors), {}, jp)
    lp = 0.0
    for name, (fam, *v) in priors.items():
        lp += -math.log(v[1] - v[0]) if fam == "uniform" else \
            -math.log(params[name]) - math.log(math.log(v[1] / v[0]))
    assert float(log_joint) - lp == pytest.approx(log_l, rel=1e-12)
    assert float(trace["n_expected"]["value"]) == pytest.approx(n_exp, rel=1e-12)
    # N_exp against the brute-force selection over the survey
    geom = setup["geom"]
    ref_n = params["eta"] * reference_fractions(geom.w, geom.tau, params, model.planets).sum()
    assert n_exp == pytest.approx(ref_n, rel=1e-6)


def test_gradients_finite_and_match_differences(setup):
    data, fixed = setup["data"], setup["fixed"]
    params = {k: jnp.asarray(v) for k, v in setup["truth"].items()}
    g = grad_ll(params, data, fixed)

    def f(q):
        return float(ll_jit(q, data, fixed)[0])

    f0 = f(params)
    for k, x in params.items():
        h = 1e-6 * max(abs(float(x)), 1.0)
        fd = (f(dict(params, **{k: x + h})) - f(dict(params, **{k: x - h}))) / (2 * h)
        assert np.isfinite(float(g[k]))
        floor = 1e-6 * abs(f0) / max(abs(float(x)), 1.0)
        assert float(g[k]) == pytest.approx(fd, rel=1e-5, abs=floor), k


# --- mocks, catalogues, configuration ------------------------------------------------------------

def test_mock_planets_respect_the_population(setup):
    mock, model = setup["mock"], setup["model"]
    s_cols = survey_columns(mock["survey"], model)
    geom = period_geometry_padded(survey_arrays(s_cols), model)
    p = model.planets
    truth = mock["truth"]
    assert truth["fixed"]["period_ratio_law"] == "powerlaw"
    ids = {v: i for i, v in enumerate(s_cols["id"].tolist())}
    for d in truth["detections"]:
        j = ids[d["host_id"]]
        k, kc = d["period_ratio"], d["k_crit"]
        assert kc == pytest.approx(geom.k_crit[j], rel=1e-12)
        assert kc <= k <= p.period_ratio_span * kc * (1 + 1e-12)
        assert d["period_day"] == pytest.approx(k * s_cols["p_bin"][j], rel=1e-12)
        assert d["period_day"] <= setup["model"].gaia.duration_day * (1 + 1e-12)
        # the detection step at that k
        m_lim = math.exp(geom.w[j]) * (k / kc) ** (-2.0 / 3.0)
        assert d["mass_mj"] >= m_lim * (1 - 1e-9)
    assert "e_bin" in mock["survey"].colnames


def test_survey_without_eccentricity_is_refused_or_assumed(setup):
    st = setup["mock"]["survey"].copy()
    st.remove_column("e_bin")
    with pytest.raises(InputError, match="e_bin"):
        survey_columns(st, setup["model"])
    assumed = load_model(MODEL_PATH, [*MOCK_SETS, "planets.assume_e_bin=0.1"])
    cols = survey_columns(st, assumed)
    assert np.all(cols["e_bin"] == 0.1)
    # the fixed-k model does not need it
    fixed_k = load_model(models_dir() / "inference" / "default.toml", MOCK_SETS)
    assert "e_bin" not in survey_columns(st, fixed_k)


def test_period_prior_needs_the_period_law(tmp_path):
    f = tmp_path / "m.toml"
    prior = '[priors]\nperiod_ratio_slope = {dist = "uniform", low = %g, high = 1}\n'
    f.write_text(f'extends = "{models_dir() / "inference" / "default.toml"}"\n' + prior % -1)
    with pytest.raises(ConfigError, match="period_ratio_law"):
        load_model(f)
    g = tmp_path / "g.toml"
    g.write_text(f'extends = "{MODEL_PATH}"\n' + prior % -9)
    with pytest.raises(ConfigError, match="period_ratio_slope"):
        load_model(g)


def test_prior_predictive_covers_the_period_model():
    """The forecast as a prior-predictive check with the period-ratio population: at the
    fiducial point the compressed N_exp over the forecast's population is the forecast's total
    (per-binary exponentials vs Chebyshev-interpolated ones: 1e-9), and the prior draws include
    γ."""
    from gaiacbp.inference.predictive import paper_prior_predictive
    from gaiacbp.yields.forecast import run_forecast

    model = load_model(MODEL_PATH, ["forecast.n_binaries=4000", "forecast.min_per_shell=100"])
    r = paper_prior_predictive(model, draws=50)
    total = run_forecast(model).total_detected
    assert r["fiducial_expected"] == pytest.approx(total, rel=1e-9)
    assert len(np.unique(r["prior"]["period_ratio_slope"])) == 50
    assert np.all(np.abs(r["prior"]["period_ratio_slope"]) <= 3.0)
    assert np.all(r["n_expected"] > 0)


def test_empty_detection_list(setup):
    """No detections: ln L = −N_exp, the same N_exp as with detections, finite gradients."""
    empty, host = detection_columns(setup["mock"]["detections"][:0], setup["s_cols"]["id"])
    data0 = prepare_data(survey_arrays(setup["s_cols"]), host, empty, setup["model"])
    params = {k: jnp.asarray(v) for k, v in setup["truth"].items()}
    log_l0, n_exp0 = (float(x) for x in ll_jit(params, data0, setup["fixed"]))
    n_exp = float(ll_jit(params, setup["data"], setup["fixed"])[1])
    assert log_l0 == pytest.approx(-n_exp0, rel=1e-14)
    assert n_exp0 == pytest.approx(n_exp, rel=1e-14)
    g = grad_ll(params, data0, setup["fixed"])
    assert all(np.isfinite(float(v)) for v in g.values())
    assert float(g["eta"]) == pytest.approx(-n_exp0 / float(params["eta"]), rel=1e-12)


def test_padding_does_not_change_log_l(setup):
    """pad_to = 64 adds weight-0 detection rows and dropped band rows: ln L and its gradient
    unchanged (1e-12: summation order)."""
    padded = prepare_data(survey_arrays(setup["s_cols"]), setup["host"], setup["d_cols"],
                          setup["model"], pad_to=64)
    assert padded.detections.period.b_index.shape[0] % 32 == 0
    params = {k: jnp.asarray(v) for k, v in setup["truth"].items()}
    a = float(ll_jit(params, setup["data"], setup["fixed"])[0])
    b = float(ll_jit(params, padded, setup["fixed"])[0])
    assert b == pytest.approx(a, rel=1e-12)
    ga = grad_ll(params, setup["data"], setup["fixed"])
    gb = grad_ll(params, padded, setup["fixed"])
    for k in ga:
        assert float(gb[k]) == pytest.approx(float(ga[k]), rel=1e-10, abs=1e-10), k


def test_fixed_model_has_no_period_site():
    model = load_model(models_dir() / "inference" / "default.toml")
    assert "period_ratio_slope" not in resolve_priors(model)
    assert "period_ratio_slope" not in fiducial_params(model)


def test_period_samples_catalogue():
    """Posterior samples gain a period column; up to a constant (the interim prior), ln L from
    20 000 samples per detection equals the Gaussian-summary ln L: differences between Λ agree to
    0.5 (Monte-Carlo error ~0.1), while the differences themselves are tens of nats."""
    model = load_model(MODEL_PATH, [*MOCK_SETS, "mock.posterior_samples=20000",
                                    "mock.nodes_resolved=true"])
    truth = {**fiducial_params(model), "eta": 0.2}
    mock = draw_mock(model, jax.random.key(2), truth=truth)
    dt = mock["detections"]
    assert dt["period_samples"].shape == (len(dt), 20000)
    s_cols = survey_columns(mock["survey"], model)
    d_s, host = detection_columns(dt, s_cols["id"])
    summary = dt.copy()
    del summary["mass_samples"], summary["phi_samples"], summary["period_samples"]
    d_g, _ = detection_columns(summary, s_cols["id"])
    survey = survey_arrays(s_cols)
    data_s = prepare_data(survey, host, d_s, model)
    data_g = prepare_data(survey, host, d_g, model)
    fixed = fixed_population(model)
    ll = ll_jit
    points = [truth, {**truth, "period_ratio_slope": 1.0}, {**truth, "mass_slope": 0.5,
                                                              "period_ratio_slope": -2.5}]
    vals = [[float(ll({k: jnp.asarray(v) for k, v in q.items()}, d, fixed)[0])
             for d in (data_s, data_g)] for q in points]
    for (s1, g1) in vals[1:]:
        d_samples, d_summary = s1 - vals[0][0], g1 - vals[0][1]
        print(f"\nΔ ln L samples {d_samples:.3f}, summaries {d_summary:.3f}", end="")
        assert abs(d_summary) > 5.0
        assert d_samples == pytest.approx(d_summary, abs=0.5)


# --- the command line ------------------------------------------------------------------------

def _run_cli(argv):
    import contextlib
    import io

    from gaiacbp.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def test_cli_mock_with_periods(tmp_path):
    """``gaiacbp mock --model periods.toml`` draws k per planet: the survey has e_bin, the truth
    each planet's k and k_crit, and the forecast variant runs from the command line."""
    import json

    rc, out, err = _run_cli(["mock", "--model", MODEL_PATH, *sum((["--set", s] for s in MOCK_SETS),
                                                                  []), "--seed", "3", "--out",
                             tmp_path / "m", "--json"])
    assert rc == 0, err
    info = json.loads(out)
    assert info["hyperparameters"]["period_ratio_slope"] == -1.0
    truth = json.loads((tmp_path / "m" / "truth.json").read_text())
    assert all(d["k_crit"] <= d["period_ratio"] for d in truth["detections"])
    from astropy.table import Table

    assert "e_bin" in Table.read(tmp_path / "m" / "survey.ecsv").colnames


@pytest.mark.slow
def test_cli_fit_reports_the_period_slope(tmp_path):
    """``gaiacbp fit --model periods.toml`` on a periods mock: period_ratio_slope with the other
    four in the table and in --json, and the k/k_crit panel in the posterior predictive."""
    import json

    import arviz as az

    sets = sum((["--set", s] for s in MOCK_SETS), [])
    rc, _, err = _run_cli(["mock", "--model", MODEL_PATH, *sets, "--seed", "3", "--out",
                           tmp_path / "m"])
    assert rc == 0, err
    d = tmp_path / "m"
    args = ["fit", d / "detections.ecsv", "--survey", d / "survey.ecsv", "--model", MODEL_PATH,
            *sets, "--chains", "2", "--warmup", "150", "--samples", "150"]
    rc, out, err = _run_cli([*args, "--out", d / "post.nc", "--json"])
    assert rc == 0, err
    summary = json.loads(out)
    assert set(summary) == {"eta", "mass_slope", "mass_max_mj", "sigma_phi_deg",
                            "period_ratio_slope"}
    idata = az.from_netcdf(str(d / "post.nc"))
    assert "hist_ratio" in idata.posterior_predictive and "hist_ratio" in idata.observed_data
    rc, out, err = _run_cli([*args, "--out", d / "post2.nc"])
    assert rc == 0, err
    assert "period_ratio_slope" in out
