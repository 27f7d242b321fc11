"""The quick data: for each figure, its sweep file of the quick budget,
``spherocyl/paper/quick/NAME.toml`` (the sweeps of ``python -m spherocyl.reproduce --budget
quick``), run into a data folder by :func:`spherocyl.sweep.sweep_file`."""

from __future__ import annotations

import concurrent.futures as cf
import os
import sys
import time

from ..errors import SimulationError
from .drawing import FIGURES, _check_name


def quick_datasets(name: str) -> dict[str, str]:
    """The quick data of figure ``name`` (or of ``all`` figures): figure name -> its sweep file
    ``spherocyl/paper/quick/NAME.toml``, in the order of :data:`FIGURES`."""
    from ..reproduce.points import sweep_files

    _check_name(name)
    files = sweep_files("quick")
    return {n: files[n] for n in (FIGURES if name == "all" else (name,))}


def _chains(sweeps: dict[str, str], data_dir: str) -> list[list[str]]:
    """The figures of ``sweeps`` in groups whose sweep files share run files (a group runs its
    files one after the other, so that a shared point runs once), the costliest group first."""
    from ..sweep import file_points

    files, cost = {}, {}
    for fig, path in sweeps.items():
        _, pts = file_points(path, data_dir)
        files[fig] = {os.path.normpath(p[0]) for p in pts}
        cost[fig] = sum(p[2] for p in pts)
    chains: list[list[str]] = []
    for fig in sweeps:
        joined = [c for c in chains if any(files[fig] & files[g] for g in c)]
        chains = [c for c in chains if c not in joined] + [sorted(sum(joined, []) + [fig], key=FIGURES.index)]
    return sorted(chains, key=lambda c: -sum(cost[f] for f in c))


def make_quick_data(
    name: str, data_dir: str | os.PathLike, *, max_workers: int | None = None, quiet: bool = True
):
    """Runs the quick data of figure ``name`` (or of ``all`` figures) into ``data_dir``: each of
    its sweep files (:func:`quick_datasets`) through :func:`spherocyl.sweep.sweep_file` with
    ``data_dir`` as the sweep's ``out_dir``, so its run files are those of the quick budget of
    ``python -m spherocyl.reproduce``.

    Points already there are read back instead of rerun (a second call costs a second or two).
    Sweep files that share points (the S2 curves are the flow-curve runs) run one after the
    other, so that a shared point runs once and is read back by the next; the others run side
    by side, all on one process pool of ``max_workers`` workers (default: the usable CPUs).
    Returns the sweep tables one after the other (a pandas DataFrame, one row per point of each
    sweep file, with a ``dataset`` column: the figure the sweep file is named after); raises
    :class:`~spherocyl.errors.SimulationError` if a point failed or was interrupted.
    """
    import pandas as pd

    from ..sweep import process_pool, sweep_file

    data_dir = os.fspath(data_dir)
    sweeps = quick_datasets(name)
    os.makedirs(data_dir, exist_ok=True)
    chains = _chains(sweeps, data_dir)
    if max_workers is None:
        try:
            max_workers = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            max_workers = os.cpu_count() or 1
    t0 = time.perf_counter()

    def run_chain(chain: list[str]):
        tables = []
        for fig in chain:
            table = sweep_file(sweeps[fig], out_dir=data_dir, executor=pool)
            table.insert(0, "dataset", fig)
            tables.append((fig, table))
        return tables

    # One pool for all the sweeps, which run side by side (one thread each) so that the short
    # shear runs fill the gaps left by the long compression cycles. Every worker is started
    # first, from this thread alone.
    with process_pool(max_workers) as pool:
        list(pool.map(time.sleep, [0.05] * max_workers))
        with cf.ThreadPoolExecutor(max_workers=len(chains)) as threads:
            tables = sorted((t for ts in threads.map(run_chain, chains) for t in ts),
                            key=lambda ft: FIGURES.index(ft[0]))
    table = pd.concat([t for _, t in tables], ignore_index=True)
    status = table["status"].astype(str)
    failed = table[status.str.contains("fail|unreadable|interrupted")]
    if not quiet:
        print(f"quick data for {name}: {table['file'].nunique()} points ({', '.join(sweeps)}) in "
              f"{time.perf_counter() - t0:.1f} s, {int((status == 'ran').sum())} run",
              file=sys.stderr)
    if len(failed):
        rows = "; ".join(f"{r.file}: {r.status}" for r in failed.itertuples())
        raise SimulationError(f"{len(failed)} quick point(s) failed: {rows}")
    return table
