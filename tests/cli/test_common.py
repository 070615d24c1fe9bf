"""What every command shares (gaiacbp.cli._common, gaiacbp.cli.main): the one-line error
prefix, strictly valid JSON output, the up-front check that an output can be written, and JAX's
persistent compilation cache (where it lives, how it is switched off, that it is used)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaiacbp.cli._common import JAX_CACHE_ENV, check_writable, dump, jax_cache_dir
from gaiacbp.cli.main import EXIT_USAGE, main
from gaiacbp.io import InputError, dumps_json

BINARY = ["binary", "--m1", "0.6897", "--m2", "0.2026", "--p-bin", "41.1", "--distance", "61",
          "--flux-ratio", "0.0155", "--n-meas", "89", "--sigma-m", "30", "--json"]


def _strict(text: str):
    """json.loads that refuses Infinity/NaN, as strict readers (JavaScript, jq) do."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


# --- error prefix ---------------------------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["foo"], "invalid choice: 'foo'"),
    (["forecast", "--seed", "x"], "forecast: argument --seed"),
    (["fit"], "fit: the following arguments are required"),
])
def test_usage_error_prefix_once(capsys, argv, needle):
    assert main(argv) == EXIT_USAGE
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaiacbp: error: "), err
    assert lines[0].count("gaiacbp") == 1 and lines[0].count("error:") == 1, lines[0]
    assert needle in lines[0]
    assert out == ""


# --- JSON -----------------------------------------------------------------------------------

def test_dumps_json_non_finite_is_null():
    text = dumps_json({"a": math.inf, "b": np.float64(-np.inf), "c": [1.5, np.nan],
                       "d": np.arange(2), "e": np.bool_(True)})
    assert _strict(text) == {"a": None, "b": None, "c": [1.5, None], "d": [0, 1], "e": True}


def test_dumps_json_refuses_what_it_cannot_convert():
    class Weird(float):  # a float subclass json would write as Infinity: converted as well
        pass

    assert _strict(dumps_json([Weird("inf")])) == [None]
    with pytest.raises(TypeError):
        dumps_json({"x": object()})


def test_dump_is_strict(capsys):
    dump({"slope": math.inf, "n": np.int64(3)})
    assert _strict(capsys.readouterr().out) == {"slope": None, "n": 3}


# --- outputs that cannot be written ------------------------------------------------------------

def test_check_writable_under_a_file(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_writable(blocker / "sub" / "x.png")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_writable(blocker, folder=True)
    with pytest.raises(InputError, match="is a folder"):
        check_writable(tmp_path)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_check_writable_proc():
    with pytest.raises(InputError, match="nothing can be created in /proc"):
        check_writable("/proc/gaiacbp-test/out", folder=True)


def test_check_writable_leaves_nothing(tmp_path):
    check_writable(tmp_path / "a" / "b" / "x.png")
    check_writable(tmp_path / "new", folder=True)
    assert list(tmp_path.iterdir()) == []


# --- JAX's persistent compilation cache -------------------------------------------------------

def test_cache_dir_resolution(tmp_path):
    xdg = str(tmp_path / "xdg")
    assert jax_cache_dir({"XDG_CACHE_HOME": xdg}) == Path(xdg) / "gaiacbp" / "jax"
    assert jax_cache_dir({}) == Path.home() / ".cache" / "gaiacbp" / "jax"
    for off in ("0", "off", "OFF", "false", "no"):
        assert jax_cache_dir({JAX_CACHE_ENV: off, "XDG_CACHE_HOME": xdg}) is None
    assert jax_cache_dir({JAX_CACHE_ENV: str(tmp_path / "c")}) == tmp_path / "c"
    on = jax_cache_dir({JAX_CACHE_ENV: "1", "XDG_CACHE_HOME": xdg})
    assert on == Path(xdg) / "gaiacbp" / "jax"


def test_tests_do_not_use_the_users_cache():
    assert jax_cache_dir() is None  # conftest.py switches it off


def _run(env_extra: dict, tmp_path) -> str:
    env = {k: v for k, v in os.environ.items()
           if k not in (JAX_CACHE_ENV, "XDG_CACHE_HOME", "JAX_COMPILATION_CACHE_DIR")}
    env["HOME"] = str(tmp_path / "home")  # never the user's ~/.cache
    env.update(env_extra)
    proc = subprocess.run([sys.executable, "-m", "gaiacbp.cli.main", *BINARY], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_cache_written_and_reused(tmp_path):
    """A command fills the cache folder; a second run reads it and prints the same numbers.
    ``GAIACBP_JAX_CACHE=0`` writes nothing, anywhere."""
    xdg = tmp_path / "xdg"
    first = _run({"XDG_CACHE_HOME": str(xdg)}, tmp_path)
    files = sorted((xdg / "gaiacbp" / "jax").iterdir())
    assert files, "no compiled program was cached"
    assert _run({"XDG_CACHE_HOME": str(xdg)}, tmp_path) == first
    assert _strict(first)["snr"] > 0

    moved = tmp_path / "elsewhere"
    _run({JAX_CACHE_ENV: str(moved)}, tmp_path)
    assert any(moved.iterdir())

    off = tmp_path / "off"
    assert _run({JAX_CACHE_ENV: "0", "XDG_CACHE_HOME": str(off)}, tmp_path) == first
    assert not off.exists() and not (tmp_path / "home").exists()
