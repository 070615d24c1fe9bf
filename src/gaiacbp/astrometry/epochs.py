"""Epoch astrometry in and out: Gaia DR4 epoch files and the project's ECSV epoch tables.

The container
-------------
:class:`Epochs` holds one source's field-of-view transits in internal units: the barycentric
epoch t [days TCB since J2017.5 = JD 2457936.875 TCB], the scan position angle ψ [rad], the
along-scan parallax factor f_AL, and the along-scan abscissa w [mas] relative to the
reference point (ra0, dec0) with its error σ [mas] (NaN where only the geometry is known):

    w = (Δα* + μ_α* t) sin ψ + (Δδ + μ_δ t) cos ψ + ϖ f_AL + orbit terms + noise.

:func:`pad_epochs` stacks many sources into (n_sources, n_max) arrays with a mask
(:class:`EpochBatch`), for the batched JAX fitter and the posteriors.

Gaia DR4 epoch astrometry (VOTable)
-----------------------------------
One row per field-of-view transit, per-CCD arrays (index 0 the sky mapper, 1–9 AF1–AF9)
``obs_time_tcb`` [ns since the TIMESYS origin, JD 2455197.5 TCB], ``scan_pos_angle`` [deg],
``centroid_pos_al``/``centroid_pos_error_al`` [mas], ``used_by_agis_al``; per-transit
``parallax_factor_al``, ``obs_time_bary_corr`` [ns]; per-source ``ra0``, ``dec0`` [deg],
``agis_source_excess_noise`` [mas], ``g_mag``. One value per transit, from the CCDs with
``used_by_agis_al`` (the sky mapper never is) and a finite centroid and error:

* w = Σ wᵢ/σᵢ² / Σ 1/σᵢ², the weighted mean, with σ_T² = 1/Σ σᵢ⁻² + σ_floor²;
* t = mean of those CCDs' ``obs_time_tcb`` + ``obs_time_bary_corr`` (the light time to the
  barycentre, as ESA's gaiasupdate forms the epoch), ψ their circular mean, f_AL as given;
* transits without such a CCD are dropped (in the DR4 pre-release: 158 of 1008, among them
  duplicated detections of bright stars whose twin row carries the data).

Why σ_CCD/√n and no scatter term by default: on the real file, the within-transit scatter
about the weighted mean has a median χ²/(n − 1) of 0.85–1.2 per source, and a five-parameter
fit of the transit means with σ_T = σ_CCD/√n gives χ²/dof = 0.86–1.41 for the eight sources
without a detectable orbit (G = 9.0 to 20.5), so DR4's CCD errors already carry the
correlated per-transit part to ~20 %. ``sigma_floor_mas`` adds a per-transit floor for those
who want one. ``agis_source_excess_noise`` ε (the extra noise AGIS needed for a single-star
model) enters as chosen: ``"none"`` (default — for an orbiting source ε is the orbit's own
signal, and adding it would hide what the orbit fit looks for), ``"ccd"`` (AGIS's
convention, as in gaiasupdate: σᵢ² + ε² per CCD before averaging) or ``"transit"``
(σ_T² + ε², the most conservative).

The project's ECSV epoch tables
-------------------------------
One row per transit with DR4's column names: ``source_id``, ``transit_id``,
``obs_time_tcb`` (unit d: days since JD 2455197.5 TCB, DR4's origin, kept in the meta as
``time_origin_jd``), optional ``obs_time_bary_corr`` (s; the epoch is their sum — tables
written from :class:`Epochs` carry the barycentric epoch and no correction),
``scan_pos_angle`` (deg), ``centroid_pos_al`` and ``centroid_pos_error_al`` (mas; omitted when
only the geometry is known), ``parallax_factor_al``, ``ra0``, ``dec0`` (deg), optional
``g_mag`` and ``agis_source_excess_noise``; the truth of a mock in ``meta["truth"]``.
:func:`read_epochs` reads either format; errors name the file and the column.
"""

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from gaiacbp.io import InputError

# JD of DR4's time origin (the TIMESYS timeorigin of the epoch files; 2010-01-01T00:00 TCB)
TIME_ORIGIN_JD: float = 2455197.5
# astropy.time.Time(2017.5, format='jyear', scale='tcb').jd: DR4's reference epoch J2017.5
REFERENCE_EPOCH_JD: float = 2457936.875
_REF_DAYS = REFERENCE_EPOCH_JD - TIME_ORIGIN_JD  # 2739.375 d
_NS_PER_DAY = 86400 * 10**9
_EXCESS_MODES = ("none", "ccd", "transit")


class Epochs(NamedTuple):
    """One source's field-of-view transits, internal units."""

    t: np.ndarray  # days (TCB) since J2017.5 (JD 2457936.875 TCB)
    psi: np.ndarray  # scan position angle [rad]
    parallax_factor: np.ndarray  # along-scan parallax factor f_AL
    w: np.ndarray  # along-scan abscissa [mas] relative to (ra0, dec0)
    sigma: np.ndarray  # along-scan error per transit [mas]


class SourceInfo(NamedTuple):
    """Per-source metadata that comes with :class:`Epochs` from :func:`read_epochs`."""

    source_id: int
    ra0: float  # reference position [deg]
    dec0: float
    g_mag: float  # NaN when the file has none
    excess_noise_mas: float  # agis_source_excess_noise; NaN when the file has none
    transit_id: np.ndarray  # of the kept transits, in the order of the Epochs
    fov: np.ndarray  # 1 preceding, 2 following (decoded from transit_id), 0 unknown
    n_ccd: np.ndarray  # CCDs combined per transit (1 for tables of transit means)
    n_rows: int  # transits of this source in the file, before unusable ones were dropped
    truth: dict | None  # the mock's truth for this source, from an ECSV table's meta


class EpochTable(NamedTuple):
    """What :func:`read_epochs` returns: Epochs and SourceInfo by source_id, the file's meta."""

    epochs: dict[int, Epochs]
    sources: dict[int, SourceInfo]
    meta: dict


class EpochBatch(NamedTuple):
    """Many sources' epochs padded to (n_sources, n_max); ``mask`` marks the real entries.

    ``t`` [d from J2017.5], ``psi`` [rad], ``parallax_factor``, ``w`` and ``sigma`` [mas],
    ``mask`` (True: a real transit). Padding has t = ψ = f_AL = w = 0 and σ = 1 (finite, so that
    masked sums stay finite). The posteriors (:mod:`gaiacbp.astrometry.posterior`) also take one
    source as 1-d arrays."""

    t: np.ndarray
    psi: np.ndarray
    parallax_factor: np.ndarray
    w: np.ndarray
    sigma: np.ndarray
    mask: np.ndarray


def fov_from_transit_id(transit_id) -> np.ndarray:
    """Field of view (1 preceding, 2 following) encoded in Gaia transit ids.

    Bits 15–16 of ``transit_id`` hold FoV − 1 (Gaia DR3 documentation, Sect. 20.x,
    ``transit_id``: ``1 + (transit_id >> 15) & 3``).
    """
    tid = np.asarray(transit_id, dtype=np.int64)
    return (1 + ((tid >> 15) & 3)).astype(np.int64)


def pad_epochs(epochs: Sequence[Epochs], n_max: int | None = None) -> EpochBatch:
    """Stack a list of :class:`Epochs` into padded (n_sources, n_max) float64 arrays + mask.

    Parameters
    ----------
    epochs : sequence of :class:`Epochs` (or records with the same fields: ``t`` [d from
        J2017.5], ``psi`` [rad], ``parallax_factor``, ``w``, ``sigma`` [mas]), one per source.
    n_max : the padded width [transits]; default the longest source's number of transits.

    Returns
    -------
    :class:`EpochBatch` of (n_sources, n_max) arrays, in the units of :class:`Epochs`; padding
    t = ψ = f_AL = w = 0, σ = 1 [mas], ``mask`` False.

    Raises
    ------
    ValueError : a source has more than ``n_max`` transits.
    """
    n = [len(e.t) for e in epochs]
    width = max(n, default=0) if n_max is None else int(n_max)
    if n and max(n) > width:
        raise ValueError(f"pad_epochs: a source has {max(n)} transits, more than n_max={width}")
    shape = (len(epochs), width)
    out = {name: np.zeros(shape) for name in Epochs._fields}
    out["sigma"][:] = 1.0
    mask = np.zeros(shape, bool)
    for i, e in enumerate(epochs):
        k = len(e.t)
        for name in Epochs._fields:
            out[name][i, :k] = np.asarray(getattr(e, name), dtype=np.float64)
        mask[i, :k] = True
    return EpochBatch(**out, mask=mask)



# --- combining CCDs ------------------------------------------------------------------------------


def combine_ccds(w, sigma, used, time_ns, psi_deg, *, excess_noise_mas: float = 0.0,
                 excess_noise: str = "none", sigma_floor_mas: float = 0.0):
    """Per-transit values from per-CCD arrays of shape (n_transits, n_ccd).

    ``used`` selects the CCDs (NaN centroids or errors ≤ 0 are never used); ``time_ns`` are
    integer ns (any origin). Returns (w, sigma, time_ns mean as float ns, psi [rad], n_used);
    transits without a used CCD get NaN (n_used 0). See the module docstring for the rules.
    """
    if excess_noise not in _EXCESS_MODES:
        raise ValueError(f"excess_noise={excess_noise!r}: expected one of {_EXCESS_MODES}")
    w = np.asarray(w, dtype=np.float64)
    sigma = np.asarray(sigma, dtype=np.float64)
    use = (np.asarray(used, bool) & np.isfinite(w) & np.isfinite(sigma) & (sigma > 0)
           & np.isfinite(np.asarray(psi_deg, dtype=np.float64)))
    n_used = use.sum(axis=1)
    eps2 = float(excess_noise_mas) ** 2 if np.isfinite(excess_noise_mas) else 0.0
    var = sigma**2 + (eps2 if excess_noise == "ccd" else 0.0)
    wt = np.where(use, 1.0 / np.where(use, var, 1.0), 0.0)
    sw = wt.sum(axis=1)
    has = n_used > 0
    safe = np.where(has, sw, 1.0)
    w_mean = np.where(has, (wt * np.where(use, w, 0.0)).sum(axis=1) / safe, np.nan)
    var_t = 1.0 / safe + float(sigma_floor_mas) ** 2
    if excess_noise == "transit":
        var_t = var_t + eps2
    sig = np.where(has, np.sqrt(var_t), np.nan)
    tn = np.asarray(time_ns)
    t0 = tn[use].min() if has.any() else 0
    t_rel = np.where(use, (tn - t0).astype(np.float64), 0.0)
    t_mean = np.where(has, t_rel.sum(axis=1) / np.maximum(n_used, 1) + float(t0), np.nan)
    ang = np.radians(np.where(use, np.asarray(psi_deg, dtype=np.float64), 0.0))
    psi = np.where(has, np.arctan2((np.sin(ang) * use).sum(1), (np.cos(ang) * use).sum(1)),
                   np.nan)
    return w_mean, sig, t_mean, psi, n_used


# --- VOTable (DR4) -------------------------------------------------------------------------------

_VOT_REQUIRED = ("source_id", "transit_id", "ra0", "dec0", "obs_time_tcb", "obs_time_bary_corr",
                 "scan_pos_angle", "centroid_pos_al", "centroid_pos_error_al", "used_by_agis_al",
                 "parallax_factor_al")
_VOT_UNITS = {"ra0": "deg", "dec0": "deg", "obs_time_tcb": "ns", "obs_time_bary_corr": "ns",
              "scan_pos_angle": "deg", "centroid_pos_al": "mas", "centroid_pos_error_al": "mas",
              "agis_source_excess_noise": "mas", "g_mag": "mag"}


def _unit_factor(path, name, unit, target) -> float:
    import astropy.units as u

    if unit is None:
        raise InputError(f"{path}: field {name!r} has no unit; expected {target}")
    try:
        return float((1.0 * u.Unit(str(unit))).to_value(target))
    except (ValueError, u.UnitsError):
        raise InputError(f"{path}: field {name!r} has unit {unit}, which does not convert to "
                         f"{target}") from None


def _ragged(col, n_rows: int, dtype, fill) -> np.ndarray:
    """A variable-length array column as a (n_rows, n_max) array, padded with ``fill``."""
    rows = [np.ma.filled(np.ma.asarray(col[i]).astype(dtype), fill) for i in range(n_rows)]
    width = max((len(r) for r in rows), default=0)
    out = np.full((n_rows, width), fill, dtype=dtype)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def _read_votable(path: Path, *, excess_noise: str, sigma_floor_mas: float) -> EpochTable:
    import warnings

    from astropy.io.votable import parse
    from astropy.io.votable.exceptions import VOWarning

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", VOWarning)
            vot = parse(str(path))
        table = vot.get_first_table()
    except Exception as exc:  # astropy raises many types for unreadable files
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{path}: cannot read as a VOTable: {msg}") from None
    fields = {f.name: f for f in table.fields}
    for name in _VOT_REQUIRED:
        if name not in fields:
            raise InputError(f"{path}: field {name!r} missing; expected the Gaia DR4 epoch "
                             f"astrometry format (one row per transit, per-CCD arrays)")
    origin = TIME_ORIGIN_JD
    systems = [ts for res in vot.resources for ts in getattr(res, "time_systems", [])]
    for ts in systems:
        if ts.timescale is not None and str(ts.timescale).upper() != "TCB":
            raise InputError(f"{path}: TIMESYS timescale {ts.timescale}; expected TCB")
        if ts.timeorigin is not None:
            origin = float(ts.timeorigin)
    fac = {name: _unit_factor(path, name, fields[name].unit, unit)
           for name, unit in _VOT_UNITS.items() if name in fields and name != "g_mag"}
    a = table.array
    n = len(a)

    def scalar(name, fill=np.nan):
        return np.ma.filled(np.ma.asarray(a[name]).astype(np.float64), fill)

    sid = np.asarray(np.ma.filled(a["source_id"], -1)).astype(np.int64)
    tid = np.asarray(np.ma.filled(a["transit_id"], -1)).astype(np.int64)
    ra0 = scalar("ra0") * fac["ra0"]
    dec0 = scalar("dec0") * fac["dec0"]
    fal = scalar("parallax_factor_al")
    bary_ns = scalar("obs_time_bary_corr") * fac["obs_time_bary_corr"]
    g = scalar("g_mag") if "g_mag" in fields else np.full(n, np.nan)
    exc = (scalar("agis_source_excess_noise") * fac["agis_source_excess_noise"]
           if "agis_source_excess_noise" in fields else np.full(n, np.nan))
    t_ns = _ragged(a["obs_time_tcb"], n, np.int64, 0)
    if fac["obs_time_tcb"] != 1.0:
        raise InputError(f"{path}: field 'obs_time_tcb' in {fields['obs_time_tcb'].unit}; "
                         f"expected integer ns as in Gaia DR4")
    psi = _ragged(a["scan_pos_angle"], n, np.float64, np.nan) * fac["scan_pos_angle"]
    w = _ragged(a["centroid_pos_al"], n, np.float64, np.nan) * fac["centroid_pos_al"]
    s = _ragged(a["centroid_pos_error_al"], n, np.float64, np.nan) * fac["centroid_pos_error_al"]
    used = _ragged(a["used_by_agis_al"], n, bool, False)
    if not (t_ns.shape == psi.shape == w.shape == s.shape == used.shape):
        raise InputError(f"{path}: the per-CCD arrays have different lengths")
    epochs, sources = {}, {}
    ref_ns = int(round((REFERENCE_EPOCH_JD - origin) * 86400)) * 10**9
    for source in np.unique(sid):
        rows = np.flatnonzero(sid == source)
        eps = float(exc[rows[0]])
        wm, sg, tm, ps, nu = combine_ccds(w[rows], s[rows], used[rows], t_ns[rows] - ref_ns,
                                          psi[rows], excess_noise_mas=eps,
                                          excess_noise=excess_noise,
                                          sigma_floor_mas=sigma_floor_mas)
        t_day = (tm + bary_ns[rows]) / _NS_PER_DAY
        keep = (nu > 0) & np.isfinite(t_day) & np.isfinite(fal[rows])
        order = np.argsort(t_day[keep], kind="stable")
        idx = np.flatnonzero(keep)[order]
        sid_int = int(source)
        epochs[sid_int] = Epochs(t_day[idx], ps[idx], fal[rows][idx], wm[idx], sg[idx])
        sources[sid_int] = SourceInfo(sid_int, float(ra0[rows[0]]), float(dec0[rows[0]]),
                                      float(g[rows[0]]), eps, tid[rows][idx],
                                      fov_from_transit_id(tid[rows][idx]), nu[idx], len(rows),
                                      None)
    meta = {"format": "Gaia DR4 epoch astrometry (VOTable)", "time_origin_jd": origin,
            "excess_noise": excess_noise, "sigma_floor_mas": float(sigma_floor_mas)}
    for p in table.params:
        meta[p.name] = p.value.decode() if isinstance(p.value, bytes) else p.value
    return EpochTable(epochs, sources, meta)


# --- ECSV (the project's tables) -----------------------------------------------------------------


def _ecsv_spec(with_centroids: bool):
    from gaiacbp.io import Column

    spec = [Column("obs_time_tcb", "d"), Column("obs_time_bary_corr", "s", required=False),
            Column("scan_pos_angle", "deg"), Column("parallax_factor_al"),
            Column("ra0", "deg"), Column("dec0", "deg"),
            Column("g_mag", "mag", required=False),
            Column("agis_source_excess_noise", "mas", required=False, nonneg=True)]
    if with_centroids:
        spec += [Column("centroid_pos_al", "mas"),
                 Column("centroid_pos_error_al", "mas", positive=True)]
    return spec


def _read_ecsv(path: Path, *, excess_noise: str, sigma_floor_mas: float) -> EpochTable:
    from gaiacbp.io import columns_from_table, int_column, read_table

    where = str(path)
    table = read_table(path)
    sid = int_column(table, "source_id", where)
    tid = int_column(table, "transit_id", where, required=False)
    with_centroids = "centroid_pos_al" in table.colnames or "centroid_pos_error_al" in \
        table.colnames
    unitless_ok = path.suffix.lower() == ".csv"
    cols = columns_from_table(table, _ecsv_spec(with_centroids), where, unitless_ok=unitless_ok)
    meta = dict(table.meta)
    origin = float(meta.get("time_origin_jd", TIME_ORIGIN_JD))
    t = (cols["obs_time_tcb"] + cols.get("obs_time_bary_corr", 0.0) / 86400.0
         - (REFERENCE_EPOCH_JD - origin))
    psi = np.radians(cols["scan_pos_angle"])
    n = len(table)
    w = cols.get("centroid_pos_al", np.full(n, np.nan))
    s = cols.get("centroid_pos_error_al", np.full(n, np.nan))
    g = cols.get("g_mag", np.full(n, np.nan))
    exc = cols.get("agis_source_excess_noise", np.full(n, np.nan))
    if excess_noise not in _EXCESS_MODES:
        raise ValueError(f"excess_noise={excess_noise!r}: expected one of {_EXCESS_MODES}")
    extra = np.where(np.isfinite(exc), exc, 0.0) ** 2 if excess_noise != "none" else 0.0
    s = np.sqrt(s**2 + float(sigma_floor_mas) ** 2 + extra)  # one CCD-mean per row: both add
    truth = meta.get("truth") or {}
    epochs, sources = {}, {}
    for source in np.unique(sid):
        rows = np.flatnonzero(sid == source)
        rows = rows[np.argsort(t[rows], kind="stable")]
        sid_int = int(source)
        tr = tid[rows] if tid is not None else np.arange(len(rows), dtype=np.int64)
        epochs[sid_int] = Epochs(t[rows], psi[rows], cols["parallax_factor_al"][rows], w[rows],
                                 s[rows])
        sources[sid_int] = SourceInfo(
            sid_int, float(cols["ra0"][rows[0]]), float(cols["dec0"][rows[0]]),
            float(g[rows[0]]), float(exc[rows[0]]), tr,
            fov_from_transit_id(tr) if tid is not None else np.zeros(len(rows), np.int64),
            np.ones(len(rows), np.int64), len(rows),
            truth.get(sid_int, truth.get(str(sid_int))))
    meta.setdefault("format", "gaiacbp epoch table")
    return EpochTable(epochs, sources, meta)


def _is_votable(path: Path) -> bool:
    if path.suffix.lower() in (".xml", ".vot", ".votable"):
        return True
    if path.suffix.lower() in (".ecsv", ".csv", ".fits", ".fit"):
        return False
    with open(path, "rb") as fh:
        head = fh.read(512).lstrip()
    return head.startswith(b"<?xml") or head.startswith(b"<VOTABLE")


def read_epochs(path: str | Path, *, excess_noise: str = "none",
                sigma_floor_mas: float = 0.0) -> EpochTable:
    """Read epoch astrometry: a Gaia DR4 epoch VOTable or one of the project's epoch tables.

    Parameters
    ----------
    path : a DR4 VOTable (``.xml``/``.vot``, or sniffed) or an ECSV/FITS/CSV epoch table.
    excess_noise : ``"none"`` (default), ``"ccd"`` or ``"transit"``: how
        ``agis_source_excess_noise`` enters the per-transit errors (module docstring). For a
        table of transit means, ``"ccd"`` and ``"transit"`` both add ε² to σ².
    sigma_floor_mas : added in quadrature to every transit's error.

    Returns
    -------
    :class:`EpochTable`: ``epochs`` {source_id: :class:`Epochs`} sorted in time, ``sources``
    {source_id: :class:`SourceInfo`} (ra0, dec0, g_mag, excess noise, transit ids, fields of
    view, CCDs per transit, truth), and the file's ``meta``.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    if excess_noise not in _EXCESS_MODES:
        raise InputError(f"excess_noise={excess_noise!r}: expected one of {_EXCESS_MODES}")
    if not (np.isfinite(sigma_floor_mas) and sigma_floor_mas >= 0):
        raise InputError(f"sigma_floor_mas={sigma_floor_mas}: expected a number >= 0")
    if _is_votable(p):
        return _read_votable(p, excess_noise=excess_noise, sigma_floor_mas=sigma_floor_mas)
    return _read_ecsv(p, excess_noise=excess_noise, sigma_floor_mas=sigma_floor_mas)


def epochs_table(epochs: Mapping[int, Epochs], positions: Mapping[int, tuple[float, float]], *,
                 transit_id: Mapping[int, np.ndarray] | None = None,
                 fov: Mapping[int, np.ndarray] | None = None, truth: Mapping | None = None,
                 meta: Mapping | None = None):
    """An astropy QTable in the project's epoch format (module docstring), units attached.

    ``positions`` maps source_id to (ra0, dec0) [deg]. Transit ids, when not given, encode the
    field of view (``fov``, default 1) in bits 15–16 and the transit's rank in the bits above,
    so that :func:`fov_from_transit_id` decodes them like Gaia's.
    """
    import astropy.units as u
    from astropy.table import QTable

    rows = {k: [] for k in ("source_id", "transit_id", "t", "psi", "f", "w", "s", "ra0",
                            "dec0")}
    for sid, e in epochs.items():
        if sid not in positions:
            raise ValueError(f"epochs_table: no (ra0, dec0) for source {sid}")
        k = len(e.t)
        if transit_id is not None and sid in transit_id:
            tid = np.asarray(transit_id[sid], dtype=np.int64)
        else:
            fv = np.asarray(fov[sid]) if fov is not None and sid in fov else np.ones(k, int)
            tid = (np.arange(k, dtype=np.int64) << 17) | ((fv.astype(np.int64) - 1) << 15)
        rows["source_id"].append(np.full(k, sid, dtype=np.int64))
        rows["transit_id"].append(tid)
        rows["t"].append(np.asarray(e.t, dtype=np.float64))
        rows["psi"].append(np.asarray(e.psi, dtype=np.float64))
        rows["f"].append(np.asarray(e.parallax_factor, dtype=np.float64))
        rows["w"].append(np.asarray(e.w, dtype=np.float64))
        rows["s"].append(np.asarray(e.sigma, dtype=np.float64))
        rows["ra0"].append(np.full(k, float(positions[sid][0])))
        rows["dec0"].append(np.full(k, float(positions[sid][1])))
    cat = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in rows.items()}
    tab = QTable()
    tab["source_id"] = cat["source_id"].astype(np.int64)
    tab["transit_id"] = cat["transit_id"].astype(np.int64)
    tab["obs_time_tcb"] = (cat["t"] + _REF_DAYS) * u.day
    tab["obs_time_bary_corr"] = np.zeros(len(cat["t"])) * u.s
    tab["scan_pos_angle"] = np.degrees(cat["psi"]) * u.deg
    if np.any(np.isfinite(cat["w"])) or np.any(np.isfinite(cat["s"])):
        tab["centroid_pos_al"] = cat["w"] * u.mas
        tab["centroid_pos_error_al"] = cat["s"] * u.mas
    tab["parallax_factor_al"] = cat["f"]
    tab["ra0"] = cat["ra0"] * u.deg
    tab["dec0"] = cat["dec0"] * u.deg
    tab.meta.update({"format": "gaiacbp epoch table", "time_origin_jd": TIME_ORIGIN_JD,
                     "timescale": "TCB",
                     "reference_epoch_jd": REFERENCE_EPOCH_JD,
                     "epoch": "obs_time_tcb + obs_time_bary_corr (barycentric), days since "
                              "time_origin_jd"})
    if meta:
        tab.meta.update(dict(meta))
    if truth:
        tab.meta["truth"] = {int(k): v for k, v in truth.items()}
    return tab


def write_epochs(path: str | Path, epochs: Mapping[int, Epochs],
                 positions: Mapping[int, tuple[float, float]], **kwargs) -> None:
    """Write epochs as an ECSV (or FITS) epoch table; keyword arguments as :func:`epochs_table`.
    """
    from gaiacbp.io import write_table

    write_table(epochs_table(epochs, positions, **kwargs), path)


__all__ = [
    "EpochBatch",
    "EpochTable",
    "Epochs",
    "REFERENCE_EPOCH_JD",
    "SourceInfo",
    "TIME_ORIGIN_JD",
    "combine_ccds",
    "epochs_table",
    "fov_from_transit_id",
    "pad_epochs",
    "read_epochs",
    "write_epochs",
]
