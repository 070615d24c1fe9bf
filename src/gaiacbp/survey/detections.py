"""Detections in the catalogue's format, from epoch-level posterior samples.

:func:`detection_table` turns the per-detection posterior samples of
:mod:`gaiacbp.astrometry.posterior` (drawn under the fitting prior, with the interim-prior weight
of each draw: :mod:`gaiacbp.astrometry.posterior.core`) into detection rows with sample columns
(the format :func:`gaiacbp.inference.catalogue.read_detections` reads) — resampled with those
weights to equal-weight draws under the interim prior, each node known modulo 180° so that
``phi_samples`` take either candidate Φ with probability ½. Radians inside, degrees in the table
(astropy units at that boundary only). The search (:mod:`.batch`) and the epoch-level mocks
(:mod:`gaiacbp.inference.epoch_mock`) write their detections with it.
"""

from typing import TYPE_CHECKING

import astropy.units as u
import jax
import jax.numpy as jnp
import numpy as np
from astropy.table import QTable

from gaiacbp.population.inclination import orbit_normal

if TYPE_CHECKING:
    from gaiacbp.astrometry.posterior import PosteriorSamples

# Laplace draws per catalogue sample: the catalogue's equal-weight samples are resampled from
# draws weighted by the interim prior, so that most of them are distinct
LAPLACE_OVERSAMPLING = 4


def _normal_sigma_deg(inc, node):
    """Fisher σ [deg] of orbit normals (…, S) about their mean: √(⟨θ²⟩/2), θ the offsets."""
    n = np.asarray(orbit_normal(inc, node))
    m = n.mean(axis=-2)
    m = m / np.linalg.norm(m, axis=-1, keepdims=True)
    theta = np.arccos(np.clip(np.sum(n * m[..., None, :], -1), -1.0, 1.0))
    return np.rad2deg(np.sqrt(0.5 * np.mean(theta**2, axis=-1)))


def _resampled(post: "PosteriorSamples", key, n_samples: int):
    """The draws' ln weights (n, S) and ``n_samples`` equal-weight draws per system, resampled
    with them (:func:`gaiacbp.astrometry.posterior.resample_indices`): Φ₁, Φ₂ [rad], Φ [deg]
    (either candidate with probability ½), the planet's mass [M_J], period [d] and
    eccentricity, inclinations and unwrapped nodes [rad] of both orbits."""
    from gaiacbp.astrometry.posterior import mutual_inclinations, resample_indices, unwrap_nodes

    batched = post.mass_mj.ndim == 2

    def b(x):
        return np.asarray(x) if batched else np.asarray(x)[None]

    k_r, k_c = jax.random.split(key)
    lw = b(post.log_weight)
    idx = resample_indices(k_r, lw, n_samples)

    def take(x):
        return np.take_along_axis(x, idx, axis=1)

    phi1, phi2 = (b(x) for x in mutual_inclinations(post))
    phi1, phi2 = take(phi1), take(phi2)
    flip = np.asarray(jax.random.uniform(k_c, phi1.shape)) < 0.5
    draws = {"phi1": phi1, "phi2": phi2, "phi": np.rad2deg(np.where(flip, phi2, phi1)),
             "mass": take(b(post.mass_mj)), "period": take(b(post.period_day)[..., 1]),
             "ecc": take(b(post.ecc)[..., 1]),
             "inc": [take(b(post.inc)[..., j]) for j in (0, 1)],
             "node": [take(unwrap_nodes(b(post.node)[..., j])) for j in (0, 1)]}
    return lw, draws


def detection_table(post: "PosteriorSamples", host_id, *, key, n_samples: int = 1000):
    """Detections in the catalogue's format
    (:func:`gaiacbp.inference.catalogue.read_detections`) from epoch-level posterior samples.

    One row per system of ``post`` (binaries only: a single star has no mutual inclination);
    ``host_id`` names the survey row of each. The draws are resampled with their
    ``log_weight`` to ``n_samples`` equal-weight joint draws under the interim prior
    (:mod:`gaiacbp.astrometry.posterior.core`). Columns: ``host_id``; 2-d ``mass_samples``
    [M_J], ``phi_samples`` [deg] (either candidate with probability ½), ``period_samples`` [d];
    summaries ``mass``, ``mass_err``, ``period``, ``period_err``, ``ecc``, ``ecc_err`` (the
    planet's; medians and standard deviations), ``inc_bin``, ``inc_planet`` (median) with
    ``inc_bin_err``, ``inc_planet_err`` (the Fisher σ of the orbit normal, as the catalogue's
    summary form reads them), ``inc_*_sd`` (the inclination's own standard deviation),
    ``node_bin``, ``node_planet`` in [0, 180) with ``node_*_err`` (circular standard deviation),
    ``nodes_resolved`` (False), ``phi`` (median of ``phi_samples``), ``phi_1``, ``phi_2`` and
    their standard deviations ``phi_1_err``, ``phi_2_err``, ``weight_ess`` (effective fraction
    of the interim weights) and ``method``.

    Parameters
    ----------
    post : :class:`~gaiacbp.astrometry.posterior.PosteriorSamples` of n binaries (or of one,
        without the leading axis).
    host_id : n survey ids (text).
    key : a JAX PRNG key (the resampling, and the candidate Φ of each sample).
    n_samples : equal-weight samples per detection.

    Returns
    -------
    An astropy ``QTable``, one row per system: masses in M_J, periods in d, angles in deg.

    Raises
    ------
    ValueError : a single star among the systems, or not one host id per system.
    """
    from gaiacbp.astrometry.posterior.core import circular_mean_mod_pi, ess_fraction

    isb = np.atleast_1d(post.is_binary)
    if not np.all(isb):
        raise ValueError(f"detection_table: systems {np.flatnonzero(~isb).tolist()} are single "
                         f"stars; the detection format needs a binary (a mutual inclination)")
    lw, d = _resampled(post, key, n_samples)
    mass, period, ecc, inc, node = d["mass"], d["period"], d["ecc"], d["inc"], d["node"]
    n_det = mass.shape[0]
    ids = np.atleast_1d(np.asarray(host_id))
    if ids.shape[0] != n_det:
        raise ValueError(f"detection_table: {ids.shape[0]} host ids for {n_det} systems")
    t = QTable()
    t["host_id"] = ids.astype(str)
    t["mass"] = np.median(mass, 1) * u.M_jup
    t["mass_err"] = np.std(mass, 1) * u.M_jup
    t["period"] = np.median(period, 1) * u.day
    t["period_err"] = np.std(period, 1) * u.day
    t["ecc"] = np.median(ecc, 1)
    t["ecc_err"] = np.std(ecc, 1)
    for j, name in enumerate(("bin", "planet")):
        mean_node, r = circular_mean_mod_pi(node[j], axis=1)
        t[f"inc_{name}"] = np.rad2deg(np.median(inc[j], 1)) * u.deg
        t[f"inc_{name}_err"] = _normal_sigma_deg(inc[j], node[j]) * u.deg
        t[f"inc_{name}_sd"] = np.rad2deg(np.std(inc[j], 1)) * u.deg
        t[f"node_{name}"] = np.rad2deg(mean_node) * u.deg
        t[f"node_{name}_err"] = np.rad2deg(0.5 * np.sqrt(-2.0 * np.log(np.clip(r, 1e-300, 1.0))))\
            * u.deg
    t["nodes_resolved"] = np.zeros(n_det, bool)
    t["phi"] = np.median(d["phi"], 1) * u.deg
    for j, p in enumerate((d["phi1"], d["phi2"]), start=1):
        t[f"phi_{j}"] = np.rad2deg(np.median(p, 1)) * u.deg
        t[f"phi_{j}_err"] = np.rad2deg(np.std(p, 1)) * u.deg
    t["weight_ess"] = np.asarray(ess_fraction(jnp.asarray(lw)))
    t["method"] = np.full(n_det, post.method)
    t["mass_samples"] = mass * u.M_jup
    t["phi_samples"] = d["phi"] * u.deg
    t["period_samples"] = period * u.day
    return t


__all__ = ["LAPLACE_OVERSAMPLING", "detection_table"]
