"""The points of a budget: its sweep files (one per figure), the run files they expand to
(a point two figures share is one run), and running them on an executor."""

from __future__ import annotations

import concurrent.futures as cf
import os
import time
from dataclasses import dataclass, field
from importlib import resources
from typing import Callable, Iterable

from .. import _toml
from ..errors import InvalidParameterError
from ..figures.drawing import FIGURES

BUDGETS = ("quick", "standard", "targeted", "full")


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
    from ..sweep import config_difference, file_points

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
            differs = config_difference(p.protocol, p.config_toml, protocol, text)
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
    from ..sweep import run_point

    order = sorted(points.values(), key=lambda p: -p.particle_steps)
    futures = {executor.submit(run_point, p.protocol, p.config_toml): p for p in order}
    rows, done, t0 = [], 0, time.perf_counter()
    for f in cf.as_completed(futures):
        p = futures[f]
        try:
            row = {"file": p.path, "status": f.result()}
        except Exception as e:  # a worker that died (killed, out of memory): report, go on
            row = {"file": p.path, "status": f"failed: worker error: {e!r}"}
        rows.append(row)
        done += 1
        log(f"[{done}/{len(order)} {time.perf_counter() - t0:7.0f} s] {os.path.basename(p.path)}: {row['status']}")
    return rows


def _state(p: Point) -> str:
    """What ``--plan`` says of a point's existing file: done, refused (another configuration)
    or nothing (to run, or to resume)."""
    from ..io import open as open_run
    from ..sweep import config_difference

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
