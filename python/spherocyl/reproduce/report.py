"""The results table (one row per run) and the report (every number, the figures, the compute)."""

from __future__ import annotations

import csv
import os
from typing import Any

from .points import Point


def results_table(points: dict[str, Point], path: str) -> dict[str, float]:
    """Writes ``results.csv`` (one row per run: protocol, file, figures, every configuration key
    as ``table.key``, every scalar result as ``name`` and ``name_error``); returns the compute
    totals of the finished runs (particle-steps done, their run time in single-thread seconds)."""
    from ..io import open as open_run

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
