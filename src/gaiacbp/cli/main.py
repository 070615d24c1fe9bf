"""The ``gaiacbp`` command line.

Commands: ``system``, ``binary``, ``limits`` (per-system calculators), ``forecast`` (the
paper's yield forecast), ``mock``, ``fit`` and ``prior-predictive`` (population inference),
``sbc`` (calibration campaigns on Dask), ``epochs simulate`` and ``epochs fit`` (epoch
astrometry), ``search`` (DR4 epoch files → the survey and detections that ``fit`` takes).
Every command takes ``--json`` (strict JSON: non-finite numbers as null). Bad input gives a
one-line ``gaiacbp: error: ...`` on stderr and exit status 2, with nothing written: outputs
that cannot be written and work that would not fit in memory are refused before anything is
computed.

The command line (not the library) runs JAX in float64 with its persistent compilation cache
in ``$XDG_CACHE_HOME/gaiacbp/jax``; ``GAIACBP_JAX_CACHE=0`` switches the cache off,
``GAIACBP_JAX_CACHE=DIR`` moves it (:func:`gaiacbp.cli._common.jax_cache_dir`).
"""

import argparse
import sys

from . import campaigns, epochs, forward, inference, search
from ._common import EXIT_USAGE, Parser, UsageError, enable_x64

__all__ = ["EXIT_USAGE", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="gaiacbp", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", parser_class=Parser, required=True)
    forward.add_commands(sub)
    inference.add_commands(sub)
    campaigns.add_commands(sub)
    epochs.add_commands(sub)
    search.add_commands(sub)
    return p


def main(argv=None) -> int:
    import warnings

    from gaiacbp.config import ConfigError
    from gaiacbp.io import InputError, InputWarning

    def show(message, category, *args, **kwargs):
        if issubclass(category, InputWarning):
            print(f"gaiacbp: warning: {message}", file=sys.stderr)
        else:
            default_show(message, category, *args, **kwargs)

    default_show = warnings.showwarning
    warnings.showwarning = show
    try:
        args = build_parser().parse_args(argv)
        enable_x64()
        return args.func(args)
    except (UsageError, ConfigError, InputError) as exc:
        print(f"gaiacbp: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:  # physics-level validation (unknown mission, ...)
        print(f"gaiacbp: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # an output the up-front checks could not foresee (disk full, ...)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"gaiacbp: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        warnings.showwarning = default_show


if __name__ == "__main__":
    sys.exit(main())
