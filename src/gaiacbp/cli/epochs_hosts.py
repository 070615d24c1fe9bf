"""What ``gaiacbp epochs fit`` is told of the hosts and the fits: masses (``--m1``/``--m2`` or a
``--hosts`` table), parallax priors, sources a hosts table lacks, and the cascade's settings —
all checked before any data are read."""

import numpy as np

from gaiacbp.survey.hosts import STELLAR_MASS_MSUN, check_stellar_mass


def source_ids(table, where: str, required: bool) -> np.ndarray | None:
    """The ``source_id`` column as int64 (:func:`gaiacbp.io.int_column`), each id once."""
    from gaiacbp.io import check_unique, int_column

    ids = int_column(table, "source_id", where, required=required)
    if ids is not None:
        check_unique(ids, "source_id", where)
    return ids


def host_options(args) -> dict:
    """What the options say of the hosts, checked before any data are read: ``masses`` —
    None, a pair (m1, m2) for every source [Msun] or {source_id: (m1, m2)} from ``--hosts`` —
    and ``parallax`` — None, (μ, σ) for every source [mas] (``--parallax-prior``) or
    {source_id: (μ, σ)} from the hosts table's optional ``parallax_prior_mas`` and
    ``parallax_prior_err_mas``."""
    from gaiacbp.io import Column, InputError, read_columns

    out = {"masses": None, "parallax": None}
    if args.parallax_prior is not None:
        mu, sd = args.parallax_prior
        if not (np.isfinite(mu) and np.isfinite(sd) and sd > 0):
            raise InputError(f"--parallax-prior {mu:g} {sd:g}: expected a parallax and an "
                             f"error > 0 [mas]")
        out["parallax"] = (mu, sd)
    if args.hosts is not None:
        if args.m1 is not None or args.m2 is not None:
            raise InputError("give either --m1/--m2 or --hosts, not both")
        spec = [Column("m1", "solMass", positive=True), Column("m2", "solMass", nonneg=True),
                Column("parallax_prior_mas", "mas", required=False),
                Column("parallax_prior_err_mas", "mas", required=False, positive=True)]
        table, cols = read_columns(args.hosts, spec)
        ids = source_ids(table, str(args.hosts), required=True)
        for name in ("m1", "m2"):
            check_stellar_mass(cols[name], f"{args.hosts}: column {name!r}", rows=True)
        out["masses"] = {int(s): (cols["m1"][k], cols["m2"][k]) for k, s in enumerate(ids)}
        if ("parallax_prior_mas" in cols) != ("parallax_prior_err_mas" in cols):
            raise InputError(f"{args.hosts}: give the columns 'parallax_prior_mas' and "
                             f"'parallax_prior_err_mas' together")
        if "parallax_prior_mas" in cols:
            if out["parallax"] is not None:
                raise InputError("give either --parallax-prior or the hosts table's "
                                 "parallax_prior_mas, not both")
            out["parallax"] = {int(s): (cols["parallax_prior_mas"][k],
                                        cols["parallax_prior_err_mas"][k])
                               for k, s in enumerate(ids)}
        return out
    if (args.m1 is None) != (args.m2 is None):
        raise InputError("give --m1 and --m2 together (--m2 0 for a single star)")
    if args.m1 is None:
        return out
    if not (np.isfinite(args.m1) and args.m1 > 0):
        raise InputError(f"--m1 {args.m1:g}: expected a mass > 0 [Msun]")
    if not (np.isfinite(args.m2) and args.m2 >= 0):
        raise InputError(f"--m2 {args.m2:g}: expected a mass >= 0 [Msun] (0: a single star)")
    check_stellar_mass([args.m1], "--m1")
    check_stellar_mass([args.m2], "--m2")
    out["masses"] = (args.m1, args.m2)
    return out


def per_source(option, source_ids) -> tuple[np.ndarray, np.ndarray]:
    """A pair per source from an option of :func:`host_options` (None, one pair for all, or
    {source_id: pair}); NaN where unknown."""
    n = len(source_ids)
    a, b = np.full(n, np.nan), np.full(n, np.nan)
    if isinstance(option, dict):
        for j, sid in enumerate(source_ids):
            if sid in option:
                a[j], b[j] = option[sid]
    elif option is not None:
        a[:], b[:] = option
    return a, b


def missing_hosts(args, masses, ids) -> set:
    """The sources a ``--hosts`` table lacks: refused, unless ``--missing-hosts single`` (then
    fitted as single stars without masses, and said so)."""
    from gaiacbp.io import InputError, warn

    if not isinstance(masses, dict):
        return set()
    missing = [sid for sid in ids if sid not in masses]
    if missing and args.missing_hosts != "single":
        shown = ", ".join(str(i) for i in missing[:5]) + (", ..." if len(missing) > 5 else "")
        raise InputError(f"{args.hosts}: no row for {len(missing)} of the {len(ids)} sources "
                         f"({shown}); add them, or give --missing-hosts single to fit them as "
                         f"single stars without masses")
    if missing:
        warn(f"{args.hosts}: {len(missing)} sources without a row are fitted as single stars "
             f"without masses (--missing-hosts single)")
    return set(missing)


def fit_config(args):
    """The cascade's settings: the defaults, with ``--ecc-prior`` if given."""
    from gaiacbp.astrometry.fitting import FitConfig
    from gaiacbp.io import InputError

    if args.ecc_prior is None:
        return None
    mu, sd = args.ecc_prior
    if not (np.isfinite(mu) and np.isfinite(sd) and sd > 0 and 0 <= mu < 1):
        raise InputError(f"--ecc-prior {mu:g} {sd:g}: expected a mean in [0, 1) and an error "
                         f"> 0")
    return FitConfig(ecc_prior=(float(mu), float(sd)))


__all__ = ["STELLAR_MASS_MSUN", "fit_config", "host_options", "missing_hosts", "per_source",
           "source_ids"]
