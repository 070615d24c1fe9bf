"""The search's detection rule and each source's classification.

**The rule** (the one of the P_det table and the epoch-level mocks,
:func:`gaiacbp.astrometry.injection.recovered`, extended to unknown periods): the planet's Δχ²
— the second orbit's, χ²₁ − χ²₂ — above the survey's threshold, and the two-orbit model's inner
orbit at the binary's period within the period tolerance (25 %) where the hosts table gives
that period; where it does not, the first orbit must itself be significant (χ²₅ − χ²₁ above
the threshold), so that the inner orbit is a binary's and not noise. A binary whose known
period is shorter than the fitter's shortest trial period (2 d) is not searched: its own orbit
cannot be fitted, and its residuals would pose as a second orbit.

**Classes** (one per searched source, in this order):

* ``circumbinary_candidate`` — passes the rule, the outer orbit's period within the source's
  data span;
* ``long_period`` — passes the rule, the outer period longer than the span (a partial orbit:
  its period and mass are less certain);
* ``acceleration`` — fails the rule, the first orbit significant and longer than the span (what
  DR3 would report as an acceleration solution);
* ``binary`` — fails the rule, the first orbit significant, within the span;
* ``no_orbit`` — fails the rule, the first orbit not significant.
"""

import numpy as np

from gaiacbp.astrometry.injection import PERIOD_TOLERANCE, recovered

CLASSES = ("no_orbit", "binary", "circumbinary_candidate", "acceleration", "long_period")


def passes_rule(delta_planet, delta_orbit, p_inner_day, p_bin_day, threshold: float, *,
                period_tolerance: float = PERIOD_TOLERANCE) -> np.ndarray:
    """Whether each source passes the detection rule (module docstring;
    :func:`gaiacbp.astrometry.injection.recovered`, the one rule); ``p_bin_day`` NaN: the
    binary's period is not known."""
    return recovered({"dchi2_second": delta_planet, "dchi2_orbit": delta_orbit,
                      "p_inner": p_inner_day, "p_bin": p_bin_day}, threshold,
                     period_tolerance=period_tolerance)


def binary_seen(delta_orbit, p_first_day, p_inner_day, p_bin_day, threshold: float, *,
                period_tolerance: float = PERIOD_TOLERANCE) -> np.ndarray:
    """Whether each source's data show its binary's orbit — the first orbit significant and,
    where the binary's period is known, the one-orbit model's orbit or the two-orbit model's
    inner orbit at that period (a strong planet takes the one-orbit model's place): the rule can
    pass only where the inner orbit is the binary's, so a source whose binary does not show has
    no detectable planet (its own selection is 0, :mod:`.selection`)."""
    orbit = np.nan_to_num(np.asarray(delta_orbit, float), nan=-np.inf) > threshold
    p_bin = np.asarray(p_bin_day, float)

    def at(p):
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.abs(np.log(np.asarray(p, float) / p_bin))
        return np.nan_to_num(r, nan=np.inf) <= np.log(period_tolerance)

    return orbit & np.where(np.isfinite(p_bin), at(p_first_day) | at(p_inner_day), True)


def classify(passes, delta_orbit, p_first_day, p_planet_day, threshold: float, *,
             span) -> list[str]:
    """The class of each source (module docstring); ``span`` [d]: each source's data span."""
    passes = np.asarray(passes, bool)
    orbit = np.nan_to_num(np.asarray(delta_orbit, float), nan=-np.inf) > threshold
    span = np.broadcast_to(np.asarray(span, float), passes.shape)
    long_planet = np.asarray(p_planet_day, float) > span
    long_first = np.asarray(p_first_day, float) > span
    out = np.where(passes, np.where(long_planet, "long_period", "circumbinary_candidate"),
                   np.where(orbit, np.where(long_first, "acceleration", "binary"), "no_orbit"))
    return out.tolist()


__all__ = ["CLASSES", "binary_seen", "classify", "passes_rule"]
