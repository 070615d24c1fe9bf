r"""Each searched source's own selection: P_det from its epochs, as levels of the one code path.

A real search (``gaiacbp search``, :mod:`gaiacbp.survey`) measures, for every source, how its own
transits — times, scan angles, errors — and the model it was searched with (five astrometric
parameters and the binary's orbit) would see a planet: the detection probability as a function
of the planet's astrometric signature α (the semi-major axis of the photocentre's reflex orbit
[mas]) at a few planet periods, averaged over the planet's orientation and phase
(:mod:`gaiacbp.survey.selection`). It is stored as ``alpha_lim`` [n, C, B]: at node c of
x = P_p/T, the signature at which P_det reaches the level (b + ½)/B, the middle of the b-th of
B equal steps in probability (+∞ where the source never reaches it: P_det's plateau is lower,
e.g. periods much longer than its data span).

The likelihood, the mocks and the predictive checks read it as :class:`~.selection.Levels`: at a
planet of period P_p, ln α_lim,b is interpolated linearly in ln x between the nodes (held below
the first node, +∞ beyond the last), and each level is a step criterion of weight 1/B at the
mass whose signature is α_lim,b (:func:`gaiacbp.physics.orbits.mass_limit_mj` with σ/√N = α_lim,b
and a threshold of 1), so P_det(M) = Σ_b 1/B 1[M ≥ M_lim,b] — the staircase of the source's own
curve, compressed and integrated exactly as the step criterion and the injection–recovery table
are (:mod:`.selection`). With B = 16 a source's curve is resolved to 1/16 in probability.
"""

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float
from gaiacbp.config import ModelConfig
from gaiacbp.physics.orbits import mass_limit_mj

from .pdet import detection_model
from .selection import Levels, Survey, survey_levels_padded

UNREACHABLE_MJ: float = 1e30  # M_lim of a level the source never reaches (weight 0)


class SourceSelection(NamedTuple):
    """Per source, its own P_det (module docstring): ``alpha_lim`` [n, C, B] [mas] (+∞:
    unreachable) at the nodes ``log_x`` [C] of ln(P_p/``duration_day``)."""

    log_x: np.ndarray
    alpha_lim: np.ndarray
    duration_day: float


def _ln_alpha(sel: SourceSelection, p_planet_day) -> np.ndarray:
    """ln α_lim,b [n, B] [ln mas] at each source's planet period (+∞: unreachable)."""
    ln_a = np.log(np.asarray(sel.alpha_lim, float))  # [n, C, B]; +inf stays +inf
    n, n_x, _ = ln_a.shape
    nodes = np.asarray(sel.log_x, float)
    lx = np.broadcast_to(np.log(np.asarray(p_planet_day, float) / sel.duration_day), (n,))
    i0 = np.clip(np.searchsorted(nodes, lx) - 1, 0, max(n_x - 2, 0))
    i1 = np.minimum(i0 + 1, n_x - 1)
    step = np.where(i1 > i0, nodes[i1] - nodes[i0], 1.0)
    wt = np.clip((lx - nodes[i0]) / step, 0.0, 1.0)[:, None]
    rows = np.arange(n)
    lo, hi = ln_a[rows, i0], ln_a[rows, i1]
    with np.errstate(invalid="ignore"):
        out = np.where(wt == 0.0, lo, np.where(wt == 1.0, hi, (1.0 - wt) * lo + wt * hi))
    return np.where((lx > nodes[-1])[:, None], np.inf, out)  # beyond the longest period


def source_levels(m_bin, p_planet_day, distance_pc, sel: SourceSelection) -> Levels:
    """The :class:`~.selection.Levels` [B, n] of each source's own selection for planets of
    period ``p_planet_day`` [d] around binaries of total mass ``m_bin`` [M☉] at
    ``distance_pc`` [pc] (module docstring)."""
    out = _ln_alpha(sel, p_planet_day)
    n_lev = out.shape[1]
    sigma = jnp.asarray(1e3 * np.exp(np.minimum(out, 50.0)).T)  # [B, n] µas, finite
    m_lim = np.asarray(mass_limit_mj(as_float(m_bin), as_float(p_planet_day),
                                     as_float(distance_pc), sigma, 1.0, 1.0))
    reach = np.isfinite(out).T
    return Levels(np.where(reach, m_lim, UNREACHABLE_MJ), np.where(reach, 1.0 / n_lev, 0.0))


def level_survey(survey: Survey, p_ref_day, snr_threshold: float) -> tuple[Survey, np.ndarray]:
    r"""The period-ratio population's view of each source's own selection: B pseudo-binaries
    per source (level-major: row b n + j is level b of source j), each a step criterion at
    S/N ``snr_threshold`` whose limit signature thr σ/√N is α_lim,b at the source's reference
    period ``p_ref_day`` [d], with its weight 1/B (0 where unreachable). Within a source's
    range of planet periods the limit then scales as k^{−2/3}, as the closed form of
    :mod:`.periods` needs: α_lim's own change with P across the range (small for periods
    well inside the data span) is not followed."""
    ln_a = _ln_alpha(survey.selection, p_ref_day)  # [n, B]
    n, n_lev = ln_a.shape
    reach = np.isfinite(ln_a).T.ravel()  # level-major
    sigma = 1e3 * np.exp(np.where(np.isfinite(ln_a), ln_a, 0.0)).T.ravel() / snr_threshold

    def rep(x):
        return None if x is None else jnp.tile(jnp.asarray(x), n_lev)

    pseudo = Survey(rep(survey.m_bin), rep(survey.p_bin), rep(survey.distance),
                    jnp.asarray(sigma), jnp.ones(n * n_lev), rep(survey.mu), rep(survey.e_bin))
    return pseudo, np.where(reach, 1.0 / n_lev, 0.0)


def survey_levels(survey: Survey, model: ModelConfig, period_ratio=None) -> Levels:
    """The levels of every survey binary at P_p = k P_bin (``period_ratio`` k, default the
    model's): the survey's own per-source selection where it carries one (``survey.selection``,
    from ``gaiacbp search``), else the model's detection model on the analytic S/N (the step
    criterion or the injection–recovery table)."""
    k = model.planets.period_ratio if period_ratio is None else period_ratio
    if survey.selection is not None:
        p = as_float(k) * np.asarray(survey.p_bin, float)
        return source_levels(survey.m_bin, p, survey.distance, survey.selection)
    return survey_levels_padded(survey, period_ratio=k, detection=detection_model(model))


__all__ = ["UNREACHABLE_MJ", "SourceSelection", "level_survey", "source_levels",
           "survey_levels"]
