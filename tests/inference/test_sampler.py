"""The NUTS driver (gaiacbp.inference.sampler): it agrees with NumPyro's own MCMC loop on the same
model
and data, it reuses its compiled functions for a second data set of the same shapes, and its
statistics are what ArviZ expects."""

import jax
import numpy as np
import pytest
from numpyro.infer import MCMC

from gaiacbp.config import load_model, models_dir
from gaiacbp.inference.catalogue import detection_columns, survey_columns
from gaiacbp.inference.data import prepare_data, survey_arrays
from gaiacbp.inference.mock import draw_mock
from gaiacbp.inference.sampler import NutsSampler

MODEL_PATH = models_dir() / "inference" / "default.toml"
WARMUP, SAMPLES = 300, 1500  # the comparison with NumPyro's own loop (slow)
SHORT = 100  # warm-up length of the default tests' runs (twice as many draws)


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL_PATH, ["mock.r_max_pc=60", "sampler.predictive_draws=20"])


def _data(model, seed):
    mock = draw_mock(model, jax.random.key(seed))
    s = survey_columns(mock["survey"], model)
    d, host = detection_columns(mock["detections"], s["id"])
    return prepare_data(survey_arrays(s), host, d, model, pad_to=128)


@pytest.fixture(scope="module")
def sampler(model):
    return NutsSampler(model, chains=1, warmup=SHORT, samples=2 * SHORT, chunk=300)


@pytest.fixture(scope="module")
def runs(model, sampler):
    return [sampler.run(jax.random.key(10 + s), _data(model, s), progress=False) for s in (1, 2)]


def test_shapes_and_statistics(runs):
    r = runs[0]
    for name in ("eta", "mass_slope", "mass_max_mj", "sigma_phi_deg", "n_expected"):
        assert r.samples[name].shape == (1, 2 * SHORT), name
        assert np.all(np.isfinite(r.samples[name])), name
    for name in ("diverging", "n_steps", "tree_depth", "step_size", "acceptance_rate",
                 "energy", "lp"):
        assert r.stats[name].shape == (1, 2 * SHORT), name
    assert r.stats["diverging"].dtype == bool
    n = r.stats["n_steps"]
    # a tree of depth d has at most 2^d − 1 leapfrog steps
    assert np.all(n <= 2 ** r.stats["tree_depth"] - 1)
    assert np.all((r.stats["acceptance_rate"] >= 0) & (r.stats["acceptance_rate"] <= 1))
    # the step size is frozen after warm-up
    assert np.ptp(r.stats["step_size"]) == 0.0


def test_second_data_set_reuses_the_compiled_chunk(sampler, runs):
    # both runs, warm-up and sampling, went through one compilation of the chunk
    assert sampler.chunk == SHORT  # the largest length ≤ 300 dividing both phases
    assert sampler._advance._cache_size() == 1


def test_chunk_length_divides_both_phases():
    from gaiacbp.inference.sampler import _chunk_length

    assert _chunk_length(1000, 1000, 100) == 100
    assert _chunk_length(150, 200, 100) == 50
    assert _chunk_length(300, 500, 100) == 100
    assert _chunk_length(997, 1000, 100) == 1


@pytest.mark.slow  # ~2 min: two long runs
def test_agrees_with_numpyro_mcmc(model):
    """Same kernel, NumPyro's own loop: posterior means agree within Monte-Carlo error."""
    data = _data(model, 1)
    long = NutsSampler(model, chains=1, warmup=WARMUP, samples=SAMPLES, chunk=300)
    mine = long.run(jax.random.key(11), data, progress=False)
    mcmc = MCMC(long.kernel, num_warmup=WARMUP, num_samples=SAMPLES, progress_bar=False)
    mcmc.run(jax.random.key(99), data)
    ref = mcmc.get_samples()
    for name in ("eta", "mass_slope", "sigma_phi_deg"):
        a, b = mine.samples[name].ravel(), np.asarray(ref[name])
        # standard error of a difference of means, inflated ×3 for autocorrelation
        se = 3.0 * np.hypot(a.std(), b.std()) / np.sqrt(len(a))
        assert abs(a.mean() - b.mean()) < 4.0 * se, (name, a.mean(), b.mean(), se)
        assert 0.7 < a.std() / b.std() < 1.4, (name, a.std(), b.std())
