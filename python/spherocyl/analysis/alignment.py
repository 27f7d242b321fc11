"""Alignment of the particle axes with the flow: the nematic order tensor, S2 and its
director, the local alignment ``s_i``, the in-plane angle ``beta_xy`` and its distribution.

Each of these is the engine's own definition: the functions call the native module
(``spherocyl._core``, the functions the runs record their observables with), so a number
computed here from a snapshot is the one the engine computes, with the engine's conventions
(the director's sign, ``beta_xy`` of an axis along z, which bin an angle on a bin edge falls
in). What this module adds is the Python side: stacks of configurations, a single axis, angles
given directly to the histogram, named results. Axes of any nonzero length are accepted (the
engine normalises them); a zero or non-finite axis is refused with
:class:`~spherocyl.errors.InvalidParameterError` (a ``ValueError``).
"""

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from ._arrays import FloatArray, FloatOrArray, _scalar_or_array


def _axis_rows(u: ArrayLike) -> tuple[FloatArray, tuple[int, ...]]:
    """Axes ``(..., 3)`` as the rows ``(M, 3)`` that the engine takes, and the leading shape."""
    a = np.asarray(u, dtype=float)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"axes must have shape (..., 3), got {a.shape}")
    return np.ascontiguousarray(a.reshape(-1, 3)), a.shape[:-1]


def _fold_degrees(angle: ArrayLike) -> FloatArray:
    """Folds angles in degrees into (-90, 90] (period 180: an axis and its reverse); angles
    already there are returned as they are, bit for bit."""
    a = np.asarray(angle, dtype=float)
    inside = (a > -90.0) & (a <= 90.0)
    return np.where(inside, a, 90.0 - np.mod(90.0 - a, 180.0))


def nematic_tensor(u: ArrayLike) -> FloatArray:
    """Orientational order tensor ``T = (3/(2N)) sum_i (u_i u_i^T - I/3)`` of one configuration
    (the engine's ``observables::nematic_tensor``).

    ``u`` has shape ``(N, 3)`` (one axis per particle, normalised by the engine); a stack of
    configurations ``(n, N, 3)`` gives the stack of tensors ``(n, 3, 3)``. ``T`` is symmetric and
    traceless, and insensitive to the sign of each axis; its eigenvalues lie in [-1/2, 1].
    Average the tensors over time before diagonalising (:func:`s2_and_director` does).
    """
    a = np.asarray(u, dtype=float)
    if a.ndim < 2 or a.shape[-1] != 3:
        raise ValueError(f"axes must have shape (N, 3) or (n, N, 3), got {a.shape}")
    n = a.shape[-2]
    if n == 0:
        raise ValueError("no axes")
    frames = a.reshape(-1, n, 3)
    out = np.empty((frames.shape[0], 3, 3))
    for k, frame in enumerate(frames):
        out[k] = _core.nematic_tensor(np.ascontiguousarray(frame))
    return out.reshape(a.shape[:-2] + (3, 3))


class NematicOrder(NamedTuple):
    """Global nematic order: ``s2, director = s2_and_director(T)``."""

    s2: float
    """The largest eigenvalue of the (time-averaged) order tensor, S2: 1 for perfect alignment,
    ~0 (of order 1/sqrt(N)) for random axes."""
    director: FloatArray
    """Its unit eigenvector, the mean alignment axis, signed as the engine signs it: its first
    component larger than 1e-12 in magnitude is positive (x; if x is zero, y; then z)."""


def s2_and_director(tensors: ArrayLike) -> NematicOrder:
    """S2 and the director from one order tensor ``(3, 3)`` or a time series ``(n, 3, 3)``.

    A time series is averaged first, ``<T>``, as in the paper's definition (the average of the
    tensors, not of their eigenvalues: alignment along directions that wander over time does
    not count as order). The engine's ``observables::s2_and_director`` then symmetrises and
    diagonalises it.
    """
    t = np.asarray(tensors, dtype=float)
    if t.shape == (3, 3):
        mean = t
    elif t.ndim == 3 and t.shape[1:] == (3, 3) and t.shape[0] > 0:
        mean = t.mean(axis=0)
    else:
        raise ValueError(f"expected a (3, 3) tensor or a (n, 3, 3) series, got {t.shape}")
    s2, director = _core.s2_and_director(np.ascontiguousarray(mean))
    return NematicOrder(float(s2), np.asarray(director, dtype=float))


def local_alignment(u: ArrayLike) -> FloatOrArray:
    """Local alignment with the flow, ``s_i = (3 u_ix^2 - 1) / 2`` (paper, Eq. 4; the engine's
    ``observables::local_alignment``).

    The ``(x, x)`` entry of the particle's own order tensor: 1 along the flow direction x,
    -1/2 perpendicular to it, 0 at the magic angle. ``u``: ``(..., 3)``; one axis ``(3,)``
    gives a float.
    """
    rows, lead = _axis_rows(u)
    return _scalar_or_array(np.asarray(_core.local_alignment(rows), dtype=float).reshape(lead))


def beta_xy(u: ArrayLike) -> FloatOrArray:
    """Alignment angle beta_xy in degrees, in (-90, 90] (the engine's ``observables::beta_xy``).

    The angle between the flow direction x and the projection of the axis on the flow-gradient
    (xy) plane, ``atan2(u_y, u_x)``, folded with period 180 since ``u`` and ``-u`` are the same
    axis. Positive angles have ``u_x u_y > 0``: the axis is turned from x towards +y, i.e.
    towards the extensional direction of the flow ``v_x = gd (y - L_y/2)``, where the paper
    finds the peak. An axis with no xy projection (along z) gives 90, as in the engine's
    histograms. ``u``: ``(..., 3)``; one axis ``(3,)`` gives a float.
    """
    rows, lead = _axis_rows(u)
    return _scalar_or_array(np.asarray(_core.beta_xy(rows), dtype=float).reshape(lead))


class BetaHistogram(NamedTuple):
    """``P(beta_xy)``: ``centres, density = beta_xy_histogram(u)`` (and ``edges``)."""

    centres: FloatArray
    """Bin centres, degrees."""
    density: FloatArray
    """Probability density per degree (integrates to 1 over (-90, 90])."""
    edges: FloatArray
    """Bin edges, degrees, from -90 to 90."""


def _density_of_angles(angles: FloatArray, bins: int) -> FloatArray:
    """The engine's histogram of angles already in (-90, 90]: the arithmetic of
    ``observables::beta_xy_histogram`` (bin ``k = ceil((b + 90) / w) - 1``, clamped), which
    takes axes, not angles. A test holds the two equal bit for bit on the engine's angles."""
    w = 180.0 / bins
    k = np.clip(np.ceil((angles + 90.0) / w), 1, bins).astype(int) - 1
    counts = np.bincount(k, minlength=bins).astype(float)
    return counts / (max(angles.size, 1) * w)


def beta_xy_histogram(u_or_angles: ArrayLike, bins: int = 36) -> BetaHistogram:
    """Histogram ``P(beta_xy)`` over (-90, 90] with ``bins`` equal bins, as a density per degree:
    the engine's ``observables::beta_xy_histogram``, the histogram the runs record.

    Each bin is closed on its upper edge: bin ``k`` holds ``(-90 + k w, -90 + (k + 1) w]``,
    ``w = 180 / bins`` (an angle of exactly 90, or an axis along z, is in the last bin). Accepts
    axes (any array of shape ``(..., 3)`` with at least 2 dimensions, e.g. ``(N, 3)`` or a
    trajectory ``(n, N, 3)``) or angles in degrees (a 1-d array, e.g. from :func:`beta_xy`;
    folded into (-90, 90] first, undefined angles (nan) left out). The density is
    ``counts / (n_angles * w)``; all zero without any angle.
    """
    bins = int(bins)
    if bins < 1:
        raise ValueError("bins must be >= 1")
    a = np.asarray(u_or_angles, dtype=float)
    if a.ndim >= 2 and a.shape[-1] == 3:
        density = np.asarray(_core.beta_xy_histogram(np.ascontiguousarray(a.reshape(-1, 3)), bins), dtype=float)
    elif a.ndim <= 1:
        ang = _fold_degrees(a.ravel())
        density = _density_of_angles(ang[np.isfinite(ang)], bins)
    else:
        raise ValueError("expected axes (..., 3) or a 1-d array of angles")
    edges = np.linspace(-90.0, 90.0, bins + 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return BetaHistogram(centres, density, edges)


def beta_xy_peak(centres: ArrayLike, density: ArrayLike) -> float:
    """Peak angle of ``P(beta_xy)``, refined by a parabola through the highest bin and its two
    neighbours (3-point interpolation; exact for a parabolic peak).

    The bins must be evenly spaced. When they cover the whole period (width * count = 180
    degrees, as from :func:`beta_xy_histogram`), the first and last bins are neighbours
    (-90 and 90 are the same angle) and the result is folded into (-90, 90]; otherwise a
    maximum in an end bin is returned as that bin's centre. If the three values do not form a
    maximum (flat), the bin centre is returned. The shift is capped at half a bin.
    """
    c = np.asarray(centres, dtype=float).ravel()
    d = np.asarray(density, dtype=float).ravel()
    if c.shape != d.shape or c.size == 0:
        raise ValueError("centres and density must be nonempty and of equal length")
    i = int(np.nanargmax(d))
    n = c.size
    if n < 3:
        return float(c[i])
    h = float(c[1] - c[0])
    if not np.allclose(np.diff(c), h, rtol=1e-6, atol=1e-9):
        raise ValueError("bins must be evenly spaced")
    periodic = abs(abs(h) * n - 180.0) < 1e-6 * 180.0
    if periodic:
        left, right = d[(i - 1) % n], d[(i + 1) % n]
    else:
        if i == 0 or i == n - 1:
            return float(c[i])
        left, right = d[i - 1], d[i + 1]
    den = left - 2.0 * d[i] + right
    delta = 0.0 if not den < 0 else 0.5 * (left - right) / den
    delta = min(max(delta, -0.5), 0.5)
    peak = c[i] + delta * h
    return float(_fold_degrees(peak)) if periodic else float(peak)
