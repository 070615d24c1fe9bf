r"""Selection: the one implementation of detection probability and expected yield.

A planet of mass M_p at period ratio k = P_p/P_bin around survey binary j is detected when

.. math:: P_{det,j}(M_p, k) = \mathbb{1}[k P_{bin,j} \le T]\;\mathbb{1}[M_p \ge M_{lim,j}(k)],

the step criterion of Sahlmann et al. (2015): S/N = a_1,p √N_m/σ_m above the threshold and the
planet period covered by the mission of length T. M_lim,j(k) is the exact detection-limit mass
(:func:`gaiacbp.physics.orbits.mass_limit_mj`). For planets drawn from the mass function f_p (Λ),
the detection probability of binary j is its survival function, r_det,j = S(M_lim,j | Λ), and the
expected number of detections is

.. math:: N_{exp}(Λ) = η \sum_j S(M_{lim,j} | Λ).

**Compression.** The survey enters N_exp only through the set {ln M_lim,j}. We bin it once on a
fixed grid in u = ln M whose edges include M_min and M_cap, and keep per bin g the count and the
moments μ_{g,n} = Σ_{j∈g} δ_j^n of the offsets δ_j = u_j − u_g from the bin centre (n ≤ K).
Inside a power-law segment of slope s the survival function is S(u_g + δ) = S(u_g) − p(u_g)
Σ_{n≥1} s^{n−1} δ^n / n!, with p = dN/dlnM normalised, so

.. math:: \sum_{j∈g} S(u_j) = n_g S(u_g) − p(u_g) \sum_{n=1}^{K} s_g^{n−1} μ_{g,n} / n!.

The series is exact up to (s h/2)^{K+1}/(K+1)! per binary for bin width h (≈1e-17 here); the
only approximation left is in a bin holding a free knot (M_max when it is sampled), where the
slope changes inside the bin (error ≤ p |a + b| h²/8 per binary there); fixed knots are bin
edges. One evaluation then costs O(bins),
independent of the survey size. Binaries below M_min (S = 1) and above M_cap (S = 0) are
counted, not binned. This function serves the forecast (η, Λ fixed, one survey per shell), the
mock generator (the same step criterion per drawn planet) and the likelihood's selection term.

**Detection models.** The step is one case of a :class:`DetectionModel`: P_det as a step
function of the analytic S/N on levels s_b (and of x = P_p/T), e.g. from injection–recovery
(:mod:`gaiacbp.yields.pdet`). By Abel summation a binary's detected fraction is
Σ_b ΔP_b(x_j) S(M_lim,j(s_b) | Λ): each level is a step criterion with a weight, so the survey
compresses into the same moments with weights ΔP_b (:func:`compress_levels`), and an
evaluation still costs O(bins). The mocks draw a planet's level with probability
∝ ΔP_b S(M_lim,b), then its mass above M_lim,b; the likelihood's mass integral weights the
measurement window with P_det(M) (:func:`smooth_detection_curve`).
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float
from gaiacbp.physics.orbits import mass_limit_mj
from gaiacbp.population.massfunction import MassFunction, local_slope, log_pdf_u, survival

N_MOMENTS: int = 6  # K: order of the Taylor series in each bin
BIN_WIDTH: float = 0.005  # target width of the ln-mass bins


class CompressedSurvey(NamedTuple):
    """A survey reduced to what N_exp needs, per segment S (shells, batches; S = 1 by default)."""

    n_below: jax.Array  # [S] binaries with M_lim ≤ M_min (every planet detectable)
    counts: jax.Array  # [S, G] binaries per ln-mass bin
    moments: jax.Array  # [S, G, K] Σ δ^n, n = 1..K
    centres: jax.Array  # [G] bin centres u_g = ln M [ln M_J]


def mass_grid(m_min_mj, m_cap_mj, *, breaks_mj=(), bin_width=BIN_WIDTH):
    """Bin edges in ln M [ln M_J] from M_min to M_cap, width ≤ ``bin_width``.

    M_min, M_cap and every fixed break in ``breaks_mj`` (e.g. a hard M_max) are edges exactly,
    so that the Taylor series of each bin stays within one power-law segment; breaks outside
    (M_min, M_cap), and 0 ("no turnover"), are ignored.

    Parameters
    ----------
    m_min_mj, m_cap_mj : float
        Bounds of the mass function, M_min and M_cap [M_J].
    breaks_mj : sequence of float, optional
        Fixed knots [M_J] to make edges (default none).
    bin_width : float, optional
        Largest bin width in ln M (dimensionless; default :data:`BIN_WIDTH`, 0.005).

    Returns
    -------
    jax.Array
        Ascending bin edges in ln M [ln M_J], from ln M_min to ln M_cap.
    """
    lo, hi = math.log(m_min_mj), math.log(m_cap_mj)
    knots = sorted({lo, hi, *(math.log(b) for b in breaks_mj if b > 0 and lo < math.log(b) < hi)})
    pieces = []
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        n = max(1, math.ceil((b - a) / bin_width))
        pieces.append(np.linspace(a, b, n + 1)[:-1])
    return jnp.asarray(np.concatenate([*pieces, [hi]]))


def mass_limits(m_bin, p_bin_day, distance_pc, sigma_m_uas, n_meas, *, period_ratio,
                snr_threshold, duration_day):
    """Detection-limit mass M_lim [M_J] at P_p = k P_bin and the accessibility k P_bin ≤ T.

    Parameters
    ----------
    m_bin : float or array
        Total binary mass [M☉].
    p_bin_day : float or array
        Binary period [d].
    distance_pc : float or array
        Distance [pc].
    sigma_m_uas : float or array
        Single-measurement precision σ_m [µas].
    n_meas : int, float or array
        Number of measurements N_m.
    period_ratio : float or array
        k = P_p/P_bin (dimensionless).
    snr_threshold : float or array
        S/N threshold.
    duration_day : float or array
        Mission length T [d].

    Returns
    -------
    m_lim : float or array
        M_lim [M_J] at P_p = k P_bin.
    accessible : bool or array
        Whether k P_bin ≤ T.
    """
    p_planet = as_float(period_ratio) * as_float(p_bin_day)
    m_lim = mass_limit_mj(m_bin, p_planet, distance_pc, sigma_m_uas, n_meas, snr_threshold)
    return m_lim, p_planet <= duration_day


class Survey(NamedTuple):
    """The binaries that were searched (one entry per binary, internal units)."""

    m_bin: jax.Array  # total binary mass [M☉]
    p_bin: jax.Array  # binary period [d]
    distance: jax.Array  # [pc]
    sigma_m_uas: jax.Array  # single-measurement precision [µas]
    n_meas: jax.Array  # number of measurements
    # for the period-ratio population's stability limit (None where not needed)
    mu: jax.Array | None = None  # M2/(M1+M2)
    e_bin: jax.Array | None = None  # binary eccentricity
    # each source's own P_det from its epochs (gaiacbp search; None: the model's detection
    # model on the analytic S/N): a :class:`gaiacbp.yields.source_selection.SourceSelection`
    selection: object | None = None


def survey_mass_limits(survey: Survey, *, period_ratio, snr_threshold, duration_day):
    """:func:`mass_limits` for every binary of ``survey``.

    Parameters
    ----------
    survey : Survey
        The binaries (masses [M☉], periods [d], distances [pc], σ_m [µas]).
    period_ratio : float or array
        k = P_p/P_bin (dimensionless).
    snr_threshold : float or array
        S/N threshold.
    duration_day : float or array
        Mission length T [d].

    Returns
    -------
    m_lim : jax.Array
        M_lim [M_J] per binary.
    accessible : jax.Array
        Per binary, whether k P_bin ≤ T (bool).
    """
    return mass_limits(survey.m_bin, survey.p_bin, survey.distance, survey.sigma_m_uas,
                       survey.n_meas, period_ratio=period_ratio, snr_threshold=snr_threshold,
                       duration_day=duration_day)


def survey_expected_yield(survey: Survey, eta, mf: MassFunction, *, period_ratio, edges,
                          snr_threshold, duration_day):
    """N_exp for a survey table and population parameters, differentiable in η, the mass
    function and the period ratio (compression is redone, O(survey) per call).

    Parameters
    ----------
    survey : Survey
        The binaries (masses [M☉], periods [d], distances [pc], σ_m [µas]).
    eta : float or array
        Occurrence η: planets per binary.
    mf : MassFunction
        The mass function Λ (masses [M_J]).
    period_ratio : float or array
        k = P_p/P_bin (dimensionless).
    edges : jax.Array
        Bin edges in ln M [ln M_J] (:func:`mass_grid`).
    snr_threshold : float or array
        S/N threshold.
    duration_day : float or array
        Mission length T [d].

    Returns
    -------
    jax.Array
        N_exp, the expected number of detections (a scalar).
    """
    m_lim, acc = survey_mass_limits(survey, period_ratio=period_ratio,
                                    snr_threshold=snr_threshold, duration_day=duration_day)
    return expected_yield(compress(m_lim, acc, edges), eta, mf)[0]


SURVEY_PAD: int = 4096  # surveys are padded to a multiple of this on the jitted paths


def padded_size(n: int, unit: int = SURVEY_PAD) -> int:
    """Smallest multiple of ``unit`` (at least ``unit``) holding ``n`` rows.

    Parameters
    ----------
    n : int
        Number of rows.
    unit : int, optional
        Padding unit (default :data:`SURVEY_PAD`, 4096).

    Returns
    -------
    int
    """
    return max(unit, unit * math.ceil(n / unit))


def pad_rows(x, n_pad: int, value=0.0) -> np.ndarray:
    """``x`` padded along its first axis to ``n_pad`` rows (on the host: no per-shape compile).

    Parameters
    ----------
    x : array_like
        Array of at least one dimension, with at most ``n_pad`` rows.
    n_pad : int
        Number of rows of the result.
    value : float, optional
        Value of the padding rows (default 0).

    Returns
    -------
    numpy.ndarray
        ``x`` followed by ``n_pad − len(x)`` rows of ``value``.
    """
    x = np.asarray(x)
    return np.pad(x, [(0, n_pad - x.shape[0])] + [(0, 0)] * (x.ndim - 1), constant_values=value)


@jax.jit
def _levels_jit(survey: Survey, period_ratio, detection):
    return detection_levels(survey.m_bin, survey.p_bin, survey.distance, survey.sigma_m_uas,
                            survey.n_meas, period_ratio=period_ratio, detection=detection)


def survey_levels_padded(survey: Survey, *, period_ratio, detection: "DetectionModel"):
    """:func:`detection_levels` of every survey binary on a padded, jitted path; host arrays
    [B, n] of the survey's length."""
    n = survey.m_bin.shape[0]
    padded = Survey(*(jnp.asarray(pad_rows(x, padded_size(n), 1.0)) for x in survey[:5]))
    lv = _levels_jit(padded, period_ratio, detection)
    return Levels(np.asarray(lv.m_lim)[:, :n], np.asarray(lv.weight)[:, :n])


@jax.jit
def _compress_levels_jit(levels, edges):
    return compress_levels(levels, edges)


def pad_levels(levels: "Levels", n_pad: int) -> "Levels":
    """``levels`` padded along the survey axis to ``n_pad`` binaries (M_lim 1, weight 0)."""
    return Levels(jnp.asarray(pad_rows(np.asarray(levels.m_lim).T, n_pad, 1.0).T),
                  jnp.asarray(pad_rows(np.asarray(levels.weight).T, n_pad, 0.0).T))


def compress_levels_padded(levels: "Levels", edges) -> CompressedSurvey:
    """:func:`compress_levels` (one segment) on a padded, jitted path; padding rows have
    weight 0.

    Parameters
    ----------
    levels : Levels
        M_lim,b [M_J] and weights ΔP_b per S/N level and binary, shape [B, n].
    edges : array_like
        Bin edges in ln M [ln M_J] (:func:`mass_grid`).

    Returns
    -------
    CompressedSurvey
        One segment (S = 1).
    """
    return _compress_levels_jit(pad_levels(levels, padded_size(levels.m_lim.shape[1])),
                                jnp.asarray(edges))


def smooth_detection_curve(levels: "Levels"):
    """The step function P_det(M) = Σ_b ΔP_b 1[M ≥ M_lim,b] of each binary as points (ln M, P)
    [n, B] at the middles of its levels (the last: half a level above its start), through
    which P_det is interpolated linearly in ln M where it multiplies a smooth integrand (the
    likelihood's mass integral): the table's levels hold the smooth curve at their middles."""
    u = np.log(np.asarray(levels.m_lim, float)).T  # [n, B]
    step = np.diff(u, axis=1)
    mid = np.concatenate([u[:, :-1] + 0.5 * step, u[:, -1:] + 0.5 * step[:, -1:]], axis=1)
    return mid, np.cumsum(np.asarray(levels.weight, float), axis=0).T


class DetectionModel(NamedTuple):
    r"""P_det as a function of the analytic S/N and of x = P_p/T: a step function in S/N.

    P_det = ``prob[c, b]`` for S/N in [``snr[b]``, ``snr[b+1]``) (the last level to S/N → ∞,
    0 below ``snr[0]``), interpolated linearly in ln x between the nodes ``log_x[c]`` (held
    constant outside them) and 0 for x > ``x_max``. The step criterion of Sahlmann et al.
    (2015) is the one-level model of :func:`step_detection`; an injection–recovery table
    (:mod:`gaiacbp.yields.pdet`) has many levels. By Abel summation a binary whose limit mass at
    level b is M_lim,b detects a planet of mass M with P_det = Σ_b ΔP_b 1[M ≥ M_lim,b],
    ΔP_b = P_b − P_{b−1}, so its detected fraction Σ_b ΔP_b S(M_lim,b | Λ) is a sum of
    step-criterion terms: the survey compresses into one :class:`CompressedSurvey` with
    weights ΔP_b (:func:`compress_levels`), and an evaluation still costs O(bins).
    """

    snr: np.ndarray  # [B] S/N levels, ascending
    log_x: np.ndarray  # [C] ln(P_p/T) nodes, ascending
    prob: np.ndarray  # [C, B] P_det on [snr_b, snr_b+1) at x node c
    x_max: np.ndarray  # P_det = 0 above this P_p/T
    duration_day: np.ndarray  # the mission's length T [d]
    # (host arrays: a model's detection model is a constant; jitted functions take it as an
    # argument, where its leaves become arrays)


def step_detection(snr_threshold, duration_day) -> DetectionModel:
    """The paper's step criterion: P_det = 1[S/N ≥ threshold] 1[P_p ≤ T].

    Parameters
    ----------
    snr_threshold : float
        S/N threshold.
    duration_day : float
        Mission length T [d].

    Returns
    -------
    DetectionModel
        One S/N level at ``snr_threshold`` with P_det = 1 up to P_p/T = 1.
    """
    return DetectionModel(np.array([float(snr_threshold)]), np.zeros(1), np.ones((1, 1)),
                          np.array(1.0), np.array(float(duration_day)))


def level_increments(det: DetectionModel, p_planet_day):
    """ΔP_b(x_j) [B, ...] for planets of period ``p_planet_day`` (x = P_p/T)."""
    x = as_float(p_planet_day) / det.duration_day
    lx = jnp.log(x)
    if det.log_x.shape[0] == 1:
        p = jnp.broadcast_to(det.prob[0][:, None], (det.prob.shape[1], *jnp.shape(lx)))
    else:
        p = jax.vmap(lambda col: jnp.interp(lx, det.log_x, col))(det.prob.T)
    p = jnp.where(x <= det.x_max, p, 0.0)
    return jnp.diff(p, axis=0, prepend=jnp.zeros_like(p[:1]))


class Levels(NamedTuple):
    """Per binary and S/N level b: the limit mass M_lim,b [M_J] and the weight ΔP_b."""

    m_lim: jax.Array  # [B, n]
    weight: jax.Array  # [B, n]


def detection_levels(m_bin, p_bin_day, distance_pc, sigma_m_uas, n_meas, *, period_ratio,
                     detection: DetectionModel) -> Levels:
    """M_lim at every S/N level of ``detection`` and the level weights ΔP_b(P_p/T), for planets
    at P_p = k P_bin (the step criterion: one level, weight 1[P_p ≤ T]).

    Parameters
    ----------
    m_bin : float or array
        Total binary masses [M☉].
    p_bin_day : float or array
        Binary periods [d].
    distance_pc : float or array
        Distances [pc].
    sigma_m_uas : float or array
        Single-measurement precision σ_m [µas].
    n_meas : int, float or array
        Number of measurements N_m.
    period_ratio : float or array
        k = P_p/P_bin (dimensionless).
    detection : DetectionModel
        The S/N levels and P_det.

    Returns
    -------
    Levels
        ``m_lim`` M_lim,b [M_J] and ``weight`` ΔP_b (dimensionless), each of shape [B, ...]:
        the B levels, then the inputs' broadcast shape.
    """
    p_planet = as_float(period_ratio) * as_float(p_bin_day)
    m_lim = jax.vmap(lambda s: mass_limit_mj(m_bin, p_planet, distance_pc, sigma_m_uas, n_meas,
                                             s))(detection.snr)
    return Levels(m_lim, level_increments(detection, p_planet))


def compress_levels(levels: Levels, edges, *, segments=None, n_segments=None,
                    weights=None) -> CompressedSurvey:
    """:func:`compress` of every level with its weights ΔP_b, summed: Σ_j r_det,j compressed
    (one level of weight 0/1 is exactly :func:`compress` of the step criterion).

    Parameters
    ----------
    levels : Levels
        M_lim,b [M_J] and weights ΔP_b per S/N level and binary, shape [B, n].
    edges : jax.Array
        Bin edges in ln M [ln M_J] (:func:`mass_grid`).
    segments : array of int, optional
        Segment of each binary, in [0, n_segments) (as for :func:`compress`).
    n_segments : int, optional
        Number of segments S.
    weights : float or array, optional
        Further weight of each binary, multiplying ΔP_b (dimensionless).

    Returns
    -------
    CompressedSurvey
    """
    out = None
    for b in range(levels.m_lim.shape[0]):
        w = levels.weight[b] if weights is None else levels.weight[b] * as_float(weights)
        cs = compress(levels.m_lim[b], w != 0.0, edges, segments=segments,
                      n_segments=n_segments, weights=w)
        out = cs if out is None else out._replace(n_below=out.n_below + cs.n_below,
                                                  counts=out.counts + cs.counts,
                                                  moments=out.moments + cs.moments)
    return out


def detection_probability(m_planet_mj, levels: Levels):
    """P_det of a planet of mass M around each binary: Σ_b ΔP_b 1[M ≥ M_lim,b].

    Parameters
    ----------
    m_planet_mj : float or array
        Planet mass M [M_J].
    levels : Levels
        M_lim,b [M_J] and ΔP_b per S/N level and binary, shape [B, n].

    Returns
    -------
    jax.Array
        P_det per binary (dimensionless), shape [n].
    """
    above = as_float(m_planet_mj) >= levels.m_lim
    return jnp.sum(jnp.where(above, levels.weight, 0.0), axis=0)


def compress(m_lim_mj, accessible, edges, *, segments=None, n_segments=None, weights=None):
    """Compress 1-d arrays of binaries into a :class:`CompressedSurvey` on the ln-mass ``edges``.

    ``segments`` (integer ids in [0, n_segments)) splits the survey into independent groups —
    shells, or batches for Monte-Carlo errors — which become the leading axis of the result.
    ``weights`` (optional) counts each binary fractionally.

    Parameters
    ----------
    m_lim_mj : array
        Detection-limit masses M_lim [M_J], shape [n].
    accessible : array of bool
        Whether each binary counts (e.g. k P_bin ≤ T); the others get weight 0.
    edges : jax.Array
        Bin edges in ln M [ln M_J] (:func:`mass_grid`), shape [G + 1].
    segments : array of int, optional
        Segment of each binary, shape [n].
    n_segments : int, optional
        Number of segments S (with ``segments``).
    weights : array, optional
        Weight of each binary (dimensionless).

    Returns
    -------
    CompressedSurvey
        ``n_below`` [S], ``counts`` [S, G], ``moments`` [S, G, K] and ``centres`` [G] [ln M_J].
    """
    u = jnp.log(as_float(m_lim_mj))
    w = jnp.where(accessible, 1.0, 0.0)
    if weights is not None:
        w = w * as_float(weights)
    if segments is None:
        segments, n_segments = jnp.zeros(u.shape, dtype=int), 1
    n_bins = edges.shape[0] - 1
    centres = 0.5 * (edges[1:] + edges[:-1])
    idx = jnp.searchsorted(edges, u, side="right") - 1
    below = u <= edges[0]
    inside = (idx >= 0) & (idx < n_bins) & ~below
    idx = jnp.clip(idx, 0, n_bins - 1)
    delta = jnp.where(inside, u - centres[idx], 0.0)
    w_in = jnp.where(inside, w, 0.0)
    powers = delta[:, None] ** jnp.arange(1, N_MOMENTS + 1)
    flat = segments * n_bins + idx
    n_flat = n_segments * n_bins
    counts = jax.ops.segment_sum(w_in, flat, num_segments=n_flat)
    moments = jax.ops.segment_sum(w_in[:, None] * powers, flat, num_segments=n_flat)
    n_below = jax.ops.segment_sum(jnp.where(below, w, 0.0), segments, num_segments=n_segments)
    return CompressedSurvey(
        n_below=n_below,
        counts=counts.reshape(n_segments, n_bins),
        moments=moments.reshape(n_segments, n_bins, N_MOMENTS),
        centres=centres,
    )


def detection_sum(cs: CompressedSurvey, mf: MassFunction):
    """Σ_j S(M_lim,j | Λ): the expected detections per planet-hosting rate (η = 1).

    Parameters
    ----------
    cs : CompressedSurvey
        The compressed survey.
    mf : MassFunction
        The mass function Λ (masses [M_J]), with the M_min and M_cap of the survey's grid.

    Returns
    -------
    jax.Array
        Σ_j S(M_lim,j | Λ) per segment, shape [S].
    """
    u = cs.centres
    s_g = survival(jnp.exp(u), mf)
    p_g = jnp.exp(log_pdf_u(u, mf))
    slope = local_slope(u, mf)
    n = jnp.arange(1, N_MOMENTS + 1)
    fact = jnp.cumprod(n.astype(u.dtype))
    coeff = slope[:, None] ** (n - 1) / fact  # [G, K]
    series = jnp.sum(cs.moments * coeff, axis=-1)  # [..., G]
    per_bin = cs.counts * s_g - p_g * series
    return cs.n_below + jnp.sum(per_bin, axis=-1)


def expected_yield(cs: CompressedSurvey, eta, mf: MassFunction):
    """N_exp = η Σ_j S(M_lim,j | Λ) for a compressed survey (differentiable in η and Λ).

    Parameters
    ----------
    cs : CompressedSurvey
        The compressed survey.
    eta : float or array
        Occurrence η: planets per binary.
    mf : MassFunction
        The mass function Λ (masses [M_J]).

    Returns
    -------
    jax.Array
        N_exp per segment, shape [S].
    """
    return as_float(eta) * detection_sum(cs, mf)


__all__ = [
    "BIN_WIDTH",
    "N_MOMENTS",
    "CompressedSurvey",
    "DetectionModel",
    "Levels",
    "Survey",
    "SURVEY_PAD",
    "compress",
    "compress_levels",
    "compress_levels_padded",
    "detection_levels",
    "detection_probability",
    "detection_sum",
    "expected_yield",
    "level_increments",
    "mass_grid",
    "mass_limits",
    "pad_levels",
    "pad_rows",
    "padded_size",
    "smooth_detection_curve",
    "step_detection",
    "survey_expected_yield",
    "survey_mass_limits",
    "survey_levels_padded",
]
