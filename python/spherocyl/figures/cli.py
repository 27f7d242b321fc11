"""The command line, ``python -m spherocyl.figures NAME --data DIR --out DIR [--quick]``."""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from ..errors import InvalidParameterError, SpherocylError
from .api import make
from .data import FigureDataError, load_runs
from .drawing import FIGURES
from .quick import make_quick_data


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
                        help="first run the figure's quick sweep (spherocyl/paper/quick/NAME.toml) into --data "
                             "(finished points are kept)")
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
