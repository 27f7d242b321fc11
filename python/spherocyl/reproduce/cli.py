"""The command line, ``python -m spherocyl.reproduce --budget B --out DIR``."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import InvalidParameterError, SpherocylError
from ..figures.drawing import FIGURES
from .pipeline import reproduce
from .points import BUDGETS, _state, plan


def main(argv: list[str] | None = None) -> int:
    """``python -m spherocyl.reproduce --budget B --out DIR``; returns the exit status (0 done,
    1 a point or a figure failed, 2 bad arguments)."""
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
