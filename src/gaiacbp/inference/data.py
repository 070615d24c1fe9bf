r"""Data preparation: a survey and a detection list → the arrays the likelihood reads.

The likelihood (:mod:`gaiacbp.inference.likelihood`) receives a :class:`PopulationData` — the
survey compressed once for the selection term and the detections aligned with their hosts —
and a :class:`FixedPopulation` (the settings that are not sampled); it never reads a
configuration or a file. This module builds both from validated columns
(:mod:`gaiacbp.inference.catalogue`) and a model:

* the **survey**: the step criterion or an injection–recovery P_det as S/N levels, compressed
  to mass bins (:func:`gaiacbp.yields.selection.compress_levels_padded`), or, with a
  period-ratio population, the binaries' period geometry compressed for the integral over k
  (:func:`gaiacbp.yields.periods.compress_period_survey`);
* each **detection**'s mass window [max(M_lim, M_min, M^obs − 6σ), min(M_cap, M^obs + 6σ)],
  split at the fixed M_turn (the few windows straddling it get a second, lower row), its
  mutual-inclination candidates, or its posterior samples with their weights
  (P_det(M_s) 1[M_lim ≤ M_s ≤ M_cap]); with a period-ratio population also the period window
  in t = ln(k/k_crit) and the band where the window meets the detection limit
  (:mod:`gaiacbp.inference.periods`).

Every bad value is refused with a one-line :class:`gaiacbp.io.InputError` naming the row and
column. Padded shapes (``pad_to`` > 1) let catalogues of similar size share one compiled
sampler.
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp.config import ModelConfig
from gaiacbp.io import InputError
from gaiacbp.population.inclination import mutual_inclination_candidates
from gaiacbp.population.massfunction import MassFunction
from gaiacbp.yields.pdet import detection_model
from gaiacbp.yields.periods import compress_period_survey, period_geometry_padded
from gaiacbp.yields.selection import (
    CompressedSurvey,
    Levels,
    Survey,
    compress_levels_padded,
    mass_grid,
    pad_rows,
    padded_size,
    smooth_detection_curve,
)
from gaiacbp.yields.source_selection import level_survey, survey_levels

from .periods import PERIOD_WINDOW_SIGMA, PeriodTerms

X_PAD: int = 32  # padded data: the rows below M_turn come in multiples of this
WINDOW_SIGMA: float = 6.0  # measurement window half-width in σ_M (tail beyond: 2e-9)


class Detections(NamedTuple):
    """Detections aligned with their hosts (internal units; angles in radians)."""

    ln_lo: jax.Array  # ln of the lower end of the mass window [ln M_J]
    ln_hi: jax.Array  # ln of the upper end
    m_obs: jax.Array  # measured mass [M_J]
    m_err_abs: jax.Array  # mass-independent part of the uncertainty [M_J]
    m_err_frac: jax.Array  # fractional part: σ_M(M) = sqrt(m_err_abs² + (m_err_frac M)²)
    phi1: jax.Array  # mutual-inclination candidate 1 [rad]
    phi2: jax.Array  # candidate 2 (equal to phi1 when nodes are resolved)
    phi_err_deg: jax.Array  # angular error of the measured orbit normal [deg]
    ambiguous: jax.Array  # 1.0 where the node ambiguity gives two candidates
    weight: jax.Array  # 1.0 for a detection, 0.0 for padding (fixed shapes: one compile)
    # posterior samples instead of the summaries above (None: summaries), each [n, S]
    mass_samples: jax.Array | None = None  # [M_J]
    phi_samples: jax.Array | None = None  # [rad]
    sample_weight: jax.Array | None = None  # P_det(M_s) 1[M_lim ≤ M_s ≤ M_cap] (0: left out)
    # windows straddling M_turn: [ln_lo, ln_hi] above is the part above M_turn, these rows the
    # part below (x_index: the detection; out of range for padding rows)
    x_index: jax.Array | None = None
    x_ln_lo: jax.Array | None = None
    x_ln_hi: jax.Array | None = None
    # the measured periods, for the period-ratio population (None: k fixed)
    period: PeriodTerms | None = None
    # an injection–recovery P_det: each host's curve P_det(M) as points (ln M, P) [n, B]
    # (None: the step criterion)
    pdet_ln_m: jax.Array | None = None
    pdet_p: jax.Array | None = None


class PopulationData(NamedTuple):
    """Everything the likelihood needs: the compressed survey and the detections."""

    survey: CompressedSurvey
    detections: Detections


class FixedPopulation(NamedTuple):
    """The population settings that are not sampled (from the model file)."""

    mass_function: MassFunction  # its slope and M_max are replaced by the sampled values
    isotropic_fraction: float
    log_span: float | None = None  # ln(k_max/k_crit) of the period-ratio population (else None)


def fixed_population(model: ModelConfig) -> FixedPopulation:
    """The settings of ``model`` that the likelihood holds fixed: the mass function (whose slope
    and M_max the hyperparameters replace), the isotropic fraction of mutual inclinations and,
    with a period-ratio population, ln(k_max/k_crit).

    Parameters
    ----------
    model : gaiacbp.config.ModelConfig
        The validated model; only its ``planets`` section is read.

    Returns
    -------
    FixedPopulation
        ``mass_function``: the model's :class:`~gaiacbp.population.massfunction.MassFunction`
        (masses [M_J]; its slope a and M_max are placeholders for the sampled values);
        ``isotropic_fraction``: f_iso, the fraction of planets whose orbit normals are
        isotropic (dimensionless); ``log_span``: ln(k_max/k_crit) = ln R of the period-ratio
        population (dimensionless), None while k is fixed.
    """
    p = model.planets
    if p.has_period_law:
        return FixedPopulation(p.mass_function(), p.isotropic_fraction,
                               math.log(p.period_ratio_span))
    return FixedPopulation(p.mass_function(), p.isotropic_fraction)


def _pad(x, n_pad: int, value):
    """``x`` (rows first) as float64 padded with ``value`` to ``n_pad`` rows, a JAX array."""
    return jnp.asarray(pad_rows(np.asarray(x, dtype=float), n_pad, value))


def survey_arrays(cols: dict) -> Survey:
    """A :class:`Survey` from validated survey columns (σ_m already resolved).

    Parameters
    ----------
    cols : dict of numpy.ndarray
        Validated survey columns (:func:`gaiacbp.inference.catalogue.read_survey`), one entry
        per binary, as plain numbers in these units: ``m1``, ``m2`` [M☉], ``p_bin`` [d],
        ``distance`` [pc], ``sigma_m`` [µas] (the single-measurement precision), ``n_meas``
        (number of measurements) and optionally ``e_bin`` (the binary's eccentricity,
        dimensionless).

    Returns
    -------
    Survey
        ``m_bin`` = m1 + m2 [M☉], ``p_bin`` [d], ``distance`` [pc], ``sigma_m_uas`` [µas],
        ``n_meas`` (as floats), ``mu`` = m2/(m1 + m2) (dimensionless) and ``e_bin`` (None
        where the columns have none), as JAX arrays.
    """
    return Survey(
        m_bin=jnp.asarray(cols["m1"] + cols["m2"]),
        p_bin=jnp.asarray(cols["p_bin"]),
        distance=jnp.asarray(cols["distance"]),
        sigma_m_uas=jnp.asarray(cols["sigma_m"]),
        n_meas=jnp.asarray(cols["n_meas"], dtype=float),
        mu=jnp.asarray(cols["m2"] / (cols["m1"] + cols["m2"])),
        e_bin=jnp.asarray(cols["e_bin"]) if "e_bin" in cols else None,
        selection=cols.get("selection"),
    )


def prepare_data(survey: Survey, host_index: np.ndarray, det_cols: dict, model: ModelConfig,
                 *, where: str = "detections", pad_to: int = 1) -> PopulationData:
    """Compress ``survey`` and align detections with their hosts (rows of ``survey``).

    ``det_cols`` holds ``mass``, ``mass_err`` [M_J] (optionally ``mass_frac_err_sys``, the part
    of the error proportional to the mass, e.g. from the binary's mass) and either ``phi``,
    ``phi_err`` [deg] or the orbit angles ``inc_bin``, ``node_bin``, ``inc_planet``,
    ``node_planet`` [deg] with ``inc_bin_err``, ``inc_planet_err`` and ``nodes_resolved`` — or
    posterior samples ``mass_samples`` [M_J] and ``phi_samples`` [deg] (2-d, detections × S),
    which are then used instead. With ``pad_to`` > 1 the detections are padded (weight 0) to a
    multiple of it, so that catalogues of similar size share one compiled sampler
    (simulation-based calibration).

    With a period-ratio population (``planets.period_ratio_law = "powerlaw"``) the survey needs
    ``mu`` and ``e_bin`` (:func:`survey_arrays`), the detections ``period`` and ``period_err``
    [d] (or posterior samples ``period_samples`` with the sample columns), and the survey is
    compressed for the selection integral over k (:func:`gaiacbp.yields.periods.compress_periods`).

    Parameters
    ----------
    survey : Survey
        The searched binaries in internal units (:func:`survey_arrays`: masses [M☉], periods
        [d], distances [pc], σ_m [µas]).
    host_index : numpy.ndarray of int, shape (n,)
        Each detection's host, as a row of ``survey``
        (:func:`gaiacbp.inference.catalogue.read_detections`).
    det_cols : dict of numpy.ndarray
        Validated detection columns, one entry per detection (2-d, detections × S, for the
        sample columns), as plain numbers in the units above: masses [M_J], periods [d],
        angles [deg]; ``mass_frac_err_sys`` is dimensionless and ``nodes_resolved`` boolean.
    model : gaiacbp.config.ModelConfig
        The model: the detection model (``gaia``), the fixed population settings (``planets``:
        k or the period-ratio law, M_min, M_turn, M_cap).
    where : str
        What the error messages name (the detection file).
    pad_to : int
        Pad the detections to a multiple of this many rows (1: no padding).

    Returns
    -------
    PopulationData
        ``survey``: the survey compressed for N_exp, a
        :class:`~gaiacbp.yields.selection.CompressedSurvey` (fixed k; bin centres in ln M
        [ln M_J]) or a :class:`~gaiacbp.yields.periods.PeriodSurvey` (period-ratio
        population); ``detections``: the :class:`Detections` aligned with their hosts, in
        internal units (masses [M_J], ends of the mass windows in ln M [ln M_J], Φ candidates
        [rad], the orbit normal's error ``phi_err_deg`` [deg]; with a period-ratio population
        also their :class:`~gaiacbp.inference.periods.PeriodTerms`).

    Raises
    ------
    gaiacbp.io.InputError
        With a one-line message naming ``where``, the row (counted from 1) and the column: the
        survey has no accessible binary; a host's period is not accessible (at the fixed k, or
        its stability limit k_crit P_bin lies beyond the mission); ``mass_err`` is not larger
        than ``mass_frac_err_sys`` × ``mass``; a measured mass lies more than 6σ outside
        [host detection limit, M_cap] (with a period-ratio population: outside [M_min, M_cap],
        or below the host's limit at every period the measurement allows); none of a
        detection's mass samples is usable (below the host's limit or above M_cap, or, with a
        period-ratio population, outside the host's range of periods); and, with a
        period-ratio population, ``period_err`` ≤ 0, a period more than 6σ outside the host's
        range [k_crit P_bin, min(R k_crit P_bin, T)], or sample catalogues without
        ``period_samples`` or with a different number of period and mass samples.
    """
    g, p = model.gaia, model.planets
    if p.has_period_law:
        return _prepare_period_data(survey, host_index, det_cols, model, where=where,
                                    pad_to=pad_to)
    levels = survey_levels(survey, model)
    acc_np = np.any(levels.weight > 0, axis=0)
    if not acc_np.any():
        if survey.selection is not None:
            raise InputError(f"survey has no accessible binary: no source's own selection "
                             f"reaches a planet at k = {p.period_ratio:g} x P_bin")
        p_max = float(detection_model(model).x_max) * g.duration_day / p.period_ratio
        raise InputError(
            f"survey has no accessible binary: none has P_bin <= {p_max:.1f} d (planet period "
            f"{p.period_ratio:g} x P_bin detectable in the {g.duration_yr:g}-yr mission)")
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj,))
    cs = compress_levels_padded(levels, edges)
    n = len(host_index)
    for i in range(n):
        if not acc_np[host_index[i]]:
            raise InputError(f"{where}: row {i + 1}: host's period is not accessible at k = "
                             f"{p.period_ratio:g} (no planet of this host can be detected)")
    host = np.asarray(host_index, int)
    m_lim_h = levels.m_lim[0][host] if n else np.zeros(0)  # P_det = 0 below the lowest level
    curve = None
    if levels.m_lim.shape[0] > 1:  # an injection–recovery P_det: its curve per host
        curve = smooth_detection_curve(Levels(levels.m_lim[:, host], levels.weight[:, host]))
    det, _, _ = _detections(det_cols, m_lim_h, p, where, pad_to, pdet=curve)
    return PopulationData(cs, det)


def _detections(det_cols: dict, m_lim_h, p, where: str, pad_to: int, *, sample_ok=None,
                keep_empty: bool = False, pdet=None):
    """:class:`Detections` of the detection columns with their hosts' limits ``m_lim_h``
    (per detection; per sample as [n, S] for samples under the period population, with
    ``sample_ok`` marking the samples inside the period support), padded to a multiple of
    ``pad_to``. ``keep_empty`` (period population): the mass windows may be empty (the whole
    window in the band). ``pdet``: each host's P_det curve (ln M, P) [n, B]
    (injection–recovery), which weights the mass integral and the samples.

    Returns the detections, the padded length and, for summaries with ``keep_empty``, ln of the
    measurement windows' ends (u0, u1) [n] (else None)."""
    n = len(det_cols["mass"]) if "mass" in det_cols else len(m_lim_h)
    n_pad = max(pad_to, pad_to * -(-n // pad_to)) if pad_to > 1 else n
    dummy = {"ln_lo": 0.0, "ln_hi": 1.0, "m_obs": 1.5, "m_err_abs": 1.0, "m_err_frac": 0.0,
             "phi1": 0.5, "phi2": 0.5, "phi_err_deg": 10.0, "ambiguous": 0.0, "weight": 0.0}
    samples = extra = ends = None
    if "mass_samples" in det_cols:
        cols = {k: np.full(n, v) for k, v in dummy.items()} | {"weight": np.ones(n)}
        samples = _sample_arrays(det_cols, m_lim_h, p, where, sample_ok=sample_ok)
        if pdet is not None:  # P_det(M_s) joins the samples' weights
            p_s = np.stack([np.interp(np.log(ms), u, pv) for ms, u, pv
                            in zip(samples[0], *pdet, strict=True)]) if n else samples[2]
            samples = (samples[0], samples[1], samples[2] * p_s)
    else:
        cols, extra, ends = _summary_arrays(det_cols, m_lim_h, p, where, keep_empty=keep_empty)

    det = Detections(**{k: _pad(v, n_pad, dummy[k]) for k, v in cols.items()})
    if extra is not None:  # padding rows: a dummy window, an index that is dropped
        index, x_lo, x_hi = extra
        n_x = len(index)
        n_x_pad = padded_size(n_x, X_PAD) if pad_to > 1 else n_x
        fill = np.full(n_x_pad - n_x, 1.0)
        det = det._replace(x_index=jnp.asarray(np.concatenate([index, fill * n_pad]), int),
                           x_ln_lo=jnp.asarray(np.concatenate([x_lo, 0.0 * fill])),
                           x_ln_hi=jnp.asarray(np.concatenate([x_hi, fill])))
    if pdet is not None and samples is None:  # padding rows: P_det = 1
        det = det._replace(pdet_ln_m=_pad(pdet[0], n_pad, 0.0), pdet_p=_pad(pdet[1], n_pad, 1.0))
    if samples is not None:  # padding rows: one valid dummy sample each (finite gradients)
        det = det._replace(mass_samples=_pad(samples[0], n_pad, 1.5),
                           phi_samples=_pad(samples[1], n_pad, 0.5),
                           sample_weight=_pad(samples[2], n_pad, 1.0))
    return det, n_pad, ends



_PERIOD_DUMMY = {"t_lo": 0.0, "t_hi": 0.1, "w": -10.0, "p_obs": math.exp(0.05), "p_err": 0.1,
                 "p_crit": 1.0}  # a padding row of PeriodTerms


class _HostPeriods(NamedTuple):
    """Each detection's host in the period-ratio population (arrays [n])."""

    w: np.ndarray  # ln M_lim at the stability limit k_crit [ln M_J]
    tau: np.ndarray  # ln of the accessible span of k/k_crit
    p_crit: np.ndarray  # k_crit P_bin [d]


def _prepare_period_data(survey: Survey, host_index, det_cols: dict, model: ModelConfig, *,
                         where: str, pad_to: int) -> PopulationData:
    """:func:`prepare_data` for the period-ratio population (see :mod:`gaiacbp.inference.periods`
    for the windows and the band)."""
    g = model.gaia
    geom = period_geometry_padded(survey, model)
    if not (geom.tau > 0).any():
        raise InputError(f"survey has no accessible binary: none has k_crit P_bin <= "
                         f"{g.duration_day:.1f} d (the {g.duration_yr:g}-yr mission)")
    if survey.selection is None:
        cs = compress_period_survey(geom, model)
    else:  # each source's own selection: its levels as weighted pseudo-binaries
        geom, cs = _own_selection_periods(survey, geom, model)
    n = len(host_index)
    for i in range(n):
        if not geom.tau[host_index[i]] > 0:
            raise InputError(f"{where}: row {i + 1}: host's stability limit k_crit P_bin = "
                             f"{geom.k_crit[host_index[i]] * survey.p_bin[host_index[i]]:.1f} d "
                             f"is beyond the {g.duration_yr:g}-yr mission (no planet of this "
                             f"host can be detected)")
    hosts = _HostPeriods(geom.w[host_index], geom.tau[host_index],
                         geom.k_crit[host_index] * np.asarray(survey.p_bin)[host_index])
    if "mass_samples" in det_cols:
        det, n_pad, rows, t_samples, log_jac = _period_samples(det_cols, hosts, model.planets,
                                                               where, pad_to)
        band = (np.zeros(0, int), np.zeros(0), np.zeros(0))
    else:
        det, n_pad, rows, band = _period_summaries(det_cols, hosts, model.planets, where, pad_to)
        t_samples = log_jac = None
    index, b_lo, b_hi = band
    n_b = len(index)
    # padded (pad_to > 1, e.g. SBC): powers of two from 32, so that few shapes need compiling
    n_b_pad = max(X_PAD, 1 << max(n_b - 1, 0).bit_length()) if pad_to > 1 else n_b
    fill = np.ones(n_b_pad - n_b)
    terms = PeriodTerms(
        **{k: _pad(v, n_pad, _PERIOD_DUMMY[k]) for k, v in rows.items()},
        b_index=jnp.asarray(np.concatenate([index, fill * n_pad]), int),
        b_lo=jnp.asarray(np.concatenate([b_lo, 0.0 * fill])),
        b_hi=jnp.asarray(np.concatenate([b_hi, 0.1 * fill])),
        t_samples=None if t_samples is None else _pad(t_samples, n_pad, 0.05),
        log_jac=None if log_jac is None else _pad(log_jac, n_pad, -0.05))
    return PopulationData(cs, det._replace(period=terms))


def _own_selection_periods(survey: Survey, geom, model: ModelConfig):
    """The period-ratio population's selection from each source's own levels
    (:func:`gaiacbp.yields.source_selection.level_survey`, the levels taken at the middle of
    each source's range of planet periods, k_crit P_bin e^{τ/2}): the survey compressed over
    every level with its weight, and the geometry of each source's middle level (b = B/2), which
    the detections' own terms use."""
    p_ref = geom.k_crit * np.asarray(survey.p_bin) * np.exp(0.5 * np.maximum(geom.tau, 0.0))
    pseudo, weights = level_survey(survey, p_ref, model.gaia.snr_threshold)
    g_all = period_geometry_padded(pseudo, model)
    cs = compress_period_survey(g_all, model, weights=weights)
    n = len(geom.w)
    n_lev = len(weights) // n
    mid = slice((n_lev // 2) * n, (n_lev // 2 + 1) * n)
    return type(g_all)(*(np.asarray(x)[mid] for x in g_all)), cs


def _period_samples(det_cols: dict, hosts: _HostPeriods, p, where: str, pad_to: int):
    """Detections given as posterior samples with ``period_samples``: the detections (each
    sample's limit M_lim(k_s) and support), the padded length, dummy period rows, and each
    sample's t = ln(k_s/k_crit) and ln Jacobian −ln P_s [n, S] (samples outside the support
    carry the first valid sample's values)."""
    n = len(hosts.w)
    if "period_samples" not in det_cols:
        raise InputError(f"{where}: missing column 'period_samples' (the period-ratio "
                         f"population needs period samples with the mass samples)")
    ps = (np.asarray(det_cols["period_samples"], dtype=float).reshape(n, -1) if n
          else np.ones((0, 1)))
    if n and ps.shape[1] != np.asarray(det_cols["mass_samples"]).reshape(n, -1).shape[1]:
        raise InputError(f"{where}: columns 'period_samples' and 'mass_samples' differ in "
                         f"their number of samples")
    t_s = np.log(ps / hosts.p_crit[:, None]) if n else np.zeros((0, 1))
    ok_t = (t_s >= 0.0) & (t_s <= hosts.tau[:, None])
    m_lim_s = np.exp(hosts.w[:, None] - 2.0 * t_s / 3.0)
    det, n_pad, _ = _detections(det_cols, m_lim_s, p, where, pad_to, sample_ok=ok_t)
    ok = np.asarray(det.sample_weight)[:n] > 0
    first = np.argmax(ok, axis=1) if n else np.zeros(0, int)
    t_in = np.take_along_axis(t_s, first[:, None], axis=1) if n else t_s
    jac_in = -np.log(np.take_along_axis(ps, first[:, None], axis=1)) if n else t_s
    rows = {k: np.full(n, v) for k, v in _PERIOD_DUMMY.items()}
    return det, n_pad, rows, np.where(ok, t_s, t_in), np.where(ok, -np.log(ps), jac_in)


def _period_summaries(det_cols: dict, hosts: _HostPeriods, p, where: str, pad_to: int):
    """Detections with a measured ``period`` ± ``period_err``: the detections (mass windows
    from the limit at the window's shortest period), the padded length, the period rows of
    :class:`PeriodTerms` and the band (detection index, ln lower, ln upper end of the mass range
    where the window meets the limit)."""
    p_obs = np.asarray(det_cols["period"], dtype=float)
    p_err = np.asarray(det_cols["period_err"], dtype=float)
    p_crit, w_h, tau_h = hosts.p_crit, hosts.w, hosts.tau
    for i in np.flatnonzero(~(p_err > 0)):
        raise InputError(f"{where}: row {i + 1}, column 'period_err': {p_err[i]:g} d; the "
                         f"period-ratio population needs a period error > 0")
    p_lo = p_obs - PERIOD_WINDOW_SIGMA * p_err
    t_lo = np.where(p_lo > 0, np.log(np.maximum(p_lo, 1e-300) / p_crit), 0.0).clip(0.0)
    t_hi = np.minimum(tau_h, np.log((p_obs + PERIOD_WINDOW_SIGMA * p_err) / p_crit))
    for i in np.flatnonzero(~(t_lo < t_hi)):
        raise InputError(
            f"{where}: row {i + 1}, column 'period': {p_obs[i]:.6g} d is more than "
            f"{PERIOD_WINDOW_SIGMA:g} sigma outside the host's range [k_crit P_bin, "
            f"min({p.period_ratio_span:g} k_crit P_bin, T)] = [{p_crit[i]:.6g}, "
            f"{p_crit[i] * math.exp(tau_h[i]):.6g}] d")
    det, n_pad, (u0, u1) = _detections(det_cols, np.exp(w_h - 2.0 * t_lo / 3.0), p, where,
                                       pad_to, keep_empty=True)
    b1 = np.clip(w_h - 2.0 * t_lo / 3.0, u0, u1)
    b0 = np.clip(w_h - 2.0 * t_hi / 3.0, u0, u1)
    for i in np.flatnonzero(~(b0 < u1)):
        raise InputError(
            f"{where}: row {i + 1}, column 'mass': {det_cols['mass'][i]:g} M_J is more than "
            f"{WINDOW_SIGMA:g} sigma below the host's detection limit at every period the "
            f"measurement allows (>= {math.exp(w_h[i] - 2.0 * t_hi[i] / 3.0):.3g} M_J)")
    rows = {"t_lo": t_lo, "t_hi": t_hi, "w": w_h, "p_obs": p_obs, "p_err": p_err,
            "p_crit": p_crit}
    has_band = b1 > b0
    return det, n_pad, rows, (np.flatnonzero(has_band), b0[has_band], b1[has_band])


def _summary_arrays(det_cols: dict, m_lim_h, p, where: str, *, keep_empty: bool = False):
    """The Gaussian-summary columns of :class:`Detections` (mass window, errors, Φ candidates),
    the windows' parts below M_turn (detection index, ln lower, ln upper end) and, with
    ``keep_empty``, ln of the measurement windows' ends (u0, u1) (else None): a window that the
    limit empties is then kept (lower end = upper end)."""
    n = len(m_lim_h)
    m_obs = np.asarray(det_cols["mass"], dtype=float)
    m_err = np.asarray(det_cols["mass_err"], dtype=float)
    frac = np.asarray(det_cols.get("mass_frac_err_sys", np.zeros(n)), dtype=float)
    err_abs = np.sqrt(np.maximum(m_err**2 - (frac * m_obs) ** 2, 0.0))
    for i in np.flatnonzero(err_abs <= 0.0):
        raise InputError(f"{where}: row {i + 1}, column 'mass_err': {m_err[i]:g} M_J is not "
                         f"larger than mass_frac_err_sys x mass = {frac[i] * m_obs[i]:g} M_J")
    # window: ±6σ, with σ taken at the upper end for a mass-proportional term
    wide = np.hypot(err_abs, frac * (m_obs + WINDOW_SIGMA * m_err))
    lo = np.maximum.reduce([m_lim_h, np.full(n, p.mass_min_mj), m_obs - WINDOW_SIGMA * wide])
    hi = np.minimum(p.mass_cap_mj, m_obs + WINDOW_SIGMA * wide)
    ends = None
    if keep_empty:
        lo0 = np.maximum(p.mass_min_mj, m_obs - WINDOW_SIGMA * wide)
        for i in np.flatnonzero(~(lo0 < hi)):
            raise InputError(f"{where}: row {i + 1}, column 'mass': {m_obs[i]:g} M_J is more "
                             f"than {WINDOW_SIGMA:g} sigma outside [{p.mass_min_mj:g}, "
                             f"{p.mass_cap_mj:g}] M_J")
        ends = np.log(lo0), np.log(hi)
        lo = np.minimum(lo, hi)
    for i in np.flatnonzero(~(lo < hi) & (not keep_empty)):
        raise InputError(
            f"{where}: row {i + 1}, column 'mass': {m_obs[i]:g} M_J is more than "
            f"{WINDOW_SIGMA:g} sigma outside [host detection limit {m_lim_h[i]:.3g}, "
            f"{p.mass_cap_mj:g}] M_J"
        )
    if "phi" in det_cols:
        phi1 = np.deg2rad(det_cols["phi"])
        phi2 = phi1
        phi_err = np.asarray(det_cols["phi_err"], dtype=float)
        ambiguous = np.zeros(n)
    else:
        rad = {k: np.deg2rad(det_cols[k]) for k in ("inc_bin", "node_bin", "inc_planet",
                                                    "node_planet")}
        c1, c2 = mutual_inclination_candidates(rad["inc_bin"], rad["node_bin"],
                                               rad["inc_planet"], rad["node_planet"])
        phi1, phi2 = np.asarray(c1), np.asarray(c2)
        phi_err = np.hypot(det_cols["inc_planet_err"], det_cols["inc_bin_err"])
        ambiguous = 1.0 - np.asarray(det_cols["nodes_resolved"], dtype=float)
    # keep Φ strictly inside (0, π) where its density has a sin Φ factor
    clip = 1e-9
    # windows straddling the fixed M_turn: the part below it becomes a row of its own
    turn = p.mass_turn_mj
    split = (lo < turn) & (turn < hi)
    extra = (np.flatnonzero(split), np.log(lo[split]), np.full(int(split.sum()), np.log(turn)))
    lo = np.where(split, turn, lo)
    return {"ln_lo": np.log(lo), "ln_hi": np.log(hi), "m_obs": m_obs, "m_err_abs": err_abs,
            "m_err_frac": frac, "phi1": np.clip(phi1, clip, np.pi - clip),
            "phi2": np.clip(phi2, clip, np.pi - clip), "phi_err_deg": phi_err,
            "ambiguous": ambiguous, "weight": np.ones(n)}, extra, ends


def _sample_arrays(det_cols: dict, m_lim_h, p, where: str, *, sample_ok=None):
    """Posterior samples (mass, Φ [rad], weight): samples below the host's detection limit
    (``m_lim_h`` per detection, or per sample [n, S]), outside [M_min, M_cap] or, with
    ``sample_ok``, outside the period support get weight 0 (and a valid stand-in value, for
    finite gradients)."""
    n = len(m_lim_h)
    if n == 0:
        return np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 1))
    ms = np.asarray(det_cols["mass_samples"], dtype=float).reshape(n, -1)
    phi = np.deg2rad(np.asarray(det_cols["phi_samples"], dtype=float).reshape(n, -1))
    lim = np.asarray(m_lim_h, dtype=float)
    lo = np.maximum(lim, p.mass_min_mj)
    lo = lo[:, None] if lo.ndim == 1 else lo
    ok = (ms >= lo) & (ms <= p.mass_cap_mj)
    if sample_ok is not None:
        ok = ok & sample_ok
    for i in np.flatnonzero(~ok.any(axis=1)):
        what = ("is detectable at its period (above the host's limit there, with the period "
                "in the host's range)" if sample_ok is not None else
                f"lies in [host detection limit {np.min(lim[i]):.3g}, {p.mass_cap_mj:g}] M_J")
        raise InputError(f"{where}: row {i + 1}, column 'mass_samples': none of the "
                         f"{ms.shape[1]} samples {what}")
    first = np.argmax(ok, axis=1)
    stand_in = np.take_along_axis(ms, first[:, None], axis=1)
    return np.where(ok, ms, stand_in), phi, ok.astype(float)


__all__ = [
    "Detections",
    "FixedPopulation",
    "PopulationData",
    "fixed_population",
    "prepare_data",
    "survey_arrays",
]
