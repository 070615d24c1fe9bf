r"""Injection–recovery: which circumbinary planets does the epoch-level fit find?

One batch of an injection campaign draws ``n`` binaries from a binary population
(:func:`gaiacbp.population.binaries.draw_binaries`: masses, mass ratios, eccentricities and
photometry; distances uniform in volume to ``r_max_pc``; positions isotropic on the sky), gives
each a planet, simulates its transits and fits them:

* the planet is placed on the grid of the detection-probability table, not drawn from a mass
  function: its period P_p = x T with x = P_p/T log-uniform on ``x_range`` (T the mission's
  length), the binary at P_bin = P_p/k (k = ``period_ratio``), and its mass set so that the
  **analytic** S/N of the yield model, a₁,ₚ √N_m/σ_m (:func:`gaiacbp.physics.orbits.mass_limit_mj`
  inverted exactly; N_m and σ_m(G) of the mission and precision model), is log-uniform on
  ``snr_range``; e_p ~ U(0, ``e_planet_max``), orientations isotropic;
* transits from the scanning law as flown over the mission's window, with the DR4 fraction of
  lost transits, each with the σ_m of the yield model (so the epoch S/N differs from the
  analytic one only through the number of transits the scanning law gives that sky position),
  and the cascade (:func:`gaiacbp.astrometry.observe.observe` and
  :func:`gaiacbp.astrometry.observe.search`, the path the epoch-level mocks share): the
  statistics of the one- and two-orbit models are kept, so that the threshold can be chosen
  afterwards.

A *null* batch does the same with no planet and the binaries at the periods of the population's
own law (1 d – 10 yr for the paper's): its Δχ² of a second orbit are the false-alarm
distribution of the binaries a survey fits
(:func:`gaiacbp.astrometry.fitting.false_alarm_threshold`).

:func:`recovered` decides detection by what a survey of known binaries can check: the
two-orbit model is significant (Δχ² = χ²₁ − χ²₂, the weaker orbit's, above the threshold) and its
inner orbit is the binary's (its period within a factor ``period_tolerance`` of the known P_bin);
the outer orbit is then the planet candidate, at whatever period the fit found. Binaries with
P_bin below the fitter's shortest trial period (2 d) are not searched (their planets, at
P_p < 12 d, have signals far below Gaia's reach anyway). The epoch-level
mocks (:mod:`gaiacbp.inference.epoch_mock`) detect by the same rule, so that the table's P_det is
the probability of what enters their detection lists. (A planet around a binary whose photocentre
barely moves, f ≈ β, shows as a lone orbit and is not counted: conservative.)

Every draw comes from the batch's key (``campaign.batch_key(seed, index)``), so a batch's result
depends on neither the number of workers nor the order of the batches.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp.physics.orbits import mass_limit_mj
from gaiacbp.physics.photometry import distance_modulus
from gaiacbp.physics.precision import sigma_m
from gaiacbp.population.binaries import BinaryPopulation, draw_binaries, draw_distances

from .detection import snapped_span
from .fitting import FitConfig
from .model import CircumbinarySystem
from .observe import FIT_CHUNK, observe, search
from .scanning import DR4_LOSS_FRACTION, WINDOWS

PERIOD_TOLERANCE = 1.25  # the inner orbit within this factor of the known P_bin


class InjectionSettings(NamedTuple):
    """What an injection batch draws and how it measures (plain values: a campaign parameter).

    ``window``: the scanning law's mission window (``"nominal"``, ``"dr4"``, ``"dr5"``);
    ``duration_day`` T and ``n_meas`` N_m, ``precision``, ``colour_term``, ``precision_scale``:
    the analytic S/N of the yield model; ``period_ratio`` k = P_p/P_bin.
    """

    population: BinaryPopulation
    window: str = "dr4"
    duration_day: float = 5.5 * 365.25
    n_meas: int = 77
    precision: str = "paper2015"
    colour_term: bool = True
    precision_scale: float = 1.0
    period_ratio: float = 6.0
    r_max_pc: float = 200.0
    snr_range: tuple[float, float] = (3.0, 100.0)
    x_range: tuple[float, float] = (0.02, 3.0)
    e_planet_max: float = 0.0
    loss_fraction: float = DR4_LOSS_FRACTION


def _log_uniform(key, n, lo_hi):
    lo, hi = (float(v) for v in lo_hi)
    return jnp.exp(jax.random.uniform(key, (n,), minval=np.log(lo), maxval=np.log(hi)))


def draw_injections(key, n: int, s: InjectionSettings, *, planets: bool = True):
    """``n`` systems of ``s`` (module docstring): ``(system, ra_deg, dec_deg, truth)`` with
    ``truth`` a dict of NumPy arrays (``snr`` the analytic S/N, ``x`` = P_p/T, ``m_planet_mj``,
    ``p_planet``, ``p_bin``, ``sigma_m`` [µas], ``m_bin``, ``distance``, ``gmag``)."""
    ks = jax.random.split(key, 8)
    x = _log_uniform(ks[0], n, s.x_range)
    target = _log_uniform(ks[1], n, s.snr_range)
    p_planet = x * s.duration_day
    bins = draw_binaries(ks[2], s.population, n)
    # planet hosts at P_bin = P_p/k; nulls at the population's own periods (the binaries a
    # survey fits, down to its shortest)
    p_bin = p_planet / s.period_ratio if planets else bins["p_bin"]
    distance = draw_distances(ks[3], s.r_max_pc, n)
    gmag = bins["abs_g"] + distance_modulus(distance)
    sig = sigma_m(gmag, bins["vi"] if s.colour_term else None, model=s.precision,
                  scale=s.precision_scale)
    m_bin = bins["m1"] + bins["m2"]
    m_p = mass_limit_mj(m_bin, p_planet, distance, sig, s.n_meas, target)
    ra = jax.random.uniform(ks[4], (n,), minval=0.0, maxval=360.0)
    dec = jnp.degrees(jnp.arcsin(jax.random.uniform(ks[5], (n,), minval=-1.0, maxval=1.0)))
    e_p = jax.random.uniform(ks[6], (n,), maxval=s.e_planet_max)
    m_p = m_p if planets else jnp.zeros(n)
    system = CircumbinarySystem(m1=bins["m1"], m2=bins["m2"], p_bin=p_bin, e_bin=bins["e_bin"],
                                m_planet_mj=m_p, p_planet=p_planet, e_planet=e_p,
                                distance=distance, beta=bins["beta"], gmag=gmag,
                                pmra=jnp.zeros(n), pmdec=jnp.zeros(n))
    truth = {"snr": target if planets else jnp.zeros(n), "x": x, "m_planet_mj": m_p,
             "p_planet": p_planet, "p_bin": p_bin, "sigma_m": sig, "m_bin": m_bin,
             "distance": distance, "gmag": gmag}
    return system, np.asarray(ra), np.asarray(dec), {k: np.asarray(v) for k, v in truth.items()}


def injection_batch(index: int, seed: int, *, settings: InjectionSettings, n_systems: int,
                    null_batches_from: int, chunk_size: int = FIT_CHUNK) -> dict:
    """Campaign task: batch ``index`` of ``n_systems`` injections, or of planet-free nulls when
    ``index ≥ null_batches_from``; returns the truth and the fit statistics (lists) and the
    batch's wall and CPU time [s]."""
    import time

    from gaiacbp.campaign import batch_key

    wall0, cpu0 = time.perf_counter(), time.process_time()
    key = batch_key(seed, index)
    k_draw, k_loss, k_sim = jax.random.split(key, 3)
    planets = index < null_batches_from
    system, ra, dec, truth = draw_injections(k_draw, n_systems, settings, planets=planets)
    obs = observe(k_loss, k_sim, system, ra, dec, window=settings.window,
                  loss_fraction=settings.loss_fraction, sigma_m_uas=truth["sigma_m"])
    n_obs = obs.epochs.mask.sum(1)
    start, end = WINDOWS[settings.window]
    found = search(obs.epochs, span_day=snapped_span(end - start), chunk_size=chunk_size)
    stats = {k: np.full(n_systems, np.nan) for k in ("dchi2_orbit", "dchi2_second", "p_one",
                                                    "p_inner", "p_outer")}
    if found.result is not None:
        rows, res = found
        fitted = {"dchi2_orbit": res.delta_chi2_orbit, "dchi2_second": res.delta_chi2_second,
                  "p_one": res.one.period_day[:, 0], "p_inner": res.two.period_day[:, 0],
                  "p_outer": res.two.period_day[:, 1]}
        for k, v in fitted.items():
            stats[k][rows] = np.asarray(v)
    return {"planets": bool(planets), "wall_s": time.perf_counter() - wall0,
            "cpu_s": time.process_time() - cpu0, "ra": ra, "dec": dec, "n_obs": n_obs,
            **{k: truth[k] for k in ("snr", "x", "m_planet_mj", "p_planet", "p_bin", "m_bin",
                                     "distance", "gmag")}, **stats}


def recovered(stats: dict, threshold: float, *, period_tolerance: float = PERIOD_TOLERANCE,
              p_bin_min: float = FitConfig().p_min_day) -> np.ndarray:
    """Whether each system passes the detection rule (module docstring), from the statistics
    of :func:`injection_batch` (arrays or lists: ``dchi2_second``, ``p_inner``, ``p_bin``) and a
    Δχ² ``threshold``. Binaries below the fitter's shortest trial period ``p_bin_min`` are not
    searched: their own orbit cannot be fitted, and its residuals would pose as a second orbit.
    A real survey may not know every binary's period: where ``p_bin`` is NaN and ``stats``
    holds ``dchi2_orbit`` (χ²₅ − χ²₁), the first orbit must itself exceed the threshold
    instead, so that the inner orbit is a binary's and not noise."""
    d2 = np.nan_to_num(np.asarray(stats["dchi2_second"], float), nan=-np.inf)
    p_bin = np.asarray(stats["p_bin"], float)
    known = np.isfinite(p_bin)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.abs(np.log(np.asarray(stats["p_inner"], float) / np.where(known, p_bin, 1.0)))
    inner = np.nan_to_num(r, nan=np.inf) <= np.log(period_tolerance)
    if "dchi2_orbit" in stats:
        orbit = np.nan_to_num(np.asarray(stats["dchi2_orbit"], float), nan=-np.inf) > threshold
        inner = np.where(known, inner, orbit)
    else:
        inner = inner & known
    return (d2 > threshold) & inner & ~(p_bin < p_bin_min)


__all__ = [
    "PERIOD_TOLERANCE",
    "InjectionSettings",
    "draw_injections",
    "injection_batch",
    "recovered",
]
