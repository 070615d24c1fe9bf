"""Mock catalogues (gaiacbp.inference.mock, inference.md §5): reproducibility, distances uniform in
volume, Poisson counts, the detection criterion, the measurement model, and the written files.

All mocks use the inference model with ``mock.r_max_pc=60`` (~2 000 binaries, ~40 detections);
the compiled stages are shared between seeds (padded shapes).
"""

import dataclasses
import json
import math

import jax
import numpy as np
import pytest
from scipy import stats

from gaiacbp.config import load_model, models_dir
from gaiacbp.inference.catalogue import read_detections, read_survey, read_truth, write_mock
from gaiacbp.inference.mock import draw_mock
from gaiacbp.inference.truth import mismatch_warning, model_mismatches
from gaiacbp.population.inclination import mutual_inclination_candidates
from gaiacbp.yields.selection import mass_limits

MODEL_PATH = models_dir() / "inference" / "default.toml"
R_MAX = 60.0
SEEDS = (1, 2, 3, 4, 5)


@pytest.fixture(scope="module")
def model():
    # the same settings as test_likelihood and test_cli_inference: compiled stages are shared
    return load_model(MODEL_PATH, [f"mock.r_max_pc={R_MAX:g}", "sampler.predictive_draws=20"])


@pytest.fixture(scope="module")
def mocks(model):
    return {s: draw_mock(model, jax.random.key(s)) for s in SEEDS}


def _equal_tables(a, b):
    assert a.colnames == b.colnames
    for k in a.colnames:
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_same_seed_same_tables(model, mocks):
    again = draw_mock(model, jax.random.key(SEEDS[0]))
    _equal_tables(again["survey"], mocks[SEEDS[0]]["survey"])
    _equal_tables(again["detections"], mocks[SEEDS[0]]["detections"])
    assert again["truth"] == mocks[SEEDS[0]]["truth"]
    # and another seed gives another catalogue
    a, b = mocks[SEEDS[0]]["survey"], mocks[SEEDS[1]]["survey"]
    assert len(a) != len(b) or not np.array_equal(a["distance"], b["distance"])


def test_distances_uniform_in_volume(mocks):
    """(d / r_max)³ ~ U(0, 1) (KS, p > 1e-3 for each seed) and no binary at a shell edge (a
    multiple of 5 pc, which the forecast's 'outer' placement would give: expected number of
    chance hits within 1e-6 pc, ~2000 × 4e-7 ≈ 1e-3)."""
    for s, m in mocks.items():
        d = np.asarray(m["survey"]["distance"].value)
        assert np.all((d > 0) & (d <= R_MAX))
        assert stats.kstest((d / R_MAX) ** 3, "uniform").pvalue > 1e-3, s
        assert np.sum(np.abs(d - 5.0 * np.round(d / 5.0)) < 1e-6) == 0, s


def test_number_of_binaries(model, mocks):
    """N_bin ~ Poisson(ρ 4π/3 r³ f_bin): the total over the seeds within 4σ."""
    b = model.binaries
    mean = b.density_pc3 * 4 / 3 * math.pi * R_MAX**3 * b.binary_fraction
    total = sum(m["truth"]["n_binaries"] for m in mocks.values())
    assert total == sum(len(m["survey"]) for m in mocks.values())
    assert abs(total - len(SEEDS) * mean) < 4 * math.sqrt(len(SEEDS) * mean)


def test_detected_count_is_poisson_in_n_expected(mocks):
    """Given the survey, n_detected ~ Poisson(n_expected): over the seeds, the total is within
    4σ of the summed expectation (σ ≈ 14 for ~200 expected, so a 30% bias would fail)."""
    n_det = sum(m["truth"]["n_detected"] for m in mocks.values())
    n_exp = sum(m["truth"]["n_expected"] for m in mocks.values())
    assert n_exp > 50
    assert n_det == sum(len(m["detections"]) for m in mocks.values())
    assert abs(n_det - n_exp) < 4 * math.sqrt(n_exp), (n_det, n_exp)


def test_total_planets_is_poisson_in_eta_n_binaries(mocks):
    """Each binary hosts Poisson(η) planets: Σ n_planets within 4σ of η Σ n_binaries (the
    survey's padding rows must not host planets: they once doubled the count)."""
    eta = mocks[SEEDS[0]]["truth"]["hyperparameters"]["eta"]
    n_pl = sum(m["truth"]["n_planets"] for m in mocks.values())
    mean = eta * sum(m["truth"]["n_binaries"] for m in mocks.values())
    assert abs(n_pl - mean) < 4 * math.sqrt(mean), (n_pl, mean)


def test_detected_planets_pass_the_selection(model, mocks):
    """Every detected planet's true mass is ≥ its host's M_lim (recomputed from the survey
    table with gaiacbp.yields.selection.mass_limits) and its period k P_bin is within the
    mission."""
    p, g = model.planets, model.gaia
    for m in mocks.values():
        st = m["survey"]
        m_lim, acc = mass_limits((st["m1"] + st["m2"]).value, st["p_bin"].value,
                                 st["distance"].value, st["sigma_m"].value,
                                 np.asarray(st["n_meas"], dtype=float),
                                 period_ratio=p.period_ratio, snr_threshold=g.snr_threshold,
                                 duration_day=g.duration_day)
        row = {h: i for i, h in enumerate(np.asarray(st["id"]).tolist())}
        dets = m["truth"]["detections"]
        assert len(dets) == m["truth"]["n_detected"]
        for d in dets:
            j = row[d["host_id"]]
            assert d["mass_mj"] >= float(m_lim[j]) * (1 - 1e-12), d
            assert bool(acc[j]), d
            assert d["period_day"] == pytest.approx(p.period_ratio * st["p_bin"].value[j],
                                                    rel=1e-12)
            assert d["period_day"] <= g.duration_day
            assert d["snr"] >= g.snr_threshold * (1 - 1e-9)
            assert p.mass_min_mj <= d["mass_mj"] <= p.mass_cap_mj


def test_measurements_scatter_as_stated(model, mocks):
    """Measured masses: z = (M_obs − M) / σ(M), σ(M) = sqrt(σ_a² + (f M)²) with σ_a, f from
    the table, is N(0, 1) (mean within 4 SE, sd within 20% over ~200 planets). The measured
    Φ candidate nearest the true Φ is within 5 σ_o (Fisher offsets beyond 5σ: e^-12.5)."""
    z, worst = [], 0.0
    for m in mocks.values():
        dt, truth = m["detections"], m["truth"]["detections"]
        m_true = np.array([d["mass_mj"] for d in truth])
        phi_true = np.deg2rad([d["phi_deg"] for d in truth])
        m_obs, err = dt["mass"].value, dt["mass_err"].value
        f = np.asarray(dt["mass_frac_err_sys"])
        sig_a = np.sqrt(err**2 - (f * m_obs) ** 2)
        z.extend((m_obs - m_true) / np.hypot(sig_a, f * m_true))
        c1, c2 = (np.asarray(c) for c in mutual_inclination_candidates(
            *(np.deg2rad(dt[k].value) for k in ("inc_bin", "node_bin", "inc_planet",
                                                 "node_planet"))))
        s_o = np.deg2rad(np.hypot(dt["inc_planet_err"].value, dt["inc_bin_err"].value))
        off = np.minimum(np.abs(c1 - phi_true), np.abs(c2 - phi_true)) / s_o
        worst = max(worst, float(off.max()))
        # inclination errors: 10° at S/N = 20, ∝ 1/(S/N)
        snr = np.asarray(dt["snr"])
        np.testing.assert_allclose(dt["inc_planet_err"].value, 10.0 * 20.0 / snr, rtol=1e-12)
    z = np.asarray(z)
    assert abs(z.mean()) < 4 / math.sqrt(len(z))
    assert 0.8 < z.std() < 1.2
    assert worst < 5.0


def test_written_files_are_readable(model, mocks, tmp_path):
    m = mocks[SEEDS[0]]
    paths = write_mock(m, tmp_path / "mock")
    names = sorted(p.name for p in paths)
    assert names == ["detections.ecsv", "survey.ecsv", "truth.json"]
    assert all(p.is_file() for p in paths)
    s = read_survey(tmp_path / "mock" / "survey.ecsv", model)
    d, host = read_detections(tmp_path / "mock" / "detections.ecsv", s["id"])
    assert len(s["id"]) == m["truth"]["n_binaries"]
    assert len(host) == m["truth"]["n_detected"]
    truth = json.loads((tmp_path / "mock" / "truth.json").read_text())
    assert truth == json.loads(json.dumps(m["truth"]))
    assert [s["id"][h] for h in host] == [t["host_id"] for t in truth["detections"]]
    np.testing.assert_allclose(s["distance"], m["survey"]["distance"].value, rtol=1e-15)
    np.testing.assert_allclose(d["mass"], m["detections"]["mass"].value, rtol=1e-15)


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_truth_json_strict_with_a_hard_edge(mocks, tmp_path):
    """A hard mass edge (slope +inf, the paper's model) is written as null — strict JSON, no
    ``Infinity`` — and read back as inf; an unset optional setting stays None."""
    m = mocks[SEEDS[0]]
    t = m["truth"]
    hard = dict(t, fixed={**t["fixed"], "mass_edge_slope": math.inf},
                settings={**t["settings"], "planets.mass_edge_slope": math.inf})
    write_mock(dict(m, truth=hard), tmp_path / "mock")
    text = (tmp_path / "mock" / "truth.json").read_text()
    data = _strict_json(text)
    assert "Infinity" not in text and "NaN" not in text
    assert data["fixed"]["mass_edge_slope"] is None
    assert data["settings"]["planets.mass_edge_slope"] is None
    assert data["settings"]["gaia.duration_yr"] is None  # unset: from the mission
    back = read_truth(tmp_path / "mock" / "truth.json")
    assert back["fixed"]["mass_edge_slope"] == math.inf
    assert back["settings"]["planets.mass_edge_slope"] == math.inf
    assert back["settings"]["gaia.duration_yr"] is None
    assert back["hyperparameters"] == t["hyperparameters"]
    assert back["settings"] == hard["settings"]


def test_truth_records_the_model(model, mocks):
    t = mocks[SEEDS[0]]["truth"]
    assert t["model"] == model.source and t["model_title"] == model.title
    assert t["settings"] == model.as_dict()


def test_truth_model_mismatches(model, mocks):
    """The same model: nothing to say. Another fixed setting, a hyperparameter fixed at another
    value, or a truth outside a sampled hyperparameter's prior: each named."""
    t = mocks[SEEDS[0]]["truth"]
    assert model_mismatches(t, model) == [] and mismatch_warning(t, model) is None
    paper = load_model(None, [f"mock.r_max_pc={R_MAX:g}"])
    msgs = model_mismatches(dict(t, settings=paper.as_dict()), model)
    assert "planets.mass_edge_slope = inf in the mock, 30 in the fit" in msgs
    assert "planets.mass_cap_mj = 30 in the mock, 100 in the fit" in msgs
    assert len(msgs) == 2, msgs
    snr = load_model(MODEL_PATH, ["gaia.snr_threshold=15", "gaia.mission=dr5"])
    msgs = model_mismatches(t, snr)
    assert any(m.startswith("gaia.snr_threshold = 20 in the mock, 15 in") for m in msgs), msgs
    assert any(m.startswith("gaia mission length") for m in msgs), msgs
    far = dict(t, hyperparameters={**t["hyperparameters"], "mass_max_mj": 90.0})
    msgs = model_mismatches(far, model)
    assert msgs == ["mass_max_mj = 90 in the mock, outside the fit's loguniform prior [1, 80]"]
    fixed_sigma = load_model(MODEL_PATH, ["planets.sigma_phi_deg=20"])
    no_prior = dataclasses.replace(fixed_sigma, priors=tuple(
        (k, v) for k, v in fixed_sigma.priors if k != "sigma_phi_deg"))  # σ_Φ fixed at 20
    msgs = model_mismatches(t, no_prior)
    assert "sigma_phi_deg = 10 in the mock, fixed at 20 in the fit" in msgs
    line = mismatch_warning(dict(t, settings=paper.as_dict()), model, "m/truth.json")
    assert "\n" not in line and "m/truth.json" in line and "mass_edge_slope" in line


def test_unresolved_nodes_modulo_180(model, mocks):
    assert not model.mock.nodes_resolved
    for m in mocks.values():
        dt = m["detections"]
        for k in ("node_bin", "node_planet"):
            v = dt[k].value
            assert np.all((v >= 0.0) & (v < 180.0)), k
        assert not np.any(np.asarray(dt["nodes_resolved"]))
    # the survey's own (true) binary nodes are not folded: they fill [0, 360)
    assert np.max(mocks[SEEDS[0]]["survey"]["node_bin"].value) > 180.0


def test_hosts_drawn_in_proportion_to_their_rates(model):
    """Detected planets' hosts follow λ_j / Σλ (inverse CDF of the rates); binaries with rate 0
    never host one; rows past n_det are padding."""
    from gaiacbp.config import fiducial_params
    from gaiacbp.inference.data import fixed_population
    from gaiacbp.inference.mock import _detected_planets
    from gaiacbp.population.massfunction import at_hyperparameters

    rate = np.array([0.0, 1.0, 2.0, 0.0, 3.0, 0.5])
    n, n_pad = 60_000, 60_160
    mf = at_hyperparameters(fixed_population(model).mass_function, fiducial_params(model))
    host, mass, _, _, _ = _detected_planets(
        jax.random.key(0), n, rate, mf, 10.0, 0.0, (np.full((1, 6), 0.5), np.ones((1, 6))),
        np.zeros(6), np.zeros(6), n_pad=n_pad)
    host = np.asarray(host)
    counts = np.bincount(host[:n], minlength=6)
    assert counts[0] == counts[3] == 0
    assert np.all(np.diff(host[:n]) >= 0)  # sorted by host
    expected = n * rate / rate.sum()
    keep = rate > 0
    chi2 = np.sum((counts[keep] - expected[keep]) ** 2 / expected[keep])
    assert stats.chi2.sf(chi2, keep.sum() - 1) > 1e-3, (counts, expected)
    assert np.all(np.asarray(mass)[:n] >= 0.5)  # above the host's detection limit
