"""Run files in the analysis tools of the field: MDAnalysis, pandas and OVITO (contact bonds).

>>> u = spherocyl.universe("run.h5")              # doctest: +SKIP
>>> for ts in u.trajectory:                        # doctest: +SKIP
...     ts.triclinic_dimensions, ts.data["step"], ts.data.get("shear_stress")

Lengths stay in small-particle diameters D_s and times in sqrt(m / k_n): MDAnalysis takes them
for its own units (Angstrom, ps) without conversion, which leaves distances, neighbour searches
and time correlations right in the reduced units.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import MDAnalysis
    import pandas

    from .io import RunFile

_COMPONENTS = ("x", "y", "z")


def frame(series: dict[str, np.ndarray]) -> "pandas.DataFrame":
    """One row per entry of ``series`` (a run's ``series`` or ``stages``): scalars as columns,
    each 3x3 tensor as nine columns ``<name>_xx``, ``<name>_xy``, ... (row index first, as
    ``tensor[i, j]``), other arrays as ``<name>_0``, ``<name>_1``, ... in C order. ``step``,
    ``time`` and ``strain`` come first where present."""
    import pandas as pd

    columns: dict[str, np.ndarray] = {}
    first = [k for k in ("step", "time", "strain") if k in series]
    for name in first + sorted(k for k in series if k not in first):
        v = np.asarray(series[name])
        if v.ndim == 1:
            columns[name] = v
        elif v.shape[1:] == (3, 3):
            for i, a in enumerate(_COMPONENTS):
                for j, b in enumerate(_COMPONENTS):
                    columns[f"{name}_{a}{b}"] = v[:, i, j]
        else:
            flat = v.reshape(v.shape[0], -1)
            for c in range(flat.shape[1]):
                columns[f"{name}_{c}"] = flat[:, c]
    return pd.DataFrame(columns)


def universe(run: "RunFile") -> "MDAnalysis.Universe":
    """An MDAnalysis Universe of every snapshot of ``run``: positions (wrapped into the box),
    velocities, the standard triclinic cell of the Lees-Edwards box as each frame's dimensions,
    atom names and types ``small`` / ``big``, masses and radii (D / 2); ``ts.time`` and
    ``ts.data["step"]`` are the snapshot's, and ``ts.data`` holds the scalar and tensor
    observables of the sample taken at the snapshot's step, and nothing where no sample falls
    on it (never another step's values). All frames are read into memory (N x 3 x 8 bytes per
    frame each for positions and velocities)."""
    import h5py
    import MDAnalysis as mda
    from MDAnalysis.lib.mdamath import triclinic_box

    from ._mda import RunReader
    from .io import SCHEMA, _box_and_cell

    paths = SCHEMA["paths"]
    if run.snapshots == 0:
        from .errors import InvalidParameterError

        raise InvalidParameterError(f"{run.path}: the run file holds no snapshot for a Universe")
    with h5py.File(run.path, "r") as f:
        p = f[paths["particles"]]
        value = paths["value"]
        pos = p["position"][value][...]
        vel = p["velocity"][value][...]
        steps = p["position"][paths["step"]][...]
        times = p["position"][paths["time"]][...]
        species = p["species"][value][0]
        diameters = p["diameter"][value][0]
        bx = p[paths["box"]]
        edges = bx[paths["edges"]][value][...]
        offsets = bx[paths["offset"]][value][...]
    dims = np.array(
        [triclinic_box(*_box_and_cell(edges[k], float(offsets[k]))[1]) for k in range(len(steps))]
    )
    sample_at = {int(s): i for i, s in enumerate(run.series.get("step", []))}
    observables = {
        name: v for name, v in run.series.items() if name not in ("step", "time") and len(v) == len(sample_at)
    }
    frame_data = []
    for k, step in enumerate(steps):
        d: dict[str, Any] = {"step": int(step), "time": float(times[k])}
        i = sample_at.get(int(step))
        if i is not None:
            for name, v in observables.items():
                d[name] = v[i] if np.ndim(v[i]) else float(v[i])
        frame_data.append(d)
    n = pos.shape[1]
    u = mda.Universe.empty(n, trajectory=False)
    names = np.where(species == 0, "small", "big")
    u.add_TopologyAttr("names", names)
    u.add_TopologyAttr("types", names)
    mass = float(run.config.get("dynamics", {}).get("mass", 1.0))
    u.add_TopologyAttr("masses", np.full(n, mass))
    u.add_TopologyAttr("radii", 0.5 * np.asarray(diameters, dtype=np.float64))
    u.load_new(
        pos,
        format=RunReader,
        order="fac",
        dimensions=dims,
        velocities=vel,
        # The snapshot interval (the last interval may be shorter: ts.time is exact).
        dt=float(times[1] - times[0]) if len(times) > 1 else 1.0,
        frame_data=frame_data,
    )
    return u


__all__ = ["frame", "universe"]


def contact_bonds(run: "RunFile"):
    """An OVITO Python modifier that adds the contact network of each snapshot as bonds, for
    a pipeline over the run's XYZ export (:meth:`RunFile.export_xyz`, whose frame k is
    snapshot k), so that force chains can be drawn and coloured:

    >>> pipeline = ovito.io.import_file("run.xyz")                # doctest: +SKIP
    >>> pipeline.modifiers.append(spherocyl.interop.contact_bonds(run))  # doctest: +SKIP

    Each contact (i, j) becomes a bond with ``Topology`` (i, j), the ``Periodic Image`` that
    takes it to j's image across the (sheared) cell, ``Normal Force`` (the magnitude of the
    normal force), ``Tangential Force`` (its magnitude), ``Overlap`` and ``Side Contact`` (1
    where the contact lies on the sides of both particles). A Color coding modifier on
    ``Normal Force`` then shows the force chains."""
    from .io import RunFile  # noqa: F401 (the type of ``run``)

    def modify(frame: int, data) -> None:
        c = run.contacts(frame)
        pos = np.asarray(data.particles.positions)
        cell = np.asarray(data.cell[:, :3])  # columns: the edge vectors a, b, c
        i, j = c["i"], c["j"]
        # j's image is at r_i - branch: the cell vectors that take j's position there.
        shift = pos[i] - c["branch"] - pos[j]
        image = np.rint(np.linalg.solve(cell, shift.T).T).astype(np.int32)
        bonds = data.particles_.create_bonds(count=len(i))
        bonds.create_property("Topology", data=np.stack([i, j], axis=1))
        bonds.create_property("Periodic Image", data=image)
        bonds.create_property("Normal Force", data=np.linalg.norm(c["normal_force"], axis=1))
        bonds.create_property("Tangential Force", data=np.linalg.norm(c["tangential_force"], axis=1))
        bonds.create_property("Overlap", data=c["overlap"])
        bonds.create_property("Side Contact", data=(c["side_i"] & c["side_j"]).astype(np.int32))

    return modify
