"""The alignment figures: nematic order S2 against rate, the distribution P(beta_xy), and
snapshots coloured by the local alignment."""

from __future__ import annotations

import math

import numpy as np

from .. import analysis
from .data import Runs, _average, _pick, _shear
from .drawing import _errorbar_line, _log_axes, _mu_label, _new_figure, _note, _phi_colors


def _isotropic_s2(n: int, samples: int = 400, seed: int = 0) -> float:
    """Mean S2 of ``n`` independent random axes (the finite-size floor of the order parameter),
    each sample's S2 by the engine's definition."""
    rng = np.random.default_rng(seed)
    tensors = analysis.nematic_tensor(rng.normal(size=(samples, n, 3)))
    return float(np.mean([analysis.s2_and_director(t).s2 for t in tensors]))


def _draw_s2(runs: Runs, ar: float | None = 1.0, mu: float | None = 1.0):
    df = _shear(runs, "s2")
    ar, ar_note = _pick(df["ar"], ar, "AR")
    sub = df[df["ar"] == ar]
    n_typ = int(np.median(sub["n"]))
    df = _average(sub, ["mu", "phi", "rate"], ["s2"])
    fig, axes = _new_figure("s2", 2, sharey=True)
    for ax in axes[0]:
        _log_axes(ax, y=False)
    colors = _phi_colors(df["phi"])
    frictional = sorted(m for m in set(df["mu"]) if m > 0)
    mu_f = _pick(frictional, mu, "mu")[0] if frictional else None
    floor = _isotropic_s2(n_typ)
    for ax, m, what in ((axes[0, 0], mu_f, "frictional"), (axes[0, 1], 0.0 if (df["mu"] == 0).any() else None, "frictionless")):
        ax.set_xlabel("strain rate $\\dot\\gamma$")
        if m is None:
            ax.set_title(what, fontsize=10)
            _note(ax, f"no {what} runs for AR = {ar:g}")
            continue
        for phi, g in df[df["mu"] == m].groupby("phi"):
            g = g.sort_values("rate")
            _errorbar_line(ax, g["rate"], g["s2"], g["s2_err"], gid="curve", label=f"$\\phi = {phi:g}$",
                           color=colors[phi])
        ref = ax.axhline(floor, ls="--", color="0.5", lw=1, label=f"random axes, N = {n_typ}")
        ref.set_gid("floor")
        ax.set_title(_mu_label(m), fontsize=10)
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("nematic order $S_2$")
    axes[0, 0].set_ylim(bottom=0)
    fig.suptitle(f"Shear-induced alignment, AR = {ar:g}", fontsize=11)
    if ar_note:
        _note(axes[0, 0], ar_note, "bottom")
    return fig


def _histogram_of(run) -> tuple[np.ndarray, np.ndarray]:
    """P(beta_xy) of a run: the engine's time-averaged histogram, or, if the file has none,
    the histogram of its last snapshot."""
    h = run.results.get("beta_xy_histogram")
    c = run.results.get("beta_xy_bin_centres")
    if isinstance(h, np.ndarray) and isinstance(c, np.ndarray) and h.size == c.size and h.size > 2:
        return np.asarray(c, float), np.asarray(h, float)
    snap = run.snapshot(-1)
    hist = analysis.beta_xy_histogram(snap.axes)
    return hist.centres, hist.density


def _draw_beta_xy(runs: Runs, ar: float | None = 1.0, mu: float | None = 1.0, phi: float | None = None,
                  rate: float | None = None):
    df = _shear(runs, "beta_xy")
    ar, ar_note = _pick(df["ar"], ar, "AR")
    df = df[df["ar"] == ar]
    fig, axes = _new_figure("beta_xy", 1, 2, sharex=True)
    frictional = sorted(m for m in set(df["mu"]) if m > 0)
    mu_f = _pick(frictional, mu, "mu")[0] if frictional else None
    for ax, m, what in ((axes[0, 0], 0.0 if (df["mu"] == 0).any() else None, "frictionless"), (axes[1, 0], mu_f, "frictional")):
        ax.set_ylabel("$P(\\beta_{xy})$ (per degree)")
        if m is None:
            ax.set_title(what, fontsize=10)
            _note(ax, f"no {what} runs for AR = {ar:g}")
            continue
        sub = df[df["mu"] == m]
        # the fluid regime: lowest density, then lowest rate, unless given
        p, _ = _pick(sub["phi"], phi if phi is not None else min(sub["phi"]), "phi")
        sub = sub[sub["phi"] == p]
        r, _ = _pick(sub["rate"], rate if rate is not None else min(sub["rate"]), "rate")
        sub = sub[sub["rate"] == r]
        hists = [_histogram_of(runs.files[f]) for f in sub["file"]]
        centres = hists[0][0]
        density = np.mean([h for _, h in hists], axis=0)
        width = float(centres[1] - centres[0])
        (line,) = ax.step(np.r_[centres - width / 2, centres[-1] + width / 2], np.r_[density, density[-1]],
                          where="post", color="C0" if m == 0 else "C3")
        line.set_gid("histogram")
        ax.fill_between(np.r_[centres - width / 2, centres[-1] + width / 2], np.r_[density, density[-1]],
                        step="post", alpha=0.25, color=line.get_color())
        iso = ax.axhline(1 / 180, ls="--", color="0.5", lw=1, label="isotropic (1/180)")
        iso.set_gid("isotropic")
        peak = analysis.beta_xy_peak(centres, density)
        pk = ax.axvline(peak, color="k", lw=1, ls="-.", label=f"peak {peak:+.1f}$^\\circ$")
        pk.set_gid("peak")
        ax.set_title(f"{_mu_label(m)}:  $\\phi = {p:g}$, $\\dot\\gamma = {r:g}$", fontsize=10)
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=7, loc="upper right")
    ax = axes[1, 0]
    ax.set_xlim(-90, 90)
    ax.set_xticks(np.arange(-90, 91, 30))
    ax.set_xlabel("$\\beta_{xy}$ (degrees)")
    fig.suptitle(f"In-plane alignment angle, AR = {ar:g}", fontsize=11)
    if ar_note:
        _note(axes[0, 0], ar_note, "bottom")
    return fig


def _outline_effect(extra: float = 1.2, color: str = "0.15"):
    """A path effect that draws every path first as a dark line ``extra`` points wider, then
    the path itself: each particle gets its own outline, in the collection's drawing order
    (matplotlib's ``Stroke`` has one fixed width, which does not fit two particle sizes)."""
    from matplotlib.colors import to_rgba
    from matplotlib.patheffects import AbstractPathEffect

    class Outline(AbstractPathEffect):
        def draw_path(self, renderer, gc, tpath, affine, rgbFace=None):
            gc0 = renderer.new_gc()
            gc0.copy_properties(gc)
            gc0.set_linewidth(gc.get_linewidth() + extra)
            gc0.set_foreground(to_rgba(color))
            renderer.draw_path(gc0, tpath, affine, rgbFace)
            gc0.restore()
            renderer.draw_path(gc, tpath, affine, rgbFace)

    return Outline()


def _draw_snapshot(runs: Runs, mu: float | None = 1.0, rate: float | None = None, max_panels: int = 3):
    from matplotlib import colormaps
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    df = _shear(runs, "snapshot")
    m, mu_note = _pick(df["mu"], mu, "mu")
    df = df[df["mu"] == m]
    ars = sorted(set(df["ar"]))
    if len(ars) > max_panels:  # spread the panels over the range
        idx = np.unique(np.round(np.linspace(0, len(ars) - 1, max_panels)).astype(int))
        ars = [ars[i] for i in idx]
    chosen = []
    for a in ars:
        sub = df[df["ar"] == a]
        r, _ = _pick(sub["rate"], rate if rate is not None else min(sub["rate"]), "rate")
        sub = sub[sub["rate"] == r]
        # the paper: the density of the largest S2 at the smallest rate
        best = sub.loc[sub["s2"].fillna(-1).idxmax()]
        chosen.append(best)
    fig, axes = _new_figure("snapshot", len(chosen))
    norm = Normalize(-0.5, 1.0)
    cmap = colormaps["coolwarm"]
    collections = []
    for ax, row in zip(axes[0], chosen):
        run = runs.files[row["file"]]
        snap = run.snapshot(-1)
        u = snap.axes
        s = np.asarray(analysis.local_alignment(u), float)
        box = np.asarray(snap.box, float)
        x = np.asarray(snap.positions, float).copy()
        x[:, 0] = np.mod(x[:, 0], box[0])
        x[:, 1] = np.mod(x[:, 1], box[1])
        half = 0.5 * np.asarray(snap.lengths, float)[:, None] * u
        # painter's order: the viewer looks down the z axis, so higher z is drawn last
        order = np.argsort(x[:, 2], kind="stable")
        a_end, b_end = (x - half)[order, :2], (x + half)[order, :2]
        seg = np.stack([a_end, b_end], axis=1)
        # a sphere (AR = 0) or a spine along z has a zero-length projection, which would not
        # be drawn: give it a tiny extent so that its round caps make a disc
        short = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) < 1e-6
        seg[short, 1, 0] += 1e-6
        lc = LineCollection(seg, cmap=cmap, norm=norm, capstyle="round", joinstyle="round")
        lc.set_array(s[order])
        lc.set_gid("particles")
        lc.set_path_effects([_outline_effect()])
        lc.diameters = np.asarray(snap.diameters, float)[order]  # for the width, set below
        ax.add_collection(lc)
        collections.append((ax, lc))
        ax.set_xlim(0, box[0])
        ax.set_ylim(0, box[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x (flow)")
        ax.set_ylabel("y (gradient)")
        strain = float(run.series["strain"][-1]) if "strain" in run.series and len(run.series["strain"]) else math.nan
        ax.set_title(f"AR = {row['ar']:g}, $\\phi = {row['phi']:g}$, $\\dot\\gamma = {row['rate']:g}$\n"
                     f"N = {len(s)}, strain {strain:.2g}, $S_2$ = {row['s2']:.2f}", fontsize=9)
    cb = fig.colorbar(collections[0][1], ax=list(axes[0]), shrink=0.85, pad=0.01)
    cb.set_label("local alignment $s_i = (3u_{ix}^2 - 1)/2$")
    # line widths in points from the diameters in data units, once the layout is fixed
    fig.draw_without_rendering()
    for ax, lc in collections:
        bbox = ax.get_window_extent()
        x0, x1 = ax.get_xlim()
        pts_per_unit = bbox.width / fig.dpi * 72.0 / (x1 - x0)
        # the outline (1.2 pt) is added outside: shrink so that the outer edge is the diameter
        lc.set_linewidths(np.maximum(lc.diameters * pts_per_unit - 1.2, 0.5))
    fig.suptitle(f"Snapshots (last frame, projected on xy, higher z on top), {_mu_label(m)}", fontsize=11)
    if mu_note:
        _note(axes[0, 0], mu_note, "bottom")
    return fig
