r"""Synthetic binary and planet populations (Sahlmann et al. 2015, Sect. 3; science.md §5–6).

Binaries (FGK primaries within 200 pc):

* primary mass M1 on [0.6, 1.3] M☉, dN/dM ∝ M^γ. *Substitute*: the paper drew M1 from Kepler
  target-catalogue stars with Torres et al. (2010) masses, which we do not have. The default
  γ = 0 (uniform) stands for that magnitude-limited sample, broad over 0.6–1.3 M☉; γ = −2.35,
  the Salpeter (1955) / Kroupa (2001, M > 0.5 M☉) slope, describes a volume-limited sample.
* mass ratio q = M2/M1: Halbwachs et al. (2003) for P < 10 yr, a broad component over
  q ≈ 0.2–0.7 and a "twin" peak at q > 0.8. *Parametrisation* (ours, documented in the model
  file): with probability ``twin_fraction`` q ~ U(q_twin_min, 1), otherwise q from a normal
  (``q_mean``, ``q_sigma``) truncated to [q_min, 1].
* period: log10(P/d) ~ N(4.8, 2.3) (Duquennoy & Mayor 1991) truncated to [1 d, 10 yr]; the
  *accessible* binaries, those whose planet period k P_bin is covered by the mission, are drawn
  from the same law truncated at P_max = T/k (304 d for k = 6, T = 5 yr).
* orientation: cos I ~ U(−1, 1), orbital phase ~ U(0, 2π) (circular orbits: projected
  separation ρ = a_rel sqrt(cos²u + cos²I sin²u)).
* eccentricity e_bin (it sets the Holman & Wiegert stability limit of circumbinary orbits, used
  by the period-ratio population): circular below the tidal-circularisation period, 12 d, and
  uniform on [0, 0.6] above it — Raghavan et al. (2010, ApJS 190, 1, §6.3 and Fig. 14): solar-type
  binaries with P < 12 d are circularised, and beyond it their eccentricities are roughly flat
  from 0 to 0.6 (``e_circ_period_day``, ``e_max``). It is drawn from a key of its own
  (``fold_in``), so every other column is the same with or without it.
* photometry from the masses (:func:`gaiacbp.physics.photometry.binary_photometry`).

Every draw takes an explicit PRNG key.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.special import ndtr, ndtri

from gaiacbp._jax import as_float
from gaiacbp.physics.photometry import binary_photometry


class BinaryPopulation(NamedTuple):
    """Settings of the synthetic binary population (see module docstring for sources).

    Attributes
    ----------
    density_pc3 : float
        Space density of FGK dwarfs [pc⁻³].
    binary_fraction : float
        Binary fraction for P < 10 yr (dimensionless).
    m1_min, m1_max : float
        Range of the primary mass [M☉].
    m1_slope : float
        γ of dN/dM ∝ M^γ (dimensionless).
    q_min : float
        Lower truncation of the broad component of q = M2/M1 (dimensionless).
    q_mean, q_sigma : float
        Mean and width of the normal broad component of q, before truncation to [q_min, 1].
    twin_fraction : float
        Probability of the twin component, q ~ U(q_twin_min, 1).
    q_twin_min : float
        Lower end of the twin component of q.
    logp_mean, logp_sigma : float
        Mean and width of the normal law of log10(P/d) [dex].
    p_min_day, p_max_day : float
        Truncation of the period law [d].
    e_circ_period_day : float
        Binaries with shorter periods are circular [d].
    e_max : float
        e_bin ~ U(0, e_max) above ``e_circ_period_day`` (dimensionless).
    """

    density_pc3: float = 0.016711  # FGK dwarfs per pc³ (70 within 10 pc; Sahlmann et al. 2015)
    binary_fraction: float = 0.135  # P < 10 yr (Halbwachs et al. 2003)
    m1_min: float = 0.6  # M☉ (Sahlmann et al. 2015)
    m1_max: float = 1.3  # M☉
    m1_slope: float = 0.0  # dN/dM ∝ M^γ (substitute, see docstring)
    q_min: float = 0.05
    q_mean: float = 0.45  # broad component (Halbwachs et al. 2003, Fig. 6 shape)
    q_sigma: float = 0.20
    twin_fraction: float = 0.2  # weight of the q > q_twin_min peak
    q_twin_min: float = 0.8
    logp_mean: float = 4.8  # log10(P/d) (Duquennoy & Mayor 1991)
    logp_sigma: float = 2.3
    p_min_day: float = 1.0  # truncation of the period law (Sahlmann et al. 2015)
    p_max_day: float = 3652.5  # 10 yr
    e_circ_period_day: float = 12.0  # circular below (Raghavan et al. 2010, §6.3)
    e_max: float = 0.6  # e ~ U(0, e_max) above it (Raghavan et al. 2010, Fig. 14)


def _truncnorm(key, mean, sigma, lo, hi, shape):
    a = ndtr((lo - mean) / sigma)
    b = ndtr((hi - mean) / sigma)
    u = jax.random.uniform(key, shape, minval=0.0, maxval=1.0)
    return mean + sigma * ndtri(a + u * (b - a))


def period_fraction(pop: BinaryPopulation, p_lim_day):
    """Fraction of binaries (P in [p_min, p_max]) with P < ``p_lim_day``.

    Parameters
    ----------
    pop : BinaryPopulation
        The period law (``logp_mean``, ``logp_sigma``, ``p_min_day``, ``p_max_day``).
    p_lim_day : float or array
        Period limit [d], clipped to [p_min_day, p_max_day].

    Returns
    -------
    float or array
        F_P(p_lim_day), in [0, 1] (dimensionless).
    """
    lo = jnp.log10(as_float(pop.p_min_day))
    hi = jnp.log10(as_float(pop.p_max_day))
    lim = jnp.clip(jnp.log10(as_float(p_lim_day)), lo, hi)

    def cdf(x):
        return ndtr((x - pop.logp_mean) / pop.logp_sigma)

    return (cdf(lim) - cdf(lo)) / (cdf(hi) - cdf(lo))


def draw_primary_mass(key, pop: BinaryPopulation, n):
    """M1 [M☉] from dN/dM ∝ M^γ on [m1_min, m1_max] by inversion.

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    pop : BinaryPopulation
        ``m1_min``, ``m1_max`` [M☉] and ``m1_slope`` γ.
    n : int
        Number of draws.

    Returns
    -------
    jax.Array
        M1 [M☉], shape (n,).
    """
    u = jax.random.uniform(key, (n,))
    g1 = pop.m1_slope + 1.0
    lo, hi = pop.m1_min, pop.m1_max
    if abs(g1) < 1e-12:
        return lo * (hi / lo) ** u
    return (lo**g1 + u * (hi**g1 - lo**g1)) ** (1.0 / g1)


def draw_mass_ratio(key, pop: BinaryPopulation, n):
    """q from the twin + truncated-normal mixture of :class:`BinaryPopulation`.

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    pop : BinaryPopulation
        ``twin_fraction``, ``q_twin_min``, ``q_mean``, ``q_sigma`` and ``q_min``.
    n : int
        Number of draws.

    Returns
    -------
    jax.Array
        q = M2/M1 (dimensionless), shape (n,).
    """
    k_mix, k_twin, k_broad = jax.random.split(key, 3)
    twin = jax.random.uniform(k_mix, (n,)) < pop.twin_fraction
    q_twin = jax.random.uniform(k_twin, (n,), minval=pop.q_twin_min, maxval=1.0)
    q_broad = _truncnorm(k_broad, pop.q_mean, pop.q_sigma, pop.q_min, 1.0, (n,))
    return jnp.where(twin, q_twin, q_broad)


def draw_eccentricity(key, pop: BinaryPopulation, p_bin_day):
    """e_bin of binaries of period ``p_bin_day``: 0 below ``e_circ_period_day``, U(0, e_max)
    above (Raghavan et al. 2010).

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    pop : BinaryPopulation
        ``e_circ_period_day`` [d] and ``e_max``.
    p_bin_day : float or array
        Binary periods [d].

    Returns
    -------
    jax.Array
        e_bin (dimensionless), of the shape of ``p_bin_day``.
    """
    p = as_float(p_bin_day)
    e = jax.random.uniform(key, p.shape, minval=0.0, maxval=pop.e_max)
    return jnp.where(p < pop.e_circ_period_day, 0.0, e)


def draw_binaries(key, pop: BinaryPopulation, n, *, p_max_day=None):
    """Draw ``n`` binaries; periods truncated at ``p_max_day`` (default the law's upper end).

    Returns a dict of arrays: ``m1``, ``m2`` [M☉], ``p_bin`` [d], ``e_bin``, ``cos_i``,
    ``phase`` [rad], and absolute photometry ``abs_g``, ``vi``, ``delta_g``, ``beta``.

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    pop : BinaryPopulation
        The population settings.
    n : int
        Number of binaries.
    p_max_day : float, optional
        Upper truncation of the period law [d] (at most ``pop.p_max_day``).

    Returns
    -------
    dict of jax.Array
        Arrays of shape (n,): ``m1``, ``m2`` [M☉]; ``p_bin`` [d]; ``e_bin`` (dimensionless);
        ``cos_i`` (cosine of the inclination); ``phase`` [rad]; ``abs_g`` (absolute G of the
        combined light) [mag]; ``vi`` (its V − I_C) [mag]; ``delta_g`` = G2 − G1 [mag];
        ``beta`` = L2/(L1+L2) in G (dimensionless).
    """
    k_m1, k_q, k_p, k_i, k_u = jax.random.split(key, 5)
    m1 = draw_primary_mass(k_m1, pop, n)
    m2 = m1 * draw_mass_ratio(k_q, pop, n)
    hi = pop.p_max_day if p_max_day is None else min(float(p_max_day), pop.p_max_day)
    logp = _truncnorm(
        k_p, pop.logp_mean, pop.logp_sigma, jnp.log10(pop.p_min_day), jnp.log10(hi), (n,)
    )
    phot = binary_photometry(m1, m2)
    p_bin = 10.0**logp
    return {
        "m1": m1,
        "m2": m2,
        "p_bin": p_bin,
        "e_bin": draw_eccentricity(jax.random.fold_in(key, 1), pop, p_bin),
        "cos_i": jax.random.uniform(k_i, (n,), minval=-1.0, maxval=1.0),
        "phase": jax.random.uniform(k_u, (n,), minval=0.0, maxval=2.0 * jnp.pi),
        "abs_g": phot["G"],
        "vi": phot["VI"],
        "delta_g": phot["delta_g"],
        "beta": phot["beta"],
    }


def draw_distances(key, r_max_pc, n, *, r_min_pc=0.0):
    """Distances [pc] uniform in volume between ``r_min_pc`` and ``r_max_pc``.

    Parameters
    ----------
    key : jax.Array
        PRNG key.
    r_max_pc : float or array
        Outer radius [pc].
    n : int
        Number of draws.
    r_min_pc : float or array, optional
        Inner radius [pc] (default 0).

    Returns
    -------
    jax.Array
        Distances [pc], shape (n,).
    """
    u = jax.random.uniform(key, (n,))
    return (r_min_pc**3 + u * (r_max_pc**3 - r_min_pc**3)) ** (1.0 / 3.0)


__all__ = [
    "BinaryPopulation",
    "draw_binaries",
    "draw_distances",
    "draw_eccentricity",
    "draw_mass_ratio",
    "draw_primary_mass",
    "period_fraction",
]
