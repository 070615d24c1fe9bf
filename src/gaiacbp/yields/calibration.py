r"""Calibration of the planet mass function against the paper's r̄_det column (science.md §6).

The paper's f_p(M) (synthesised from radial-velocity surveys) is not available in numbers, so
the shape parameters θ = (c, M_turn, a) of :mod:`gaiacbp.population.massfunction` — the turnover
slope, the turnover mass and the power law above it — are fitted once so that the fiducial forecast
reproduces Table 1's r̄_det per shell:

.. math:: \hat θ = \arg\min_θ \sum_s \left[\bar r_{det,s}(θ) − \bar r^{paper}_{det,s}\right]^2 .

The bounds stay at the paper's hard 0.31 and 30 M_J (M_max = M_cap = 30). The synthetic
binaries are drawn once (fixed seed) and compressed per shell; each trial θ then costs one
:func:`gaiacbp.yields.selection.detection_sum`. The minimiser is a coarse grid followed by BFGS in
(c, ln M_turn, a), restarted where its line search stalls. This is the one place where the
model is fitted to the reference numbers.
"""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.optimize import minimize

from gaiacbp.config import ModelConfig

from .forecast import plan_shells, run_forecast
from .selection import compress, detection_sum, mass_grid


def calibrate_mass_function(model: ModelConfig, r_det_ref, *, seed: int | None = None,
                            turn_slopes=(0.5, 1.0, 2.0, 3.0, 4.0, 6.0),
                            turn_masses=(0.4, 0.6, 0.9, 1.3, 2.0, 3.0),
                            slopes=(-0.8, -0.5, -0.31, -0.15, 0.0, 0.3)) -> dict:
    """Fit (c, M_turn, a) to the reference r̄_det per shell; returns the fit and residuals
    (``success``: BFGS converged, after up to three restarts from where it stopped).

    Parameters
    ----------
    model : ModelConfig
        The fiducial model; its M_min, M_max and M_cap [M_J] are kept.
    r_det_ref : array_like
        Reference r̄_det, one per shell of the forecast (dimensionless).
    seed : int, optional
        Seed of the synthetic binaries (default ``forecast.seed``).
    turn_slopes : sequence of float, optional
        Grid of turnover slopes c for the start (dimensionless).
    turn_masses : sequence of float, optional
        Grid of turnover masses M_turn [M_J].
    slopes : sequence of float, optional
        Grid of power-law slopes a (dimensionless).

    Returns
    -------
    dict
        ``mass_turn_slope`` c, ``mass_turn_mj`` M_turn [M_J] and ``mass_slope`` a; ``rms`` and
        ``max_abs`` of the residuals in r̄_det; ``residuals`` and ``r_det`` per shell (arrays);
        ``success`` (bool).
    """
    p = model.planets
    _, sample = run_forecast(model, seed=seed, return_sample=True)
    plan = plan_shells(model)
    n_shell = len(plan.r_out)
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj, breaks_mj=(p.mass_max_mj,))
    cs = compress(jnp.asarray(sample["m_lim"]), jnp.ones(sample["m_lim"].shape, bool), edges,
                  segments=jnp.asarray(sample["shell"]), n_segments=n_shell)
    n_s = jnp.asarray(plan.n_sample, dtype=float)
    ref = jnp.asarray(np.asarray(r_det_ref, dtype=float))

    def r_det(theta):
        c, ln_turn, a = theta
        mf = p.mass_function(slope=a)._replace(turn_mj=jnp.exp(ln_turn), turn_slope=c)
        return detection_sum(cs, mf) / n_s

    loss = jax.jit(lambda th: jnp.sum((r_det(th) - ref) ** 2))
    grid = [np.array([c, np.log(m), a])
            for c, m, a in itertools.product(turn_slopes, turn_masses, slopes)]
    start = min(grid, key=lambda th: float(loss(jnp.asarray(th))))
    solve = jax.jit(lambda x0: minimize(loss, x0, method="BFGS"))
    res = solve(jnp.asarray(start))
    for _ in range(3):  # BFGS may stop on its line search (status 3) in the flat valley: restart
        if res.success:
            break
        res = solve(res.x)
    th = np.asarray(res.x)
    resid = np.asarray(r_det(res.x) - ref)
    return {
        "mass_turn_slope": float(th[0]),
        "mass_turn_mj": float(np.exp(th[1])),
        "mass_slope": float(th[2]),
        "rms": float(np.sqrt(np.mean(resid**2))),
        "max_abs": float(np.max(np.abs(resid))),
        "residuals": resid,
        "r_det": np.asarray(r_det(res.x)),
        "success": bool(res.success),
    }


__all__ = ["calibrate_mass_function"]
