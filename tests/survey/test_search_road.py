"""``gaiacbp search`` on the road a user takes: a DR4-format epoch-level mock searched and read
back by the population fit, resumed bit for bit, refused with other settings; and the 12 real
pre-release sources classified as ``gaiacbp epochs fit`` sees them."""

import contextlib
import io
import json
from pathlib import Path

import astropy.units as u
import numpy as np
import pytest
from astropy.table import Table

from gaiacbp.cli import main
from gaiacbp.config import load_model, models_dir

DATA = Path(__file__).resolve().parents[1] / "data"
RAW = DATA / "GAIA_DR4_PRERELEASE_EPOCH_ASTROMETRY_RAW.xml"
GAIA_4 = 1457486023639239296
HD_114762 = 3937211745905473024
GAIA_BH3 = 4318465066420528000


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.slow  # an epoch-level mock and its search (~4 min)
def test_mock_search_fit_road(tmp_path):
    from gaiacbp.inference.catalogue import read_detections, read_survey
    from gaiacbp.inference.data import prepare_data, survey_arrays

    m, s = tmp_path / "mock", tmp_path / "search"
    rc, _, err = run(["mock", "--level", "epochs", "--write-epochs", "--null-fraction", "1",
                      "--set", "mock.r_max_pc=20", "--threshold", "60", "--seed", "3",
                      "--out", str(m), "--json"])
    assert rc == 0, err
    argv = ["search", str(m / "epochs"), "--hosts", str(m / "hosts.ecsv"), "--out", str(s),
            "--threshold", "60", "--workers", "1", "--no-plots", "--json"]
    rc, out, err = run(argv)
    assert rc == 0, err
    report = json.loads(out)
    hosts = Table.read(m / "hosts.ecsv")
    assert report["n_searched"] + len(report["too_few_transits"]) == len(hosts)
    # the search's detections are the mock's own (same transits, same rule)
    mock_det = {str(int(h[1:])) for h in Table.read(m / "detections.ecsv")["host_id"]}
    det_path = s / "detections.ecsv"
    found = set(Table.read(det_path)["host_id"].astype(str)) if det_path.exists() else set()
    assert found == mock_det
    cand = Table.read(s / "candidates.ecsv")
    assert set(cand["classification"]) <= {"no_orbit", "binary", "circumbinary_candidate",
                                           "acceleration", "long_period"}
    assert np.array_equal(cand["passes_rule"], np.isin(cand["source_id"].astype(str),
                                                       sorted(found)))
    # gaiacbp fit reads the outputs as they are, with the survey's own selection
    model = load_model(models_dir() / "inference" / "default.toml")
    cols = read_survey(s / "survey.ecsv", model)
    assert cols["selection"].alpha_lim.shape == (len(cols["id"]), 16, 16)
    if found:
        survey = survey_arrays(cols)
        det, host = read_detections(det_path, cols["id"])
        prepare_data(survey, host, det, model)
    # a kill, then the same command: the stored batches are reused, the outputs identical
    before = {f: (s / f).read_bytes() for f in ("survey.ecsv", "candidates.ecsv")}
    (s / "campaign" / "batch_000000.json").unlink()  # killed before batch 0 was stored
    for f in (s / "parts").glob("*_000000*"):
        f.unlink()
    (s / "survey.ecsv").unlink()
    rc, _, err = run(argv)
    assert rc == 0, err
    assert all((s / f).read_bytes() == b for f, b in before.items())
    # other settings in the same folder: refused, naming the setting, nothing lost
    rc, _, err = run([*argv[:-4], "--threshold", "50", "--no-plots"])
    assert rc == 2 and "settings.threshold" in err
    assert (s / "survey.ecsv").read_bytes() == before["survey.ecsv"]


@pytest.mark.slow  # the cascade of 12 real sources, twice (~2 min)
def test_prerelease_sources_classified_as_epochs_fit_sees_them(tmp_path):
    t = Table()
    ids = [int(x) for x in _source_ids()]
    t["source_id"] = np.asarray(ids, np.int64)
    t["m1"] = np.full(len(ids), 1.0) * u.M_sun
    t["m2"] = np.full(len(ids), 0.5) * u.M_sun
    t["distance_pc"] = np.full(len(ids), 100.0) * u.pc
    t["gmag"] = np.full(len(ids), 10.0) * u.mag
    hosts = tmp_path / "hosts.ecsv"
    t.write(hosts)
    rc, out, err = run(["epochs", "fit", str(RAW), "--hosts", str(hosts), "--threshold", "50",
                        "--json"])
    assert rc == 0, err
    fit = {r["source_id"]: r for r in json.loads(out)}
    rc, out, err = run(["search", str(RAW), "--hosts", str(hosts), "--out", str(tmp_path / "s"),
                        "--threshold", "50", "--workers", "1", "--no-plots", "--json"])
    assert rc == 0, err
    cand = {int(r["source_id"]): r for r in Table.read(tmp_path / "s" / "candidates.ecsv")}
    assert set(cand) == set(fit)
    for sid, r in fit.items():
        assert cand[sid]["delta_chi2_planet"] == pytest.approx(r["delta_chi2"], rel=1e-6)
        # no binary period given: the rule is the planet's Δχ² with a significant first orbit
        assert bool(cand[sid]["passes_rule"]) == (r["detected"] and bool(
            cand[sid]["delta_chi2_orbit"] > 50)), sid
    assert cand[GAIA_4]["classification"] == "binary"  # its 570-d orbit, nothing beyond
    # HD 114762 (a bright star whose CCD errors are too small, docs/astrometry.md §4) shows a
    # second orbit above Δχ² = 50, as epochs fit finds: a candidate when taken as a binary
    assert cand[HD_114762]["classification"] == (
        "circumbinary_candidate" if fit[HD_114762]["detected"] else "binary")
    assert cand[GAIA_BH3]["classification"] == "acceleration"  # longer than DR4's span
    quiet = {sid for sid, r in fit.items()
             if r["chi2"]["five_param"] - r["chi2"]["one_orbit"] <= 50}  # no significant orbit
    assert len(quiet) == 9
    assert all(cand[sid]["classification"] == "no_orbit" for sid in quiet)


def _source_ids():
    from gaiacbp.astrometry.epochs import read_epochs

    return sorted(read_epochs(RAW).epochs)
