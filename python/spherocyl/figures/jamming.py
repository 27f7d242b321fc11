"""The jamming figures: the jamming density of compression-decompression cycles against the
aspect ratio, and one cycle's pressure and contacts."""

from __future__ import annotations

import math

import numpy as np

from .. import analysis
from .data import FigureDataError, Runs, _pick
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


def _draw_phi_c(runs: Runs):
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
