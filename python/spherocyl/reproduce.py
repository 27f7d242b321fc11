"""The reproduction of the study: run the sweeps behind every figure, draw the figures, fit.

``python -m spherocyl.reproduce --budget standard --out DIR`` runs every point of the budget's
sweeps that is not finished yet (interrupted ones resume from their checkpoints, finished ones
are read back), then writes into ``DIR``:

=====================  =========================================================================
``runs/``              the run files (H5MD), one per point, shared between the figures
``figures/NAME.png``   each figure (and ``.pdf``)
``fits.json``          every fitted or measured number behind the report, with its error
``results.csv``        one row per run: every configuration key and every averaged result
``report.md``          the numbers of ``fits.json`` as tables, and the compute spent
=====================  =========================================================================

The sweeps are the TOML files of ``spherocyl/paper/<budget>/`` (in the source tree also
``examples/paper/``), one per figure, each runnable on its own with ``spherocyl sweep FILE
--out-dir DIR/runs``. A point that two figures share (the S2 curves are the flow-curve runs) is
run once. Budgets:

``quick``     N = 100-120, strains of 0.2: a smoke test of the chain (about a minute on 2 cores)
``standard``  N = 1000, strain 0.5 + 1.5, rates 3e-4 to 3e-2, a few volume fractions per curve
``full``      the paper's ranges: rates 5e-5 to 5e-2, dense phi grids, strain 2 + 5, two seeds
              (for a GPU or a Dask cluster: ``--scheduler ADDRESS``)

``--plan`` prints the points and their cost in particle-steps without running anything.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Callable, Iterable

import numpy as np

from . import _toml
from .errors import InvalidParameterError, SpherocylError

__all__ = ["BUDGETS", "FIGURE_OPTIONS", "Point", "main", "plan", "reproduce", "sweep_files"]

BUDGETS = ("quick", "standard", "full")

#: Rates per slope of the thickening onset (:func:`spherocyl.analysis.thickening_onset_stress`):
#: the budgets have two or three rates per decade, so neighbouring rates.
ONSET_WINDOW = 2

#: Figure name -> the options :func:`spherocyl.figures.make` draws it with.
FIGURE_OPTIONS: dict[str, dict[str, Any]] = {
    "flow_curves": {"ar": 1.0, "mu": 1.0},
    "s2": {"ar": 1.0, "mu": 1.0},
    "beta_xy": {"ar": 1.0, "mu": 1.0},
    "r_con": {"ar": 0.1},
    "eta_sigma": {"mu": 1.0, "onset_window": ONSET_WINDOW},
    "phi_c": {},
    "compress_cycle": {"ar": 0.1, "mu": 0.0},
    "snapshot": {"mu": 1.0},
}


@dataclass
class Point:
    """One run of the reproduction: its file, protocol, configuration and cost, and the figures
    that use it."""

    path: str
    protocol: str
    config_toml: str
    particle_steps: float
    exact: bool
    figures: list[str] = field(default_factory=list)


def sweep_files(budget: str, sweeps_dir: str | os.PathLike | None = None) -> dict[str, str]:
    """Figure name -> sweep file of ``budget`` (from ``sweeps_dir`` if given, else the
    package's ``paper/<budget>/``). Raises InvalidParameterError for an unknown budget or a
    missing file."""
    from .figures import FIGURES

    if budget not in BUDGETS:
        raise InvalidParameterError(f"budget `{budget}` is not one of {', '.join(BUDGETS)}")
    if sweeps_dir is None:
        base = str(resources.files("spherocyl") / "paper" / budget)
    else:
        base = os.path.join(os.fspath(sweeps_dir), budget)
    out = {}
    for name in FIGURES:
        path = os.path.join(base, f"{name}.toml")
        if not os.path.isfile(path):
            raise InvalidParameterError(f"budget `{budget}`: no sweep file for figure `{name}` ({path})")
        out[name] = path
    return out


def plan(budget: str, out_dir: str | os.PathLike, *, sweeps_dir: str | os.PathLike | None = None,
         figures: Iterable[str] | None = None) -> dict[str, Point]:
    """The points of the budget's sweeps (those of ``figures`` if given), by run file path under
    ``out_dir/runs``, in sweep order. Raises InvalidParameterError when two sweeps give one
    file two configurations."""
    from .sweep import config_difference, file_points

    files = sweep_files(budget, sweeps_dir)
    wanted = list(files) if figures is None else list(figures)
    for name in wanted:
        if name not in files:
            raise InvalidParameterError(f"unknown figure `{name}` (known: {', '.join(files)})")
    runs_dir = os.path.join(os.fspath(out_dir), "runs")
    points: dict[str, Point] = {}
    for name in wanted:
        protocol, pts = file_points(files[name], runs_dir)
        for path, text, cost, exact in pts:
            p = points.get(path)
            if p is None:
                points[path] = Point(path, protocol, text, cost, exact, [name])
                continue
            differs = config_difference(p.protocol, _toml.loads(p.config_toml), protocol, text)
            if differs:
                raise InvalidParameterError(
                    f"{path} has two configurations, in the sweeps of {p.figures[0]} and {name} ({differs})"
                )
            p.figures.append(name)
    return points


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_points(points: dict[str, Point], executor: cf.Executor, *, log: Callable[[str], None] = print) -> list[dict]:
    """Runs (or resumes, or reads back) every point on ``executor``, the costliest first so
    that the workers finish together; returns the sweep rows (``file``, ``status``, results)."""
    from .sweep import _point_of, run_point

    order = sorted(points.values(), key=lambda p: -p.particle_steps)
    futures = {executor.submit(run_point, p.protocol, p.config_toml, p.path, _point_of(p.config_toml)): p
               for p in order}
    rows, done, t0 = [], 0, time.perf_counter()
    for f in cf.as_completed(futures):
        p = futures[f]
        try:
            row = f.result()
        except Exception as e:  # a worker that died (killed, out of memory): report, go on
            row = {"file": p.path, "status": f"failed: worker error: {e!r}"}
        rows.append(row)
        done += 1
        log(f"[{done}/{len(order)} {time.perf_counter() - t0:7.0f} s] {os.path.basename(p.path)}: {row['status']}")
    return rows


# ----------------------------------------------------------------------------------------------
# fits: every number of the report
# ----------------------------------------------------------------------------------------------


def _num(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _val(value: Any, error: Any = None, **extra: Any) -> dict[str, Any]:
    d: dict[str, Any] = {"value": _num(value)}
    if error is not None:
        d["error"] = _num(error)
    d.update(extra)
    return d


def _fail(reason: str, optional: bool = False) -> dict[str, Any]:
    """A number that could not be had. ``optional``: a detection whose absence is an answer
    (no thickening onset on a curve that does not thicken), not a failed fit."""
    d: dict[str, Any] = {"value": None, "reason": reason}
    if optional:
        d["optional"] = True
    return d


def _onset(rate, sigma) -> dict[str, Any]:
    """The thickening onset stress of one flow curve, or why there is none."""
    from . import analysis

    s0 = analysis.thickening_onset_stress(rate, sigma, window=ONSET_WINDOW)
    if math.isfinite(s0):
        return _val(s0)
    e = analysis.local_exponent(rate, sigma, window=ONSET_WINDOW).exponent
    thr = analysis.BAGNOLD_EXPONENT + 0.1
    if e.size and e[0] > thr:
        why = f"local exponent {e[0]:.2f} > {thr:g} already at the lowest rates: the onset lies below the data"
    else:
        top = f"{np.max(e):.2f}" if e.size else "undefined"
        why = f"no thickening: the local exponent (at most {top}) never rises above {thr:g}"
    return _fail(why, optional=True)


def _curves(df, keys: list[str]):
    for k, g in df.groupby(keys):
        yield (k if isinstance(k, tuple) else (k,)), g.sort_values("rate")


def _fit_flow_curves(runs) -> dict[str, Any]:
    from . import analysis
    from .figures import _average

    out: dict[str, Any] = {}
    df = runs.shear
    fr = _average(df[df["mu"] > 0], ["mu", "phi", "rate"], ["sigma", "pressure"])
    hb_sy, hb_phi, hb_err = [], [], []
    for (mu, phi), g in _curves(fr, ["mu", "phi"]):
        tag = f"mu{mu:g}_phi{phi:g}"
        rate, sig, err = g["rate"].to_numpy(float), g["sigma"].to_numpy(float), g["sigma_err"].to_numpy(float)
        le = analysis.local_exponent(rate, sig, window=2)
        out[f"{tag}.exponent_lowest_rate"] = _val(le.exponent[0] if le.exponent.size else math.nan,
                                                  note="d ln sigma / d ln rate between the two lowest rates")
        out[f"{tag}.exponent_max"] = _val(np.max(le.exponent) if le.exponent.size else math.nan,
                                          note="largest local exponent (> 2: shear thickening)")
        out[f"{tag}.onset_stress"] = _onset(rate, sig)
        try:
            with np.errstate(all="ignore"):
                e = np.where(np.isfinite(err) & (err > 0), err, 0.05 * sig)
                hb = analysis.fit_herschel_bulkley(rate, sig, e)
            out[f"{tag}.hb_sigma_y"] = _val(hb.sigma_y, hb.sigma_y_err)
            out[f"{tag}.hb_exponent"] = _val(hb.exponent, hb.exponent_err)
            if hb.sigma_y > 2 * hb.sigma_y_err:  # a yield stress, not a fit at its bound 0
                hb_sy.append(hb.sigma_y)
                hb_err.append(hb.sigma_y_err)
                hb_phi.append(phi)
        except Exception as ex:  # a curve the HB law does not fit
            out[f"{tag}.hb_sigma_y"] = _fail(f"Herschel-Bulkley fit failed: {ex}")
    # the onset stress relative to the yield stress of the densest frictional curve
    if hb_sy:
        k = int(np.argmax(hb_phi))
        onsets = [v["value"] for key, v in out.items() if key.endswith(".onset_stress") and v["value"]]
        if onsets:
            out["onset_over_yield"] = _val(min(onsets) / hb_sy[k],
                                           note=f"smallest onset stress / sigma_y at phi = {hb_phi[k]:g}")
        else:
            out["onset_over_yield"] = _fail("no flow curve with a thickening onset", optional=True)
        try:
            jf = analysis.jamming_density_from_flow_curves(hb_phi, hb_sy, hb_err)
            out["frictional_phi_c_from_yield_stress"] = _val(jf.phi_c, jf.phi_c_err, exponent=_num(jf.exponent))
        except Exception as ex:
            out["frictional_phi_c_from_yield_stress"] = _fail(str(ex), optional=True)
    f0 = _average(df[df["mu"] == 0], ["phi", "rate"], ["sigma"])
    for (phi,), g in _curves(f0, ["phi"]):
        le = analysis.local_exponent(g["rate"].to_numpy(float), g["sigma"].to_numpy(float), window=2)
        if le.exponent.size:
            out[f"mu0_phi{phi:g}.exponent_max"] = _val(np.max(le.exponent),
                                                       note="largest local exponent (> 2: shear thickening)")
    try:
        e = f0["sigma_err"].to_numpy(float)
        s = f0["sigma"].to_numpy(float)
        e = np.where(np.isfinite(e) & (e > 0), e, 0.05 * s)
        fit = analysis.fit_scaling_collapse(f0["phi"], f0["rate"], s, sigma_err=e)
        out["collapse_phi_c"] = _val(fit.phi_c, fit.phi_c_err)
        out["collapse_a"] = _val(fit.a, fit.a_err)
        out["collapse_b"] = _val(fit.b, fit.b_err)
        out["collapse_hb_exponent_a_over_b"] = _val(fit.hb_exponent)
        out["collapse_viscosity_exponent_a_minus_2b"] = _val(fit.a - 2 * fit.b)
    except Exception as ex:
        out["collapse_phi_c"] = _fail(f"scaling collapse failed: {ex}")
    return out


def _fit_s2(runs) -> dict[str, Any]:
    from .figures import _average

    out: dict[str, Any] = {}
    df = _average(runs.shear, ["mu", "phi", "rate"], ["s2"])
    for (mu, phi), g in _curves(df, ["mu", "phi"]):
        lo, hi = g.iloc[0], g.iloc[-1]
        out[f"mu{mu:g}_phi{phi:g}.s2_lowest_rate"] = _val(lo["s2"], lo["s2_err"], rate=float(lo["rate"]))
        out[f"mu{mu:g}_phi{phi:g}.s2_highest_rate"] = _val(hi["s2"], hi["s2_err"], rate=float(hi["rate"]))
    return out


def _fit_beta_xy(runs) -> dict[str, Any]:
    from . import analysis
    from .figures import _histogram_of

    out: dict[str, Any] = {}
    df = runs.shear
    for mu, sub in df.groupby("mu"):
        phi = sub["phi"].min()
        sub = sub[sub["phi"] == phi]
        rate = sub["rate"].min()
        sub = sub[sub["rate"] == rate]
        hists = [_histogram_of(runs.files[f]) for f in sub["file"]]
        c = hists[0][0]
        d = np.mean([h for _, h in hists], axis=0)
        peak = analysis.beta_xy_peak(c, d)
        tag = f"mu{mu:g}"
        out[f"{tag}.peak_angle_deg"] = _val(peak, phi=float(phi), rate=float(rate))
        out[f"{tag}.peak_over_isotropic"] = _val(float(np.max(d)) * 180.0,
                                                 note="largest P(beta_xy) per degree times 180")
    return out


def _fit_r_con(runs) -> dict[str, Any]:
    from .figures import _average

    out: dict[str, Any] = {}
    df = _average(runs.shear, ["mu", "phi", "rate"], ["side", "end"])
    for (mu, phi), g in _curves(df, ["mu", "phi"]):
        tag = f"mu{mu:g}_phi{phi:g}"
        for label, row in (("lowest_rate", g.iloc[0]), ("highest_rate", g.iloc[-1])):
            side, end = float(row["side"]), float(row["end"])
            r = side / end if end > 0 else math.nan
            rerr = r * math.hypot(row["side_err"] / side, row["end_err"] / end) if side > 0 and end > 0 else None
            out[f"{tag}.r_con_{label}"] = _val(r, rerr, rate=float(row["rate"]))
            out[f"{tag}.side_fraction_{label}"] = _val(side / (side + end) if side + end > 0 else math.nan,
                                                       rate=float(row["rate"]))
    return out


def select_matched_viscosity(runs, reference_ar: float = 1.0) -> tuple[list[str], dict[str, Any]]:
    """For the viscosity figure: per aspect ratio, the volume fraction whose low-rate viscosity
    ``eta_0 = sigma / rate^2`` at the lowest rate is nearest (in ln) to the reference curve's
    (the aspect ratio nearest ``reference_ar``, its lowest volume fraction). Returns the files
    of the chosen curves and the choice, per AR."""
    from .figures import _average

    df = _average(runs.shear, ["ar", "phi", "rate"], ["sigma"])
    lowest = df.sort_values("rate").groupby(["ar", "phi"]).first().reset_index()
    lowest["eta0"] = lowest["sigma"] / lowest["rate"] ** 2
    ars = sorted(set(lowest["ar"]))
    ref_ar = min(ars, key=lambda a: abs(a - reference_ar))
    ref = lowest[lowest["ar"] == ref_ar].sort_values("phi").iloc[0]
    target = math.log(ref["eta0"])
    chosen: dict[str, Any] = {}
    keep = []
    for a in ars:
        g = lowest[(lowest["ar"] == a) & (lowest["eta0"] > 0)]
        if a == ref_ar:
            best = ref
        else:
            best = g.iloc[int(np.argmin(np.abs(np.log(g["eta0"].to_numpy(float)) - target)))]
        chosen[f"ar{a:g}.phi"] = _val(best["phi"])
        chosen[f"ar{a:g}.eta0"] = _val(best["eta0"], rate=float(best["rate"]))
        keep += list(runs.shear[(runs.shear["ar"] == a) & (runs.shear["phi"] == best["phi"])]["file"])
    return keep, chosen


def _fit_eta_sigma(runs) -> dict[str, Any]:
    from . import analysis
    from .figures import _average

    out: dict[str, Any] = {}
    df = _average(runs.shear, ["ar", "phi", "rate"], ["sigma"])
    for (ar, phi), g in _curves(df, ["ar", "phi"]):
        rate, sig = g["rate"].to_numpy(float), g["sigma"].to_numpy(float)
        eta = sig / rate**2
        tag = f"ar{ar:g}_phi{phi:g}"
        out[f"{tag}.onset_stress"] = _onset(rate, sig)
        out[f"{tag}.eta_max_over_eta0"] = _val(float(np.max(eta) / eta[0]),
                                               note="largest Bagnold viscosity / the lowest-rate one")
    return out


def _fit_phi_c(runs) -> dict[str, Any]:
    from .figures import _cycle_bound

    out: dict[str, Any] = {}
    for row in runs.compress.sort_values(["mu", "ar"]).itertuples():
        key = f"mu{row.mu:g}_ar{row.ar:g}.phi_c"
        run = runs.files[row.file]
        step = float(run.config["compress"]["phi_step"])
        if math.isfinite(row.phi_c):
            out[key] = _val(row.phi_c, step / 2, note="error: half the phi step")
        else:
            out[key] = _fail(f"phi_c {_cycle_bound(run)} the cycle's range")
    return out


def _branches(st) -> tuple[np.ndarray, np.ndarray]:
    """Stage indices of the compression branch (increasing phi) and of the decompression
    branch starting at the top stage (decreasing phi), as the engine and the figures count them."""
    comp = st["compressing"] > 0
    up = np.flatnonzero(comp)
    return up, np.r_[up[-1:], np.flatnonzero(~comp)]


def _fit_compress_cycle(runs) -> dict[str, Any]:
    from .figures import _cycle_bound

    out: dict[str, Any] = {}
    for row in runs.compress.itertuples():
        run = runs.files[row.file]
        st = run.stages
        thr = float(run.config["compress"]["jammed_pressure"])
        tag = f"mu{row.mu:g}_ar{row.ar:g}"
        step = float(run.config["compress"]["phi_step"])
        if math.isfinite(row.phi_c):
            out[f"{tag}.phi_c"] = _val(row.phi_c, step / 2, note="error: half the phi step")
        else:
            out[f"{tag}.phi_c"] = _fail(f"phi_c {_cycle_bound(run)} the cycle's range")
        up, down = _branches(st)
        jammed = st["pressure"][down] > thr
        if not jammed[0]:
            out[f"{tag}.end_contacts_at_jamming"] = _fail("the top of the cycle is not jammed")
            continue
        # the last jammed stage before the first unjammed one on the way down
        first_free = int(np.argmin(jammed)) if not jammed.all() else jammed.size
        k = down[first_free - 1]
        end, side = float(st["end_contacts_per_particle"][k]), float(st["side_contacts_per_particle"][k])
        out[f"{tag}.end_contacts_at_jamming"] = _val(end, phi=float(st["phi"][k]))
        out[f"{tag}.side_contacts_at_jamming"] = _val(side, phi=float(st["phi"][k]))
        kept = down[:first_free]
        ratios = st["side_contacts_per_particle"][kept] / st["end_contacts_per_particle"][kept]
        out[f"{tag}.side_end_ratio_jammed"] = _val(float(np.mean(ratios)),
                                                   float(np.std(ratios, ddof=1)) if ratios.size > 1 else None,
                                                   note="mean over the jammed decompression stages (error: their spread)")
        out[f"{tag}.z_no_rattlers_at_jamming"] = _val(st["coordination_number_no_rattlers"][k], phi=float(st["phi"][k]))
        # the compression branch jams earlier (each stage relaxes for a bounded time)
        jam_up = st["pressure"][up] > thr
        if jam_up.any():
            k = up[int(np.argmax(jam_up))]
            out[f"{tag}.compression_jams_at"] = _val(st["phi"][k], note="first compression stage above the jammed pressure")
            out[f"{tag}.end_contacts_compression_jam"] = _val(st["end_contacts_per_particle"][k], phi=float(st["phi"][k]))
            out[f"{tag}.side_contacts_compression_jam"] = _val(st["side_contacts_per_particle"][k], phi=float(st["phi"][k]))
    return out


def _fit_snapshot(runs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for row in runs.shear.sort_values("ar").itertuples():
        out[f"ar{row.ar:g}_phi{row.phi:g}_rate{row.rate:g}.s2"] = _val(row.s2, row.s2_err)
    return out


_FITS: dict[str, Callable[[Any], dict[str, Any]]] = {
    "flow_curves": _fit_flow_curves,
    "s2": _fit_s2,
    "beta_xy": _fit_beta_xy,
    "r_con": _fit_r_con,
    "eta_sigma": _fit_eta_sigma,
    "phi_c": _fit_phi_c,
    "compress_cycle": _fit_compress_cycle,
    "snapshot": _fit_snapshot,
}


# ----------------------------------------------------------------------------------------------
# tables
# ----------------------------------------------------------------------------------------------


def results_table(points: dict[str, Point], path: str) -> dict[str, float]:
    """Writes ``results.csv`` (one row per run: protocol, file, figures, every configuration key
    as ``table.key``, every scalar result as ``name`` and ``name_error``); returns the compute
    totals of the finished runs (particle-steps done, their run time in single-thread seconds)."""
    from .io import open as open_run

    rows, config_keys, result_keys = [], [], []
    totals = {"runs": 0.0, "particle_steps": 0.0, "particle_steps_exact": 1.0, "wall_seconds": 0.0}
    for p in points.values():
        row: dict[str, Any] = {"file": os.path.basename(p.path), "protocol": p.protocol,
                               "figures": " ".join(p.figures)}
        try:
            run = open_run(p.path)
        except Exception as e:
            row["status"] = f"unreadable: {e}"
            rows.append(row)
            continue
        row["status"] = "complete" if run.complete else "incomplete"
        for table, values in run.config.items():
            if table == "output":
                continue
            for k, v in values.items():
                name = f"{table}.{k}"
                row[name] = v
                if name not in config_keys:
                    config_keys.append(name)
        for k, v in run.results.items():
            if isinstance(v, tuple):
                row[k], row[f"{k}_error"] = v
                names = [k, f"{k}_error"]
            elif isinstance(v, (int, float)):
                row[k] = v
                names = [k]
            else:  # histograms and other arrays stay in the run file
                continue
            for n in names:
                if n not in result_keys:
                    result_keys.append(n)
        if run.complete:
            totals["runs"] += 1
            steps, wall = run.results.get("steps"), run.results.get("wall_seconds")
            if isinstance(steps, (int, float)):  # steps done, times particles
                totals["particle_steps"] += float(steps) * int(run.config["system"]["n"])
            else:
                totals["particle_steps"] += p.particle_steps
                if not p.exact:
                    totals["particle_steps_exact"] = 0.0
            if isinstance(wall, (int, float)):
                totals["wall_seconds"] += float(wall)
        rows.append(row)
    head = ["file", "protocol", "figures", "status"] + config_keys + result_keys
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=head, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return totals


def _fmt(v: dict[str, Any]) -> str:
    if v.get("value") is None:
        return f"— ({v.get('reason', 'not available')})"
    x = v["value"]
    e = v.get("error")
    s = f"{x:.4g}"
    if e is not None:
        s += f" ± {e:.2g}"
    extra = [f"{k} {v[k]:g}" for k in ("phi", "rate") if isinstance(v.get(k), (int, float))]
    if extra:
        s += f" ({', '.join(extra)})"
    return s


def write_report(path: str, budget: str, fits: dict[str, Any], figures: dict[str, list[str]],
                 totals: dict[str, float], failed: list[str]) -> None:
    """``report.md``: every number of ``fits.json`` by figure, the figure files, the compute."""
    lines = [f"# Reproduction, budget `{budget}`", ""]
    steps = totals["particle_steps"]
    bound = "" if totals["particle_steps_exact"] else " (compression cycles counted at most)"
    lines += [f"Runs: {int(totals['runs'])}, {steps:.3e} particle-steps{bound}; their wall times add up "
              f"to {totals['wall_seconds'] / 3600:.2f} h (one thread each; more than the elapsed time "
              "when runs share cores).", ""]
    if failed:
        lines += ["Failed points:", ""] + [f"- {f}" for f in failed] + [""]
    for name, vals in fits.items():
        lines += [f"## {name}", ""]
        for p in figures.get(name, []):
            if p.endswith(".png"):
                lines.append(f"![{name}](figures/{os.path.basename(p)})")
        lines += ["", "| quantity | value |", "|---|---|"]
        for k, v in vals.items():
            lines.append(f"| `{k}` | {_fmt(v)} |")
        lines.append("")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines))


# ----------------------------------------------------------------------------------------------
# the whole chain
# ----------------------------------------------------------------------------------------------


def reproduce(
    budget: str,
    out_dir: str | os.PathLike,
    *,
    executor: cf.Executor | None = None,
    max_workers: int | None = None,
    run: bool = True,
    figures: Iterable[str] | None = None,
    sweeps_dir: str | os.PathLike | None = None,
    log: Callable[[str], None] = print,
    backend: str = "cpu",
    precision: str = "f64",
) -> dict[str, Any]:
    """Runs the missing points of ``budget`` (unless ``run`` is False), draws the figures and
    writes ``fits.json``, ``results.csv`` and ``report.md`` into ``out_dir``. Returns a dict:
    ``figures`` (name -> files), ``fits``, ``failed`` (points that failed), ``totals``.
    A figure whose data is missing is reported in ``failed`` and the others are still drawn.
    ``backend="gpu"`` runs every shear point as one batched GPU ensemble in this process (in
    ``precision``); the other protocols still run on ``executor``."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg"):
        matplotlib.use("Agg")
    from . import figures as fg

    out_dir = os.fspath(out_dir)
    points = plan(budget, out_dir, sweeps_dir=sweeps_dir, figures=figures)
    os.makedirs(os.path.join(out_dir, "runs"), exist_ok=True)
    failed: list[str] = []
    if backend not in ("cpu", "gpu"):
        raise InvalidParameterError(f"`backend` = {backend!r}: allowed: \"cpu\", \"gpu\"")
    if run:
        rows = []
        todo = points
        if backend == "gpu":
            from .sweep import _point_of, _run_batched

            batched = {k: p for k, p in points.items() if p.protocol == "shear"}
            todo = {k: p for k, p in points.items() if k not in batched}
            if batched:
                log(f"{len(batched)} shear points as one GPU batch ({precision})")
                jobs = [(p.protocol, p.config_toml, p.path, _point_of(p.config_toml)) for p in batched.values()]
                rows += _run_batched("shear", jobs, precision)
        if todo:
            own = executor is None
            ex = executor or cf.ProcessPoolExecutor(max_workers=max_workers or _default_workers())
            try:
                rows += run_points(todo, ex, log=log)
            finally:
                if own:
                    ex.shutdown()
        failed += [f"{os.path.basename(r['file'])}: {r['status']}" for r in rows
                   if "fail" in str(r["status"]) or "unreadable" in str(r["status"])]
    all_runs = fg.load_runs(os.path.join(out_dir, "runs"))
    fig_dir = os.path.join(out_dir, "figures")
    drawn: dict[str, list[str]] = {}
    fits: dict[str, Any] = {}
    names = list(dict.fromkeys(n for p in points.values() for n in p.figures))
    complete = {os.path.normpath(p) for p in all_runs.files}
    for name in names:
        files = [p.path for p in points.values() if name in p.figures]
        missing = [f for f in files if os.path.normpath(f) not in complete]
        if missing:
            failed.append(f"figure {name}: {len(missing)} of {len(files)} runs missing or incomplete, drawn "
                          f"without them: {', '.join(os.path.basename(f) for f in missing[:5])}"
                          + (" ..." if len(missing) > 5 else ""))
        try:
            runs = fg.restrict(all_runs, files)
            if name == "eta_sigma":
                keep, chosen = select_matched_viscosity(runs)
                runs = fg.restrict(runs, keep)
            drawn[name] = fg.make(name, runs, fig_dir, **FIGURE_OPTIONS[name])
            fits[name] = _FITS[name](runs)
            if name == "eta_sigma":
                fits[name] = {**chosen, **fits[name]}
        except Exception as e:  # one figure's failure must not lose the others' numbers
            failed.append(f"figure {name}: {type(e).__name__}: {e}")
            log(f"figure {name}: {type(e).__name__}: {e}")
    with open(os.path.join(out_dir, "fits.json"), "w", encoding="utf-8") as f:
        json.dump({"budget": budget, "fits": fits}, f, indent=1)
    totals = results_table(points, os.path.join(out_dir, "results.csv"))
    write_report(os.path.join(out_dir, "report.md"), budget, fits, drawn, totals, failed)
    return {"figures": drawn, "fits": fits, "failed": failed, "totals": totals}


def main(argv: list[str] | None = None) -> int:
    """``python -m spherocyl.reproduce --budget B --out DIR``; returns the exit status (0 done,
    1 a point or a figure failed, 2 bad arguments)."""
    from .figures import FIGURES

    ap = argparse.ArgumentParser(prog="python -m spherocyl.reproduce",
                                 description="Run the paper's sweeps, draw its figures, fit its numbers.")
    ap.add_argument("--budget", choices=BUDGETS, default="quick", help="size of the sweeps (default quick)")
    ap.add_argument("--out", required=True, help="output folder (runs/, figures/, fits.json, results.csv, report.md)")
    ap.add_argument("--workers", type=int, default=None, help="local processes (default: every CPU)")
    ap.add_argument("--scheduler", default=None,
                    help="address of a Dask scheduler to run the points on (needs `pip install spherocyl[dask]`)")
    ap.add_argument("--figure", action="append", choices=FIGURES, help="only this figure (repeatable)")
    ap.add_argument("--no-run", action="store_true", help="draw and fit from the runs already there")
    ap.add_argument("--plan", action="store_true", help="list the points and their cost, run nothing")
    ap.add_argument("--sweeps", default=None, help="folder with <budget>/<figure>.toml (default: the package's)")
    ap.add_argument("--backend", choices=("cpu", "gpu"), default="cpu",
                    help="gpu: every shear point in one batched GPU ensemble (default cpu)")
    ap.add_argument("--precision", choices=("f64", "f32"), default="f64", help="of the GPU backend")
    a = ap.parse_args(argv)
    prog = ap.prog
    if a.workers is not None and a.workers < 1:
        print(f"{prog}: error: --workers must be >= 1", file=sys.stderr)
        return 2
    try:
        if a.plan:
            points = plan(a.budget, a.out, sweeps_dir=a.sweeps, figures=a.figure)
            total, bound = 0.0, False
            for p in points.values():
                done = _state(p)
                print(f"{p.path}  {p.particle_steps:.3e}{'' if p.exact else ' at most'}  [{' '.join(p.figures)}]{done}")
                total += p.particle_steps
                bound |= not p.exact
            print(f"{len(points)} points, {total:.3e} particle-steps{' at most' if bound else ''}")
            return 0
        executor = None
        client = None
        if a.scheduler:
            try:
                from distributed import Client
            except ImportError:
                print(f"{prog}: error: --scheduler needs dask.distributed (pip install 'spherocyl[dask]')",
                      file=sys.stderr)
                return 2
            client = Client(a.scheduler)
            executor = client.get_executor()
        try:
            res = reproduce(a.budget, a.out, executor=executor, max_workers=a.workers, run=not a.no_run,
                            figures=a.figure, sweeps_dir=a.sweeps,
                            log=lambda m: print(m, file=sys.stderr, flush=True),
                            backend=a.backend, precision=a.precision)
        finally:
            if client is not None:
                client.close()
    except InvalidParameterError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except SpherocylError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 1
    for paths in res["figures"].values():
        print("\n".join(paths))
    print(os.path.join(a.out, "report.md"))
    if res["failed"]:
        print(f"{prog}: {len(res['failed'])} failure(s):\n  " + "\n  ".join(res["failed"]), file=sys.stderr)
        return 1
    return 0


def _state(p: Point) -> str:
    """What ``--plan`` says of a point's existing file: done, refused (another configuration)
    or nothing (to run, or to resume)."""
    from .io import open as open_run
    from .sweep import config_difference

    if not os.path.exists(p.path):
        return ""
    try:
        run = open_run(p.path)
    except Exception:
        return ""
    differs = config_difference(run.protocol, run.config, p.protocol, p.config_toml)
    if differs:
        return f" (refused: another configuration, {differs})"
    return " (done)" if run.complete else ""


if __name__ == "__main__":
    sys.exit(main())
