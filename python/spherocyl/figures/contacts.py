"""The contact figure: the side-to-end contact ratio R_con against rate."""

from __future__ import annotations

import numpy as np

from .. import analysis
from .data import Runs, _average, _pick, _shear
from .drawing import _errorbar_line, _log_axes, _new_figure, _note


def _draw_r_con(runs: Runs, ar: float | None = 0.1):
    df = _shear(runs, "r_con")
    ar, ar_note = _pick(df["ar"], ar, "AR")
    df = _average(df[df["ar"] == ar], ["mu", "phi", "rate"], ["side", "end"])
    # ratio of the mean side and end counts (a time average of the instantaneous ratio is
    # infinite as soon as one sample has no end contact)
    with np.errstate(all="ignore"):
        df["r"] = np.asarray(analysis.side_end_ratio(df["side"].clip(lower=0), df["end"].clip(lower=0)), float)
        df["r_err"] = df["r"] * np.sqrt((df["side_err"] / df["side"]) ** 2 + (df["end_err"] / df["end"]) ** 2)
    fig, axes = _new_figure("r_con")
    ax = axes[0, 0]
    _log_axes(ax, y=False)
    colors = {m: f"C{i}" for i, m in enumerate(sorted(set(df["mu"])))}
    markers = {p: mk for p, mk in zip(sorted(set(df["phi"])), "os^Dv<>p")}
    dropped = 0
    for (m, p), g in df.groupby(["mu", "phi"]):
        g = g.sort_values("rate")
        ok = np.isfinite(g["r"])
        dropped += int((~ok).sum())
        g = g[ok]
        if g.empty:
            continue
        _errorbar_line(ax, g["rate"], g["r"], g["r_err"], gid="curve", color=colors[m], marker=markers[p],
                       ls="-" if m == 0 else "--", label=f"$\\mu = {m:g}$, $\\phi = {p:g}$")
    if ar > 0:
        ref = ax.axhline(ar, color="0.5", ls=":", lw=1, label=f"area ratio $\\pi DL/\\pi D^2$ = AR = {ar:g}")
        ref.set_gid("area_ratio")
    if dropped:
        _note(ax, f"{dropped} point(s) without end contacts left out", "bottom")
    if ar == 0:
        _note(ax, "AR = 0: spheres have no sides; R_con = 0")
    ax.set_xlabel("strain rate $\\dot\\gamma$")
    ax.set_ylabel("$R_{con}$ = side / end contacts")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"Side-to-end contact ratio, AR = {ar:g}", fontsize=11)
    if ar_note:
        _note(ax, ar_note, "top")
    return fig
