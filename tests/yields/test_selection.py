"""Selection (gaiacbp.yields.selection): the compressed expected yield against plain references.

The compressed N_exp (binned ln M_lim with Taylor moments) must equal the per-binary sum
Σ_j S(M_lim,j)·1[accessible] whenever every knot of the mass function is a grid edge: the module
docstring bounds the series truncation by (s h/2)^{K+1}/(K+1)! ≈ 1e-17 per binary. We assert
1e-12 relative (stricter than the 1e-9 asked for; measured ≤ 3e-16 on 2·10⁴ binaries, the margin
covers summation order). A mis-binned binary costs ~p h ≈ 5e-3 / n, a series of order K = 1
instead of 6 already 4e-8: both fail. With a free M_max inside a
bin the documented error p |a + b| h²/8 per binary of that bin is checked as a bound. An
independent reference integrates a plain-numpy density by Gauss–Legendre quadrature.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gaiacbp.config import load_model
from gaiacbp.population.massfunction import MassFunction, log_pdf_lnm, survival
from gaiacbp.yields import selection
from gaiacbp.yields.selection import (
    BIN_WIDTH,
    Survey,
    detection_sum,
    mass_grid,
    survey_expected_yield,
    survey_mass_limits,
)

INF = float("inf")
M_MIN, M_CAP = 0.31, 30.0
DURATION = 5 * 365.25  # nominal mission [d]

MFS = {
    "fiducial": load_model().planets.mass_function(),  # models/sahlmann2015.toml (calibrated)
    "soft-peak": MassFunction(3.225, M_MIN, 0.9265, M_CAP, 0.1727),
    "turn-soft": MassFunction(-0.31, M_MIN, 8.0, M_CAP, 1.2, 1.5, 2.0),
    "soft-negative": MassFunction(-0.31, M_MIN, 4.0, M_CAP, 1.5),
    "soft-flat": MassFunction(0.0, M_MIN, 2.0, M_CAP, 0.6),
    "hard-inside": MassFunction(-0.31, M_MIN, 5.0, M_CAP, INF),
    "hard-flat": MassFunction(0.0, M_MIN, 10.0, M_CAP, INF),
    "hard-full": MassFunction(-0.31, M_MIN, M_CAP, M_CAP, INF),  # the paper's [0.31, 30] law
    "steep": MassFunction(-2.0, M_MIN, 3.0, M_CAP, 4.0),
}

# jitted once per input shape: eager dispatch of the many small ops would dominate the run time
compress = jax.jit(selection.compress, static_argnames=("n_segments",))
detection_sum_j = jax.jit(detection_sum)
expected_yield = jax.jit(selection.expected_yield)
survival_j = jax.jit(survival)


# one grid with every knot (M_max, M_turn) of MFS as an edge (one input shape for all tests)
EDGES = mass_grid(M_MIN, M_CAP, breaks_mj=tuple(k for mf in MFS.values()
                                                for k in (mf.m_max, mf.turn_mj) if k > 0))


def edges_for(mf):
    e = np.asarray(EDGES).tolist()
    for knot in (mf.m_max, mf.turn_mj):
        assert not M_MIN < knot < M_CAP or math.log(knot) in e
    return EDGES


def random_limits(seed, n=20_000):
    """M_lim log-uniform over [0.05, 200] M_J (below M_min, inside, above M_cap); 80% accessible."""
    rng = np.random.default_rng(seed)
    m_lim = np.exp(rng.uniform(math.log(0.05), math.log(200.0), n))
    acc = rng.uniform(size=n) < 0.8
    return jnp.asarray(m_lim), jnp.asarray(acc)


def plain_sum(m_lim, acc, mf, weights=None):
    w = np.where(np.asarray(acc), 1.0, 0.0) * (1.0 if weights is None else np.asarray(weights))
    return float(np.sum(w * np.asarray(survival_j(m_lim, mf))))


# --- compressed == plain ---------------------------------------------------------------------

@pytest.mark.parametrize("name", list(MFS))
@pytest.mark.parametrize("seed", [0, 1])
def test_compressed_equals_plain_sum(name, seed):
    mf = MFS[name]
    m_lim, acc = random_limits(seed)
    cs = compress(m_lim, acc, edges_for(mf))
    got = float(detection_sum_j(cs, mf)[0])
    assert got == pytest.approx(plain_sum(m_lim, acc, mf), rel=1e-12)


def test_compressed_with_weights():
    mf = MFS["fiducial"]
    m_lim, acc = random_limits(3)
    w = jnp.asarray(np.random.default_rng(4).uniform(0.0, 2.0, m_lim.shape))
    cs = compress(m_lim, acc, edges_for(mf), weights=w)
    assert float(detection_sum_j(cs, mf)[0]) == pytest.approx(plain_sum(m_lim, acc, mf, w),
                                                              rel=1e-12)


def test_compressed_counts_below_and_above():
    # M_lim ≤ M_min: S = 1 (counted in n_below); M_lim ≥ M_cap: S = 0 (dropped)
    mf = MFS["fiducial"]
    m_lim = jnp.asarray([0.01, 0.2, M_MIN, 30.0, 45.0, 1e3])
    acc = jnp.asarray([True, True, True, True, True, False])
    cs = compress(m_lim, acc, edges_for(mf))
    assert float(cs.n_below[0]) == 3.0
    assert float(cs.counts.sum()) == 0.0
    assert float(detection_sum_j(cs, mf)[0]) == pytest.approx(3.0, abs=1e-12)


@pytest.mark.parametrize("name", ["fiducial", "hard-inside"])
def test_segments_give_per_segment_sums(name):
    mf = MFS[name]
    n_seg = 5
    m_lim, acc = random_limits(5)
    seg = jnp.asarray(np.random.default_rng(6).integers(0, n_seg, m_lim.shape))
    cs = compress(m_lim, acc, edges_for(mf), segments=seg, n_segments=n_seg)
    got = np.asarray(detection_sum_j(cs, mf))
    assert got.shape == (n_seg,)
    for s in range(n_seg):
        want = plain_sum(m_lim, acc & (seg == s), mf)
        assert got[s] == pytest.approx(want, rel=1e-12)
    assert got.sum() == pytest.approx(plain_sum(m_lim, acc, mf), rel=1e-12)


@pytest.mark.parametrize("mf, knot, jump", [
    (MassFunction(3.225, M_MIN, 0.9265, M_CAP, 0.1727), 0.9265, 3.225 + 0.1727),  # |a + b|
    (MassFunction(-0.17, M_MIN, 30.0, M_CAP, INF, 0.9474, 3.0), 0.9474, 3.17),  # |a − c|
])
def test_free_knot_error_within_documented_bound(mf, knot, jump):
    # a knot that is not a grid edge: binaries in its bin get the other segment's slope; the
    # module docstring bounds the error by p |Δslope| h²/8 per binary of that bin
    edges = mass_grid(M_MIN, M_CAP)
    e = np.asarray(edges)
    g = int(np.searchsorted(e, math.log(knot)) - 1)
    assert e[g] < math.log(knot) < e[g + 1]  # the knot really is inside a bin
    h = e[g + 1] - e[g]
    rng = np.random.default_rng(8)
    m_lim = jnp.asarray(np.exp(rng.uniform(e[g], e[g + 1], 20_000)))
    acc = jnp.ones(m_lim.shape, bool)
    err = abs(float(detection_sum_j(compress(m_lim, acc, edges), mf)[0])
              - plain_sum(m_lim, acc, mf))
    p_knot = float(jnp.exp(log_pdf_lnm(knot, mf)))
    bound = 20_000 * p_knot * jump * h**2 / 8
    assert err <= 1.01 * bound
    # with the knot as a grid edge the same binaries are exact
    exact_edges = mass_grid(M_MIN, M_CAP, breaks_mj=(knot,))
    exact = float(detection_sum_j(compress(m_lim, acc, exact_edges), mf)[0])
    assert exact == pytest.approx(plain_sum(m_lim, acc, mf), rel=1e-12)


# --- brute-force reference --------------------------------------------------------------------

_X, _W = np.polynomial.legendre.leggauss(32)


def _dn_dlnm(u, mf):
    """Unnormalised dN/dlnM of the model (module docstring of gaiacbp.population.massfunction), in
    numpy:
    slope c below M_turn, a up to M_max, −b above (knots clipped to M_min ≤ M_t ≤ M_max ≤ M_cap)."""
    u_max = math.log(min(max(mf.m_max, mf.m_min), mf.m_cap))
    u_t = min(max(math.log(mf.turn_mj) if mf.turn_mj > 0 else -np.inf, math.log(mf.m_min)), u_max)
    x = u - u_max
    above = 0.0 if math.isinf(mf.edge_slope) else np.exp(-mf.edge_slope * x)
    turn = np.exp(mf.slope * (u_t - u_max) + mf.turn_slope * (u - u_t))
    return np.where(u < u_t, turn, np.where(x <= 0, np.exp(mf.slope * x), above))


def _quad(f, lo, hi, breaks, n_pieces=16):
    """∫ f du over [lo, hi], Gauss–Legendre on pieces split at ``breaks``."""
    if hi <= lo:
        return 0.0
    pts = sorted({*np.linspace(lo, hi, n_pieces + 1).tolist(), *(b for b in breaks
                                                                   if lo < b < hi)})
    b = np.asarray(pts)
    half = 0.5 * np.diff(b)[:, None]
    u = half * _X + 0.5 * (b[1:] + b[:-1])[:, None]
    return float(np.sum(half * _W * f(u)))


@pytest.mark.parametrize("name", ["fiducial", "soft-peak", "turn-soft", "soft-negative",
                                  "hard-inside", "hard-full"])
def test_expected_yield_against_quadrature(name):
    # r_det,j = ∫ f_p(M) 1[M ≥ M_lim,j] dM by quadrature of an independent numpy density,
    # N_exp = η Σ_j r_det,j over accessible binaries. 32-point Gauss–Legendre on 16 pieces is
    # exact to ~1e-15 for these exponentials in ln M (measured ≤ 5e-16), so 1e-10 relative
    # (stricter than the 1e-6 asked for)
    mf = MFS[name]
    eta = 0.1
    rng = np.random.default_rng(9)
    m_lim = np.exp(rng.uniform(math.log(0.1), math.log(60.0), 100))
    acc = rng.uniform(size=100) < 0.7
    lo, hi = math.log(M_MIN), math.log(M_CAP)
    knots = [math.log(k) for k in (mf.m_max, mf.turn_mj) if k > 0]

    def f(u):
        return _dn_dlnm(u, mf)

    z = _quad(f, lo, hi, knots)
    r_det = np.array([_quad(f, max(math.log(m), lo), hi, knots) / z for m in m_lim])
    want = eta * float(np.sum(r_det[acc]))
    cs = compress(jnp.asarray(m_lim), jnp.asarray(acc), edges_for(mf))
    got = float(expected_yield(cs, eta, mf)[0])
    assert got == pytest.approx(want, rel=1e-10)


# --- gradients of survey_expected_yield ---------------------------------------------------------

@pytest.fixture(scope="module")
def survey():
    """200 binaries: accessible ones with P_bin ≤ 250 d, inaccessible with P_bin ≥ 400 d, so that
    no binary sits at the accessibility threshold k P_bin = T (k = 6 → 304 d) while k moves."""
    rng = np.random.default_rng(10)
    n = 200
    p_bin = np.where(rng.uniform(size=n) < 0.85, np.exp(rng.uniform(0.0, math.log(250.0), n)),
                     np.exp(rng.uniform(math.log(400.0), math.log(3000.0), n)))
    return Survey(
        m_bin=jnp.asarray(rng.uniform(0.7, 2.6, n)),
        p_bin=jnp.asarray(p_bin),
        distance=jnp.asarray(rng.uniform(5.0, 200.0, n)),
        sigma_m_uas=jnp.asarray(rng.uniform(30.0, 300.0, n)),
        n_meas=jnp.asarray(np.full(n, 70.0)),
    )


@pytest.fixture(scope="module")
def n_exp(survey):
    edges = mass_grid(M_MIN, M_CAP, breaks_mj=(0.9474,))  # fixed turnover; M_max is free

    @jax.jit
    def f(theta):
        eta, a, m_max, k = theta
        mf = MassFunction(a, M_MIN, m_max, M_CAP, 0.5, 0.9474, 3.0)
        return survey_expected_yield(survey, eta, mf, period_ratio=k, edges=edges,
                                     snr_threshold=20.0, duration_day=DURATION)

    return f


def test_survey_expected_yield_gradient(n_exp):
    # central differences with relative step 1e-5: truncation ~1e-10 and rounding ~1e-11
    # relative; the compressed sum is smooth except where M_max crosses a bin centre (a jump
    # of O(p |a+b| h² n_bin)), which steps of 1e-5 × M_max = 3e-5 do not reach from M_max = 3.0
    # (asserted below). Measured agreement ≤ 2e-9 per component; tolerance 1e-7 relative per
    # component (the smallest, ∂N/∂M_max ≈ 0.019, is 300× below the largest).
    theta = jnp.asarray([0.1, -0.31, 3.0, 6.0])
    e = np.asarray(mass_grid(M_MIN, M_CAP, breaks_mj=(0.9474,)))
    centres = 0.5 * (e[1:] + e[:-1])
    assert np.min(np.abs(centres - math.log(3.0))) > 1e-4
    grad = np.asarray(jax.jit(jax.grad(n_exp))(theta))
    fd = np.empty(4)
    for i in range(4):
        h = 1e-5 * abs(float(theta[i]))
        dp, dm = theta.at[i].add(h), theta.at[i].add(-h)
        fd[i] = (float(n_exp(dp)) - float(n_exp(dm))) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-7, atol=0)
    assert np.all(grad != 0.0)  # every parameter moves the yield
    # N_exp is linear in η
    assert grad[0] == pytest.approx(float(n_exp(theta)) / 0.1, rel=1e-12)


def test_survey_expected_yield_matches_plain(survey, n_exp):
    # the same survey through mass_limits + plain survival (every knot a grid edge → 1e-12)
    mf = MassFunction(-0.31, M_MIN, 3.0, M_CAP, 0.5)
    kw = dict(period_ratio=6.0, snr_threshold=20.0, duration_day=DURATION)
    m_lim, acc = jax.jit(lambda s: survey_mass_limits(s, **kw))(survey)
    want = 0.1 * plain_sum(m_lim, acc, mf)
    got = float(jax.jit(lambda s, m: survey_expected_yield(s, 0.1, m, edges=edges_for(mf), **kw))(
        survey, mf))
    assert got == pytest.approx(want, rel=1e-12)
    assert int(np.sum(np.asarray(acc))) == int(np.sum(6.0 * np.asarray(survey.p_bin) <= DURATION))


# --- the grid --------------------------------------------------------------

def test_mass_grid_edges_and_breaks():
    breaks = (0.9265, 5.0, 100.0, 0.1)  # the last two lie outside (M_min, M_cap): ignored
    e = np.asarray(mass_grid(M_MIN, M_CAP, breaks_mj=breaks))
    assert e[0] == math.log(M_MIN) and e[-1] == math.log(M_CAP)
    for b in (0.9265, 5.0):
        assert math.log(b) in e.tolist()  # exactly, not to rounding
    assert np.all(np.diff(e) > 0)
    assert np.max(np.diff(e)) <= BIN_WIDTH * (1 + 1e-12)
    plain = np.asarray(mass_grid(M_MIN, M_CAP))
    assert math.log(0.9265) not in plain.tolist()
    assert len(e) >= len(plain)
    # a coarse width still keeps every break
    coarse = np.asarray(mass_grid(M_MIN, M_CAP, breaks_mj=(2.0,), bin_width=1.0))
    assert math.log(2.0) in coarse.tolist() and np.max(np.diff(coarse)) <= 1.0


def test_mass_grid_ignores_nonpositive_breaks():
    # M_turn = 0 means "no turnover" (config default); it must not be a grid edge
    e = np.asarray(mass_grid(M_MIN, M_CAP, breaks_mj=(0.0, 5.0)))
    np.testing.assert_array_equal(e, np.asarray(mass_grid(M_MIN, M_CAP, breaks_mj=(5.0,))))
