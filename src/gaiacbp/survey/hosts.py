"""The searched binaries: the hosts table of ``gaiacbp search`` and the stellar-mass check.

One row per binary: ``source_id`` (Gaia DR4, int64), ``m1``, ``m2`` [M☉] (m2 > 0: the survey is
of binaries), ``distance_pc`` [pc] or ``parallax_mas`` [mas] (distance = 1000/ϖ), ``gmag`` [mag]
and, where the binary's orbit is known (spectroscopy, Gaia NSS), ``p_bin_day`` [d] and ``e_bin``
(masked or absent: unknown; the search then takes the fitted orbit's), and ``m_bin_err``
[M☉], the error of the total mass (absent: 0), which the detections' mass samples carry.
Refused, in one line naming the row and column: a missing column, duplicated ids, masses that
are not a star's (in the wrong unit), non-finite or non-positive distances, eccentricities
outside [0, 1).
"""

from pathlib import Path
from typing import NamedTuple

import numpy as np

from gaiacbp.io import Column, InputError, check_unique, int_column, read_columns

# Host masses outside this range [Msun] cannot be a star's (from brown dwarfs to the most
# massive stars known): a hosts table in the wrong unit (kg, Jupiter masses) is refused
STELLAR_MASS_MSUN = (0.01, 300.0)


def check_stellar_mass(values, where: str, *, rows: bool = False) -> None:
    """Refuse masses [Msun] outside :data:`STELLAR_MASS_MSUN` (0 allowed: no companion)."""
    m = np.asarray(values, float)
    lo, hi = STELLAR_MASS_MSUN
    bad = (m != 0) & ~((m >= lo) & (m <= hi))
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        label = f"{where}, row {r + 1}" if rows else where
        raise InputError(f"{label}: {m[r]:g} Msun is not a star's mass ({lo:g} to {hi:g}); "
                         f"is the unit right?")


class Hosts(NamedTuple):
    """The validated hosts table, one entry per binary (NaN: unknown)."""

    source_id: np.ndarray  # int64
    m1: np.ndarray  # [M☉]
    m2: np.ndarray  # [M☉]
    distance_pc: np.ndarray  # [pc]
    gmag: np.ndarray  # [mag]
    p_bin_day: np.ndarray  # [d], NaN: unknown
    e_bin: np.ndarray  # NaN: unknown
    m_bin_err: np.ndarray  # [M☉], 0: none given

    def index(self) -> dict[int, int]:
        """{source_id: row}."""
        return {int(s): j for j, s in enumerate(self.source_id)}


_SPEC = [Column("m1", "solMass", positive=True), Column("m2", "solMass", positive=True),
         Column("gmag", "mag")]


def _optional(table, name: str, unit: str | None, where: str) -> np.ndarray | None:
    """A column that may be absent or masked (NaN where masked); a value present must be
    finite and > 0 (an eccentricity ≥ 0)."""
    if name not in table.colnames:
        return None
    import astropy.units as u

    c = table[name]
    mask = np.asarray(getattr(c, "mask", np.zeros(len(c), bool)), bool)
    vals = np.ma.filled(np.ma.asarray(getattr(c, "value", c), dtype=float), np.nan)
    if unit is not None and getattr(c, "unit", None) not in (None, u.dimensionless_unscaled):
        vals = (vals * u.Unit(c.unit)).to_value(unit)
    ok = np.isfinite(vals) & ((vals >= 0) if name == "e_bin" else (vals > 0))
    if name == "e_bin":
        ok &= vals < 1.0
    bad = ~mask & ~ok
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        raise InputError(f"{where}: row {r + 1}, column {name!r}: {vals[r]:g} is not a valid "
                         f"value (mask the cell where it is unknown)")
    return np.where(mask, np.nan, vals)


def read_hosts(path: str | Path) -> Hosts:
    """The hosts table at ``path`` (ECSV, FITS or CSV), validated (module docstring)."""
    where = str(path)
    table, cols = read_columns(path, _SPEC)
    if len(table) == 0:
        raise InputError(f"{where}: the hosts table has no rows")
    ids = int_column(table, "source_id", where, required=True)
    check_unique(ids, "source_id", where)
    for name in ("m1", "m2"):
        check_stellar_mass(cols[name], f"{where}: column {name!r}", rows=True)
    dist = _optional(table, "distance_pc", "pc", where)
    plx = _optional(table, "parallax_mas", "mas", where)
    if dist is None and plx is None:
        raise InputError(f"{where}: missing column 'distance_pc' (or 'parallax_mas')")
    if dist is None:
        dist = 1000.0 / plx
    missing = ~np.isfinite(dist)
    if missing.any():
        r = int(np.flatnonzero(missing)[0])
        raise InputError(f"{where}: row {r + 1}: no distance (distance_pc or parallax_mas)")
    n = len(ids)
    p_bin = _optional(table, "p_bin_day", "day", where)
    e_bin = _optional(table, "e_bin", None, where)
    m_err = _optional(table, "m_bin_err", "solMass", where)
    nan = np.full(n, np.nan)
    return Hosts(np.asarray(ids, np.int64), cols["m1"], cols["m2"], dist, cols["gmag"],
                 nan if p_bin is None else p_bin, nan if e_bin is None else e_bin,
                 np.zeros(n) if m_err is None else np.nan_to_num(m_err, nan=0.0))


__all__ = ["STELLAR_MASS_MSUN", "Hosts", "check_stellar_mass", "read_hosts"]
