"""``gaiacbp mock --level epochs --write-epochs``: the mock's fitted sources as a user of Gaia
would have them — one bulk file of DR4 epoch astrometry (``OUT/epochs/epochs.<ext>``) and a
host table (``OUT/hosts.ecsv``) — read back to the mock's own transits.

The quick tests build the outputs (:func:`gaiacbp.inference.epoch_mock.epoch_outputs`) from a
mock survey observed through Gaia without the cascade fit (which takes minutes to compile); the
slow one runs the command line end to end and refits the files. Tolerances as in
tests/astrometry/test_archive_out.py (t 1e-10 d, w 1e-9 mas, σ 1e-12 relative).
"""

import contextlib
import io
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from astropy.table import QTable

from gaiacbp.astrometry.epochs import read_epochs, write_archive
from gaiacbp.astrometry.model import CircumbinarySystem
from gaiacbp.astrometry.observe import observe
from gaiacbp.cli.main import EXIT_USAGE, main
from gaiacbp.config import load_model, models_dir
from gaiacbp.inference.epoch_mock import epoch_outputs, hosts_table
from gaiacbp.inference.mock import draw_survey
from gaiacbp.io import write_table

DEFAULT = models_dir() / "inference" / "default.toml"


def _observed(n_max: int = 4):
    """A 10-pc mock survey's first ``n_max`` binaries observed through Gaia (no planets)."""
    model = load_model(DEFAULT, ["mock.r_max_pc=10"])
    arrays = draw_survey(model, jax.random.key(0))
    n = len(arrays["m1"])
    assert n >= 2
    rng = np.random.default_rng(0)
    ra, dec = rng.uniform(0, 360, n), np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    rows = np.arange(min(n, n_max))
    a = {k: jnp.asarray(np.asarray(v)[rows]) for k, v in arrays.items()}
    system = CircumbinarySystem(m1=a["m1"], m2=a["m2"], p_bin=a["p_bin"], e_bin=a["e_bin"],
                                inc_bin=a["inc_bin"], node_bin=a["node_bin"],
                                distance=a["distance"], gmag=a["gmag"],
                                m_planet_mj=jnp.zeros(len(rows)), pmra=jnp.zeros(len(rows)),
                                pmdec=jnp.zeros(len(rows)))
    k1, k2 = jax.random.split(jax.random.key(1))
    obs = observe(k1, k2, system, ra[rows], dec[rows], window="dr4",
                  sigma_m_uas=np.asarray(arrays["sigma_m"])[rows])
    return obs, rows, arrays, ra, dec


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    obs, rows, arrays, ra, dec = _observed()
    out = epoch_outputs(jax.random.key(2), obs, rows, arrays, ra, dec)
    d = tmp_path_factory.mktemp("mock out")
    write_archive(out["epochs"], d / "epochs" / "epochs.parquet")
    write_table(out["hosts"], d / "hosts.ecsv")
    return {"dir": d, "out": out, "rows": rows, "arrays": arrays, "ra": ra, "dec": dec}


def test_bulk_file_reads_back_to_the_mock_transits(written):
    transits = written["out"]["transits"]
    got = read_epochs(written["dir"] / "epochs")  # the folder: what a user points fit at
    assert sorted(got.epochs) == [int(r) for r in written["rows"]] == sorted(transits)
    for sid, e in transits.items():
        r = got.epochs[sid]
        assert len(r.t) == len(e.t) > 20
        np.testing.assert_allclose(r.t, e.t, rtol=0, atol=1e-10)
        np.testing.assert_allclose(r.w, e.w, rtol=0, atol=1e-9)
        np.testing.assert_allclose(r.sigma, e.sigma, rtol=1e-12)
        np.testing.assert_allclose(np.angle(np.exp(1j * (r.psi - e.psi))), 0.0, atol=1e-12)
        info = got.sources[sid]
        assert (info.ra0, info.dec0) == (written["ra"][sid], written["dec"][sid])
        assert info.g_mag == pytest.approx(float(written["arrays"]["gmag"][sid]), rel=1e-15)


def test_hosts_table_rows_and_units(written):
    t = QTable.read(written["dir"] / "hosts.ecsv")
    a, rows = written["arrays"], written["rows"]
    assert t.colnames == ["source_id", "m1", "m2", "distance_pc", "gmag", "p_bin_day", "e_bin",
                          "m_bin_err"]
    np.testing.assert_array_equal(t["source_id"], rows)
    units = {"m1": "solMass", "m2": "solMass", "distance_pc": "pc", "gmag": "mag",
             "p_bin_day": "d"}
    for name, unit in units.items():
        assert t[name].unit == unit, name
    np.testing.assert_array_equal(t["m1"].value, a["m1"][rows])
    np.testing.assert_array_equal(t["distance_pc"].value, a["distance"][rows])
    np.testing.assert_array_equal(t["p_bin_day"].value, a["p_bin"][rows])
    np.testing.assert_array_equal(t["e_bin"], a["e_bin"][rows])
    assert np.all(a["m2"][rows] > 0)  # the mock's survey: binaries, every orbit known


def test_hosts_table_masks_unknown_orbits():
    arrays = {"m1": np.array([1.0, 0.9]), "m2": np.array([0.5, 0.0]),
              "distance": np.array([10.0, 20.0]), "gmag": np.array([5.0, 6.0]),
              "p_bin": np.array([100.0, 100.0]), "e_bin": np.array([0.2, 0.0])}
    t = hosts_table(arrays, [0, 1])
    assert list(t["p_bin_day"].mask) == [False, True] and list(t["e_bin"].mask) == [False, True]


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def test_epoch_format_needs_write_epochs(tmp_path):
    rc, _, err = _cli(["mock", "--epoch-format", "fits", "--out", tmp_path / "m"])
    assert rc == EXIT_USAGE and "--epoch-format needs" in err
    rc, _, err = _cli(["mock", "--level", "epochs", "--threshold", "50", "--epoch-format", "csv",
                       "--out", tmp_path / "m"])
    assert rc == EXIT_USAGE and "--epoch-format needs --write-epochs" in err
    rc, _, err = _cli(["mock", "--level", "epochs", "--write-epochs", "--epoch-format", "hdf5",
                       "--out", tmp_path / "m"])
    assert rc == EXIT_USAGE and "hdf5" in err


@pytest.mark.slow
def test_mock_writes_epochs_and_hosts_that_refit(tmp_path):
    """The command line end to end (a 6-pc mock, every planet-free binary fitted, VOTable):
    the bulk file holds the fitted sources, hosts.ecsv the same rows with the survey's values,
    and ``gaiacbp epochs fit OUT/epochs --hosts OUT/hosts.ecsv`` fits them all."""
    d = tmp_path / "mock"
    rc, out, err = _cli(["mock", "--level", "epochs", "--set", "mock.r_max_pc=6", "--threshold",
                         "50", "--null-fraction", "1", "--samples", "20", "--seed", "1",
                         "--write-epochs", "--epoch-format", "votable", "--out", d, "--json"])
    assert rc == 0, err
    summary = json.loads(out)
    bulk = d / "epochs" / "epochs.xml"
    assert str(bulk) in summary["files"] and str(d / "hosts.ecsv") in summary["files"]
    got = read_epochs(d / "epochs")
    hosts = QTable.read(d / "hosts.ecsv")
    survey = QTable.read(d / "survey.ecsv")
    assert len(got.epochs) == summary["n_fitted_hosts"] + summary["n_fitted_nulls"] >= 1
    assert sorted(got.epochs) == list(hosts["source_id"])
    for row in hosts:
        s = survey[int(row["source_id"])]
        assert s["id"] == f"B{int(row['source_id']):06d}"
        assert row["m1"] == s["m1"] and row["p_bin_day"] == s["p_bin"]
    rc, out, err = _cli(["epochs", "fit", d / "epochs", "--hosts", d / "hosts.ecsv",
                         "--threshold", "50", "--json"])
    assert rc == 0, err
    assert [r["source_id"] for r in json.loads(out)] == sorted(got.epochs)
