r"""The paper's yield forecast: detections per 5-pc shell to 200 pc (Sahlmann et al. 2015, §3).

For shell s (radii r_in, r_out):

.. math::
    N_{★,s} = ρ \tfrac{4π}{3}(r_{out}^3 − r_{in}^3),\quad
    N_{bin,s} = N_{★,s}\, f_{bin}\, F_P(T/k),\quad N_{p,s} = η N_{bin,s},\quad
    N_{CBP,s} = N_{p,s}\, \bar r_{det,s},

with F_P the fraction of binary periods below T/k (the planet period k P_bin must be covered by
the mission) and r̄_det,s the mean over the shell's synthetic binaries of S(M_lim | Λ),
computed by :func:`gaiacbp.yields.selection.expected_yield` — the same function the likelihood uses.
Binaries are placed at the shell's outer radius (the paper's conservative choice) or uniformly
in volume within it (``forecast.placement``).

With a period-ratio population (``planets.period_ratio_law = "powerlaw"``) the planets of a
binary spread over k ∈ [k_crit, R k_crit]: the sample is drawn below T/k_crit,min (the smallest
critical ratio of the stability rule), and r_det,j becomes C_j, the detected fraction integrated
over k (:func:`gaiacbp.yields.periods.detected_fractions`, the same Q̂ as the likelihood's).

Monte-Carlo sample: each shell gets its own accessible binaries, ``n_binaries`` in all in
proportion to N_bin,s but at least ``min_per_shell``. The sample is split into ``n_batches``
interleaved batches; the Monte-Carlo standard error of a total is the scatter of the batch
estimates over √n_batches.

Also per shell: ``r_resolved``, the fraction of binaries with projected separation > 30 mas and
ΔG < 2 (which Gaia may resolve), and ``r_snr100``, the fraction whose own photocentre orbit has
S/N > 100.
"""

import math
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp.config import ForecastConfig, GaiaConfig, ModelConfig
from gaiacbp.io import check_memory
from gaiacbp.physics.orbits import binary_signals, snr
from gaiacbp.physics.photometry import distance_modulus
from gaiacbp.physics.precision import sigma_m
from gaiacbp.population.binaries import draw_binaries, period_fraction
from gaiacbp.population.periods import min_critical_ratio

from .pdet import detection_model
from .periods import binary_geometry, detected_fractions
from .selection import N_MOMENTS, compress_levels, detection_levels, detection_sum, mass_grid

CUMULATIVE_RADII_PC: tuple[float, ...] = (50.0, 100.0, 150.0, 200.0)
# peak memory per Monte-Carlo binary of the forecast (float64, CPU): the slope of the peak
# resident set between 10^6 and 10^7 binaries is 270 bytes (run_forecast with return_sample)
BYTES_PER_BINARY: int = 300


def survey_sigma_m(g_mag, vi, gaia: GaiaConfig):
    """σ_m [µas] of binaries of system magnitude ``g_mag`` and colour ``vi`` under ``gaia``.

    Parameters
    ----------
    g_mag : float or array
        Apparent G magnitude of the system [mag].
    vi : float, array or None
        Its colour V − I_C [mag]; used only with ``gaia.colour_term``.
    gaia : GaiaConfig
        ``precision`` (the σ_m model), ``precision_scale`` and ``colour_term``.

    Returns
    -------
    float or array
        σ_m [µas].
    """
    return sigma_m(g_mag, vi if gaia.colour_term else None, model=gaia.precision,
                   scale=gaia.precision_scale)


@dataclass(frozen=True)
class ShellPlan:
    """Static layout of the forecast: shells and the Monte-Carlo sample per shell.

    Attributes
    ----------
    r_in, r_out : numpy.ndarray
        Inner and outer radius of each shell [pc].
    n_star : numpy.ndarray
        Stars per shell, N★,s.
    n_bin_acc : numpy.ndarray
        Accessible binaries per shell, N_bin,s.
    n_sample : numpy.ndarray
        Monte-Carlo binaries drawn per shell (int).
    shell_of : numpy.ndarray
        Shell index of every sampled binary.
    batch_of : numpy.ndarray
        Batch index of every sampled binary.
    p_max_day : float
        Longest accessible binary period [d] (:func:`accessible_p_max`).
    """

    r_in: np.ndarray
    r_out: np.ndarray
    n_star: np.ndarray
    n_bin_acc: np.ndarray
    n_sample: np.ndarray
    shell_of: np.ndarray  # shell index of every sampled binary
    batch_of: np.ndarray  # batch index of every sampled binary
    p_max_day: float


def check_forecast_memory(model: ModelConfig) -> None:
    """Refuse (:func:`gaiacbp.io.check_memory`) a forecast whose sample would not fit in
    memory, before anything is allocated. Estimate, in bytes:
    ``BYTES_PER_BINARY (n_binaries + n_shell min_per_shell) + 8 n_shell n_batches G (K + 1)`` —
    the Monte-Carlo binaries (an upper bound on their number) and their compression per shell
    and batch (G ln-mass bins, K moments; 1 MB per shell for the fiducial model)."""
    f = model.forecast
    n_shell = int(round(f.r_max_pc / f.shell_width_pc))
    n_bins = len(forecast_edges(model)) - 1
    per_shell = f.min_per_shell * BYTES_PER_BINARY + 8 * f.n_batches * n_bins * (N_MOMENTS + 1)
    n_rows = f.n_binaries + n_shell * f.min_per_shell
    if n_shell * per_shell >= f.n_binaries * BYTES_PER_BINARY:
        setting = (f"forecast.r_max_pc = {f.r_max_pc:g} (with forecast.shell_width_pc = "
                   f"{f.shell_width_pc:g}: {n_shell:.3g} shells)")
    else:
        setting = f"forecast.n_binaries = {f.n_binaries}"
    check_memory(n_shell * per_shell + f.n_binaries * BYTES_PER_BINARY,
                 f"the forecast would draw ~{n_rows:.3g} Monte-Carlo binaries", setting)


def accessible_p_max(model: ModelConfig) -> float:
    """Longest binary period [d] whose planets can be detected: x_max T/k for a fixed k (x_max
    = 1, the mission covering the planet's period, for the step criterion; the largest P_p/T of
    an injection–recovery table), T/k_crit,min for the period-ratio population (planets at
    k ≥ k_crit; binaries above it are counted by their share F_P of the period law and host no
    detectable planet)."""
    p, g = model.planets, model.gaia
    if p.has_period_law:
        return g.duration_day / min_critical_ratio(p.stability)
    return float(detection_model(model).x_max) * g.duration_day / p.period_ratio


def plan_shells(model: ModelConfig) -> ShellPlan:
    """The shells of ``model``'s forecast and the Monte-Carlo sample of each.

    Parameters
    ----------
    model : ModelConfig
        Its ``forecast`` (``r_max_pc``, ``shell_width_pc`` [pc], ``n_binaries``,
        ``min_per_shell``, ``n_batches``), ``binaries``, ``planets`` and ``gaia`` settings.

    Returns
    -------
    ShellPlan

    Raises
    ------
    gaiacbp.io.InputError
        If the sample would not fit in memory (:func:`check_forecast_memory`).
    ValueError
        If no binary of the period law is accessible.
    """
    f, b, p, g = model.forecast, model.binaries, model.planets, model.gaia
    check_forecast_memory(model)
    n_shell = int(round(f.r_max_pc / f.shell_width_pc))
    r_out = f.shell_width_pc * np.arange(1, n_shell + 1)
    r_in = r_out - f.shell_width_pc
    n_star = b.density_pc3 * 4.0 / 3.0 * math.pi * (r_out**3 - r_in**3)
    p_max = accessible_p_max(model)
    frac = float(jax.jit(period_fraction)(b, p_max))  # one program, not a dozen eager ops
    if frac <= 0.0:
        k = min_critical_ratio(p.stability) if p.has_period_law else p.period_ratio
        raise ValueError(
            f"no accessible binaries: planet period {k:g} x P_bin never fits in "
            f"{g.duration_yr} yr for P_bin >= {b.p_min_day} d"
        )
    n_bin_acc = n_star * b.binary_fraction * frac
    share = f.n_binaries * n_bin_acc / n_bin_acc.sum()
    n_sample = np.maximum(f.min_per_shell, np.round(share)).astype(int)
    shell_of = np.repeat(np.arange(n_shell), n_sample)
    batch_of = np.concatenate([np.arange(n) % f.n_batches for n in n_sample])
    return ShellPlan(r_in, r_out, n_star, n_bin_acc, n_sample, shell_of, batch_of, p_max)


class _ShellSettings(NamedTuple):
    """The forecast settings that the compiled shell sums compute with (not the seed)."""

    placement: str
    n_batches: int
    resolve_sep_mas: float
    resolve_delta_g: float
    binary_snr: float


def _shell_settings(f: ForecastConfig) -> _ShellSettings:
    return _ShellSettings(f.placement, f.n_batches, f.resolve_sep_mas, f.resolve_delta_g,
                          f.binary_snr)


@partial(jax.jit, static_argnames=("shells", "gaia", "planets", "binaries", "p_max_day",
                                   "n_total", "n_shell", "edges_key"))
def _shell_sums(key, mf, eta, r_in, r_out, shell_of, batch_of, detection, *, shells, gaia,
                planets, binaries, p_max_day, n_total, n_shell, edges_key):
    """The shells' sums over the drawn binaries, compiled per setting that it computes with
    (the Gaia, planet and binary sections of the model and the shells' settings; not the
    seed, the sampler or the title)."""
    f, g, p = shells, gaia, planets
    k_bin, k_r = jax.random.split(key)
    bins = draw_binaries(k_bin, binaries, n_total, p_max_day=p_max_day)
    lo, hi = r_in[shell_of], r_out[shell_of]
    if f.placement == "outer":
        d = hi
    else:
        u = jax.random.uniform(k_r, (n_total,))
        d = (lo**3 + u * (hi**3 - lo**3)) ** (1.0 / 3.0)
    m_bin = bins["m1"] + bins["m2"]
    sig = survey_sigma_m(bins["abs_g"] + distance_modulus(d), bins["vi"], g)
    edges = jnp.asarray(edges_key)
    n_batch = f.n_batches
    if p.has_period_law:  # r_det,j = C_j, the fraction over k (gaiacbp.yields.periods)
        log_span = math.log(p.period_ratio_span)
        geom = binary_geometry(m_bin, bins["m2"] / m_bin, bins["e_bin"], bins["p_bin"], d, sig,
                               g.n_meas, rule=p.stability, log_span=log_span,
                               snr_threshold=g.snr_threshold, duration_day=g.duration_day)
        frac = detected_fractions(geom, edges, mf, p.period_ratio_slope, log_span)
        det = jax.ops.segment_sum(frac, batch_of * n_shell + shell_of,
                                  num_segments=n_batch * n_shell).reshape(n_batch, n_shell)
        m_lim = jnp.exp(geom.w)  # the limit at the stability limit k_crit
        bins = bins | {"k_crit": geom.k_crit, "tau": geom.tau}
    else:
        levels = detection_levels(m_bin, bins["p_bin"], d, sig, g.n_meas,
                                  period_ratio=p.period_ratio, detection=detection)
        cs = compress_levels(levels, edges, segments=batch_of * n_shell + shell_of,
                             n_segments=n_batch * n_shell)
        det = detection_sum(cs, mf).reshape(n_batch, n_shell)
        m_lim = levels.m_lim[0]  # the limit at the lowest S/N level (the step's M_lim)
        bins = bins | {"level_m_lim": levels.m_lim, "level_weight": levels.weight}
    # binaries' own signals: resolvability and photocentre S/N
    sig_b = binary_signals(bins["m1"], bins["m2"], bins["p_bin"], d, bins["beta"])
    cos_u, sin_u = jnp.cos(bins["phase"]), jnp.sin(bins["phase"])
    sep = sig_b["a_rel_mas"] * jnp.sqrt(cos_u**2 + (bins["cos_i"] * sin_u) ** 2)
    resolved = (sep > f.resolve_sep_mas) & (bins["delta_g"] < f.resolve_delta_g)
    strong = snr(sig_b["alpha_uas"], sig, g.n_meas) > f.binary_snr

    def per_shell(x):
        return jax.ops.segment_sum(x.astype(float), shell_of, num_segments=n_shell)

    return eta * det, per_shell(resolved), per_shell(strong), bins, m_lim, d


@dataclass(frozen=True)
class Forecast:
    """Result of :func:`run_forecast`: per-shell arrays and totals (plain floats).

    Attributes
    ----------
    shell_in_pc, shell_out_pc : numpy.ndarray
        Inner and outer radius of each shell [pc].
    n_star : numpy.ndarray
        Stars per shell, N★,s.
    n_bin_acc : numpy.ndarray
        Accessible binaries per shell, N_bin,s.
    n_planet : numpy.ndarray
        Planets per shell, N_p,s = η N_bin,s.
    r_det_mean : numpy.ndarray
        Mean detected fraction per shell, r̄_det,s (dimensionless).
    n_detected : numpy.ndarray
        Expected detections per shell, N_CBP,s = N_p,s r̄_det,s.
    r_resolved : numpy.ndarray
        Fraction of the shell's binaries with projected separation > ``forecast.resolve_sep_mas``
        [mas] and ΔG < ``forecast.resolve_delta_g`` [mag].
    r_snr100 : numpy.ndarray
        Fraction of the shell's binaries whose own photocentre orbit has S/N >
        ``forecast.binary_snr``.
    total_detected : float
        Expected detections in all shells.
    total_detected_mc_err : float
        Its Monte-Carlo standard error.
    cumulative_detected : dict of str to float
        Expected detections within 50, 100, 150 and 200 pc, keyed ``"50"``, ``"100"``, ...
    n_sample : numpy.ndarray
        Monte-Carlo binaries per shell (int).
    model : ModelConfig
        The model that was run.
    """

    shell_in_pc: np.ndarray
    shell_out_pc: np.ndarray
    n_star: np.ndarray
    n_bin_acc: np.ndarray
    n_planet: np.ndarray
    r_det_mean: np.ndarray
    n_detected: np.ndarray
    r_resolved: np.ndarray
    r_snr100: np.ndarray
    total_detected: float
    total_detected_mc_err: float
    cumulative_detected: dict[str, float]
    n_sample: np.ndarray
    model: ModelConfig

    @property
    def n_bin_acc_total(self) -> float:
        return float(self.n_bin_acc.sum())

    @property
    def n_planet_total(self) -> float:
        return float(self.n_planet.sum())

    @property
    def n_star_total(self) -> float:
        return float(self.n_star.sum())

    def to_json(self) -> dict:
        keys = ("n_star", "n_bin_acc", "n_planet", "r_det_mean", "n_detected", "r_resolved",
                "r_snr100")
        shells = []
        for i in range(len(self.shell_in_pc)):
            row = {"shell_in_pc": float(self.shell_in_pc[i]),
                   "shell_out_pc": float(self.shell_out_pc[i])}
            row.update({k: float(getattr(self, k)[i]) for k in keys})
            shells.append(row)
        return {
            "shells": shells,
            "total_detected": self.total_detected,
            "total_detected_mc_err": self.total_detected_mc_err,
            "cumulative_detected": self.cumulative_detected,
            "n_bin_acc_total": self.n_bin_acc_total,
            "n_planet_total": self.n_planet_total,
        }

    def table(self):
        """Per-shell astropy QTable with units."""
        import astropy.units as u
        from astropy.table import QTable

        t = QTable()
        t["shell_in"] = self.shell_in_pc * u.pc
        t["shell_out"] = self.shell_out_pc * u.pc
        for k in ("n_star", "n_bin_acc", "n_planet", "r_det_mean", "n_detected", "r_resolved",
                  "r_snr100"):
            t[k] = getattr(self, k)
        t.meta["model"] = self.model.source
        t.meta["total_detected"] = self.total_detected
        t.meta["total_detected_mc_err"] = self.total_detected_mc_err
        t.meta["cumulative_detected"] = self.cumulative_detected
        return t


def forecast_edges(model: ModelConfig):
    """The ln-mass bin edges of ``model``'s forecast (:func:`mass_grid`).

    Parameters
    ----------
    model : ModelConfig
        Its ``planets`` give M_min, M_cap and the breaks M_turn and M_max [M_J].

    Returns
    -------
    jax.Array
        Ascending bin edges in ln M [ln M_J].
    """
    p = model.planets
    return mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_turn_mj, p.mass_max_mj))


def run_forecast(model: ModelConfig, *, seed: int | None = None, mass_function=None,
                 return_sample: bool = False):
    """Run the shell computation for ``model`` (``seed`` overrides ``forecast.seed``).

    ``mass_function`` replaces the model's (same edges: M_min and M_cap must be unchanged);
    ``return_sample`` also returns the drawn binaries, their distances and M_lim.

    Parameters
    ----------
    model : ModelConfig
        The model.
    seed : int, optional
        Seed of the Monte-Carlo sample (default ``forecast.seed``).
    mass_function : MassFunction, optional
        The mass function to use (masses [M_J]; default the model's).
    return_sample : bool, optional
        Also return the sample (default False).

    Returns
    -------
    Forecast
        Per-shell arrays and totals.
    dict of numpy.ndarray
        Only with ``return_sample``: the columns of
        :func:`gaiacbp.population.binaries.draw_binaries` (``m1``, ``m2`` [M☉], ``p_bin`` [d],
        ...), ``distance`` [pc], ``m_lim`` [M_J] (at k_crit for a period-ratio population, at the
        lowest S/N level otherwise), ``shell`` (index), and ``k_crit`` and ``tau`` (period-ratio
        population) or ``level_m_lim`` [M_J] and ``level_weight`` (otherwise).

    Raises
    ------
    gaiacbp.io.InputError
        If the sample would not fit in memory.
    ValueError
        If no binary of the period law is accessible.
    """
    plan = plan_shells(model)
    p = model.planets
    mf = model.planets.mass_function() if mass_function is None else mass_function
    key = jax.random.key(model.forecast.seed if seed is None else seed)
    edges = tuple(np.asarray(forecast_edges(model)).tolist())
    det, n_res, n_strong, bins, m_lim, d = _shell_sums(
        key, mf, 1.0, jnp.asarray(plan.r_in), jnp.asarray(plan.r_out),
        jnp.asarray(plan.shell_of), jnp.asarray(plan.batch_of), detection_model(model),
        shells=_shell_settings(model.forecast), gaia=model.gaia, planets=model.planets,
        binaries=model.binaries, p_max_day=accessible_p_max(model),
        n_total=int(plan.n_sample.sum()), n_shell=len(plan.r_out), edges_key=edges,
    )
    det = np.asarray(det)  # [batch, shell] Σ S over each batch's binaries
    n_bs = np.stack([np.bincount(plan.shell_of[plan.batch_of == b], minlength=len(plan.r_out))
                     for b in range(model.forecast.n_batches)])
    r_det = det.sum(0) / plan.n_sample
    n_planet = p.occurrence * plan.n_bin_acc
    n_det = n_planet * r_det
    batch_totals = (n_planet * det / np.maximum(n_bs, 1)).sum(1)
    mc_err = float(batch_totals.std(ddof=1) / math.sqrt(len(batch_totals)))
    cum = {f"{r:g}": float(n_det[plan.r_out <= r + 1e-9].sum()) for r in CUMULATIVE_RADII_PC}
    result = Forecast(
        shell_in_pc=plan.r_in, shell_out_pc=plan.r_out, n_star=plan.n_star,
        n_bin_acc=plan.n_bin_acc, n_planet=n_planet, r_det_mean=r_det, n_detected=n_det,
        r_resolved=np.asarray(n_res) / plan.n_sample,
        r_snr100=np.asarray(n_strong) / plan.n_sample,
        total_detected=float(n_det.sum()), total_detected_mc_err=mc_err,
        cumulative_detected=cum, n_sample=plan.n_sample, model=model,
    )
    if return_sample:
        return result, {k: np.asarray(v) for k, v in bins.items()} | {
            "distance": np.asarray(d), "m_lim": np.asarray(m_lim), "shell": plan.shell_of}
    return result


__all__ = [
    "BYTES_PER_BINARY",
    "CUMULATIVE_RADII_PC",
    "Forecast",
    "ShellPlan",
    "accessible_p_max",
    "check_forecast_memory",
    "forecast_edges",
    "plan_shells",
    "run_forecast",
    "survey_sigma_m",
]
