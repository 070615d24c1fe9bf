r"""The population likelihood (gaiacbp.inference.likelihood) against a plain, independent reference.

The reference (numpy/scipy only; it uses no gaiacbp.inference.likelihood or
gaiacbp.population.massfunction code) is

    ln L = −η Σ_j S_j + Σ_i [ln η + ln ∫ p(M) 1[M ≥ M_lim,h(i)] N(M_i^obs | M, σ_i(M)) dM
                             + ln ½ (g(Φ_1,i) + g(Φ_2,i))],

with σ_i(M) = sqrt(σ_a,i² + (f_i M)²), σ_a,i = sqrt(mass_err² − (f_i mass)²) from the table;
S_j = ∫_{M_lim,j}^{M_cap} p(M) dM by Simpson's rule in ln M (200 001 points, split at the kinks
M_turn and M_max, so that every piece is a smooth exponential in ln M: error ~h⁴ ≈ 1e-16);
the per-detection mass integral by the same dense Simpson rule; g(Φ_o) = p(Φ_o)/(2π sin Φ_o),
the density per steradian of the measured planet normal at angle Φ_o from the binary's, with
p(Φ_o) by adaptive quadrature over the true Φ and the azimuth in closed form (2π I0;
test_inclination checks this form against a fully numerical azimuth integral and the module's
closed form to 1e-13). With unresolved nodes the four node lifts of the measured angles share
the Jacobian sin i_b sin i_p, so the likelihood is the mean of the sphere densities g of the two
candidates (a mean of p(Φ_c) would weight them by sin Φ_c: see the consistency test at the
end). The candidates are recomputed from the orbit normals; σ_o = hypot(σ_i,planet, σ_i,binary).
M_lim comes from gaiacbp.yields.selection.mass_limits (the physics input, tested in test_orbits and
test_selection).

Tolerances: the likelihood's Gauss–Legendre mass windows stop at ±6σ (tail ~2e-9 per detection)
and the compressed N_exp carries a documented error ≤ p |a+b| h²/8 per binary in the bin that
holds M_max (≲1e-5 η per such binary); both stay far below the asserted 1e-6 relative on ln L
and 1e-7 absolute per detection term (measured differences are printed with ``-s``).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer.util import log_density
from scipy import integrate, optimize, special

from gaiacbp.config import fiducial_params, load_model, models_dir
from gaiacbp.inference.catalogue import detection_columns, survey_columns
from gaiacbp.inference.data import Detections, fixed_population, prepare_data, survey_arrays
from gaiacbp.inference.likelihood import log_likelihood, log_mass_term, log_phi_term
from gaiacbp.inference.mock import draw_mock
from gaiacbp.inference.numpyro_model import population_model, resolve_priors
from gaiacbp.inference.predictive import paper_prior_predictive
from gaiacbp.population import inclination as inc
from gaiacbp.population.massfunction import at_hyperparameters
from gaiacbp.yields.forecast import run_forecast
from gaiacbp.yields.selection import mass_limits

# the absolute path, as the CLI resolves it: equal ModelConfigs share compiled functions across
# test modules (mock generation, forecast)
MODEL_PATH = models_dir() / "inference" / "default.toml"
MOCK_SETS = ["mock.r_max_pc=60", "sampler.predictive_draws=20"]  # as test_mock, test_cli_*
N_SIMPSON = 200_001
N_SURVEY = 400  # survey rows kept (plus every detection's host)

LAMBDAS = {
    "fiducial": None,  # the model file's forward model
    "high-eta-rising": {"eta": 0.3, "mass_slope": 0.8, "mass_max_mj": 5.0, "sigma_phi_deg": 25.0},
    "small-mmax": {"eta": 0.05, "mass_slope": -1.5, "mass_max_mj": 1.5, "sigma_phi_deg": 3.0},
    "wide": {"eta": 0.02, "mass_slope": -0.5, "mass_max_mj": 60.0, "sigma_phi_deg": 45.0},
}
MID = {"eta": 0.15, "mass_slope": 0.2, "mass_max_mj": 12.0, "sigma_phi_deg": 15.0}

_PRIORS = resolve_priors(load_model(MODEL_PATH))
ll_jit = jax.jit(log_likelihood)
grad_ll = jax.jit(jax.grad(lambda p, d, f: log_likelihood(p, d, f)[0]))


@jax.jit
def numpyro_log_density(params, data, fixed):
    """NumPyro's log joint of population_model and its ``n_expected`` site (priors closed
    over: they are static tuples)."""
    log_joint, trace = log_density(population_model, (data, fixed, _PRIORS), {}, params)
    return log_joint, trace["n_expected"]["value"]


@jax.jit
def terms(params, det, fixed):
    return (log_mass_term(det, at_hyperparameters(fixed.mass_function, params)),
            log_phi_term(det, params["sigma_phi_deg"], fixed.isotropic_fraction))


# --- the plain reference ---------------------------------------------------------------

def log_dn_dlnm(u, a, m_max, p):
    """Unnormalised ln dN/dlnM of the model family (massfunction docstring), plain numpy."""
    u_min, u_cap = np.log(p.mass_min_mj), np.log(p.mass_cap_mj)
    u_max = np.clip(np.log(m_max), u_min, u_cap)
    u_turn = np.clip(np.log(max(p.mass_turn_mj, 1e-300)), u_min, u_max)
    c, b = p.mass_turn_slope, p.mass_edge_slope
    out = np.where(u < u_turn, a * (u_turn - u_max) + c * (u - u_turn),
                   np.where(u <= u_max, a * (u - u_max), -b * (u - u_max)))
    return np.where((u >= u_min) & (u <= u_cap), out, -np.inf)


def simpson_lnm(f, lo, hi, kinks, n_total=N_SIMPSON):
    """∫_lo^hi f(u) du, Simpson's rule on pieces split at ``kinks`` (points ∝ length)."""
    cuts = [lo, *sorted(k for k in kinks if lo < k < hi), hi]
    total = 0.0
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        n = max(2001, int(n_total * (b - a) / (hi - lo)) | 1)
        u = np.linspace(a, b, n)
        total += integrate.simpson(f(u), x=u)
    return total


def ref_log_p_phi(phi_o, sigma_deg, sigma_o_deg, f_iso):
    """ln p(Φ_o) [per rad]: ∫ dΦ p(Φ) p(Φ_o | Φ), azimuth by Bessel I0 (scaled: no overflow)."""
    k, ko = 1.0 / np.deg2rad(sigma_deg) ** 2, 1.0 / np.deg2rad(sigma_o_deg) ** 2

    def log_c(x):
        return np.log(x) - np.log(2 * np.pi) - x - np.log1p(-np.exp(-2 * x))

    def log_f(phi):
        z = ko * np.sin(phi) * np.sin(phi_o)
        return (np.log(2 * np.pi) + log_c(k) + k * np.cos(phi) + np.log(np.sin(phi))
                + np.log(np.sin(phi_o)) + log_c(ko) + ko * np.cos(phi) * np.cos(phi_o)
                + np.log(2 * np.pi * special.ive(0, z)) + z)

    grid = np.linspace(1e-6, np.pi - 1e-6, 4001)
    m = np.max(log_f(grid))
    mode = grid[np.argmax(log_f(grid))]
    val, _ = integrate.quad(lambda x: np.exp(log_f(x) - m), 0.0, np.pi,
                            points=sorted({mode, phi_o}), epsabs=0.0, epsrel=1e-12, limit=500)
    conv = np.log(val) + m
    if f_iso == 0.0:
        return conv
    return np.logaddexp(np.log1p(-f_iso) + conv, np.log(f_iso) + np.log(np.sin(phi_o) / 2))


def ref_log_g(phi_o, sigma_deg, sigma_o_deg, f_iso):
    """ln g(Φ_o): the measured normal's density per steradian, p(Φ_o) / (2π sin Φ_o)."""
    return ref_log_p_phi(phi_o, sigma_deg, sigma_o_deg, f_iso) - np.log(2 * np.pi * np.sin(phi_o))


def plain_normal(i, node):
    return np.stack([np.sin(i) * np.sin(node), -np.sin(i) * np.cos(node), np.cos(i)], -1)


def angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def reference(params, survey, det, model):
    """Plain ln L and its parts (see the module docstring)."""
    p = model.planets
    eta, a, m_max, sig = (params[k] for k in ("eta", "mass_slope", "mass_max_mj",
                                               "sigma_phi_deg"))
    u_min, u_cap = np.log(p.mass_min_mj), np.log(p.mass_cap_mj)
    kinks = (np.log(p.mass_turn_mj), np.log(m_max))

    def pdf(u):
        return np.exp(log_dn_dlnm(u, a, m_max, p))

    z = simpson_lnm(pdf, u_min, u_cap, kinks)
    s = []
    for m_lim in survey["m_lim"][survey["accessible"]]:
        if m_lim <= p.mass_min_mj:
            s.append(1.0)
        elif m_lim >= p.mass_cap_mj:
            s.append(0.0)
        else:
            s.append(simpson_lnm(pdf, np.log(m_lim), u_cap, kinks) / z)
    n_exp = eta * float(np.sum(s))

    mass_terms, phi_terms = [], []
    for i in range(len(det["mass"])):
        m_obs, err, f = det["mass"][i], det["mass_err"][i], det["mass_frac_err_sys"][i]
        sig_a = np.sqrt(err**2 - (f * m_obs) ** 2)
        m_lim = det["m_lim_host"][i]

        def integrand(u, m_obs=m_obs, sig_a=sig_a, f=f):
            m = np.exp(u)
            sd = np.sqrt(sig_a**2 + (f * m) ** 2)
            gauss = np.exp(-0.5 * ((m_obs - m) / sd) ** 2) / (sd * np.sqrt(2 * np.pi))
            return pdf(u) / z * gauss

        lo = np.log(max(m_lim, p.mass_min_mj))
        mass_terms.append(np.log(simpson_lnm(integrand, lo, u_cap, kinks)))
        rad = {k: np.deg2rad(det[k][i]) for k in ("inc_bin", "node_bin", "inc_planet",
                                                  "node_planet")}
        zb = plain_normal(rad["inc_bin"], rad["node_bin"])
        phi1 = angle(zb, plain_normal(rad["inc_planet"], rad["node_planet"]))
        phi2 = angle(zb, plain_normal(rad["inc_planet"], rad["node_planet"] + np.pi))
        s_o = np.hypot(det["inc_planet_err"][i], det["inc_bin_err"][i])
        l1 = ref_log_g(phi1, sig, s_o, p.isotropic_fraction)
        if det["nodes_resolved"][i]:
            phi_terms.append(l1)
        else:
            l2 = ref_log_g(phi2, sig, s_o, p.isotropic_fraction)
            phi_terms.append(np.logaddexp(l1, l2) - np.log(2.0))
    mass_terms, phi_terms = np.array(mass_terms), np.array(phi_terms)
    log_l = -n_exp + np.sum(np.log(eta) + mass_terms + phi_terms)
    return {"log_l": log_l, "n_exp": n_exp, "mass": mass_terms, "phi": phi_terms}


# --- fixtures ------------------------------------------------------------------------------

def _limits(s_cols, model):
    g = model.gaia
    m_lim, acc = mass_limits(s_cols["m1"] + s_cols["m2"], s_cols["p_bin"], s_cols["distance"],
                             s_cols["sigma_m"], s_cols["n_meas"],
                             period_ratio=model.planets.period_ratio,
                             snr_threshold=g.snr_threshold, duration_day=g.duration_day)
    return np.asarray(m_lim), np.asarray(acc)


def _setup(overrides, seed):
    """A 60-pc mock cut to ~400 binaries. Within 60 pc nearly every M_lim is below M_min
    (S = 1 exactly), which would not test the selection integral: the non-host binaries'
    σ_m are scaled by log-uniform factors 0.1–30, so that their M_lim spread over [0.05, >100] M_J
    (the likelihood accepts any survey), and a third of the hosts get M_lim ≈ 0.85 M_obs so
    that the detection step cuts into the measurement window. Every fourth detection is moved
    to a measured mass of 1 M_J (its host's σ_m scaled to M_lim = 0.6 M_J), so that its window
    straddles the turnover M_turn (0.95 M_J): the split there is exercised too."""
    model = load_model(MODEL_PATH, [*MOCK_SETS, *overrides])
    mock = draw_mock(model, jax.random.key(seed))
    st, dt = mock["survey"], mock["detections"].copy()
    is_host = np.isin(np.asarray(st["id"]), np.asarray(dt["host_id"]))
    keep = np.union1d(np.arange(N_SURVEY), np.flatnonzero(is_host))
    st, is_host = st[keep], is_host[keep]
    m_lim0, _ = _limits(survey_columns(st, model), model)
    rng = np.random.default_rng(seed)
    scale = np.where(is_host, 1.0, 10.0 ** rng.uniform(-1.0, 1.5, len(st)))
    row = {h: i for i, h in enumerate(np.asarray(st["id"]).tolist())}
    for i in range(1, len(dt), 4):  # 1 M_J, on a host whose limit is lowered to 0.6 M_J
        dt["mass"][i] = 1.0 * dt["mass"].unit
        r = row[str(dt["host_id"][i])]
        scale[r] = 0.6 / m_lim0[r]
    host_rows = np.flatnonzero(is_host)[::3]
    min_mass: dict[str, float] = {}
    for h, m in zip(np.asarray(dt["host_id"]).tolist(), dt["mass"].value, strict=True):
        min_mass[h] = min(float(m), min_mass.get(h, np.inf))
    for r in host_rows:
        scale[r] = 0.85 * min_mass[str(st["id"][r])] / m_lim0[r]
    st["sigma_m"] = st["sigma_m"] * scale
    s_cols = survey_columns(st, model)
    d_cols, host = detection_columns(dt, s_cols["id"])
    data = prepare_data(survey_arrays(s_cols), host, d_cols, model)
    m_lim, acc = _limits(s_cols, model)
    by_id = dict(zip(s_cols["id"].tolist(), range(len(s_cols["id"])), strict=True))
    det = {k: np.asarray(v) for k, v in d_cols.items()}
    det["m_lim_host"] = np.array([m_lim[by_id[h]] for h in np.asarray(dt["host_id"]).tolist()])
    return {"model": model, "mock": mock, "s_cols": s_cols, "d_cols": d_cols, "host": host,
            "data": data, "survey": {"m_lim": m_lim, "accessible": acc}, "det": det,
            "fixed": fixed_population(model), "priors": resolve_priors(model), "ref": {}}


@pytest.fixture(scope="module")
def setup():
    return _setup([], seed=1)


@pytest.fixture(scope="module")
def setup_iso(setup):
    """The same catalogue under a model with an isotropic fraction (the mixture branch)."""
    model = load_model(MODEL_PATH, [*MOCK_SETS, "planets.isotropic_fraction=0.2"])
    return dict(setup, model=model, fixed=fixed_population(model))


def _params(setup, name):
    lam = LAMBDAS[name]
    return dict(fiducial_params(setup["model"]) if lam is None else lam)


def _reference(setup, name):
    """The reference at a named Λ, computed once per module (a few seconds each)."""
    if name not in setup["ref"]:
        setup["ref"][name] = reference(_params(setup, name), setup["survey"], setup["det"],
                                       setup["model"])
    return setup["ref"][name]


def _log_prior(params, priors):
    """Plain log prior of the sampled sites (uniform / loguniform only in the default file)."""
    total = 0.0
    for name, (fam, *v) in priors.items():
        x = params[name]
        if fam == "uniform":
            total += -np.log(v[1] - v[0])
        elif fam == "loguniform":
            total += -np.log(x) - np.log(np.log(v[1] / v[0]))
        else:
            raise AssertionError(f"unexpected prior family {fam}")
    return total


# --- the key test: reference = log_likelihood = NumPyro log density --------------------------

def test_setup_is_meaningful(setup):
    """A few hundred binaries with M_lim spread over the mass range, detections with
    unresolved nodes, a third of them cut by their host's limit."""
    det, sv = setup["det"], setup["survey"]
    assert 300 <= len(setup["s_cols"]["id"]) <= 500
    assert len(det["mass"]) >= 10
    assert not det["nodes_resolved"].any()
    m = sv["m_lim"][sv["accessible"]]
    assert len(m) >= 50
    p = setup["model"].planets
    for lo, hi in ((p.mass_min_mj, p.mass_turn_mj), (p.mass_turn_mj, 5.0), (5.0, 30.0),
                   (30.0, p.mass_cap_mj)):
        assert np.sum((m > lo) & (m < hi)) >= 5, (lo, hi)
    assert np.sum(det["m_lim_host"] > 0.5 * det["mass"]) >= len(det["mass"]) // 4


@pytest.mark.parametrize("name", list(LAMBDAS))
def test_reference_matches_likelihood_and_numpyro(setup, name):
    params = _params(setup, name)
    ref = _reference(setup, name)
    jp = {k: jnp.asarray(v) for k, v in params.items()}
    log_l, n_exp = (float(x) for x in ll_jit(jp, setup["data"], setup["fixed"]))
    assert setup["priors"] == _PRIORS
    log_joint, n_exp_site = numpyro_log_density(jp, setup["data"], setup["fixed"])
    log_l_numpyro = float(log_joint) - _log_prior(params, setup["priors"])
    rel = abs(log_l / ref["log_l"] - 1.0)
    rel_np = abs(log_l_numpyro / ref["log_l"] - 1.0)
    print(f"\n{name}: ln L ref {ref['log_l']:.10g}  rel diff likelihood {rel:.2e}, "
          f"numpyro {rel_np:.2e}; abs {abs(log_l - ref['log_l']):.2e}; N_exp rel "
          f"{abs(n_exp / ref['n_exp'] - 1):.2e}")
    assert rel < 1e-6
    assert rel_np < 1e-6
    assert n_exp == pytest.approx(ref["n_exp"], rel=1e-6)
    assert float(n_exp_site) == pytest.approx(n_exp, rel=1e-12)
    # per detection: the mass and Φ terms separately (absolute, in nats)
    mass, phi = (np.asarray(x) for x in terms(jp, setup["data"].detections, setup["fixed"]))
    np.testing.assert_allclose(mass, ref["mass"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(phi, ref["phi"], rtol=0, atol=1e-7)


def test_reference_matches_with_isotropic_fraction(setup_iso):
    params = MID
    ref = reference(params, setup_iso["survey"], setup_iso["det"], setup_iso["model"])
    jp = {k: jnp.asarray(v) for k, v in params.items()}
    log_l = float(ll_jit(jp, setup_iso["data"], setup_iso["fixed"])[0])
    print(f"\nf_iso = 0.2: rel diff {abs(log_l / ref['log_l'] - 1):.2e}")
    assert log_l == pytest.approx(ref["log_l"], rel=1e-6)


def test_fiducial_n_exp_is_the_forecast():
    """The prior-predictive N_exp at the fiducial point is the forecast total (one selection
    implementation): equal to 1e-9 relative (only the summation order differs)."""
    model = load_model(MODEL_PATH)
    r = paper_prior_predictive(model, draws=200)
    total = run_forecast(model).total_detected
    assert r["fiducial_expected"] == pytest.approx(total, rel=1e-9)
    assert r["forecast_total_detected"] == pytest.approx(total, rel=1e-12)


# --- gradients, empty lists, padding --------------------------------------------------------

@pytest.mark.parametrize("name", ["fiducial", "wide", "small-mmax"])
def test_gradients_match_finite_differences(setup, name):
    """∂ ln L/∂Λ (autodiff) vs central differences with relative step 1e-6: truncation
    ~h² ln L''' ≲ 1e-9, rounding ε |ln L| / h ≲ 1e-8 of the term size; assert 1e-6 relative
    with an absolute floor of 1e-6 |ln L| / |Λ_k| (the scale of the individual terms)."""
    params = _params(setup, name)
    jp = {k: jnp.asarray(v) for k, v in params.items()}
    g = {k: float(v) for k, v in grad_ll(jp, setup["data"], setup["fixed"]).items()}
    f0 = float(ll_jit(jp, setup["data"], setup["fixed"])[0])
    for k, x in params.items():
        h = 1e-6 * abs(x)
        up = dict(jp, **{k: jnp.asarray(x + h)})
        dn = dict(jp, **{k: jnp.asarray(x - h)})
        fd = (float(ll_jit(up, setup["data"], setup["fixed"])[0])
              - float(ll_jit(dn, setup["data"], setup["fixed"])[0])) / (2 * h)
        assert np.isfinite(g[k])
        assert g[k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * abs(f0) / abs(x)), (k, g[k], fd)


def test_mass_window_gradient_in_m_max_with_the_split_point_held():
    """d/dM_max of mass windows that M_max splits, with the soft edge: the split point is held
    under differentiation (exact for a continuous integrand), and the gradient matches central
    differences. (With a hard edge the piece above M_max is empty, −inf, and its gradient is
    not finite: the sampler needs the soft edge, docs/inference.md.)"""
    edge = 30.0
    from gaiacbp.inference.likelihood import _log_window
    from gaiacbp.population.massfunction import MassFunction

    m_obs = jnp.array([9.0, 11.0])
    ln_lo, ln_hi = jnp.log(m_obs) - 0.6, jnp.log(m_obs) + 0.6
    err_abs, err_frac = jnp.array([1.5, 2.0]), jnp.array([0.05, 0.05])

    def window(m_max):
        mf = MassFunction(slope=-0.3, m_min=0.3, m_max=m_max, m_cap=100.0, edge_slope=edge)
        return jnp.sum(_log_window(ln_lo, ln_hi, m_obs, err_abs, err_frac, mf))

    x, h = 10.0, 1e-5
    fd = (float(window(x + h)) - float(window(x - h))) / (2 * h)
    assert abs(fd) > 0.01  # M_max inside both windows matters
    assert float(jax.grad(window)(x)) == pytest.approx(fd, rel=1e-6)


def test_empty_detection_list(setup):
    """No detections: ln L = −N_exp (the same N_exp as with detections), and finite gradients."""
    empty, host = detection_columns(setup["mock"]["detections"][:0], setup["s_cols"]["id"])
    assert len(host) == 0
    model = setup["model"]
    data0 = prepare_data(survey_arrays(setup["s_cols"]), host, empty, model)
    assert data0.detections.weight.shape == (0,)
    params = {k: jnp.asarray(v) for k, v in _params(setup, "wide").items()}
    log_l0, n_exp0 = (float(x) for x in ll_jit(params, data0, setup["fixed"]))
    _, n_exp = (float(x) for x in ll_jit(params, setup["data"], setup["fixed"]))
    assert log_l0 == pytest.approx(-n_exp0, rel=1e-14)
    assert n_exp0 == pytest.approx(n_exp, rel=1e-14)
    assert log_l0 == pytest.approx(-_reference(setup, "wide")["n_exp"], rel=1e-6)
    g = grad_ll(params, data0, setup["fixed"])
    assert all(np.isfinite(float(v)) for v in g.values())
    assert float(g["eta"]) == pytest.approx(-n_exp0 / float(params["eta"]), rel=1e-12)


def test_padding_does_not_change_log_l(setup):
    """pad_to=64 adds weight-0 rows: ln L and its gradient unchanged (1e-12: summation order)."""
    model = setup["model"]
    padded = prepare_data(survey_arrays(setup["s_cols"]), setup["host"], setup["d_cols"], model,
                          pad_to=64)
    n = len(setup["det"]["mass"])
    assert padded.detections.weight.shape[0] == 64 * -(-n // 64) > n
    for name in ("fiducial", "wide"):
        jp = {k: jnp.asarray(v) for k, v in _params(setup, name).items()}
        a = float(ll_jit(jp, setup["data"], setup["fixed"])[0])
        b = float(ll_jit(jp, padded, setup["fixed"])[0])
        assert b == pytest.approx(a, rel=1e-12)
        ga = grad_ll(jp, setup["data"], setup["fixed"])
        gb = grad_ll(jp, padded, setup["fixed"])
        for k in ga:
            assert float(gb[k]) == pytest.approx(float(ga[k]), rel=1e-10, abs=1e-10)


# --- the node ambiguity: the two-candidate mixture must use densities on the sphere ----------

def _simulate_candidates(seed, n, sigma_deg, sigma_o_deg):
    """Isotropic binaries, Fisher planets about them, Fisher measurement error; both nodes
    reported modulo 180° (the mock's convention); returns the two candidates [rad]."""
    k1, k2, k3 = jax.random.split(jax.random.key(seed), 3)
    zb = inc.sample_isotropic(k1, (n,))
    n_p = inc.sample_fisher_about(k2, zb, inc.kappa_from_sigma_deg(sigma_deg))
    n_o = inc.sample_fisher_about(k3, n_p, inc.kappa_from_sigma_deg(sigma_o_deg))
    i_b, o_b = inc.normal_angles(zb)
    i_p, o_p = inc.normal_angles(n_o)
    c1, c2 = inc.mutual_inclination_candidates(i_b, jnp.mod(o_b, jnp.pi), i_p,
                                               jnp.mod(o_p, jnp.pi))
    return jnp.clip(c1, 1e-9, jnp.pi - 1e-9), jnp.clip(c2, 1e-9, jnp.pi - 1e-9)


def _mle_sigma(log_lik):
    """Maximum-likelihood σ_Φ and its standard error (observed information) in ln σ."""
    f = jax.jit(log_lik)
    res = optimize.minimize_scalar(lambda t: -float(f(jnp.exp(t))), bounds=(np.log(5.0),
                                   np.log(90.0)), method="bounded",
                                   options={"xatol": 1e-6})
    t = res.x
    h = 1e-3
    curv = (float(f(jnp.exp(t + h))) - 2 * float(f(jnp.exp(t))) + float(f(jnp.exp(t - h)))) / h**2
    return float(np.exp(t)), float(np.exp(t) / np.sqrt(-curv))


SIGMA_TRUE, SIGMA_OBS, N_AMB = 40.0, 5.0, 20000


def _amb_detections(c1, c2):
    zeros = jnp.zeros(N_AMB)
    return Detections(zeros, zeros, zeros, zeros, zeros, c1, c2, jnp.full(N_AMB, SIGMA_OBS),
                      jnp.ones(N_AMB), jnp.ones(N_AMB))


def test_ambiguous_phi_term_is_consistent():
    """Fisher consistency: 20 000 synthetic ambiguous detections at σ_Φ = 40° — the MLE of
    σ_Φ from ``log_phi_term`` lies within 4 standard errors of the truth (SE ≈ 0.23°)."""
    det = _amb_detections(*_simulate_candidates(0, N_AMB, SIGMA_TRUE, SIGMA_OBS))
    s_hat, se = _mle_sigma(lambda s: jnp.sum(log_phi_term(det, s, 0.0)))
    print(f"\nMLE sigma_phi {s_hat:.3f} +- {se:.3f} (truth {SIGMA_TRUE})")
    assert abs(s_hat - SIGMA_TRUE) < 4 * se, (s_hat, se)


def test_ambiguous_phi_density_mixture_is_biased():
    """Control (the check above has power): the mean of the candidates' densities *in Φ*,
    which weights each by sin Φ_c, biases σ_Φ upward by ≈ 4.5° ≫ 4 SE."""
    c1, c2 = _simulate_candidates(0, N_AMB, SIGMA_TRUE, SIGMA_OBS)

    def log_lik(s):
        return jnp.sum(jnp.logaddexp(inc.log_measured_phi_density(c1, s, SIGMA_OBS),
                                     inc.log_measured_phi_density(c2, s, SIGMA_OBS)))

    s_hat, se = _mle_sigma(log_lik)
    assert s_hat - SIGMA_TRUE > 4 * se, (s_hat, se)


def test_windows_straddling_the_turnover_get_a_lower_row(setup):
    """The reference comparisons above include windows split at M_turn (their part below it is
    a row of its own), and padding adds only dropped rows."""
    det = setup["data"].detections
    p = setup["model"].planets
    n_x = det.x_index.shape[0]
    assert n_x > 0, "the test catalogue has no window straddling M_turn"
    np.testing.assert_allclose(np.exp(det.x_ln_hi), p.mass_turn_mj)
    np.testing.assert_allclose(np.exp(det.ln_lo[det.x_index]), p.mass_turn_mj)
    padded = prepare_data(survey_arrays(setup["s_cols"]), setup["host"], setup["d_cols"],
                          setup["model"], pad_to=64)
    assert padded.detections.x_index.shape[0] % 32 == 0
    assert np.all(np.asarray(padded.detections.x_index)[n_x:] == 64 * -(-len(det.m_obs) // 64))
