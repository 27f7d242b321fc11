"""Sweeps over any ``concurrent.futures.Executor``: a local process pool by default, or a Dask
cluster (``distributed.Client(...).get_executor()``, also through dask-jobqueue on Slurm) with
no change to the code.

>>> table = spherocyl.sweep({"mu": [0.0, 1.0], "phi": [0.55, 0.58]}, out_dir="flow")  # doctest: +SKIP

Everything but the choice of executor is the engine's, the same as ``spherocyl sweep``: the
expansion of the grid into points, each point's run file name, the rule that refuses a file
holding another run, each point's run (finished points read back, interrupted ones resumed
from their checkpoints), and the summary table. A sweep started here and one started from the
command line over the same grid therefore share their finished points. The result is a pandas
DataFrame with the columns of ``summary.csv`` (which is written too): ``file``, the swept
values (``aspect_ratio``, ``mu``, ``phi``, ``shear_rate``, ``seed``, then any other varied key
by its dotted name), ``status`` and the results (``<name>`` and ``<name>_error``).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import threading
import time
from typing import Any, Iterable

from . import _core, _toml
from .errors import InvalidParameterError
from .runs import SHORTCUTS, build_config

#: The keys a sweep lists by name, as (summary column, configuration key, file-name tag).
SWEPT = tuple(tuple(s) for s in _core.schema()["swept"])


def _dotted(name: str) -> str:
    """The configuration key (``table.key``) of a grid name (a shortcut or ``table__key``)."""
    if name in SHORTCUTS:
        return ".".join(SHORTCUTS[name])
    if "__" in name:
        return name.replace("__", ".", 1)
    raise InvalidParameterError(
        f"unknown sweep key `{name}`: use a shortcut ({', '.join(SHORTCUTS)}) or table__key"
    )


def sweep_text(
    grid: dict[str, Iterable[Any]],
    *,
    base: dict[str, Any] | None = None,
    protocol: str = "shear",
    out_dir: str | os.PathLike = "sweep",
    **keys: Any,
) -> str:
    """The sweep file (TOML, as read by ``spherocyl sweep``) of ``grid`` over the configuration
    ``base`` and ``keys`` (as in :func:`spherocyl.shear`): the five keys the engine sweeps by
    name become its lists, any other key a ``vary`` list."""
    config = build_config(base, **keys)
    config.pop("output", None)
    spec: dict[str, Any] = {"protocol": protocol, "out_dir": os.fspath(out_dir)}
    vary: dict[str, list] = {}
    named = {key: column for column, key, _ in SWEPT}
    for name, values in grid.items():
        key = _dotted(name)
        values = list(values)
        if key.startswith("output."):
            raise InvalidParameterError(f"sweep key `{name}`: the sweep sets each point's output.* itself")
        if key in named:
            spec[named[key]] = values
        else:
            vary[key] = values
    if vary:
        spec["vary"] = vary
    return _toml.dumps({**config, "sweep": spec})


def points(grid: dict[str, Iterable[Any]], **options: Any) -> list[dict[str, Any]]:
    """The swept values of each point of ``grid`` (options as for :func:`sweep_text`), in the
    engine's order: the five named keys (the last fastest), then the others."""
    _, pts = _core.sweep_points(sweep_text(grid, **options), "sweep grid")
    return [values for *_, values in pts]


#: Set in a worker of :func:`process_pool` once the process that made the pool has gone.
_ORPHANED = threading.Event()

#: Seconds between a pool worker's checks that the process that made the pool is still there.
PARENT_POLL_SECONDS = 1.0

#: Seconds an orphaned worker is given to checkpoint its interrupted point before it ends.
ORPHAN_GRACE_SECONDS = 120.0


def _watch_parent(parent: int) -> None:
    """Initializer of :func:`process_pool`'s workers: a daemon thread that, once the process
    ``parent`` is gone (killed, say, by SIGTERM, which a pool does not forward), interrupts the
    point in progress as Ctrl-C would (the engine checkpoints it, so the next sweep resumes it)
    and makes :func:`run_point` end the worker instead of starting a queued point. Without it
    an orphaned worker runs its points on, holding their files against the next sweep."""

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_SECONDS)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                _ORPHANED.set()
                os.kill(os.getpid(), signal.SIGINT)
                # the interrupted run checkpoints within a chunk of steps; a worker still here
                # long after (stuck on its dead parent's queues) ends (checkpoints are atomic)
                time.sleep(ORPHAN_GRACE_SECONDS)
                os._exit(1)
            except PermissionError:  # alive, someone else's (pid reused): keep watching
                pass

    threading.Thread(target=watch, name="spherocyl-parent-watch", daemon=True).start()


def run_point(protocol: str, config_toml: str, path: str | None = None, point: Any = None) -> str:
    """Runs (or resumes, or reads back) one point in a worker; returns its status ("ran",
    "resumed", "skipped", "interrupted" or "failed: <reason>"). ``path`` and ``point`` are not
    needed (the configuration names the file) and are accepted for older callers. In a worker
    of :func:`process_pool` whose sweep has gone, it ends the worker instead."""
    if _ORPHANED.is_set():
        os._exit(1)
    return _core.run_point(protocol, config_toml)


def config_difference(stored_protocol: str, stored: dict[str, Any] | str, protocol: str, config_toml: str) -> str:
    """Why a run file's stored protocol and configuration are not the ones a point asks for
    (the first differing key), or "" when they are (``output.*`` is not compared): the engine's
    rule."""
    text = stored if isinstance(stored, str) else _toml.dumps(stored)
    return _core.config_difference(stored_protocol, text, protocol, config_toml)


def file_points(path: str | os.PathLike, out_dir: str | os.PathLike | None = None):
    """The points of a sweep file (the TOML read by ``spherocyl sweep``): its protocol name and
    a list of ``(run file path, configuration TOML, particle-steps, exact)`` (the cost is an
    upper bound, ``exact`` False, for compression cycles)."""
    protocol, pts = _read_points(path, out_dir)
    return protocol, [p[:4] for p in pts]


def process_pool(max_workers: int | None = None) -> cf.ProcessPoolExecutor:
    """The default pool of the sweeps: its workers start from a fresh process
    (multiprocessing's ``forkserver`` where the platform has it, else ``spawn``), never as forks
    of this one. A worker forked from a process that has run the engine would inherit its thread
    pool without the threads and wait for them forever. As with any such pool, a script that
    sweeps needs the ``if __name__ == "__main__":`` guard; notebooks and ``python -c`` do not.
    Each worker watches the process that made the pool: when that one is killed, its workers
    checkpoint the point in progress and end (:func:`_watch_parent`)."""
    import multiprocessing as mp

    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    return cf.ProcessPoolExecutor(max_workers=max_workers, mp_context=mp.get_context(method),
                                  initializer=_watch_parent, initargs=(os.getpid(),))


def _read_points(path: str | os.PathLike, out_dir: str | os.PathLike | None):
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise InvalidParameterError(f"cannot read the sweep file `{path}`: {e}") from e
    return _core.sweep_points(text, path, None if out_dir is None else os.fspath(out_dir))


def _run(protocol: str, pts: list, executor: cf.Executor | None, max_workers: int | None,
         backend: str, precision: str):
    """Runs the points ``(path, config TOML, cost, exact, values)``; returns the summary table
    (also written as ``summary.csv`` beside the run files)."""
    import pandas as pd

    if pts:
        os.makedirs(os.path.dirname(pts[0][0]) or ".", exist_ok=True)
    texts = [p[1] for p in pts]
    if backend == "gpu":
        statuses = _core.run_batch(protocol, texts, precision, True)
    elif backend == "cpu":
        own = executor is None
        ex = executor or process_pool(max_workers)
        try:
            futures = [ex.submit(run_point, protocol, t) for t in texts]
            statuses = [f.result() for f in futures]
        finally:
            if own:
                ex.shutdown()
    else:
        raise InvalidParameterError(f"`backend` = {backend!r}: allowed: \"cpu\", \"gpu\"")
    swept = {column for column, _, _ in SWEPT}
    vary = [k for k in (pts[0][4] if pts else {}) if k not in swept]
    csv = os.path.join(os.path.dirname(pts[0][0]) or ".", "summary.csv") if pts else None
    columns, rows = _core.summary_table(list(zip(texts, statuses)), vary, csv)
    return pd.DataFrame(rows, columns=columns)


def sweep(
    grid: dict[str, Iterable[Any]],
    *,
    base: dict[str, Any] | None = None,
    protocol: str = "shear",
    out_dir: str | os.PathLike = "sweep",
    executor: cf.Executor | None = None,
    max_workers: int | None = None,
    backend: str = "cpu",
    precision: str = "f64",
    **keys: Any,
):
    """Runs every point of ``grid`` on ``executor`` (default: :func:`process_pool` of
    ``max_workers``) and returns the summary table as a pandas DataFrame, one row per point, in
    the engine's order (the five named keys, the last fastest, then any other).

    ``grid`` maps keys (shortcuts such as ``mu``, ``phi``, ``rate``, ``ar``, or ``table__key``)
    to lists; ``base`` and ``keys`` give the configuration shared by every point (as in
    :func:`spherocyl.shear`). Each run uses one thread. With ``backend="gpu"`` the shear points
    run as batched ensembles on the GPU in this process (``precision`` "f64" or "f32";
    ``executor`` is not used), each with its own run file.
    """
    text = sweep_text(grid, base=base, protocol=protocol, out_dir=out_dir, **keys)
    protocol, pts = _core.sweep_points(text, "sweep grid")
    return _run(protocol, pts, executor, max_workers, backend, precision)


def sweep_file(
    path: str | os.PathLike,
    *,
    out_dir: str | os.PathLike | None = None,
    executor: cf.Executor | None = None,
    max_workers: int | None = None,
    backend: str = "cpu",
    precision: str = "f64",
):
    """Runs a sweep file as :func:`sweep` runs a grid: every point on ``executor`` (default: a
    process pool of ``max_workers``), finished points read back, interrupted ones resumed.
    ``out_dir`` replaces the file's ``sweep.out_dir``. Returns the summary table.
    ``backend="gpu"`` runs the points as batched GPU ensembles (see :func:`sweep`)."""
    protocol, pts = _read_points(path, out_dir)
    return _run(protocol, pts, executor, max_workers, backend, precision)
