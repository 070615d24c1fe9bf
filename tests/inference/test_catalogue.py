"""Survey and detection catalogues (gaiacbp.inference.catalogue, inference.md §1): validation with
one-line messages naming file, row and column; Φ given directly; FITS; σ_m from G.

Tables are small and written by hand (five binaries, three planets) so that every bad value
sits at a known row. Rows are counted from 1, as a user sees them.
"""

import astropy.units as u
import jax.numpy as jnp
import numpy as np
import pytest
from astropy.io import fits
from astropy.table import QTable

from gaiacbp.config import load_model, models_dir
from gaiacbp.inference.catalogue import read_detections, read_survey
from gaiacbp.inference.data import prepare_data, survey_arrays
from gaiacbp.inference.likelihood import log_phi_term
from gaiacbp.io import InputError, bool_column, write_table
from gaiacbp.population.inclination import log_measured_normal_density

MODEL_PATH = models_dir() / "inference" / "default.toml"


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL_PATH)


def survey_table():
    t = QTable()
    t["id"] = ["A", "B", "C", "D", "E"]
    t["distance"] = [10.0, 20.0, 35.0, 50.0, 80.0] * u.pc
    t["m1"] = [1.0, 0.9, 1.1, 0.8, 1.2] * u.M_sun
    t["m2"] = [0.5, 0.4, 0.6, 0.3, 0.7] * u.M_sun
    t["p_bin"] = [50.0, 100.0, 20.0, 200.0, 80.0] * u.day
    t["gmag"] = [5.0, 8.0, 11.5, 13.0, 15.5] * u.mag
    t["sigma_m"] = [30.0, 30.0, 31.0, 45.0, 120.0] * u.uas
    t["n_meas"] = [70, 70, 70, 70, 70]
    return t


def detection_table():
    t = QTable()
    t["id"] = ["p1", "p2", "p3"]
    t["host_id"] = ["A", "C", "D"]
    t["mass"] = [2.0, 15.0, 10.0] * u.M_jup  # host limits 1.1, 8.2, 2.7 M_J
    t["mass_err"] = [0.2, 0.9, 0.6] * u.M_jup
    t["mass_frac_err_sys"] = [0.03, 0.03, 0.03]
    t["period"] = [300.0, 120.0, 1200.0] * u.day
    t["period_err"] = [1.0, 0.5, 3.0] * u.day
    t["inc_bin"] = [30.0, 60.0, 100.0] * u.deg
    t["inc_bin_err"] = [0.5, 0.5, 0.5] * u.deg
    t["node_bin"] = [10.0, 100.0, 170.0] * u.deg
    t["inc_planet"] = [35.0, 58.0, 95.0] * u.deg
    t["inc_planet_err"] = [5.0, 4.0, 3.0] * u.deg
    t["node_planet"] = [15.0, 95.0, 160.0] * u.deg
    t["nodes_resolved"] = [False, False, False]
    return t


def write(table, tmp_path, name):
    path = tmp_path / name
    write_table(table, path)
    return path


def refused(call, *needles):
    """The call raises InputError with a one-line message containing every needle."""
    with pytest.raises(InputError) as exc:
        call()
    msg = str(exc.value)
    assert "\n" not in msg, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


# --- good input -----------------------------------------------------------------------------

def test_good_tables_read(tmp_path, model):
    s_path = write(survey_table(), tmp_path, "survey.ecsv")
    d_path = write(detection_table(), tmp_path, "det.ecsv")
    s = read_survey(s_path, model)
    d, host = read_detections(d_path, s["id"])
    np.testing.assert_array_equal(host, [0, 2, 3])
    np.testing.assert_allclose(s["sigma_m"], [30.0, 30.0, 31.0, 45.0, 120.0])
    np.testing.assert_allclose(d["mass"], [2.0, 15.0, 10.0])
    assert d["nodes_resolved"].dtype == bool and not d["nodes_resolved"].any()


def test_units_are_converted(tmp_path, model):
    """A convertible unit is accepted and converted (distance in ly, masses in solMass)."""
    t = survey_table()
    t["distance"] = t["distance"].to(u.lyr)
    s = read_survey(write(t, tmp_path, "s.ecsv"), model)
    np.testing.assert_allclose(s["distance"], [10.0, 20.0, 35.0, 50.0, 80.0], rtol=1e-12)
    d = detection_table()
    d["mass"] = d["mass"].to(u.M_sun)
    cols, _ = read_detections(write(d, tmp_path, "d.ecsv"), s["id"])
    np.testing.assert_allclose(cols["mass"], [2.0, 15.0, 10.0], rtol=1e-12)


# --- bad survey -----------------------------------------------------------------------------

def test_missing_column(tmp_path, model):
    t = survey_table()
    del t["m1"]
    p = write(t, tmp_path, "s.ecsv")
    refused(lambda: read_survey(p, model), str(p), "missing column", "'m1'")


def test_missing_sigma_m_and_gmag(tmp_path, model):
    t = survey_table()
    del t["sigma_m"], t["gmag"]
    p = write(t, tmp_path, "s.ecsv")
    refused(lambda: read_survey(p, model), str(p), "'sigma_m'", "'gmag'")


def test_missing_unit(tmp_path, model):
    t = survey_table()
    t["distance"] = t["distance"].value  # a plain column: no unit
    p = write(t, tmp_path, "s.ecsv")
    refused(lambda: read_survey(p, model), str(p), "'distance'", "no unit")


def test_wrong_unit(tmp_path, model):
    t = survey_table()
    t["p_bin"] = t["p_bin"].value * u.kg
    p = write(t, tmp_path, "s.ecsv")
    refused(lambda: read_survey(p, model), str(p), "'p_bin'", "kg", "d")


@pytest.mark.parametrize(("column", "row", "value"), [
    ("distance", 3, np.nan),
    ("distance", 5, -10.0),
    ("m1", 2, -1.0),
    ("m2", 4, 0.0),
    ("p_bin", 4, -5.0),
    ("sigma_m", 1, np.nan),
])
def test_bad_survey_values(tmp_path, model, column, row, value):
    t = survey_table()
    vals = t[column].value.copy()
    vals[row - 1] = value
    t[column] = vals * t[column].unit
    p = write(t, tmp_path, "s.ecsv")
    refused(lambda: read_survey(p, model), str(p), f"row {row}", f"'{column}'")


def test_duplicate_survey_ids(tmp_path, model):
    t = survey_table()
    t["id"][3] = "A"
    p = write(t, tmp_path, "s.ecsv")
    msg = refused(lambda: read_survey(p, model), str(p), "row 4", "'id'", "duplicate")
    assert "row 1" in msg  # where the first copy is


def test_empty_survey(tmp_path, model):
    p = write(survey_table()[:0], tmp_path, "s.ecsv")
    refused(lambda: read_survey(p, model), str(p), "no rows")


def test_missing_file(tmp_path, model):
    p = tmp_path / "nope.ecsv"
    refused(lambda: read_survey(p, model), str(p), "not found")


# --- bad detections -------------------------------------------------------------------------

@pytest.fixture()
def survey_ids(tmp_path, model):
    return read_survey(write(survey_table(), tmp_path, "survey.ecsv"), model)["id"]


def test_host_not_in_survey(tmp_path, survey_ids):
    t = detection_table()
    t["host_id"][1] = "Z"
    p = write(t, tmp_path, "d.ecsv")
    refused(lambda: read_detections(p, survey_ids), str(p), "row 2", "'host_id'", "'Z'")


def test_duplicate_detection_ids(tmp_path, survey_ids):
    t = detection_table()
    t["id"][2] = "p1"
    p = write(t, tmp_path, "d.ecsv")
    refused(lambda: read_detections(p, survey_ids), str(p), "row 3", "'id'", "duplicate")


@pytest.mark.parametrize(("column", "row", "value"), [
    ("mass", 2, -5.0),
    ("mass", 1, np.nan),
    ("period", 3, -1.0),
    ("mass_err", 1, 0.0),
    ("inc_planet", 2, np.nan),
])
def test_bad_detection_values(tmp_path, survey_ids, column, row, value):
    t = detection_table()
    vals = t[column].value.copy()
    vals[row - 1] = value
    t[column] = vals * t[column].unit
    p = write(t, tmp_path, "d.ecsv")
    refused(lambda: read_detections(p, survey_ids), str(p), f"row {row}", f"'{column}'")


def test_detection_missing_unit_and_column(tmp_path, survey_ids):
    t = detection_table()
    t["mass"] = t["mass"].value
    p = write(t, tmp_path, "d.ecsv")
    refused(lambda: read_detections(p, survey_ids), str(p), "'mass'", "no unit")
    t = detection_table()
    del t["nodes_resolved"]
    p = write(t, tmp_path, "d2.ecsv")
    refused(lambda: read_detections(p, survey_ids), str(p), "'nodes_resolved'")


# --- Φ given directly -----------------------------------------------------------------------

def test_phi_columns_instead_of_angles(tmp_path, model):
    s = read_survey(write(survey_table(), tmp_path, "survey.ecsv"), model)
    t = detection_table()
    for k in ("inc_bin", "inc_bin_err", "node_bin", "inc_planet", "inc_planet_err",
              "node_planet", "nodes_resolved"):
        del t[k]
    t["phi"] = [4.0, 12.0, 30.0] * u.deg
    t["phi_err"] = [5.0, 4.0, 3.0] * u.deg
    cols, host = read_detections(write(t, tmp_path, "d.ecsv"), s["id"])
    data = prepare_data(survey_arrays(s), host, cols, model)
    det = data.detections
    np.testing.assert_allclose(det.phi1, np.deg2rad([4.0, 12.0, 30.0]), rtol=1e-14)
    np.testing.assert_allclose(det.phi2, det.phi1)
    np.testing.assert_array_equal(det.ambiguous, 0.0)
    np.testing.assert_allclose(det.phi_err_deg, [5.0, 4.0, 3.0])
    # the Φ term is then the single candidate's density
    got = np.asarray(log_phi_term(det, 10.0, 0.0))
    want = np.asarray(log_measured_normal_density(jnp.deg2rad(jnp.array([4.0, 12.0, 30.0])),
                                                  10.0, jnp.array([5.0, 4.0, 3.0])))
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # a bad phi_err is refused like any column
    t["phi_err"] = [5.0, -1.0, 3.0] * u.deg
    p = write(t, tmp_path, "d_bad.ecsv")
    refused(lambda: read_detections(p, s["id"]), str(p), "row 2", "'phi_err'")


# --- FITS -----------------------------------------------------------------------------------

def test_fits_survey_round_trip(tmp_path, model):
    """Every numeric survey column survives ECSV → FITS → read (1e-12 relative)."""
    a = read_survey(write(survey_table(), tmp_path, "s.ecsv"), model)
    b = read_survey(write(survey_table(), tmp_path, "s.fits"), model)
    assert len(b["id"]) == len(a["id"])
    for k in ("distance", "m1", "m2", "p_bin", "sigma_m", "gmag", "n_meas"):
        np.testing.assert_allclose(b[k], a[k], rtol=1e-12, err_msg=k)


def test_fits_detections_in_solar_masses(tmp_path, model):
    """FITS has no unit for Jupiter masses; an all-FITS catalogue with masses in solMass is
    read, converted (1e-12 relative) and its hosts found."""
    s = read_survey(write(survey_table(), tmp_path, "s.fits"), model)
    t = detection_table()
    for k in ("mass", "mass_err"):
        t[k] = t[k].to(u.M_sun)
    cols, host = read_detections(write(t, tmp_path, "d.fits"), s["id"])
    np.testing.assert_allclose(cols["mass"], [2.0, 15.0, 10.0], rtol=1e-12)
    np.testing.assert_array_equal(host, [0, 2, 3])
    assert cols["nodes_resolved"].dtype == bool


def test_fits_ids_are_text(tmp_path, model):
    """FITS returns text columns as bytes: ids must still read as 'A', not "b'A'", so that a
    FITS detection list matches an ECSV survey."""
    s_fits = read_survey(write(survey_table(), tmp_path, "s.fits"), model)
    assert list(s_fits["id"]) == ["A", "B", "C", "D", "E"]
    s_ecsv = read_survey(write(survey_table(), tmp_path, "s.ecsv"), model)
    t = detection_table()
    for k in ("mass", "mass_err"):
        t[k] = t[k].to(u.M_sun)
    _, host = read_detections(write(t, tmp_path, "d.fits"), s_ecsv["id"])
    np.testing.assert_array_equal(host, [0, 2, 3])


def test_fits_detections_round_trip(tmp_path, model):
    """Detections in M_J written to FITS by gaiacbp.io.write_table (which must store the
    masses in a unit FITS knows) read back equal (1e-12 relative), hosts included."""
    ids = read_survey(write(survey_table(), tmp_path, "s.ecsv"), model)["id"]
    a, host_a = read_detections(write(detection_table(), tmp_path, "d.ecsv"), ids)
    b, host_b = read_detections(write(detection_table(), tmp_path, "d.fits"), ids)
    np.testing.assert_array_equal(host_b, host_a)
    np.testing.assert_array_equal(b["nodes_resolved"], a["nodes_resolved"])
    for k in ("mass", "mass_err", "period", "inc_planet", "node_planet"):
        np.testing.assert_allclose(b[k], a[k], rtol=1e-12, err_msg=k)


def test_fits_detections_with_jupiter_mass_tunit(tmp_path, model):
    """A FITS file written by another tool with TUNIT = 'jupiterMass' (astropy's generic
    spelling, not a FITS unit) is read with its masses in M_J."""
    ids = read_survey(write(survey_table(), tmp_path, "s.fits"), model)["id"]
    t = detection_table()
    hdu_cols = []
    for name in t.colnames:
        col = t[name]
        unit = getattr(col, "unit", None)
        vals = np.asarray(getattr(col, "value", col))
        if vals.dtype.kind in "US":
            hdu_cols.append(fits.Column(name=name, format="8A", array=vals))
        elif vals.dtype == bool:
            hdu_cols.append(fits.Column(name=name, format="L", array=vals))
        else:
            hdu_cols.append(fits.Column(name=name, format="D", array=vals.astype(float),
                                        unit=None if unit is None else unit.to_string()))
    path = tmp_path / "d.fits"
    fits.BinTableHDU.from_columns(hdu_cols).writeto(path)
    cols, _ = read_detections(path, ids)
    np.testing.assert_allclose(cols["mass"], [2.0, 15.0, 10.0], rtol=1e-12)


# --- σ_m from G -----------------------------------------------------------------------------

def sigma_paper2015(g, vi=None):
    """Sahlmann et al. (2015) σ_m [µas] written out (precision.py docstring): z = max(10^-1.2,
    10^{0.4 (G − 15)}), σ = 4.2396 sqrt(9.3 + 658.1 z + 4.568 z²) c(V−I)."""
    z = np.maximum(10 ** (0.4 * (12 - 15)), 10 ** (0.4 * (np.asarray(g) - 15)))
    c = 1.0 if vi is None else 0.986 + 0.014 * np.asarray(vi)
    return 4.2396 * np.sqrt(9.3 + 658.1 * z + 4.568 * z**2) * c


def test_sigma_m_from_gmag_ecsv(tmp_path, model):
    """No σ_m column: σ_m from G by the model's precision model (1e-12 relative); with a
    ``vi`` column the colour term applies; ``gaia.precision_scale`` multiplies it."""
    t = survey_table()
    del t["sigma_m"]
    s = read_survey(write(t, tmp_path, "s.ecsv"), model)
    g = t["gmag"].value
    np.testing.assert_allclose(s["sigma_m"], sigma_paper2015(g), rtol=1e-12)
    assert s["sigma_m"][0] == pytest.approx(30.23, abs=0.01)  # the bright floor
    t["vi"] = [0.5, 0.8, 1.0, 1.5, 2.0] * u.mag
    s = read_survey(write(t, tmp_path, "s_vi.ecsv"), model)
    np.testing.assert_allclose(s["sigma_m"], sigma_paper2015(g, t["vi"].value), rtol=1e-12)
    scaled = load_model(MODEL_PATH, ["gaia.precision_scale=1.2"])
    s = read_survey(write(t, tmp_path, "s_vi.ecsv"), scaled)
    np.testing.assert_allclose(s["sigma_m"], 1.2 * sigma_paper2015(g, t["vi"].value),
                               rtol=1e-12)


def test_sigma_m_from_gmag_csv(tmp_path, model):
    """A CSV survey (no units: columns in the declared units, as gaiacbp.io documents) with
    G but no σ_m: σ_m from the precision model."""
    t = survey_table()
    del t["sigma_m"]
    s = read_survey(write(t, tmp_path, "s.csv"), model)
    np.testing.assert_allclose(s["sigma_m"], sigma_paper2015(t["gmag"].value), rtol=1e-12)
    np.testing.assert_allclose(s["distance"], [10.0, 20.0, 35.0, 50.0, 80.0])


# --- booleans mean the same in every format ---------------------------------------------------

@pytest.mark.parametrize("resolved", [[False, True, False], [True, True, True]])
def test_nodes_resolved_reads_the_same_from_csv_as_from_ecsv(tmp_path, model, resolved):
    """CSV has no boolean type: astropy reads ``False`` as the text "False", which NumPy would
    turn into True. The catalogue reads what was written, in every format."""
    ids = read_survey(write(survey_table(), tmp_path, "survey.ecsv"), model)["id"]
    t = detection_table()
    t["nodes_resolved"] = resolved
    got = {}
    for ext in ("ecsv", "csv", "fits"):
        cols, _ = read_detections(write(t, tmp_path, f"d.{ext}"), ids)
        got[ext] = cols["nodes_resolved"]
    for ext, v in got.items():
        assert v.dtype == bool and v.tolist() == resolved, (ext, v)


@pytest.mark.parametrize("cells, expected", [
    (["True", "false", "1", " 0 "], [True, False, True, False]),
    ([1, 0, 1, 1], [True, False, True, True]),
    ([True, False, False, True], [True, False, False, True]),
])
def test_bool_column_spellings(cells, expected):
    t = QTable({"flag": cells})
    assert bool_column(t, "flag", "t.csv").tolist() == expected


@pytest.mark.parametrize("cells, needle", [
    (["True", "yes"], "row 2, column 'flag': 'yes'"),
    ([0, 2], "row 2, column 'flag'"),
    (["False", ""], "row 2, column 'flag'"),
])
def test_bool_column_refuses_what_is_not_a_boolean(cells, needle):
    refused(lambda: bool_column(QTable({"flag": cells}), "flag", "t.csv"), "t.csv", needle)
