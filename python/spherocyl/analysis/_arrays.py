"""Array helpers shared by the analysis modules, and the type aliases of their signatures."""

from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
#: A float for scalar input, an array otherwise.
FloatOrArray = Union[float, FloatArray]


def _scalar_or_array(x: NDArray) -> FloatOrArray:
    """Returns a Python float for a 0-d result, the array otherwise."""
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def _positive_1d(x: ArrayLike, name: str) -> FloatArray:
    """A 1-d float array of finite, strictly positive values (ValueError otherwise)."""
    a = np.asarray(x, dtype=float).ravel()
    if a.size and not np.all(np.isfinite(a) & (a > 0)):
        raise ValueError(f"{name} must be finite and > 0 (logarithms are taken)")
    return a


def _unit_axes(u: ArrayLike) -> FloatArray:
    """Axes of shape (..., 3) normalised to unit length (ValueError for a zero axis)."""
    a = np.asarray(u, dtype=float)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"axes must have shape (..., 3), got {a.shape}")
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n == 0) or not np.all(np.isfinite(n)):
        raise ValueError("axes must be finite and nonzero")
    return a / n


def _fold_degrees(angle: ArrayLike) -> FloatArray:
    """Folds angles in degrees into (-90, 90] (period 180: an axis and its reverse)."""
    a = np.asarray(angle, dtype=float)
    return 90.0 - np.mod(90.0 - a, 180.0)


def _errors_from_cov(cov: FloatArray) -> FloatArray:
    d = np.diag(cov).copy()
    with np.errstate(invalid="ignore"):
        return np.where(d >= 0, np.sqrt(np.abs(d)), np.nan)
