r"""A searched source's own detection probability, from its epochs.

For source i and a circular planet orbit of signature α [mas] (the photocentre's reflex
semi-major axis), period P and orientation θ (orbit normal isotropic, periastron and phase
uniform), the planet's along-scan signal at the source's transits is α s_θ(t_n, ψ_n), and the
search fits it on top of the model without the planet — the five astrometric parameters and,
for a binary, its fitted orbit (period, eccentricity, periastron time of the cascade's
one-orbit model; its four Thiele–Innes constants free). What of the signal that model cannot
absorb sets the Δχ² the planet adds: the non-centrality

.. math:: λ_i(α, P, θ) = α^2\,\lVert (I − H_i)\, Σ_i^{-1/2} s_θ \rVert^2,

H_i the weighted hat matrix of the nuisance model, Σ_i the transits' errors. The detection
statistic of a planet of non-centrality λ is taken as non-central χ² with ν = :data:`PLANET_DOF`
degrees of freedom (the planet orbit's four linear and three non-linear parameters; the
periodogram's search over trial periods makes the null tail longer, which the threshold from
nulls carries), so

.. math:: P_{det,i}(α, P) = \langle \Pr[χ'^2_ν(λ_i(α, P, θ)) > x] \rangle_θ,

the mean over :data:`N_ORIENTATIONS` orientations — one fixed, stratified set for every
source (cos i on a midpoint grid, ω, Ω and the phase from a fixed generator), so a source's
selection is a function of its epochs alone. The curve in α is stored as the signatures at
which it reaches the levels (b + ½)/B (the middles of B equal steps in probability) at
:data:`N_NODES` planet periods log-spaced from the fitter's shortest trial period to
``p_max_span`` × the span (:mod:`gaiacbp.yields.source_selection` reads them). Whether this
matches what the search recovers is checked by injecting planets into the same sources' epochs
(:mod:`gaiacbp.survey.injection`).
"""

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from scipy.stats import ncx2

from gaiacbp.astrometry.epochs import EpochBatch
from gaiacbp.astrometry.fitting import FitConfig
from gaiacbp.astrometry.model import design_matrix, orbit_columns, thiele_innes

PLANET_DOF: int = 7  # ν: the planet orbit's A, B, F, G and P, e, T_peri
N_ORIENTATIONS: int = 64  # orientations θ per source and period
N_NODES: int = 16  # planet periods of the stored curve
N_LEVELS: int = 16  # B: levels (b + ½)/B of the stored curve
ORIENTATION_SEED: int = 20150  # the fixed generator of the orientation set
_N_GRID: int = 257  # ln α grid per source and period for the inversion
_U_RANGE = (-3.0, 5.0)  # the grid around ln √(x / median λ₁), in ln α


def period_nodes(span_day: float, config: FitConfig | None = None) -> np.ndarray:
    """The :data:`N_NODES` planet periods [d] of the stored curve: from the fitter's shortest
    trial period to ``p_max_span`` × ``span_day``, log-spaced."""
    c = config or FitConfig()
    return np.geomspace(c.p_min_day, c.p_max_span * span_day, N_NODES)


def orientations(n: int = N_ORIENTATIONS) -> dict[str, np.ndarray]:
    """The fixed orientation set: ``inc`` [rad] (cos i on midpoints of [−1, 1]), ``omega``,
    ``node`` [rad] and ``phase`` (of periastron, in [0, 1)), from :data:`ORIENTATION_SEED`."""
    rng = np.random.default_rng(ORIENTATION_SEED)
    cos_i = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    return {"inc": np.arccos(cos_i), "omega": rng.uniform(0, 2 * math.pi, n),
            "node": rng.uniform(0, math.pi, n), "phase": rng.uniform(0, 1, n)}


def _unit_noncentrality(t, psi, f, s, mask, orbit, is_binary, periods, orient):
    """λ₁ = λ/α² [1/mas²] of one source at every period node and orientation, [C, K]."""
    wt = jnp.where(mask, 1.0 / s, 0.0)
    d = design_matrix(t, psi, f, [orbit]) * wt[:, None]
    d = d.at[:, 5:].multiply(jnp.where(is_binary, 1.0, 0.0))
    gram = d.T @ d
    gram = gram + 1e-12 * jnp.trace(gram) * jnp.eye(gram.shape[0])
    ti = jnp.stack(list(thiele_innes(1.0, orient["omega"], orient["node"], orient["inc"])), -1)

    def at_period(p):
        cols = orbit_columns(t[None], psi[None], p, 0.0, (orient["phase"] * p)[:, None])
        sig = jnp.einsum("knj,kj->kn", cols, ti) * wt[None]  # [K, n]
        proj = sig @ d  # [K, 9]
        return jnp.sum(sig**2, -1) - jnp.sum(proj * jnp.linalg.solve(gram, proj.T).T, -1)

    return jax.vmap(at_period)(periods)


def survival_table(threshold: float, dof: int = PLANET_DOF):
    """Pr[χ'²_ν(λ) > x] on a grid of ln λ: (ln λ, probability)."""
    ln_lam = np.linspace(math.log(1e-3), math.log(max(50.0 * threshold, 1e3)), 2048)
    return ln_lam, ncx2.sf(threshold, dof, np.exp(ln_lam))


def _curve(lam1, ln_alpha, grid, sf):
    """P_det at signatures exp(ln α) [A] of orientations with unit non-centralities λ₁ [K]."""
    ln_lam = 2.0 * ln_alpha[None, :] + jnp.log(jnp.maximum(lam1, 1e-300))[:, None]
    return jnp.mean(jnp.interp(ln_lam, grid, sf, left=0.0, right=1.0), axis=0)


def detection_curve(lam1, threshold: float, ln_alpha, dof: int = PLANET_DOF) -> np.ndarray:
    """P_det at signatures exp(``ln_alpha``) [A] [mas] of a source whose orientations have unit
    non-centralities ``lam1`` [K] [1/mas²]: the mean over K of Pr[χ'²_ν(α² λ₁) > x]."""
    grid, sf = survival_table(threshold, dof)
    return np.asarray(_curve(jnp.asarray(lam1), jnp.asarray(ln_alpha), jnp.asarray(grid),
                             jnp.asarray(sf)))


@partial(jax.jit, static_argnames=("n_levels",))
def _limits(lam1, threshold, grid, sf, n_levels):
    med = jnp.median(jnp.maximum(lam1, 1e-300))
    ln_a = 0.5 * jnp.log(threshold / med) + jnp.linspace(*_U_RANGE, _N_GRID)
    p = jax.lax.cummax(_curve(lam1, ln_a, grid, sf))  # monotone (interpolation noise only)
    levels = (jnp.arange(n_levels) + 0.5) / n_levels
    return jnp.where(levels <= p[-1], jnp.exp(jnp.interp(levels, p, ln_a)), jnp.inf)


def alpha_limits(lam1, threshold: float, n_levels: int = N_LEVELS,
                 dof: int = PLANET_DOF) -> np.ndarray:
    """The signatures [mas] at which P_det reaches (b + ½)/B, [..., B] (+∞: never), from unit
    non-centralities ``lam1`` [..., K] [1/mas²]."""
    grid, sf = (jnp.asarray(a) for a in survival_table(threshold, dof))
    lam1 = jnp.asarray(lam1)
    flat = lam1.reshape(-1, lam1.shape[-1])
    out = jax.vmap(lambda l1: _limits(l1, float(threshold), grid, sf, n_levels))(flat)
    return np.asarray(out).reshape(*lam1.shape[:-1], n_levels)


_noncentralities = jax.jit(jax.vmap(_unit_noncentrality,
                                    in_axes=(0, 0, 0, 0, 0, 0, 0, None, None)))


def unit_noncentralities(rows: EpochBatch, orbits, is_binary, span_day: float,
                         config: FitConfig | None = None) -> np.ndarray:
    """λ₁ [n, C, K] [1/mas²] of every source of the padded ``rows`` at the period nodes and
    orientations (module docstring); ``orbits`` (P [d], e, T_peri [d]) [n, 3] of each binary's
    fitted orbit (ignored where ``is_binary`` is False)."""
    periods = jnp.asarray(period_nodes(span_day, config))
    orient = {k: jnp.asarray(v) for k, v in orientations().items()}
    orbits = jnp.asarray(np.nan_to_num(np.asarray(orbits, float), nan=1.0))
    return np.asarray(_noncentralities(
        jnp.asarray(rows.t), jnp.asarray(rows.psi), jnp.asarray(rows.parallax_factor),
        jnp.asarray(rows.sigma), jnp.asarray(rows.mask), orbits,
        jnp.asarray(is_binary, bool), periods, orient))


def source_selection(rows: EpochBatch, orbits, is_binary, threshold: float, span_day: float,
                     config: FitConfig | None = None) -> np.ndarray:
    """``alpha_lim`` [n, C, B] [mas] of every source of the padded ``rows`` at the search's
    Δχ² ``threshold`` (module docstring; :func:`unit_noncentralities`)."""
    return alpha_limits(unit_noncentralities(rows, orbits, is_binary, span_day, config),
                        threshold)


__all__ = ["N_LEVELS", "N_NODES", "N_ORIENTATIONS", "PLANET_DOF", "alpha_limits",
           "detection_curve", "orientations", "period_nodes", "source_selection",
           "survival_table", "unit_noncentralities"]
