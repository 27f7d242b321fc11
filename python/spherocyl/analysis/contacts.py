"""Contacts: the side-to-end contact ratio (the engine's ``observables::side_end_ratio``)."""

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
