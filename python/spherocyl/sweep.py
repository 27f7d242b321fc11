"""Sweeps over any ``concurrent.futures.Executor``: a local process pool by default, or a Dask
cluster (``distributed.Client(...).get_executor()``, also through dask-jobqueue on Slurm) with
no change to the code.

>>> table = spherocyl.sweep({"mu": [0.0, 1.0], "phi": [0.55, 0.58]}, out_dir="flow")  # doctest: +SKIP

Each point is one run file in ``out_dir``; finished points are read back instead of rerun,
interrupted ones resume from their checkpoints. The result is a pandas DataFrame with one row
per point: its parameters, file, status and averaged results (``<name>`` and ``<name>_error``).
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import os
from typing import Any, Iterable

from . import _core, _toml
from .io import open as open_run
from .runs import build_config

RESULT_COLUMNS = (
    "shear_stress",
    "pressure",
    "s2",
    "coordination_number",
    "side_contacts_per_particle",
    "end_contacts_per_particle",
    "side_end_ratio",
    "sliding_fraction",
    "volume_fraction",
    "first_normal_stress_difference",
    "bagnold_viscosity",
    "jamming_density",
    "particle_steps_per_second",
)


def points(grid: dict[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """The Cartesian product of ``grid`` (names as in :func:`spherocyl.runs.build_config`), in a
    fixed order (the last name fastest)."""
    names = list(grid)
    values = [list(grid[n]) for n in names]
    for n, v in zip(names, values):
        if not v:
            from .errors import InvalidParameterError

            raise InvalidParameterError(f"sweep list `{n}` is empty")
    return [dict(zip(names, combo)) for combo in itertools.product(*values)]


def _name(protocol: str, point: dict[str, Any]) -> str:
    parts = [protocol] + [f"{k.replace('__', '.')}{v}" for k, v in point.items()]
    return "_".join(parts).replace(os.sep, "-") + ".h5"


def _row(path: str, point: dict[str, Any], status: str) -> dict[str, Any]:
    row: dict[str, Any] = dict(point)
    row["file"] = path
    row["status"] = status
    try:
        run = open_run(path)
    except Exception as e:  # the file of a failed point may not exist
        row["status"] = f"{status}; unreadable: {e}"
        return row
    for name in RESULT_COLUMNS:
        v = run.results.get(name)
        if isinstance(v, tuple):
            row[name], row[f"{name}_error"] = v
        elif isinstance(v, float):
            row[name] = v
    return row


def config_difference(stored_protocol: str, stored: dict[str, Any], protocol: str, config_toml: str) -> str:
    """Why a run file's stored protocol and configuration are not the ones a point asks for
    (the first differing key), or "" when they are (``output.*`` is not compared)."""
    if stored_protocol.replace("_", "-") != protocol.replace("_", "-"):
        return f"a {stored_protocol} run, not {protocol}"
    wanted = _toml.loads(config_toml)
    try:  # the stored text with the engine's defaults filled in (a file of an older version)
        stored = _toml.loads(_core.check_config(stored_protocol, _toml.dumps(stored)))
    except Exception as e:
        return f"its stored configuration is not valid now: {e}"
    for table in sorted(set(stored) | set(wanted)):
        if table == "output":
            continue
        a, b = stored.get(table, {}), wanted.get(table, {})
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                return f"{table}.{key} = {a.get(key)!r} there, {b.get(key)!r} here"
    return ""


def run_point(protocol: str, config_toml: str, path: str, point: dict[str, Any]) -> dict[str, Any]:
    """Runs (or resumes, or reads back) one point; returns its table row. Runs in a worker."""
    from . import _core as core

    try:
        run = open_run(path) if os.path.exists(path) else None
        if run is not None:
            differs = config_difference(run.protocol, run.config, protocol, config_toml)
            if differs:
                return _row(path, point, f"failed: {path} was run with another configuration ({differs}); "
                                         "remove it or use another out_dir")
        if run is not None and run.complete:
            return _row(path, point, "skipped")
        if os.path.exists(path + ".checkpoint"):
            core.resume(path, True)
            return _row(path, point, "resumed")
        core.run_protocol(protocol, config_toml, True)
        return _row(path, point, "ran")
    except Exception as e:  # report the failure in the table, keep the others going
        return _row(path, point, f"failed: {e}")


def _run_batched(protocol: str, jobs: list[tuple[str, str, str, dict[str, Any]]], precision: str):
    """The jobs ``(protocol, config TOML, path, point)`` as one batched GPU ensemble; rows."""
    if protocol != "shear":
        from .errors import InvalidParameterError

        raise InvalidParameterError(
            f"`backend` = \"gpu\" runs `shear` sweeps; a `{protocol}` sweep changes the box and runs on the CPU"
        )
    rows: list[dict[str, Any] | None] = [None] * len(jobs)
    todo = []
    for k, (proto, text, path, point) in enumerate(jobs):
        if os.path.exists(path):
            try:
                run = open_run(path)
                differs = config_difference(run.protocol, run.config, proto, text)
            except Exception:  # an unreadable file is restarted, as on the CPU
                differs = ""
            if differs:
                rows[k] = _row(path, point, f"failed: {path} was run with another configuration "
                                            f"({differs}); remove it or use another out_dir")
                continue
        todo.append(k)
    statuses = _core.run_batch([jobs[k][1] for k in todo], precision, True)
    for k, status in zip(todo, statuses):
        rows[k] = _row(jobs[k][2], jobs[k][3], status)
    return rows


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
    """Runs every point of ``grid`` on ``executor`` (default: a process pool of
    ``max_workers``) and returns a pandas DataFrame, one row per point, in grid order.

    ``base`` and ``keys`` give the configuration shared by every point (as in
    :func:`spherocyl.shear`); each point's own values override it. Each run uses one thread.
    With ``backend="gpu"`` the points run as one batched ensemble on the GPU in this process
    (``precision`` "f64" or "f32"; ``executor`` is not used), each with its own run file.
    """
    import pandas as pd

    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    jobs = []
    for point in points(grid):
        path = os.path.join(out_dir, _name(protocol, point))
        c = build_config(base, **{**keys, **point, "out": path, "threads": 1})
        text = _core.check_config(protocol, _toml.dumps(c))
        jobs.append((protocol, text, path, point))
    if backend == "gpu":
        return pd.DataFrame(_run_batched(protocol, jobs, precision))
    if backend != "cpu":
        from .errors import InvalidParameterError

        raise InvalidParameterError(f"`backend` = {backend!r}: allowed: \"cpu\", \"gpu\"")
    own = executor is None
    ex = executor or cf.ProcessPoolExecutor(max_workers=max_workers)
    try:
        futures = [ex.submit(run_point, *job) for job in jobs]
        rows = [f.result() for f in futures]
    finally:
        if own:
            ex.shutdown()
    return pd.DataFrame(rows)


def file_points(path: str | os.PathLike, out_dir: str | os.PathLike | None = None):
    """The points of a sweep file (the TOML read by ``spherocyl sweep``): its protocol name and
    a list of ``(run file path, configuration TOML, particle-steps, exact)`` (the cost is an
    upper bound, ``exact`` False, for compression cycles). The expansion (``[[sweep.grid]]`` parts
    included) and the file names are the engine's, so a sweep started from the command line
    and one started here share their finished points."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        from .errors import InvalidParameterError

        raise InvalidParameterError(f"cannot read the sweep file `{path}`: {e}") from e
    return _core.sweep_points(text, path, None if out_dir is None else os.fspath(out_dir))


def _point_of(config_toml: str) -> dict[str, Any]:
    c = _toml.loads(config_toml)
    return {
        "aspect_ratio": c["system"]["aspect_ratio"],
        "mu": c["dynamics"]["mu"],
        "phi": c["system"]["phi"],
        "shear_rate": c["dynamics"]["shear_rate"],
        "seed": c["system"]["seed"],
    }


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
    ``out_dir`` replaces the file's ``sweep.out_dir``. Returns the table (one row per point).
    ``backend="gpu"`` runs the points as one batched GPU ensemble (see :func:`sweep`)."""
    import pandas as pd

    protocol, pts = file_points(path, out_dir)
    if pts:
        os.makedirs(os.path.dirname(pts[0][0]) or ".", exist_ok=True)
    if backend == "gpu":
        jobs = [(protocol, text, p, _point_of(text)) for p, text, _, _ in pts]
        return pd.DataFrame(_run_batched(protocol, jobs, precision))
    if backend != "cpu":
        from .errors import InvalidParameterError

        raise InvalidParameterError(f"`backend` = {backend!r}: allowed: \"cpu\", \"gpu\"")
    own = executor is None
    ex = executor or cf.ProcessPoolExecutor(max_workers=max_workers)
    try:
        futures = [ex.submit(run_point, protocol, text, p, _point_of(text)) for p, text, _, _ in pts]
        rows = [f.result() for f in futures]
    finally:
        if own:
            ex.shutdown()
    return pd.DataFrame(rows)
