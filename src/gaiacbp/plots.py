"""Figures a person would rather look at than read (matplotlib, Agg backend, PNG files).

* :func:`plot_detection_limits` — M_lim vs planet period at several distances, with the
  stability limits (the paper's Kepler-16 figure).
* :func:`plot_forecast` — masses and periods of the detectable planets within 50/100/150/200 pc
  (plain and cumulative), and the input mass function.
* :func:`plot_photocentre_track` — binary, planet-induced and total photocentre tracks.
* :func:`plot_epoch_orbits` — epoch astrometry with its fitted orbits on the sky and the
  residuals against time (Sahlmann et al. 2015, Fig. A1).
* :func:`plot_corner`, :func:`plot_posterior_predictive`, :func:`plot_count_predictive` — the
  posterior of the hyperparameters and the predictive checks of a fit.

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state, no backend switch),
written to PNG and returned as paths; a notebook shows them with ``IPython.display.Image``.
"""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gaiacbp.population.massfunction import cdf, log_pdf, survival
from gaiacbp.population.periods import min_critical_ratio
from gaiacbp.yields.forecast import CUMULATIVE_RADII_PC, Forecast


def subplots(ncols=1, *, figsize=(6.4, 4.6)):
    """A stand-alone figure and its axes (no pyplot)."""
    fig = Figure(figsize=figsize)
    axes = fig.subplots(1, ncols)
    return fig, axes


def save(fig, path):
    """Write ``fig`` as PNG to ``path`` (folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def plot_detection_limits(lim: dict, path, *, title="", planets=()):
    """Detection-limit curves from :func:`gaiacbp.physics.systems.detection_limits`; ``planets`` is
    a sequence of (label, period [d], mass [M_J]) to mark."""
    fig, ax = subplots(figsize=(6.4, 4.6))
    for d, m in zip(lim["distance_pc"], lim["m_lim_mj"], strict=True):
        ax.loglog(lim["p_planet_day"], m, label=f"{d:g} pc")
    ax.axvspan(lim["p_planet_day"][0], lim["p_crit_paper_day"], color="0.85",
               label="unstable (P < 4.5 P_bin)")
    ax.axvline(lim["p_crit_hw_day"], color="k", ls=":", label="Holman & Wiegert 1999")
    ax.axvline(lim["duration_day"], color="k", ls="--", lw=0.8, label="mission length")
    for label, p, m in planets:
        ax.plot(p, m, "r*", ms=12)
        ax.annotate(label, (p, m), textcoords="offset points", xytext=(6, 4))
    ax.set_xlabel("planet period [d]")
    ax.set_ylabel(f"detection-limit mass [M_J] (S/N thr., N_m = {lim['n_meas']})")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return save(fig, path)


def forecast_histograms(fc: Forecast, sample: dict, mass_edges, period_edges):
    """Expected detections per mass and per period bin within each cumulative radius."""
    if fc.model.planets.has_period_law:
        return _period_law_histograms(fc, sample, mass_edges, period_edges)
    mf = fc.model.planets.mass_function()
    k = fc.model.planets.period_ratio
    w_bin = (fc.n_planet / fc.n_sample)[sample["shell"]]  # planets per sampled binary
    m_lim = sample["m_lim"]
    c_lim = np.asarray(cdf(m_lim, mf))
    c_edges = np.asarray(cdf(np.asarray(mass_edges), mf))
    # mass bin i gets ∫ over [max(e_i, M_lim), e_{i+1}] of f_p
    per_mass = np.clip(c_edges[None, 1:] - np.maximum(c_edges[None, :-1], c_lim[:, None]), 0, None)
    r_out = fc.shell_out_pc[sample["shell"]]
    surv = 1.0 - c_lim
    out = {}
    for r in CUMULATIVE_RADII_PC:
        sel = r_out <= r + 1e-9
        out[r] = {
            "mass": (w_bin[sel, None] * per_mass[sel]).sum(0),
            "period": np.histogram(k * sample["p_bin"][sel], bins=period_edges,
                                   weights=(w_bin * surv)[sel])[0],
        }
    return out


def _period_law_histograms(fc: Forecast, sample: dict, mass_edges, period_edges):
    """:func:`forecast_histograms` for a period-ratio population, exactly: per binary, the
    detected fraction with k ≤ k_crit e^t is C(w, t) (:func:`gaiacbp.yields.periods.
    cumulative_fraction`), and the detected fraction with M ≥ m0 is
    D(m0) = C(w, min(t0, τ)) + S(m0) [F(τ) − F(t0)]₊, t0 = 3(w − ln m0)/2 (where the limit
    falls below m0), F the cdf of t."""
    import jax.numpy as jnp

    from gaiacbp.population.periods import PeriodRatioLaw, cdf_t
    from gaiacbp.yields.forecast import forecast_edges
    from gaiacbp.yields.periods import cumulative_fraction, qhat_coefficients

    p = fc.model.planets
    mf = p.mass_function()
    gamma, log_span = p.period_ratio_slope, float(np.log(p.period_ratio_span))
    law = PeriodRatioLaw(gamma, p.period_ratio_span)
    q = qhat_coefficients(forecast_edges(fc.model), mf, gamma)
    w = jnp.asarray(np.log(sample["m_lim"]))
    tau = jnp.clip(jnp.asarray(sample["tau"]), 0.0, log_span)
    acc = np.asarray(sample["tau"]) > 0
    w_bin = (fc.n_planet / fc.n_sample)[sample["shell"]]

    def frac_below(t):  # detected with k ≤ k_crit e^t
        return np.where(acc, np.asarray(cumulative_fraction(w, jnp.clip(t, 0.0, tau), q, gamma,
                                                            log_span)), 0.0)

    def frac_above_mass(m0):  # detected with M ≥ m0
        t0 = jnp.clip(1.5 * (w - np.log(m0)), 0.0, tau)
        s0 = float(survival(m0, mf))
        rest = np.maximum(np.asarray(cdf_t(tau, law) - cdf_t(t0, law)), 0.0)
        return np.where(acc, np.asarray(cumulative_fraction(w, t0, q, gamma, log_span))
                        + s0 * rest, 0.0)

    p_crit = sample["k_crit"] * sample["p_bin"]
    c_period = np.stack([frac_below(jnp.log(e / p_crit)) for e in period_edges], axis=-1)
    c_mass = np.stack([frac_above_mass(e) for e in mass_edges], axis=-1)
    per_period = np.diff(c_period, axis=-1)
    per_mass = -np.diff(c_mass, axis=-1)
    r_out = fc.shell_out_pc[sample["shell"]]
    out = {}
    for r in CUMULATIVE_RADII_PC:
        sel = r_out <= r + 1e-9
        out[r] = {"mass": (w_bin[sel, None] * per_mass[sel]).sum(0),
                  "period": (w_bin[sel, None] * per_period[sel]).sum(0)}
    return out


def plot_forecast(fc: Forecast, sample: dict, out_dir) -> list[Path]:
    """Write the forecast's figures into ``out_dir``; returns the paths."""
    p = fc.model.planets
    mass_edges = np.geomspace(p.mass_min_mj, p.mass_cap_mj, 31)
    k_lo = min_critical_ratio(p.stability) if p.has_period_law else p.period_ratio
    period_edges = np.geomspace(k_lo * fc.model.binaries.p_min_day,
                                fc.model.gaia.duration_day, 31)
    h = forecast_histograms(fc, sample, mass_edges, period_edges)
    paths = []
    for what, edges, xlabel in (("mass", mass_edges, "planet mass [M_J]"),
                                ("period", period_edges, "planet period [d]")):
        fig, axes = subplots(2, figsize=(11, 4.2))
        for r in CUMULATIVE_RADII_PC:
            counts = h[r][what]
            axes[0].stairs(counts, edges, label=f"< {r:g} pc ({counts.sum():.0f})")
            axes[1].stairs(np.cumsum(counts), edges, label=f"< {r:g} pc")
        for ax, ylab in zip(axes, ("detections per bin", "cumulative detections"), strict=True):
            ax.set_xscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylab)
            ax.legend(fontsize=8)
        fig.suptitle(f"Detectable planets: {what} ({fc.model.title or fc.model.source})")
        paths.append(save(fig, Path(out_dir) / f"forecast_{what}.png"))
    m = np.geomspace(p.mass_min_mj, p.mass_cap_mj, 400)
    fig, ax = subplots(figsize=(6, 4))
    ax.loglog(m, np.exp(np.asarray(log_pdf(m, p.mass_function()))) * m)
    ax.set_xlabel("planet mass M [M_J]")
    ax.set_ylabel("dN/dlnM (normalised)")
    ax.set_title("Input planet mass function")
    paths.append(save(fig, Path(out_dir) / "mass_function.png"))
    return paths


def plot_pdet(det, path, *, step_snr: float = 20.0, title: str = ""):
    """P_det against the analytic S/N at each P_p/T node of a detection model (the table's
    steps), beside the paper's step (S/N ≥ ``step_snr`` and P_p ≤ T); and against P_p/T at a
    few S/N."""
    fig, (ax1, ax2) = subplots(2, figsize=(11.0, 4.2))
    import matplotlib

    snr, x = np.asarray(det.snr), np.exp(np.asarray(det.log_x))
    cmap = matplotlib.colormaps["viridis"]
    for c, xc in enumerate(x):
        ax1.step(snr, det.prob[c], where="post", color=cmap(c / max(len(x) - 1, 1)),
                 label=f"P_p/T = {xc:.2g}")
    ax1.step([snr[0], step_snr, snr[-1]], [0, 1, 1], where="post", color="k", ls="--",
             label=f"step: S/N ≥ {step_snr:g}, P_p ≤ T")
    ax1.set(xscale="log", xlabel="analytic S/N", ylabel="P_det", ylim=(-0.02, 1.05))
    ax1.legend(fontsize=7, loc="lower right")
    for s_val in (10.0, 20.0, 40.0, 80.0):
        b = int(np.clip(np.searchsorted(snr, s_val, side="right") - 1, 0, len(snr) - 1))
        ax2.plot(x, det.prob[:, b], "o-", label=f"S/N = {s_val:g}")
    ax2.plot([x[0], 1.0, 1.0, x[-1]], [1, 1, 0, 0], "k--", label="step")
    ax2.axvline(float(det.x_max), color="0.6", lw=0.8)
    ax2.set(xscale="log", xlabel="P_p / T", ylabel="P_det", ylim=(-0.02, 1.05))
    ax2.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    return save(fig, path)


def plot_photocentre_track(track: dict, path, *, sigma_m_uas=None, title=""):
    """Tracks from :func:`gaiacbp.physics.orbits.photocentre_track`, with σ_m as an error bar."""
    fig, ax = subplots(figsize=(5.5, 5.5))
    for name, style in (("binary", "-"), ("planet", "--"), ("total", "-")):
        x, y = (np.asarray(v) for v in track[name])
        ax.plot(x, y, style, lw=1.6 if name == "total" else 1.0, label=name)
    if sigma_m_uas is not None:
        ax.errorbar([0.0], [0.0], xerr=[sigma_m_uas], fmt="k+", capsize=4,
                    label=f"σ_m = {sigma_m_uas:.0f} µas")
    ax.set_aspect("equal")
    ax.set_xlabel("Δα* [µas]")
    ax.set_ylabel("Δδ [µas]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_corner(samples: dict, names: list[str], path, *, truth: dict | None = None):
    """Corner plot: 1-d histograms on the diagonal, 2-d histograms below; ``truth`` (values by
    name, e.g. a mock's true hyperparameters) as red lines, and a red square where two meet."""
    k = len(names)
    fig = Figure(figsize=(2.3 * k, 2.3 * k))
    axes = np.atleast_2d(fig.subplots(k, k, squeeze=False))
    for i, yi in enumerate(names):
        for j, xj in enumerate(names):
            ax = axes[i, j]
            if j > i:
                ax.set_visible(False)
                continue
            x = np.asarray(samples[xj]).reshape(-1)
            if i == j:
                ax.hist(x, bins=40, histtype="step", color="k")
                ax.set_yticks([])
                for q in np.quantile(x, [0.05, 0.5, 0.95]):
                    ax.axvline(q, color="0.5", ls="--", lw=0.8)
            else:
                y = np.asarray(samples[yi]).reshape(-1)
                ax.hist2d(x, y, bins=40, cmap="Greys")
                if truth and yi in truth:
                    ax.axhline(truth[yi], color="tab:red", lw=1)
                    if xj in truth:
                        ax.plot(truth[xj], truth[yi], "s", color="tab:red", ms=4)
            if truth and xj in truth:
                ax.axvline(truth[xj], color="tab:red", lw=1)
            if i == k - 1:
                ax.set_xlabel(xj)
            if j == 0 and i > 0:
                ax.set_ylabel(yi)
    return save(fig, path)


def plot_posterior_predictive(idata, path):
    """Replicated-catalogue histograms (median and 90% band) against the observed ones; with a
    period-ratio population also the measured k/k_crit."""
    pp, obs = idata.posterior_predictive, idata.observed_data
    hists = [("mass", "measured mass [M_J]", True), ("period", "period [d]", True),
             ("phi", "Φ candidates [deg]", False)]
    if "hist_ratio" in pp:
        hists.append(("ratio", "measured k / k_crit", True))
    fig, axes = subplots(len(hists) + 1, figsize=(4.25 * (len(hists) + 1), 3.8))
    for ax, (name, xlabel, log) in zip(axes[:-1], hists, strict=True):
        x = np.asarray(pp[f"{name}_bin"])
        reps = np.asarray(pp[f"hist_{name}"]).reshape(-1, len(x))
        lo, med, hi = np.quantile(reps, [0.05, 0.5, 0.95], axis=0)
        ax.fill_between(x, lo, hi, step="mid", alpha=0.3, label="replicated 90%")
        ax.step(x, med, where="mid", color="tab:blue", label="replicated median")
        ax.step(x, np.asarray(obs[f"hist_{name}"]), where="mid", color="k", label="observed")
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("detections per bin")
    axes[0].legend(fontsize=8)
    n_rep = np.asarray(pp["n_detected"]).reshape(-1)
    axes[-1].hist(n_rep, bins=30, histtype="step", color="tab:blue", label="replicated")
    axes[-1].axvline(float(np.asarray(obs["n_detected"]).reshape(-1)[0]), color="k",
                     label="observed")
    axes[-1].set_xlabel("number of detections")
    axes[-1].legend(fontsize=8)
    return save(fig, path)


def plot_count_predictive(n_expected, n_drawn, path, *, marks=(), title=""):
    """Histogram of expected and drawn detection counts (log axis), with marked values."""
    fig, ax = subplots(figsize=(6.4, 4.2))
    pos = np.asarray(n_drawn, dtype=float)
    top = max(float(np.max(pos)), 1.0)
    bins = np.concatenate([[0.0], np.geomspace(0.5, top * 1.2 + 1, 40)])
    ax.hist(np.asarray(n_expected), bins=bins, histtype="step", label="expected N_exp")
    ax.hist(pos, bins=bins, histtype="step", label="drawn N")
    for label, v in marks:
        ax.axvline(v, color="k", ls="--", lw=1)
        ax.annotate(label, (v, ax.get_ylim()[1] * 0.9), rotation=90, ha="right", fontsize=8)
    ax.set_xscale("symlog", linthresh=1.0)
    # counts are ≥ 0: no negative half of the symlog axis; every mark in view
    ax.set_xlim(0.0, max([bins[-1], *(1.2 * v for _, v in marks)]))
    ax.set_xlabel("detections within the survey")
    ax.set_ylabel("prior draws")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_epoch_orbits(epochs, linear, orbits, path, *, labels=(), title=""):
    """Epoch astrometry and its fitted photocentre orbits, after Sahlmann et al. (2015, Fig. A1).

    One sky panel per orbit ((P, e, T_peri) in ``orbits``; Thiele–Innes constants in ``linear``
    after the five astrometric parameters): the orbit (Δα*, Δδ), and each transit at the orbit's
    position at its time plus its along-scan residual from the full model, along the scan
    direction (sin ψ, cos ψ), with a ±σ bar in that direction — the data as that orbit sees them.
    Last panel: the residuals O − C of the full model against time. ``epochs`` an ``Epochs``
    (t [d from J2017.5], ψ, f_AL, w, σ [mas])."""
    from gaiacbp.astrometry.kepler import orbit_xy
    from gaiacbp.astrometry.model import astrometric_columns, mean_anomaly, orbit_columns

    t, psi, f, w, s = (np.asarray(a, float) for a in epochs[:5])
    lin = np.asarray(linear, float)
    parts = [np.asarray(orbit_columns(t, psi, p, e, tp)) @ lin[5 + 4 * k: 9 + 4 * k]
             for k, (p, e, tp) in enumerate(orbits)]
    resid = w - np.asarray(astrometric_columns(t, psi, f)) @ lin[:5] - sum(parts, 0.0)
    fig, axes = subplots(len(orbits) + 1, figsize=(4.6 * (len(orbits) + 1), 4.4))
    axes = np.atleast_1d(axes)
    along = np.stack([np.sin(psi), np.cos(psi)])
    for k, (p, e, tp) in enumerate(orbits):
        ax = axes[k]
        a, b, ff, g = lin[5 + 4 * k: 9 + 4 * k]
        size = np.sqrt(0.5 * (a * a + b * b + ff * ff + g * g))
        scale, unit = (1e3, "µas") if size < 1.0 else (1.0, "mas")
        x, y = (np.asarray(v) for v in orbit_xy(np.linspace(0.0, 2 * np.pi, 400), e))
        name = labels[k] if k < len(labels) else f"orbit {k + 1}"
        ax.plot(scale * (b * x + g * y), scale * (a * x + ff * y), "C0-", lw=1.2)
        x, y = (np.asarray(v) for v in orbit_xy(mean_anomaly(t, p, tp), e))
        pos = np.stack([b * x + g * y, a * x + ff * y])
        pt = pos + resid * along
        for sign in (-1.0, 1.0):
            seg = np.stack([pt, pt + sign * s * along])
            ax.plot(scale * seg[:, 0], scale * seg[:, 1], "-", color="0.6", lw=0.6)
        ax.plot(scale * pt[0], scale * pt[1], "k.", ms=3)
        ax.plot([0.0], [0.0], "C3+", ms=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.invert_xaxis()  # east to the left, as on the sky
        ax.set_xlabel(f"Δα* [{unit}]")
        ax.set_ylabel(f"Δδ [{unit}]")
        ax.set_title(f"{name} orbit: P = {p:.5g} d, e = {e:.2f}", fontsize=9)
    ax = axes[-1]
    year = 2017.5 + t / 365.25
    scale, unit = (1e3, "µas") if np.median(s) < 1.0 else (1.0, "mas")
    ax.errorbar(year, scale * resid, yerr=scale * s, fmt="k.", ms=3, elinewidth=0.6,
                ecolor="0.6")
    ax.axhline(0.0, color="C3", lw=0.8)
    ax.set_xlabel("epoch [yr]")
    ax.set_ylabel(f"O − C along scan [{unit}]")
    chi2 = float(np.sum((resid / s) ** 2))
    ax.set_title(f"residuals: χ² = {chi2:.1f} for {len(t)} transits", fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save(fig, path)


def plot_search_summary(candidates, detections, path, *, title=""):
    """``gaiacbp search``'s summary: each source's planet Δχ² against the threshold (by class),
    and the detections in the mass–period plane with their errors (median ± standard
    deviation of the posterior samples)."""
    fig, (ax, bx) = subplots(2, figsize=(11.0, 4.4))
    thr = float(candidates["threshold"][0])
    err = float(candidates["threshold_err"][0])
    d = np.maximum(np.asarray(candidates["delta_chi2_planet"], float), 1e-2)
    n = np.asarray(candidates["n_transits"], float)
    cls = np.asarray(candidates["classification"]).astype(str)
    for k, name in enumerate(sorted(set(cls))):
        sel = cls == name
        ax.plot(n[sel], d[sel], ".", ms=3, color=f"C{k}", label=f"{name} ({sel.sum()})")
    ax.axhline(thr, color="k", lw=1.0)
    ax.axhspan(thr - err, thr + err, color="0.8", zorder=0)
    ax.set_yscale("log")
    ax.set_xlabel("transits")
    ax.set_ylabel("Δχ² of the second orbit")
    ax.set_title(f"threshold Δχ² = {thr:.1f} ± {err:.1f}", fontsize=9)
    ax.legend(fontsize=7, markerscale=3)
    if detections is not None and len(detections):
        def val(col):
            return np.asarray(getattr(detections[col], "value", detections[col]), float)

        bx.errorbar(val("period"), val("mass"), xerr=val("period_err"), yerr=val("mass_err"),
                    fmt="o", ms=4, color="C3", ecolor="0.5", elinewidth=0.8)
        bx.set_xscale("log")
        bx.set_yscale("log")
    else:
        bx.text(0.5, 0.5, "no detections", ha="center", va="center", transform=bx.transAxes)
    bx.set_xlabel("planet period [d]")
    bx.set_ylabel("planet mass [M_J]")
    bx.set_title("detections: posterior median ± standard deviation", fontsize=9)
    if title:
        fig.suptitle(title)
    return save(fig, path)


def plot_search_candidate(row, path):
    """One detection of ``gaiacbp search``: its posterior samples of mass and period, and of
    the mutual inclination Φ."""
    fig, (ax, bx) = subplots(2, figsize=(9.0, 3.8))

    def val(col):
        return np.asarray(getattr(row[col], "value", row[col]), float)

    ax.plot(val("period_samples"), val("mass_samples"), "k.", ms=1.5, alpha=0.4)
    ax.set_xlabel("planet period [d]")
    ax.set_ylabel("planet mass [M_J]")
    ax.set_title(f"source {row['host_id']}: M = {float(val('mass')):.2f} ± "
                 f"{float(val('mass_err')):.2f} M_J", fontsize=9)
    bx.hist(val("phi_samples"), bins=36, range=(0.0, 180.0), color="C0")
    bx.set_xlabel("mutual inclination Φ [deg] (either node candidate)")
    bx.set_ylabel("samples")
    return save(fig, path)


__all__ = ["forecast_histograms", "plot_detection_limits", "plot_epoch_orbits", "plot_forecast",
           "plot_corner", "plot_count_predictive", "plot_photocentre_track",
           "plot_posterior_predictive", "plot_search_candidate", "plot_search_summary", "save",
           "subplots"]
