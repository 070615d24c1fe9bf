"""Helpers shared by the command groups: the parser class, JSON output, argument checks, and
the JAX set-up of the command line (float64, the persistent compilation cache)."""


import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

EXIT_USAGE = 2


class UsageError(Exception):
    """Raised by the argument parser instead of printing a multi-line usage message."""


class Parser(argparse.ArgumentParser):
    def error(self, message):
        # main() prints the "gaiacbp: error: " prefix; a subcommand's parser names itself
        command = self.prog.removeprefix("gaiacbp").strip()
        raise UsageError(f"{command}: {message}" if command else message)


JAX_CACHE_ENV = "GAIACBP_JAX_CACHE"
_CACHE_OFF = ("0", "off", "false", "no")


def jax_cache_dir(environ=os.environ) -> Path | None:
    """Where the command line keeps JAX's persistent compilation cache, or None (off).

    ``GAIACBP_JAX_CACHE=0`` (or ``off``) switches it off, ``GAIACBP_JAX_CACHE=/some/dir`` moves
    it; by default it is ``$XDG_CACHE_HOME/gaiacbp/jax``, i.e. ``~/.cache/gaiacbp/jax``.
    """
    value = environ.get(JAX_CACHE_ENV, "").strip()
    if value.lower() in _CACHE_OFF:
        return None
    if value and value.lower() not in ("1", "on", "true", "yes"):
        return Path(value).expanduser()
    base = environ.get("XDG_CACHE_HOME", "").strip() or Path.home() / ".cache"
    return Path(base).expanduser() / "gaiacbp" / "jax"


def enable_x64():
    """Float64, and JAX's persistent compilation cache (:func:`jax_cache_dir`): a repeated
    command loads its compiled XLA programs from disk instead of compiling them again. A cache
    directory that the user configured for JAX itself (``JAX_COMPILATION_CACHE_DIR``) is kept;
    one that cannot be created leaves the cache off."""
    import jax

    jax.config.update("jax_enable_x64", True)
    path = jax_cache_dir()
    if path is None or jax.config.jax_compilation_cache_dir:
        return
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", str(path))
    # every program: the forecast's and the fit's are many small ones (0.01-1 s each)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def print_rows(rows: list[tuple[str, object]]) -> None:
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        if isinstance(v, float | np.floating):
            v = f"{v:.6g}"
        print(f"{k:<{width}}  {v}")


def to_jsonable(x):
    """Plain Python numbers and lists; non-finite floats as None (:func:`gaiacbp.io.jsonable`)."""
    from gaiacbp.io import jsonable

    return jsonable(x)


def dump(obj) -> None:
    """``--json`` output: strictly valid JSON (no ``Infinity``/``NaN``; those become null)."""
    from gaiacbp.io import dumps_json

    print(dumps_json(obj, indent=2))


def check_writable(path: str | Path, *, folder: bool = False) -> None:
    """Refuse an output that cannot be written, before any work is done.

    The nearest existing folder above ``path`` (``path`` itself for a ``folder``) must be a
    folder in which an entry can be created. That is probed by creating and removing an empty
    temporary folder there: permission bits do not tell (root may write anywhere they allow,
    yet not in ``/proc`` or on a read-only file system).
    """
    from gaiacbp.io import InputError

    p = Path(path)
    if folder and p.exists() and not p.is_dir():
        raise InputError(f"{p}: exists and is not a folder")
    if not folder and p.is_dir():
        raise InputError(f"{p}: is a folder; expected a file name")
    base = (p if folder else p.parent).absolute()
    while not base.exists():
        base = base.parent
    if not base.is_dir():
        raise InputError(f"{p}: cannot write there: {base} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".gaiacbp-probe-", dir=base))
    except OSError as exc:
        raise InputError(f"{p}: cannot write there: nothing can be created in {base} "
                         f"({exc.strerror or exc})") from None


def check_out(path: str | None, suffixes: tuple[str, ...]) -> None:
    """Refuse an output path with the wrong suffix, or one that cannot be written, before any
    work is done."""
    if path is None:
        return
    if Path(path).suffix.lower() not in suffixes:
        from gaiacbp.io import InputError

        raise InputError(f"{path}: expected a file ending in {' or '.join(suffixes)}")
    check_writable(path)


def add_precision(parser) -> None:
    """The ``--precision`` option (the σ_m(G) model) of every command that takes one."""
    from gaiacbp.physics.precision import PRECISION_MODELS

    parser.add_argument("--precision", default="paper2015", choices=list(PRECISION_MODELS),
                        help="sigma_m(G) model (default paper2015)")


def probability(text):
    """An argument that is a probability in (0, 1) (a false-alarm probability: 0 and 1 are not
    thresholds), for every option that takes one."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if not 0.0 < v < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a probability in (0, 1)")
    return v


def cluster_options(p) -> None:
    """Where a campaign runs (a local cluster or a running scheduler), and ``--json``."""
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=positive_int,
                   help="local cluster size (default: one worker per core)")
    p.add_argument("--json", action="store_true",
                   help="print the result as JSON (non-finite numbers as null)")


def check_cluster(args, command: str) -> None:
    if args.scheduler and args.workers:
        raise UsageError(f"{command}: --workers sizes the local cluster; with --scheduler the "
                         "cluster's own workers run the campaign")


def positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer > 0")
    return v
