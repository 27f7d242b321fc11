"""The figures' names and canvas (sizes, resolution) and the drawing helpers they share:
panels, notes, colours, curves with error bars, log axes, labels, saving."""

from __future__ import annotations

import math
import os
from typing import Any, Iterable

import numpy as np

from ..errors import InvalidParameterError

#: The figure names, in the order ``all`` draws them.
FIGURES = ("flow_curves", "s2", "beta_xy", "r_con", "eta_sigma", "phi_c", "compress_cycle", "snapshot")

#: Resolution of the PNG files (dots per inch); a PNG is ``FIGURE_SIZES[name] * DPI`` pixels.
DPI = 100

#: Figure sizes in inches (width, height).
FIGURE_SIZES = {
    "flow_curves": (13.5, 4.2),
    "s2": (9.0, 3.8),
    "beta_xy": (6.0, 6.0),
    "r_con": (6.0, 4.2),
    "eta_sigma": (6.0, 4.5),
    "phi_c": (10.0, 4.2),
    "compress_cycle": (10.0, 4.2),
    "snapshot": (12.0, 4.6),
}


def _check_name(name: str, allow_all: bool = True) -> None:
    known = FIGURES + (("all",) if allow_all else ())
    if name not in known:
        raise InvalidParameterError(f"unknown figure `{name}` (known: {', '.join(known)})")


def _new_figure(name: str, ncols: int = 1, nrows: int = 1, **kw):
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGURE_SIZES[name], dpi=DPI, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _note(ax, text: str, loc: str = "center") -> None:
    """A visible remark on a panel (missing data, a fit that could not be made, ...)."""
    pos = {"center": (0.5, 0.5, "center", "center"), "top": (0.5, 0.97, "center", "top"),
           "bottom": (0.5, 0.03, "center", "bottom")}[loc]
    import textwrap

    text = "\n".join(textwrap.fill(line, 58) for line in text.split("\n"))
    t = ax.text(pos[0], pos[1], text, transform=ax.transAxes, ha=pos[2], va=pos[3], fontsize=8,
                color="0.25",
                bbox=dict(boxstyle="round", facecolor="lightyellow", edgecolor="0.7", alpha=0.9))
    t.set_gid("note")


def _phi_colors(phis: Iterable[float]) -> dict[float, Any]:
    from matplotlib import colormaps

    vals = sorted(set(phis))
    cmap = colormaps["viridis"]
    if len(vals) == 1:
        return {vals[0]: cmap(0.35)}
    return {v: cmap(0.9 * i / (len(vals) - 1)) for i, v in enumerate(vals)}


def _errorbar_line(ax, x, y, yerr, *, gid: str, label: str, color, marker: str = "o", ls: str = "-",
                   mfc=None) -> None:
    """A data curve: one Line2D with ``gid`` (what the tests count), plus error bars drawn
    separately (they are not Line2D objects)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    e = np.asarray(yerr, float)
    ok = np.isfinite(e) & (e > 0) & np.isfinite(y)
    if np.any(ok):
        lo = np.minimum(e[ok], 0.999 * np.abs(y[ok])) if ax.get_yscale() == "log" else e[ok]
        ax.errorbar(x[ok], y[ok], yerr=[lo, e[ok]], fmt="none", ecolor=color, elinewidth=0.8, capsize=0)
    (line,) = ax.plot(x, y, ls=ls, marker=marker, color=color, label=label, ms=5,
                      mfc=color if mfc is None else mfc)
    line.set_gid(gid)


def _log_axes(ax, x: bool = True, y: bool = True) -> None:
    """Log scales whose minor ticks are labelled sparsely (at 2 and 5 times a power of ten,
    also 3 on a short range) when the view spans less than 1.5 decades: the data often span
    less than a decade, where matplotlib's default labels every minor tick and they collide."""
    from matplotlib.ticker import FuncFormatter

    def formatter(axis):
        def fmt(v: float, _pos=None) -> str:
            lo, hi = sorted(abs(t) for t in axis.get_view_interval())
            if not (v > 0 and lo > 0):
                return ""
            span = math.log10(hi / lo)
            if span > 1.5:
                return ""
            e = math.floor(math.log10(v) + 1e-9)
            m = int(round(v / 10.0**e))
            keep = (2, 5) if span > 0.6 else (2, 3, 5)
            return f"${m}\\times10^{{{e}}}$" if m in keep else ""

        return FuncFormatter(fmt)

    for on, axis, setter in ((x, ax.xaxis, ax.set_xscale), (y, ax.yaxis, ax.set_yscale)):
        if on:
            setter("log")
            axis.set_minor_formatter(formatter(axis))


def _pm(name: str, value: float, err: float, fmt: str = ".3g") -> str:
    """``name = value +- err`` for a plot label (mathtext); the error is left out when it is not
    finite, and a parameter whose error exceeds its value is flagged "(?)", ill-determined."""
    if not math.isfinite(err):
        return f"${name} = {value:{fmt}}$"
    flag = " (?)" if abs(err) > abs(value) else ""
    return f"${name} = {value:{fmt}} \\pm {err:.2g}${flag}"


def _ill_determined(fit) -> bool:
    """Whether a parameter of a collapse fit has an error larger than its value."""
    pairs = ((fit.phi_c, fit.phi_c_err), (fit.a, fit.a_err), (fit.b, fit.b_err))
    return any(math.isfinite(e) and abs(e) > abs(v) for v, e in pairs)


def _mu_label(mu: float) -> str:
    return "frictionless, $\\mu = 0$" if mu == 0 else f"frictional, $\\mu = {mu:g}$"


def _save(fig, out_dir: str | os.PathLike, name: str) -> list[str]:
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    paths = [os.path.join(out_dir, f"{name}.png"), os.path.join(out_dir, f"{name}.pdf")]
    fig.savefig(paths[0], dpi=DPI)
    fig.savefig(paths[1])
    return paths
