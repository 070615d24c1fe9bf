"""The synthetic binary population of gaiacbp.population.binaries (science.md §5).

Statistical checks are seeded (deterministic) and bounded at ~4σ of the estimator's sampling
spread, so a correct sampler passes with margin while a biased one (e.g. a wrong truncation or a
mixture weight off by a few percent) fails.
"""

import math

import jax
import numpy as np
import pytest
from jax.scipy.special import ndtr

from gaiacbp.population import binaries as population
from gaiacbp.population.binaries import BinaryPopulation, draw_distances, period_fraction

# jitted (the settings and sizes are static), as the forecast uses it; eager dispatch is slow
draw_binaries = jax.jit(population.draw_binaries, static_argnums=(1, 2),
                        static_argnames=("p_max_day",))
draw_primary_mass = jax.jit(population.draw_primary_mass, static_argnums=(1, 2))
draw_mass_ratio = jax.jit(population.draw_mass_ratio, static_argnums=(1, 2))

N = 100_000
POP = BinaryPopulation()
KS_BOUND = 1.95  # √n · D of the one-sample KS test at p ≈ 0.001


@pytest.fixture(scope="module")
def binaries():
    return {k: np.asarray(v) for k, v in draw_binaries(jax.random.key(7), POP, N).items()}


@pytest.fixture(scope="module")
def accessible():
    """Binaries with P < 304 d, as the forecast draws them (P_p = 6 P_bin ≤ 5 yr)."""
    bins = draw_binaries(jax.random.key(8), POP, N, p_max_day=5 * 365.25 / 6)
    return {k: np.asarray(v) for k, v in bins.items()}


def ks_statistic(x, model_cdf):
    x = np.sort(np.asarray(x))
    f = np.asarray(model_cdf(x))
    n = len(x)
    return max(np.max(np.arange(1, n + 1) / n - f), np.max(f - np.arange(n) / n))


def binomial_ok(k, n, p, n_sigma=4.0):
    return abs(k - n * p) <= n_sigma * math.sqrt(n * p * (1 - p))


# --- the period law ------------------------------------------------------------------------

def test_half_of_binaries_below_304_days():
    # science.md §5: "Half of those binaries have P < 304 d". 304 d is given to 3 figures, so
    # the fraction is 0.5 within the change over ±0.5 d (≈ 1.5e-4); ours is 0.49998.
    f = float(period_fraction(POP, 304.0))
    df = float(period_fraction(POP, 304.5) - period_fraction(POP, 303.5))
    assert abs(f - 0.5) <= df
    # and the accessible limit of the paper, T/k = 5 yr / 6 = 304.4 d
    assert float(period_fraction(POP, 5 * 365.25 / 6)) == pytest.approx(0.5, abs=1e-3)


def test_period_fraction_limits_and_monotone():
    assert float(period_fraction(POP, POP.p_min_day)) == 0.0
    assert float(period_fraction(POP, POP.p_max_day)) == pytest.approx(1.0, abs=1e-15)
    assert float(period_fraction(POP, 0.1)) == 0.0  # clipped
    assert float(period_fraction(POP, 1e5)) == pytest.approx(1.0, abs=1e-15)
    f = np.asarray(period_fraction(POP, np.geomspace(1.0, 3652.5, 200)))
    assert np.all(np.diff(f) > 0)


# --- reproducibility -----------------------------------------------------------------------

def test_draws_reproducible_with_key():
    a = draw_binaries(jax.random.key(3), POP, N)
    b = draw_binaries(jax.random.key(3), POP, N)
    c = draw_binaries(jax.random.key(4), POP, N)
    for k in a:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]))
        assert not np.allclose(np.asarray(a[k]), np.asarray(c[k])), k


# --- masses ---------------------------------------------------------------------------------

def test_primary_mass_range(binaries):
    m1 = binaries["m1"]
    assert m1.min() >= POP.m1_min and m1.max() <= POP.m1_max
    assert m1.min() < POP.m1_min + 0.01 and m1.max() > POP.m1_max - 0.01  # the range is filled


@pytest.mark.parametrize("gamma", [0.0, -2.35, 1.5])
def test_primary_mass_distribution(gamma):
    # dN/dM ∝ M^γ on [m1_min, m1_max]; γ = 0 is the uniform default of the model file
    pop = POP._replace(m1_slope=gamma)
    m1 = np.asarray(draw_primary_mass(jax.random.key(11), pop, N))
    lo, hi, g1 = pop.m1_min, pop.m1_max, gamma + 1.0

    def model_cdf(m):
        return (m**g1 - lo**g1) / (hi**g1 - lo**g1)

    assert math.sqrt(N) * ks_statistic(m1, model_cdf) < KS_BOUND


def test_mass_ratio_range(binaries):
    q = binaries["m2"] / binaries["m1"]
    assert q.min() >= POP.q_min - 1e-12 and q.max() <= 1.0 + 1e-12


def test_twin_fraction_isolated():
    # with a narrow broad component (q ≈ 0.45 ± 0.01) only twins lie above q_twin_min, so the
    # fraction above 0.8 is the twin_fraction setting: binomial 4σ bound
    pop = POP._replace(q_sigma=0.01, twin_fraction=0.3)
    q = np.asarray(draw_mass_ratio(jax.random.key(5), pop, N))
    twins = q > pop.q_twin_min
    assert binomial_ok(int(twins.sum()), N, 0.3)
    # twins are uniform on [q_twin_min, 1]: mean 0.9 within 4σ (σ = 0.2/√12/√n_twin)
    assert abs(q[twins].mean() - 0.9) < 4 * 0.2 / math.sqrt(12 * twins.sum())


def test_twin_fraction_default_mixture(binaries):
    # default: fraction above 0.8 = f_twin + (1 − f_twin) P(broad > 0.8), the broad component a
    # normal (0.45, 0.20) truncated to [0.05, 1]
    q = binaries["m2"] / binaries["m1"]

    def z(x):
        return float(ndtr((x - POP.q_mean) / POP.q_sigma))

    p_broad = (z(1.0) - z(POP.q_twin_min)) / (z(1.0) - z(POP.q_min))
    p = POP.twin_fraction + (1 - POP.twin_fraction) * p_broad
    assert binomial_ok(int((q > POP.q_twin_min).sum()), N, p)


# --- periods --------------------------------------------------------------------------------

def _truncnorm_cdf(lo, hi):
    def cdf(x):
        def phi(v):
            return np.asarray(ndtr((v - POP.logp_mean) / POP.logp_sigma))

        return (phi(x) - phi(lo)) / (phi(hi) - phi(lo))

    return cdf


def test_periods_within_truncation_and_lognormal(binaries):
    p = binaries["p_bin"]
    assert p.min() >= POP.p_min_day * (1 - 1e-12) and p.max() <= POP.p_max_day * (1 + 1e-12)
    logp = np.log10(p)
    cdf = _truncnorm_cdf(0.0, math.log10(POP.p_max_day))
    assert math.sqrt(N) * ks_statistic(logp, cdf) < KS_BOUND


def test_accessible_periods_truncated(accessible):
    p_max = 5 * 365.25 / 6
    p = accessible["p_bin"]
    assert p.min() >= 1.0 * (1 - 1e-12) and p.max() <= p_max * (1 + 1e-12)
    assert p.max() > 0.99 * p_max
    cdf = _truncnorm_cdf(0.0, math.log10(p_max))
    assert math.sqrt(N) * ks_statistic(np.log10(p), cdf) < KS_BOUND


# --- orientation and photometry --------------------------------------------------------------

def test_orientation_uniform(binaries):
    cos_i, phase = binaries["cos_i"], binaries["phase"]
    assert cos_i.min() >= -1 and cos_i.max() <= 1
    assert phase.min() >= 0 and phase.max() <= 2 * math.pi
    assert math.sqrt(N) * ks_statistic(cos_i, lambda x: (x + 1) / 2) < KS_BOUND
    assert math.sqrt(N) * ks_statistic(phase, lambda x: x / (2 * math.pi)) < KS_BOUND


def test_photometry_consistent(binaries):
    # the secondary is never brighter: ΔG ≥ 0 and β = L2/(L1+L2) ≤ 1/2
    assert np.all(binaries["delta_g"] >= -1e-9)
    assert np.all((binaries["beta"] >= 0) & (binaries["beta"] <= 0.5 + 1e-9))
    assert np.all(np.isfinite(binaries["abs_g"]))


# --- distances ------------------------------------------------------------------------------

def test_distances_uniform_in_volume():
    r_max = 200.0
    d = np.asarray(draw_distances(jax.random.key(2), r_max, N))
    assert d.min() >= 0 and d.max() <= r_max
    assert binomial_ok(int((d < r_max / 2).sum()), N, 1 / 8)
    assert math.sqrt(N) * ks_statistic(d, lambda r: (r / r_max) ** 3) < KS_BOUND


def test_distances_in_shell():
    lo, hi = 100.0, 105.0
    d = np.asarray(draw_distances(jax.random.key(3), hi, N, r_min_pc=lo))
    assert d.min() >= lo and d.max() <= hi

    def cdf(r):
        return (r**3 - lo**3) / (hi**3 - lo**3)

    assert math.sqrt(N) * ks_statistic(d, cdf) < KS_BOUND
