"""spherocyl: discrete-element simulation of dense sheared spherocylinders.

>>> import spherocyl
>>> system = spherocyl.System.random(n=200, ar=1.0, phi=0.5, seed=1)
>>> sim = spherocyl.Simulation(system, mu=1.0, shear_rate=1e-2)
>>> series = sim.run(strain=0.05, progress=False)
>>> float(series["shear_stress"].mean()) > 0
True

Units: lengths in small-particle diameters D_s, masses in particle masses, times in
sqrt(m / k_n); stresses in k_n / D_s. Quaternions are [w, x, y, z] and rotate the body z axis
onto the spine axis. See ``help(spherocyl.Simulation)`` and the modules ``analysis``,
``figures``, ``interop`` (MDAnalysis, pandas), ``io``, ``runs``, ``sweep``.
"""

from . import errors
from ._core import (
    Simulation,
    System,
    __version__,
    beta_xy,
    contact_classes,
    local_alignment,
    nematic_tensor,
    s2,
    series_names,
    simd_paths,
)
from .errors import InvalidParameterError, SimulationError, SpherocylError
from .io import RunFile, Snapshot, Trajectory, axes_from_quaternions
from .io import open  # noqa: A004 (reads a run file)
from .io import universe
from .runs import build_config, compress, default_config, plan, pressure_shear, resume, shear
from .sweep import sweep

__all__ = [
    "InvalidParameterError",
    "RunFile",
    "Simulation",
    "SimulationError",
    "Snapshot",
    "SpherocylError",
    "System",
    "Trajectory",
    "__version__",
    "axes_from_quaternions",
    "simd_paths",
    "beta_xy",
    "build_config",
    "compress",
    "contact_classes",
    "default_config",
    "errors",
    "local_alignment",
    "nematic_tensor",
    "open",
    "plan",
    "pressure_shear",
    "resume",
    "s2",
    "series_names",
    "shear",
    "sweep",
    "universe",
]
