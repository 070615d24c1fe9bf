"""The paper's yield forecast (gaiacbp.yields.forecast) against Sahlmann et al. (2015), Table 1.

The fiducial model is calibrated (science.md §6) to Table 1's r̄_det column only: r̄_det is
checked to 0.03 absolute per shell (the calibration's largest residual was 0.013 with 200 000
binaries; our 40 000-binary run adds MC noise of ≈ 0.01 in the outer shells). The other
columns follow from the recipe: N★ and N_bin,acc are deterministic (2%: the paper's own
N_bin,acc scatters by ~√N about N★·13.5%·F_P), the total of detections within 5% of 516 and
the cumulative counts within 10% (the inner shells hold few detections, so they carry the MC
and calibration noise). Each compilation costs ~3 s, so results are module-scoped.
"""

import math

import numpy as np
import pytest

from gaiacbp.config import load_model, models_dir
from gaiacbp.io import read_reference_table
from gaiacbp.population.binaries import period_fraction
from gaiacbp.yields.forecast import plan_shells, run_forecast

VARIANTS = sorted((models_dir() / "variants").glob("*.toml"))

# the paper's totals (science.md §8)
PAPER_TOTAL = 516.0
PAPER_N_BIN_ACC = 37_691.0
PAPER_CUMULATIVE = {"50": 25.0, "100": 124.0, "150": 297.0}


@pytest.fixture(scope="module")
def ref():
    return read_reference_table()  # the copy in gaiacbp/data (package data)


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def fid(model):
    return run_forecast(model)


@pytest.fixture(scope="module")
def variants():
    return {p.stem: run_forecast(load_model(p)) for p in VARIANTS}


def test_reference_table_is_the_papers(ref):
    # the packaged copy of Table 1 adds up to the totals the paper quotes (its rows are rounded:
    # n_detected to 0.1, n_planet to 0.1, n_bin_acc to integers)
    assert ref.colnames == ["shell_in_pc", "shell_out_pc", "n_star", "n_bin_acc", "n_planet",
                            "r_det_mean", "n_detected"]
    assert len(ref) == 40
    assert float(np.sum(ref["n_detected"])) == pytest.approx(PAPER_TOTAL, abs=2.0)
    assert float(np.sum(ref["n_bin_acc"])) == pytest.approx(PAPER_N_BIN_ACC, abs=2.0)
    assert float(np.sum(ref["n_planet"])) == pytest.approx(3769.0, abs=1.0)
    assert float(np.sum(ref["n_star"])) == pytest.approx(5.6e5, rel=0.01)


# --- against Table 1 -------------------------------------------------------------------------

def test_shells(fid, ref):
    assert len(fid.shell_in_pc) == 40 == len(ref)
    np.testing.assert_array_equal(fid.shell_in_pc, np.asarray(ref["shell_in_pc"], float))
    np.testing.assert_array_equal(fid.shell_out_pc, np.asarray(ref["shell_out_pc"], float))


def test_r_det_mean_per_shell(fid, ref):
    diff = np.abs(fid.r_det_mean - np.asarray(ref["r_det_mean"]))
    assert diff.max() < 0.03, (diff.argmax(), diff.max())
    # and it falls with distance as the paper's does (0.86 → 0.08)
    assert fid.r_det_mean[0] > 0.8 and fid.r_det_mean[-1] < 0.1


def test_n_bin_acc_total(fid):
    assert fid.n_bin_acc_total == pytest.approx(PAPER_N_BIN_ACC, rel=0.02)


def test_n_bin_acc_per_shell(fid, ref):
    # the paper's per-shell counts scatter about N★·13.5%·F_P like Poisson counts: 3√N (+0.5
    # for the rounding of the inner shells, 1 printed for our 0.59)
    want = np.asarray(ref["n_bin_acc"], float)
    assert np.all(np.abs(fid.n_bin_acc - want) <= 3 * np.sqrt(want) + 0.5)


def test_total_detected(fid):
    assert fid.total_detected == pytest.approx(PAPER_TOTAL, rel=0.05)
    assert fid.total_detected == pytest.approx(float(fid.n_detected.sum()), rel=1e-12)


@pytest.mark.parametrize("radius", list(PAPER_CUMULATIVE))
def test_cumulative_detected(fid, radius):
    assert fid.cumulative_detected[radius] == pytest.approx(PAPER_CUMULATIVE[radius], rel=0.10)


def test_cumulative_consistent(fid):
    c = fid.cumulative_detected
    assert list(c) == ["50", "100", "150", "200"]
    assert c["200"] == pytest.approx(fid.total_detected, rel=1e-12)
    assert c["50"] == pytest.approx(float(fid.n_detected[fid.shell_out_pc <= 50].sum()),
                                    rel=1e-12)
    assert c["50"] < c["100"] < c["150"] < c["200"]


def test_mc_error(fid):
    # 40 000 binaries in 20 batches: the MC standard error is below 1% of the total
    assert 0 < fid.total_detected_mc_err < 0.01 * fid.total_detected


def test_n_star_is_density_times_volume(fid, model, ref):
    r_in, r_out = fid.shell_in_pc, fid.shell_out_pc
    want = model.binaries.density_pc3 * 4 / 3 * math.pi * (r_out**3 - r_in**3)
    np.testing.assert_allclose(fid.n_star, want, rtol=1e-12)
    # the paper's total 5.6e5 (2 figures) and its per-shell column (integers; its density is
    # 70 stars in 10 pc, ours 0.016711 pc⁻³ printed to 5 figures: ≤ 1 star per shell)
    assert fid.n_star_total == pytest.approx(5.6e5, abs=0.05e5)
    assert np.max(np.abs(fid.n_star - np.asarray(ref["n_star"], float))) < 1.0


def test_recipe_columns(fid, model):
    # N_bin = N★ f_bin F_P(T/k), N_p = η N_bin, N_CBP = N_p r̄_det (science.md §7)
    f_p = float(period_fraction(model.binaries, model.gaia.duration_day / 6.0))
    np.testing.assert_allclose(fid.n_bin_acc, fid.n_star * 0.135 * f_p, rtol=1e-12)
    np.testing.assert_allclose(fid.n_planet, 0.10 * fid.n_bin_acc, rtol=1e-12)
    np.testing.assert_allclose(fid.n_detected, fid.n_planet * fid.r_det_mean, rtol=1e-12)
    assert fid.n_planet_total == pytest.approx(3769, rel=0.02)  # the paper's 3 769 planets


def test_sample_plan(fid, model):
    plan = plan_shells(model)
    assert np.all(fid.n_sample >= model.forecast.min_per_shell)
    assert fid.n_sample.sum() >= model.forecast.n_binaries
    np.testing.assert_array_equal(plan.n_sample, fid.n_sample)
    # batches are interleaved: each shell's binaries spread evenly over the batches
    counts = np.bincount(plan.batch_of, minlength=model.forecast.n_batches)
    assert counts.max() - counts.min() <= len(fid.n_sample)


# --- reproducibility --------------------------------------------------------------------------

def test_same_seed_identical(fid, model):
    again = run_forecast(model)
    np.testing.assert_array_equal(again.r_det_mean, fid.r_det_mean)
    np.testing.assert_array_equal(again.r_resolved, fid.r_resolved)
    assert again.total_detected == fid.total_detected
    assert again.total_detected_mc_err == fid.total_detected_mc_err
    explicit = run_forecast(model, seed=model.forecast.seed)
    assert explicit.total_detected == fid.total_detected


def test_other_seed_differs_within_mc_error(fid, model):
    other = run_forecast(model, seed=1)
    assert other.total_detected != fid.total_detected
    assert not np.array_equal(other.r_det_mean, fid.r_det_mean)
    sigma = math.hypot(fid.total_detected_mc_err, other.total_detected_mc_err)
    assert abs(other.total_detected - fid.total_detected) < 3 * sigma
    # the deterministic columns do not depend on the seed
    np.testing.assert_array_equal(other.n_bin_acc, fid.n_bin_acc)


# --- binaries' own signals ----------------------------------------------------------------------

def _block_means(x, width=5):
    return np.asarray(x).reshape(-1, width).mean(axis=1)


def test_rates_are_fractions(fid):
    for x in (fid.r_resolved, fid.r_snr100, fid.r_det_mean):
        assert np.all((x >= 0) & (x <= 1))


def test_r_snr100_decreases_with_distance(fid):
    # the photocentre S/N ∝ α/σ_m falls with distance (α ∝ 1/d, σ_m grows with G); MC noise
    # (±0.015 per shell) allows local wiggles, so 5-shell means must decrease strictly
    assert fid.r_snr100[0] > 0.9 and fid.r_snr100[-1] < 0.5
    assert np.all(np.diff(_block_means(fid.r_snr100)) < 0)


def test_r_resolved_decreases_with_distance(fid):
    # separation > 30 mas needs a_rel ∝ 1/d: only the nearest shells have resolvable binaries
    assert fid.r_resolved[0] > 0.05
    assert np.all(np.diff(_block_means(fid.r_resolved)) <= 0)
    assert fid.r_resolved[-1] == 0.0


# --- sensitivity variants ---------------------------------------------------------------

def test_every_variant_runs(variants):
    assert set(variants) == {p.stem for p in VARIANTS}
    for name, fc in variants.items():
        assert np.isfinite(fc.total_detected) and fc.total_detected > 0, name
        assert 0 < fc.total_detected_mc_err < 0.05 * fc.total_detected, name


def test_rate_5pct_halves(fid, variants):
    fc = variants["rate-5pct"]
    # the occurrence rate multiplies N_p only; same seed, same binaries: exactly half
    assert fc.total_detected == pytest.approx(0.5 * fid.total_detected, rel=1e-12)
    assert fc.total_detected_mc_err == pytest.approx(0.5 * fid.total_detected_mc_err, rel=1e-12)
    np.testing.assert_array_equal(fc.r_det_mean, fid.r_det_mean)


def test_snr_threshold_order(fid, variants):
    assert variants["snr15"].total_detected > fid.total_detected > variants["snr30"].total_detected


def test_precision_and_measurements(fid, variants):
    # M_lim ∝ thr σ_m / √N_m: σ_m × 1.2 is a larger loss than N_m 70 → 60 (√(70/60) = 1.08), and
    # a smaller one than S/N > 30 (× 1.5)
    s20, n60 = variants["sigma-plus20"].total_detected, variants["n60"].total_detected
    assert variants["snr30"].total_detected < s20 < n60 < fid.total_detected
    np.testing.assert_array_equal(variants["n60"].n_bin_acc, fid.n_bin_acc)


def test_mass_below_2mj_far_below(fid, variants):
    # the paper: "only a handful" of detections if all planets are below 2 M_J
    fc = variants["mass-below-2mj"]
    assert fc.total_detected < 10 and fc.total_detected < 0.02 * fid.total_detected


def test_mission_10yr_above(fid, variants, model):
    fc = variants["mission-10yr"]
    assert fc.total_detected > 1.5 * fid.total_detected
    # more binaries are accessible: P_bin < 10 yr / 6 = 609 d
    f10 = float(period_fraction(model.binaries, 3652.5 / 6))
    f5 = float(period_fraction(model.binaries, 1826.25 / 6))
    assert fc.n_bin_acc_total == pytest.approx(fid.n_bin_acc_total * f10 / f5, rel=1e-12)


@pytest.mark.parametrize("name, k", [("period-8x", 8.0), ("period-10x", 10.0)])
def test_period_ratio_variants(fid, variants, model, name, k):
    # a larger k admits fewer binaries (P_bin < T/k) but puts planets at longer periods with
    # larger signals: fewer accessible binaries, a higher detection rate per planet
    fc = variants[name]
    f_k = float(period_fraction(model.binaries, 1826.25 / k))
    f_6 = float(period_fraction(model.binaries, 1826.25 / 6))
    assert fc.n_bin_acc_total == pytest.approx(fid.n_bin_acc_total * f_k / f_6, rel=1e-12)
    per_planet = fc.total_detected / fc.n_planet_total
    assert per_planet > fid.total_detected / fid.n_planet_total


def test_period_ratio_order(variants):
    per_planet = {n: variants[n].total_detected / variants[n].n_planet_total
                  for n in ("period-8x", "period-10x")}
    assert per_planet["period-10x"] > per_planet["period-8x"]
    assert variants["period-10x"].n_bin_acc_total < variants["period-8x"].n_bin_acc_total
