r"""Astrometric signals of a binary and of its circumbinary planet (Sahlmann et al. 2015, Sect. 2).

For a binary of masses M1, M2 [M☉] and period P at distance d [pc] (parallax ϖ = 1000/d mas):

.. math::
    a_{rel}[au] = (M_{tot} P[yr]^2)^{1/3},\qquad a_{rel}[mas] = a_{rel}[au]\,ϖ,\qquad
    f = \frac{M_2}{M_1+M_2},\qquad α = a_{rel}\,(f − β),

with β = L2/(L1+L2) the fractional luminosity (:mod:`gaiacbp.physics.photometry`). The primary's
orbit about the barycentre is a_bin,1 = f a_rel. A planet of mass M_p on period P_p moves the
binary on

.. math:: a_{1,p} = a_p \frac{M_p}{M_{bin} + M_p},\qquad a_p = ((M_{bin}+M_p) P_p[yr]^2)^{1/3}.

The astrometric signal-to-noise ratio of an orbit of size a is S/N = a √N_m / σ_m. The
detection-limit mass M_lim solves a_1,p(M_lim) = (S/N)_thr σ_m / √N_m exactly: with
u = M_lim/M_bin the condition is u (1+u)^{-2/3} = c, solved by Newton's method in ln u (a
monotone concave problem: converges from the start ln u = ln c, to machine precision in 8 steps).

Units: masses M☉ (planet masses M_J where the name says ``_mj``), periods days, distances pc,
angles µas unless the name says mas.
"""

import jax.numpy as jnp

from gaiacbp._jax import as_float

from .constants import DAYS_PER_YEAR, KEPLER_AU, MJUP_IN_MSUN, UAS_PER_MAS

_NEWTON_STEPS = 8


def parallax_mas(distance_pc):
    """ϖ [mas] = 1000 / d[pc].

    Parameters
    ----------
    distance_pc : float or array
        Distance [pc].

    Returns
    -------
    float or array
        Parallax ϖ [mas].
    """
    return 1000.0 / as_float(distance_pc)


def semimajor_axis_au(m_tot, period_day):
    """Relative semimajor axis [au] from Kepler's third law, total mass [M☉], period [d].

    Parameters
    ----------
    m_tot : float or array
        Total mass of the two bodies [M☉].
    period_day : float or array
        Orbital period [d].

    Returns
    -------
    float or array
        Relative semimajor axis [au].
    """
    p_yr = as_float(period_day) / DAYS_PER_YEAR
    return KEPLER_AU * (as_float(m_tot) * p_yr * p_yr) ** (1.0 / 3.0)


def au_to_uas(a_au, distance_pc):
    """Angular size [µas] of a length ``a_au`` [au] seen from ``distance_pc``.

    Parameters
    ----------
    a_au : float or array
        Length [au].
    distance_pc : float or array
        Distance [pc].

    Returns
    -------
    float or array
        Angular size [µas].
    """
    return as_float(a_au) * parallax_mas(distance_pc) * UAS_PER_MAS


def fractional_mass(m1, m2):
    """f = M2 / (M1 + M2).

    Parameters
    ----------
    m1, m2 : float or array
        Masses of the primary and the secondary [M☉] (only their ratio enters).

    Returns
    -------
    float or array
        Fractional mass f (dimensionless).
    """
    m1, m2 = as_float(m1), as_float(m2)
    return m2 / (m1 + m2)


def binary_signals(m1, m2, p_bin_day, distance_pc, beta):
    """Photocentre signals of a binary.

    Returns a dict: ``a_rel_au``, ``a_rel_mas`` (relative orbit), ``f`` (fractional mass),
    ``a_bin1_uas`` (primary about the barycentre, f a_rel) and ``alpha_uas``
    (photocentre orbit |a_rel (f − β)|).

    Parameters
    ----------
    m1, m2 : float or array
        Component masses [M☉].
    p_bin_day : float or array
        Binary period [d].
    distance_pc : float or array
        Distance [pc].
    beta : float or array
        Fractional luminosity β = L2/(L1+L2) (dimensionless).

    Returns
    -------
    dict
        ``a_rel_au`` [au], ``a_rel_mas`` [mas], ``f`` (dimensionless), ``a_bin1_uas`` [µas] and
        ``alpha_uas`` [µas]: floats or arrays of the inputs' broadcast shape.
    """
    a_au = semimajor_axis_au(as_float(m1) + as_float(m2), p_bin_day)
    a_uas = au_to_uas(a_au, distance_pc)
    f = fractional_mass(m1, m2)
    return {
        "a_rel_au": a_au,
        "a_rel_mas": a_uas / UAS_PER_MAS,
        "f": f,
        "a_bin1_uas": f * a_uas,
        "alpha_uas": jnp.abs(f - as_float(beta)) * a_uas,
    }


def planet_signature_uas(m_bin, m_planet_mj, p_planet_day, distance_pc):
    """a_1,p [µas]: the binary's barycentric orbit induced by a planet of ``m_planet_mj`` [M_J].

    Parameters
    ----------
    m_bin : float or array
        Total mass of the binary, M1 + M2 [M☉].
    m_planet_mj : float or array
        Planet mass [M_J].
    p_planet_day : float or array
        Planet period [d].
    distance_pc : float or array
        Distance [pc].

    Returns
    -------
    float or array
        a_1,p [µas].
    """
    mp = as_float(m_planet_mj) * MJUP_IN_MSUN
    m_tot = as_float(m_bin) + mp
    a_p = semimajor_axis_au(m_tot, p_planet_day)
    return au_to_uas(a_p * mp / m_tot, distance_pc)


SNR_THRESHOLD: float = 20.0  # the detection criterion S/N > 20 of Sahlmann et al. (2015)


def snr(signal_uas, sigma_m_uas, n_meas):
    """Astrometric S/N = a √N_m / σ_m.

    Parameters
    ----------
    signal_uas : float or array
        Orbit size a [µas].
    sigma_m_uas : float or array
        Single-measurement precision σ_m [µas].
    n_meas : int, float or array
        Number of measurements N_m.

    Returns
    -------
    float or array
        S/N (dimensionless).
    """
    return as_float(signal_uas) * jnp.sqrt(as_float(n_meas)) / as_float(sigma_m_uas)


def required_signature_uas(sigma_m_uas, n_meas, snr_threshold=SNR_THRESHOLD):
    """Smallest orbit size [µas] detected at the S/N threshold: thr σ_m / √N_m.

    Parameters
    ----------
    sigma_m_uas : float or array
        Single-measurement precision σ_m [µas].
    n_meas : int, float or array
        Number of measurements N_m.
    snr_threshold : float or array, optional
        S/N threshold (default :data:`SNR_THRESHOLD`, 20).

    Returns
    -------
    float or array
        Smallest detected orbit size [µas].
    """
    return as_float(snr_threshold) * as_float(sigma_m_uas) / jnp.sqrt(as_float(n_meas))


def mass_limit_mj(m_bin, p_planet_day, distance_pc, sigma_m_uas, n_meas,
                  snr_threshold=SNR_THRESHOLD):
    """Detection-limit planet mass [M_J]: a_1,p(M_lim) = thr σ_m/√N_m, solved exactly.

    The planet mass counts in the total mass of Kepler's law (a few-percent effect for heavy
    planets). Pure and differentiable in every argument.

    Parameters
    ----------
    m_bin : float or array
        Total mass of the binary [M☉].
    p_planet_day : float or array
        Planet period [d].
    distance_pc : float or array
        Distance [pc].
    sigma_m_uas : float or array
        Single-measurement precision σ_m [µas].
    n_meas : int, float or array
        Number of measurements N_m.
    snr_threshold : float or array, optional
        S/N threshold (default :data:`SNR_THRESHOLD`, 20).

    Returns
    -------
    float or array
        Detection-limit mass M_lim [M_J], of the inputs' broadcast shape.
    """
    m_bin = as_float(m_bin)
    target = required_signature_uas(sigma_m_uas, n_meas, snr_threshold)
    # a_1,p = C M_p (M_bin + M_p)^(-2/3) with C in µas per M☉^(1/3)
    c_scale = au_to_uas(semimajor_axis_au(1.0, p_planet_day), distance_pc)
    log_c = jnp.log(target / c_scale) - jnp.log(m_bin) / 3.0
    t = log_c
    for _ in range(_NEWTON_STEPS):
        s = jnp.exp(t - jnp.logaddexp(0.0, t))  # e^t / (1 + e^t)
        h = t - (2.0 / 3.0) * jnp.logaddexp(0.0, t) - log_c
        t = t - h / (1.0 - (2.0 / 3.0) * s)
    return jnp.exp(t) * m_bin / MJUP_IN_MSUN


def orbit_coverage(p_planet_day, duration_day):
    """r_orb: fraction of the planet's orbit covered by a mission, min(1, T / P_p).

    Parameters
    ----------
    p_planet_day : float or array
        Planet period P_p [d].
    duration_day : float or array
        Mission length T [d].

    Returns
    -------
    float or array
        r_orb (dimensionless, at most 1).
    """
    return jnp.minimum(1.0, as_float(duration_day) / as_float(p_planet_day))


def photocentre_track(t_day, m1, m2, p_bin_day, distance_pc, beta, m_planet_mj, p_planet_day):
    """Sky-plane photocentre track [µas] of a face-on, coplanar, circular binary with a planet.

    Returns a dict of (x, y) pairs: ``binary`` (photocentre about the binary's barycentre),
    ``planet`` (the binary's barycentre about the system barycentre) and ``total``.

    Parameters
    ----------
    t_day : float or array
        Times [d]; both orbits are at phase 0 (on the +x axis) at t = 0.
    m1, m2 : float or array
        Component masses [M☉].
    p_bin_day : float or array
        Binary period [d].
    distance_pc : float or array
        Distance [pc].
    beta : float or array
        Fractional luminosity β = L2/(L1+L2) (dimensionless).
    m_planet_mj : float or array
        Planet mass [M_J].
    p_planet_day : float or array
        Planet period [d].

    Returns
    -------
    dict
        ``binary``, ``planet`` and ``total``: each a pair (x, y) [µas] of arrays of the inputs'
        broadcast shape.
    """
    t = as_float(t_day)
    alpha = binary_signals(m1, m2, p_bin_day, distance_pc, beta)["alpha_uas"]
    a1p = planet_signature_uas(as_float(m1) + as_float(m2), m_planet_mj, p_planet_day, distance_pc)
    ph_b = 2.0 * jnp.pi * t / as_float(p_bin_day)
    ph_p = 2.0 * jnp.pi * t / as_float(p_planet_day)
    binary = (alpha * jnp.cos(ph_b), alpha * jnp.sin(ph_b))
    planet = (a1p * jnp.cos(ph_p), a1p * jnp.sin(ph_p))
    total = (binary[0] + planet[0], binary[1] + planet[1])
    return {"binary": binary, "planet": planet, "total": total}


__all__ = [
    "SNR_THRESHOLD",
    "au_to_uas",
    "binary_signals",
    "fractional_mass",
    "mass_limit_mj",
    "orbit_coverage",
    "parallax_mas",
    "photocentre_track",
    "planet_signature_uas",
    "required_signature_uas",
    "semimajor_axis_au",
    "snr",
]
