"""Posterior-predictive catalogues (gaiacbp.inference.predictive): the compiled, batched replicates
are
mock catalogues of the right size and their summaries agree with NumPy on real columns."""

import jax
import numpy as np
import pytest

from gaiacbp.config import fiducial_params, load_model, models_dir
from gaiacbp.inference.catalogue import detection_columns, survey_columns
from gaiacbp.inference.data import prepare_data, survey_arrays
from gaiacbp.inference.mock import draw_mock, padded_survey, replicate, survey_of
from gaiacbp.inference.predictive import catalogue_statistics, histogram_edges, posterior_predictive
from gaiacbp.population.inclination import mutual_inclination_candidates

MODEL_PATH = models_dir() / "inference" / "default.toml"
N_REP = 400


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL_PATH, ["mock.r_max_pc=60", "sampler.predictive_draws=20"])


@pytest.fixture(scope="module")
def mock(model):
    return draw_mock(model, jax.random.key(3))


def _arrays(mock):
    s = mock["survey"]
    return {k: np.asarray(s[k].value) for k in ("m1", "m2", "p_bin", "distance", "sigma_m")} | {
        "n_meas": np.asarray(s["n_meas"], dtype=float),
        "inc_bin": np.deg2rad(np.asarray(s["inc_bin"].value)),
        "node_bin": np.deg2rad(np.asarray(s["node_bin"].value))}


def test_observed_statistics_match_numpy(model, mock):
    d = {k: np.asarray(getattr(v, "value", v)) for k, v in mock["detections"].items()}
    edges = histogram_edges(model)
    st = catalogue_statistics(d, edges)
    rad = [np.deg2rad(d[k]) for k in ("inc_bin", "node_bin", "inc_planet", "node_planet")]
    c1, c2 = (np.rad2deg(np.asarray(c)) for c in mutual_inclination_candidates(*rad))
    assert st["n_detected"] == len(d["mass"]) > 0
    np.testing.assert_array_equal(st["hist_mass"], np.histogram(d["mass"], edges["mass"])[0])
    np.testing.assert_array_equal(st["hist_period"],
                                  np.histogram(d["period"], edges["period"])[0])
    np.testing.assert_allclose(st["hist_phi"], 0.5 * (np.histogram(c1, edges["phi"])[0]
                                                      + np.histogram(c2, edges["phi"])[0]))


def test_replicate_size_and_mask(model, mock):
    arrays = _arrays(mock)
    sv = padded_survey(survey_of(arrays), arrays, model)
    params = fiducial_params(model)
    n = 37
    obs, mask = replicate(jax.random.key(5), params, n, sv, planets=model.planets, mock=model.mock,
                          n_pad=512)
    assert int(mask.sum()) == n and bool(mask[:n].all())
    assert np.all(np.isfinite(np.asarray(obs["mass"])[:n]))
    assert np.all(np.asarray(obs["snr"])[:n] > 0)


def test_replicated_counts_are_poisson_in_n_expected(model, mock):
    arrays = _arrays(mock)
    survey = survey_of(arrays)
    params = fiducial_params(model)
    draws = {k: np.full(N_REP, v) for k, v in params.items()}
    edges = histogram_edges(model)
    s = survey_columns(mock["survey"], model)
    d, host = detection_columns(mock["detections"], s["id"])
    data = prepare_data(survey_arrays(s), host, d, model)
    pp = posterior_predictive(jax.random.key(8), draws, survey, data.survey, arrays, model, edges,
                              batch=50)
    n = pp["n_detected"]
    assert n.shape == (N_REP,) and pp["hist_mass"].shape == (N_REP, len(edges["mass"]) - 1)
    lam = mock["truth"]["n_expected"]
    # mean of N_REP Poisson(λ) counts: standard error sqrt(λ/N_REP)
    assert abs(n.mean() - lam) < 4.0 * np.sqrt(lam / N_REP), (n.mean(), lam)
    assert 0.7 < n.var() / lam < 1.3
    # every replicated planet lands in the mass, period and Φ histograms
    np.testing.assert_array_equal(pp["hist_mass"].sum(axis=1), n)
    np.testing.assert_array_equal(pp["hist_period"].sum(axis=1), n)
    np.testing.assert_allclose(pp["hist_phi"].sum(axis=1), n)
