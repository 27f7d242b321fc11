"""Displacements of unwrapped trajectories: non-affine displacements, mean-squared
displacements, and the velocity profile across the gradient direction.

The input is what :meth:`spherocyl.RunFile.trajectory` gives (or any data laid out the same
way): unwrapped positions ``(F, N, 3)`` over ``F`` frames, in the infinite lattice of sheared
images, so that a particle's path is continuous across every boundary. The imposed flow is
``v_x = gd (y - Ly/2)`` (x flow, y gradient, z vorticity), the convention of the engine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import FloatArray


def _frames(unwrapped: ArrayLike) -> FloatArray:
    r = np.asarray(unwrapped, dtype=float)
    if r.ndim != 3 or r.shape[2] != 3 or r.shape[0] < 2:
        raise ValueError(f"unwrapped positions must have shape (F >= 2, N, 3), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("unwrapped positions must be finite")
    return r


def non_affine_displacements(unwrapped: ArrayLike, strain: ArrayLike, box_ly: float) -> FloatArray:
    """Displacement of each particle since frame 0 less that of the imposed flow, ``(F, N, 3)``.

    The affine part of the displacement from frame k to k+1 is
    ``e_x (gamma_{k+1} - gamma_k) ((y_k + y_{k+1}) / 2 - Ly/2)``: the flow ``gd (y - Ly/2)``
    integrated along the particle's own (unwrapped, continuous) height by the trapezoidal rule,
    exact while y changes linearly between frames. The non-affine displacement is the total
    less the sum of these parts; only x is affected. ``strain`` (F,) is the strain of each frame
    (any origin), ``box_ly`` the box height Ly.
    """
    r = _frames(unwrapped)
    g = np.asarray(strain, dtype=float).ravel()
    if g.shape != (r.shape[0],) or not np.all(np.isfinite(g)):
        raise ValueError(f"strain must be finite with one value per frame ({r.shape[0]}), got shape {g.shape}")
    if not (np.isfinite(box_ly) and box_ly > 0):
        raise ValueError(f"box_ly must be finite and > 0, got {box_ly}")
    y_mid = 0.5 * (r[1:, :, 1] + r[:-1, :, 1]) - 0.5 * box_ly
    affine_steps = np.diff(g)[:, None] * y_mid
    out = r - r[0]
    out[1:, :, 0] -= np.cumsum(affine_steps, axis=0)
    return out


@dataclass
class MeanSquaredDisplacement:
    """Mean-squared displacement per Cartesian component against the lag.

    ``lag`` (L,) in frames, ``msd`` (L, 3) the mean over particles and over every time origin
    of ``(d(t0 + lag) - d(t0))_a^2`` for a = x, y, z; ``origins`` (L,) how many origins each lag
    averages.
    """

    lag: np.ndarray
    msd: np.ndarray
    origins: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """The sum over the three components (L,)."""
        return self.msd.sum(axis=1)


def mean_squared_displacement(displacements: ArrayLike, max_lag: int | None = None) -> MeanSquaredDisplacement:
    """Mean-squared displacement of cumulative displacements ``(F, N, 3)`` (unwrapped positions,
    or :func:`non_affine_displacements`), averaged over particles and every time origin, for
    lags 1 to ``max_lag`` frames (default: F - 1). Frames must be equally spaced for the lag to
    mean a time (the snapshots of a run are)."""
    d = _frames(displacements)
    f = d.shape[0]
    max_lag = f - 1 if max_lag is None else int(max_lag)
    if not 1 <= max_lag <= f - 1:
        raise ValueError(f"max_lag must be 1 to {f - 1} (frames - 1), got {max_lag}")
    lags = np.arange(1, max_lag + 1)
    msd = np.empty((max_lag, 3))
    for k, lag in enumerate(lags):
        dd = d[lag:] - d[:-lag]
        msd[k] = np.mean(dd * dd, axis=(0, 1))
    return MeanSquaredDisplacement(lag=lags, msd=msd, origins=f - lags)


@dataclass
class VelocityProfile:
    """Mean flow velocity in layers across the gradient direction.

    ``y`` (B,) the layer centres, ``vx`` (B,) the mean x velocity of the particles whose centre
    is in the layer, ``error`` (B,) its standard error over frames (NaN with one frame),
    ``count`` (B,) particle-frames per layer, ``affine`` (B,) the imposed ``gd (y - Ly/2)``.
    """

    y: np.ndarray
    vx: np.ndarray
    error: np.ndarray
    count: np.ndarray
    affine: np.ndarray


def velocity_profile(
    positions: ArrayLike, velocities: ArrayLike, box_ly: float, shear_rate: float, bins: int = 10
) -> VelocityProfile:
    """The x velocity averaged in ``bins`` equal layers of the box height ``[0, Ly)``, from
    positions and velocities in the box (``(F, N, 3)`` or ``(N, 3)``: the stored, wrapped
    positions and lab-frame velocities of the snapshots). A shear band shows as a profile that
    departs from the affine line ``gd (y - Ly/2)``."""
    r = np.asarray(positions, dtype=float)
    v = np.asarray(velocities, dtype=float)
    if r.ndim == 2:
        r, v = r[None], v[None]
    if r.ndim != 3 or r.shape[2] != 3 or v.shape != r.shape:
        raise ValueError(f"positions and velocities must both have shape (F, N, 3) or (N, 3), got {r.shape} and {v.shape}")
    if not (np.isfinite(box_ly) and box_ly > 0):
        raise ValueError(f"box_ly must be finite and > 0, got {box_ly}")
    if not (isinstance(bins, (int, np.integer)) and bins >= 1):
        raise ValueError(f"bins must be an integer >= 1, got {bins!r}")
    layer = np.clip((r[..., 1] / box_ly * bins).astype(int), 0, bins - 1)
    per_frame = np.full((r.shape[0], bins), np.nan)
    count = np.zeros(bins, dtype=int)
    for k in range(r.shape[0]):
        n = np.bincount(layer[k], minlength=bins)
        s = np.bincount(layer[k], weights=v[k, :, 0], minlength=bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            per_frame[k] = s / n
        count += n
    vx = np.full(bins, np.nan)
    error = np.full(bins, np.nan)
    for b in range(bins):
        v_b = per_frame[np.isfinite(per_frame[:, b]), b]
        if v_b.size:
            vx[b] = v_b.mean()
        if v_b.size > 1:
            error[b] = v_b.std(ddof=1) / np.sqrt(v_b.size)
    y = (np.arange(bins) + 0.5) * box_ly / bins
    return VelocityProfile(y=y, vx=vx, error=error, count=count, affine=shear_rate * (y - 0.5 * box_ly))
