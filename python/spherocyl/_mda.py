"""The MDAnalysis reader of :func:`spherocyl.interop.universe` (imported only with MDAnalysis;
a module-level class, so that a Universe pickles and copies)."""

from __future__ import annotations

from typing import Any

from MDAnalysis.coordinates.memory import MemoryReader


class RunReader(MemoryReader):
    """MDAnalysis' in-memory reader with each frame's step, time and the observables sampled
    at that very step (none where no sample falls on it)."""

    format = "SPHEROCYL"

    def __init__(self, coordinates, *, frame_data: list[dict[str, Any]], **kwargs):
        self._frame_data = frame_data
        super().__init__(coordinates, **kwargs)
        # Kept for copy(), which rebuilds the reader from its keyword arguments.
        self._kwargs = {**self._kwargs, "frame_data": frame_data}

    def _read_next_timestep(self, ts=None):
        ts = super()._read_next_timestep(ts)
        for key in [k for k in ts.data if k not in ("dt", "time_offset")]:
            del ts.data[key]
        ts.data.update(self._frame_data[ts.frame])
        return ts
