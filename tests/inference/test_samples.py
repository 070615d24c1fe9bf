"""Detections given as per-detection posterior samples (inference.md §1): the file format, its
validation, and the sample-based likelihood against the Gaussian-summary one."""

import astropy.units as u
import jax
import numpy as np
import pytest
from astropy.table import QTable

from gaiacbp.config import load_model, models_dir
from gaiacbp.inference.catalogue import (
    detection_columns,
    read_detections,
    read_survey,
    survey_columns,
    write_mock,
)
from gaiacbp.inference.data import fixed_population, prepare_data, survey_arrays
from gaiacbp.inference.likelihood import log_likelihood
from gaiacbp.inference.mock import draw_mock
from gaiacbp.io import InputError, write_table

MODEL_PATH = models_dir() / "inference" / "default.toml"
N_SAMPLES = 20_000


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL_PATH, ["mock.r_max_pc=60", "mock.nodes_resolved=true",
                                   f"mock.posterior_samples={N_SAMPLES}"])


@pytest.fixture(scope="module")
def mock(model):
    return draw_mock(model, jax.random.key(0))


def _both(model, mock):
    """Prepared data from the samples and from the summaries of the same detections."""
    s = survey_columns(mock["survey"], model)
    table = mock["detections"]
    d_s, h = detection_columns(table, s["id"])
    summary = table.copy()
    del summary["mass_samples"], summary["phi_samples"]
    d_g, _ = detection_columns(summary, s["id"])
    survey = survey_arrays(s)
    return prepare_data(survey, h, d_s, model), prepare_data(survey, h, d_g, model)


POINTS = [  # (slope, M_max, σ_Φ): σ_Φ ≥ 10° (narrower populations need more samples)
    (-0.17, 30.0, 10.0), (-1.5, 1.5, 10.0), (0.5, 5.0, 40.0), (-0.17, 12.0, 40.0),
]


def test_sample_likelihood_matches_summaries(model, mock):
    """Up to a constant (the interim prior), ln L from 20 000 samples per detection equals the
    Gaussian-summary ln L: differences between Λ agree to 0.5 (Monte-Carlo error ~0.1 here)."""
    data_s, data_g = _both(model, mock)
    fixed = fixed_population(model)
    n = len(mock["detections"])
    assert n > 20 and data_s.detections.mass_samples.shape == (n, N_SAMPLES)
    diffs = []
    for slope, m_max, sig in POINTS:
        p = {"eta": 0.1, "mass_slope": slope, "mass_max_mj": m_max, "sigma_phi_deg": sig}
        diffs.append(float(log_likelihood(p, data_s, fixed)[0])
                     - float(log_likelihood(p, data_g, fixed)[0]))
    spread = np.ptp(diffs)
    assert spread < 0.5, diffs
    # the test has power: with the population's Φ density per radian of Φ (a sin Φ too many)
    # instead of per steradian, the same comparison fails
    import gaiacbp.inference.likelihood as lik
    import gaiacbp.population.inclination as inc

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(lik, "log_population_normal_density",
                   lambda phi, sigma, f: inc.log_fisher_phi(phi, sigma))
        wrong = []
        for slope, m_max, sig in POINTS:
            p = {"eta": 0.1, "mass_slope": slope, "mass_max_mj": m_max, "sigma_phi_deg": sig}
            wrong.append(float(log_likelihood(p, data_s, fixed)[0])
                         - float(log_likelihood(p, data_g, fixed)[0]))
    assert np.ptp(wrong) > 5 * max(spread, 0.1), (wrong, diffs)


def test_gradients_finite_with_padding(model, mock):
    data_s, _ = _both(model, mock)
    s = survey_columns(mock["survey"], model)
    d_s, h = detection_columns(mock["detections"], s["id"])
    padded = prepare_data(survey_arrays(s), h, d_s, model, pad_to=128)
    assert padded.detections.mass_samples.shape[0] == 128
    fixed = fixed_population(model)
    p = {"eta": 0.1, "mass_slope": -0.17, "mass_max_mj": 30.0, "sigma_phi_deg": 10.0}
    a = float(log_likelihood(p, data_s, fixed)[0])
    b, g = jax.value_and_grad(lambda q: log_likelihood(q, padded, fixed)[0])(p)
    assert abs(a - float(b[()] if hasattr(b, "shape") else b)) < 1e-9 * abs(a)
    assert all(np.isfinite(float(v)) for v in g.values()), g


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    model = load_model(MODEL_PATH, ["mock.r_max_pc=60", "mock.posterior_samples=50"])
    out = tmp_path_factory.mktemp("samples")
    write_mock(draw_mock(model, jax.random.key(1)), out)
    return model, out


@pytest.mark.parametrize("suffix", [".ecsv", ".fits"])
def test_round_trip(small_files, suffix, tmp_path):
    model, out = small_files
    s = read_survey(out / "survey.ecsv", model)
    path = out / "detections.ecsv"
    if suffix == ".fits":
        path = tmp_path / "detections.fits"
        write_table(QTable.read(out / "detections.ecsv"), path)
    cols, host = read_detections(path, s["id"])
    assert cols["mass_samples"].shape == (len(host), 50) == cols["phi_samples"].shape
    np.testing.assert_allclose(cols["mass"], QTable.read(out / "detections.ecsv")["mass"].value)


def _table(out):
    t = QTable.read(out / "detections.ecsv")
    keep = ["id", "host_id", "period", "period_err", "mass_samples", "phi_samples"]
    return QTable({k: t[k] for k in keep})


def test_summaries_optional_medians_as_values(small_files):
    model, out = small_files
    s = read_survey(out / "survey.ecsv", model)
    t = _table(out)
    cols, host = detection_columns(t, s["id"], "det.ecsv")
    np.testing.assert_allclose(cols["mass"], np.median(t["mass_samples"].value, axis=1))
    np.testing.assert_allclose(cols["phi"], np.median(t["phi_samples"].value, axis=1))
    prepare_data(survey_arrays(s), host, cols, model)


@pytest.mark.parametrize("change, message", [
    (lambda t: t.__setitem__("phi_samples", t["phi_samples"].value * u.M_jup),
     "'phi_samples' has unit"),
    (lambda t: t.remove_column("phi_samples"), "missing column 'phi_samples'"),
    (lambda t: t["mass_samples"].__setitem__((2, 7), np.nan * u.M_jup),
     "row 3, column 'mass_samples'"),
    (lambda t: t["mass_samples"].__setitem__((0, 3), -1.0 * u.M_jup),
     "row 1, column 'mass_samples': value -1"),
    (lambda t: t["phi_samples"].__setitem__((1, 0), 200.0 * u.deg),
     "row 2, column 'phi_samples'"),
    (lambda t: t.__setitem__("phi_samples", t["phi_samples"][:, :10]), "differ in shape"),
    (lambda t: t.__setitem__("mass_samples", t["mass_samples"][:, 0]), "expected a 2-d column"),
])
def test_bad_sample_columns(small_files, change, message):
    model, out = small_files
    s = read_survey(out / "survey.ecsv", model)
    t = _table(out)
    change(t)
    with pytest.raises(InputError, match=message.replace("(", r"\(")):
        detection_columns(t, s["id"], "det.ecsv")


def test_samples_below_the_host_limit_are_refused(small_files):
    model, out = small_files
    s = read_survey(out / "survey.ecsv", model)
    t = _table(out)
    t["mass_samples"][4] = 1e-3 * u.M_jup  # every sample of row 5 below any detection limit
    cols, host = detection_columns(t, s["id"], "det.ecsv")
    with pytest.raises(InputError, match="row 5, column 'mass_samples': none of the 50"):
        prepare_data(survey_arrays(s), host, cols, model, where="det.ecsv")
