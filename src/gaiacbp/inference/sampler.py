"""NUTS on the population model, compiled once and reused across data sets.

:class:`NutsSampler` drives NumPyro's NUTS kernel (Hoffman & Gelman 2014, with NumPyro's
windowed step-size and mass-matrix adaptation) with its own loop: the data are an argument of
the compiled functions, so a second data set of the same (padded) shapes — the next
simulation-based-calibration replicate — runs without retracing or recompiling. Chains run in
parallel when JAX has a device per chain (``jax.pmap``; on a CPU the CLI asks XLA for one
device per chain), otherwise vectorised on one device (``jax.vmap``). Iterations run in chunks
of equal length (one compiled ``lax.scan``, at most ``chunk`` iterations, dividing both the
warm-up and the sampling phase), which gives a progress bar at no cost.

The result holds the constrained draws (sample and deterministic sites) per chain and the
sampler statistics under ArviZ's names: ``diverging``, ``n_steps``, ``tree_depth``,
``step_size``, ``acceptance_rate``, ``energy``, ``lp``.
"""

import math
import sys
import time
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from numpyro.infer import NUTS

from gaiacbp.config import ModelConfig

from .data import fixed_population
from .numpyro_model import population_model, resolve_priors


@dataclass
class NutsResult:
    samples: dict[str, np.ndarray]  # site -> [chain, draw, ...] (constrained)
    stats: dict[str, np.ndarray]  # statistic -> [chain, draw]
    wall_s: float  # wall time of the run, compilation included (results waited for)

    @property
    def divergences(self) -> int:
        return int(np.sum(self.stats["diverging"]))

    @property
    def num_steps_mean(self) -> float:
        return float(np.mean(self.stats["n_steps"]))


class NutsSampler:
    """NUTS for ``model``'s population model with the data as the only argument.

    Parameters
    ----------
    model : gaiacbp.config.ModelConfig
        The model: priors, fixed population settings and the kernel's ``[sampler]``
        settings (dense mass matrix, target acceptance, maximum tree depth).
    chains : int
        Number of chains (in parallel with a JAX device per chain, else vectorised).
    warmup, samples : int
        Warm-up and sampling iterations per chain.
    chunk : int
        Longest run of iterations per compiled call (the length used is the largest
        divisor of both phases up to this).
    """

    def __init__(self, model: ModelConfig, *, chains: int, warmup: int, samples: int,
                 chunk: int = 100):
        sm = model.sampler
        self.chains, self.warmup, self.samples = chains, warmup, samples
        self.chunk = _chunk_length(warmup, samples, chunk)
        self.parallel = chains > 1 and jax.local_device_count() >= chains
        self.kernel = NUTS(partial(population_model, fixed=fixed_population(model),
                                   priors=resolve_priors(model)),
                           dense_mass=sm.dense_mass, target_accept_prob=sm.target_accept,
                           max_tree_depth=sm.max_tree_depth)
        lift = (partial(jax.pmap, in_axes=(0, None)) if self.parallel
                else lambda f: jax.jit(jax.vmap(f, in_axes=(0, None))))
        self._init = lift(self._init_one)
        self._advance = lift(self._advance_one)

    def _init_one(self, key, data):
        return self.kernel.init(key, self.warmup, None, model_args=(data,), model_kwargs={})

    def _advance_one(self, state, data):
        """``chunk`` NUTS iterations of one chain: the new state, the draws and statistics."""
        kernel = self.kernel
        post = kernel.postprocess_fn((data,), {})

        def step(s, _):
            s = kernel.sample(s, (data,), {})
            return s, (post(s.z), _stats(s))

        return jax.lax.scan(step, state, None, length=self.chunk)

    def run(self, key, data, *, progress: bool | None = None) -> NutsResult:
        """Warm-up and sampling on prepared data (:func:`gaiacbp.inference.data.prepare_data`).

        Parameters
        ----------
        key : jax.Array
            A JAX PRNG key (split into one per chain).
        data : PopulationData
            The compressed survey and the detections; data of the same padded shapes reuse
            the compiled functions.
        progress : bool, optional
            Show a progress bar (default: when standard error is a terminal).

        Returns
        -------
        NutsResult
            ``samples``: per site (the hyperparameters in their units: ``mass_max_mj``
            [M_J], ``sigma_phi_deg`` [deg], ``eta`` in planets per binary, the slopes
            dimensionless; and ``n_expected``, N_exp), the constrained draws, [chain, draw];
            ``stats``: ``diverging``, ``n_steps``, ``tree_depth``, ``step_size``,
            ``acceptance_rate``, ``energy``, ``lp``, each [chain, draw]; ``wall_s``: the wall
            time of the run, compilation included [s].
        """
        t0 = time.perf_counter()
        if progress is None:
            progress = sys.stderr.isatty()
        keys = jax.random.split(key, self.chains)
        state = self._init(keys, data)
        total = self.warmup + self.samples
        bar = _progress_bar(total, self.chains, self.parallel) if progress else None
        draws, stats = [], []
        done = 0
        while done < total:  # the chunk length divides both phases
            state, (z, st) = self._advance(state, data)
            if done >= self.warmup:
                draws.append(z)
                stats.append(st)
            done += self.chunk
            if bar is not None:
                jax.block_until_ready(state.i)
                bar.set_description_str("warmup" if done < self.warmup else "sample")
                bar.set_postfix_str(f"step size {float(np.mean(st['step_size'][:, -1])):.3g}, "
                                    f"{float(np.mean(st['n_steps'])):.1f} steps/it")
                bar.update(self.chunk)
        if bar is not None:
            bar.close()
        samples = _concat_draws(draws) if draws else {}
        stats = _concat_draws(stats) if stats else {}
        samples, stats = jax.device_get((samples, stats))
        return NutsResult(samples, stats, time.perf_counter() - t0)


def _chunk_length(warmup: int, samples: int, target: int) -> int:
    """The largest length ≤ ``target`` dividing both phases: every chunk then has the same
    length, so the chunk compiles once."""
    g = math.gcd(warmup, samples)
    return max(d for d in range(1, min(target, g) + 1) if g % d == 0)


def _stats(s) -> dict:
    n = s.num_steps
    return {"diverging": s.diverging, "n_steps": n,
            "tree_depth": jnp.ceil(jnp.log2(n + 1.0)).astype(int),
            "step_size": s.adapt_state.step_size, "acceptance_rate": s.accept_prob,
            "energy": s.energy, "lp": -s.potential_energy}


def _concat_draws(parts: list) -> dict:
    """Concatenate per-chunk outputs ([chain, draw, ...] each) along the draw axis."""
    return jax.tree.map(lambda *xs: np.concatenate([np.asarray(x) for x in xs], axis=1), *parts)


def _progress_bar(total: int, chains: int, parallel: bool):
    from tqdm import tqdm

    how = ("1 chain" if chains == 1 else
           f"{chains} chains {'in parallel' if parallel else 'vectorised'}")
    return tqdm(total=total, file=sys.stderr, desc="warmup",
                bar_format="{desc} |{bar:20}| {n}/{total} [{elapsed}<{remaining}] "
                           + how + "{postfix}")


__all__ = ["NutsResult", "NutsSampler"]
