"""gaiacbp: Gaia astrometry of circumbinary planets.

A forward yield model after Sahlmann, Triaud & Martin (2015), its selection function as an exact,
deterministic NumPyro likelihood, mock Gaia catalogues and predictive checks.

The library never switches JAX's precision at import: entry points (the CLI, tests, notebooks)
call ``jax.config.update("jax_enable_x64", True)`` themselves, and physics results are float64.
"""

from . import constants, orbits, photometry, precision, stability

__version__ = "0.1.0"

__all__ = ["__version__", "constants", "orbits", "photometry", "precision", "stability"]
