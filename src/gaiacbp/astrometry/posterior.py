r"""Posterior samples of a detection's orbits from its epoch astrometry: NUTS and Laplace.

Given one system's along-scan data (t, ψ, f_AL, w, σ, mask) and the cascade's best fit
(:func:`gaiacbp.astrometry.fitting.fit_cascade`: the binary's photocentre orbit and the planet's
reflex orbit, or the planet alone for a single star), draw the joint posterior of the five
astrometric parameters, the Thiele–Innes constants and (P, e, T_peri) of every orbit, and derive
what the population inference needs: planet mass, period, eccentricity, inclinations, nodes and
the two candidate mutual inclinations.

Model
-----
The likelihood is Gaussian in the abscissae, w_n ~ N(D_n(θ) x, σ_n) over the unmasked transits
(:mod:`.model`). Per orbit the non-linear elements are u = (ln P, h, k) with
(h, k) = √e (cos φ₀, sin φ₀), φ₀ = −2π T_peri/P the mean anomaly at t = 0 (J2017.5) — the
fitter's coordinates. The linear parameters are x' = (Δα*, Δδ, ϖ, μα*, μδ, A', B', F', G', …)
with the Thiele–Innes constants of each orbit turned by its phase,

.. math:: (A', F') = R(φ₀)(A, F),\quad (B', G') = R(φ₀)(B, G),\qquad
          (X', Y') = R(φ₀)(X, Y)\;\Rightarrow\; A X + F Y = A' X' + F' Y',

R a rotation (Jacobian 1, so flat in x' is flat in (A, B, F, G)). For a circular orbit
X' + iY' = e^{2πit/P} whatever φ₀: in the plain constants the posterior of a near-circular orbit
is a ring (φ₀ free, the constants turning with it); in x' it is compact and e = 0 is a regular
point. Priors (the *fitting prior*): ln P uniform on the search range of the cascade
(:func:`search_bounds`), (h, k) uniform on the disk e < e_max (uniform e and φ₀), x' flat.

The posterior mode θ̂ is polished by damped Newton steps from the cascade's fit (with flat
priors the cascade's optimum is already the mode; θ = natural parameters). The **Laplace
approximation** is the Gaussian N(θ̂, H⁻¹), H = −∇²ln p(θ̂) (``jax.hessian``), truncated to the
prior's support (draws with e ≥ e_max or P outside the range are dropped) and vmapped over
systems. **NUTS** (:func:`nuts_posterior`, NumPyro :func:`epoch_model`) samples unconstrained
coordinates η — ln P = lo + (hi − lo) sigmoid(η_P), (h, k) = √e_max v/√(1 + |v|²) (area Jacobian
e_max/(1 + |v|²)²), x' itself — through z with η = η̂ + L z, L Lᵀ the inverse Hessian in η at
the mode (eigenvalues taken in absolute value where it is not positive definite): an affine
reparameterisation (constant Jacobian) that hands the sampler a near-isotropic target. The
chains start at the best fit (``init_to_value``, z = 0) and adapt a dense mass matrix in warm-up.

When to use which: the Laplace approximation is exact in the limit of a Gaussian posterior —
high S/N, eccentricity well away from 0 (e/σ_e ≳ 3) and from e_max, a period well inside the
data span, and an inclination well away from face-on (sin i ≳ σ_i). It costs a Hessian per
system (milliseconds, vmapped). Two diagnostics say how good it is:
:attr:`PosteriorSamples.laplace_chi2_ratio` (−2 Δln p of the draws against its χ²_d
distribution: ≈ 1 when the approximation holds, ≳ 2 when the Gaussian strays into regions the
posterior does not reach, as for a curved eccentricity–phase posterior) and ``laplace_ess`` (the
effective sample fraction of the exact-over-Laplace importance weights, which in 12–19
dimensions is small, ~0.05, even for a good approximation). ``importance=True`` reweights the
draws by those ratios; with so few effective draws that made the intervals too narrow in
``benchmarks/coverage_epochs.py`` (mass coverage 0.84 instead of 0.92), so it is off by
default and worth it only where ``laplace_ess`` ≳ 0.3. In that benchmark (227 good fits at
S/N 20–100) the plain Laplace intervals cover at 0.92 (mass), 0.94 (inclination), 0.96 (Φ),
0.86 (period: 0.78 at S/N < 35, 0.91 above) and 0.82 (eccentricity, biased upwards). Use
NUTS (seconds to tens of seconds per system) for near-circular or very eccentric orbits, long
periods, S/N ≲ 35, or when ``laplace_chi2_ratio`` is ≳ 1.5; ``tests/test_epoch_posterior.py``
compares the two on a high-S/N system and ``benchmarks/coverage_epochs.py`` measures the
coverage of both.

**Conditional on the period.** ``laplace_posterior(..., planet_period_day=P)`` holds the
planet's period at P and approximates the posterior of everything else: the mode found afresh
there (circular start, x' by least squares, :data:`N_NEWTON_CONDITIONAL` Newton steps over the
free coordinates) and the Gaussian of the free block. A population model that fixes the period
(P_p = k P_bin) needs exactly this term. For orbits longer than the data the marginal differs
from it: mass and period trade along the arc, and the marginal masses came out low by a median
35 % (``tests/test_epoch_posterior.py``); the conditional ones are unbiased, but their 90 %
intervals cover at ~0.77 there (the (h, k) of a partial arc are not Gaussian).

Interim prior of the sample format
----------------------------------
The inference reads per-detection samples of (M_p, Φ) drawn under an *interim prior uniform in
M_p and isotropic in the planet's orbit normal* (:mod:`gaiacbp.inference.catalogue`). Flat
Thiele–Innes constants are not that: with r_± = a(1 ± cos i) and θ_± = ω ± Ω
(A ± G = r_± cos θ_±, B − F = r₊ sin θ₊, −(B + F) = r₋ sin θ₋),

.. math:: dA\,dB\,dF\,dG ∝ r_+ r_- dr_+ dr_- dθ_+ dθ_- ∝ a^3 \sin^2 i\; da\; d\cos i\; dω\, dΩ,

and a₀ maps to the mass at fixed (ϖ, P) by M_p³/(M_bin + M_p)² = (a₀/ϖ)³/P²
(:func:`.model.planet_mass_from_reflex`). The catalogue's ``period_samples`` are under an interim
prior uniform in P, the fitting prior is uniform in ln P. Each draw therefore gets the weight

.. math:: w = \frac{∂M_p/∂a_0}{a_0^3 \sin^2 i_p}\, P_p,

which turns the fitting prior of the planet's orbit into one uniform in M_p (given ϖ and P),
uniform in P_p (on the search range) and uniform in (cos i_p, Ω_p) — isotropic — with every
other parameter's prior unchanged. The
planet's normal is then isotropic whatever the binary's prior, so Φ has the interim prior
p(Φ) ∝ sin Φ. :func:`detection_table` resamples with these weights (systematic resampling) and
reports their effective sample fraction (``weight_ess``: low for nearly face-on planets, where
1/sin² i varies fast).

Nodes are known modulo 180° (:func:`.model.campbell_from_thiele_innes`): each node is unwrapped
about its circular mean over the draws, the candidates Φ₁ (nodes as fitted) and Φ₂ (one node
flipped) follow from :func:`gaiacbp.population.inclination.mutual_inclination_candidates`, and the
``phi_samples`` of the table take either with probability ½ (the data cannot tell them apart).

Units: mas, mas/yr, days (t from J2017.5), M☉ for the binary, M_J for planets; radians inside,
degrees in the table (astropy units at that boundary only).
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float
from gaiacbp.population.inclination import mutual_inclination_candidates, orbit_normal

from .fitting import CascadeResult, FitConfig
from .kepler import orbit_xy
from .model import astrometric_columns, campbell_from_thiele_innes, planet_mass_from_reflex

_TWO_PI = 2.0 * np.pi
_LOG_2PI = float(np.log(2.0 * np.pi))
N_NEWTON = 12  # damped Newton steps from the cascade's fit to the posterior mode
# ... and to a mode at a fixed planet period, from a circular start far from the fitted orbit
N_NEWTON_CONDITIONAL = 40
# systems x draws per vmapped chunk of laplace_posterior: each draw's model is evaluated over
# every transit at once (~1.2 GB per intermediate at 32 systems x 16000 draws x 300 transits)
LAPLACE_DRAW_BUDGET: int = 2**17


class EpochData(NamedTuple):
    """Epoch astrometry of one system (1-d arrays) or a batch ((n_sys, n_max), padded).

    ``t`` [d from J2017.5], ``psi`` [rad], ``parallax_factor``, ``w`` and ``sigma`` [mas],
    ``mask`` (True: a real transit).
    """

    t: np.ndarray
    psi: np.ndarray
    parallax_factor: np.ndarray
    w: np.ndarray
    sigma: np.ndarray
    mask: np.ndarray


def pad_epochs(epochs) -> EpochData:
    """A padded batch (n_sys, n_max) from a sequence of ``Epochs``-like per-source records
    (fields ``t``, ``psi``, ``parallax_factor``, ``w``, ``sigma``; :mod:`.epochs`), with the
    mask of the real transits (padding: zeros and σ = 1, masked out)."""
    n_max = max(len(e.t) for e in epochs)

    def col(name, fill):
        return np.stack([np.concatenate([np.asarray(getattr(e, name), float),
                                         np.full(n_max - len(e.t), fill)]) for e in epochs])

    mask = np.stack([np.arange(n_max) < len(e.t) for e in epochs])
    return EpochData(col("t", 0.0), col("psi", 0.0), col("parallax_factor", 0.0),
                     col("w", 0.0), col("sigma", 1.0), mask)


class Bounds(NamedTuple):
    """Prior support per orbit: ``log_p_lo``, ``log_p_hi`` (…, k) [ln d], ``e_max`` (a float,
    or (n,) for a batch)."""

    log_p_lo: jnp.ndarray
    log_p_hi: jnp.ndarray
    e_max: float


class PosteriorSamples(NamedTuple):
    """Draws per system (leading axis n_sys; S draws each). Orbit axis of length 2: orbit 0 is
    the binary's photocentre orbit (NaN for a single star), orbit 1 the planet's reflex orbit.

    ``period_day``, ``ecc``, ``t_peri_day`` [d from J2017.5] (n, S, 2); ``linear`` (n, S, 13):
    Δα*, Δδ, ϖ [mas], μα*, μδ [mas/yr], then (A, B, F, G) [mas] of orbit 0 and 1 (Halbwachs et al.
    2023 convention); Campbell elements ``a_mas``, ``omega``, ``node`` (in [0, π)), ``inc``
    [rad] (n, S, 2); ``mass_mj`` (n, S) the planet's mass; ``log_weight`` (n, S): ln of the
    interim-prior weight (module docstring), plus the exact-over-Laplace log ratio when drawn
    with ``importance=True`` (−∞: a Laplace draw outside the prior's support, dropped);
    ``log_laplace_ratio`` (n, S) that exact-over-Laplace log ratio (NaN for NUTS);
    ``is_binary``, ``m_bin`` [M☉] (n,); ``method`` ("laplace" or "nuts"); diagnostics (n,):
    ``laplace_ess`` (effective sample fraction of exact-over-Laplace weights; NaN for NUTS),
    ``laplace_chi2_ratio`` (median of −2 Δln p over the Laplace draws divided by the median of
    χ²_d, d the number of parameters: ≈ 1 for a Gaussian posterior, ≫ 1 where the Gaussian
    reaches far into low-probability regions, e.g. a curved or bounded posterior; NaN for NUTS),
    ``hessian_ok`` (the Hessian at the mode was positive definite),
    ``r_hat`` and ``ess`` (worst split-R̂ and smallest bulk ESS over the sampled coordinates;
    NaN for Laplace), ``n_divergent``.
    """

    period_day: np.ndarray
    ecc: np.ndarray
    t_peri_day: np.ndarray
    linear: np.ndarray
    a_mas: np.ndarray
    omega: np.ndarray
    node: np.ndarray
    inc: np.ndarray
    mass_mj: np.ndarray
    log_weight: np.ndarray
    log_laplace_ratio: np.ndarray
    is_binary: np.ndarray
    m_bin: np.ndarray
    method: str
    laplace_ess: np.ndarray
    laplace_chi2_ratio: np.ndarray
    hessian_ok: np.ndarray
    r_hat: np.ndarray
    ess: np.ndarray
    n_divergent: np.ndarray


# ----------------------------------------------------------------------------- coordinates


def _safe_angle(h, k):
    """(φ₀, cos φ₀, sin φ₀) of (h, k), gradient-safe at the origin (φ₀ = 0 there)."""
    r2 = h * h + k * k
    ok = r2 > 0.0
    hs, ks = jnp.where(ok, h, 1.0), jnp.where(ok, k, 0.0)
    r = jnp.sqrt(hs * hs + ks * ks)
    return jnp.arctan2(ks, hs), hs / r, ks / r


def _rotate_pairs(ti, c, s, sign):
    """(A, B, F, G) → (A', B', F', G') (sign = +1) or back (sign = −1), module docstring."""
    a, b, f, g = ti[..., 0], ti[..., 1], ti[..., 2], ti[..., 3]
    s = sign * s
    return jnp.stack([a * c + f * s, b * c + g * s, -a * s + f * c, -b * s + g * c], axis=-1)


def _split(theta, n_orb: int):
    """Natural parameters θ = (ln P, h, k per orbit, then x') → (ln P, h, k (k,), x')."""
    nl = theta[: 3 * n_orb].reshape(n_orb, 3)
    return nl[:, 0], nl[:, 1], nl[:, 2], theta[3 * n_orb:]


def _log_prior(theta, bounds: Bounds, n_orb: int):
    """ln of the fitting prior inside its support — 1/(hi − lo) in ln P, 1/(π e_max) on the
    (h, k) disk, flat x' — and whether θ is inside."""
    logp, h, k, _ = _split(theta, n_orb)
    lo, hi = bounds.log_p_lo, bounds.log_p_hi
    inside = jnp.all((logp > lo) & (logp < hi) & (h * h + k * k < bounds.e_max))
    return jnp.sum(-jnp.log(hi - lo) - jnp.log(jnp.pi * bounds.e_max)), inside


def _theta_from_eta(eta, bounds: Bounds, n_orb: int):
    """Sampling coordinates η → (θ, ln|∂θ/∂η|): ln P = lo + (hi − lo) sigmoid(η_P),
    (h, k) = √e_max v/√(1 + |v|²)."""
    nl = eta[: 3 * n_orb].reshape(n_orb, 3)
    lo, hi = bounds.log_p_lo, bounds.log_p_hi
    logp = lo + (hi - lo) * jax.nn.sigmoid(nl[:, 0])
    v = nl[:, 1:]
    q = 1.0 + jnp.sum(v * v, axis=-1)
    hk = jnp.sqrt(bounds.e_max) * v / jnp.sqrt(q)[:, None]
    log_jac = (jnp.log(hi - lo) + jax.nn.log_sigmoid(nl[:, 0]) + jax.nn.log_sigmoid(-nl[:, 0])
               + jnp.log(bounds.e_max) - 2.0 * jnp.log(q))
    theta = jnp.concatenate([jnp.stack([logp, hk[:, 0], hk[:, 1]], -1).reshape(-1),
                             eta[3 * n_orb:]])
    return theta, jnp.sum(log_jac)


def _eta_from_theta(theta, bounds: Bounds, n_orb: int):
    """Inverse of :func:`_theta_from_eta` (points pulled just inside the support)."""
    logp, h, k, x_rot = _split(theta, n_orb)
    lo, hi = bounds.log_p_lo, bounds.log_p_hi
    frac = jnp.clip((logp - lo) / (hi - lo), 1e-9, 1.0 - 1e-9)
    eta_p = jnp.log(frac) - jnp.log1p(-frac)
    r2 = bounds.e_max
    rho2 = jnp.minimum(h * h + k * k, 0.999 * r2)
    scale = 1.0 / jnp.sqrt(r2 - rho2)
    nl = jnp.stack([eta_p, h * scale, k * scale], axis=-1).reshape(-1)
    return jnp.concatenate([nl, x_rot])


def _predict(data, logp, h, k, x_rot):
    """Model abscissae w [mas] (n,) from natural parameters (rotated constants x')."""
    t, psi = data["t"], data["psi"]
    cols = [astrometric_columns(t, psi, data["f"])]
    s_psi, c_psi = jnp.sin(psi), jnp.cos(psi)
    for j in range(logp.shape[0]):
        period = jnp.exp(logp[j])
        phi0, c, s = _safe_angle(h[j], k[j])
        x, y = orbit_xy(_TWO_PI * t / period + phi0, h[j] ** 2 + k[j] ** 2)
        xr, yr = x * c + y * s, -x * s + y * c
        cols.append(jnp.stack([xr * c_psi, xr * s_psi, yr * c_psi, yr * s_psi], axis=-1))
    return jnp.concatenate(cols, axis=-1) @ x_rot


def _log_like(data, theta, n_orb: int):
    logp, h, k, x_rot = _split(theta, n_orb)
    r = (data["w"] - _predict(data, logp, h, k, x_rot)) * data["sw"]
    return -0.5 * jnp.sum(r * r) + data["log_norm"]


def log_posterior(theta, data, bounds: Bounds, n_orb: int):
    """ln p(θ | data) in the natural parameters θ = (ln P, h, k per orbit; x'), normalised
    likelihood times the fitting prior (unnormalised posterior); −∞ outside the support."""
    lp, inside = _log_prior(theta, bounds, n_orb)
    return jnp.where(inside, _log_like(data, theta, n_orb) + lp, -jnp.inf)


def log_posterior_eta(eta, data, bounds: Bounds, n_orb: int):
    """ln p(η | data) in the sampling coordinates (the Jacobian of θ(η) included)."""
    theta, log_jac = _theta_from_eta(eta, bounds, n_orb)
    lp, inside = _log_prior(theta, bounds, n_orb)
    return jnp.where(inside, _log_like(data, theta, n_orb) + log_jac + lp, -jnp.inf)


def _data_dict(t, psi, f, w, sigma, mask):
    t, psi, f, w, sigma = (as_float(a) for a in (t, psi, f, w, sigma))
    m = jnp.asarray(mask, bool)
    sig = jnp.where(m, sigma, 1.0)
    sw = jnp.where(m, 1.0 / sig, 0.0)
    log_norm = -jnp.sum(jnp.where(m, jnp.log(sig) + 0.5 * _LOG_2PI, 0.0), axis=-1)
    # masked entries may hold anything (NaN too): zeroed, and weighted 0
    return {"t": jnp.where(m, t, 0.0), "psi": jnp.where(m, psi, 0.0), "f": jnp.where(m, f, 0.0),
            "w": jnp.where(m, w, 0.0), "sw": sw, "log_norm": log_norm}


# ----------------------------------------------------------------------------- starts


def search_bounds(period_day, is_binary, span_day, config: FitConfig | None = None) -> Bounds:
    """The fitting prior's period ranges, those of the cascade (:mod:`.fitting`).

    ``period_day`` (n, 2): the fitted (binary, planet) periods (binary NaN for single stars);
    ``span_day`` (n,) the data spans. Every orbit: [p_min_day, p_max_span × span]; a binary's
    planet from ``planet_min_ratio`` × the fitted binary period (the cascade's stability cut,
    here with the binary's period at its best fit). Returns (n, 2) bounds in ln d.
    """
    config = FitConfig() if config is None else config
    p = np.asarray(period_day, float)
    isb = np.asarray(is_binary, bool)
    hi = np.log(config.p_max_span * np.asarray(span_day, float))
    lo_plan = np.where(isb, np.log(np.maximum(config.p_min_day,
                                              config.planet_min_ratio * np.nan_to_num(p[:, 0],
                                                                                      nan=1.0))),
                       np.log(config.p_min_day))
    lo = np.stack([np.full_like(hi, np.log(config.p_min_day)), lo_plan], axis=-1)
    return Bounds(jnp.asarray(lo), jnp.asarray(np.stack([hi, hi], -1)), float(config.ecc_max))


def cascade_start(result: CascadeResult, is_binary):
    """The cascade's best fit in this module's layout: (period_day, ecc, t_peri_day) (n, 2) and
    ``linear`` (n, 13), orbit 0 the binary (NaN for single stars), orbit 1 the planet: the
    two-orbit model for binaries, the one-orbit model for single stars."""
    isb = np.atleast_1d(np.asarray(is_binary, bool))
    two, one = result.two, result.one

    def arr(x):
        x = np.asarray(x, float)
        return x.reshape(isb.shape[0], -1)

    n = isb.shape[0]
    nan1 = np.full((n, 1), np.nan)
    has_bin = bool(np.any(isb))  # the two-orbit model is only read where a binary needs it
    out = []
    for name in ("period_day", "ecc", "t_peri_day"):
        s = np.concatenate([nan1, arr(getattr(one, name))], axis=1)
        b = arr(getattr(two, name)) if has_bin else s
        out.append(np.where(isb[:, None], b, s))
    lin_1 = arr(one.linear)
    lin_s = np.concatenate([lin_1[:, :5], np.full((n, 4), np.nan), lin_1[:, 5:]], 1)
    lin_b = arr(two.linear) if has_bin else lin_s
    out.append(np.where(isb[:, None], lin_b, lin_s))
    return tuple(out)


def _start_theta(period, ecc, t_peri, linear):
    """θ of a fit given as (P, e, T_peri) (k,) and plain constants ``linear`` (5 + 4k,)."""
    phi0 = -_TWO_PI * t_peri / period
    h, k = jnp.sqrt(ecc) * jnp.cos(phi0), jnp.sqrt(ecc) * jnp.sin(phi0)
    n_orb = period.shape[0]
    parts = [linear[:5]]
    for j in range(n_orb):
        _, c, s = _safe_angle(h[j], k[j])
        parts.append(_rotate_pairs(linear[5 + 4 * j: 9 + 4 * j], c, s, 1.0))
    nl = jnp.stack([jnp.log(period), h, k], axis=-1).reshape(-1)
    return jnp.concatenate([nl, *parts])


def _planet_log_period_index(n_orb: int) -> int:
    """Index of the planet's ln P in θ: the first coordinate of the last orbit."""
    return 3 * (n_orb - 1)


@partial(jax.jit, static_argnames="n_orb")
def _conditional_start(theta0, data, log_p, *, n_orb: int):
    """Starts for a mode at a fixed planet period (:func:`laplace_posterior`): the planet's
    ln P set to ``log_p`` and its orbit circular, the other orbits as fitted, and the linear
    parameters x' solved by weighted least squares for these (the model is linear in x')."""

    def one(theta, d, lp):
        i_p = _planet_log_period_index(n_orb)
        theta = theta.at[i_p].set(lp).at[i_p + 1].set(0.0).at[i_p + 2].set(0.0)
        logp, h, k, x_rot = _split(theta, n_orb)
        design = jax.jacfwd(lambda x: _predict(d, logp, h, k, x))(x_rot) * d["sw"][:, None]
        x = jnp.linalg.lstsq(design, d["w"] * d["sw"])[0]
        return jnp.concatenate([theta[: 3 * n_orb], x])

    return jax.vmap(one)(theta0, data, log_p)


def _equilibrated_eigh(h):
    """Eigen-decomposition of the symmetric H after scaling to unit diagonal: (s, w, u) with
    H = diag(1/s) u diag(w) uᵀ diag(1/s)."""
    s = 1.0 / jnp.sqrt(jnp.maximum(jnp.abs(jnp.diagonal(h)), 1e-300))
    w, u = jnp.linalg.eigh(h * s[:, None] * s[None, :])
    return s, w, u


def _inverse_sqrt(h, floor=1e-10):
    """L with L Lᵀ = H⁻¹ for a symmetric H, eigenvalues (equilibrated) replaced by their
    absolute values and floored at ``floor`` × the largest; and whether H was positive
    definite."""
    s, w, u = _equilibrated_eigh(h)
    ok = w[0] > floor * w[-1]
    w = jnp.maximum(jnp.abs(w), floor * jnp.max(jnp.abs(w)))
    return s[:, None] * (u / jnp.sqrt(w)[None, :]), ok


def _find_mode(theta0, data, bounds, n_orb, n_iter=N_NEWTON, free=None):
    """Damped Newton (Levenberg) on ln p(θ) from ``theta0``: (θ̂, ln p(θ̂), −∇²ln p(θ̂)).

    ``n_iter`` steps and one more pass that only evaluates the Hessian at the final point (one
    traced Hessian, which is what the compile time goes into). ``free`` (dim,) of 1/0: the
    coordinates at 0 stay at their start (a conditional mode); the returned Hessian is then
    the free block, with unit rows and columns for the fixed coordinates."""
    fn = partial(log_posterior, data=data, bounds=bounds, n_orb=n_orb)
    grad, hess = jax.grad(fn), jax.hessian(fn)
    free = jnp.ones_like(theta0) if free is None else free

    def step(i, carry):
        theta, lp, lam, _ = carry
        h = -hess(theta) * free[:, None] * free[None, :] + jnp.diag(1.0 - free)
        s, w, u = _equilibrated_eigh(h)
        w = jnp.maximum(w, 1e-10) + lam
        cand = theta + s * (u @ ((u.T @ (s * grad(theta) * free)) / w))
        lp_new = fn(cand)
        ok = jnp.isfinite(lp_new) & (lp_new > lp) & (i < n_iter)
        return (jnp.where(ok, cand, theta), jnp.where(ok, lp_new, lp),
                jnp.where(ok, lam * 0.1, lam * 10.0), h)

    dim = theta0.shape[0]
    init = (theta0, fn(theta0), jnp.asarray(1e-3), jnp.zeros((dim, dim)))
    theta, lp, _, h = jax.lax.fori_loop(0, n_iter + 1, step, init)
    return theta, lp, h


def _derive(theta, n_orb: int, m_bin):
    """Physical elements of one draw θ in the 2-orbit layout (:class:`PosteriorSamples`)."""
    logp, h, k, x_rot = _split(theta, n_orb)
    period = jnp.exp(logp)
    ecc = h * h + k * k
    phi0, c, s = jax.vmap(_safe_angle)(h, k)
    t_peri = -phi0 * period / _TWO_PI
    parts = [x_rot[:5]]
    for j in range(n_orb):
        parts.append(_rotate_pairs(x_rot[5 + 4 * j: 9 + 4 * j], c[j], s[j], -1.0))
    ti = jnp.stack(parts[1:])
    camp = campbell_from_thiele_innes(ti[:, 0], ti[:, 1], ti[:, 2], ti[:, 3])
    mass_fn = partial(planet_mass_from_reflex, parallax_mas=x_rot[2], period_day=period[-1],
                      m_bin=m_bin)
    a_p, i_p = camp.a_mas[-1], camp.inc[-1]
    # interim-prior weight (module docstring): uniform in M_p and P, isotropic planet normal
    log_w = (jnp.log(jax.grad(mass_fn)(a_p)) - 3.0 * jnp.log(a_p)
             - 2.0 * jnp.log(jnp.sin(i_p)) + logp[-1])

    def pad(x):  # a single star: NaN binary orbit in front
        return x if n_orb == 2 else jnp.concatenate([jnp.full((1, *x.shape[1:]), jnp.nan), x])

    linear = jnp.concatenate(parts)
    if n_orb == 1:
        linear = jnp.concatenate([linear[:5], jnp.full((4,), jnp.nan), linear[5:]])
    return {"period_day": pad(period), "ecc": pad(ecc), "t_peri_day": pad(t_peri),
            "linear": linear, "a_mas": pad(camp.a_mas), "omega": pad(camp.omega),
            "node": pad(camp.node), "inc": pad(camp.inc), "mass_mj": mass_fn(a_p),
            "log_weight": log_w}


def _ess_fraction(log_w):
    """Kish effective sample fraction of log weights (last axis)."""
    w = jnp.exp(log_w - jnp.max(log_w, axis=-1, keepdims=True))
    return jnp.sum(w, -1) ** 2 / jnp.sum(w * w, -1) / log_w.shape[-1]


def _m_bin_draws(key, m_bin, m_bin_err, n):
    """Host-mass draws [M☉]: N(m_bin, m_bin_err), floored at 1% of m_bin."""
    return jnp.maximum(m_bin + m_bin_err * jax.random.normal(key, (n,)), 0.01 * m_bin)


def _one_laplace(key, data, theta0, bounds, m_bin, m_bin_err, free, n_orb, n_samples,
                 importance, n_iter):
    fn = partial(log_posterior, data=data, bounds=bounds, n_orb=n_orb)
    key, k_m = jax.random.split(key)
    theta, lp, h = _find_mode(theta0, data, bounds, n_orb, n_iter=n_iter, free=free)
    chol, ok = _inverse_sqrt(h)
    z = jax.random.normal(key, (n_samples, theta.shape[0])) * free
    thetas = theta + (z @ chol.T) * free
    lps = jax.vmap(fn)(thetas)
    inside = jnp.isfinite(lps)
    # exact over Laplace, ln p(θ) − ln N(θ | θ̂, H⁻¹) up to a constant; draws outside the
    # prior's support (e ≥ e_max, P out of range) are dropped: a truncated Gaussian
    log_ratio = jnp.where(inside, lps - lp + 0.5 * jnp.sum(z * z, -1), -jnp.inf)
    m_draws = _m_bin_draws(k_m, m_bin, m_bin_err, n_samples)
    der = jax.vmap(partial(_derive, n_orb=n_orb))(thetas, m_bin=m_draws)
    extra = log_ratio if importance else jnp.where(inside, 0.0, -jnp.inf)
    der["log_weight"] = der["log_weight"] + extra
    der["log_laplace_ratio"] = log_ratio
    # −2 Δln p of the draws is χ²_d-distributed for a Gaussian posterior: their median over
    # the χ²_d median (Wilson–Hilferty) is ≈ 1 when the Laplace approximation holds
    dim = jnp.sum(free)
    chi2_med = dim * (1.0 - 2.0 / (9.0 * dim)) ** 3
    chi2_ratio = jnp.nanmedian(jnp.where(inside, 2.0 * (lp - lps), jnp.inf)) / chi2_med
    return der, _ess_fraction(log_ratio), ok, chi2_ratio


@partial(jax.jit, static_argnames=("n_orb", "n_samples", "importance", "n_iter"))
def _laplace_batch(key, data, theta0, bounds, m_bin, m_bin_err, free, *, n_orb, n_samples,
                   importance, n_iter=N_NEWTON):
    keys = jax.random.split(key, theta0.shape[0])
    fn = partial(_one_laplace, n_orb=n_orb, n_samples=n_samples, importance=importance,
                 n_iter=n_iter)
    return jax.vmap(fn)(keys, data, theta0, bounds, m_bin, m_bin_err, free)


# ----------------------------------------------------------------------------- public: set-up


def _as_batch(data: EpochData) -> EpochData:
    arrs = [np.asarray(a, float) for a in data[:5]]
    single = arrs[0].ndim == 1
    arrs = [np.atleast_2d(a) for a in arrs]
    mask = np.broadcast_to(np.atleast_2d(np.asarray(data.mask, bool)), arrs[0].shape)
    sig = np.broadcast_to(arrs[4], arrs[0].shape)
    return EpochData(arrs[0], arrs[1], arrs[2], arrs[3], sig, mask), single


def _spans(data: EpochData) -> np.ndarray:
    tt = np.where(data.mask, data.t, np.nan)
    return np.nanmax(tt, 1) - np.nanmin(tt, 1)


def _orbit_index(n_orb: int):
    """Columns of the 2-orbit layout a model with ``n_orb`` orbits uses."""
    orbits = [0, 1] if n_orb == 2 else [1]
    lin = list(range(5)) + [c for j in orbits for c in range(5 + 4 * j, 9 + 4 * j)]
    return orbits, lin


def _setup(data: EpochData, result: CascadeResult, is_binary, m_bin, m_bin_err, config,
           span_day):
    """Batched inputs: the data, the starts and bounds in the 2-orbit layout."""
    data, single = _as_batch(data)
    n = data.t.shape[0]
    isb = np.broadcast_to(np.asarray(is_binary, bool), (n,))
    mb = np.stack([np.broadcast_to(np.asarray(m_bin, float), (n,)),
                   np.broadcast_to(np.asarray(m_bin_err, float), (n,))], -1)
    period, ecc, t_peri, linear = cascade_start(result, isb)
    # the cascade's default: the longest span among the systems fitted together
    span = np.broadcast_to(np.max(_spans(data)) if span_day is None
                           else np.asarray(span_day, float), (n,))
    bounds = search_bounds(period, isb, span, config)
    return data, single, isb, mb, (period, ecc, t_peri, linear), bounds


def _group(data, starts, bounds, rows, n_orb):
    """Inputs of the systems ``rows`` for a model of ``n_orb`` orbits (jnp arrays)."""
    orbits, lin = _orbit_index(n_orb)
    d = _data_dict(*(np.asarray(a)[rows] for a in data))
    period, ecc, t_peri, linear = (np.asarray(x)[rows] for x in starts)
    b = Bounds(jnp.asarray(np.asarray(bounds.log_p_lo)[rows][:, orbits]),
               jnp.asarray(np.asarray(bounds.log_p_hi)[rows][:, orbits]),
               jnp.full(len(rows), float(bounds.e_max)))
    theta0 = _start_batch(jnp.asarray(period[:, orbits]), jnp.asarray(ecc[:, orbits]),
                          jnp.asarray(t_peri[:, orbits]), jnp.asarray(linear[:, lin]), b)
    return d, theta0, b


@jax.jit
@jax.vmap
def _start_batch(period, ecc, t_peri, linear, bounds):
    """θ of the cascade's fits, pulled just inside the prior's support."""
    theta = _start_theta(period, ecc, t_peri, linear)
    n_orb = period.shape[0]
    return _theta_from_eta(_eta_from_theta(theta, bounds, n_orb), bounds, n_orb)[0]


def _empty(n: int, s: int) -> dict:
    nan = np.nan
    return {"period_day": np.full((n, s, 2), nan), "ecc": np.full((n, s, 2), nan),
            "t_peri_day": np.full((n, s, 2), nan), "linear": np.full((n, s, 13), nan),
            "a_mas": np.full((n, s, 2), nan), "omega": np.full((n, s, 2), nan),
            "node": np.full((n, s, 2), nan), "inc": np.full((n, s, 2), nan),
            "mass_mj": np.full((n, s), nan), "log_weight": np.full((n, s), nan),
            "log_laplace_ratio": np.full((n, s), nan)}


def _finish(out, single, isb, mb, method, diag) -> PosteriorSamples:
    post = PosteriorSamples(**out, is_binary=isb.copy(), m_bin=mb[:, 0].copy(), method=method,
                            **diag)
    if single:
        post = post._replace(**{k: v[0] for k, v in post._asdict().items()
                                if isinstance(v, np.ndarray)})
    return post


# ----------------------------------------------------------------------------- public: Laplace


def laplace_posterior(data: EpochData, result: CascadeResult, *, is_binary, m_bin, key,
                      m_bin_err=0.0, n_samples: int = 4000, importance: bool = False,
                      config: FitConfig | None = None, span_day=None,
                      planet_period_day=None, chunk_size: int | None = 32) -> PosteriorSamples:
    """Laplace-approximation draws for every system (vmapped, ``chunk_size`` at a time, at most
    :data:`LAPLACE_DRAW_BUDGET` // ``n_samples``; ``None``: that bound alone).

    ``data`` (:class:`EpochData`, one system or a padded batch), ``result`` the cascade's fit of
    the same systems, ``is_binary`` (bool or (n,)), ``m_bin`` [M☉] the host's mass (the binary's
    total mass; the star's for a single star) and ``m_bin_err`` its Gaussian uncertainty [M☉]
    (each draw gets its own host mass; the interim weight holds at every host mass, so the
    mass samples stay under the interim prior), ``key`` a PRNG key. ``importance``: add the
    exact-over-Laplace log ratio to ``log_weight`` (a corrected, importance-sampled Laplace).
    ``span_day``: the span that set the cascade's longest trial period (default, as the
    cascade's: the longest span among the systems). ``planet_period_day`` (scalar or (n,)):
    the posterior *conditional* on the planet's period at this value (the mode and the
    Gaussian over the other coordinates, the period held there and clipped into the fitting
    prior's range) — what a population model that fixes the period, e.g. P_p = k P_bin, needs
    of a detection (:mod:`gaiacbp.inference.epoch_mock`); the period samples are then that
    value. Returns :class:`PosteriorSamples` (no leading axis for one system).
    """
    data, single, isb, mb, starts, bounds = _setup(data, result, is_binary, m_bin, m_bin_err,
                                                   config, span_day)
    n = data.t.shape[0]
    chunk_size = max(1, min(chunk_size or LAPLACE_DRAW_BUDGET, LAPLACE_DRAW_BUDGET // n_samples))
    p_fix = (None if planet_period_day is None
             else np.broadcast_to(np.asarray(planet_period_day, float), (n,)))
    out = _empty(n, n_samples)
    diag = {"laplace_ess": np.full(n, np.nan), "laplace_chi2_ratio": np.full(n, np.nan),
            "hessian_ok": np.zeros(n, bool),
            "r_hat": np.full(n, np.nan), "ess": np.full(n, np.nan),
            "n_divergent": np.zeros(n, int)}
    keys = jax.random.split(key, n)
    for n_orb, sel in ((2, isb), (1, ~isb)):
        idx = np.flatnonzero(sel)
        for c0 in range(0, len(idx), chunk_size):
            rows = idx[c0:c0 + chunk_size]
            pad = np.concatenate([rows, np.full(chunk_size - len(rows), rows[-1])]) \
                if len(idx) > chunk_size else rows  # one compile per chunk size
            d, theta0, b = _group(data, starts, bounds, pad, n_orb)
            free = jnp.ones_like(theta0)
            if p_fix is not None:
                i_p = _planet_log_period_index(n_orb)
                eps = 1e-9 * (b.log_p_hi[:, -1] - b.log_p_lo[:, -1])
                log_p = jnp.clip(jnp.log(p_fix[pad]), b.log_p_lo[:, -1] + eps,
                                 b.log_p_hi[:, -1] - eps)
                theta0 = _conditional_start(theta0, d, log_p, n_orb=n_orb)
                free = free.at[:, i_p].set(0.0)
            der, l_ess, ok, chi2_ratio = _laplace_batch(keys[pad[0]], d, theta0, b,
                                            jnp.asarray(mb[pad, 0]), jnp.asarray(mb[pad, 1]),
                                            free, n_orb=n_orb, n_samples=n_samples,
                                            importance=importance,
                                            n_iter=N_NEWTON if p_fix is None
                                            else N_NEWTON_CONDITIONAL)
            m = len(rows)
            for k, v in der.items():
                out[k][rows] = np.asarray(v)[:m]
            diag["laplace_ess"][rows] = np.asarray(l_ess)[:m]
            diag["laplace_chi2_ratio"][rows] = np.asarray(chi2_ratio)[:m]
            diag["hessian_ok"][rows] = np.asarray(ok)[:m]
    return _finish(out, single, isb, mb, "laplace", diag)


# ----------------------------------------------------------------------------- public: NUTS


def epoch_model(data: dict, bounds: Bounds, loc, scale_tril, *, n_orb: int):
    """NumPyro model of one system's epoch data (module docstring).

    ``data`` as :func:`epoch_data_dict`; the latent site ``z`` (flat) maps to the sampling
    coordinates η = ``loc`` + ``scale_tril`` z (identity and zero give η itself); the fitting
    priors enter as a ``factor`` (ln prior + ln Jacobian of η), the abscissae as a masked
    Normal observation site ``w``.
    """
    import numpyro
    import numpyro.distributions as dist
    from numpyro.distributions import constraints

    dim = loc.shape[-1]
    z = numpyro.sample("z", dist.ImproperUniform(constraints.real_vector, (), (dim,)))
    eta = loc + scale_tril @ z
    theta, log_jac = _theta_from_eta(eta, bounds, n_orb)
    lp, inside = _log_prior(theta, bounds, n_orb)
    numpyro.factor("prior", jnp.where(inside, log_jac + lp, -jnp.inf))
    logp, h, k, x_rot = _split(theta, n_orb)
    mu = _predict(data, logp, h, k, x_rot)
    mask = data["sw"] > 0
    sigma = 1.0 / jnp.where(mask, data["sw"], 1.0)
    with numpyro.handlers.mask(mask=mask):
        numpyro.sample("w", dist.Normal(mu, sigma), obs=data["w"])


def epoch_data_dict(t, psi, parallax_factor, w, sigma, mask) -> dict:
    """One system's arrays as the model functions take them (masked transits weigh 0)."""
    return _data_dict(t, psi, parallax_factor, w, sigma, mask)


_POTENTIAL_GEN: dict = {}


def _potential_gen(n_orb: int, dim: int):
    """The NumPyro model's potential-energy generator (dynamic model arguments) and its
    initial value, by ``init_to_value`` at z = 0 (the mode), once per model shape."""
    from numpyro.infer import init_to_value
    from numpyro.infer.util import initialize_model

    key = (n_orb, dim)
    if key not in _POTENTIAL_GEN:
        rng = np.random.default_rng(0)
        t, psi, f = (rng.uniform(-1.0, 1.0, 20) for _ in range(3))
        dummy = epoch_data_dict(t * 1000.0, psi, f, t, np.ones(20), np.ones(20, bool))
        bounds = Bounds(jnp.zeros(n_orb), jnp.ones(n_orb), 0.9)
        info = initialize_model(jax.random.key(0), partial(epoch_model, n_orb=n_orb),
                                init_strategy=init_to_value(values={"z": jnp.zeros(dim)}),
                                model_args=(dummy, bounds, jnp.zeros(dim), jnp.eye(dim)),
                                dynamic_args=True)
        _POTENTIAL_GEN[key] = (info.potential_fn, info.param_info.z)
    return _POTENTIAL_GEN[key]


def _nuts_chains(keys, data, bounds, loc, chol, *, n_orb, num_warmup, num_samples,
                 max_tree_depth=10):
    """Chains (one per key) of NUTS on :func:`epoch_model` for one system, as one traced
    function (NumPyro's ``hmc`` kernel; warm-up adapts the step size and a dense mass matrix).
    Returns z draws (chains, num_samples, dim), divergences and tree sizes."""
    from numpyro.infer.hmc import hmc

    pot_gen, z0 = _potential_gen(n_orb, loc.shape[0])
    init_kernel, sample_kernel = hmc(potential_fn_gen=pot_gen, algo="NUTS")
    args = (data, bounds, loc, chol)

    def chain(key):
        state = init_kernel(z0, num_warmup, dense_mass=True, max_tree_depth=max_tree_depth,
                            model_args=args, rng_key=key)

        def step(state, _):
            state = sample_kernel(state, model_args=args)
            return state, (state.z["z"], state.diverging, state.num_steps)

        _, (zs, div, steps) = jax.lax.scan(step, state, None, length=num_warmup + num_samples)
        return zs[num_warmup:], div[num_warmup:], steps[num_warmup:]

    return jax.vmap(chain)(keys)


def _nuts_setup(theta0, data, bounds, n_orb):
    """The mode θ̂, its sampling coordinates η̂ and L with L Lᵀ = (−∇²_η ln p)⁻¹ there."""
    theta, _, _ = _find_mode(theta0, data, bounds, n_orb)
    loc = _eta_from_theta(theta, bounds, n_orb)
    fn = partial(log_posterior_eta, data=data, bounds=bounds, n_orb=n_orb)
    chol, ok = _inverse_sqrt(-jax.hessian(fn)(loc))
    return loc, chol, ok


def _derive_eta(etas, bounds, m_draws, n_orb):
    def one(eta, m_bin):
        return _derive(_theta_from_eta(eta, bounds, n_orb)[0], n_orb, m_bin)

    return jax.vmap(one)(etas, m_draws)


@partial(jax.jit, static_argnames=("n_orb", "num_warmup", "num_samples", "num_chains",
                                   "max_tree_depth"))
def _nuts_batch(key, data, theta0, bounds, m_bin, m_bin_err, *, n_orb, num_warmup,
                num_samples, num_chains, max_tree_depth):
    def one(key, data, theta0, bounds, m_bin, m_bin_err):
        key, k_m = jax.random.split(key)
        loc, chol, ok = _nuts_setup(theta0, data, bounds, n_orb=n_orb)
        zs, div, steps = _nuts_chains(jax.random.split(key, num_chains), data, bounds, loc,
                                      chol, n_orb=n_orb, num_warmup=num_warmup,
                                      num_samples=num_samples, max_tree_depth=max_tree_depth)
        etas = loc + zs.reshape(-1, loc.shape[0]) @ chol.T
        m_draws = _m_bin_draws(k_m, m_bin, m_bin_err, etas.shape[0])
        der = _derive_eta(etas, bounds, m_draws, n_orb=n_orb)
        return der, zs, jnp.sum(div), ok

    keys = jax.random.split(key, theta0.shape[0])
    return jax.vmap(one)(keys, data, theta0, bounds, m_bin, m_bin_err)


def nuts_posterior(data: EpochData, result: CascadeResult, *, is_binary, m_bin, key,
                   m_bin_err=0.0, num_warmup: int = 500, num_samples: int = 1000,
                   num_chains: int = 2, config: FitConfig | None = None, span_day=None,
                   max_tree_depth: int = 10, chunk_size: int = 1,
                   progress: bool = False) -> PosteriorSamples:
    """NUTS draws per system, arguments as :func:`laplace_posterior`. Each system: the mode
    and the Hessian at the cascade's fit, then ``num_chains`` chains of ``num_warmup`` +
    ``num_samples`` steps of :func:`epoch_model` started at the mode (``init_to_value``);
    S = ``num_chains`` × ``num_samples`` draws, with split-R̂, bulk ESS (both the worst over
    the sampled coordinates) and the number of divergences in the diagnostics. Chains (and
    ``chunk_size`` systems) are vmapped in one function compiled once per shape; vmapped
    systems all pay for the deepest tree among them, so the default loops over systems."""
    from numpyro.diagnostics import effective_sample_size, split_gelman_rubin

    data, single, isb, mb, starts, bounds = _setup(data, result, is_binary, m_bin, m_bin_err,
                                                   config, span_day)
    n = data.t.shape[0]
    out = _empty(n, num_chains * num_samples)
    diag = {"laplace_ess": np.full(n, np.nan), "laplace_chi2_ratio": np.full(n, np.nan),
            "hessian_ok": np.zeros(n, bool),
            "r_hat": np.full(n, np.nan), "ess": np.full(n, np.nan),
            "n_divergent": np.zeros(n, int)}
    keys = jax.random.split(key, n)
    jobs = []
    for n_orb, sel in ((2, isb), (1, ~isb)):
        idx = np.flatnonzero(sel)
        jobs += [(n_orb, idx, idx[c0:c0 + chunk_size]) for c0 in range(0, len(idx), chunk_size)]
    if progress:
        from tqdm.auto import tqdm

        jobs = tqdm(jobs, desc="NUTS", unit="chunk")
    for n_orb, idx, rows in jobs:
        pad = np.concatenate([rows, np.full(chunk_size - len(rows), rows[-1])]) \
            if len(idx) > chunk_size else rows
        d, theta0, b = _group(data, starts, bounds, pad, n_orb)
        der, zs, n_div, ok = _nuts_batch(keys[pad[0]], d, theta0, b,
                                         jnp.asarray(mb[pad, 0]), jnp.asarray(mb[pad, 1]),
                                         n_orb=n_orb, num_warmup=num_warmup,
                                         num_samples=num_samples, num_chains=num_chains,
                                         max_tree_depth=max_tree_depth)
        m = len(rows)
        for k, v in der.items():
            out[k][rows] = np.asarray(v)[:m]
        diag["hessian_ok"][rows] = np.asarray(ok)[:m]
        diag["n_divergent"][rows] = np.asarray(n_div)[:m]
        zs = np.asarray(zs)[:m]
        for j, r in enumerate(rows):
            if num_chains > 1:
                diag["r_hat"][r] = float(np.max(split_gelman_rubin(zs[j])))
            diag["ess"][r] = float(np.min(effective_sample_size(zs[j])))
    return _finish(out, single, isb, mb, "nuts", diag)


# ----------------------------------------------------------------------------- derived


def _circ_mean_mod_pi(x, axis=-1, weights=None):
    """Circular mean of angles known modulo π [rad], in [0, π)."""
    w = np.ones_like(x) if weights is None else weights
    c = np.sum(w * np.cos(2.0 * x), axis) / np.sum(w, axis)
    s = np.sum(w * np.sin(2.0 * x), axis) / np.sum(w, axis)
    return np.mod(0.5 * np.arctan2(s, c), np.pi), np.hypot(c, s)


def unwrap_nodes(node):
    """Nodes (…, S) [rad] known modulo π, unwrapped about their circular mean over the draws
    (so that a posterior straddling 0/180° stays in one piece)."""
    ref, _ = _circ_mean_mod_pi(node)
    return ref[..., None] + np.mod(node - ref[..., None] + 0.5 * np.pi, np.pi) - 0.5 * np.pi


def mutual_inclinations(post: PosteriorSamples):
    """The two candidate mutual inclinations (Φ₁, Φ₂) [rad] per draw (…, S): Φ₁ with the
    nodes as unwrapped by :func:`unwrap_nodes`, Φ₂ with one of them flipped by 180°. NaN for
    single stars."""
    nb, npl = unwrap_nodes(post.node[..., 0]), unwrap_nodes(post.node[..., 1])
    phi1, phi2 = mutual_inclination_candidates(post.inc[..., 0], nb, post.inc[..., 1], npl)
    return np.asarray(phi1), np.asarray(phi2)


def resample_indices(key, log_weight, n_out: int) -> np.ndarray:
    """Systematic resampling: ``n_out`` indices per row of ``log_weight`` (…, S)."""
    lw = np.asarray(log_weight, float)
    lw = np.where(np.isfinite(lw), lw, -np.inf)
    w = np.exp(lw - np.max(lw, axis=-1, keepdims=True))
    cdf = np.cumsum(w, axis=-1)
    cdf = cdf / cdf[..., -1:]
    u0 = np.asarray(jax.random.uniform(key, lw.shape[:-1] + (1,)))
    u = (u0 + np.arange(n_out)) / n_out
    idx = np.stack([np.searchsorted(c, uu) for c, uu in
                    zip(cdf.reshape(-1, cdf.shape[-1]), u.reshape(-1, n_out), strict=True)])
    return np.minimum(idx, lw.shape[-1] - 1).reshape(lw.shape[:-1] + (n_out,))


def _normal_sigma_deg(inc, node):
    """Fisher σ [deg] of orbit normals (…, S) about their mean: √(⟨θ²⟩/2), θ the offsets."""
    n = np.asarray(orbit_normal(inc, node))
    m = n.mean(axis=-2)
    m = m / np.linalg.norm(m, axis=-1, keepdims=True)
    theta = np.arccos(np.clip(np.sum(n * m[..., None, :], -1), -1.0, 1.0))
    return np.rad2deg(np.sqrt(0.5 * np.mean(theta**2, axis=-1)))


def detection_table(post: PosteriorSamples, host_id, *, key, n_samples: int = 1000):
    """Detections in the format of :func:`gaiacbp.inference.catalogue.read_detections`.

    One row per system of ``post`` (binaries only: a single star has no mutual inclination);
    ``host_id`` names the survey row of each. The draws are resampled with their
    ``log_weight`` to ``n_samples`` equal-weight joint draws under the interim prior (module
    docstring). Columns: ``host_id``; 2-d ``mass_samples`` [M_J], ``phi_samples`` [deg] (either
    candidate with probability ½), ``period_samples`` [d]; summaries ``mass``, ``mass_err``,
    ``period``, ``period_err``, ``ecc``, ``ecc_err`` (the planet's; medians and standard
    deviations), ``inc_bin``, ``inc_planet`` (median) with ``inc_bin_err``, ``inc_planet_err``
    (the Fisher σ of the orbit normal, as the catalogue's summary form reads them), ``inc_*_sd``
    (the inclination's own standard deviation), ``node_bin``, ``node_planet`` in [0, 180) with
    ``node_*_err`` (circular standard deviation), ``nodes_resolved`` (False), ``phi`` (median
    of ``phi_samples``), ``phi_1``, ``phi_2`` and their standard deviations ``phi_1_err``,
    ``phi_2_err``, ``weight_ess`` (effective fraction of the interim weights) and ``method``.
    Returns an astropy ``QTable``.
    """
    import astropy.units as u
    from astropy.table import QTable

    isb = np.atleast_1d(post.is_binary)
    if not np.all(isb):
        raise ValueError(f"detection_table: systems {np.flatnonzero(~isb).tolist()} are single "
                         f"stars; the detection format needs a binary (a mutual inclination)")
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
    phi = np.rad2deg(np.where(flip, phi2, phi1))
    mass = take(b(post.mass_mj))
    period = take(b(post.period_day)[..., 1])
    ecc = take(b(post.ecc)[..., 1])
    inc = [take(b(post.inc)[..., j]) for j in (0, 1)]
    node = [take(unwrap_nodes(b(post.node)[..., j])) for j in (0, 1)]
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
        mean_node, r = _circ_mean_mod_pi(node[j], axis=1)
        t[f"inc_{name}"] = np.rad2deg(np.median(inc[j], 1)) * u.deg
        t[f"inc_{name}_err"] = _normal_sigma_deg(inc[j], node[j]) * u.deg
        t[f"inc_{name}_sd"] = np.rad2deg(np.std(inc[j], 1)) * u.deg
        t[f"node_{name}"] = np.rad2deg(mean_node) * u.deg
        t[f"node_{name}_err"] = np.rad2deg(0.5 * np.sqrt(-2.0 * np.log(np.clip(r, 1e-300, 1.0))))\
            * u.deg
    t["nodes_resolved"] = np.zeros(n_det, bool)
    t["phi"] = np.median(phi, 1) * u.deg
    for j, p in enumerate((phi1, phi2), start=1):
        t[f"phi_{j}"] = np.rad2deg(np.median(p, 1)) * u.deg
        t[f"phi_{j}_err"] = np.rad2deg(np.std(p, 1)) * u.deg
    t["weight_ess"] = np.asarray(_ess_fraction(jnp.asarray(lw)))
    t["method"] = np.full(n_det, post.method)
    t["mass_samples"] = mass * u.M_jup
    t["phi_samples"] = phi * u.deg
    t["period_samples"] = period * u.day
    return t


__all__ = [
    "Bounds",
    "EpochData",
    "PosteriorSamples",
    "cascade_start",
    "detection_table",
    "epoch_data_dict",
    "epoch_model",
    "laplace_posterior",
    "log_posterior",
    "log_posterior_eta",
    "mutual_inclinations",
    "nuts_posterior",
    "pad_epochs",
    "resample_indices",
    "search_bounds",
    "unwrap_nodes",
]
