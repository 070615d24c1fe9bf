r"""Observing a batch of systems through Gaia: transits, simulated abscissae, the cascade.

The one path from a sky position to a fitted orbit that the injection–recovery batches
(:mod:`gaiacbp.astrometry.injection`), the epoch-level mocks
(:mod:`gaiacbp.inference.epoch_mock`) and ``gaiacbp epochs simulate`` share:

1. :func:`observe`: the transits of the scanning law as flown over the mission's window
   (:func:`gaiacbp.astrometry.scanning.transits`, a fraction of them lost at random), padded to
   one (n_systems, n_max) batch, and the noisy along-scan abscissae of each system
   (:func:`gaiacbp.astrometry.simulate.simulate_along_scan`) with the per-transit σ of the yield
   model (given in µas, the unit of :mod:`gaiacbp.physics.precision`) or of the photometry;
2. :func:`search`: the cascade (five parameters → one orbit → two orbits,
   :func:`gaiacbp.astrometry.fitting.fit_cascade`) of every system with enough transits for the
   two-orbit model;
3. :func:`true_signals`: what the simulated systems truly are to Gaia (each orbit's photocentre
   semi-major axis and S/N over its transits, the mutual inclination Φ), for reports.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp.physics.orbits import snr
from gaiacbp.population.inclination import orbit_normal

from .detection import MIN_TRANSITS
from .epochs import EpochBatch, Epochs, pad_epochs
from .fitting import CascadeResult, fit_cascade, padded_length
from .model import CircumbinarySystem, system_orbits
from .scanning import DR4_LOSS_FRACTION, split_transits, transits
from .simulate import simulate_along_scan

FIT_CHUNK = 128  # systems per compiled cascade call (batches of ~10³ fill the chunks well)


class Observation(NamedTuple):
    """A batch of systems as Gaia saw them."""

    epochs: EpochBatch  # padded (n_systems, n_max): geometry, simulated w [mas], σ [mas], mask
    sources: list[Epochs]  # each system's transits, unpadded (geometry only: w = 0, σ = 1)
    system: CircumbinarySystem  # the systems with every drawn field filled in


class Search(NamedTuple):
    """The cascade of the systems with at least :data:`MIN_TRANSITS` transits."""

    rows: np.ndarray  # the fitted systems (indices into the batch)
    result: CascadeResult | None  # their fits, in the order of ``rows`` (None: none fitted)


def observe(key_loss, key_sim, system: CircumbinarySystem, ra_deg, dec_deg, *,
            window: str = "dr4", loss_fraction: float = DR4_LOSS_FRACTION, sigma_m_uas=None,
            precision_model: str = "paper2015", ladder: bool = False) -> Observation:
    """Simulate Gaia's epoch astrometry of a batch of systems.

    Parameters
    ----------
    key_loss, key_sim : jax.Array
        PRNG keys of the lost transits and of the simulation (drawn orbit angles, noise).
    system : CircumbinarySystem
        The systems, every field of shape (n,) (or None: drawn).
    ra_deg, dec_deg : array_like
        Sky positions [deg], shape (n,).
    window : str
        The scanning law's mission window (``"nominal"``, ``"dr4"``, ``"dr5"``).
    loss_fraction : float
        Fraction of transits lost at random (DR4's by default); 0 keeps all.
    sigma_m_uas : array_like, optional
        Per-transit along-scan precision of each system [µas], shape (n,); None: from each
        system's G through ``precision_model``.
    precision_model : str
        The precision model used where ``sigma_m_uas`` is None.
    ladder : bool
        Pad the transits to the fitter's width ladder (at least 128,
        :func:`gaiacbp.astrometry.fitting.padded_length`) rather than to the longest system's
        number, so that calls with different numbers of transits share one compiled
        simulation (the command line's single systems).

    Returns
    -------
    Observation
    """
    tr = transits(ra_deg, dec_deg, window=window, loss_fraction=loss_fraction, key=key_loss)
    sources = split_transits(tr, len(np.atleast_1d(ra_deg)))
    longest = max((len(e.t) for e in sources), default=0)
    batch = pad_epochs(sources, max(128, padded_length(longest)) if ladder else None)
    sigma_mas = None if sigma_m_uas is None else jnp.asarray(
        np.asarray(sigma_m_uas) / 1000.0)[:, None]
    sim = simulate_along_scan(key_sim, system, batch.t, batch.psi, batch.parallax_factor,
                              sigma_mas=sigma_mas, precision_model=precision_model)
    return Observation(batch._replace(w=np.asarray(sim.w), sigma=np.asarray(sim.sigma)),
                       sources, sim.system)


def search(epochs: EpochBatch, *, span_day: float, chunk_size: int = FIT_CHUNK,
           progress: bool = False) -> Search:
    """The cascade (binaries: ``is_binary=True``) of every system of ``epochs`` with at least
    :data:`MIN_TRANSITS` transits.

    Parameters
    ----------
    epochs : EpochBatch
        Padded epochs with their abscissae ``w`` and errors ``sigma`` [mas].
    span_day : float
        The mission span that sets the fitter's period grid [d]
        (:func:`gaiacbp.astrometry.detection.snapped_span`).
    chunk_size : int
        Systems per compiled cascade call.
    progress : bool
        Show a progress bar.

    Returns
    -------
    Search
    """
    rows = np.flatnonzero(epochs.mask.sum(1) >= MIN_TRANSITS)
    if not rows.size:
        return Search(rows, None)
    res = fit_cascade(epochs.t[rows], epochs.psi[rows], epochs.parallax_factor[rows],
                      epochs.w[rows], epochs.sigma[rows], epochs.mask[rows], is_binary=True,
                      span_day=span_day, chunk_size=chunk_size, progress=progress)
    return Search(rows, res)


def true_signals(system: CircumbinarySystem, n_transits, sigma_mas) -> dict[str, np.ndarray]:
    """What each simulated system truly is to Gaia.

    Parameters
    ----------
    system : CircumbinarySystem
        Completed systems (:attr:`Observation.system`), fields of shape (n,).
    n_transits : array_like
        Each system's number of transits, shape (n,).
    sigma_mas : array_like
        Each system's typical (median) per-transit error [mas], shape (n,).

    Returns
    -------
    dict
        ``binary_a0_mas``, ``planet_a0_mas``: the photocentre orbits' semi-major axes [mas];
        ``binary_snr``, ``planet_snr``: a₀ √N / σ (:func:`gaiacbp.physics.orbits.snr`, both
        in mas); ``phi_deg``: the mutual inclination [deg].
    """
    orbits = jax.tree_util.tree_map(np.asarray, system_orbits(system))
    n, sig = np.asarray(n_transits, float), np.asarray(sigma_mas, float)
    nb = np.asarray(orbit_normal(system.inc_bin, system.node_bin))
    npl = np.asarray(orbit_normal(system.inc_planet, system.node_planet))
    cos_phi = np.clip(np.sum(nb * npl, axis=-1), -1.0, 1.0)
    return {"binary_a0_mas": orbits.binary.a_mas,
            "binary_snr": np.asarray(snr(orbits.binary.a_mas, sig, n)),
            "planet_a0_mas": orbits.planet.a_mas,
            "planet_snr": np.asarray(snr(orbits.planet.a_mas, sig, n)),
            "phi_deg": np.degrees(np.arccos(cos_phi))}


__all__ = ["FIT_CHUNK", "Observation", "Search", "observe", "search", "true_signals"]
