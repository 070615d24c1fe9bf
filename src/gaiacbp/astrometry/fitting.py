r"""Batched orbit fits of along-scan astrometry: the 5-parameter → 1-orbit → 2-orbit cascade.

Data per system: abscissae w_n [mas] with errors σ_n, scan angles ψ_n, parallax factors f_AL,n
and times t_n [d from J2017.5], padded to a common length with a mask (weight W_n = m_n/σ_n²).
For the non-linear elements θ = (P, e, φ₀) of each orbit (φ₀: mean anomaly at t = 0) the model
w = D(θ) x is linear in x = (Δα*, Δδ, ϖ, μα*, μδ, A₁, B₁, F₁, G₁, …) (:mod:`.model`), so x is
solved exactly by weighted least squares and the fit minimises the profile

.. math:: χ^2(θ) = \min_x \sum_n W_n (w_n − D_n(θ) x)^2,\qquad
          \mathrm{Cov}(x) = (D^T W D)^{-1}

(variable projection, Golub & Pereyra 1973). Each Keplerian stage (Gaia DR3 NSS and gaiamock,
El-Badry et al. 2024, do the same):

1. **Period search.** For every trial frequency ν the circular orbit (e = 0) is linear:
   X = cos 2πνt, Y = sin 2πνt. With Q an orthonormal basis of the weighted base design
   (5 parameters, or 5 + the orbit already found, its non-linear elements held), r₀ its
   residual and C the new columns {X, Y} × {cos ψ, sin ψ},
   Δχ²(ν) = (Cᵀr₀)ᵀ S⁻¹ (Cᵀr₀), S = CᵀC − (QᵀC)ᵀ(QᵀC) (a Schur complement: no refit per
   trial; every sum over transits is a matrix product, the angle addition that gives every
   trial's cos, sin from a block's start is done inside that product, and the searches with
   a held orbit reuse the first search's CᵀC − (Q₅ᵀC)ᵀ(Q₅ᵀC) of the five astrometric
   columns; :func:`_periodogram`). Trial frequencies are uniform in ν from
   1/(``p_max_span`` × T) to 1/``p_min_day`` with spacing 1/(``oversample`` T) — the
   resolution a span T needs, which a grid uniform in log P would waste at short periods —
   plus ``n_long`` log-spaced periods from T/2 to the longest, where the frequency grid is
   coarse in log P.
2. **Eccentricity and phase scan** at the ``n_candidates`` highest periodogram peaks: the same
   Δχ² for the Keplerian X, Y on a grid of e (``ecc_grid``) × φ₀ (``n_phase`` values), at the
   peak frequency and ``scan_offsets`` grid steps around it (the circular peak of an eccentric
   orbit can lie a step or more from its period, most of all near one year, where the orbit
   trades signal with the parallax).
3. **Levenberg–Marquardt** (Marquardt 1963) on all non-linear parameters of the model, in
   u = (ln P, √e cos φ₀, √e sin φ₀) per orbit (smooth through e = 0; flat in u is uniform in e
   and φ₀), from the best scan point of each candidate, ``n_iter`` fixed iterations, with
   Kaufman's (1975) variable-projection Jacobian −P⊥ (∂D/∂u) x̂ (∂D/∂u by forward-mode AD
   through the Kepler solver). Steps leaving P ∈ [p_min, p_max], e < ``ecc_max`` or the period
   separation below are rejected. The lowest χ² wins.

The two-orbit stage searches the second period with a one-orbit solution held — its linear
parameters refitted and its (ln P, h, k) free to first order (``linearize_held``: the design
derivatives (∂D/∂u) x̂ join the base model, so that a binary orbit biased by the planet it has
not yet seen does not leak alias peaks) — and then refines both orbits jointly. With two strong
signals the best one-orbit fit can be an alias of the scanning law that fits parts of both
(Gaia's 63-day precession and half-year revisits alias short periods), so the second search
starts from the best one-orbit solution and from the next distinct ones in order of their
periodogram peak (``n_second_starts`` in all), and once more from the pair of the
``n_pair_peaks`` highest one-orbit peaks whose circular two-orbit model fits best; the lowest χ²
wins. Then each orbit of the two-orbit solution is refined alone as a one-orbit model, and
the one-orbit χ² is the lowest found (so that a one-orbit search that missed the stronger
signal does not credit the second orbit with it). The two periods must differ by the factor
``planet_min_ratio`` either way (the first orbit found may be the binary's or, for a binary
with a faint photocentre orbit, the planet's):
circumbinary orbits inside ~2 P_bin are unstable for any mass ratio (Holman & Wiegert 1999:
a_c ≥ 1.6 a_bin, so P_c ≥ 2.0 P_bin at e_bin = 0, μ → 0). The orbits are then ordered by
period: inner (the binary), outer (the planet).

Detection statistic for the planet: for a binary, Δχ² = χ²(1 orbit) − χ²(2 orbits), the
significance of the second Keplerian (the model without the planet is the binary orbit; when
the planet's signal exceeds the binary photocentre's, the first stage finds the planet, the
second the binary, and Δχ² tests the weaker of the two, as the nested models require); for a
single star Δχ² = χ²(5) − χ²(1 orbit). A binary whose photocentre orbit is undetectable
(f ≈ β) shows its planet as the only orbit: for it, ``delta_chi2_orbit`` is the relevant
statistic (``is_binary=False``).

A planet-free source still gains Δχ² > 0 from the search over ~10³ trial periods; the
threshold at a chosen false-alarm probability comes from fits of simulated null data
(:func:`false_alarm_threshold`, ``benchmarks/bench_epochs.py``).

Everything is vmapped over systems and jitted once per (chunk size, padded length, grid);
:func:`fit_cascade` loops over chunks of systems on the host so that memory stays bounded, in
order of their number of transits, each chunk padded to the :func:`padded_length` of its longest.
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .kepler import orbit_xy
from .model import (
    N_ASTROMETRIC,
    astrometric_columns,
    campbell_from_thiele_innes,
    orbit_columns,
)
from .model import planet_mass_from_reflex as _planet_mass_from_reflex

_TWO_PI = 2.0 * np.pi
_RIDGE = 1e-12  # relative ridge on the equilibrated normal matrix (unit diagonal)


class FitConfig(NamedTuple):
    """Settings of the cascade (module docstring). Periods in days."""

    p_min_day: float = 2.0  # shortest trial period
    p_max_span: float = 3.0  # longest trial period / time span of the data
    oversample: float = 3.0  # frequency-grid points per 1/T
    n_long: int = 16  # extra log-spaced trial periods between T/2 and the longest
    n_candidates: int = 3  # periodogram peaks refined in the one-orbit search
    n_candidates_second: int = 2  # … and per start of the second-orbit search
    ecc_grid: tuple[float, ...] = (0.0, 0.3, 0.6, 0.85)  # e values of the scan
    n_phase: int = 6  # φ₀ values of the scan (for e > 0)
    n_iter: int = 20  # Levenberg–Marquardt iterations per start
    ecc_max: float = 0.95  # upper bound on e in the refinement
    planet_min_ratio: float = 2.0  # the two orbits' periods differ by this factor (0: free)
    n_second_starts: int = 2  # one-orbit solutions the second search starts from (≤ n_cand.)
    n_pair_peaks: int = 6  # one-orbit peaks paired for a joint two-orbit start (0: none)
    linearize_held: bool = True  # the held orbit may move to first order in the search
    block: int = 256  # trial frequencies per angle-addition block of the periodogram
    scan_offsets: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0)  # scanned around each peak
                                                                   # [frequency-grid steps]


class ModelFit(NamedTuple):
    """One model of the cascade, per system (leading axis n_sys).

    ``chi2``; ``linear`` (…, 5 + 4k): (Δα*, Δδ [mas], ϖ [mas], μα*, μδ [mas/yr], then A, B, F, G
    [mas] per orbit); ``linear_cov`` (…, 5 + 4k, 5 + 4k) = (DᵀWD)⁻¹ at the best non-linear
    elements (conditional on them: their own uncertainty is not propagated);
    ``period_day``, ``ecc``, ``t_peri_day`` (…, k) [d, d from J2017.5].
    """

    chi2: jnp.ndarray
    linear: jnp.ndarray
    linear_cov: jnp.ndarray
    period_day: jnp.ndarray
    ecc: jnp.ndarray
    t_peri_day: jnp.ndarray


class CascadeResult(NamedTuple):
    """The cascade per system.

    ``five``, ``one``, ``two``: the three models (``two`` with its orbits in order of period:
    inner = the binary, outer = the planet); ``n_obs`` (unmasked transits);
    ``delta_chi2_orbit`` = χ²₅ − χ²₁ (the first orbit's significance);
    ``delta_chi2_second`` = χ²₁ − χ²₂ (the second orbit's: the weaker of the two, since χ²₁ is
    the best one-orbit model); and the planet's detection statistic ``delta_chi2_planet``: the
    second orbit's for binaries, the first's for single stars.
    """

    five: ModelFit
    one: ModelFit
    two: ModelFit
    n_obs: jnp.ndarray
    delta_chi2_orbit: jnp.ndarray
    delta_chi2_second: jnp.ndarray
    delta_chi2_planet: jnp.ndarray


# ----------------------------------------------------------------------------- grids


class FrequencyGrid(NamedTuple):
    """Trial frequencies [1/d]: ``n_uniform`` values nu0 + k dnu, then the ``tail`` values."""

    nu0: float
    dnu: float
    n_uniform: int
    tail: tuple[float, ...]


def frequency_grid(span_day: float, config: FitConfig | None = None) -> FrequencyGrid:
    """The first search's grid for data spanning ``span_day`` (module docstring)."""
    config = FitConfig() if config is None else config
    span = float(span_day)
    p_max = config.p_max_span * span
    nu0 = 1.0 / p_max
    dnu = 1.0 / (config.oversample * span)
    n_uniform = int(np.floor((1.0 / config.p_min_day - nu0) / dnu)) + 1
    tail = ()
    if config.n_long > 0:  # between the uniform grid's points: log-midpoints, endpoints excluded
        edges = np.geomspace(0.5 * span, p_max, config.n_long + 1)
        tail = tuple(float(x) for x in 1.0 / np.sqrt(edges[1:] * edges[:-1]))
    return FrequencyGrid(nu0, dnu, n_uniform, tail)


def trial_periods(span_day: float, config: FitConfig | None = None) -> np.ndarray:
    """Trial periods [d] of the first search, ascending (:func:`frequency_grid`)."""
    g = frequency_grid(span_day, config)
    nu = np.concatenate([g.nu0 + g.dnu * np.arange(g.n_uniform), np.asarray(g.tail)])
    return np.sort(1.0 / nu)


def _scan_grid(config: FitConfig):
    """(e, φ₀) pairs of the eccentricity–phase scan (e = 0 once)."""
    phases = np.arange(config.n_phase) * _TWO_PI / config.n_phase
    es, ps = [], []
    for e in config.ecc_grid:
        if e <= 0.0:
            es.append(0.0)
            ps.append(0.0)
        else:
            es.extend([e] * config.n_phase)
            ps.extend(phases)
    return np.asarray(es), np.asarray(ps)


# ----------------------------------------------------------------------------- linear algebra


def _u_to_elements(u):
    """(ln P, h, k) → (P, e, φ₀) with e = h² + k², φ₀ = atan2(k, h)."""
    logp, h, k = u[..., 0], u[..., 1], u[..., 2]
    return jnp.exp(logp), h * h + k * k, jnp.arctan2(k, h)


def _elements_to_u(period, ecc, phase0):
    r = jnp.sqrt(ecc)
    return jnp.stack([jnp.log(period), r * jnp.cos(phase0), r * jnp.sin(phase0)], axis=-1)


def _orbit_cols(t, psi, u):
    p, e, phi0 = _u_to_elements(u)
    # M = 2π t/P + φ₀  ⇔  T_peri = −φ₀ P / 2π
    return orbit_columns(t, psi, p, e, -phi0 * p / _TWO_PI)


def _design(data, us):
    t, psi, f = data["t"], data["psi"], data["f"]
    cols = [astrometric_columns(t, psi, f)] + [_orbit_cols(t, psi, u) for u in us]
    return jnp.concatenate(cols, axis=-1)


def _wls(d, data, *, with_cov=False):
    """Weighted least squares of w on the design ``d``: (weighted residual, x, Cov(x) or None).

    Normal equations equilibrated to unit diagonal, a 1e-12 ridge, Cholesky.
    """
    sw = data["sw"]
    dw = d * sw[:, None]
    y = data["w"] * sw
    n = dw.T @ dw
    s = 1.0 / jnp.sqrt(jnp.diagonal(n) + 1e-300)
    ns = n * s[:, None] * s[None, :] + _RIDGE * jnp.eye(n.shape[0])
    chol = jnp.linalg.cholesky(ns)
    xs = jax.scipy.linalg.cho_solve((chol, True), s * (dw.T @ y))
    x = s * xs
    r = y - dw @ x
    if not with_cov:
        return r, x, None
    cov = jax.scipy.linalg.cho_solve((chol, True), jnp.eye(n.shape[0])) * s[:, None] * s[None, :]
    return r, x, cov


# ----------------------------------------------------------------------------- stages


def _quad_form_4(smat, b):
    """bᵀ S⁻¹ b for a batch of symmetric 4×4 S (dict (i, j) → array, i ≥ j) by an unrolled
    Cholesky factorisation (pivots floored at 1e-300: a singular S gives a finite value)."""
    lower = {}
    for i in range(4):
        for j in range(i + 1):
            acc = smat[(i, j)] - sum(lower[(i, k)] * lower[(j, k)] for k in range(j))
            if i == j:
                lower[(i, i)] = jnp.sqrt(jnp.maximum(acc, 1e-300))
            else:
                lower[(i, j)] = acc / lower[(j, j)]
    z, out = [], 0.0
    for i in range(4):
        zi = (b[i] - sum(lower[(i, k)] * z[k] for k in range(i))) / lower[(i, i)]
        z.append(zi)
        out = out + zi * zi
    return out


class _Base(NamedTuple):
    """A base model's weighted quantities for the Schur-complement Δχ² of an added orbit."""

    q: jnp.ndarray  # (n, p) orthonormal basis of the weighted base design
    mmat: jnp.ndarray  # (n, 2p + 2): [Q sw cos ψ, Q sw sin ψ, sw cos ψ r₀, sw sin ψ r₀]
    wpsi: jnp.ndarray  # (n, 3): W {cos²ψ, cos ψ sin ψ, sin²ψ}
    chi2: jnp.ndarray  # χ² of the base model


def _base(data, base_us, linearize: bool = False) -> _Base:
    """The base model of a search: 5 astrometric columns and the held orbits' 4 each; with
    ``linearize`` also (∂D/∂u) x̂ per held orbit (3 columns each, x̂ the base fit's linear
    parameters), so that the held orbits' (ln P, h, k) may move to first order with the trial
    orbit — a held orbit slightly off its joint optimum otherwise leaks alias peaks.

    The astrometric columns come first, so Q's first five columns span them whatever the held
    orbits (what :func:`_periodogram` relies on to share work between searches)."""
    sw, psi = data["sw"], data["psi"]
    d = _design(data, base_us)
    if linearize and base_us:
        _, x, _ = _wls(d, data)
        extra = []
        for j, u in enumerate(base_us):
            dc = jax.jacfwd(_orbit_cols, argnums=2)(data["t"], psi, u)  # (n, 4, 3)
            extra.append(jnp.einsum("nik,i->nk", dc, x[5 + 4 * j: 9 + 4 * j]))
        d = jnp.concatenate([d, *extra], axis=1)
    q, _ = jnp.linalg.qr(d * sw[:, None])
    y = data["w"] * sw
    r0 = y - q @ (q.T @ y)
    cw, sn = jnp.cos(psi) * sw, jnp.sin(psi) * sw
    mmat = jnp.concatenate([q * cw[:, None], q * sn[:, None], (cw * r0)[:, None],
                            (sn * r0)[:, None]], axis=1)
    wpsi = jnp.stack([cw * cw, cw * sn, sn * sn], axis=1)
    return _Base(q, mmat, wpsi, r0 @ r0)


# The added columns C: 0 X cos ψ, 1 X sin ψ, 2 Y cos ψ, 3 Y sin ψ; the 4 × 4 matrices CᵀC and
# S are kept as their 10 entries (i ≥ j) in this order, as (…, 10) arrays
_PAIRS = ((0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2), (3, 3))


def _gram_entries(xx, xy, yy):
    """CᵀC (…, 10) from its three products with W {cos²ψ, cos ψ sin ψ, sin²ψ} (…, 3) each."""
    return jnp.stack([xx[:, 0], xx[:, 1], xx[:, 2], xy[:, 0], xy[:, 1], yy[:, 0], xy[:, 1],
                      xy[:, 2], yy[:, 1], yy[:, 2]], axis=1)


def _gram(x, y, wpsi):
    """CᵀC for a batch of trial orbits ``x``, ``y`` (k, n) → (k, 10): products of x², xy, y²
    with W {cos²ψ, cos ψ sin ψ, sin²ψ}."""
    return _gram_entries((x * x) @ wpsi, (x * y) @ wpsi, (y * y) @ wpsi)


def _schur_dchi2(s, mx, my, n_q):
    """Remove ``n_q`` basis columns from S and give the Δχ² of the added orbits.

    ``s`` (k, 10): S of the columns removed so far (CᵀC for none); ``mx``, ``my`` (k, 2 n_q + 2):
    x and y times [Q sw cos ψ, Q sw sin ψ, sw cos ψ r₀, sw sin ψ r₀] for the basis columns Q to
    remove and the base's residual r₀. Returns S − (QᵀC)ᵀ(QᵀC) and Δχ² = (Cᵀr₀)ᵀ S⁻¹ (Cᵀr₀),
    S with a 10⁻¹⁰ relative ridge, inverted by an unrolled 4 × 4 Cholesky factorisation.
    """
    qtc = [mx[:, :n_q], mx[:, n_q:2 * n_q], my[:, :n_q], my[:, n_q:2 * n_q]]
    b = [mx[:, 2 * n_q], mx[:, 2 * n_q + 1], my[:, 2 * n_q], my[:, 2 * n_q + 1]]
    s = s - jnp.stack([jnp.sum(qtc[i] * qtc[j], axis=1) for i, j in _PAIRS], axis=1)
    smat = {ij: s[:, k] for k, ij in enumerate(_PAIRS)}
    ridge = 1e-10 * (smat[(0, 0)] + smat[(1, 1)] + smat[(2, 2)] + smat[(3, 3)])
    for i in range(4):
        smat[(i, i)] = smat[(i, i)] + ridge
    return s, _quad_form_4(smat, b)


def _added_dchi2(base: _Base, x, y):
    """Δχ² of adding orbit columns {X, Y} × {cos ψ, sin ψ} to the base model, for a batch of
    trial orbits: ``x``, ``y`` (k, n) → (k,).

    With Q the base basis, r₀ its residual and C the new weighted columns,
    S = CᵀC − (QᵀC)ᵀ(QᵀC) and Δχ² = (Cᵀr₀)ᵀ S⁻¹ (Cᵀr₀): every sum over transits is a matrix
    product of x, y, x², xy, y² with fixed (n, ·) matrices (:func:`_gram`,
    :func:`_schur_dchi2`).
    """
    return _schur_dchi2(_gram(x, y, base.wpsi), x @ base.mmat, y @ base.mmat,
                        base.q.shape[1])[1]


def _trig_products(ca, sa, cb, sb, m):
    """Σₙ cos φₖₙ mₙ and Σₙ sin φₖₙ mₙ for the phases φ = aⱼ + bᵢ of the trials k = j·blk + i.

    ``ca``, ``sa`` (nb, n): cos and sin of a; ``cb``, ``sb`` (blk, n): of b; ``m`` (n, c) → two
    (nb·blk, c) arrays. The angle addition cos(a + b) = cos a cos b − sin a sin b goes into the
    matrix product: the block offsets modulate ``m`` and one (blk, 2n) × (2n, nb·2c) product
    gives every trial, so no (trials × transits) array is formed (on a CPU that array's memory
    traffic, not the arithmetic, set the periodogram's speed).
    """
    ca, sa = ca[:, :, None], sa[:, :, None]
    left = jnp.concatenate([cb, sb], axis=1)  # (blk, 2n)
    right = jnp.concatenate([jnp.concatenate([ca * m, sa * m], axis=2),
                             jnp.concatenate([-sa * m, ca * m], axis=2)], axis=1)
    out = jnp.einsum("in,jnc->jic", left, right)  # (nb, blk, 2c)
    c = m.shape[1]
    out = out.reshape(-1, 2 * c)
    return out[:, :c], out[:, c:]


class _Gram5(NamedTuple):
    """S₅ = CᵀC − (Q₅ᵀC)ᵀ(Q₅ᵀC) of the five astrometric columns (basis Q₅) at every trial
    frequency of a periodogram: ``uniform`` (blocks × block, 10) and ``tail`` (n_tail, 10)."""

    uniform: jnp.ndarray
    tail: jnp.ndarray


def _periodogram(data, base: _Base, nu0, dnu, n_uniform, tail, block, gram5=None):
    """Δχ² of adding a circular orbit (X = cos φ, Y = sin φ, φ = 2πνt) at each trial frequency
    to the base model (:func:`_added_dchi2`).

    Frequencies: ``n_uniform`` values nu0 + k dnu (nu0, dnu may be traced), then ``tail``. The
    uniform ones, in blocks of ``block``, have phases φ = aⱼ + bᵢ (aⱼ the block's start, bᵢ
    the offset in it), and every sum over transits comes from :func:`_trig_products`: x and y
    times the base's matrix, and CᵀC through x² = (1 + cos 2φ)/2, xy = sin 2φ / 2,
    y² = (1 − cos 2φ)/2 — the same products at the doubled phases.

    Every base begins with the five astrometric columns (:func:`_base`), and the part of S they
    remove depends only on their span, not on the rest of the base. So the five-parameter
    search (``gram5=None``, its base the five columns alone) returns its S per trial, S₅
    (:class:`_Gram5`), and a search with held orbits takes it as ``gram5`` and removes only
    its further basis columns: no CᵀC and no products with the five columns. Returns
    (frequencies, Δχ², S per trial of the base when ``gram5`` is None — S₅ for the
    five-parameter base — else None).
    """
    t = data["t"]
    blk = min(block, n_uniform)
    nb = -(-n_uniform // blk)
    n_q = base.q.shape[1]
    if gram5 is None:
        mmat, n_rm = base.mmat, n_q
    else:  # the held orbits' columns of Q (after the five astrometric ones) and r₀
        n5 = N_ASTROMETRIC
        mmat = jnp.concatenate([base.mmat[:, n5:n_q], base.mmat[:, n_q + n5:2 * n_q],
                                base.mmat[:, 2 * n_q:]], axis=1)
        n_rm = n_q - n5
    a = _TWO_PI * (nu0 + blk * dnu * jnp.arange(nb))[:, None] * t[None, :]
    b = _TWO_PI * dnu * jnp.arange(blk)[:, None] * t[None, :]
    ca, sa, cb, sb = jnp.cos(a), jnp.sin(a), jnp.cos(b), jnp.sin(b)
    mx, my = _trig_products(ca, sa, cb, sb, mmat)
    if gram5 is None:  # the doubled phases: cos 2θ = 2 cos²θ − 1, sin 2θ = 2 sin θ cos θ
        c2, s2 = _trig_products(2.0 * ca * ca - 1.0, 2.0 * sa * ca, 2.0 * cb * cb - 1.0,
                                2.0 * sb * cb, base.wpsi)
        half = 0.5 * jnp.sum(base.wpsi, axis=0)
        s_uni = _gram_entries(half + 0.5 * c2, 0.5 * s2, half - 0.5 * c2)
    else:
        s_uni = gram5.uniform
    s_uni, power = _schur_dchi2(s_uni, mx, my, n_rm)
    nu = nu0 + dnu * jnp.arange(n_uniform)
    power = power[:n_uniform]
    s_tail = jnp.zeros((0, len(_PAIRS)))
    if tail:
        nu_tail = jnp.asarray(tail)
        ph = _TWO_PI * nu_tail[:, None] * t[None, :]
        x, y = jnp.cos(ph), jnp.sin(ph)
        s_tail = _gram(x, y, base.wpsi) if gram5 is None else gram5.tail
        s_tail, p_tail = _schur_dchi2(s_tail, x @ mmat, y @ mmat, n_rm)
        nu, power = jnp.concatenate([nu, nu_tail]), jnp.concatenate([power, p_tail])
    return nu, power, (_Gram5(s_uni, s_tail) if gram5 is None else None)


def _peaks(nu, power, allowed, n):
    """Indices of the ``n`` highest local maxima (in frequency) of ``power`` among ``allowed``."""
    order = jnp.argsort(nu)
    pw = jnp.where(allowed, power, -jnp.inf)[order]
    left = jnp.concatenate([jnp.array([-jnp.inf]), pw[:-1]])
    right = jnp.concatenate([pw[1:], jnp.array([-jnp.inf])])
    loc = (pw > left) & (pw >= right) & jnp.isfinite(pw)  # a plateau counts once
    # the n highest by n argmax passes: lax.top_k sorts all trials, which on a CPU costs more
    # than the periodogram's products (ties go to the lower index either way)
    cand = jnp.where(loc, pw, -jnp.inf)
    slots = jnp.arange(cand.shape[0])
    idx = []
    for _ in range(n):
        i = jnp.argmax(cand)
        idx.append(jnp.where(jnp.isfinite(cand[i]), i, jnp.argmax(pw)))
        cand = jnp.where(slots == i, -jnp.inf, cand)
    return order[jnp.stack(idx)]


def _valid(us, lo, hi, config):
    """Bounds of the refinement: P in [lo, hi], e < ecc_max, periods ≥ ratio apart."""
    ok = jnp.array(True)
    for u in us:
        p, e, _ = _u_to_elements(u)
        ok = ok & (p >= lo) & (p <= hi) & (e < config.ecc_max)
    if len(us) == 2 and config.planet_min_ratio > 0:
        ok = ok & (jnp.abs(us[1][0] - us[0][0]) >= np.log(config.planet_min_ratio))
    return ok


def _residual_and_jacobian(data, a5, us):
    """Weighted residual r of the profile fit at ``us`` and Kaufman's (1975) variable-projection
    Jacobian J = −P⊥ (∂D/∂u) x̂ (the exact one less a term that vanishes with the residual)."""
    t, psi, sw = data["t"], data["psi"], data["sw"]
    def cols_twice(u):
        c = _orbit_cols(t, psi, u)
        return c, c

    cols, dcols = [], []
    for u in us:
        dc, c = jax.jacfwd(cols_twice, has_aux=True)(u)  # (n, 4, 3) and (n, 4)
        cols.append(c)
        dcols.append(dc)
    dw = jnp.concatenate([a5, *cols], axis=1) * sw[:, None]
    y = data["w"] * sw
    n = dw.T @ dw
    s = 1.0 / jnp.sqrt(jnp.diagonal(n) + 1e-300)
    chol = jnp.linalg.cholesky(n * s[:, None] * s[None, :] + _RIDGE * jnp.eye(n.shape[0]))
    x = s * jax.scipy.linalg.cho_solve((chol, True), s * (dw.T @ y))
    r = y - dw @ x
    g = jnp.concatenate([jnp.einsum("nik,i->nk", dc, x[5 + 4 * j: 9 + 4 * j])
                         for j, dc in enumerate(dcols)], axis=1) * sw[:, None]
    proj = dw @ (s[:, None] * jax.scipy.linalg.cho_solve((chol, True), s[:, None] * (dw.T @ g)))
    return r, -(g - proj)


def _levenberg_marquardt(data, u0, n_orb, lo, hi, config):
    """Levenberg–Marquardt on the profile χ² over the flattened u (3 per orbit)."""
    a5 = astrometric_columns(data["t"], data["psi"], data["f"])

    def split(v):
        return [v[3 * j: 3 * j + 3] for j in range(n_orb)]

    def evaluate(v):
        return _residual_and_jacobian(data, a5, split(v))

    def step(_, carry):
        v, r, jm, chi2, lam = carry
        g = jm.T @ r
        h = jm.T @ jm
        dg = jnp.diagonal(h)
        dg = jnp.maximum(dg, 1e-9 * jnp.max(dg) + 1e-300)
        dv = -jnp.linalg.solve(h + lam * jnp.diag(dg), g)
        v_new = v + dv
        r_new, j_new = evaluate(v_new)
        chi2_new = r_new @ r_new
        finite = jnp.isfinite(chi2_new)
        ok = (_valid(split(v_new), lo, hi, config) & finite & (chi2_new < chi2)) | (
            jnp.isinf(chi2) & finite)  # the start is always taken
        v = jnp.where(ok, v_new, v)
        r = jnp.where(ok, r_new, r)
        jm = jnp.where(ok, j_new, jm)
        chi2 = jnp.where(ok, chi2_new, chi2)
        lam = jnp.where(ok, lam * 0.3, lam * 4.0)
        return v, r, jm, chi2, lam

    # iteration 0 evaluates the start: with r = J = 0 the step is 0 and χ² < ∞ accepts it
    n = data["t"].shape[0]
    init = (u0, jnp.zeros(n), jnp.zeros((n, u0.shape[0])), jnp.asarray(jnp.inf),
            jnp.asarray(1e-3 / 0.3))
    v, _, _, chi2, _ = jax.lax.fori_loop(0, config.n_iter + 1, step, init)
    return v, chi2


def _search_orbit(data, fixed_us, grid, lo, hi, config, n_cand, gram5=None):
    """Add one orbit to the model of ``fixed_us``: search, scan, refine all.

    ``n_cand`` periodogram peaks are scanned and refined. Returns (us, χ², periods of the
    ``max(n_cand, n_pair_peaks)`` highest peaks, every refined candidate (n_cand, 3 × orbits)
    and its χ², and the periodogram's S₅ when ``fixed_us`` is empty). A search with held
    orbits takes that S₅ as ``gram5`` (:func:`_periodogram`).

    With an orbit already in the model, trial periods within a factor ``planet_min_ratio`` of
    its period are excluded (a circumbinary orbit lies outside ~2 P_bin; the first orbit found
    may be either the binary or the planet).
    """
    base = _base(data, fixed_us, linearize=config.linearize_held)
    nu, power, gram = _periodogram(data, base, grid.nu0, grid.dnu, grid.n_uniform, grid.tail,
                                   config.block, gram5)
    periods = 1.0 / nu

    def period_allowed(p):
        ok = (p >= lo) & (p <= hi)
        if fixed_us and config.planet_min_ratio > 0:
            p1 = jnp.exp(fixed_us[0][0])
            ok = ok & ((p >= config.planet_min_ratio * p1) | (p * config.planet_min_ratio <= p1))
        return ok

    allowed = period_allowed(periods)
    idx_all = _peaks(nu, power, allowed, max(n_cand, config.n_pair_peaks))
    idx = idx_all[:n_cand]
    e_grid, p_grid = _scan_grid(config)
    e_grid, p_grid = jnp.asarray(e_grid), jnp.asarray(p_grid)

    n_t = data["t"].shape[0]
    offsets = jnp.asarray(config.scan_offsets) * grid.dnu

    def scan_candidate(nu_c):
        # M = 2π t/P + φ₀ on the (e, φ₀) grid at the peak and at frequencies around it (the
        # circular peak of an eccentric orbit can sit a grid step away from its period); the
        # best Δχ² starts the refinement
        nus = nu_c + offsets
        ok = nus > 0
        ps = 1.0 / jnp.where(ok, nus, 1.0)
        ok = ok & period_allowed(ps)
        m = (_TWO_PI * data["t"][None, None, :] * nus[:, None, None]
             + p_grid[None, :, None])  # (offsets, grid, transits)
        x, y = orbit_xy(m, e_grid[None, :, None])
        dchi2 = _added_dchi2(base, x.reshape(-1, n_t), y.reshape(-1, n_t))
        dchi2 = jnp.where(ok[:, None], dchi2.reshape(nus.shape[0], -1), -jnp.inf)
        io, ig = jnp.divmod(jnp.argmax(dchi2), e_grid.shape[0])
        # start slightly off e = 0, where the √e-coordinates have no gradient
        e0 = jnp.maximum(e_grid[ig], 1e-4)
        return _elements_to_u(jnp.where(ok[io], ps[io], 1.0 / nu_c), e0, p_grid[ig])

    starts = jax.vmap(scan_candidate)(nu[idx])  # (n_cand, 3)
    n_orb = len(fixed_us) + 1
    fixed = jnp.concatenate(fixed_us) if fixed_us else jnp.zeros((0,))

    def refine(u_new):
        v0 = jnp.concatenate([fixed, u_new])
        return _levenberg_marquardt(data, v0, n_orb, lo, hi, config)

    vs, chis = jax.vmap(refine)(starts)
    chis = jnp.where(jnp.isfinite(chis), chis, jnp.inf)
    best = jnp.argmin(chis)
    v = vs[best]
    return ([v[3 * j: 3 * j + 3] for j in range(n_orb)], chis[best], periods[idx_all], vs, chis,
            gram)


def _second_starts(cands, chis, n):
    """Starts of the second search: the lowest-χ² one-orbit candidate, then the others in
    order of their periodogram peak (each period > 1% from those taken; repeats of the best
    when fewer are distinct). The peak order, not χ², ranks the runners-up: an eccentric fit to
    an alias can gain more χ² than the circular peak of a true period. cands (k, 3) → (n, 3)."""
    taken = [jnp.argmin(chis)]
    rank = jnp.arange(chis.shape[0])
    for _ in range(1, n):
        far = jnp.ones(chis.shape, bool)
        for j in taken:
            far = far & (jnp.abs(cands[:, 0] - cands[j, 0]) > 0.01)
        taken.append(jnp.where(jnp.any(far), jnp.argmin(jnp.where(far, rank, rank.size)),
                               taken[0]))
    return cands[jnp.stack(taken)]


def _pair_search(data, peak_periods, lo, hi, config):
    """Two orbits at once from the one-orbit periodogram's peaks: the pair of peak periods
    (``planet_min_ratio`` apart) whose circular two-orbit model fits best, refined by
    Levenberg–Marquardt on both orbits. → (us, χ²)."""
    ii, jj = np.triu_indices(peak_periods.shape[0], 1)
    p_a, p_b = peak_periods[ii], peak_periods[jj]
    ok = jnp.abs(jnp.log(p_a / p_b)) >= np.log(max(config.planet_min_ratio, 1.0))

    def circular(pa, pb):
        us = [_elements_to_u(pa, 1e-4, 0.0), _elements_to_u(pb, 1e-4, 0.0)]
        r, _, _ = _wls(_design(data, us), data)
        return r @ r

    chis = jnp.where(ok, jax.vmap(circular)(p_a, p_b), jnp.inf)
    best = jnp.argmin(chis)
    v0 = jnp.concatenate([_elements_to_u(p_a[best], 1e-4, 0.0),
                          _elements_to_u(p_b[best], 1e-4, 0.0)])
    v, chi2 = _levenberg_marquardt(data, v0, 2, lo, hi, config)
    chi2 = jnp.where(jnp.any(ok) & jnp.isfinite(chi2), chi2, jnp.inf)
    return [v[:3], v[3:]], chi2


def _model_fit(data, us) -> ModelFit:
    r, x, cov = _wls(_design(data, us), data, with_cov=True)
    if us:
        u = jnp.stack(us)
        p, e, phi0 = _u_to_elements(u)
        tp = -phi0 * p / _TWO_PI
    else:
        p = e = tp = jnp.zeros((0,))
    return ModelFit(chi2=r @ r, linear=x, linear_cov=cov, period_day=p, ecc=e, t_peri_day=tp)


def _cascade_one(t, psi, f, w, wt, is_binary, grid, config):
    data = {"t": t, "psi": psi, "f": f, "w": w, "sw": jnp.sqrt(wt)}
    lo, hi = config.p_min_day, 1.0 / grid.nu0
    five = _model_fit(data, [])
    us1, _, peaks1, cands1, chis1, gram5 = _search_orbit(data, [], grid, lo, hi, config,
                                                         config.n_candidates)
    one = _model_fit(data, us1)
    # the second orbit, searched with each of n_second_starts distinct one-orbit solutions
    # held: with two strong signals the best one-orbit fit can be an alias of the scanning law
    # that fits parts of both, and a runner-up the true period of one of them
    starts = _second_starts(cands1, chis1, config.n_second_starts)
    us2s, chi2s, _, _, _, _ = jax.vmap(lambda u: _search_orbit(
        data, [u], grid, lo, hi, config, config.n_candidates_second, gram5))(starts)
    k = jnp.argmin(chi2s)
    us2, chi2_2 = [u[k] for u in us2s], chi2s[k]
    if config.n_pair_peaks >= 2:
        # and from the best pair of one-orbit peaks, both orbits at once
        pair, chi2_p = _pair_search(data, peaks1, lo, hi, config)
        better = chi2_p < chi2_2
        us2 = [jnp.where(better, a, b) for a, b in zip(pair, us2, strict=True)]
        chi2_2 = jnp.minimum(chi2_p, chi2_2)
    # the best one-orbit model is at least as good as either orbit of the two-orbit solution
    # alone: when the one-orbit search missed the stronger signal (an alias won it), the
    # nested Δχ² would otherwise credit the second orbit with the first orbit's signal
    v1s, chi1s = jax.vmap(lambda u: _levenberg_marquardt(data, u, 1, lo, hi, config))(
        jnp.stack(us2))
    j = jnp.argmin(chi1s)
    one = _model_fit(data, [jnp.where(chi1s[j] < one.chi2, v1s[j], us1[0])])
    # inner orbit first (the binary), outer second (the circumbinary planet)
    swap = us2[1][0] < us2[0][0]
    inner = jnp.where(swap, us2[1], us2[0])
    outer = jnp.where(swap, us2[0], us2[1])
    two = _model_fit(data, [inner, outer])
    d1 = five.chi2 - one.chi2
    d2 = one.chi2 - two.chi2
    return CascadeResult(
        five=five, one=one, two=two, n_obs=jnp.sum(wt > 0),
        delta_chi2_orbit=d1, delta_chi2_second=d2,
        delta_chi2_planet=jnp.where(is_binary, d2, d1),
    )


@partial(jax.jit, static_argnames=("grid", "config"))
def _cascade_batch(t, psi, f, w, wt, is_binary, grid, config):
    fn = partial(_cascade_one, grid=grid, config=config)
    return jax.vmap(fn)(t, psi, f, w, wt, is_binary)


# ----------------------------------------------------------------------------- public


def padded_length(n: int) -> int:
    """The padded length of a chunk whose longest system has ``n`` transits: the next of
    32, 48, 64, 96, 128, 192, 256, … (powers of two and 1.5 × powers of two), so that a
    survey compiles a handful of shapes and pads at most 50% (25% on average)."""
    size = 32
    while size < n:
        size = size * 3 // 2 if (size & (size - 1)) == 0 else size * 4 // 3
    return size


def chunk_plan(n_obs, chunk: int, width: int, *, bucket: bool = True) -> list:
    """How :func:`fit_cascade` cuts systems with ``n_obs`` transits into chunks of ``chunk``:
    a list of (system indices, padded width). With ``bucket`` the systems are taken in order of
    n_obs and each chunk's width is the :func:`padded_length` of its longest — also when that
    exceeds the rows' ``width``, so that every call compiles the same few widths, not one per
    batch's longest system —, so only the last chunk is part-filled; otherwise in input order,
    all at ``width``."""
    n_obs = np.asarray(n_obs)
    by_length = np.argsort(n_obs, kind="stable") if bucket else np.arange(n_obs.size)
    plan = []
    for s0 in range(0, n_obs.size, chunk):
        sel = by_length[s0:s0 + chunk]
        plan.append((sel, padded_length(int(n_obs[sel].max())) if bucket else int(width)))
    return plan


def fit_cascade(t_day, psi, parallax_factor, w_mas, sigma_mas, mask=None, *, is_binary=True,
                config: FitConfig | None = None, span_day=None, chunk_size: int = 128,
                bucket: bool = True, progress: bool = False) -> CascadeResult:
    """Fit the 5-parameter, one-orbit and two-orbit models to each system (module docstring).

    Arrays are (n_sys, n_max) with ``mask`` (True: a real transit; default all; masked entries
    may hold anything, NaN included), or 1-d for one system (the result then has no leading
    axis); ``sigma_mas`` broadcasts to them. ``is_binary`` (bool or (n_sys,)) picks the
    planet's detection statistic. Trial periods: :func:`frequency_grid` of ``span_day``
    (default: the longest span among the systems).

    Systems are fitted ``chunk_size`` at a time, one compilation per chunk shape. With
    ``bucket`` the systems are taken in order of their number of transits and each chunk is
    padded to :func:`padded_length` of its longest system (otherwise all to n_max), so that
    only the last chunk is part-filled (with copies of its last system), a chunk of short
    systems is not padded to the longest of the call, and the compiled widths are the same in
    every call. ``progress`` shows a bar (tqdm).
    Returns a :class:`CascadeResult` of NumPy arrays in the input order.
    """
    config = FitConfig() if config is None else config
    arrays = [np.asarray(a, dtype=float) for a in (t_day, psi, parallax_factor, w_mas)]
    single = arrays[0].ndim == 1
    t, ps, f, w = (np.atleast_2d(a) for a in arrays)
    if not (t.shape == ps.shape == f.shape == w.shape):
        raise ValueError(f"t, psi, parallax_factor and w must share a shape, got {t.shape}, "
                         f"{ps.shape}, {f.shape}, {w.shape}")
    sig = np.broadcast_to(np.asarray(sigma_mas, dtype=float), t.shape)
    m = np.ones(t.shape, bool) if mask is None else np.broadcast_to(np.asarray(mask, bool),
                                                                    t.shape)
    m = m & np.isfinite(t) & np.isfinite(ps) & np.isfinite(f) & np.isfinite(w) & (sig > 0)
    n_sys = t.shape[0]
    n_obs = m.sum(axis=1)
    if np.any(n_obs < 14):
        raise ValueError(f"systems {np.flatnonzero(n_obs < 14)[:10].tolist()} have fewer than "
                         "14 valid transits; the two-orbit model has 13 linear parameters")
    # real transits first in every row, then clean padding (weight 0, finite values)
    order = np.argsort(~m, axis=1, kind="stable")
    t, ps, f, w, sig, m = (np.take_along_axis(a, order, axis=1) for a in (t, ps, f, w, sig, m))
    wt = np.where(m, 1.0 / np.where(m, sig, 1.0) ** 2, 0.0)
    t, ps, f, w = (np.where(m, a, 0.0) for a in (t, ps, f, w))
    isb = np.broadcast_to(np.asarray(is_binary, bool), (n_sys,))
    if span_day is None:
        tt = np.where(m, t, np.nan)
        span_day = float(np.nanmax(np.nanmax(tt, 1) - np.nanmin(tt, 1)))
    grid = frequency_grid(span_day, config)
    chunk = max(1, min(int(chunk_size), n_sys))
    jobs = chunk_plan(n_obs, chunk, t.shape[1], bucket=bucket)
    extra = max(w for _, w in jobs) - t.shape[1]
    if extra > 0:  # room for the widest chunk's padding (weight 0)
        t, ps, f, w, wt = (np.pad(a, ((0, 0), (0, extra))) for a in (t, ps, f, w, wt))
    it = jobs
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(jobs, desc="orbit fits", unit="chunk")
    pieces = []
    for sel, width in it:
        idx = np.concatenate([sel, np.full(chunk - sel.size, sel[-1])])
        cols = slice(0, width)
        res = _cascade_batch(t[idx, cols], ps[idx, cols], f[idx, cols], w[idx, cols],
                             wt[idx, cols], isb[idx], grid, config)
        res = jax.tree_util.tree_map(lambda x, k=sel.size: np.asarray(x)[:k], res)
        pieces.append((sel, res))
    where = np.concatenate([sel for sel, _ in pieces])
    inverse = np.empty(n_sys, int)
    inverse[where] = np.arange(n_sys)
    res = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[inverse],
                                 *[r for _, r in pieces])
    if single:
        res = jax.tree_util.tree_map(lambda x: x[0], res)
    return res


def fit_epochs(epochs, mask=None, **kwargs) -> CascadeResult:
    """:func:`fit_cascade` on an ``Epochs``-like NamedTuple (fields ``t``, ``psi``,
    ``parallax_factor``, ``w``, ``sigma``): one source, or a padded batch such as
    :class:`~gaiacbp.astrometry.epochs.EpochBatch`, whose ``mask`` is used unless one is given.
    Keyword arguments go to :func:`fit_cascade`."""
    if mask is None:
        mask = getattr(epochs, "mask", None)
    return fit_cascade(epochs.t, epochs.psi, epochs.parallax_factor, epochs.w, epochs.sigma,
                       mask, **kwargs)


class OrbitSolution(NamedTuple):
    """One fitted orbit: ``period_day``, ``ecc``, ``t_peri_day``, Thiele–Innes ``A, B, F, G``
    [mas] with their 4×4 covariance ``ti_cov``, and the Campbell elements ``a_mas``, ``omega``,
    ``node`` in [0, π), ``inc`` [rad] (the other solution is ω + π, Ω + π)."""

    period_day: np.ndarray
    ecc: np.ndarray
    t_peri_day: np.ndarray
    thiele_innes: np.ndarray
    ti_cov: np.ndarray
    a_mas: np.ndarray
    omega: np.ndarray
    node: np.ndarray
    inc: np.ndarray


def orbit_solution(fit: ModelFit, k: int) -> OrbitSolution:
    """Orbit ``k`` (0-based) of a :class:`ModelFit` (batched or not)."""
    sl = slice(5 + 4 * k, 9 + 4 * k)
    ti = np.asarray(fit.linear)[..., sl]
    cov = np.asarray(fit.linear_cov)[..., sl, sl]
    c = campbell_from_thiele_innes(ti[..., 0], ti[..., 1], ti[..., 2], ti[..., 3])
    return OrbitSolution(
        period_day=np.asarray(fit.period_day)[..., k], ecc=np.asarray(fit.ecc)[..., k],
        t_peri_day=np.asarray(fit.t_peri_day)[..., k], thiele_innes=ti, ti_cov=cov,
        a_mas=np.asarray(c.a_mas), omega=np.asarray(c.omega), node=np.asarray(c.node),
        inc=np.asarray(c.inc))


def planet_mass_mj(result: CascadeResult, m_bin, *, is_binary=True):
    """Planet mass [M_J] from the fitted reflex orbit and the binary's mass ``m_bin`` [M☉]:
    the outer orbit of the two-orbit model for a binary, the orbit of the one-orbit model for a
    single star, with that model's parallax (:func:`.model.planet_mass_from_reflex`)."""
    two = orbit_solution(result.two, 1)
    one = orbit_solution(result.one, 0)
    isb = np.asarray(is_binary, bool)
    a0 = np.where(isb, two.a_mas, one.a_mas)
    period = np.where(isb, two.period_day, one.period_day)
    plx = np.where(isb, np.asarray(result.two.linear)[..., 2],
                   np.asarray(result.one.linear)[..., 2])
    return np.asarray(_planet_mass_from_reflex(a0, plx, period, m_bin))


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


__all__ = [
    "CascadeResult",
    "FitConfig",
    "FrequencyGrid",
    "ModelFit",
    "OrbitSolution",
    "Threshold",
    "chunk_plan",
    "false_alarm_threshold",
    "fit_cascade",
    "fit_epochs",
    "frequency_grid",
    "orbit_solution",
    "padded_length",
    "planet_mass_mj",
    "trial_periods",
]
