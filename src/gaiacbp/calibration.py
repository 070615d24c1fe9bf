r"""Calibration of the planet mass function against the paper's r̄_det column (science.md §6).

The paper's f_p(M) (synthesised from radial-velocity surveys) is not available in numbers, so
the default mass-function parameters θ = (a, M_max, b) of :mod:`gaiacbp.massfunction` are
fitted once so that the fiducial forecast reproduces Table 1's r̄_det per shell:

.. math:: \hat θ = \arg\min_θ \sum_s \left[\bar r_{det,s}(θ) − \bar r^{paper}_{det,s}\right]^2 .

M_min and M_cap stay at the paper's 0.31 and 30 M_J. The synthetic binaries are drawn once
(fixed seed) and compressed per shell; each trial θ then costs one
:func:`gaiacbp.selection.detection_sum`. The minimiser is a coarse grid followed by BFGS in
(a, ln M_max, ln b). This is the one place where the model is fitted to the reference numbers.
"""

import itertools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.optimize import minimize

from .config import ModelConfig
from .forecast import plan_shells, run_forecast
from .massfunction import MassFunction
from .selection import compress, detection_sum, mass_grid


def read_reference_table(path: str | Path):
    """The paper's Table 1 (``shared/reference/sahlmann2015_table1.csv``) as an astropy Table."""
    from astropy.table import Table

    return Table.read(str(path), format="ascii.csv", comment="#")


def calibrate_mass_function(model: ModelConfig, r_det_ref, *, seed: int | None = None,
                            slopes=np.arange(-0.6, 1.21, 0.15),
                            m_maxes=(1.5, 2.0, 3.0, 4.0, 6.0, 10.0),
                            edge_slopes=(0.1, 0.3, 0.6, 1.0, 2.0)) -> dict:
    """Fit (a, M_max, b) to the reference r̄_det per shell; returns the fit and its residuals."""
    p = model.planets
    _, sample = run_forecast(model, seed=seed, return_sample=True)
    plan = plan_shells(model)
    n_shell = len(plan.r_out)
    edges = mass_grid(p.mass_min_mj, p.mass_cap_mj)
    cs = compress(jnp.asarray(sample["m_lim"]), jnp.ones(sample["m_lim"].shape, bool), edges,
                  segments=jnp.asarray(sample["shell"]), n_segments=n_shell)
    n_s = jnp.asarray(plan.n_sample, dtype=float)
    ref = jnp.asarray(np.asarray(r_det_ref, dtype=float))

    def r_det(theta):
        a, ln_mmax, ln_b = theta
        mf = MassFunction(a, p.mass_min_mj, jnp.exp(ln_mmax), p.mass_cap_mj, jnp.exp(ln_b))
        return detection_sum(cs, mf) / n_s

    loss = jax.jit(lambda th: jnp.sum((r_det(th) - ref) ** 2))
    grid = [np.array([a, np.log(m), np.log(b)])
            for a, m, b in itertools.product(slopes, m_maxes, edge_slopes)]
    start = min(grid, key=lambda th: float(loss(jnp.asarray(th))))
    res = minimize(loss, jnp.asarray(start), method="BFGS")
    th = np.asarray(res.x)
    resid = np.asarray(r_det(res.x) - ref)
    return {
        "mass_slope": float(th[0]),
        "mass_max_mj": float(np.exp(th[1])),
        "mass_edge_slope": float(np.exp(th[2])),
        "rms": float(np.sqrt(np.mean(resid**2))),
        "max_abs": float(np.max(np.abs(resid))),
        "residuals": resid,
        "r_det": np.asarray(r_det(res.x)),
        "success": bool(res.success),
    }


__all__ = ["calibrate_mass_function", "read_reference_table"]
