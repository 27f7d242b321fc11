"""The protocols of the command line, from Python: each writes the same H5MD run file.

Keyword arguments set configuration keys. The shortcuts ``n``, ``ar``, ``phi``, ``seed`` (table
``system``), ``mu``, ``rate`` (``dynamics``), ``strain``, ``transient`` (``shear``),
``pressure`` (``pressure_shear``), ``phi_min``, ``phi_max``, ``phi_step`` (``compress``) and
``out``, ``threads`` (``output``) are accepted; any other key is given as ``table__key`` (for
example ``shear__sample_interval=0.02``) or in ``config={"shear": {...}}``. Values are checked
before anything runs: an unknown key or an out-of-range value raises
:class:`~spherocyl.errors.InvalidParameterError` naming it.
"""

from __future__ import annotations

import copy
import os
from typing import Any

from . import _core, _toml
from .io import RunFile
from .io import open as open_run

SHORTCUTS = {
    "n": ("system", "n"),
    "ar": ("system", "aspect_ratio"),
    "aspect_ratio": ("system", "aspect_ratio"),
    "phi": ("system", "phi"),
    "seed": ("system", "seed"),
    "mu": ("dynamics", "mu"),
    "rate": ("dynamics", "shear_rate"),
    "shear_rate": ("dynamics", "shear_rate"),
    "strain": ("shear", "strain"),
    "transient": ("shear", "transient"),
    "pressure": ("pressure_shear", "pressure"),
    "phi_min": ("compress", "phi_min"),
    "phi_max": ("compress", "phi_max"),
    "phi_step": ("compress", "phi_step"),
    "out": ("output", "path"),
    "threads": ("output", "threads"),
}


def default_config() -> dict[str, Any]:
    """The full default configuration (the paper's AR = 1, mu = 1 system) as nested dicts."""
    return _toml.loads(_core.default_config())


def build_config(config: dict[str, Any] | None = None, **keys: Any) -> dict[str, Any]:
    """Defaults, then ``config`` (nested dicts), then the keyword keys (see the module doc)."""
    c = default_config()
    from .errors import InvalidParameterError

    def put(table: str, key: str, value: Any) -> None:
        if table not in c:
            raise InvalidParameterError(f"unknown configuration table `{table}` (known: {', '.join(c)})")
        if key not in c[table]:
            raise InvalidParameterError(
                f"unknown key `{table}.{key}` (known here: {', '.join(c[table])})"
            )
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        c[table][key] = value

    for table, values in copy.deepcopy(config or {}).items():
        if not isinstance(values, dict):
            raise InvalidParameterError(f"configuration table `{table}` must be a dict")
        for k, v in values.items():
            put(table, k, v)
    for name, value in keys.items():
        if name in SHORTCUTS:
            put(*SHORTCUTS[name], value)
        elif "__" in name:
            table, key = name.split("__", 1)
            put(table, key, value)
        else:
            raise InvalidParameterError(
                f"unknown argument `{name}`: use a shortcut ({', '.join(SHORTCUTS)}) or table__key"
            )
    return c


def plan(protocol: str = "shear", *, config: dict[str, Any] | None = None, backend: str = "cpu",
         precision: str = "f64", **keys: Any) -> dict[str, float]:
    """What a run of ``protocol`` with these keys (as :func:`shear` takes them) would do, checked
    as the run itself checks before it touches any file: the final box side, the preparation's
    and the protocol's steps, the memory it needs. Raises
    :class:`~spherocyl.errors.InvalidParameterError` naming the key of a run that would be
    refused. Runs nothing."""
    c = build_config(config, **keys)
    return _core.check_run(protocol, _toml.dumps(c), backend, precision)


def _run(
    protocol: str,
    config: dict[str, Any] | None,
    quiet: bool,
    keys: dict[str, Any],
    backend: str = "cpu",
    precision: str = "f64",
    row_capacity: int | None = None,
    overwrite: bool = False,
) -> RunFile:
    c = build_config(config, **keys)
    path = _core.run_protocol(protocol, _toml.dumps(c), quiet, backend, precision, row_capacity, overwrite)
    return open_run(path)


def shear(
    *,
    config: dict[str, Any] | None = None,
    quiet: bool = True,
    backend: str = "cpu",
    precision: str = "f64",
    row_capacity: int | None = None,
    overwrite: bool = False,
    **keys: Any,
) -> RunFile:
    """Steady shear at fixed volume fraction; returns the finished run file. ``backend="gpu"``
    runs it on the GPU (wgpu compute shaders; ``precision`` "f64" or "f32"; ``row_capacity``
    the neighbour-row slots, sized automatically when None), writing the same file. An output
    file that holds a finished or an interrupted run is refused unless ``overwrite``."""
    return _run("shear", config, quiet, keys, backend, precision, row_capacity, overwrite)


def pressure_shear(*, config: dict[str, Any] | None = None, quiet: bool = True, overwrite: bool = False,
                   **keys: Any) -> RunFile:
    """Steady shear at fixed pressure (the box height follows it); returns the run file."""
    return _run("pressure-shear", config, quiet, keys, overwrite=overwrite)


def compress(*, config: dict[str, Any] | None = None, quiet: bool = True, overwrite: bool = False,
             **keys: Any) -> RunFile:
    """Compression-decompression cycle and jamming density; returns the run file."""
    return _run("compress", config, quiet, keys, overwrite=overwrite)


def resume(
    path: str | os.PathLike,
    quiet: bool = True,
    backend: str = "cpu",
    precision: str = "f64",
    row_capacity: int | None = None,
) -> RunFile:
    """Continues an interrupted run from its checkpoint (on ``backend``; a GPU run stopped by a
    neighbour-row overflow continues with a larger ``row_capacity``); returns the run file."""
    return open_run(_core.resume(os.fspath(path), quiet, backend, precision, row_capacity))
