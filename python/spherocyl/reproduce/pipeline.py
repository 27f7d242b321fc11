"""The whole chain: run the missing points, draw the figures, fit, write the table and the report."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
from typing import Any, Callable, Iterable

from ..errors import InvalidParameterError
from ..sweep import process_pool
from .fits import _FITS, ONSET_WINDOW, select_matched_viscosity
from .points import _default_workers, plan, run_points
from .report import results_table, write_report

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
    from .. import figures as fg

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
            from .. import _core

            batched = {k: p for k, p in points.items() if p.protocol == "shear"}
            todo = {k: p for k, p in points.items() if k not in batched}
            if batched:
                log(f"{len(batched)} shear points as one GPU batch ({precision})")
                statuses = _core.run_batch("shear", [p.config_toml for p in batched.values()], precision, True)
                rows += [{"file": p.path, "status": s} for p, s in zip(batched.values(), statuses)]
        if todo:
            own = executor is None
            ex = executor or process_pool(max_workers or _default_workers())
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
