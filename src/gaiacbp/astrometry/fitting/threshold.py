r"""The Δχ² detection threshold at a chosen false-alarm probability, from fits of null data.

A planet-free source still gains Δχ² > 0 from the search over ~10³ trial periods of the
cascade (:mod:`.cascade`); the threshold at a chosen false-alarm probability comes from fits of
simulated null data (:func:`false_alarm_threshold`, ``benchmarks/bench_epochs.py``): an
exponential fitted to the tail of the null Δχ², extrapolated to the false-alarm probability.
"""

from typing import NamedTuple

import numpy as np


class Threshold(NamedTuple):
    """Δχ² detection threshold at false-alarm probability ``fap`` from null fits:
    ``value`` ± ``error`` (1σ from the tail-scale error), the tail model (``u`` the tail's
    start, ``scale`` of the exponential), ``n_null``, ``n_tail`` and ``n_above`` (nulls above
    ``value``)."""

    value: float
    error: float
    fap: float
    u: float
    scale: float
    n_null: int
    n_tail: int
    n_above: int


def false_alarm_threshold(null_delta_chi2, fap: float, *, tail_fraction: float = 0.1) -> Threshold:
    r"""Threshold x with P(Δχ²_null > x) = ``fap``, from an exponential fit to the null tail.

    The largest ``tail_fraction`` q of the nulls, above u (their (1 − q) quantile), are taken
    to follow P(Δχ² > x) = q exp(−(x − u)/s); the maximum-likelihood s is the mean excess and
    x = u + s ln(q / fap), with error ln(q/fap) s/√n_tail. The maximum of χ²_k-like statistics
    over many trials has P(> x) ∝ x^{k/2−1} e^{−x/2}, whose local exponential scale falls towards
    2 with x: a scale fitted lower in the tail extrapolates conservatively (a higher threshold).
    For ``fap`` ≥ q the empirical quantile is returned.

    Parameters
    ----------
    null_delta_chi2 : array_like
        Δχ² of fits of planet-free (null) data, any shape; non-finite values are dropped.
    fap : float
        False-alarm probability P(Δχ²_null > x) of the threshold.
    tail_fraction : float
        Fraction q of the nulls (the largest) that the exponential is fitted to.

    Returns
    -------
    Threshold
        The threshold x (``value``, in units of Δχ²) with its 1σ ``error``, the tail model and
        the counts.
    """
    x = np.sort(np.asarray(null_delta_chi2, float).ravel())
    x = x[np.isfinite(x)]
    n = x.size
    q = float(tail_fraction)
    u = float(np.quantile(x, 1.0 - q))
    exc = x[x > u] - u
    s = float(np.mean(exc)) if exc.size else float("nan")
    if fap >= q:
        value, err = float(np.quantile(x, 1.0 - fap)), 0.0
    else:
        lr = np.log(q / fap)
        value, err = u + s * lr, lr * s / np.sqrt(max(exc.size, 1))
    return Threshold(value=value, error=float(err), fap=float(fap), u=u, scale=s, n_null=n,
                     n_tail=int(exc.size), n_above=int(np.sum(x > value)))
