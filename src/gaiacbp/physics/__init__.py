"""Physics: the per-star and per-system quantities every later stage builds on.

Constants in the internal unit system (M☉, M_J, au, day, pc, µas), Gaia's single-measurement
precision and mission windows (``precision``), photometry of main-sequence stars and binaries
(``photometry``), astrometric signatures, S/N and detection-limit masses (``orbits``), circumbinary
stability limits (``stability``) and the per-system calculators behind ``gaiacbp system``,
``binary`` and ``limits`` (``systems``). Pure, float64 functions of arrays. Physics imports
nothing of gaiacbp but ``io`` (input errors) and ``_jax``.
"""

from . import constants
from .orbits import (
    SNR_THRESHOLD,
    au_to_uas,
    binary_signals,
    fractional_mass,
    mass_limit_mj,
    orbit_coverage,
    parallax_mas,
    photocentre_track,
    planet_signature_uas,
    required_signature_uas,
    semimajor_axis_au,
    snr,
)
from .photometry import (
    abs_vmag,
    add_magnitudes,
    binary_photometry,
    distance_modulus,
    flux_ratio_from_delta_mag,
    g_minus_v,
    star_photometry,
    vi_colour,
)
from .precision import (
    MISSIONS,
    PRECISION_MODELS,
    Mission,
    colour_factor,
    get_mission,
    scaled_n_meas,
    sigma_dr3_empirical,
    sigma_m,
    sigma_paper2015,
    sigma_perryman2014,
)
from .stability import holman_wiegert_ac, holman_wiegert_period_ratio, p_crit_paper
from .systems import binary_view, detection_limits, system_view

__all__ = [
    "SNR_THRESHOLD",
    "MISSIONS", "PRECISION_MODELS", "Mission", "abs_vmag", "add_magnitudes", "au_to_uas",
    "binary_photometry", "binary_signals", "binary_view", "colour_factor", "constants",
    "detection_limits", "distance_modulus", "flux_ratio_from_delta_mag", "fractional_mass",
    "g_minus_v", "get_mission", "holman_wiegert_ac", "holman_wiegert_period_ratio",
    "mass_limit_mj", "orbit_coverage", "p_crit_paper", "parallax_mas", "photocentre_track",
    "planet_signature_uas", "required_signature_uas", "scaled_n_meas", "semimajor_axis_au",
    "sigma_dr3_empirical", "sigma_m", "sigma_paper2015", "sigma_perryman2014", "snr",
    "star_photometry", "system_view", "vi_colour",
]
