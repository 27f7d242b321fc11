"""Reading run files (HDF5, H5MD layout) written by spherocyl, with h5py.

>>> run = spherocyl.open("run.h5")            # doctest: +SKIP
>>> run.series["shear_stress"], run.results["shear_stress"]   # doctest: +SKIP

Lengths are in small-particle diameters, times in sqrt(m / k_n), stresses in k_n / D_s.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core, _toml
from .errors import InvalidParameterError

if TYPE_CHECKING:  # pragma: no cover
    import MDAnalysis
    import pandas

#: The run schema of the engine (``_core.schema()``): every group and dataset name, and the
#: unit and meaning of each quantity.
SCHEMA = _core.schema()
_P = SCHEMA["paths"]

#: The time-dependent elements of the particle group, as the engine writes them.
PARTICLE_ELEMENTS = tuple(q["name"] for q in SCHEMA["particles"])


def _path(*parts: str) -> str:
    return "/".join(parts)


def axes_from_quaternions(q: np.ndarray) -> np.ndarray:
    """Spine axes u = q e_z q* of unit quaternions [w, x, y, z], shape (..., 4) -> (..., 3)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)


@dataclass
class Snapshot:
    """The particles at one snapshot (arrays are copies).

    ``box`` holds the box lengths (Lx, Ly, Lz) and ``offset`` the Lees-Edwards offset in
    [0, Lx); ``cell`` is the same periodic box as the standard triclinic cell that the file's
    ``box/edges`` holds: rows a = (Lx, 0, 0), b = (tilt, Ly, 0), c = (0, 0, Lz), the tilt being
    the offset brought into [-Lx/2, Lx/2) (for freud, ``freud.box.Box.from_matrix(cell.T)``).
    Positions are wrapped into the box [0, Lx) x [0, Ly) x [0, Lz), which any periodic reader
    accepts with the cell. ``total_offset`` is the total x shift D of the image above since
    the start (the offset plus its whole turns of Lx; None in files of earlier versions), with
    which :attr:`unwrapped` undoes every crossing.
    """

    step: int
    time: float
    box: np.ndarray
    offset: float
    cell: np.ndarray
    positions: np.ndarray
    images: np.ndarray
    velocities: np.ndarray
    quaternions: np.ndarray
    angular_velocities: np.ndarray
    species: np.ndarray
    diameters: np.ndarray
    lengths: np.ndarray
    total_offset: float | None = None

    @property
    def axes(self) -> np.ndarray:
        """Spine axes u (N, 3)."""
        return axes_from_quaternions(self.quaternions)

    @property
    def unwrapped(self) -> np.ndarray:
        """Unwrapped positions (N, 3): each particle's position in the infinite lattice of
        sheared images, ``r + (n_x Lx + n_y D, n_y Ly, n_z Lz)`` with the image counters n and
        the total offset D (``_core.unwrap_positions``, the engine's definition). Continuous in
        time across every crossing of the box, the sheared boundary included; its time
        derivative is the stored (box) velocity plus the velocity ``n_y gd Ly`` of the image
        the particle is in."""
        if self.total_offset is None:
            raise InvalidParameterError(
                "this snapshot comes from a run file of an earlier version, which does not store "
                f"box/{_P['total_offset']}: its trajectories cannot be unwrapped across the sheared boundary"
            )
        return _core.unwrap_positions(self.positions, self.images, self.total_offset, tuple(self.box))


@dataclass
class Trajectory:
    """Every snapshot of a run, unwrapped (:meth:`RunFile.trajectory`); arrays over frames.

    ``unwrapped`` (F, N, 3) are the positions in the infinite lattice of sheared images
    (:attr:`Snapshot.unwrapped`), ``velocities`` (F, N, 3) their time derivatives (the stored
    velocity plus ``n_y gd Ly`` of the particle's image), ``strain`` (F,) the shear strain of
    each frame counted from the first (``gd (t_k - t_0)``, the engine's ``sum gd dt``; 0 for a
    compression cycle), ``box`` (F, 3) the box lengths; the particle order is the run's. Under
    pressure control the box height changes, and positions and D scale with it.
    """

    step: np.ndarray
    time: np.ndarray
    strain: np.ndarray
    box: np.ndarray
    unwrapped: np.ndarray
    velocities: np.ndarray
    shear_rate: float


@dataclass
class RunFile:
    """Everything a run file holds, read eagerly except the snapshots.

    ``series`` maps each observable name (``shear_stress``, ``pressure``, ``s2``,
    ``nematic_tensor`` (n, 3, 3), ...) to its samples, plus ``step``, ``time``, ``strain``;
    ``stages`` the same for a compression cycle (``phi``, ``pressure``, ...); ``results`` the
    final averages: ``(mean, error)`` tuples for averaged scalars, arrays or numbers otherwise,
    and the attributes of the results group (``complete``, ``particle_steps_per_second``, ...).
    """

    path: str
    protocol: str
    config: dict[str, Any]
    series: dict[str, np.ndarray] = field(default_factory=dict)
    stages: dict[str, np.ndarray] = field(default_factory=dict)
    results: dict[str, Any] = field(default_factory=dict)
    snapshots: int = 0

    @property
    def complete(self) -> bool:
        """Whether the run finished and wrote its results."""
        return bool(self.results.get(_P["complete"], 0) == 1)

    def series_frame(self) -> "pandas.DataFrame":
        """The samples as a pandas DataFrame, one row per sample: ``step``, ``time``,
        ``strain``, each scalar observable, and each tensor as nine columns ``<name>_xx``,
        ``<name>_xy``, ... (``tensor[i, j]``)."""
        from .interop import frame

        return frame(self.series)

    def stages_frame(self) -> "pandas.DataFrame":
        """The compression stages as a pandas DataFrame, one row per stage (as
        :meth:`series_frame`)."""
        from .interop import frame

        return frame(self.stages)

    def universe(self) -> "MDAnalysis.Universe":
        """The snapshots as an MDAnalysis Universe with the triclinic cell
        (:func:`spherocyl.interop.universe`)."""
        from .interop import universe

        return universe(self)

    def export_xyz(self, out: str | os.PathLike, overwrite: bool = False) -> int:
        """Writes every snapshot as extended XYZ to ``out`` for OVITO, as ``spherocyl export``
        does: the triclinic cell, every particle inside it, species ``small`` and ``big``,
        orientations and the spherocylinder shape. Returns the number of frames."""
        return _core.export_xyz(self.path, os.fspath(out), overwrite)

    def unwrapped(self, k: int = -1) -> np.ndarray:
        """Unwrapped positions (N, 3) of snapshot ``k`` (:attr:`Snapshot.unwrapped`)."""
        return self.snapshot(k).unwrapped

    def trajectory(self) -> Trajectory:
        """Every snapshot unwrapped, with the velocities of the unwrapped frame and the strain
        of each frame (:class:`Trajectory`), for mean-squared and non-affine displacements
        (:func:`spherocyl.analysis.non_affine_displacements`,
        :func:`spherocyl.analysis.mean_squared_displacement`)."""
        import h5py

        if self.snapshots == 0:
            raise InvalidParameterError(f"{self.path}: the run file holds no snapshot")
        # A compression cycle keeps the box unsheared whatever the configured rate.
        rate = 0.0 if self.protocol == "compress" else float(self.config.get("dynamics", {}).get("shear_rate", 0.0))
        with h5py.File(self.path, "r") as f:
            p = f[_P["particles"]]
            bx = p[_P["box"]]
            if _P["total_offset"] not in bx:
                raise InvalidParameterError(
                    f"{self.path}: a run file of an earlier version (no box/{_P['total_offset']}): "
                    "its trajectories cannot be unwrapped across the sheared boundary"
                )
            value = _P["value"]
            d = bx[_path(_P["total_offset"], value)][...]
            edges = bx[_path(_P["edges"], value)][...]
            lengths = np.array([np.diag(e) for e in edges]) if edges.ndim == 3 else edges
            pos = p[_path("position", value)][...]
            img = p[_path("image", value)][...]
            vel = p[_path("velocity", value)][...]
            step = p[_path("position", _P["step"])][...]
            time = p[_path("position", _P["time"])][...]
        unwrapped = np.stack(
            [_core.unwrap_positions(pos[k], img[k], float(d[k]), tuple(lengths[k])) for k in range(len(pos))]
        )
        # The image n_y moves with n_y gd Ly relative to the box.
        vel = vel.copy()
        vel[..., 0] += img[..., 1] * (rate * lengths[:, None, 1])
        return Trajectory(
            step=step,
            time=time,
            # The engine's strain, sum gd dt, at a constant rate (exact also when the box
            # height follows a pressure, where D / Ly is not).
            strain=rate * (time - time[0]),
            box=lengths,
            unwrapped=unwrapped,
            velocities=vel,
            shear_rate=rate,
        )

    def contacts(self, k: int = -1) -> dict[str, np.ndarray]:
        """The contact network of snapshot ``k`` (negative counts from the end): the arrays of
        :meth:`spherocyl.Simulation.contacts`, with the same names, dtypes and conventions
        (``i < j``; ``point``, ``normal``, ``overlap``, ``normal_force``, ``tangential_force``
        (forces on i), ``history``, ``branch`` (r_i - r_j', images included), ``side_i``,
        ``side_j``, ``sliding``); units and meanings are in ``SCHEMA["contacts"]``."""
        import h5py

        k = self._snapshot_index(k)
        with h5py.File(self.path, "r") as f:
            if _P["contacts"] not in f:
                raise InvalidParameterError(
                    f"{self.path}: a run file of an earlier version (no /{_P['contacts']}): it holds no contact network"
                )
            g = f[_P["contacts"]]
            counts = g[_path(_P["contact_count"], _P["value"])][...]
            if k >= len(counts):
                raise InvalidParameterError(f"{self.path}: snapshot {k} has no contact network (the run stopped while writing it)")
            start = int(counts[:k].sum())
            rows = slice(start, start + int(counts[k]))
            out: dict[str, np.ndarray] = {}
            for q in SCHEMA["contacts"]:
                v = g[q["name"]][rows]
                if q["name"] in ("i", "j"):
                    v = v.astype(np.int64)
                elif v.dtype == np.uint8:
                    v = v.astype(bool)
                out[q["name"]] = v
            return out

    def _snapshot_index(self, k: int) -> int:
        if self.snapshots == 0:
            raise InvalidParameterError(f"{self.path}: the run file holds no snapshot")
        if not -self.snapshots <= k < self.snapshots:
            raise InvalidParameterError(
                f"snapshot index {k} out of range: allowed -{self.snapshots} <= k < {self.snapshots}"
            )
        return k % self.snapshots

    def export_lammps(self, out: str | os.PathLike, overwrite: bool = False) -> int:
        """Writes every snapshot as a LAMMPS dump (custom, text) to ``out``, as ``spherocyl
        export --format lammps`` does: LAMMPS' tilted box (the same cell), every particle
        inside it, ids in the run's order (1-based), types 1 (small) and 2 (big), velocities,
        quaternions ``quatw quati quatj quatk``, ``shapex shapey shapez`` = (D, D, 2 L) so that
        OVITO's Spherocylinder shape (radius from x, spine from z, after OVITO halves LAMMPS
        shapes) draws the capsules, and ``diameter``, ``length`` as they are. Returns the
        number of frames."""
        return _core.export_lammps(self.path, os.fspath(out), overwrite)

    def snapshot(self, k: int = -1) -> Snapshot:
        """Snapshot ``k`` (negative counts from the end)."""
        import h5py

        k = self._snapshot_index(k)
        with h5py.File(self.path, "r") as f:
            p = f[_P["particles"]]
            v = {name: p[name][_P["value"]][k] for name in PARTICLE_ELEMENTS}
            bx = p[_P["box"]]
            offset = float(bx[_path(_P["offset"], _P["value"])][k])
            total = _path(_P["total_offset"], _P["value"])
            total_offset = float(bx[total][k]) if total in bx else None
            box, cell = _box_and_cell(bx[_path(_P["edges"], _P["value"])][k], offset)
            return Snapshot(
                step=int(p[_path("position", _P["step"])][k]),
                time=float(p[_path("position", _P["time"])][k]),
                box=box,
                offset=offset,
                cell=cell,
                positions=v["position"],
                images=v["image"],
                velocities=v["velocity"],
                quaternions=v["orientation"],
                angular_velocities=v["angular_velocity"],
                species=v["species"],
                diameters=v["diameter"],
                lengths=v["length"],
                total_offset=total_offset,
            )


def _box_and_cell(edges: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Box lengths and triclinic cell from a row of ``box/edges``: the cell (3, 3), or in a file
    of an earlier version the lengths (3,)."""
    edges = np.asarray(edges, dtype=np.float64)
    if edges.shape == (3, 3):
        return np.diag(edges).copy(), edges
    return edges, _core.triclinic_cell(tuple(edges), offset)


def _series(group) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    value, step, time = _P["value"], _P["step"], _P["time"]
    for name, g in group.items():
        if value not in g:
            continue
        out[name] = g[value][...]
        if step not in out:
            out[step] = g[step][...]
            out[time] = g[time][...]
    return out


def open(path: str | os.PathLike) -> RunFile:  # noqa: A001 (the package's reader)
    """Reads the run file at ``path``."""
    import h5py

    path = os.fspath(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        holder = _core.in_use(path) if os.path.exists(path) else None
        if holder is not None:
            raise InvalidParameterError(
                f"{path}: in use by a running spherocyl run ({holder}): it can be read when that run ends"
            ) from e
        raise InvalidParameterError(f"{path}: cannot open as a run file: {e}") from e
    with f:
        if _P["parameters"] not in f:
            raise InvalidParameterError(f"{path}: not a spherocyl run file (no /{_P['parameters']})")
        params = f[_P["parameters"]]
        text = params[_P["config"]][()]
        text = text.decode() if isinstance(text, bytes) else str(text)
        protocol = params.attrs[_P["protocol"]]
        protocol = protocol.decode() if isinstance(protocol, bytes) else str(protocol)
        obs = f[_P["observables"]]
        series = _series(obs)
        stages = _series(obs[_P["stages"]]) if _P["stages"] in obs else {}
        results: dict[str, Any] = {}
        if _P["results"] in f:
            g = f[_P["results"]]
            for name, d in g.items():
                v = d[...]
                if _P["columns"] in d.attrs and v.shape == (2,):
                    results[name] = (float(v[0]), float(v[1]))
                elif v.size == 1:
                    results[name] = float(v.reshape(-1)[0])
                else:
                    results[name] = v
            for name, a in g.attrs.items():
                results[name] = a.decode() if isinstance(a, bytes) else (a.item() if hasattr(a, "item") else a)
        # A run killed while writing a snapshot leaves some elements one row longer: count the
        # snapshots every element holds.
        p = f[_P["particles"]]
        elements = [p[name][_P["value"]] for name in PARTICLE_ELEMENTS]
        elements += [g[_P["value"]] for name, g in p[_P["box"]].items() if isinstance(g, h5py.Group)]
        snapshots = min(e.shape[0] for e in elements)
    return RunFile(
        path=path,
        protocol=protocol,
        config=_toml.loads(text),
        series=series,
        stages=stages,
        results=results,
        snapshots=snapshots,
    )


def universe(path: str | os.PathLike) -> "MDAnalysis.Universe":
    """The snapshots of the run file at ``path`` as an MDAnalysis Universe, with the standard
    triclinic cell and each frame's own step in ``ts.data`` (:func:`spherocyl.interop.universe`)."""
    return open(path).universe()
