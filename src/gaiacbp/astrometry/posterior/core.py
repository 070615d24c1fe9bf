r"""Epoch-level posteriors, the shared core: coordinates, the fitting prior, the log posterior,
the cascade's fit as a start, the mode, the physical elements of a draw and its summaries.

Model
-----
The likelihood is Gaussian in the abscissae, w_n ~ N(D_n(θ) x, σ_n) over the unmasked transits
(:mod:`gaiacbp.astrometry.model`). Per orbit the non-linear elements are u = (ln P, h, k) with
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
priors the cascade's optimum is already the mode; θ = natural parameters; :func:`_find_mode`,
:data:`N_NEWTON` steps). The Laplace approximation
(:mod:`gaiacbp.astrometry.posterior.laplace`) is the Gaussian about that mode; NUTS
(:mod:`gaiacbp.astrometry.posterior.nuts`) samples from it in the unconstrained coordinates η
of :func:`_theta_from_eta`.

Interim prior of the sample format
----------------------------------
The inference reads per-detection samples of (M_p, Φ) drawn under an *interim prior uniform in
M_p and isotropic in the planet's orbit normal* (:mod:`gaiacbp.inference.catalogue`). Flat
Thiele–Innes constants are not that: with r_± = a(1 ± cos i) and θ_± = ω ± Ω
(A ± G = r_± cos θ_±, B − F = r₊ sin θ₊, −(B + F) = r₋ sin θ₋),

.. math:: dA\,dB\,dF\,dG ∝ r_+ r_- dr_+ dr_- dθ_+ dθ_- ∝ a^3 \sin^2 i\; da\; d\cos i\; dω\, dΩ,

and a₀ maps to the mass at fixed (ϖ, P) by M_p³/(M_bin + M_p)² = (a₀/ϖ)³/P²
(:func:`gaiacbp.astrometry.model.planet_mass_from_reflex`). The catalogue's ``period_samples``
are under an interim prior uniform in P, the fitting prior is uniform in ln P. Each draw
therefore gets the weight (:func:`_derive`)

.. math:: w = \frac{∂M_p/∂a_0}{a_0^3 \sin^2 i_p}\, P_p,

which turns the fitting prior of the planet's orbit into one uniform in M_p (given ϖ and P),
uniform in P_p (on the search range) and uniform in (cos i_p, Ω_p) — isotropic — with every
other parameter's prior unchanged. The
planet's normal is then isotropic whatever the binary's prior, so Φ has the interim prior
p(Φ) ∝ sin Φ. :func:`gaiacbp.survey.detections.detection_table` resamples with these weights
(systematic resampling, :func:`resample_indices`) and reports their effective sample fraction
(``weight_ess``: low for nearly face-on planets, where 1/sin² i varies fast).

Nodes are known modulo 180° (:func:`gaiacbp.astrometry.model.campbell_from_thiele_innes`): each
node is unwrapped about its circular mean over the draws (:func:`unwrap_nodes`), the candidates
Φ₁ (nodes as fitted) and Φ₂ (one node flipped) follow from
:func:`gaiacbp.population.inclination.mutual_inclination_candidates`
(:func:`mutual_inclinations`), and the ``phi_samples`` of the table
(:func:`gaiacbp.survey.detections.detection_table`) take either with probability ½ (the data
cannot tell them apart).

Units: mas, mas/yr, days (t from J2017.5), M☉ for the binary, M_J for planets; radians inside,
degrees in the table (astropy units at that boundary only).
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from gaiacbp._jax import as_float
from gaiacbp.population.inclination import mutual_inclination_candidates

from ..fitting import CascadeResult, FitConfig
from ..kepler import orbit_xy
from ..model import astrometric_columns, campbell_from_thiele_innes, planet_mass_from_reflex

_TWO_PI = 2.0 * np.pi
_LOG_2PI = float(np.log(2.0 * np.pi))
N_NEWTON = 12  # damped Newton steps from the cascade's fit to the posterior mode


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
    """ln of the normalised likelihood, times the priors a user asked for (Gaussian on ϖ,
    ``data["plx_prior"]`` = (μ, 1/σ); on each e, ``data["ecc_prior"]``; as in the cascade,
    :mod:`gaiacbp.astrometry.fitting.core`)."""
    logp, h, k, x_rot = _split(theta, n_orb)
    r = (data["w"] - _predict(data, logp, h, k, x_rot)) * data["sw"]
    ll = -0.5 * jnp.sum(r * r) + data["log_norm"]
    if "plx_prior" in data:
        mu, inv = data["plx_prior"]
        ll = ll - 0.5 * ((x_rot[2] - mu) * inv) ** 2
    if "ecc_prior" in data:
        mu, inv = data["ecc_prior"]
        ll = ll - 0.5 * jnp.sum(((h * h + k * k - mu) * inv) ** 2)
    return ll


def log_posterior(theta, data, bounds: Bounds, n_orb: int):
    """ln p(θ | data) in the natural parameters θ = (ln P, h, k per orbit; x'), normalised
    likelihood times the fitting prior (unnormalised posterior); −∞ outside the support.

    Parameters
    ----------
    theta : (8 n_orb + 5,) ln P [ln d], h, k per orbit, then x': Δα*, Δδ, ϖ [mas], μα*, μδ
        [mas/yr] and the rotated Thiele–Innes constants (A', B', F', G') [mas] per orbit.
    data : one system's arrays (:func:`epoch_data_dict`).
    bounds : :class:`Bounds` of its ``n_orb`` orbits (1 or 2; the planet's last).

    Returns
    -------
    ln p, a scalar.
    """
    lp, inside = _log_prior(theta, bounds, n_orb)
    return jnp.where(inside, _log_like(data, theta, n_orb) + lp, -jnp.inf)


def log_posterior_eta(eta, data, bounds: Bounds, n_orb: int):
    """ln p(η | data) in the sampling coordinates (the Jacobian of θ(η) included).

    ``eta`` (8 n_orb + 5,): η of :func:`_theta_from_eta` (x' as in θ); the other arguments and
    the scalar returned as :func:`log_posterior`.
    """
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


def epoch_data_dict(t, psi, parallax_factor, w, sigma, mask) -> dict:
    """One system's arrays as the model functions take them (masked transits weigh 0).

    Parameters
    ----------
    t : (n,) epochs [d from J2017.5].
    psi : (n,) scan angles [rad].
    parallax_factor : (n,) along-scan parallax factors.
    w, sigma : (n,) abscissae and their errors [mas].
    mask : (n,) bool, True for a real transit (the others may hold anything, NaN too).

    Returns
    -------
    dict of jnp arrays: ``t``, ``psi``, ``f``, ``w`` (masked entries zeroed), ``sw`` (1/σ
    [1/mas], 0 where masked) and ``log_norm`` (the likelihood's normalisation).
    """
    return _data_dict(t, psi, parallax_factor, w, sigma, mask)


# ----------------------------------------------------------------------------- starts


def search_bounds(period_day, is_binary, span_day, config: FitConfig | None = None) -> Bounds:
    """The fitting prior's period ranges, those of the cascade (:mod:`gaiacbp.astrometry.fitting`).

    Every orbit: [p_min_day, p_max_span × span]; a binary's planet from ``planet_min_ratio`` ×
    the fitted binary period (the cascade's stability cut, here with the binary's period at its
    best fit).

    Parameters
    ----------
    period_day : (n, 2) the fitted (binary, planet) periods [d] (binary NaN for single stars).
    is_binary : (n,) bool.
    span_day : (n,) the data spans [d].
    config : the cascade's :class:`~gaiacbp.astrometry.fitting.FitConfig` (default: its
        defaults).

    Returns
    -------
    :class:`Bounds`: (n, 2) bounds in ln d, and ``e_max`` (``config.ecc_max``).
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
    two-orbit model for binaries, the one-orbit model for single stars.

    Parameters
    ----------
    result : the cascade's fit (:class:`~gaiacbp.astrometry.fitting.CascadeResult`) of n
        systems.
    is_binary : bool or (n,).

    Returns
    -------
    (period_day [d], ecc, t_peri_day [d from J2017.5]), each (n, 2), and ``linear`` (n, 13):
    Δα*, Δδ, ϖ [mas], μα*, μδ [mas/yr], then (A, B, F, G) [mas] of orbit 0 and 1.
    """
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


# ----------------------------------------------------------------------------- mode, draws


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


def ess_fraction(log_w):
    """Kish effective sample fraction of log weights (last axis).

    Parameters
    ----------
    log_w : (…, S) ln weights (−∞: weight 0).

    Returns
    -------
    (…,) (Σ w)²/(S Σ w²), in (0, 1].
    """
    w = jnp.exp(log_w - jnp.max(log_w, axis=-1, keepdims=True))
    return jnp.sum(w, -1) ** 2 / jnp.sum(w * w, -1) / log_w.shape[-1]


def _m_bin_draws(key, m_bin, m_bin_err, n):
    """Host-mass draws [M☉]: N(m_bin, m_bin_err), floored at 1% of m_bin."""
    return jnp.maximum(m_bin + m_bin_err * jax.random.normal(key, (n,)), 0.01 * m_bin)


# ----------------------------------------------------------------------------- summaries


def circular_mean_mod_pi(x, axis=-1, weights=None):
    """Circular mean of angles known modulo π [rad], in [0, π).

    Parameters
    ----------
    x : angles [rad], known modulo π.
    axis : the axis averaged over.
    weights : optional weights, shaped as ``x`` (default: equal).

    Returns
    -------
    (mean [rad] in [0, π), R): R the mean resultant length of the doubled angles, in [0, 1].
    """
    w = np.ones_like(x) if weights is None else weights
    c = np.sum(w * np.cos(2.0 * x), axis) / np.sum(w, axis)
    s = np.sum(w * np.sin(2.0 * x), axis) / np.sum(w, axis)
    return np.mod(0.5 * np.arctan2(s, c), np.pi), np.hypot(c, s)


def unwrap_nodes(node):
    """Nodes (…, S) [rad] known modulo π, unwrapped about their circular mean over the draws
    (so that a posterior straddling 0/180° stays in one piece).

    Parameters
    ----------
    node : (…, S) nodes [rad], S draws on the last axis.

    Returns
    -------
    (…, S) nodes [rad] within ±π/2 of their circular mean (:func:`circular_mean_mod_pi`).
    """
    ref, _ = circular_mean_mod_pi(node)
    return ref[..., None] + np.mod(node - ref[..., None] + 0.5 * np.pi, np.pi) - 0.5 * np.pi


def mutual_inclinations(post: PosteriorSamples):
    """The two candidate mutual inclinations (Φ₁, Φ₂) [rad] per draw (…, S): Φ₁ with the
    nodes as unwrapped by :func:`unwrap_nodes`, Φ₂ with one of them flipped by 180°. NaN for
    single stars.

    Parameters
    ----------
    post : :class:`PosteriorSamples` (``inc``, ``node`` [rad] of both orbits are read).

    Returns
    -------
    (Φ₁, Φ₂) [rad], NumPy arrays of shape (…, S).
    """
    nb, npl = unwrap_nodes(post.node[..., 0]), unwrap_nodes(post.node[..., 1])
    phi1, phi2 = mutual_inclination_candidates(post.inc[..., 0], nb, post.inc[..., 1], npl)
    return np.asarray(phi1), np.asarray(phi2)


def resample_indices(key, log_weight, n_out: int) -> np.ndarray:
    """Systematic resampling: ``n_out`` indices per row of ``log_weight`` (…, S).

    Parameters
    ----------
    key : JAX PRNG key (one uniform offset per row).
    log_weight : (…, S) ln weights (non-finite: weight 0).
    n_out : indices per row.

    Returns
    -------
    (…, n_out) indices into the last axis, in [0, S).
    """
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


__all__ = [
    "N_NEWTON",
    "Bounds",
    "PosteriorSamples",
    "cascade_start",
    "circular_mean_mod_pi",
    "epoch_data_dict",
    "ess_fraction",
    "log_posterior",
    "log_posterior_eta",
    "mutual_inclinations",
    "resample_indices",
    "search_bounds",
    "unwrap_nodes",
]
