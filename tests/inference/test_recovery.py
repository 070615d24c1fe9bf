"""Recovery (inference.md §5): fitting a mock drawn at the paper's fiducial Λ recovers it.

* The quick test: a 100-pc mock (~100 detections), 2 chains × 300/300. The truth must lie in
  the central 99% interval of every hyperparameter. Why 99% and not 90%: with four
  hyperparameters a 90% check fails by chance for ~1 − 0.9⁴ ≈ 34% of seeds, a 99% check for
  ~4%; a quick test on a fixed seed should not sit on a coin flip, and a real bias (a wrong
  selection term, a mis-normalised density) moves the posterior by several σ and still fails.
  R-hat < 1.05 (2 short chains cannot resolve 1.01) and no divergences.
* The full test (``pytest -m slow``): a 200-pc mock (~500 detections), 4 chains × 1000/1000,
  the truth in the central 90% interval, R-hat < 1.01, bulk ESS ≥ 400, no divergences and at
  most 31 leapfrog steps per iteration on average (tree depth ≤ 5: the soft mass edge keeps
  the geometry simple; a hard edge would hit the 1023-step ceiling).
"""

import json

import jax
import numpy as np
import pytest

from gaiacbp.config import load_model, models_dir
from gaiacbp.inference.catalogue import write_mock
from gaiacbp.inference.fit import fit_catalogue, summarize
from gaiacbp.inference.mock import draw_mock

MODEL_PATH = models_dir() / "inference" / "default.toml"


def _fit_mock(tmp_path, r_max, seed, **kw):
    model = load_model(MODEL_PATH, [f"mock.r_max_pc={r_max:g}"])
    mock = draw_mock(model, jax.random.key(seed))
    write_mock(mock, tmp_path)
    res = fit_catalogue(tmp_path / "detections.ecsv", tmp_path / "survey.ecsv", model,
                        progress_bar=False, seed=seed, **kw)
    truth = json.loads((tmp_path / "truth.json").read_text())
    return res, truth


def _interval_report(res, truth, level):
    lo_q, hi_q = 0.5 - level / 2, 0.5 + level / 2
    rows = {}
    for name in res.names:
        x = np.asarray(res.idata.posterior[name]).reshape(-1)
        lo, hi = np.quantile(x, [lo_q, hi_q])
        rows[name] = (truth["hyperparameters"][name], float(lo), float(hi))
    return rows


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    return _fit_mock(tmp_path_factory.mktemp("recovery"), 100.0, 0, chains=2, warmup=300,
                     samples=300, predictive_draws=20)


def test_quick_recovery_truth_inside_99(quick):
    res, truth = quick
    assert truth["n_detected"] >= 30
    assert set(res.names) == {"eta", "mass_slope", "mass_max_mj", "sigma_phi_deg"}
    for name, (t, lo, hi) in _interval_report(res, truth, 0.99).items():
        print(f"\n{name}: truth {t:.4g}, 99% interval [{lo:.4g}, {hi:.4g}]", end="")
        assert lo <= t <= hi, (name, t, lo, hi)


def test_quick_recovery_converged(quick):
    res, _ = quick
    summary = summarize(res.idata, res.names)
    for name, s in summary.items():
        assert s["r_hat"] < 1.05, (name, s)
    assert res.divergences == 0
    assert np.isfinite(res.num_steps_mean) and res.num_steps_mean >= 1


@pytest.mark.slow
def test_full_recovery(tmp_path):
    """Deselected by default (pyproject: -m "not slow"); tens of minutes on two cores."""
    res, truth = _fit_mock(tmp_path, 200.0, 0, chains=4, warmup=1000, samples=1000)
    assert truth["n_detected"] >= 300
    summary = summarize(res.idata, res.names)
    print(f"\n{truth['n_detected']} detections, {res.num_steps_mean:.1f} steps/iteration, "
          f"{res.divergences} divergences: {summary}")
    for name, (t, lo, hi) in _interval_report(res, truth, 0.90).items():
        assert lo <= t <= hi, (name, t, lo, hi)
        assert summary[name]["r_hat"] < 1.01, (name, summary[name])
        assert summary[name]["ess_bulk"] >= 400, (name, summary[name])
    assert res.divergences == 0
    assert res.num_steps_mean <= 31, res.num_steps_mean


PERIODS_PATH = models_dir() / "inference" / "periods.toml"


@pytest.mark.slow
def test_full_recovery_periods(tmp_path):
    """The period-ratio population (models/inference/periods.toml): a 200-pc mock at the
    fiducial point, 4 chains × 1000/1000 — all five hyperparameters (γ = period_ratio_slope
    included) inside their central 90% intervals, R-hat < 1.01, bulk ESS ≥ 400, no divergences."""
    model = load_model(PERIODS_PATH, ["mock.r_max_pc=200"])
    mock = draw_mock(model, jax.random.key(0))
    write_mock(mock, tmp_path)
    res = fit_catalogue(tmp_path / "detections.ecsv", tmp_path / "survey.ecsv", model,
                        progress_bar=False, seed=0, chains=4, warmup=1000, samples=1000)
    truth = json.loads((tmp_path / "truth.json").read_text())
    assert set(res.names) == {"eta", "mass_slope", "mass_max_mj", "sigma_phi_deg",
                              "period_ratio_slope"}
    summary = summarize(res.idata, res.names)
    print(f"\n{truth['n_detected']} detections, {res.num_steps_mean:.1f} steps/iteration, "
          f"{res.divergences} divergences: {summary}")
    for name, (t, lo, hi) in _interval_report(res, truth, 0.90).items():
        assert lo <= t <= hi, (name, t, lo, hi)
        assert summary[name]["r_hat"] < 1.01, (name, summary[name])
        assert summary[name]["ess_bulk"] >= 400, (name, summary[name])
    assert res.divergences == 0
