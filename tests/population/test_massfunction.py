"""The planet mass function of gaiacbp.population.massfunction (science.md §6): normalisation,
support,
survival/cdf/quantile consistency, sampling, gradients and continuity.

Reference integrals use composite Gauss–Legendre quadrature on log-spaced pieces with the
break M_max as a piece boundary: the density is a power law on each piece, so 32 nodes per
piece integrate it to ~1e-14 relative. Tolerances below are 1e-10 unless stated otherwise.
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from gaiacbp.config import load_model
from gaiacbp.population import massfunction as mfn
from gaiacbp.population.massfunction import MassFunction

# jitted once (the MassFunction is a pytree of values, so hard and soft edges share a trace):
# eager dispatch of the many small ops would dominate the run time
cdf = jax.jit(mfn.cdf)
log_norm = jax.jit(mfn.log_norm)
log_pdf = jax.jit(mfn.log_pdf)
log_pdf_lnm = jax.jit(mfn.log_pdf_lnm)
quantile = jax.jit(mfn.quantile)
survival = jax.jit(mfn.survival)

INF = float("inf")

# (slope a, M_min, M_max, M_cap, edge slope b, M_turn, turnover slope c) [M_J]
PARAMS = {
    "fiducial": load_model().planets.mass_function(),  # models/sahlmann2015.toml (calibrated)
    "soft-peak": MassFunction(3.225, 0.31, 0.9265, 30.0, 0.1727),  # rising, soft decline
    "flat-hard": MassFunction(0.0, 0.31, 30.0, 30.0, INF),
    "cumming-hard": MassFunction(-0.31, 0.31, 30.0, 30.0, INF),  # Cumming et al. (2008) slope
    "hard-inside": MassFunction(-0.31, 0.31, 5.0, 30.0, INF),  # hard edge below the cap
    "soft": MassFunction(1.0, 0.31, 3.0, 30.0, 2.0),
    "flat-soft": MassFunction(0.0, 0.31, 2.0, 30.0, 0.5),
    "steep-negative": MassFunction(-2.0, 0.1, 10.0, 80.0, 3.0),
    "tiny-slope": MassFunction(1e-10, 0.31, 4.0, 30.0, 1.0),  # exprel branch near s = 0
    "mmax-above-cap": MassFunction(0.5, 0.31, 50.0, 30.0, 1.0),
    "mmax-at-cap": MassFunction(-0.5, 0.31, 30.0, 30.0, 1.5),
    "turn-hard": MassFunction(-0.17, 0.31, 30.0, 30.0, INF, 0.95, 3.0),
    "turn-soft": MassFunction(-0.31, 0.31, 8.0, 30.0, 1.2, 1.5, 2.0),
    "turn-flat": MassFunction(0.0, 0.31, 5.0, 30.0, INF, 0.8, 0.0),
    "turn-below-min": MassFunction(-0.31, 0.31, 5.0, 30.0, 2.0, 0.1, 4.0),  # no turnover
    "turn-above-max": MassFunction(0.5, 0.31, 3.0, 30.0, 1.0, 10.0, 2.0),  # clipped to M_max
}
IDS = list(PARAMS)

_X, _W = np.polynomial.legendre.leggauss(32)


def _pieces(mf, lo, hi, n=24):
    """Log-spaced piece boundaries on [lo, hi], with M_max (if inside) as a boundary."""
    pts = set(np.geomspace(lo, hi, n + 1).tolist())
    for knot in (float(mf.m_max), float(mf.turn_mj)):
        if lo < knot < hi:
            pts.add(knot)
    return np.array(sorted(pts))


def integrate(f, mf, lo, hi):
    """∫_lo^hi f(M) dM by composite Gauss–Legendre (see module docstring)."""
    if hi <= lo:
        return 0.0
    b = _pieces(mf, lo, hi)
    half = 0.5 * np.diff(b)[:, None]
    m = half * _X + 0.5 * (b[1:] + b[:-1])[:, None]  # all nodes at once: [pieces, 32]
    return float(np.sum(half * _W * np.asarray(f(m))))


def pdf(m, mf):
    return np.exp(np.asarray(log_pdf(jnp.asarray(m), mf)))


def dn_dlnm(m, mf):
    """Unnormalised dN/dlnM: (M_t/M_max)^a (M/M_t)^c below M_t, (M/M_max)^a up to M_max,
    (M/M_max)^-b above (knots clipped to M_min ≤ M_t ≤ M_max ≤ M_cap), in plain numpy."""
    m_max = min(max(mf.m_max, mf.m_min), mf.m_cap)
    m_t = min(max(mf.turn_mj, mf.m_min), m_max)
    tail = 0.0 if math.isinf(mf.edge_slope) else (m / m_max) ** (-mf.edge_slope)
    return np.where(m < m_t, (m_t / m_max) ** mf.slope * (m / m_t) ** mf.turn_slope,
                    np.where(m <= m_max, (m / m_max) ** mf.slope, tail))


def upper_support(mf):
    """Largest mass with non-zero density."""
    if math.isinf(mf.edge_slope):
        return min(mf.m_max, mf.m_cap)
    return mf.m_cap


# --- normalisation and support ------------------------------------------------------------

@pytest.mark.parametrize("name", IDS)
def test_pdf_integrates_to_one(name):
    mf = PARAMS[name]
    total = integrate(lambda m: pdf(m, mf), mf, mf.m_min, mf.m_cap)
    assert total == pytest.approx(1.0, abs=1e-10)


@pytest.mark.parametrize("name", IDS)
def test_pdf_lnm_is_pdf_times_mass(name):
    mf = PARAMS[name]
    m = jnp.geomspace(mf.m_min * 1.001, upper_support(mf) * 0.999, 50)
    np.testing.assert_allclose(np.asarray(log_pdf_lnm(m, mf)),
                               np.asarray(log_pdf(m, mf) + jnp.log(m)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", IDS)
def test_pdf_vanishes_outside_support(name):
    mf = PARAMS[name]
    outside = [mf.m_min * 0.999, mf.m_min * 0.5, 1e-3, mf.m_cap * 1.001, mf.m_cap * 10]
    if math.isinf(mf.edge_slope) and mf.m_max < mf.m_cap:
        outside += [mf.m_max * 1.001, 0.5 * (mf.m_max + mf.m_cap)]
    lp = np.asarray(log_pdf(jnp.asarray(outside), mf))
    assert np.all(np.isneginf(lp)), lp
    inside = jnp.geomspace(mf.m_min, upper_support(mf), 40)
    assert np.all(np.isfinite(np.asarray(log_pdf(inside, mf))))


@pytest.mark.parametrize("name", IDS)
def test_log_norm_matches_quadrature(name):
    # the unnormalised dN/dlnM of the module docstring, written out independently
    mf = PARAMS[name]
    z = integrate(lambda m: dn_dlnm(m, mf) / m, mf, mf.m_min, mf.m_cap)
    assert float(log_norm(mf)) == pytest.approx(math.log(z), abs=1e-10)


# --- survival / cdf / quantile --------------------------------------------------------------

@pytest.mark.parametrize("name", IDS)
def test_survival_limits_and_monotone(name):
    mf = PARAMS[name]
    assert float(survival(mf.m_min, mf)) == pytest.approx(1.0, abs=1e-14)
    assert float(survival(mf.m_cap, mf)) == pytest.approx(0.0, abs=1e-14)
    # clipped outside the support
    assert float(survival(mf.m_min / 3, mf)) == pytest.approx(1.0, abs=1e-14)
    assert float(survival(mf.m_cap * 3, mf)) == pytest.approx(0.0, abs=1e-14)
    m = jnp.geomspace(mf.m_min, mf.m_cap, 2001)
    s = np.asarray(survival(m, mf))
    assert np.all(np.diff(s) <= 1e-15)
    # strictly decreasing where there is density
    top = upper_support(mf)
    inner = np.asarray(m) < top * 0.999
    assert np.all(np.diff(s[inner]) < 0)


@pytest.mark.parametrize("name", IDS)
def test_survival_equals_one_minus_integral(name):
    mf = PARAMS[name]
    for m_lim in np.geomspace(mf.m_min * 1.01, mf.m_cap * 0.99, 9):
        below = integrate(lambda m: pdf(m, mf), mf, mf.m_min, float(m_lim))
        assert float(survival(m_lim, mf)) == pytest.approx(1.0 - below, abs=1e-10)
        assert float(cdf(m_lim, mf)) == pytest.approx(below, abs=1e-10)


@pytest.mark.parametrize("name", IDS)
def test_survival_derivative_is_minus_pdf(name):
    mf = PARAMS[name]
    m = jnp.geomspace(mf.m_min * 1.01, upper_support(mf) * 0.99, 15)
    # away from the kinks at M_max and M_turn
    m = m[(jnp.abs(jnp.log(m / mf.m_max)) > 1e-3) & (jnp.abs(jnp.log(m / mf.turn_mj)) > 1e-3)]
    ds = jax.vmap(jax.grad(lambda x: survival(x, mf)))(m)
    np.testing.assert_allclose(np.asarray(ds), -pdf(m, mf), rtol=1e-10)


@pytest.mark.parametrize("name", IDS)
def test_quantile_inverts_cdf(name):
    mf = PARAMS[name]
    p = jnp.linspace(0.0, 1.0, 201)
    m = quantile(p, mf)
    assert np.all(np.asarray(m) >= mf.m_min * (1 - 1e-12))
    assert np.all(np.asarray(m) <= upper_support(mf) * (1 + 1e-12))
    np.testing.assert_allclose(np.asarray(cdf(m, mf)), np.asarray(p), rtol=0, atol=1e-10)
    m_in = jnp.geomspace(mf.m_min, upper_support(mf), 101)
    np.testing.assert_allclose(np.asarray(quantile(cdf(m_in, mf), mf)), np.asarray(m_in),
                               rtol=1e-9)


@pytest.mark.parametrize("name", ["fiducial", "soft-peak", "cumming-hard", "hard-inside",
                                  "soft", "steep-negative", "turn-soft"])
def test_samples_by_inversion_have_the_right_histogram(name):
    # 200 000 draws in 30 bins in ln M; χ² against the exact bin probabilities from cdf.
    # Bound dof + 5√(2 dof) (p ≈ 1e-5 for a correct sampler, seeded so deterministic); a
    # slope error of 0.05 gives χ² in the hundreds.
    mf = PARAMS[name]
    n = 200_000
    u = jax.random.uniform(jax.random.key(42), (n,))
    m = np.asarray(quantile(u, mf))
    edges = np.geomspace(mf.m_min, mf.m_cap, 31)
    obs, _ = np.histogram(m, bins=edges)
    exp = n * np.diff(np.asarray(cdf(jnp.asarray(edges), mf)))
    empty = exp < 1e-9
    assert np.all(obs[empty] == 0)
    ok = exp >= 5
    chi2 = float(np.sum((obs[ok] - exp[ok]) ** 2 / exp[ok]))
    dof = int(ok.sum()) - 1
    assert chi2 < dof + 5 * math.sqrt(2 * dof), chi2


# --- gradients and continuity -----------------------------------------------------------------

@jax.jit
def _survival_of(m_lim, a, m_max, b, m_turn=0.0, c=0.0):
    return mfn.survival(m_lim, MassFunction(a, 0.31, m_max, 30.0, b, m_turn, c))


@pytest.mark.parametrize("m_lim", [0.5, 2.0, 12.0])
@pytest.mark.parametrize("theta", [(3.225, 0.9265, 0.1727, 0.0, 0.0), (-0.31, 4.0, 1.5, 0.0, 0.0),
                                   (0.0, 4.0, 1.5, 0.0, 0.0), (-0.17, 6.0, 0.8, 0.95, 3.0),
                                   (-0.31, 20.0, 2.0, 1.3, 1.5)])
def test_survival_gradients(m_lim, theta):
    # soft edge: differentiable in (a, M_max, b) and the turnover (M_turn, c) away from the
    # knots (M_lim ≠ M_max, M_turn). check_grads compares forward- and reverse-mode
    # derivatives with finite differences (eps 1e-4, its float64 tolerance 1e-5 scaled). First
    # order only: second order costs ~10 s of compilation.
    check_grads(functools.partial(_survival_of, m_lim), theta, order=1, modes=["fwd", "rev"])


def test_survival_gradients_hard_edge():
    # a hard edge is still differentiable in a and M_max (M_lim ≠ M_max), with finite grads
    for m_lim in (0.5, 1.5):
        check_grads(lambda a, m_max, m=m_lim: _survival_of(m, a, m_max, INF, 0.0, 0.0),
                    (-0.31, 5.0), order=1, modes=["fwd", "rev"])
    g = jax.grad(_survival_of, argnums=(1, 2, 3))(1.5, -0.31, 5.0, INF, 0.0, 0.0)
    assert all(np.isfinite(float(x)) for x in g)
    assert float(g[2]) == 0.0  # the tail is absent whatever b is


def test_survival_continuous_in_m_max_soft_edge():
    # soft edge: S(M_lim | M_max) is smooth; across M_max = M_lim (the kink) and M_max = M_cap
    # (the clip) the change over ±ε must be O(ε): bound 10 ε with ε = 1e-7 (|dS/dM_max| < 1)
    eps = 1e-7
    for m_lim, m_max in ((2.0, 2.0), (5.0, 30.0), (0.9265, 0.9265)):
        s = [float(survival(m_lim, MassFunction(1.5, 0.31, m_max + d, 30.0, 0.8)))
             for d in (-eps, 0.0, eps)]
        assert abs(s[2] - s[0]) < 10 * eps
        assert abs(s[1] - s[0]) < 10 * eps
    # on a grid of M_max crossing M_lim = 2 and M_cap = 30, halving the spacing halves the
    # largest step (≤ 0.55×: a smooth function); a jump would keep it unchanged
    def max_step(n):
        grid = jnp.linspace(0.5, 40.0, n)
        s = survival(2.0, MassFunction(1.5, 0.31, grid, 30.0, 0.8))  # broadcasts over M_max
        return float(jnp.max(jnp.abs(jnp.diff(s))))

    assert max_step(4001) <= 0.55 * max_step(2001)


def test_density_continuous_at_m_max_soft_not_hard():
    m_max = 3.0
    soft = MassFunction(1.0, 0.31, m_max, 30.0, 2.0)
    lo, hi = m_max * (1 - 1e-9), m_max * (1 + 1e-9)
    assert float(log_pdf_lnm(lo, soft)) == pytest.approx(float(log_pdf_lnm(hi, soft)), abs=1e-7)
    hard = soft._replace(edge_slope=INF)
    assert np.isfinite(float(log_pdf_lnm(lo, hard)))
    assert np.isneginf(float(log_pdf_lnm(hi, hard)))


@pytest.mark.parametrize("name", ["fiducial", "turn-hard", "turn-soft", "turn-flat"])
def test_density_continuous_at_turnover(name):
    mf = PARAMS[name]
    lo, hi = mf.turn_mj * (1 - 1e-9), mf.turn_mj * (1 + 1e-9)
    assert float(log_pdf_lnm(lo, mf)) == pytest.approx(float(log_pdf_lnm(hi, mf)), abs=1e-7)


def test_turnover_outside_range_is_no_turnover():
    # M_turn ≤ M_min: the turnover slope is irrelevant
    base = MassFunction(-0.31, 0.31, 5.0, 30.0, 2.0)
    m = jnp.geomspace(0.31, 30.0, 50)
    for c in (0.0, 4.0, -3.0):
        np.testing.assert_allclose(np.asarray(survival(m, base._replace(turn_mj=0.2,
                                                                        turn_slope=c))),
                                   np.asarray(survival(m, base)), atol=1e-14)


def test_soft_edge_tends_to_hard_edge():
    # b → ∞ recovers the hard truncation (finite b leaves a tail ∝ 1/b)
    hard = MassFunction(-0.31, 0.31, 5.0, 30.0, INF)
    m = jnp.geomspace(0.35, 4.9, 20)
    for b, tol in ((1e3, 1e-3), (1e6, 1e-6)):
        soft = hard._replace(edge_slope=b)
        np.testing.assert_allclose(np.asarray(survival(m, soft)), np.asarray(survival(m, hard)),
                                   atol=tol)
