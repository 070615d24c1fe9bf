"""Each source's own selection: the non-centrality of a planet in its epochs, the P_det curve
and its levels, and the levels as the likelihood reads them."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from gaiacbp.astrometry.epochs import EpochBatch
from gaiacbp.survey.selection import (
    N_LEVELS,
    alpha_limits,
    detection_curve,
    period_nodes,
    unit_noncentralities,
)
from gaiacbp.yields.selection import (
    Survey,
    detection_probability,
    step_detection,
    survey_levels_padded,
)
from gaiacbp.yields.source_selection import SourceSelection, source_levels


def _uniform_epochs(n=240, span=1800.0, sigma=0.1, seed=1):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(-span / 2, span / 2, n))
    psi = rng.uniform(0, 2 * math.pi, n)
    f = rng.uniform(-1, 1, n)
    return EpochBatch(t[None], psi[None], f[None], np.zeros((1, n)), np.full((1, n), sigma),
                      np.ones((1, n), bool))


def test_unit_noncentrality_is_a_third_of_n_over_sigma2_for_short_periods():
    # a circular orbit of unit radius, isotropic normal, uniform phase and scan angle: the
    # along-scan signal's mean square is (1 + <cos² i>)/2 × 1/2 = 1/3; the five astrometric
    # parameters absorb almost nothing of a 50-d orbit seen over 1800 d
    rows = _uniform_epochs()
    lam = unit_noncentralities(rows, np.array([[1.0, 0.0, 0.0]]), np.array([False]), 2010.0)
    c = np.searchsorted(period_nodes(2010.0), 50.0)
    expect = 240 / 3 / 0.1**2
    assert np.mean(lam[0, c]) == pytest.approx(expect, rel=0.08)
    # orbits much longer than the span are mostly absorbed by position and proper motion
    assert np.mean(lam[0, -1]) < 0.3 * expect


def test_binary_orbit_absorbs_a_planet_at_its_own_period():
    rows = _uniform_epochs()
    nodes = period_nodes(2010.0)
    p = nodes[6]
    lam_b = unit_noncentralities(rows, np.array([[p, 0.0, 0.0]]), np.array([True]), 2010.0)
    lam_s = unit_noncentralities(rows, np.array([[p, 0.0, 0.0]]), np.array([False]), 2010.0)
    assert np.max(lam_b[0, 6]) < 1e-6 * np.mean(lam_s[0, 6])  # circular planet in its span
    assert np.mean(lam_b[0, 3]) == pytest.approx(np.mean(lam_s[0, 3]), rel=0.1)


def test_alpha_limits_are_where_the_curve_reaches_its_levels():
    rng = np.random.default_rng(3)
    lam1 = rng.lognormal(np.log(2e3), 0.6, size=64)
    thr = 60.0
    a = alpha_limits(lam1[None], thr)[0]
    assert np.all(np.diff(a) > 0)
    p = detection_curve(lam1, thr, np.log(a))
    np.testing.assert_allclose(p, (np.arange(N_LEVELS) + 0.5) / N_LEVELS, atol=2e-3)


def test_unreachable_levels_are_infinite():
    lam1 = np.concatenate([np.full(32, 1e3), np.zeros(32)])  # half the orientations unseen
    a = alpha_limits(lam1[None], 60.0)[0]
    assert np.all(np.isfinite(a[: N_LEVELS // 2])) and np.all(np.isinf(a[N_LEVELS // 2:]))


def test_levels_of_a_step_selection_are_the_step_criterion():
    # every level at the step criterion's signature thr σ/√N up to P = T: the source's own
    # selection then is the paper's step criterion, mass limit for mass limit
    m_bin, p_bin, d = np.array([1.2, 0.9]), np.array([30.0, 200.0]), np.array([50.0, 120.0])
    sigma, n_meas, thr, k, T = np.array([40.0, 90.0]), np.array([70.0, 85.0]), 20.0, 4.5, 1826.0
    alpha = thr * sigma / np.sqrt(n_meas) / 1e3  # [mas]
    log_x = np.log(np.array([0.001, 0.1, 1.0]))
    sel = SourceSelection(log_x, np.broadcast_to(alpha[:, None, None], (2, 3, N_LEVELS)), T)
    lv = source_levels(m_bin, k * p_bin, d, sel)
    survey = Survey(jnp.asarray(m_bin), jnp.asarray(p_bin), jnp.asarray(d), jnp.asarray(sigma),
                    jnp.asarray(n_meas))
    step = survey_levels_padded(survey, period_ratio=k, detection=step_detection(thr, T))
    np.testing.assert_allclose(lv.m_lim, np.broadcast_to(step.m_lim[0], lv.m_lim.shape),
                               rtol=1e-12)
    for m in (0.3, 1.0, 3.0, 10.0):
        np.testing.assert_allclose(detection_probability(m, lv), detection_probability(m, step))
    # beyond the last node (P_p > 1 T here) nothing is detected
    far = source_levels(m_bin, np.array([2000.0, 3000.0]), d, sel)
    assert np.all(far.weight == 0)


def test_period_model_levels_of_a_step_selection_are_the_step_criterion():
    # the period-ratio population reads each source's levels as weighted pseudo-binaries: a
    # selection flat in period at the step criterion's signature compresses to the step's
    from gaiacbp.config import load_model, models_dir
    from gaiacbp.inference.data import _own_selection_periods
    from gaiacbp.yields.periods import compress_period_survey, period_geometry_padded

    model = load_model(models_dir() / "inference" / "periods.toml")
    n = 5
    rng = np.random.default_rng(2)
    m1, m2 = rng.uniform(0.6, 1.2, n), rng.uniform(0.2, 0.6, n)
    sigma, n_meas = rng.uniform(40, 120, n), rng.uniform(60, 90, n)
    survey = Survey(jnp.asarray(m1 + m2), jnp.asarray(rng.uniform(5, 60, n)),
                    jnp.asarray(rng.uniform(30, 150, n)), jnp.asarray(sigma),
                    jnp.asarray(n_meas), jnp.asarray(m2 / (m1 + m2)),
                    jnp.asarray(rng.uniform(0, 0.5, n)))
    alpha = model.gaia.snr_threshold * sigma / np.sqrt(n_meas) / 1e3
    sel = SourceSelection(np.log(np.array([1e-3, 0.5, 3.0])),
                          np.broadcast_to(alpha[:, None, None], (n, 3, N_LEVELS)),
                          model.gaia.duration_day)
    geom = period_geometry_padded(survey, model)
    step = compress_period_survey(geom, model)
    mid, own = _own_selection_periods(survey._replace(selection=sel), geom, model)
    np.testing.assert_allclose(mid.w, geom.w, rtol=1e-12)
    for a, b in zip(own, step, strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-9, atol=1e-12)
