"""What the search is told: the hosts table, its output folder, the rule and the classes, and
the survey table's own selection as ``gaiacbp fit`` reads it — bad input refused in one line."""

import contextlib
import io
import json

import astropy.units as u
import numpy as np
import pytest
from astropy.table import MaskedColumn, QTable, Table

from gaiacbp.cli import main
from gaiacbp.config import load_model
from gaiacbp.inference.catalogue import survey_columns
from gaiacbp.io import InputError
from gaiacbp.survey import classify, passes_rule, read_hosts
from gaiacbp.survey.search import SearchSettings, _claim


def hosts(n=3, **change):
    t = Table()
    t["source_id"] = np.arange(1, n + 1, dtype=np.int64) * 1000
    t["m1"] = np.full(n, 1.0) * u.M_sun
    t["m2"] = np.full(n, 0.5) * u.M_sun
    t["distance_pc"] = np.full(n, 80.0) * u.pc
    t["gmag"] = np.full(n, 11.0) * u.mag
    t["p_bin_day"] = MaskedColumn([30.0] * n, mask=[False] + [True] * (n - 1), unit=u.day)
    for k, v in change.items():
        t[k] = v
    return t


def write(t, tmp_path, name="hosts.ecsv"):
    p = tmp_path / name
    t.write(p, overwrite=True)
    return p


def test_hosts_table_is_read_with_unknown_periods_as_nan(tmp_path):
    h = read_hosts(write(hosts(), tmp_path))
    assert h.source_id.dtype == np.int64 and list(h.source_id) == [1000, 2000, 3000]
    assert h.p_bin_day[0] == 30.0 and np.isnan(h.p_bin_day[1:]).all()
    assert np.isnan(h.e_bin).all()
    t = hosts()
    del t["distance_pc"]
    t["parallax_mas"] = np.full(3, 20.0) * u.mas
    np.testing.assert_allclose(read_hosts(write(t, tmp_path)).distance_pc, 50.0)


@pytest.mark.parametrize("change, match", [
    ({"source_id": np.array([5, 5, 6], np.int64)}, "source_id"),
    ({"m2": np.array([0.5, -0.1, 0.5]) * u.M_sun}, "m2"),
    ({"m1": np.array([2e30, 2e30, 2e30]) * u.M_sun}, "not a star's mass"),
    ({"distance_pc": np.array([80.0, np.inf, 80.0]) * u.pc}, "distance_pc"),
    ({"e_bin": np.array([0.1, 1.2, 0.0])}, "e_bin"),
])
def test_bad_hosts_tables_are_refused(tmp_path, change, match):
    with pytest.raises(InputError, match=match):
        read_hosts(write(hosts(**change), tmp_path))


def test_rule_takes_the_inner_orbit_at_the_known_period():
    d_planet = np.array([80.0, 80.0, 80.0, 80.0, 40.0])
    d_orbit = np.array([1e3, 1e3, 10.0, 1e3, 1e3])
    p_inner = np.array([31.0, 50.0, 30.0, 30.0, 30.0])
    p_bin = np.array([30.0, 30.0, np.nan, 1.5, 30.0])
    ok = passes_rule(d_planet, d_orbit, p_inner, p_bin, 60.0)
    # at the period; 50 d is not 30 d; unknown period and no significant first orbit; a
    # binary shorter than the shortest trial period; below the threshold
    assert ok.tolist() == [True, False, False, False, False]
    cls = classify([True, True, False, False, False], [1e3, 1e3, 1e3, 1e3, 10.0],
                   [30.0, 30.0, 3000.0, 30.0, 30.0], [500.0, 2500.0, 10.0, 10.0, 10.0], 60.0,
                   span=1800.0)
    assert cls == ["circumbinary_candidate", "long_period", "acceleration", "binary",
                   "no_orbit"]


def survey_with_selection(alpha, meta=True):
    t = QTable()
    n = alpha.shape[0]
    t["id"] = [str(i) for i in range(n)]
    t["distance"] = np.full(n, 50.0) * u.pc
    t["m1"] = np.full(n, 1.0) * u.M_sun
    t["m2"] = np.full(n, 0.5) * u.M_sun
    t["p_bin"] = np.full(n, 40.0) * u.day
    t["n_meas"] = np.full(n, 70)
    t["sigma_m"] = np.full(n, 50.0) * u.uas
    t["alpha_lim"] = alpha * u.mas
    if meta:
        t.meta["selection"] = {"log_x": [-3.0, 0.0], "duration_day": 2010.0}
    return t


def test_the_survey_selection_is_validated():
    model = load_model()
    good = np.sort(np.random.default_rng(0).uniform(0.01, 0.1, (4, 2, 16)), axis=2)
    good[0, 1, -3:] = np.inf
    cols = survey_columns(survey_with_selection(good), model, "s.ecsv")
    assert cols["selection"].alpha_lim.shape == (4, 2, 16)
    with pytest.raises(InputError, match="meta 'selection'"):
        survey_columns(survey_with_selection(good, meta=False), model, "s.ecsv")
    bad = good.copy()
    bad[2, 0, 3] = np.nan
    with pytest.raises(InputError, match="row 3, column 'alpha_lim'"):
        survey_columns(survey_with_selection(bad), model, "s.ecsv")
    with pytest.raises(InputError, match="ascending"):
        survey_columns(survey_with_selection(good[:, :, ::-1]), model, "s.ecsv")


def test_an_output_folder_of_another_search_or_of_anything_else_is_refused(tmp_path):
    a = {"settings": {"fap": 1e-6, "seed": 0}, "inputs": ["x"], "hosts": "h"}
    _claim(tmp_path / "run", a)
    _claim(tmp_path / "run", a)  # the same search: resumed
    with pytest.raises(InputError, match="settings.seed"):
        _claim(tmp_path / "run", {**a, "settings": {"fap": 1e-6, "seed": 1}})
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not empty"):
        _claim(tmp_path / "other", a)
    assert (tmp_path / "other" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("settings, match", [
    ({"fap": 2.0}, "--fap"), ({"threshold": -1.0}, "--threshold"), ({"n_nulls": 10}, "--nulls"),
])
def test_settings_that_cannot_be_right_are_refused(settings, match):
    with pytest.raises(InputError, match=match):
        SearchSettings(**settings).check()


def test_cli_refuses_a_bad_hosts_table_in_one_line_and_writes_nothing(tmp_path):
    p = write(hosts(source_id=np.array([5, 5, 6], np.int64)), tmp_path)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["search", str(tmp_path), "--hosts", str(p), "--out", str(tmp_path / "o")])
    assert rc == 2
    assert err.getvalue().startswith("gaiacbp: error: ") and err.getvalue().count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_search_json_records_the_settings(tmp_path):
    s = SearchSettings(threshold=55.0)
    _claim(tmp_path / "r", {"settings": s.__dict__, "inputs": [], "hosts": "h"})
    assert json.loads((tmp_path / "r" / "search.json").read_text())["settings"]["threshold"] \
        == 55.0


def test_binary_seen_by_either_model():
    from gaiacbp.survey import binary_seen

    d_orbit = np.array([500.0, 500.0, 500.0, 20.0, 500.0])
    p_first = np.array([30.0, 400.0, 400.0, 30.0, 400.0])  # a strong planet: 400 d
    p_inner = np.array([30.0, 30.5, 90.0, 30.0, 90.0])
    p_bin = np.array([30.0, 30.0, 30.0, 30.0, np.nan])
    assert binary_seen(d_orbit, p_first, p_inner, p_bin, 60.0).tolist() == [
        True, True, False, False, True]
