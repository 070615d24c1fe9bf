r"""Gaia single-measurement (one field-of-view transit, along-scan) precision σ_m(G), in µas.

Models (selected by name, see :data:`PRECISION_MODELS`):

``paper2015``
    Sahlmann, Triaud & Martin (2015, MNRAS 447, 287), after the pre-launch de Bruijne (2012)
    prescription, with a bright floor at G = 12:

    .. math::
        z = \max(10^{0.4(12-15)}, 10^{0.4(G-15)}),\quad
        σ_m = k \sqrt{9.3 + 658.1 z + 4.568 z^2}\; c(V-I),\quad k = 4.2396,

    with the colour term c(V−I) = 0.986 + (1 − 0.986)(V−I) (c = 1 when no colour is known).
    σ_m = 30.23 µas on the floor, ≈ 70 µas at G = 14, ≈ 174 µas at G = 16.

``dr3_empirical``
    The EDR3-calibrated per-CCD along-scan precision of Holl et al. (2023, A&A 674, A10;
    arXiv:2206.05439, Fig. 3, "EDR3 adjusted"), per transit σ_CCD / √8, linearly interpolated
    in G and held constant outside 4 ≤ G ≤ 20.

``perryman2014``
    Perryman et al. (2014, ApJ 797, 14), per field crossing:
    σ_fov = sqrt(σ_η²/9 + σ_att² + σ_cal²), σ_η² = 53000 z + 310 z² [µas²],
    σ_att = σ_cal = 20 µas, z = 10^{0.4(max(G, 12) − 15)}.

Missions (:data:`MISSIONS`): duration in years and number of measurements N_m. Where N_m is not
given it scales with duration at 70 per 5 years (Sahlmann et al. 2015).
"""

from dataclasses import dataclass

import jax.numpy as jnp

from gaiacbp._jax import as_float

# --- paper2015 (Sahlmann et al. 2015, Sect. 2; de Bruijne 2012 parallax-error polynomial) ---
PAPER2015_K: float = 4.2396  # scaling from end-of-mission parallax error to one transit [µas]
PAPER2015_POLY: tuple[float, float, float] = (9.3, 658.1, 4.568)
PAPER2015_G_FLOOR: float = 12.0  # bright limit of the polynomial (gating), Sahlmann et al. 2015
PAPER2015_COLOUR: tuple[float, float] = (0.986, 1.0 - 0.986)  # c(V-I) = c0 + c1 (V-I)

# --- dr3_empirical (Holl et al. 2023, Fig. 3 "EDR3 adjusted": per-CCD σ_AL in mas) ---
HOLL2023_G: tuple[float, ...] = (
    4.0, 5.0, 6.0, 7.0, 8.2, 8.4, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.0, 19.0, 20.0
)
HOLL2023_SIGMA_CCD_MAS: tuple[float, ...] = (
    0.40, 0.35, 0.15, 0.17, 0.23, 0.13, 0.13, 0.135, 0.125, 0.13, 0.15, 0.23, 0.36, 0.63, 1.05,
    2.05, 4.1,
)
CCDS_PER_TRANSIT: int = 8  # astrometric-field CCDs crossed per transit (Gaia Collaboration 2016)

# --- perryman2014 (Perryman et al. 2014, Sect. 2.2) ---
PERRYMAN2014_ETA: tuple[float, float] = (53000.0, 310.0)  # σ_η² = 53000 z + 310 z² [µas²]
PERRYMAN2014_SIGMA_ATT: float = 20.0  # attitude error [µas]
PERRYMAN2014_SIGMA_CAL: float = 20.0  # calibration error [µas]

PRECISION_MODELS: tuple[str, ...] = ("paper2015", "dr3_empirical", "perryman2014")


def _z(g):
    return 10.0 ** (0.4 * (jnp.maximum(as_float(g), PAPER2015_G_FLOOR) - 15.0))


def colour_factor(vi):
    """Colour term c(V−I) of the paper2015 model (dimensionless); ``vi=None`` gives 1.

    Parameters
    ----------
    vi : float, array or None
        Colour V − I_C [mag].

    Returns
    -------
    float or array
        c(V−I) = 0.986 + 0.014 (V−I) (dimensionless).
    """
    if vi is None:
        return as_float(1.0)
    c0, c1 = PAPER2015_COLOUR
    return c0 + c1 * as_float(vi)


def sigma_paper2015(g, vi=None):
    """σ_m [µas] of the paper2015 model at G magnitude ``g`` (colour term if ``vi`` is given).

    Parameters
    ----------
    g : float or array
        Apparent G magnitude [mag]; held at the floor G = 12 where brighter.
    vi : float, array or None, optional
        Colour V − I_C [mag] of the colour term; None (default): c = 1.

    Returns
    -------
    float or array
        σ_m [µas] per field-of-view transit.
    """
    z = _z(g)
    p0, p1, p2 = PAPER2015_POLY
    return PAPER2015_K * jnp.sqrt(p0 + p1 * z + p2 * z * z) * colour_factor(vi)


def sigma_dr3_empirical(g):
    """σ_m [µas] per transit from the Holl et al. (2023) EDR3-adjusted per-CCD precision.

    Parameters
    ----------
    g : float or array
        Apparent G magnitude [mag]; the precision is held constant outside 4 ≤ G ≤ 20.

    Returns
    -------
    float or array
        σ_m [µas] per transit, σ_CCD / √8.
    """
    per_ccd = jnp.interp(as_float(g), jnp.asarray(HOLL2023_G), jnp.asarray(HOLL2023_SIGMA_CCD_MAS))
    return per_ccd * 1000.0 / jnp.sqrt(float(CCDS_PER_TRANSIT))


def sigma_perryman2014(g):
    """σ_fov [µas] per field crossing of Perryman et al. (2014).

    Parameters
    ----------
    g : float or array
        Apparent G magnitude [mag]; held at G = 12 where brighter.

    Returns
    -------
    float or array
        σ_fov [µas].
    """
    z = _z(g)
    a, b = PERRYMAN2014_ETA
    var_eta = a * z + b * z * z
    return jnp.sqrt(var_eta / 9.0 + PERRYMAN2014_SIGMA_ATT**2 + PERRYMAN2014_SIGMA_CAL**2)


def sigma_m(g, vi=None, *, model: str = "paper2015", scale: float = 1.0):
    """Single-measurement precision [µas] for the named model, multiplied by ``scale``.

    ``vi`` (V−I_C) is used by the ``paper2015`` colour term only. Unknown names raise
    ``ValueError`` naming the valid choices.

    Parameters
    ----------
    g : float or array
        Apparent G magnitude [mag].
    vi : float, array or None, optional
        Colour V − I_C [mag]; None (default): no colour term.
    model : str, optional
        One of :data:`PRECISION_MODELS`: ``"paper2015"`` (default), ``"dr3_empirical"`` or
        ``"perryman2014"``.
    scale : float, optional
        Dimensionless factor on σ_m (``gaia.precision_scale`` of a model file; default 1).

    Returns
    -------
    float or array
        σ_m [µas] per field-of-view transit.

    Raises
    ------
    ValueError
        If ``model`` is not one of :data:`PRECISION_MODELS`.
    """
    if model == "paper2015":
        sig = sigma_paper2015(g, vi)
    elif model == "dr3_empirical":
        sig = sigma_dr3_empirical(g)
    elif model == "perryman2014":
        sig = sigma_perryman2014(g)
    else:
        raise ValueError(
            f"unknown precision model {model!r}; expected one of {', '.join(PRECISION_MODELS)}"
        )
    return sig * scale


@dataclass(frozen=True)
class Mission:
    """A Gaia mission configuration: ``duration_yr`` and number of measurements ``n_meas``."""

    name: str
    duration_yr: float
    n_meas: int

    @property
    def duration_day(self) -> float:
        return self.duration_yr * 365.25


N_MEAS_PER_5YR: int = 70  # Sahlmann et al. (2015): 70 field-of-view transits in 5 years


def scaled_n_meas(duration_yr: float) -> int:
    """Number of measurements for a mission of ``duration_yr`` at 70 per 5 years.

    Parameters
    ----------
    duration_yr : float
        Mission length [yr].

    Returns
    -------
    int
        N_m, rounded to the nearest integer.
    """
    return int(round(N_MEAS_PER_5YR * duration_yr / 5.0))


MISSIONS: dict[str, Mission] = {
    # nominal 5-yr mission of the paper
    "nominal": Mission("nominal", 5.0, N_MEAS_PER_5YR),
    # Gaia DR4: 66 months of data (ESA Gaia DR4 scope)
    "dr4": Mission("dr4", 5.5, scaled_n_meas(5.5)),
    # Gaia DR5: the full ~10.5-yr mission (end of science operations January 2025)
    "dr5": Mission("dr5", 10.5, scaled_n_meas(10.5)),
}


def get_mission(name: str) -> Mission:
    """The named :class:`Mission`; ``ValueError`` naming the valid choices otherwise.

    Parameters
    ----------
    name : str
        A key of :data:`MISSIONS`: ``"nominal"``, ``"dr4"`` or ``"dr5"``.

    Returns
    -------
    Mission
        Its ``duration_yr`` [yr] and ``n_meas``.

    Raises
    ------
    ValueError
        If ``name`` is not a key of :data:`MISSIONS`.
    """
    try:
        return MISSIONS[name]
    except KeyError:
        raise ValueError(
            f"unknown mission {name!r}; expected one of {', '.join(MISSIONS)}"
        ) from None


__all__ = [
    "MISSIONS",
    "PRECISION_MODELS",
    "Mission",
    "colour_factor",
    "get_mission",
    "scaled_n_meas",
    "sigma_dr3_empirical",
    "sigma_m",
    "sigma_paper2015",
    "sigma_perryman2014",
]
