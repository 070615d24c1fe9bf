r"""The selection of the period-ratio population (gaiacbp.yields.periods) against a brute-force
reference.

* **Selection.** The brute-force reference (numpy/scipy only, per binary; no gaiacbp.yields or
  gaiacbp.population.massfunction code) is C_j = ∫_0^{τ_j} p(t|γ) S(w_j − 2t/3) dt with p(t|γ) =
  e^{γt}/Z, Z = (e^{γL} − 1)/γ, and S the survival function of the plain piecewise-power-law
  density (cumulative in closed form per segment); the integral over t is a
  64-point Gauss–Legendre rule on each piece between the kinks (t where w − 2t/3 crosses M_min,
  M_turn, M_max, M_cap), where the integrand is smooth: error ≪ 1e-12. N_exp = η Σ_j C_j and its
  gradient (central differences of the reference, relative step 1e-5: truncation ~1e-10) must
  agree with the compressed evaluation to 1e-6 relative (the issue's target; measured ≲ 1e-8).
  The plain references are in ``tests/periods_reference.py``.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from periods_reference import L, reference_fractions

from gaiacbp.config import load_model, models_dir
from gaiacbp.yields import periods as ysel
from gaiacbp.yields.selection import mass_grid

MODEL_PATH = models_dir() / "inference" / "periods.toml"


SEL_PARAMS = [
    {"eta": 0.1, "mass_slope": -0.1737, "mass_max_mj": 30.0, "period_ratio_slope": -1.0},
    {"eta": 0.3, "mass_slope": 0.8, "mass_max_mj": 5.0, "period_ratio_slope": -3.0},
    {"eta": 0.05, "mass_slope": -1.5, "mass_max_mj": 1.5, "period_ratio_slope": 0.0},
    {"eta": 0.02, "mass_slope": -0.5, "mass_max_mj": 60.0, "period_ratio_slope": 2.5},
]


@pytest.fixture(scope="module")
def survey_geometry():
    """(w, τ) of 600 binaries spanning every regime: limits below M_min, inside the mass range
    and above M_cap at k_crit, full and partial ranges of k, and inaccessible binaries."""
    rng = np.random.default_rng(11)
    n = 600
    w = rng.uniform(math.log(0.05), math.log(400.0), n)
    tau = np.minimum(rng.uniform(-0.5, L + 0.7, n), L)
    return w, tau


def _nexp(ps, params, mf):
    return ysel.period_expected_yield(ps, params["eta"], mf._replace(
        slope=params["mass_slope"], m_max=params["mass_max_mj"]), params["period_ratio_slope"])


nexp_vg = jax.jit(jax.value_and_grad(_nexp, argnums=1))


@pytest.mark.parametrize("params", SEL_PARAMS, ids=lambda p: f"gamma{p['period_ratio_slope']}")
def test_compressed_n_exp_and_gradient_match_brute_force(survey_geometry, params):
    model = load_model(MODEL_PATH)
    p = model.planets
    mf = p.mass_function()
    w, tau = survey_geometry
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    ps = jax.jit(ysel.compress_periods, static_argnums=(4,))(
        jnp.asarray(w), jnp.asarray(tau), jnp.ones(len(w), bool), edges, L)
    ref = params["eta"] * reference_fractions(w, tau, params, p).sum()
    jp = {k: jnp.asarray(v) for k, v in params.items()}
    val, grad = nexp_vg(ps, jp, mf)
    rel = abs(float(val) / ref - 1)
    print(f"\nN_exp ref {ref:.12g}, rel err {rel:.1e}", end="")
    assert rel <= 1e-6
    for k in ("eta", "mass_slope", "mass_max_mj", "period_ratio_slope"):
        h = 1e-5 * max(abs(params[k]), 1.0)
        up, dn = dict(params, **{k: params[k] + h}), dict(params, **{k: params[k] - h})
        fd = (up["eta"] * reference_fractions(w, tau, up, p).sum()
              - dn["eta"] * reference_fractions(w, tau, dn, p).sum()) / (2 * h)
        err = abs(float(grad[k]) / fd - 1)
        print(f"; d/d{k} rel err {err:.1e}", end="")
        assert err <= 1e-6, (k, float(grad[k]), fd)
    # the per-binary evaluation (forecast, mocks) agrees with the compressed one
    per = np.asarray(ysel.detected_fractions(ysel.PeriodGeometry(None, jnp.asarray(w),
                                                                 jnp.asarray(tau)), edges,
                                             mf._replace(slope=params["mass_slope"],
                                                         m_max=params["mass_max_mj"]),
                                             params["period_ratio_slope"], L))
    assert params["eta"] * per.sum() == pytest.approx(float(val), rel=1e-9)
    assert np.all(per >= -1e-12) and np.all(per <= 1 + 1e-12)


def test_compression_is_independent_of_survey_order(survey_geometry):
    """The compression is a sum: permuting the binaries changes only rounding."""
    model = load_model(MODEL_PATH)
    p = model.planets
    w, tau = survey_geometry
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    comp = jax.jit(ysel.compress_periods, static_argnums=(4,))
    perm = np.random.default_rng(0).permutation(len(w))
    a = comp(jnp.asarray(w), jnp.asarray(tau), jnp.ones(len(w), bool), edges, L)
    b = comp(jnp.asarray(w[perm]), jnp.asarray(tau[perm]), jnp.ones(len(w), bool), edges, L)
    mf = p.mass_function()
    prm = SEL_PARAMS[0]
    assert float(_nexp(a, prm, mf)) == pytest.approx(float(_nexp(b, prm, mf)), rel=1e-12)
