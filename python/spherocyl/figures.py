"""The figures of the study ``spherocyl`` reproduces, drawn from a folder of run files.

>>> from spherocyl import figures
>>> figures.make_quick_data("flow_curves", "data")             # doctest: +SKIP
>>> figures.flow_curves("data", "figs")                        # doctest: +SKIP
['figs/flow_curves.png', 'figs/flow_curves.pdf']

or, from a shell, ``python -m spherocyl.figures all --data data --out figs --quick``.

Every figure function takes a data folder (searched recursively for ``*.h5`` run files, which
are told apart by the configuration stored in them, not by their names) and an output folder,
and writes ``NAME.png`` and ``NAME.pdf`` there. :func:`draw` gives the
:class:`matplotlib.figure.Figure` itself. No pyplot state is used, so the module works under
any matplotlib backend (the command line selects Agg).

=============  =================================================================================
name           what it shows
=============  =================================================================================
flow_curves    shear stress vs strain rate per volume fraction, frictional and frictionless
               panels, and the scaling collapse of the frictionless curves
s2             nematic order S2 vs strain rate per volume fraction, frictional and frictionless
beta_xy        P(beta_xy), the distribution of the in-plane alignment angle, mu = 0 and mu > 0,
               with the peak angle marked
r_con          ratio of side to end contacts vs strain rate (the paper: AR = 0.1 near phi_c)
eta_sigma      Bagnold viscosity eta = sigma / rate^2 vs stress for several aspect ratios
phi_c          jamming density vs aspect ratio per friction coefficient, from compression-
               decompression cycles (with the pressure of the cycles alongside)
compress_cycle one compression-decompression cycle (the paper: frictionless AR = 0.1, phi 0.64
               to 0.74 and back): pressure, and end and side contacts per particle, vs phi
snapshot       particles projected on the flow-gradient (xy) plane, coloured by their local
               alignment s_i = (3 u_x^2 - 1) / 2
=============  =================================================================================

:data:`QUICK` lists, for each figure, the reduced data set (small N, short strains) that
:func:`make_quick_data` runs to draw it in about a minute on two cores. These are smoke-test
numbers: with N ~ 120 and strains of 0.2 the flow is far from the paper's steady states (for
example S2 stays at the level that a finite sample of random axes has), so the quick figures
show the layout and the analysis chain, not the physics.

Units are the engine's: lengths in small-particle diameters, stresses in k_n / D_s, rates in
sqrt(k_n / m).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import math
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .errors import InvalidParameterError, SpherocylError

__all__ = [
    "DATASETS",
    "DPI",
    "FIGURES",
    "FIGURE_SIZES",
    "FigureDataError",
    "QUICK",
    "beta_xy",
    "compress_cycle",
    "draw",
    "eta_sigma",
    "flow_curves",
    "load_runs",
    "main",
    "make",
    "make_quick_data",
    "phi_c",
    "quick_datasets",
    "r_con",
    "restrict",
    "s2",
    "snapshot",
]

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


class FigureDataError(InvalidParameterError):
    """The data folder holds no runs usable for the requested figure."""


# ----------------------------------------------------------------------------------------------
# quick data sets
# ----------------------------------------------------------------------------------------------

#: Strain rates of the quick shear runs (log-spaced, 1e-2 .. 3e-3).
QUICK_RATES = (1e-2, 5.5e-3, 3e-3)

#: Configuration shared by every quick shear run. It is not part of the run files' names, so
#: it must be the same for every quick data set that writes into one folder (that is what lets
#: the data sets share their points).
QUICK_SHEAR_KEYS: dict[str, Any] = {"n": 120, "strain": 0.2, "transient": 0.05, "seed": 1}

#: Configuration of the quick compression-decompression cycles.
QUICK_COMPRESS_KEYS: dict[str, Any] = {
    "n": 100,
    "seed": 1,
    "phi_min": 0.60,
    "phi_max": 0.72,
    "phi_step": 0.03,
    "compress__max_relax_steps": 20000,
    "compress__relax_kinetic_energy": 1e-10,
}


@dataclass(frozen=True)
class Dataset:
    """One sweep of the quick data: ``spherocyl.sweep(grid, protocol=protocol, **keys)``."""

    protocol: str
    grid: dict[str, tuple]
    keys: dict[str, Any] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return int(np.prod([len(v) for v in self.grid.values()]))


#: The quick data sets by name. Grid names always come in the order ar, mu, phi, rate, so that a
#: point that two data sets share is the same file.
DATASETS: dict[str, Dataset] = {
    # AR = 1, the paper's rheology system: frictional and frictionless at two densities
    "ar1": Dataset("shear", {"ar": (1.0,), "mu": (0.0, 1.0), "phi": (0.58, 0.62), "rate": QUICK_RATES},
                   QUICK_SHEAR_KEYS),
    # two denser frictionless curves, so that the collapse has two curves on each side of phi_c
    "ar1_dense": Dataset("shear", {"ar": (1.0,), "mu": (0.0,), "phi": (0.70, 0.72), "rate": QUICK_RATES},
                         QUICK_SHEAR_KEYS),
    # AR = 0.1 for the contact ratio, near the frictional and the frictionless jamming densities
    "ar01": Dataset("shear", {"ar": (0.1,), "mu": (0.0, 1.0), "phi": (0.60, 0.66), "rate": QUICK_RATES},
                    QUICK_SHEAR_KEYS),
    # AR = 0.5, frictional, for the viscosity-vs-stress comparison with AR = 1
    "ar05": Dataset("shear", {"ar": (0.5,), "mu": (1.0,), "phi": (0.58, 0.62), "rate": QUICK_RATES},
                    QUICK_SHEAR_KEYS),
    # compression-decompression cycles for phi_c(AR, mu)
    "compress": Dataset("compress", {"ar": (0.0, 0.5), "mu": (0.0, 1.0)}, QUICK_COMPRESS_KEYS),
    "compress_ar01": Dataset("compress", {"ar": (0.1,), "mu": (0.0,)},
                             {**QUICK_COMPRESS_KEYS, "phi_min": 0.64, "phi_max": 0.74, "phi_step": 0.025}),
}

#: For each figure, the quick data sets it is drawn from.
QUICK: dict[str, tuple[str, ...]] = {
    "flow_curves": ("ar1", "ar1_dense"),
    "s2": ("ar1",),
    "beta_xy": ("ar1",),
    "r_con": ("ar01",),
    "eta_sigma": ("ar1", "ar05"),
    "phi_c": ("compress",),
    "compress_cycle": ("compress_ar01",),
    "snapshot": ("ar1", "ar05"),
}


def _check_name(name: str, allow_all: bool = True) -> None:
    known = FIGURES + (("all",) if allow_all else ())
    if name not in known:
        raise InvalidParameterError(f"unknown figure `{name}` (known: {', '.join(known)})")


def quick_datasets(name: str) -> list[str]:
    """Names of the quick data sets (keys of :data:`DATASETS`) that figure ``name`` (or
    ``all``) needs, each once, longest-running first."""
    _check_name(name)
    names = FIGURES if name == "all" else (name,)
    out: list[str] = []
    for n in names:
        for d in QUICK[n]:
            if d not in out:
                out.append(d)
    # the compression cycles take longest per point: start them first
    return sorted(out, key=lambda d: DATASETS[d].protocol != "compress")


def make_quick_data(
    name: str, data_dir: str | os.PathLike, *, max_workers: int | None = None, quiet: bool = True
):
    """Runs the quick data set of figure ``name`` (or of ``all`` figures) into ``data_dir``.

    Every data set is a :func:`spherocyl.sweep` into the same folder, so points already there
    are read back instead of rerun (a second call costs a second or two). All the sweeps share
    one process pool of ``max_workers`` workers (default: the usable CPUs). Returns the
    concatenated sweep tables (a pandas DataFrame, with a ``dataset`` column); raises
    :class:`~spherocyl.errors.SimulationError` if a point failed.
    """
    import pandas as pd

    from .errors import SimulationError
    from .sweep import sweep

    data_dir = os.fspath(data_dir)
    os.makedirs(data_dir, exist_ok=True)
    wanted = quick_datasets(name)
    if max_workers is None:
        try:
            max_workers = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            max_workers = os.cpu_count() or 1
    t0 = time.perf_counter()
    # One pool for all the sweeps, which run side by side (one thread each) so that the short
    # shear runs fill the gaps left by the long compression cycles. Every worker is started
    # first, from this thread alone: forking once the threads run would be unsafe.

    def one(d: str):
        ds = DATASETS[d]
        table = sweep(dict(ds.grid), protocol=ds.protocol, out_dir=data_dir, executor=pool, **ds.keys)
        table.insert(0, "dataset", d)
        return table

    with cf.ProcessPoolExecutor(max_workers=max_workers) as pool:
        list(pool.map(time.sleep, [0.05] * max_workers))
        with cf.ThreadPoolExecutor(max_workers=len(wanted)) as threads:
            tables = list(threads.map(one, wanted))
    table = pd.concat(tables, ignore_index=True)
    failed = table[table["status"].astype(str).str.contains("fail|unreadable")]
    if not quiet:
        print(f"quick data for {name}: {len(table)} points ({', '.join(wanted)}) in "
              f"{time.perf_counter() - t0:.1f} s, {int((table['status'] == 'ran').sum())} run",
              file=sys.stderr)
    if len(failed):
        rows = "; ".join(f"{r.file}: {r.status}" for r in failed.itertuples())
        raise SimulationError(f"{len(failed)} quick point(s) failed: {rows}")
    return table


# ----------------------------------------------------------------------------------------------
# reading the data folder
# ----------------------------------------------------------------------------------------------


def _key(x: float) -> float:
    """Grouping value of a configuration number (removes float noise)."""
    return float(round(float(x), 9))


@dataclass
class Runs:
    """The usable run files of a data folder, as tables (one row per run file)."""

    data_dir: str
    shear: Any  # pandas DataFrame
    compress: Any
    files: dict[str, Any]  # path -> RunFile
    skipped: list[str]


def load_runs(data_dir: str | os.PathLike) -> Runs:
    """Reads every complete run file under ``data_dir`` (recursively) with
    :func:`spherocyl.open` and tabulates it by its configuration.

    ``shear`` has one row per shear run: ``ar, mu, phi, rate, n, seed, file`` and the averaged
    results ``sigma, sigma_err, pressure, s2, s2_err, side, side_err, end, end_err, z``;
    ``compress`` one row per compression cycle: ``ar, mu, n, seed, file, phi_c``. Files that
    cannot be read, did not finish or come from another protocol (``pressure-shear``) are
    listed in ``skipped``. Raises
    :class:`FigureDataError` if the folder does not exist or holds no usable run file.
    """
    import pandas as pd

    from .io import open as open_run

    data_dir = os.fspath(data_dir)
    if not os.path.isdir(data_dir):
        raise FigureDataError(f"data folder `{data_dir}` does not exist")
    paths = []
    for root, _dirs, names in os.walk(data_dir):
        paths += [os.path.join(root, n) for n in names if n.endswith(".h5")]
    paths.sort()
    shear_rows, compress_rows, files, skipped = [], [], {}, []

    def mean_err(results: dict, name: str) -> tuple[float, float]:
        v = results.get(name)
        if isinstance(v, tuple):
            return float(v[0]), float(v[1])
        if isinstance(v, (int, float)):
            return float(v), math.nan
        return math.nan, math.nan

    for p in paths:
        try:
            run = open_run(p)
        except Exception:  # not a run file, or being written
            skipped.append(p)
            continue
        if not run.complete:
            skipped.append(p)
            continue
        c = run.config
        base = {
            "ar": _key(c["system"]["aspect_ratio"]),
            "mu": _key(c["dynamics"]["mu"]),
            "n": int(c["system"]["n"]),
            "seed": int(c["system"]["seed"]),
            "file": p,
        }
        files[p] = run
        if run.protocol == "shear":
            row = dict(base, phi=_key(c["system"]["phi"]), rate=_key(c["dynamics"]["shear_rate"]))
            r = run.results
            row["sigma"], row["sigma_err"] = mean_err(r, "shear_stress")
            row["pressure"], row["pressure_err"] = mean_err(r, "pressure")
            row["s2"], row["s2_err"] = mean_err(r, "s2")
            row["side"], row["side_err"] = mean_err(r, "side_contacts_per_particle")
            row["end"], row["end_err"] = mean_err(r, "end_contacts_per_particle")
            row["z"], row["z_err"] = mean_err(r, "coordination_number")
            shear_rows.append(row)
        elif run.protocol == "compress":
            pc = run.results.get("jamming_density", math.nan)
            if not isinstance(pc, float):
                pc = math.nan
            compress_rows.append(dict(base, phi_c=pc))
        else:  # pressure-shear and future protocols: not used by these figures
            skipped.append(p)
    if not files:
        what = "no .h5 files" if not paths else f"no complete run file among {len(paths)} .h5 files"
        raise FigureDataError(f"data folder `{data_dir}` holds {what} (run with --quick to make a quick data set)")
    shear_cols = ["ar", "mu", "phi", "rate", "n", "seed", "file", "sigma", "sigma_err", "pressure",
                  "pressure_err", "s2", "s2_err", "side", "side_err", "end", "end_err", "z", "z_err"]
    return Runs(
        data_dir,
        pd.DataFrame(shear_rows, columns=shear_cols),
        pd.DataFrame(compress_rows, columns=["ar", "mu", "n", "seed", "file", "phi_c"]),
        files,
        skipped,
    )


def restrict(runs: Runs, files: Iterable[str | os.PathLike]) -> Runs:
    """The runs of ``runs`` whose file is one of ``files`` (a figure drawn from exactly the runs
    of its own sweep). Raises :class:`FigureDataError` if none is left."""
    keep = {os.path.normpath(os.fspath(f)) for f in files}
    norm = {p: os.path.normpath(p) for p in runs.files}
    picked = {p: r for p, r in runs.files.items() if norm[p] in keep}
    if not picked:
        raise FigureDataError(f"none of the {len(keep)} requested run files is a complete run in `{runs.data_dir}`")

    def sel(df):
        return df[df["file"].map(lambda p: norm.get(p) in keep)].reset_index(drop=True)

    return Runs(runs.data_dir, sel(runs.shear), sel(runs.compress), picked, runs.skipped)


def _average(df, keys: Sequence[str], values: Sequence[str]):
    """Mean over the runs (seeds) of each group; errors combined as the error of the mean:
    ``sqrt(sum err^2) / k``, or the standard error of the seeds' scatter if that is larger."""
    import pandas as pd

    rows = []
    for k, g in df.groupby(list(keys), sort=True):
        k = k if isinstance(k, tuple) else (k,)
        row = dict(zip(keys, k))
        row["runs"] = len(g)
        row["files"] = list(g["file"])
        for v in values:
            x = g[v].to_numpy(float)
            e = g[f"{v}_err"].to_numpy(float) if f"{v}_err" in g else np.full(len(g), np.nan)
            row[v] = float(np.mean(x))
            err = float(np.sqrt(np.sum(e**2)) / len(g))
            if len(g) > 1:
                err = max(err, float(np.std(x, ddof=1) / np.sqrt(len(g))))
            row[f"{v}_err"] = err
        rows.append(row)
    return pd.DataFrame(rows)


def _shear(runs: Runs, what: str):
    if runs.shear.empty:
        raise FigureDataError(f"{what}: no complete shear runs in `{runs.data_dir}`")
    return runs.shear


def _pick(values: Iterable[float], wanted: float | None, what: str) -> tuple[float, str | None]:
    """The available value nearest to ``wanted`` (the largest if ``wanted`` is None), and a note
    when it is not ``wanted`` itself."""
    vals = sorted(set(float(v) for v in values))
    if not vals:
        raise FigureDataError(f"no runs with any {what}")
    if wanted is None:
        return vals[-1], None
    best = min(vals, key=lambda v: (abs(v - wanted), v))
    note = None if abs(best - wanted) < 1e-9 else f"no {what} = {wanted:g} runs; showing {what} = {best:g}"
    return best, note


# ----------------------------------------------------------------------------------------------
# drawing helpers
# ----------------------------------------------------------------------------------------------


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


# ----------------------------------------------------------------------------------------------
# the figures
# ----------------------------------------------------------------------------------------------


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
    from . import analysis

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


def _isotropic_s2(n: int, samples: int = 400, seed: int = 0) -> float:
    """Mean S2 of ``n`` independent random axes (the finite-size floor of the order parameter)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(samples, n, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    t = 1.5 * np.einsum("sni,snj->sij", u, u) / n - 0.5 * np.eye(3)
    return float(np.mean(np.linalg.eigvalsh(t)[:, -1]))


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
    from . import analysis

    h = run.results.get("beta_xy_histogram")
    c = run.results.get("beta_xy_bin_centres")
    if isinstance(h, np.ndarray) and isinstance(c, np.ndarray) and h.size == c.size and h.size > 2:
        return np.asarray(c, float), np.asarray(h, float)
    snap = run.snapshot(-1)
    hist = analysis.beta_xy_histogram(snap.axes)
    return hist.centres, hist.density


def _draw_beta_xy(runs: Runs, ar: float | None = 1.0, mu: float | None = 1.0, phi: float | None = None,
                  rate: float | None = None):
    from . import analysis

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


def _draw_r_con(runs: Runs, ar: float | None = 0.1):
    from . import analysis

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


def _draw_eta_sigma(runs: Runs, mu: float | None = 1.0, onset_window: int = 2):
    from . import analysis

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


def _cycle_bound(run) -> str:
    """For a cycle without a jamming density: whether phi_c lies below or above its range."""
    st = run.stages
    thr = float(run.config.get("compress", {}).get("jammed_pressure", 1e-6))
    if "pressure" in st and "compressing" in st and np.any(st["compressing"] > 0):
        top = int(np.flatnonzero(st["compressing"] > 0)[-1])
        if st["pressure"][top] <= thr:
            return "above"
    return "below"


def _draw_phi_c(runs: Runs):
    from . import analysis

    cp = runs.compress
    if cp.empty:
        raise FigureDataError(f"phi_c: no complete compression runs in `{runs.data_dir}`")
    fig, axes = _new_figure("phi_c", 2)
    ax_p, ax_j = axes[0]
    mus = sorted(set(cp["mu"]))
    ars = sorted(set(cp["ar"]))
    colors = {m: f"C{i}" for i, m in enumerate(mus)}
    # left: the cycles, pressure vs phi; one colour per (mu, AR), solid up and dashed down
    cycle_colors = {k: f"C{i % 10}" for i, k in enumerate(sorted(set(zip(cp["mu"], cp["ar"]))))}
    labelled = set()
    for row in cp.itertuples():
        run = runs.files[row.file]
        st = run.stages
        if "phi" not in st or "pressure" not in st:
            continue
        comp = st.get("compressing", np.ones_like(st["phi"])) > 0
        p = np.clip(st["pressure"], 1e-12, None)
        down = np.r_[np.flatnonzero(comp)[-1:], np.flatnonzero(~comp)]
        c = cycle_colors[(row.mu, row.ar)]
        label = None if (row.mu, row.ar) in labelled else f"$\\mu = {row.mu:g}$, AR = {row.ar:g}"
        labelled.add((row.mu, row.ar))
        (up_line,) = ax_p.plot(st["phi"][comp], p[comp], marker="^", ms=4, ls="-", color=c, label=label)
        up_line.set_gid("cycle")
        ax_p.plot(st["phi"][down], p[down], marker="v", ms=4, ls="--", color=c, mfc="none")
        # cross-check the engine's number with the analysis module's rule
        if math.isfinite(row.phi_c):
            est = analysis.jamming_density_from_compression(st["phi"], st["pressure"], comp,
                                                            float(run.config["compress"]["jammed_pressure"]))
            if math.isfinite(est) and abs(est - row.phi_c) > 1e-6:
                _note(ax_p, f"engine and analysis phi_c differ for mu={row.mu:g}, AR={row.ar:g}", "bottom")
    thr = float(runs.files[cp["file"].iloc[0]].config["compress"]["jammed_pressure"])
    ax_p.axhline(thr, color="0.5", lw=0.8, ls=":", label="jammed threshold")
    ax_p.set_yscale("log")
    ax_p.set_xlabel("volume fraction $\\phi$")
    ax_p.set_ylabel("pressure $p$")
    ax_p.set_title("compression ($\\blacktriangle$, solid), decompression ($\\triangledown$, dashed)",
                   fontsize=10)
    ax_p.legend(fontsize=7, loc="lower right")
    # right: phi_c vs AR
    bounds = []
    for m in mus:
        g = cp[cp["mu"] == m]
        xs, ys, es = [], [], []
        for a, ga in g.groupby("ar"):
            v = ga["phi_c"].to_numpy(float)
            ok = np.isfinite(v)
            if ok.any():
                xs.append(a)
                ys.append(float(np.mean(v[ok])))
                es.append(float(np.std(v[ok], ddof=1) / np.sqrt(ok.sum())) if ok.sum() > 1 else 0.0)
            else:
                run = runs.files[ga["file"].iloc[0]]
                side = _cycle_bound(run)
                ph = run.stages.get("phi", np.array([math.nan]))
                edge = float(np.nanmin(ph) if side == "below" else np.nanmax(ph))
                (b,) = ax_j.plot([a], [edge], marker="v" if side == "below" else "^", ms=9, mfc="none",
                                 color=colors[m], ls="none")
                b.set_gid("bound")
                bounds.append(f"$\\mu = {m:g}$, AR = {a:g}: $\\phi_c$ {side} {edge:g}")
        if xs:
            ax_j.errorbar(xs, ys, yerr=es, fmt="none", ecolor=colors[m], capsize=2)
            (line,) = ax_j.plot(xs, ys, marker="o", color=colors[m], label=f"$\\mu = {m:g}$")
            line.set_gid("curve")
    if bounds:
        ax_j.plot([], [], marker="v", mfc="none", color="0.4", ls="none", label="bound ($\\phi_c$ outside the cycle)")
        _note(ax_j, "no jamming density inside the cycle's range:\n" + "\n".join(bounds), "bottom")
    ax_j.set_xlabel("aspect ratio AR")
    ax_j.set_ylabel("jamming density $\\phi_c$")
    step = float(runs.files[cp["file"].iloc[0]].config["compress"]["phi_step"])
    ax_j.set_title(f"jamming density (decompression branch, $\\phi$ step {step:g})", fontsize=10)
    if len(ars) == 1:
        ax_j.set_xlim(ars[0] - 0.5, ars[0] + 0.5)
    ax_j.legend(fontsize=7, loc="upper left")
    fig.suptitle("Isotropic jamming from compression-decompression cycles", fontsize=11)
    return fig


def _draw_compress_cycle(runs: Runs, ar: float | None = 0.1, mu: float | None = 0.0):
    from . import analysis

    cp = runs.compress
    if cp.empty:
        raise FigureDataError(f"compress_cycle: no complete compression runs in `{runs.data_dir}`")
    a, ar_note = _pick(cp["ar"], ar, "AR")
    sub = cp[cp["ar"] == a]
    m, mu_note = _pick(sub["mu"], mu, "mu")
    row = sub[sub["mu"] == m].iloc[0]
    run = runs.files[row.file]
    st = run.stages
    comp = st["compressing"] > 0
    down = np.r_[np.flatnonzero(comp)[-1:], np.flatnonzero(~comp)]
    up = np.flatnonzero(comp)
    thr = float(run.config["compress"]["jammed_pressure"])
    fig, axes = _new_figure("compress_cycle", 2)
    ax_p, ax_z = axes[0]
    p = np.clip(st["pressure"], 1e-12, None)
    (l_up,) = ax_p.plot(st["phi"][up], p[up], marker="^", ls="-", color="C0", label="compression")
    l_up.set_gid("cycle")
    (l_dn,) = ax_p.plot(st["phi"][down], p[down], marker="v", ls="--", color="C3", mfc="none",
                        label="decompression")
    l_dn.set_gid("cycle")
    ax_p.axhline(thr, color="0.5", lw=0.8, ls=":", label="jammed threshold")
    pc = float(row.phi_c)
    for ax in (ax_p, ax_z):
        if math.isfinite(pc):
            v = ax.axvline(pc, color="k", lw=1, ls="-.", label=f"$\\phi_c = {pc:.4f}$" if ax is ax_p else None)
            v.set_gid("phi_c")
    ax_p.set_yscale("log")
    ax_p.set_xlabel("volume fraction $\\phi$")
    ax_p.set_ylabel("pressure $p$")
    ax_p.legend(fontsize=7, loc="lower right")
    if not math.isfinite(pc):
        _note(ax_p, f"no jamming density: $\\phi_c$ {_cycle_bound(run)} the cycle's range", "bottom")
    # right: contacts per particle on the decompression branch (and the compression one, faint)
    for idx, ls, alpha, tag in ((down, "-", 1.0, "decompression"), (up, ":", 0.5, "compression")):
        phi = st["phi"][idx]
        for name, color, what in (("end_contacts_per_particle", "C2", "end"),
                                  ("side_contacts_per_particle", "C1", "side")):
            (ln,) = ax_z.plot(phi, st[name][idx], marker="o", ms=3, ls=ls, color=color, alpha=alpha,
                              label=f"{what} contacts ({tag})")
            ln.set_gid("contacts")
    with np.errstate(all="ignore"):
        ratio = np.asarray(analysis.side_end_ratio(st["side_contacts_per_particle"][down],
                                                   st["end_contacts_per_particle"][down]), float)
    tw = ax_z.twinx()
    (lr,) = tw.plot(st["phi"][down], ratio, marker="s", ms=3, ls="-", color="C4", label="side / end")
    lr.set_gid("ratio")
    tw.set_ylabel("$R_{con}$ = side / end", color="C4")
    finite = ratio[np.isfinite(ratio)]
    tw.set_ylim(0, max(0.5, float(finite.max()) * 1.2) if finite.size else 1.0)
    ax_z.set_xlabel("volume fraction $\\phi$")
    ax_z.set_ylabel("contacts per particle")
    ax_z.set_ylim(bottom=0)
    ax_z.legend(fontsize=7, loc="upper left")
    tw.legend(fontsize=7, loc="lower right")
    step = float(run.config["compress"]["phi_step"])
    fig.suptitle(f"Isotropic compression-decompression, {_mu_label(m)}, AR = {a:g} "
                 f"(N = {int(row.n)}, $\\phi$ step {step:g})", fontsize=11)
    for note in (ar_note, mu_note):
        if note:
            _note(ax_p, note, "top")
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

    from . import analysis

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


_DRAW: dict[str, Callable[..., Any]] = {
    "flow_curves": _draw_flow_curves,
    "s2": _draw_s2,
    "beta_xy": _draw_beta_xy,
    "r_con": _draw_r_con,
    "eta_sigma": _draw_eta_sigma,
    "phi_c": _draw_phi_c,
    "compress_cycle": _draw_compress_cycle,
    "snapshot": _draw_snapshot,
}


def draw(name: str, data_dir: str | os.PathLike | Runs, **options: Any):
    """The :class:`matplotlib.figure.Figure` of figure ``name`` from the runs in ``data_dir``
    (a folder, or what :func:`load_runs` returned). ``options`` are those of the figure's
    function (``ar=``, ``mu=``, ...)."""
    _check_name(name, allow_all=False)
    runs = data_dir if isinstance(data_dir, Runs) else load_runs(data_dir)
    return _DRAW[name](runs, **options)


def make(name: str, data_dir: str | os.PathLike | Runs, out_dir: str | os.PathLike, **options: Any) -> list[str]:
    """Draws figure ``name`` and writes ``NAME.png`` and ``NAME.pdf`` into ``out_dir``; returns
    their paths."""
    fig = draw(name, data_dir, **options)
    return _save(fig, out_dir, name)


def flow_curves(data_dir, out_dir, *, ar: float | None = 1.0, mu: float | None = 1.0) -> list[str]:
    """Shear stress sigma vs strain rate, one curve per volume fraction: the frictional runs
    (friction coefficient nearest ``mu``) and the frictionless ones side by side, at the aspect
    ratio nearest ``ar``, with a Bagnold sigma ~ rate^2 guide; and the scaling plot of the
    frictionless curves, sigma |phi - phi_c|^-a against rate |phi - phi_c|^-b, with phi_c, a, b
    from :func:`spherocyl.analysis.fit_scaling_collapse` (it needs two curves on each side of
    phi_c; otherwise the panel says why it is empty). Returns the PNG and PDF paths."""
    return make("flow_curves", data_dir, out_dir, ar=ar, mu=mu)


def s2(data_dir, out_dir, *, ar: float | None = 1.0, mu: float | None = 1.0) -> list[str]:
    """Nematic order S2 (largest eigenvalue of the time-averaged order tensor) vs strain rate per
    volume fraction, frictional and frictionless panels, at the aspect ratio nearest ``ar``. The
    dashed line is the mean S2 of N random axes, the finite-size floor of S2."""
    return make("s2", data_dir, out_dir, ar=ar, mu=mu)


def beta_xy(data_dir, out_dir, *, ar: float | None = 1.0, mu: float | None = 1.0,
            phi: float | None = None, rate: float | None = None) -> list[str]:
    """P(beta_xy) for mu = 0 (top) and the friction nearest ``mu`` (bottom), at the aspect ratio
    nearest ``ar``, in the fluid regime (by default the lowest density and rate present), with
    its peak angle (:func:`spherocyl.analysis.beta_xy_peak`) and the isotropic level 1/180."""
    return make("beta_xy", data_dir, out_dir, ar=ar, mu=mu, phi=phi, rate=rate)


def r_con(data_dir, out_dir, *, ar: float | None = 0.1) -> list[str]:
    """R_con = side / end contacts per particle vs strain rate for every (mu, phi) at the aspect
    ratio nearest ``ar``, with the surface-area ratio AR as reference (the paper's explanation of
    the frictional value)."""
    return make("r_con", data_dir, out_dir, ar=ar)


def eta_sigma(data_dir, out_dir, *, mu: float | None = 1.0, onset_window: int = 2) -> list[str]:
    """Bagnold viscosity eta = sigma / rate^2 vs sigma for every (AR, phi) with the friction
    nearest ``mu``; stars mark the shear-thickening onset stress where
    :func:`spherocyl.analysis.thickening_onset_stress` finds one (local exponents between
    ``onset_window`` neighbouring rates: 2, the plain difference, suits grids of two or three
    rates per decade)."""
    return make("eta_sigma", data_dir, out_dir, mu=mu, onset_window=onset_window)


def phi_c(data_dir, out_dir) -> list[str]:
    """Jamming density phi_c vs AR per mu, from the compression runs' ``jamming_density`` (left:
    their pressure along the cycle). A cycle whose decompression never unjams (or that never
    jams) gives a bound, drawn as an open triangle at the end of its range."""
    return make("phi_c", data_dir, out_dir)


def compress_cycle(data_dir, out_dir, *, ar: float | None = 0.1, mu: float | None = 0.0) -> list[str]:
    """One compression-decompression cycle (aspect ratio nearest ``ar``, friction nearest
    ``mu``): pressure vs phi on both branches with the jamming density, and the end and side
    contacts per particle with their ratio along the decompression branch."""
    return make("compress_cycle", data_dir, out_dir, ar=ar, mu=mu)


def snapshot(data_dir, out_dir, *, mu: float | None = 1.0, rate: float | None = None) -> list[str]:
    """The last snapshot of one run per aspect ratio (up to three), friction nearest ``mu``, at
    the lowest rate (or ``rate``) and the density with the largest S2 there (the paper's choice):
    each spherocylinder is its spine projected on the xy plane, drawn as a line with round caps
    as wide as its diameter, coloured by s_i."""
    return make("snapshot", data_dir, out_dir, mu=mu, rate=rate)


# ----------------------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spherocyl.figures NAME --data DIR --out DIR [--quick]``; returns the exit
    status (0 done, 1 a run failed, 2 bad arguments or unusable data)."""
    parser = argparse.ArgumentParser(
        prog="python -m spherocyl.figures",
        description="Draw the paper's figures from a folder of spherocyl run files "
                    f"(names: {', '.join(FIGURES)}, or all).",
    )
    parser.add_argument("name", help="figure name, or `all`")
    parser.add_argument("--data", required=True, help="folder of run files (*.h5), searched recursively")
    parser.add_argument("--out", required=True, help="folder for NAME.png and NAME.pdf")
    parser.add_argument("--quick", action="store_true",
                        help="first run the figure's quick data set into --data (finished points are kept)")
    parser.add_argument("--workers", type=int, default=None, help="processes for --quick (default: all CPUs)")
    args = parser.parse_args(argv)
    prog = parser.prog

    def fail(msg: str, code: int = 2) -> int:
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return code

    if args.name not in FIGURES + ("all",):
        return fail(f"unknown figure `{args.name}` (known: {', '.join(FIGURES)}, all)")
    if args.workers is not None and args.workers < 1:
        return fail("--workers must be >= 1")
    try:
        if args.quick:
            make_quick_data(args.name, args.data, max_workers=args.workers, quiet=False)
        runs = load_runs(args.data)
    except SpherocylError as e:
        return fail(str(e), 2 if isinstance(e, InvalidParameterError) else 1)
    names = FIGURES if args.name == "all" else (args.name,)
    status = 0
    for n in names:
        try:
            paths = make(n, runs, args.out)
        except FigureDataError as e:
            print(f"{prog}: error: {n}: {e}", file=sys.stderr)
            status = 2
            continue
        print("\n".join(paths))
    return status


if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    sys.exit(main())
