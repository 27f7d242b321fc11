# Type stubs of the compiled module spherocyl._core (checked against it by
# tests/python/test_stubs.py: every public name and parameter here exists there and back).
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]

class System:
    @staticmethod
    def random(
        n: int = 1000,
        ar: float = 1.0,
        phi: float = 0.58,
        seed: int = 1,
        size_ratio: float = 1.4,
        big_fraction: float = 0.5,
    ) -> System: ...
    @staticmethod
    def from_arrays(
        positions: ArrayLike,
        quaternions: ArrayLike,
        diameters: ArrayLike,
        lengths: ArrayLike,
        velocities: ArrayLike | None = None,
        angular_velocities: ArrayLike | None = None,
        box: tuple[float, float, float] = (10.0, 10.0, 10.0),
        offset: float = 0.0,
        mass: float = 1.0,
    ) -> System: ...
    @property
    def n(self) -> int: ...
    @property
    def box(self) -> tuple[float, float, float]: ...
    @property
    def phi(self) -> float: ...
    @property
    def positions(self) -> F64: ...
    @property
    def quaternions(self) -> F64: ...
    @property
    def diameters(self) -> F64: ...
    @property
    def lengths(self) -> F64: ...

class Simulation:
    def __init__(
        self,
        system: System,
        mu: float = 1.0,
        shear_rate: float = 1e-3,
        dt: float = 0.01,
        restitution: float = 0.7,
        k_n: float = 1.0,
        kt_over_kn: float = 2.0 / 7.0,
        c_t: float = 0.0,
        mass: float = 1.0,
        skin: float = 0.1,
        backend: str = "cpu",
        shear_profile: bool = True,
        precision: str = "f64",
        row_capacity: int | None = None,
    ) -> None: ...
    def run(
        self,
        steps: int | None = None,
        strain: float | None = None,
        sample_every: int | None = None,
        progress: bool = True,
    ) -> dict[str, npt.NDArray[Any]]: ...
    def contacts(self) -> dict[str, npt.NDArray[Any]]: ...
    def pressure_tensor(self) -> dict[str, F64]: ...
    def stress(self) -> dict[str, float]: ...
    def energies(self) -> dict[str, float]: ...
    @property
    def positions(self) -> F64: ...
    @property
    def quaternions(self) -> F64: ...
    @property
    def axes(self) -> F64: ...
    @property
    def velocities(self) -> F64: ...
    @property
    def angular_velocities(self) -> F64: ...
    @property
    def forces(self) -> F64: ...
    @property
    def torques(self) -> F64: ...
    @property
    def diameters(self) -> F64: ...
    @property
    def lengths(self) -> F64: ...
    @property
    def images(self) -> npt.NDArray[np.int32]: ...
    @property
    def box(self) -> tuple[float, float, float]: ...
    @property
    def offset(self) -> float: ...
    @property
    def step(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def strain(self) -> float: ...
    @property
    def phi(self) -> float: ...
    @property
    def params(self) -> dict[str, float]: ...

def nematic_tensor(u: ArrayLike) -> F64: ...
def s2(u: ArrayLike) -> tuple[float, F64]: ...
def local_alignment(u: ArrayLike) -> F64: ...
def beta_xy(u: ArrayLike) -> F64: ...
def contact_classes(
    positions: ArrayLike,
    quaternions: ArrayLike,
    diameters: ArrayLike,
    lengths: ArrayLike,
    box: tuple[float, float, float],
    offset: float = 0.0,
) -> dict[str, npt.NDArray[Any]]: ...
def run_protocol(
    protocol: str,
    config_toml: str,
    quiet: bool = True,
    backend: str = "cpu",
    precision: str = "f64",
    row_capacity: int | None = None,
) -> str: ...
def resume(
    path: str,
    quiet: bool = True,
    backend: str = "cpu",
    precision: str = "f64",
    row_capacity: int | None = None,
) -> str: ...
def run_batch(
    config_tomls: list[str], precision: str = "f64", quiet: bool = True, row_capacity: int | None = None
) -> list[str]: ...
def default_config() -> str: ...
def check_config(protocol: str, config_toml: str) -> str: ...
def series_names() -> dict[str, list[str]]: ...
def sweep_points(
    text: str, origin: str = "sweep file", out_dir: str | None = None
) -> tuple[str, list[tuple[str, str, float, bool]]]: ...
