"""Contacts: the side-to-end contact ratio (the engine's ``observables::side_end_ratio``), the
fabric tensor of contact normals, and the distribution of contact forces."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .. import _core
from ._arrays import FloatOrArray, _scalar_or_array


def side_end_ratio(side: ArrayLike, end: ArrayLike) -> FloatOrArray:
    """Side-to-end contact ratio ``R_con = side / end``, elementwise (arrays broadcast; scalars
    give a float), each element by the engine's ``observables::side_end_ratio``.

    ``side`` and ``end`` are contact counts (totals or per particle; MODEL.md: a contact is on
    a particle's side when the closest spine point is strictly inside its segment, else on an
    end cap, and each contact counts once for each of its two particles). ``end == 0`` gives
    ``inf`` when ``side > 0`` and 0 when ``side == 0`` (no contacts at all): never nan for
    counts. Negative counts are rejected (``ValueError``).
    """
    s, e = np.broadcast_arrays(np.asarray(side, dtype=float), np.asarray(end, dtype=float))
    if np.any(s < 0) or np.any(e < 0):
        raise ValueError("contact counts must be >= 0")
    r = np.fromiter((_core.side_end_ratio(float(x), float(y)) for x, y in zip(s.ravel(), e.ravel())),
                    dtype=float, count=s.size)
    return _scalar_or_array(r.reshape(s.shape))


def fabric_tensor(normals: ArrayLike) -> np.ndarray:
    """Fabric tensor ``<n n^T>`` (3, 3) of the contact normals ``(M, 3)``, one per touching pair:
    symmetric with trace 1, ``I/3`` for isotropic normals, ``F_xy < 0`` when the normals favour
    the compressional axis of the flow ``v_x = gd y``; the zero matrix for no contact (the
    engine's ``observables::fabric_tensor``, as the run's ``fabric_tensor`` samples are)."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    return _core.fabric_tensor(n)


@dataclass
class ForceDistribution:
    """``P(f / <f>)`` of contact force magnitudes: ``x`` (B,) bin centres of ``f / <f>``,
    ``density`` (B,) a probability density over them (it integrates to 1 over the bins),
    ``mean`` the mean force ``<f>`` it is scaled by, ``contacts`` how many forces it counts."""

    x: np.ndarray
    density: np.ndarray
    mean: float
    contacts: int


def normal_force_distribution(normal_forces: ArrayLike, bins: int = 30, x_max: float = 5.0) -> ForceDistribution:
    """Distribution of the normal force magnitudes scaled by their mean, ``P(f_n / <f_n>)``,
    over ``bins`` equal bins of ``[0, x_max]`` (forces beyond ``x_max <f_n>`` count in the
    normalisation but fall outside the bins). ``normal_forces`` are vectors ``(M, 3)`` (the
    ``normal_force`` of :meth:`spherocyl.RunFile.contacts`) or magnitudes ``(M,)``; contacts of
    several snapshots may be pooled. In dense granular packings the tail above the mean is
    close to exponential."""
    f = np.asarray(normal_forces, dtype=float)
    if f.ndim == 2 and f.shape[1] == 3:
        f = np.linalg.norm(f, axis=1)
    elif f.ndim != 1:
        raise ValueError(f"normal_forces must have shape (M, 3) or (M,), got {f.shape}")
    if f.size == 0:
        raise ValueError("normal_forces holds no contact: allowed: at least one")
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError("normal force magnitudes must be finite and >= 0")
    if not (isinstance(bins, (int, np.integer)) and bins >= 1):
        raise ValueError(f"bins must be an integer >= 1, got {bins!r}")
    if not (np.isfinite(x_max) and x_max > 0):
        raise ValueError(f"x_max must be finite and > 0, got {x_max}")
    mean = float(f.mean())
    if mean == 0:
        raise ValueError("every normal force is zero: P(f / <f>) is undefined")
    counts, edges = np.histogram(f / mean, bins=bins, range=(0.0, x_max))
    width = edges[1] - edges[0]
    return ForceDistribution(
        x=0.5 * (edges[1:] + edges[:-1]), density=counts / (f.size * width), mean=mean, contacts=int(f.size)
    )
