"""The jamming figures: the jamming density of compression-decompression cycles against the
aspect ratio, and one cycle's pressure and contacts."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import analysis
from .data import FigureDataError, Runs, _average, _pick, main_n, sigma_errors
from .drawing import _mu_label, _new_figure, _note


def _cycle_bound(run) -> str:
    """For a cycle without a jamming density: whether phi_c lies below or above its range."""
    st = run.stages
    thr = float(run.config.get("compress", {}).get("jammed_pressure", 1e-6))
    if "pressure" in st and "compressing" in st and np.any(st["compressing"] > 0):
        top = int(np.flatnonzero(st["compressing"] > 0)[-1])
        if st["pressure"][top] <= thr:
            return "above"
    return "below"


@dataclass
class ShearedJamming:
    """The jamming density of one (AR, mu) from its flow curves (the runs' seeds averaged).

    ``sigma_y``: volume fraction -> (Herschel-Bulkley yield stress, error) of each curve with at
    least 3 rates. ``yield_fit``: :func:`spherocyl.analysis.jamming_density_from_flow_curves`
    over the curves whose yield stress is above twice its error (the exponent free with 3 or
    more such curves, else fixed to 1), or the reason it could not be made. ``collapse``: for
    ``mu = 0``, :func:`spherocyl.analysis.fit_scaling_collapse` of the curves, or the reason.
    """

    ar: float
    mu: float
    n: int
    sigma_y: dict[float, tuple[float, float]]
    yield_fit: Any
    collapse: Any

    @property
    def phi_c(self) -> tuple[float, float, str] | None:
        """The preferred estimate ``(phi_c, error, method)``: the collapse without friction
        (both branches constrain it), else where the yield stress vanishes; None if neither."""
        for fit, how in ((self.collapse, "collapse"), (self.yield_fit, "yield stress")):
            if not isinstance(fit, str) and fit is not None and math.isfinite(fit.phi_c):
                return float(fit.phi_c), float(fit.phi_c_err), how
        return None


def collapse_of(avg):
    """:func:`spherocyl.analysis.fit_scaling_collapse` of averaged frictionless flow curves
    (columns ``phi, rate, sigma, sigma_err``), weighted by :func:`sigma_errors`."""
    return analysis.fit_scaling_collapse(avg["phi"], avg["rate"], avg["sigma"].to_numpy(float),
                                         sigma_err=sigma_errors(avg))


def sheared_jamming(shear, *, ar: float, mu: float, n: int | None = None) -> ShearedJamming:
    """:class:`ShearedJamming` of the shear runs of ``shear`` (a ``Runs.shear`` table) at this
    AR, mu and N (default: the most common N of those runs)."""
    sub = shear[(shear["ar"] == ar) & (shear["mu"] == mu)]
    if sub.empty:
        raise FigureDataError(f"no shear runs at AR = {ar:g}, mu = {mu:g}")
    if n is None:
        n = main_n(sub)
    sub = sub[sub["n"] == n]
    avg = _average(sub, ["phi", "rate"], ["sigma"])
    sy: dict[float, tuple[float, float]] = {}
    for phi, g in avg.groupby("phi"):
        g = g.sort_values("rate")
        if len(g) < 3:
            continue
        try:
            hb = analysis.fit_herschel_bulkley(g["rate"].to_numpy(float), g["sigma"].to_numpy(float),
                                               sigma_errors(g))
        except Exception:  # a curve the law does not fit: no yield stress from it
            continue
        sy[float(phi)] = (float(hb.sigma_y), float(hb.sigma_y_err))
    jammed = {p: v for p, v in sy.items() if v[0] > 2 * v[1]}
    yield_fit: Any
    try:
        ph = sorted(jammed)
        args = ([p for p in sorted(sy)], [sy[p][0] if p in jammed else 0.0 for p in sorted(sy)],
                [max(sy[p][1], 1e-300) for p in sorted(sy)])
        if len(ph) >= 3:
            yield_fit = analysis.jamming_density_from_flow_curves(*args)
        elif len(ph) == 2:
            yield_fit = analysis.jamming_density_from_flow_curves(*args, exponent=1.0)
        else:
            yield_fit = f"{len(ph)} curve(s) with a yield stress above twice its error (2 needed)"
        if not isinstance(yield_fit, str):
            # the fit bounds phi_c between the highest unjammed phi below the jammed ones (or 0)
            # and the lowest jammed one: an estimate at a bound is no estimate
            below = [p for p in sy if p < ph[0] and p not in jammed]
            lo, hi = (max(below) if below else 0.0), ph[0]
            span = max(ph) - lo if below else max(ph) - ph[0]
            if min(yield_fit.phi_c - lo, hi - yield_fit.phi_c) < 1e-6 or not yield_fit.phi_c_err < span:
                yield_fit = (f"phi_c at the bound of the fit ({yield_fit.phi_c:.4f} in [{lo:g}, {hi:g}], "
                             f"error {yield_fit.phi_c_err:.2g}): the curves do not fix it")
    except Exception as ex:
        yield_fit = f"yield-stress fit failed: {ex}"
    collapse: Any = None
    if mu == 0:
        try:
            collapse = collapse_of(avg)
        except Exception as ex:
            collapse = f"scaling collapse failed: {ex}"
    return ShearedJamming(float(ar), float(mu), int(n), sy, yield_fit, collapse)


def _draw_sheared_phi_c(runs: Runs, ax_y, ax_j, colors: dict[float, str]) -> None:
    """The jamming density under shear: the yield stress of each flow curve against phi on
    ``ax_y`` (one colour per (mu, AR)), and phi_c(AR) per mu on ``ax_j`` (filled squares)."""
    sh = runs.shear
    pairs = sorted(set(zip(sh["mu"], sh["ar"])))
    per_mu: dict[float, list[tuple[float, float, float]]] = {}
    for i, (m, a) in enumerate(pairs):
        sj = sheared_jamming(sh, ar=a, mu=m)
        c = f"C{i % 10}"
        if sj.sigma_y:
            ph = np.array(sorted(sj.sigma_y))
            sy = np.array([sj.sigma_y[p][0] for p in ph])
            se = np.array([sj.sigma_y[p][1] for p in ph])
            ok = sy > 2 * se
            if ok.any():
                ax_y.errorbar(ph[ok], sy[ok], yerr=se[ok], marker="s", ms=4, ls="-", color=c, capsize=2,
                              label=f"$\\mu = {m:g}$, AR = {a:g}").lines[0].set_gid("sigma_y")
        best = sj.phi_c
        if best is not None:
            per_mu.setdefault(m, []).append((a, best[0], best[1]))
    for m, pts in per_mu.items():
        pts.sort()
        x, y, e = (np.array(v) for v in zip(*pts))
        color = colors.get(m, "k")
        ax_j.errorbar(x, y, yerr=e, fmt="none", ecolor=color, capsize=2)
        (line,) = ax_j.plot(x, y, marker="s", ms=7, ls="-", color=color, label=f"$\\mu = {m:g}$ under shear")
        line.set_gid("sheared")
    ax_y.set_yscale("log")
    ax_y.set_xlabel("volume fraction $\\phi$")
    ax_y.set_ylabel("yield stress $\\sigma_y$ (Herschel-Bulkley)")
    ax_y.set_title("under shear: the yield stress of each flow curve", fontsize=10)
    if ax_y.get_legend_handles_labels()[0]:
        ax_y.legend(fontsize=7, loc="lower right")
    else:
        _note(ax_y, "no flow curve with a yield stress above twice its error")


def _draw_phi_c(runs: Runs):
    cp = runs.compress
    if cp.empty and not runs.shear.empty:  # jamming under shear only
        fig, axes = _new_figure("phi_c", 2)
        ax_y, ax_j = axes[0]
        mus = sorted(set(runs.shear["mu"]))
        _draw_sheared_phi_c(runs, ax_y, ax_j, {m: f"C{i}" for i, m in enumerate(mus)})
        ax_j.set_xlabel("aspect ratio AR")
        ax_j.set_ylabel("jamming density $\\phi_c$")
        ax_j.set_title("jamming density under shear (collapse without friction, else $\\sigma_y \\to 0$)",
                       fontsize=9)
        if ax_j.get_legend_handles_labels()[0]:
            ax_j.legend(fontsize=7, loc="upper left")
        else:
            _note(ax_j, "no (AR, mu) with a jamming density from its flow curves")
        fig.suptitle("Jamming under shear from the flow curves", fontsize=11)
        return fig
    if cp.empty:
        raise FigureDataError(f"phi_c: no complete compression or shear runs in `{runs.data_dir}`")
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
        # the stored number against the engine's rule applied to the stored stages: a file whose
        # results and stages disagree is flagged
        if math.isfinite(row.phi_c):
            est = analysis.jamming_density_from_compression(st["phi"], st["pressure"], comp,
                                                            float(run.config["compress"]["jammed_pressure"]))
            if math.isfinite(est) and abs(est - row.phi_c) > 1e-6:
                _note(ax_p, f"stored phi_c and that of the stored stages differ for mu={row.mu:g}, "
                            f"AR={row.ar:g}", "bottom")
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
