r"""Dynamical stability of circumbinary (P-type) orbits.

* Rule of thumb of Sahlmann et al. (2015): orbits are unstable inside P_crit = 4.5 P_bin.
* Holman & Wiegert (1999, AJ 117, 621), eq. 3, critical semimajor axis for P-type orbits:

  .. math::
     a_c / a_{bin} = 1.60 + 5.10 e − 2.22 e^2 + 4.12 μ − 4.27 e μ − 5.09 μ^2 + 4.61 e^2 μ^2,

  μ = M2/(M1+M2); the corresponding period ratio (massless planet) is (a_c/a_bin)^{3/2}.
"""

from gaiacbp._jax import as_float

PCRIT_RATIO_PAPER: float = 4.5  # Sahlmann et al. (2015), Sect. 2 (rule of thumb)

# Holman & Wiegert (1999), eq. 3 coefficients (±0.04, ±0.05, ±0.11, ±0.09, ±0.17, ±0.11, ±0.36)
HW99: tuple[float, ...] = (1.60, 5.10, -2.22, 4.12, -4.27, -5.09, 4.61)


def p_crit_paper(p_bin):
    """Critical planet period [same unit as ``p_bin``] of the paper's rule, 4.5 P_bin.

    Parameters
    ----------
    p_bin : float or array
        Binary period (in days internally; any unit).

    Returns
    -------
    float or array
        P_crit in the unit of ``p_bin``.
    """
    return PCRIT_RATIO_PAPER * as_float(p_bin)


def holman_wiegert_ac(e, mu):
    """Critical semimajor-axis ratio a_c/a_bin for P-type orbits (Holman & Wiegert 1999).

    Parameters
    ----------
    e : float or array
        Binary eccentricity (dimensionless).
    mu : float or array
        μ = M2/(M1+M2) (dimensionless).

    Returns
    -------
    float or array
        a_c/a_bin (dimensionless).
    """
    e, mu = as_float(e), as_float(mu)
    c0, c1, c2, c3, c4, c5, c6 = HW99
    return c0 + c1 * e + c2 * e**2 + c3 * mu + c4 * e * mu + c5 * mu**2 + c6 * e**2 * mu**2


def holman_wiegert_period_ratio(e, mu):
    """Critical period ratio P_crit/P_bin = (a_c/a_bin)^{3/2} (massless planet).

    Parameters
    ----------
    e : float or array
        Binary eccentricity (dimensionless).
    mu : float or array
        μ = M2/(M1+M2) (dimensionless).

    Returns
    -------
    float or array
        P_crit/P_bin (dimensionless).
    """
    return holman_wiegert_ac(e, mu) ** 1.5


__all__ = [
    "PCRIT_RATIO_PAPER",
    "holman_wiegert_ac",
    "holman_wiegert_period_ratio",
    "p_crit_paper",
]
