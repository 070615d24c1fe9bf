r"""Orbit solutions of epoch astrometry, source by source: what ``gaiacbp epochs fit`` reports.

The solutions are records of numbers (:class:`Solution`, with :class:`Host`, :class:`Chi2`,
:class:`DetectionThreshold`, :class:`AstrometricFit`, :class:`OrbitEstimate`); the command's
wording, notes and JSON are built from them in :mod:`gaiacbp.cli.epochs_report`.

For each source — its transits (t, ψ, f_AL, w, σ) and its host, masses M₁, M₂ [M☉] (M₂ = 0: a
single star; unknown masses allowed) — :func:`solve_sources`

1. fits the cascade (:func:`.fitting.fit_cascade`): χ²₅, χ²₁, χ²₂ of the five-parameter,
   one-orbit and two-orbit models. The planet's detection statistic is the Δχ² of adding its
   orbit to the best model without it: Δχ² = χ²₁ − χ²₂ for a binary (the first orbit is the
   binary's photocentre orbit), χ²₅ − χ²₁ for a single star.
2. sets the threshold from null data, a parametric bootstrap: ``n_null`` copies of the source's
   transits with

   .. math:: w^*_n = m_0(t_n, ψ_n, f_n) + σ_n ε_n,\qquad ε_n \sim N(0, 1),

   m₀ the fitted model without the planet (the one-orbit model for a binary; for a single star
   m₀ = 0 serves, since every model contains the five astrometric parameters and least squares
   projects them out of each χ² exactly), fitted by the same cascade. The threshold x with
   P(Δχ²_null > x) = ``fap`` (default :data:`SURVEY_FAP`, < 1 false detection in the fiducial
   200-pc survey) comes from the exponential tail of the nulls
   (:func:`.fitting.false_alarm_threshold`, tail fraction max(0.1, 12/n_null) so that at least
   12 nulls define the tail); detected ⇔ Δχ² > x.
3. gives errors from the Laplace approximation
   (:func:`gaiacbp.astrometry.posterior.laplace_posterior`) of the
   model reported — two orbits for a binary with a detected planet, one orbit otherwise (the
   binary's, or a single star's planet): standard deviations of the draws inside the prior's
   support (the fitting prior: uniform in ln P, e and φ₀, flat Thiele–Innes constants).
4. turns the orbits into physics: the planet's mass from its reflex orbit, M_p³/(M_host + M_p)² =
   (a₀/ϖ)³/P² (:func:`.model.planet_mass_from_reflex`, ϖ the fitted parallax); without host masses
   the orbit stays in angular units (a₀ in mas). The mutual inclination of the two orbits has two
   candidates, the nodes being known modulo 180°:
   cos Φ = cos i_b cos i_p ± sin i_b sin i_p cos(Ω_b − Ω_p)
   (:func:`gaiacbp.population.inclination.mutual_inclination_candidates`).

Compiled shapes. The cascade compiles once per (chunk, padded length, trial-period grid). All
sources of a call are padded to one width, max(128, :func:`.fitting.padded_length` of the
longest), fitted in chunks of 32 (the last filled with copies), and the grid is built for the
data span rounded up to the length of a Gaia data window (:func:`snapped_span`: 1040 d ≥ DR3's
34 months, 2010 d ≥ DR4's 66 months — the nominal 5 years too —, 3830 d ≥ DR5's; longer spans to
the next 1000 d), so that every source of a release shares one grid and repeated commands
reuse the persistent compilation cache. The longest trial period is ``p_max_span`` (3) × that
span, so a planet whose period is somewhat longer than the data span is still fitted.

Units: mas, mas/yr, days (t from J2017.5), M☉ for the host, M_J for planets, degrees in the
summaries.
"""

from collections.abc import Sequence
from typing import NamedTuple

import jax
import numpy as np

from gaiacbp.population.inclination import mutual_inclination_candidates

from .epochs import CcdObservations, EpochBatch, Epochs, pad_epochs
from .fitting import (
    CascadeResult,
    FitConfig,
    false_alarm_threshold,
    fit_cascade,
    orbit_solution,
    pad_row_indices,
    padded_length,
    take_systems,
)
from .gaia_view import N_PARAMS, GaiaView, gaia_view
from .model import design_matrix, planet_mass_from_reflex
from .posterior import laplace_posterior, mutual_inclinations

CHUNK = 32  # systems per compiled cascade call
MIN_WIDTH = 128  # transits per padded row at least (most DR4 sources have fewer)
MIN_TRANSITS = 14  # the two-orbit model has 13 linear parameters
NULL_BYTES_PER_TRANSIT = 8 * 8  # float64 arrays per padded transit of a null copy (≥ 8)
# Gaia's data windows, rounded up [d]: DR3 2014-07-25 to 2017-05-28 (1038 d), DR4 to 2020-01-20
# (2005.5 d, astrometry.scanning.WINDOWS), DR5 to 2025-01-15 (3826.6 d)
SPAN_LADDER_DAY = (1040.0, 2010.0, 3830.0)
# The default false-alarm probability per source: the fiducial 200-pc survey (the packaged
# Sahlmann et al. 2015 model) has N_bin = 37,813 accessible binaries
# (``run_forecast(load_model()).n_bin_acc_total``), so 2.5e-6 per binary expects 0.09 false
# detections in the whole survey. On DR4's scanning law the threshold this gives is
# Δχ² ≈ 60 (benchmarks/README.md, ``bench_epochs.py``: 10⁴ planet-free binaries).
SURVEY_FAP = 2.5e-6


def fit_width(n_max: int) -> int:
    """The padded width [transits] of a call whose longest source has ``n_max`` transits."""
    return max(MIN_WIDTH, padded_length(int(n_max)))


def check_null_memory(n_sources: int, n_null: int, width: int) -> None:
    """Refuse (:func:`gaiacbp.io.check_memory`) null fits that would not fit in memory: the
    null copies' float64 arrays, :data:`NULL_BYTES_PER_TRANSIT` per padded transit."""
    from gaiacbp.io import check_memory

    check_memory(NULL_BYTES_PER_TRANSIT * n_sources * n_null * width,
                 f"{n_null} null fits of each of {n_sources} sources", f"n_null = {n_null}")


def snapped_span(span_day: float) -> float:
    """The span [d] the trial periods are built for: ``span_day`` rounded up to the next of
    :data:`SPAN_LADDER_DAY`, beyond them to the next multiple of 1000 d.

    Parameters
    ----------
    span_day : the data span [d].

    Returns
    -------
    The snapped span [d], ≥ ``span_day``.
    """
    for rung in SPAN_LADDER_DAY:
        if span_day <= rung:
            return rung
    return 1000.0 * float(np.ceil(span_day / 1000.0))


# ----------------------------------------------------------------------------- records


class Host(NamedTuple):
    """A source's host: masses ``m1_msun``, ``m2_msun`` [M☉] as given (NaN: unknown),
    ``is_binary`` (``m2`` > 0) and ``m_host_msun`` [M☉], the mass the planet orbits (M₁ + M₂ for
    a binary, M₁ for a single star; NaN when unknown)."""

    m1_msun: float
    m2_msun: float
    is_binary: bool
    m_host_msun: float


class Chi2(NamedTuple):
    """χ² of the cascade's three models: ``five_param``, ``one_orbit``, ``two_orbits`` (the keys
    of :data:`N_PARAMS`)."""

    five_param: float
    one_orbit: float
    two_orbits: float


class DetectionThreshold(NamedTuple):
    """The Δχ² threshold a source's planet was tested against: ``value`` ± ``err`` (0 for a
    fixed threshold), the false-alarm probability ``fap`` it was set at from ``n_null`` null
    fits (a fixed threshold: ``fap`` None, ``n_null`` 0)."""

    value: float
    err: float
    fap: float | None
    n_null: int


class AstrometricFit(NamedTuple):
    """The reported model's ``parallax_mas`` ± ``parallax_err_mas`` [mas] (least-squares error)
    and proper motions ``pmra_mas_yr`` (μα*), ``pmdec_mas_yr`` [mas/yr]."""

    parallax_mas: float
    parallax_err_mas: float
    pmra_mas_yr: float
    pmdec_mas_yr: float


class OrbitEstimate(NamedTuple):
    """One reported orbit: best-fit elements and their Laplace errors (standard deviations of
    the draws inside the prior's support; NaN without them): ``period_day``,
    ``period_err_day`` [d], ``ecc``, ``ecc_err``, ``a0_mas``, ``a0_err_mas`` [mas] (the
    photocentre's semi-major axis), ``inc_deg``, ``inc_err_deg`` [deg] and ``node_deg`` [deg],
    in [0, 180) (known modulo 180°)."""

    period_day: float
    period_err_day: float
    ecc: float
    ecc_err: float
    a0_mas: float
    a0_err_mas: float
    inc_deg: float
    inc_err_deg: float
    node_deg: float


class Solution(NamedTuple):
    """One source's result (module docstring). Not fitted (fewer than :data:`MIN_TRANSITS`
    valid transits): ``chi2``, ``reduced_chi2``, ``best_model``, ``delta_chi2*``,
    ``threshold``, ``astrometry`` and ``hessian_ok`` None, ``detected`` False.

    ``source_id``, ``n_transits`` (valid transits), ``host`` (:class:`Host`); ``chi2``
    (:class:`Chi2`), ``best_model`` (a key of :data:`N_PARAMS`: the two-orbit model for a binary
    with a detected planet, the one-orbit model for a binary or a detected single star's planet,
    else the five-parameter model) and its ``reduced_chi2`` (χ²/(n − parameters));
    ``delta_chi2_orbit`` (Δχ² of the first orbit) and ``delta_chi2`` (the planet's detection
    statistic); ``threshold`` (:class:`DetectionThreshold`); ``detected`` (Δχ² > threshold);
    ``astrometry`` (:class:`AstrometricFit`); ``binary`` (:class:`OrbitEstimate`, binaries only:
    the two-orbit model's first orbit with a detected planet, the one-orbit model's orbit
    without) and ``planet`` (:class:`OrbitEstimate`, detected planets only);
    ``planet_mass_mj`` ± ``planet_mass_err_mj`` [M_J] (NaN: no planet, no host mass or a
    parallax ≤ 0); ``phi_deg`` the
    two candidate mutual inclinations [deg] in ascending order, ``phi_err_deg`` their Laplace
    errors [deg] (binaries with a detected planet only); ``hessian_ok`` (the Hessian of the
    Laplace errors was positive definite; None: no orbit, no errors); ``span_day`` the data span
    [d] (NaN when not fitted). For plotting the reported model: ``epochs`` (the valid transits),
    ``linear`` (5 + 4k: Δα*, Δδ, ϖ [mas], μα*, μδ [mas/yr], (A, B, F, G) [mas] per orbit) and
    ``orbits`` ((P [d], e, T_peri [d from J2017.5]) per orbit) with their ``labels``.
    Gaia's view: ``gaia`` (:class:`.gaia_view.GaiaView`: AGIS's five-parameter solution,
    Gaia's statistics of each model, DR3's acceleration solutions, the solution type and, if
    asked, DR3's cuts).
    """

    source_id: int
    n_transits: int
    host: Host
    chi2: Chi2 | None
    reduced_chi2: float | None
    best_model: str | None
    delta_chi2_orbit: float | None
    delta_chi2: float | None
    threshold: DetectionThreshold | None
    detected: bool
    astrometry: AstrometricFit | None
    binary: OrbitEstimate | None
    planet: OrbitEstimate | None
    planet_mass_mj: float
    planet_mass_err_mj: float
    phi_deg: tuple[float, float] | None
    phi_err_deg: tuple[float, float] | None
    hessian_ok: bool | None
    span_day: float
    epochs: Epochs | None
    linear: np.ndarray | None
    orbits: list
    labels: list
    gaia: GaiaView | None = None


class _Fits(NamedTuple):
    """What every fitted source's solution reads: the cascade's fits ``res`` of the padded
    ``rows`` (:class:`~gaiacbp.astrometry.epochs.EpochBatch`), the trial periods' ``span`` [d],
    and the settings of the Laplace errors (``config``, ``n_samples``)."""

    res: CascadeResult
    rows: EpochBatch
    span: float
    config: FitConfig | None
    n_samples: int
    parallax_prior: tuple | None = None  # (μ, σ) (n,) [mas] of the fitted rows


# ----------------------------------------------------------------------------- fits


def _valid(e: Epochs) -> np.ndarray:
    return (np.isfinite(e.t) & np.isfinite(e.psi) & np.isfinite(e.parallax_factor)
            & np.isfinite(e.w) & np.isfinite(e.sigma) & (e.sigma > 0))


def fit_rows(t, psi, f, w, s, mask, is_binary, span, config=None, plx=None) -> CascadeResult:
    """The cascade on rows padded to a multiple of :data:`CHUNK` (one compiled shape);
    ``plx``: None or the parallax prior (μ, σ) (n,) [mas]."""
    n = t.shape[0]
    idx = pad_row_indices(np.arange(n), n + (-n % CHUNK))
    res = fit_cascade(t[idx], psi[idx], f[idx], w[idx], s[idx], mask[idx],
                      is_binary=np.asarray(is_binary)[idx], config=config, span_day=span,
                      chunk_size=CHUNK, bucket=False,
                      parallax_prior=None if plx is None else (plx[0][idx], plx[1][idx]))
    return take_systems(res, slice(None, n))


def _std(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.std(x)) if x.size > 1 else float("nan")


def null_statistics(key, res: CascadeResult, rows: EpochBatch, isb, *, n_null: int, span: float,
                    config=None, plx=None) -> np.ndarray:
    """The planet's Δχ² [n_src, n_null] of ``n_null`` null copies of each source's transits
    (module docstring, step 2): the fitted model without the planet plus noise, refitted by the
    cascade (``res``: the sources' fits; ``plx``: None or the parallax prior (μ, σ) (n,) [mas])."""
    t, psi, f, w, s, mask = rows
    n_src, width = t.shape
    eps = np.asarray(jax.random.normal(key, (n_src, n_null, width)))
    w0 = np.zeros((n_src, width))
    for j in np.flatnonzero(isb):
        orb = [(res.one.period_day[j, 0], res.one.ecc[j, 0], res.one.t_peri_day[j, 0])]
        w0[j] = np.asarray(design_matrix(t[j], psi[j], f[j], orb)) @ res.one.linear[j]
    wn = np.where(mask[:, None], w0[:, None] + s[:, None] * eps, 0.0)

    def rep(a):
        return np.repeat(a, n_null, axis=0)

    null = fit_rows(rep(t), rep(psi), rep(f), wn.reshape(-1, width), rep(s), rep(mask),
                    rep(isb), span, config, None if plx is None else (rep(plx[0]), rep(plx[1])))
    return np.asarray(null.delta_chi2_planet).reshape(n_src, n_null)


def _null_thresholds(key, res: CascadeResult, rows: EpochBatch, isb, *, n_null: int, fap: float,
                     span: float, config, plx=None) -> list[DetectionThreshold]:
    """Each source's threshold from ``n_null`` null copies of its transits (module docstring,
    step 2)."""
    null_d = null_statistics(key, res, rows, isb, n_null=n_null, span=span, config=config,
                             plx=plx)
    tail = min(0.5, max(0.1, 12.0 / n_null))
    thresholds = [false_alarm_threshold(null_d[j], fap, tail_fraction=tail)
                  for j in range(null_d.shape[0])]
    return [DetectionThreshold(float(th.value), float(th.error), fap, int(n_null))
            for th in thresholds]


def solve_sources(epochs: Sequence[Epochs], m1=np.nan, m2=np.nan, *, key,
                  source_ids: Sequence[int] | None = None, n_null: int = 64,
                  fap: float = SURVEY_FAP, threshold: float | None = None,
                  config: FitConfig | None = None, n_samples: int = 2000,
                  ccd: Sequence[CcdObservations | None] | None = None,
                  excess_noise_mas=np.nan, outliers: str = "none",
                  gaia_cuts: str = "none", parallax_prior=None) -> list[Solution]:
    """Fit, threshold and summarise every source (module docstring), and give Gaia's view of
    each (:func:`.gaia_view.gaia_view`).

    Parameters
    ----------
    epochs : one :class:`~gaiacbp.astrometry.epochs.Epochs` per source (t [d from J2017.5],
        ψ [rad], f_AL, w and σ [mas]; non-finite entries and σ ≤ 0 are dropped).
    m1, m2 : host masses [M☉], scalars or one per source (NaN: unknown; ``m2`` > 0 makes the
        source a binary, anything else a single star).
    key : a JAX PRNG key (null data and Laplace draws).
    source_ids : one id per source (default 0, 1, …).
    n_null : null fits per source for the threshold (at least 10).
    fap : false-alarm probability per source of the threshold (default :data:`SURVEY_FAP`).
    threshold : a fixed Δχ² threshold instead of null fits (then ``n_null`` is ignored).
    config : the cascade's :class:`~gaiacbp.astrometry.fitting.FitConfig`.
    n_samples : Laplace draws per source for the errors.
    ccd : per source its CCD observations (None: the transits are all there is), for AGIS's
        five-parameter solution and Gaia's statistics.
    excess_noise_mas : AGIS's excess noise ε [mas] per source (or one for all; NaN: none), in
        the weights of the five-parameter solution.
    outliers : the five-parameter solution's outlier rule (:data:`.agis.OUTLIER_MODES`).
    gaia_cuts : ``"none"`` or ``"dr3"``: DR3's acceptance cascade beside the Δχ² rule.
    parallax_prior : (μ, σ) [mas], scalars or one per source (σ NaN: none): a Gaussian prior on
        the parallax in every fit (cascade, null fits, Laplace errors); an eccentricity prior
        is ``config.ecc_prior`` (:mod:`.fitting.core`).

    Returns
    -------
    One :class:`Solution` per source, in order; sources with fewer than 14 valid transits are
    not fitted (their solution says so: ``chi2`` None).
    """
    n_src = len(epochs)
    ids = list(range(n_src)) if source_ids is None else [int(i) for i in source_ids]
    m1 = np.broadcast_to(np.asarray(m1, float), (n_src,))
    m2 = np.broadcast_to(np.asarray(m2, float), (n_src,))
    is_bin = np.nan_to_num(m2, nan=0.0) > 0
    m_host = m1 + np.where(is_bin, m2, 0.0)  # NaN when unknown
    hosts = [Host(m1[i], m2[i], bool(is_bin[i]), m_host[i]) for i in range(n_src)]
    if threshold is None and n_null < 10:
        raise ValueError(f"n_null={n_null}: at least 10 null fits are needed for a threshold")
    clean = [Epochs(*(np.asarray(a, float)[_valid(e)] for a in e)) for e in epochs]
    n_obs = np.array([len(e.t) for e in clean])
    fit_idx = np.flatnonzero(n_obs >= MIN_TRANSITS)
    out: list[Solution | None] = [None] * n_src
    for i in np.flatnonzero(n_obs < MIN_TRANSITS):
        out[i] = _not_fitted(ids[i], n_obs[i], hosts[i])
    ccd = [None] * n_src if ccd is None else list(ccd)
    eps = np.broadcast_to(np.asarray(excess_noise_mas, float), (n_src,))
    if fit_idx.size == 0:
        return [_with_gaia(out[i], clean[i], ccd[i], eps[i], outliers, gaia_cuts)
                for i in range(n_src)]
    fitted = [clean[i] for i in fit_idx]
    width = fit_width(int(n_obs[fit_idx].max()))
    if threshold is None:
        check_null_memory(fit_idx.size, n_null, width)
    span = snapped_span(max(float(e.t.max() - e.t.min()) for e in fitted))
    rows = pad_epochs(fitted, n_max=width)
    isb = is_bin[fit_idx]
    plx = None
    if parallax_prior is not None:
        plx = tuple(np.broadcast_to(np.asarray(a, float), (n_src,))[fit_idx]
                    for a in parallax_prior)
    res = fit_rows(*rows, isb, span, config, plx)
    k_null, k_post = jax.random.split(key)
    if threshold is None:
        thresholds = _null_thresholds(k_null, res, rows, isb, n_null=n_null, fap=fap, span=span,
                                      config=config, plx=plx)
    else:
        thresholds = [DetectionThreshold(float(threshold), 0.0, None, 0)] * fit_idx.size
    keys = jax.random.split(k_post, fit_idx.size)
    fits = _Fits(res, rows, span, config, n_samples, plx)
    for j, i in enumerate(fit_idx):
        out[i] = _solution(fits, j, ids[i], hosts[i], thresholds[j], keys[j])
    return [_with_gaia(out[i], clean[i], ccd[i], eps[i], outliers, gaia_cuts)
            for i in range(n_src)]


def _with_gaia(sol: Solution, e: Epochs, ccd, eps: float, outliers: str,
               gaia_cuts: str) -> Solution:
    return sol._replace(gaia=gaia_view(sol, e, ccd, eps, outliers=outliers,
                                       gaia_cuts=gaia_cuts))


# ----------------------------------------------------------------------------- solutions


def _not_fitted(sid, n, host: Host) -> Solution:
    nan = float("nan")
    return Solution(source_id=int(sid), n_transits=int(n), host=host, chi2=None,
                    reduced_chi2=None, best_model=None, delta_chi2_orbit=None, delta_chi2=None,
                    threshold=None, detected=False, astrometry=None, binary=None, planet=None,
                    planet_mass_mj=nan, planet_mass_err_mj=nan, phi_deg=None, phi_err_deg=None,
                    hessian_ok=None, span_day=nan, epochs=None, linear=None, orbits=[],
                    labels=[])


def _estimate(sol, j, slot, post, keep) -> OrbitEstimate:
    """Best-fit elements of orbit ``sol`` (row j) with Laplace errors from draw slot ``slot``."""
    nan = float("nan")
    errs = (nan, nan, nan, nan)
    if post is not None:
        errs = (_std(post.period_day[keep, slot]), _std(post.ecc[keep, slot]),
                _std(post.a_mas[keep, slot]), float(np.degrees(_std(post.inc[keep, slot]))))
    return OrbitEstimate(float(sol.period_day[j]), errs[0], float(sol.ecc[j]), errs[1],
                         float(sol.a_mas[j]), errs[2], float(np.degrees(sol.inc[j])), errs[3],
                         float(np.degrees(sol.node[j])))


def _planet_mass(planet: OrbitEstimate, plx: float, host: Host, post, keep):
    """The planet's mass and its Laplace error [M_J] (NaN without a host mass or a parallax
    > 0)."""
    nan = float("nan")
    if not np.isfinite(host.m_host_msun):
        return nan, nan
    mass = float(planet_mass_from_reflex(planet.a0_mas, plx, planet.period_day,
                                         host.m_host_msun))
    mass_err = _std(post.mass_mj[keep])
    if plx <= 0:
        return nan, nan
    return mass, mass_err


def _mutual_inclination(binary: OrbitEstimate, planet: OrbitEstimate, post, keep):
    """The two candidates Φ [deg] of the best fit, ascending, and the Laplace errors of each."""
    cands = np.degrees(np.asarray(mutual_inclination_candidates(
        np.radians(binary.inc_deg), np.radians(binary.node_deg),
        np.radians(planet.inc_deg), np.radians(planet.node_deg))))
    p1, p2 = (np.degrees(x[keep]) for x in mutual_inclinations(post))
    errs = np.array([_std(p1), _std(p2)])
    med = np.array([np.median(p1), np.median(p2)])
    return (tuple(sorted(float(c) for c in cands)),
            tuple(float(e) for e in errs[np.argsort(med)]))


def _laplace_errors(fits: _Fits, j: int, two_orbit: bool, host: Host, key):
    """Laplace draws of source ``j``'s reported model, and which lie inside the support."""
    t, psi, f, w, s, mask = (a[j] for a in fits.rows)
    m_host = host.m_host_msun
    post = laplace_posterior(EpochBatch(t, psi, f, w, s, mask), take_systems(fits.res, j),
                             is_binary=two_orbit,
                             m_bin=float(m_host) if np.isfinite(m_host) else 1.0, key=key,
                             n_samples=fits.n_samples, config=fits.config, span_day=fits.span,
                             parallax_prior=None if fits.parallax_prior is None
                             else tuple(a[j] for a in fits.parallax_prior))
    return post, np.isfinite(post.log_weight)


def _solution(fits: _Fits, j: int, sid, host: Host, threshold: DetectionThreshold,
              key) -> Solution:
    """Source ``j`` of the fitted rows (module docstring, steps 3 and 4)."""
    res = fits.res
    t, psi, f, w, s, mask = (a[j] for a in fits.rows)
    n = int(mask.sum())
    chi2 = Chi2(float(res.five.chi2[j]), float(res.one.chi2[j]), float(res.two.chi2[j]))
    d_planet = float(res.delta_chi2_planet[j])
    detected = bool(d_planet > threshold.value)
    if host.is_binary:
        best = "two_orbits" if detected else "one_orbit"
    else:
        best = "one_orbit" if detected else "five_param"
    fit = {"five_param": res.five, "one_orbit": res.one, "two_orbits": res.two}[best]
    n_orb = {"five_param": 0, "one_orbit": 1, "two_orbits": 2}[best]
    lin = np.asarray(fit.linear[j])
    cov = np.asarray(fit.linear_cov[j])
    orbits = [(float(fit.period_day[j, k]), float(fit.ecc[j, k]), float(fit.t_peri_day[j, k]))
              for k in range(n_orb)]
    labels = (["binary", "planet"] if host.is_binary else ["planet"])[:n_orb]
    post = keep = None
    if n_orb > 0:
        post, keep = _laplace_errors(fits, j, bool(host.is_binary and detected), host, key)
    binary = planet = phi = phi_err = None
    mass = mass_err = float("nan")
    if host.is_binary:
        sol, slot = (orbit_solution(res.two, 0), 0) if detected else (orbit_solution(res.one, 0), 1)
        binary = _estimate(sol, j, slot, post, keep)
    if detected:
        sol = orbit_solution(res.two, 1) if host.is_binary else orbit_solution(res.one, 0)
        planet = _estimate(sol, j, 1, post, keep)
        mass, mass_err = _planet_mass(planet, float(lin[2]), host, post, keep)
        if binary is not None:
            phi, phi_err = _mutual_inclination(binary, planet, post, keep)
    return Solution(
        source_id=int(sid), n_transits=n, host=host, chi2=chi2,
        reduced_chi2=getattr(chi2, best) / max(n - N_PARAMS[best], 1), best_model=best,
        delta_chi2_orbit=float(res.delta_chi2_orbit[j]), delta_chi2=d_planet,
        threshold=threshold, detected=detected,
        astrometry=AstrometricFit(float(lin[2]), float(np.sqrt(cov[2, 2])), float(lin[3]),
                                  float(lin[4])),
        binary=binary, planet=planet, planet_mass_mj=mass, planet_mass_err_mj=mass_err,
        phi_deg=phi, phi_err_deg=phi_err,
        hessian_ok=None if post is None else bool(post.hessian_ok),
        span_day=float(t[mask].max() - t[mask].min()),
        epochs=Epochs(t[mask], psi[mask], f[mask], w[mask], s[mask]), linear=lin, orbits=orbits,
        labels=labels)


__all__ = [
    "CHUNK",
    "MIN_TRANSITS",
    "SURVEY_FAP",
    "check_null_memory",
    "fit_rows",
    "fit_width",
    "null_statistics",
    "AstrometricFit",
    "Chi2",
    "DetectionThreshold",
    "Host",
    "OrbitEstimate",
    "Solution",
    "snapped_span",
    "solve_sources",
]
