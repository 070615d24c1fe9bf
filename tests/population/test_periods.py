"""The period-ratio population (gaiacbp.population.periods): its density above the stability
limit, the critical-ratio rules and the binaries' eccentricities, against plain references."""

import math

import jax
import numpy as np
import pytest
from periods_reference import L
from scipy import integrate

from gaiacbp.config import models_dir
from gaiacbp.population import binaries as bpop
from gaiacbp.population import periods as ppop

MODEL_PATH = models_dir() / "inference" / "periods.toml"


# --- the population -----------------------------------------------------------------------

@pytest.mark.parametrize("gamma", [-3.0, -1.0, 0.0, 1e-10, 2.5])
def test_period_density_normalised_and_inverted(gamma):
    law = ppop.PeriodRatioLaw(gamma, 10.0)
    out = np.array([-0.5, -1e-9, L + 1e-9, L + 0.5])
    assert np.all(np.exp(np.asarray(ppop.log_pdf_t(out, law))) == 0.0)
    t = np.linspace(0.0, L, 20001)
    dens = np.exp(np.asarray(ppop.log_pdf_t(t, law)))
    assert integrate.simpson(dens, x=t) == pytest.approx(1.0, abs=1e-10)
    u = np.linspace(0.0, 1.0, 101)
    tq = np.asarray(ppop.quantile_t(u, law))
    np.testing.assert_allclose(np.asarray(ppop.cdf_t(tq, law)), u, atol=1e-12)
    # the cdf is the integral of the density (plain formula)
    z = L if abs(gamma) < 1e-12 else math.expm1(gamma * L) / gamma
    tt = np.array([0.3, 1.0, 2.0])
    plain = tt / z if abs(gamma) < 1e-12 else np.expm1(gamma * tt) / gamma / z
    np.testing.assert_allclose(np.asarray(ppop.cdf_t(tt, law)), plain, rtol=1e-12)


def test_critical_ratio_rules():
    assert float(ppop.critical_period_ratio(0.3, 0.2, "paper")) == 4.5
    # Holman & Wiegert (1999) eq. 3 by hand, e = 0.3, μ = 0.2
    e, mu = 0.3, 0.2
    ac = (1.60 + 5.10 * e - 2.22 * e**2 + 4.12 * mu - 4.27 * e * mu - 5.09 * mu**2
          + 4.61 * e**2 * mu**2)
    assert float(ppop.critical_period_ratio(e, mu)) == pytest.approx(ac**1.5, rel=1e-14)
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 0.5, 41)), -1)
    k = np.asarray(ppop.critical_period_ratio(grid[..., 0], grid[..., 1]))
    assert k.min() == pytest.approx(ppop.min_critical_ratio(), rel=1e-12)


def test_eccentricities_and_unchanged_columns():
    """e_bin: 0 below 12 d, U(0, 0.6) above (Raghavan et al. 2010); drawn from a key of its own,
    so the other columns come from the same five keys as without it (equal up to the last bit
    of a differently compiled expression; another key would change every value)."""
    pop = bpop.BinaryPopulation()
    key = jax.random.key(3)
    n = 50_000
    b = {k: np.asarray(v) for k, v in jax.jit(bpop.draw_binaries, static_argnums=(1, 2))(
        key, pop, n).items()}
    short = b["p_bin"] < pop.e_circ_period_day
    assert short.sum() > 1000 and (~short).sum() > 1000
    assert np.all(b["e_bin"][short] == 0.0)
    e = b["e_bin"][~short]
    assert e.min() >= 0.0 and e.max() <= pop.e_max
    # uniform: KS distance within ~4σ (√n D < 1.95 at p ≈ 0.001)
    x = np.sort(e / pop.e_max)
    d = max(np.max(np.arange(1, len(x) + 1) / len(x) - x), np.max(x - np.arange(len(x)) / len(x)))
    assert math.sqrt(len(x)) * d < 1.95
    k_m1, k_q, _, _, _ = jax.random.split(key, 5)
    np.testing.assert_allclose(b["m1"], np.asarray(bpop.draw_primary_mass(k_m1, pop, n)),
                               rtol=1e-15, atol=0)
    np.testing.assert_allclose(b["m2"] / b["m1"], np.asarray(bpop.draw_mass_ratio(k_q, pop, n)),
                               rtol=1e-13, atol=0)  # the ratio of two rounded numbers
