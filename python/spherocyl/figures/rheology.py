"""The rheology figures: flow curves with their scaling collapse, and the Bagnold viscosity
against stress."""

from __future__ import annotations

import math

import numpy as np

from .. import analysis
from .data import Runs, _average, _pick, _shear
from .drawing import (
    _errorbar_line,
    _ill_determined,
    _log_axes,
    _mu_label,
    _new_figure,
    _note,
    _phi_colors,
    _pm,
)


def _flow_panel(ax, df, mu: float, colors: dict) -> None:
    sub = df[df["mu"] == mu]
    for phi, g in sub.groupby("phi"):
        g = g.sort_values("rate")
        _errorbar_line(ax, g["rate"], g["sigma"], g["sigma_err"], gid="curve",
                       label=f"$\\phi = {phi:g}$", color=colors[phi])
    # Bagnold guide sigma ~ rate^2 through the lowest-stress point
    r = sub["rate"].to_numpy(float)
    s = sub["sigma"].to_numpy(float)
    if r.size and np.any(s > 0):
        i = int(np.nanargmin(np.where(s > 0, s, np.inf)))
        rr = np.array([r.min(), r.max()])
        if rr[1] > rr[0]:
            (g,) = ax.plot(rr, s[i] * (rr / r[i]) ** 2 / 1.6, ls=":", color="0.4", lw=1,
                           label="$\\sigma \\propto \\dot\\gamma^2$")
            g.set_gid("guide")
    ax.set_title(_mu_label(mu), fontsize=10)
    ax.legend(fontsize=7, loc="best")


def _draw_flow_curves(runs: Runs, ar: float | None = 1.0, mu: float | None = 1.0):
    df = _shear(runs, "flow_curves")
    ar, ar_note = _pick(df["ar"], ar, "AR")
    df = _average(df[df["ar"] == ar], ["mu", "phi", "rate"], ["sigma"])
    df = df[df["sigma"] > 0]
    fig, axes = _new_figure("flow_curves", 3)
    ax_f, ax_0, ax_c = axes[0]
    colors = _phi_colors(df["phi"])
    frictional = sorted(m for m in set(df["mu"]) if m > 0)
    mu_f = None
    if frictional:
        mu_f, _ = _pick(frictional, mu, "mu")
    for ax, m, what in ((ax_f, mu_f, "frictional"), (ax_0, 0.0 if (df["mu"] == 0).any() else None, "frictionless")):
        _log_axes(ax)
        ax.set_xlabel("strain rate $\\dot\\gamma$")
        ax.set_ylabel("shear stress $\\sigma$")
        if m is None:
            ax.set_title(what, fontsize=10)
            _note(ax, f"no {what} runs for AR = {ar:g}")
        else:
            _flow_panel(ax, df, m, colors)
    # scaling collapse of the frictionless curves
    ax_c.set_title("frictionless scaling collapse", fontsize=10)
    ax_c.set_xlabel("$\\dot\\gamma\\,|\\phi - \\phi_c|^{-b}$")
    ax_c.set_ylabel("$\\sigma\\,|\\phi - \\phi_c|^{-a}$")
    _log_axes(ax_c)
    d0 = df[df["mu"] == 0]
    d0 = d0[d0.groupby("phi")["rate"].transform("count") >= 2]  # curves, not single points
    n_phi = d0["phi"].nunique()
    fit = None
    reason = None
    if n_phi < 4:
        reason = (f"collapse not fitted: it needs >= 4 frictionless flow curves "
                  f"(two on each side of $\\phi_c$), the data have {n_phi}")
    else:
        err = d0["sigma_err"].to_numpy(float)
        use_err = bool(np.all(np.isfinite(err) & (err > 0)))
        try:
            with np.errstate(all="ignore"):
                fit = analysis.fit_scaling_collapse(
                    d0["phi"].to_numpy(float), d0["rate"].to_numpy(float), d0["sigma"].to_numpy(float),
                    sigma_err=err if use_err else None)
        except (ValueError, RuntimeError, np.linalg.LinAlgError, FloatingPointError) as e:
            reason = f"collapse fit failed: {e}"
    if fit is None:
        _note(ax_c, reason or "collapse fit failed")
        ax_c.set_xscale("linear")
        ax_c.set_yscale("linear")
    else:
        for phi, g in d0.groupby("phi"):
            g = g.sort_values("rate")
            cc = analysis.collapse_coordinates(g["phi"], g["rate"], g["sigma"], fit.phi_c, fit.a, fit.b)
            above = phi > fit.phi_c
            (line,) = ax_c.plot(cc.x, cc.y, marker="o" if above else "s", ls="-", color=colors[phi],
                                mfc=colors[phi] if above else "none",
                                label=f"$\\phi = {phi:g}$ ({'above' if above else 'below'})")
            line.set_gid("collapse")
        text = "\n".join([
            _pm("\\phi_c", fit.phi_c, fit.phi_c_err, ".4f"),
            _pm("a", fit.a, fit.a_err, ".2f") + ",  " + _pm("b", fit.b, fit.b_err, ".2f"),
            f"$x = a/b = {fit.hb_exponent:.2f}$,  $2b - a = {fit.viscosity_exponent:.2f}$",
            f"rms spread of ln $\\sigma$: {fit.spread:.2g}",
        ] + (["(?): error larger than the value"] if _ill_determined(fit) else []))
        lo, hi = ax_c.get_ylim()  # headroom for the fit's text
        ax_c.set_ylim(lo, hi * (hi / lo) ** 0.6)
        t = ax_c.text(0.03, 0.97, text, transform=ax_c.transAxes, va="top", fontsize=7,
                      bbox=dict(boxstyle="round", facecolor="white", edgecolor="0.8", alpha=0.85))
        t.set_gid("collapse_fit")
        ax_c.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Flow curves, AR = {ar:g}", fontsize=11)
    if ar_note:
        _note(ax_f, ar_note, "bottom")
    return fig


def _draw_eta_sigma(runs: Runs, mu: float | None = 1.0, onset_window: int = 2):
    df = _shear(runs, "eta_sigma")
    m, mu_note = _pick(df["mu"], mu, "mu")
    df = _average(df[df["mu"] == m], ["ar", "phi", "rate"], ["sigma"])
    df = df[df["sigma"] > 0]
    fig, axes = _new_figure("eta_sigma")
    ax = axes[0, 0]
    _log_axes(ax)
    ars = sorted(set(df["ar"]))
    from matplotlib import colormaps

    cmap = colormaps["plasma"]
    colors = {a: cmap(0.85 * i / max(1, len(ars) - 1)) for i, a in enumerate(ars)}
    markers = {p: mk for p, mk in zip(sorted(set(df["phi"])), "os^Dv<>ph*")}
    onsets = 0
    for (a, p), g in df.groupby(["ar", "phi"]):
        g = g.sort_values("rate")
        curve = analysis.eta_vs_sigma(g["rate"].to_numpy(float), g["sigma"].to_numpy(float))
        eta_err = g["sigma_err"].to_numpy(float) / g["rate"].to_numpy(float) ** 2
        order = np.argsort(g["sigma"].to_numpy(float), kind="stable")
        _errorbar_line(ax, curve.sigma, curve.eta, eta_err[order], gid="curve", color=colors[a],
                       marker=markers[p], label=f"AR = {a:g}, $\\phi = {p:g}$")
        if len(g) >= 3:
            s0 = analysis.thickening_onset_stress(g["rate"].to_numpy(float), g["sigma"].to_numpy(float),
                                                  window=onset_window)
            if math.isfinite(s0):
                onsets += 1
                e0 = float(np.exp(np.interp(np.log(s0), np.log(curve.sigma), np.log(curve.eta))))
                (st,) = ax.plot([s0], [e0], marker="*", ms=13, color=colors[a], mec="k", ls="none")
                st.set_gid("onset")
    if onsets:
        ax.plot([], [], marker="*", ms=10, color="0.6", mec="k", ls="none", label="thickening onset $\\sigma_0$")
    ax.set_xlabel("shear stress $\\sigma$")
    ax.set_ylabel("Bagnold viscosity $\\eta = \\sigma / \\dot\\gamma^2$")
    ax.set_title(f"Viscosity vs stress, {_mu_label(m)}", fontsize=11)
    ax.legend(fontsize=7, loc="best")
    if len(ars) < 2:
        _note(ax, f"only one aspect ratio (AR = {ars[0]:g}) in the data", "bottom")
    if mu_note:
        _note(ax, mu_note, "top")
    return fig
