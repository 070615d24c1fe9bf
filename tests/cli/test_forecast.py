"""``gaiacbp forecast`` (gaiacbp.cli.main): JSON, ECSV and plot outputs, overrides, and the one-line
``gaiacbp: error:`` exit-2 contract for bad input with nothing written."""

import contextlib
import io
import json
from pathlib import Path

import pytest

from gaiacbp.cli.main import EXIT_USAGE, main
from gaiacbp.config import models_dir

SHELL_KEYS = {"shell_in_pc", "shell_out_pc", "n_star", "n_bin_acc", "n_planet", "r_det_mean",
              "n_detected", "r_resolved", "r_snr100"}
TOP_KEYS = {"shells", "total_detected", "total_detected_mc_err", "cumulative_detected",
            "n_bin_acc_total", "n_planet_total"}


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def fiducial(tmp_path_factory):
    """One fiducial run writing JSON to stdout and the ECSV table (the compile is shared)."""
    path = tmp_path_factory.mktemp("forecast") / "x.ecsv"
    rc, out, err = run_cli(["forecast", "--json", "--out", str(path)])
    assert rc == 0, err
    return json.loads(out), path


@pytest.fixture(scope="module")
def half_rate():
    rc, out, err = run_cli(["forecast", "--json", "--set", "planets.occurrence=0.05"])
    assert rc == 0, err
    return json.loads(out)


# --- outputs ------------------------------------------------------------------------------

def test_json_keys(fiducial):
    data, _ = fiducial
    assert set(data) == TOP_KEYS
    assert len(data["shells"]) == 40
    for row in data["shells"]:
        assert set(row) == SHELL_KEYS
        assert all(isinstance(v, float) for v in row.values())
    assert list(data["cumulative_detected"]) == ["50", "100", "150", "200"]
    assert data["shells"][0]["shell_in_pc"] == 0.0 and data["shells"][-1]["shell_out_pc"] == 200
    # the totals are the sums of the shells
    assert data["total_detected"] == pytest.approx(
        sum(r["n_detected"] for r in data["shells"]), rel=1e-12)
    assert data["n_bin_acc_total"] == pytest.approx(
        sum(r["n_bin_acc"] for r in data["shells"]), rel=1e-12)
    assert data["n_planet_total"] == pytest.approx(
        sum(r["n_planet"] for r in data["shells"]), rel=1e-12)
    assert data["cumulative_detected"]["200"] == pytest.approx(data["total_detected"], rel=1e-12)
    # the paper's 516 (5%, as in test_forecast)
    assert data["total_detected"] == pytest.approx(516, rel=0.05)
    assert 0 < data["total_detected_mc_err"] < 0.01 * data["total_detected"]


def test_ecsv_with_units(fiducial):
    import astropy.units as u
    from astropy.table import QTable

    data, path = fiducial
    t = QTable.read(path, format="ascii.ecsv")
    assert len(t) == 40
    assert t["shell_in"].unit == u.pc and t["shell_out"].unit == u.pc
    assert t["shell_out"][-1] == 200 * u.pc
    for key in ("n_star", "n_bin_acc", "n_planet", "r_det_mean", "n_detected", "r_resolved",
                "r_snr100"):
        assert [float(x) for x in t[key]] == pytest.approx(
            [r[key] for r in data["shells"]], rel=1e-12), key
    assert t.meta["total_detected"] == pytest.approx(data["total_detected"], rel=1e-12)


def test_set_occurrence_halves_total(fiducial, half_rate):
    data, _ = fiducial
    assert half_rate["total_detected"] == pytest.approx(0.5 * data["total_detected"], rel=1e-12)
    assert half_rate["n_planet_total"] == pytest.approx(0.5 * data["n_planet_total"], rel=1e-12)
    assert half_rate["n_bin_acc_total"] == pytest.approx(data["n_bin_acc_total"], rel=1e-12)


def test_plots(tmp_path):
    out = tmp_path / "figs"
    rc, stdout, err = run_cli(["forecast", "--plots", str(out)])
    assert rc == 0, err
    for name in ("forecast_mass.png", "forecast_period.png", "mass_function.png"):
        f = out / name
        assert f.is_file() and f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "total:" in stdout  # the text table is printed when --json is not given


def test_text_output_and_seed(fiducial):
    data, _ = fiducial
    rc, out, _ = run_cli(["forecast", "--json", "--seed", "0"])
    assert rc == 0 and json.loads(out)["total_detected"] == data["total_detected"]


# --- bad input ----------------------------------------------------------------------------------

def _bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[planets\noccurrence = 0.1\n")
    orphan = tmp_path / "orphan.toml"
    orphan.write_text('extends = "missing.toml"\n[planets]\noccurrence = 0.2\n')
    return {"bad": bad, "orphan": orphan}


BAD = [
    # (argv after "forecast", strings the message must contain)
    (["--set", "planets.occurence=0.05"], ["planets.occurence", "did you mean",
                                           "planets.occurrence"]),
    (["--set", "planets.occurrence=abc"], ["planets.occurrence", "expected a number"]),
    (["--set", "planets.occurrence=-0.1"], ["planets.occurrence", "[0, 1]"]),
    (["--set", "planets.mass_max_mj=0.2"], ["planets.mass_max_mj", "planets.mass_min_mj"]),
    (["--set", "gaia.snr_threshold=0"], ["gaia.snr_threshold", "> 0"]),
    (["--set", "planets.occurrence"], ["planets.occurrence", "section.key=value"]),
    (["--model", "{bad}"], ["{bad}", "not valid TOML"]),
    (["--model", "{orphan}"], ["{orphan}", "missing.toml"]),
    (["--model", "{tmp}/nope.toml"], ["nope.toml", "not found"]),
    # work that would not fit in memory is refused up front, naming the setting (a ~1.5 TiB
    # allocation used to escape as a traceback)
    (["--set", "forecast.r_max_pc=1e9"], ["forecast.r_max_pc = 1e+09", "2e+08 shells",
                                          "TiB of memory", "this machine's"]),
    (["--set", "forecast.n_binaries=100000000000"], ["forecast.n_binaries = 100000000000",
                                                     "of memory"]),
]


@pytest.mark.parametrize("args, needles", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input(tmp_path, capsys, args, needles):
    files = _bad_files(tmp_path)
    fmt = {"bad": files["bad"], "orphan": files["orphan"], "tmp": tmp_path}
    out_path = tmp_path / "x.ecsv"
    plots = tmp_path / "plots"
    argv = ["forecast", *(a.format(**fmt) for a in args), "--json", "--out", str(out_path),
            "--plots", str(plots)]
    rc = main(argv)
    cap = capsys.readouterr()
    assert rc == EXIT_USAGE == 2
    lines = cap.err.splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("gaiacbp: error:")
    for n in needles:
        assert n.format(**fmt) in lines[0], (n, lines[0])
    assert cap.out == ""
    assert not out_path.exists() and not plots.exists()


def test_bad_out_suffix(tmp_path, capsys):
    out_path = tmp_path / "x.txt"
    assert main(["forecast", "--out", str(out_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gaiacbp: error:") and "x.txt" in err and len(err.splitlines()) == 1
    assert not out_path.exists()


@pytest.mark.parametrize("where", ["under_a_file", "proc"])
@pytest.mark.parametrize("flag, name", [("--out", "x.ecsv"), ("--plots", "figures")])
def test_unwritable_output(tmp_path, capsys, where, flag, name):
    """An output that cannot be written is refused before the forecast runs: beneath a file,
    or in /proc (where even root cannot create anything)."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    if where == "proc":
        if not Path("/proc/self").is_dir():
            pytest.skip("needs Linux /proc")
        target = Path("/proc") / "gaiacbp-test" / name
    else:
        target = blocker / name
    assert main(["forecast", flag, str(target)]) == EXIT_USAGE
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaiacbp: error:"), cap.err
    assert str(target) in lines[0] and "cannot write" in lines[0]
    assert cap.out == ""
    assert not target.exists() and sorted(tmp_path.iterdir()) == [blocker]


def test_variant_model_file(fiducial):
    data, _ = fiducial
    rc, out, err = run_cli(["forecast", "--json", "--model",
                            str(models_dir() / "variants" / "rate-5pct.toml")])
    assert rc == 0, err
    assert json.loads(out)["total_detected"] == pytest.approx(0.5 * data["total_detected"],
                                                               rel=1e-12)
