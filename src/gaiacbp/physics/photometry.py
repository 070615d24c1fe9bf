r"""Main-sequence photometry of binary components: M_V(M), V−I_C(M), G−V, combined light, β.

* Absolute V magnitude from mass, Henry & McCarthy (1993, AJ 106, 773), inverted:

  ====================  =================  ============================================
  mass range [M☉]       M_V range          relation
  ====================  =================  ============================================
  0.50 – 2.0            1.45 – 10.25       log M = 0.002456 M_V² − 0.09711 M_V + 0.4365
  0.18 – 0.50           10.25 – 12.89      log M = −0.1681 M_V + 1.4217
  0.08 – 0.18           12.89 – 17.59      log M = 0.005257 M_V² − 0.2351 M_V + 1.4124
  ====================  =================  ============================================

  The published pieces do not join exactly at 0.50 and 0.18 M☉ (they differ there by 0.006
  and 0.004 mag, and just below 0.50 M☉ a heavier star would come out fainter). We switch
  pieces where they cross instead — M_V = 10.246 (0.5004 M☉) and 12.882 (0.1804 M☉), within
  0.01 mag of the published range limits — so M_V(M) is continuous and strictly decreasing.
  Masses are clipped to [0.08, 2.0] M☉ (the relations' domain); a companion below the
  hydrogen-burning limit is given the 0.08 M☉ brightness, negligible beside an FGK primary.
* V−I_C from mass on the main sequence: Pecaut & Mamajek (2013, ApJS 208, 9) dwarf sequence
  (the paper used Cox 2000), linearly interpolated in log M.
* G − V = −0.0257 − 0.0924 x − 0.1623 x² + 0.0090 x³, x = V−I_C (Jordi et al. 2010, A&A 523, A48,
  Table 3).
* Fractional luminosity β = L2/(L1+L2) = 1 / (1 + 10^{0.4 ΔG}), ΔG = G2 − G1.
"""

import math

import jax.numpy as jnp

from gaiacbp._jax import as_float

# Henry & McCarthy (1993), Table / eqs. for log M(M_V): coefficients (c2, c1, c0) per range
HM93_HIGH: tuple[float, float, float] = (0.002456, -0.09711, 0.4365)  # 0.50–2.0 M☉
HM93_MID: tuple[float, float] = (-0.1681, 1.4217)  # 0.18–0.50 M☉ (linear)
HM93_LOW: tuple[float, float, float] = (0.005257, -0.2351, 1.4124)  # 0.08–0.18 M☉
HM93_MASS_RANGE: tuple[float, float] = (0.08, 2.0)


def _crossing(quad, lin_slope, lin_icpt, sign):
    """M_V where the quadratic piece c2 x² + c1 x + c0 meets the linear one (root by ``sign``)."""
    c2, c1, c0 = quad
    b, c = c1 - lin_slope, c0 - lin_icpt
    return (-b + sign * math.sqrt(b * b - 4.0 * c2 * c)) / (2.0 * c2)


# switch pieces where they cross (10.246 and 12.882 mag), so M_V(M) is continuous
HM93_MV_BREAKS: tuple[float, float] = (
    _crossing(HM93_HIGH, *HM93_MID, +1.0),
    _crossing(HM93_LOW, *HM93_MID, +1.0),
)
HM93_MASS_BREAKS: tuple[float, float] = tuple(
    10.0 ** (HM93_MID[0] * mv + HM93_MID[1]) for mv in reversed(HM93_MV_BREAKS)
)  # (0.1804, 0.5004) M☉

# Pecaut & Mamajek (2013), Table 5 (dwarf sequence, version of the online table): mass, V−I_C
PM13_MASS: tuple[float, ...] = (0.09, 0.155, 0.24, 0.36, 0.45, 0.585, 0.70, 0.76, 0.86, 1.00,
                                1.21, 1.41)
PM13_VI: tuple[float, ...] = (4.50, 3.278, 2.831, 2.420, 2.173, 1.766, 1.272, 1.030, 0.853, 0.713,
                              0.579, 0.449)

# Jordi et al. (2010), Table 3: G − V as a cubic in V − I_C
JORDI2010_G_V: tuple[float, float, float, float] = (-0.0257, -0.0924, -0.1623, 0.0090)


def _quadratic_root(c2, c1, c0, logm):
    # smaller root of c2 x² + c1 x + (c0 − log M) = 0 (the branch inside each range)
    disc = c1 * c1 - 4.0 * c2 * (c0 - logm)
    return (-c1 - jnp.sqrt(jnp.maximum(disc, 0.0))) / (2.0 * c2)


def abs_vmag(mass):
    """Absolute V magnitude of a main-sequence star of ``mass`` [M☉] (Henry & McCarthy 1993).

    Parameters
    ----------
    mass : float or array
        Stellar mass [M☉], clipped to [0.08, 2.0] M☉.

    Returns
    -------
    float or array
        Absolute V magnitude M_V [mag].
    """
    m = jnp.clip(as_float(mass), *HM93_MASS_RANGE)
    logm = jnp.log10(m)
    high = _quadratic_root(*HM93_HIGH, logm)
    mid = (HM93_MID[1] - logm) / (-HM93_MID[0])
    low = _quadratic_root(*HM93_LOW, logm)
    lo_break, hi_break = HM93_MASS_BREAKS
    return jnp.where(m >= hi_break, high, jnp.where(m >= lo_break, mid, low))


def vi_colour(mass):
    """Main-sequence V−I_C of a star of ``mass`` [M☉] (Pecaut & Mamajek 2013, interpolated).

    Parameters
    ----------
    mass : float or array
        Stellar mass [M☉], clipped to [0.08, 2.0] M☉.

    Returns
    -------
    float or array
        V − I_C [mag].
    """
    logm = jnp.log10(jnp.clip(as_float(mass), HM93_MASS_RANGE[0], HM93_MASS_RANGE[1]))
    return jnp.interp(logm, jnp.log10(jnp.asarray(PM13_MASS)), jnp.asarray(PM13_VI))


def g_minus_v(vi):
    """G − V from V − I_C (Jordi et al. 2010).

    Parameters
    ----------
    vi : float or array
        Colour V − I_C [mag].

    Returns
    -------
    float or array
        G − V [mag].
    """
    x = as_float(vi)
    a0, a1, a2, a3 = JORDI2010_G_V
    return a0 + x * (a1 + x * (a2 + x * a3))


def add_magnitudes(m1, m2):
    """Magnitude of the combined light of two sources of magnitudes ``m1`` and ``m2``.

    Parameters
    ----------
    m1, m2 : float or array
        Magnitudes of the two sources in one band [mag] (not masses).

    Returns
    -------
    float or array
        Magnitude of their combined light [mag].
    """
    m1, m2 = as_float(m1), as_float(m2)
    lo = jnp.minimum(m1, m2)
    return lo - 2.5 * jnp.log10(1.0 + 10.0 ** (-0.4 * jnp.abs(m1 - m2)))


def flux_ratio_from_delta_mag(delta_mag):
    """β = L2/(L1+L2) = 1/(1 + 10^{0.4 ΔG}) for ΔG = G2 − G1.

    Parameters
    ----------
    delta_mag : float or array
        Magnitude difference ΔG = G2 − G1 [mag].

    Returns
    -------
    float or array
        Fractional luminosity β (dimensionless).
    """
    return 1.0 / (1.0 + 10.0 ** (0.4 * as_float(delta_mag)))


def distance_modulus(distance_pc):
    """5 log10(d / 10 pc).

    Parameters
    ----------
    distance_pc : float or array
        Distance [pc].

    Returns
    -------
    float or array
        Distance modulus [mag] (apparent minus absolute magnitude).
    """
    return 5.0 * jnp.log10(as_float(distance_pc) / 10.0)


def star_photometry(mass):
    """Absolute (M_V, M_I, M_G) of a main-sequence star of ``mass`` [M☉].

    Parameters
    ----------
    mass : float or array
        Stellar mass [M☉], clipped to [0.08, 2.0] M☉.

    Returns
    -------
    tuple of float or array
        (M_V, M_I, M_G): absolute V, I_C and G magnitudes [mag].
    """
    mv = abs_vmag(mass)
    vi = vi_colour(mass)
    return mv, mv - vi, mv + g_minus_v(vi)


def binary_photometry(m1, m2):
    """Absolute photometry of an unresolved binary of component masses ``m1``, ``m2`` [M☉].

    Returns a dict with the system's absolute ``G``, ``V`` and colour ``VI``, and the
    component difference ``delta_g`` = G2 − G1 and fractional luminosity ``beta``.

    Parameters
    ----------
    m1, m2 : float or array
        Component masses [M☉], each clipped to [0.08, 2.0] M☉ for its photometry.

    Returns
    -------
    dict
        ``G`` and ``V``: absolute magnitudes of the combined light [mag]; ``VI``: its V − I_C
        [mag]; ``delta_g`` = G2 − G1 [mag]; ``beta`` = L2/(L1+L2) in G (dimensionless).
    """
    v1, i1, g1 = star_photometry(m1)
    v2, i2, g2 = star_photometry(m2)
    v = add_magnitudes(v1, v2)
    i = add_magnitudes(i1, i2)
    dg = g2 - g1
    return {
        "G": add_magnitudes(g1, g2),
        "V": v,
        "VI": v - i,
        "delta_g": dg,
        "beta": flux_ratio_from_delta_mag(dg),
    }


__all__ = [
    "abs_vmag",
    "add_magnitudes",
    "binary_photometry",
    "distance_modulus",
    "flux_ratio_from_delta_mag",
    "g_minus_v",
    "star_photometry",
    "vi_colour",
]
