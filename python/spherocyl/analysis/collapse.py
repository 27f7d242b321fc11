"""The scaling collapse of the frictionless flow curves, ``sigma = |dphi|^a F(rate |dphi|^-b)``:
rescaled coordinates, the collapse measure and the fit of ``(phi_c, a, b)``."""

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from ._arrays import FloatArray, _errors_from_cov, _positive_1d


class CollapseCoordinates(NamedTuple):
    """Rescaled flow-curve points of the collapse ``sigma = |dphi|^a F(rate |dphi|^-b)``."""

    x: FloatArray
    """``rate * |phi - phi_c|**(-b)`` (rate times the time scale tau); nan where phi = phi_c."""
    y: FloatArray
    """``sigma * |phi - phi_c|**(-a)``; nan where phi = phi_c."""
    branch: NDArray[np.int_]
    """``sign(phi - phi_c)``: +1 above jamming (yield-stress branch), -1 below (Bagnold
    branch), 0 at phi_c."""


def collapse_coordinates(
    phi: ArrayLike, rate: ArrayLike, sigma: ArrayLike, phi_c: float, a: float, b: float
) -> CollapseCoordinates:
    """Rescales flow curves for the scaling plot (paper, Eq. 2).

    The frictionless flow curves obey ``sigma = |dphi|^a F_pm(rate tau)`` with
    ``dphi = phi - phi_c`` and the time scale ``tau = |dphi|^-b``; ``F_+`` (above ``phi_c``)
    tends to a constant (the yield stress, ``sigma_y ~ dphi^a``) at small argument, ``F_-``
    (below) to Bagnold ``~ x^2`` (viscosity ``eta ~ |dphi|^(a - 2b)``); both meet on the
    critical power law ``x^(a/b)`` at large argument. Arrays broadcast.
    """
    p = np.asarray(phi, dtype=float)
    r = np.asarray(rate, dtype=float)
    s = np.asarray(sigma, dtype=float)
    p, r, s = np.broadcast_arrays(p, r, s)
    d = p - phi_c
    ad = np.abs(d)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(ad > 0, r * ad ** (-b), np.nan)
        y = np.where(ad > 0, s * ad ** (-a), np.nan)
    return CollapseCoordinates(x, y, np.sign(d).astype(int))


@dataclass(frozen=True)
class ScalingCollapseFit:
    """Result of :func:`fit_scaling_collapse`.

    ``cov`` is the 3x3 covariance of ``(phi_c, a, b)``; the ``*_err`` fields are the square
    roots of its diagonal. ``quality`` is the minimised measure (:func:`collapse_quality`): the
    mean squared deviation of ``ln y`` from the master curves (a chi^2 per point when errors
    were given). ``spread`` is the rms deviation of ``ln y`` (the relative spread of the
    collapse), ``n_points`` the number of points used and ``n_basis`` the number of spline
    coefficients of the two master curves together.
    """

    phi_c: float
    a: float
    b: float
    phi_c_err: float
    a_err: float
    b_err: float
    cov: FloatArray = field(repr=False)
    quality: float
    spread: float
    n_points: int
    n_basis: int

    @property
    def hb_exponent(self) -> float:
        """The Herschel-Bulkley exponent implied by the collapse, ``x = a / b``."""
        return self.a / self.b

    @property
    def viscosity_exponent(self) -> float:
        """The divergence exponent of the Bagnold viscosity below jamming,
        ``eta ~ |dphi|^-(2b - a)``, i.e. ``2b - a``."""
        return 2.0 * self.b - self.a


class _CollapseData:
    """Flow curves grouped by phi (padded arrays, one row per curve) and the collapse measure:
    residuals of the rescaled points about a penalised cubic B-spline master curve per branch."""

    def __init__(
        self,
        phi: ArrayLike,
        rate: ArrayLike,
        sigma: ArrayLike,
        sigma_err: Optional[ArrayLike],
        intervals: Optional[int],
    ) -> None:
        p = np.asarray(phi, dtype=float).ravel()
        r = _positive_1d(rate, "rate")
        s = _positive_1d(sigma, "sigma")
        if not (p.shape == r.shape == s.shape):
            raise ValueError("phi, rate and sigma must have one entry per point")
        if not np.all(np.isfinite(p)):
            raise ValueError("phi must be finite")
        var = np.ones(p.size)
        self.weighted = sigma_err is not None
        if sigma_err is not None:
            e = np.asarray(sigma_err, dtype=float).ravel()
            if e.shape != s.shape or not np.all(np.isfinite(e) & (e > 0)):
                raise ValueError("sigma_err must be finite, > 0, one per point")
            var = (e / s) ** 2
        self.phis = np.unique(p)
        groups = [np.flatnonzero(p == v) for v in self.phis]
        groups = [g[np.argsort(r[g], kind="stable")] for g in groups]
        n_curves = len(groups)
        width = max(g.size for g in groups)
        self.lr = np.full((n_curves, width), np.nan)
        self.ls = np.full((n_curves, width), np.nan)
        self.sd = np.ones((n_curves, width))
        self.count = np.array([g.size for g in groups])
        for k, g in enumerate(groups):
            self.lr[k, : g.size] = np.log(r[g])
            self.ls[k, : g.size] = np.log(s[g])
            self.sd[k, : g.size] = np.sqrt(var[g])
        self.valid = np.arange(width)[None, :] < self.count[:, None]
        self.intervals = intervals

    def _intervals(self, n: int) -> int:
        if self.intervals is not None:
            return int(self.intervals)
        return min(max(round(math.sqrt(n)), 3), 10)

    def evaluate(
        self, phi_c: float, a: float, b: float, min_overlap: float
    ) -> tuple[FloatArray, FloatArray, bool, int]:
        """Normalised residuals (``(Y - F(X)) / sd``), raw residuals, whether the collapse is
        admissible (two curves per branch, enough overlap) and the number of coefficients."""
        ln_d = np.log(np.abs(self.phis - phi_c))
        x = self.lr - b * ln_d[:, None]
        y = self.ls - a * ln_d[:, None]
        branch = np.sign(self.phis - phi_c)
        rows = np.arange(x.shape[0])
        xmin, xmax = x[:, 0], x[rows, self.count - 1]
        ok = True
        out_n: list[FloatArray] = []
        out_r: list[FloatArray] = []
        n_basis = 0
        for sgn in (-1.0, 1.0):
            on = np.flatnonzero(branch == sgn)
            if on.size < 2:
                ok = False
                if on.size == 0:
                    continue
            # overlap: points lying inside the rate range of another curve of the branch
            xk = x[on][:, :, None]
            inside = (xk >= xmin[on][None, None, :]) & (xk <= xmax[on][None, None, :])
            inside &= on[:, None, None] != on[None, None, :]
            valid = self.valid[on]
            covered = np.count_nonzero(inside.any(axis=2) & valid)
            if covered < min_overlap * np.count_nonzero(valid):
                ok = False
            xb, yb, sb = x[on][valid], y[on][valid], self.sd[on][valid]
            res = _spline_residuals(xb, yb, sb, self._intervals(xb.size))
            n_basis += self._intervals(xb.size) + 3
            out_r.append(res)
            out_n.append(res / sb)
        return np.concatenate(out_n), np.concatenate(out_r), ok, n_basis

    def measure(self, phi_c: float, a: float, b: float, min_overlap: float) -> float:
        rn, _, ok, _ = self.evaluate(phi_c, a, b, min_overlap)
        return float(np.mean(rn**2)) if ok else math.inf


def _cubic_bspline_basis(x: FloatArray, lo: float, hi: float, intervals: int) -> FloatArray:
    """Design matrix ``(len(x), intervals + 3)`` of the uniform cubic B-splines with knots
    ``lo + h k`` (``h = (hi - lo) / intervals``, ``k = -3 ... intervals + 3``), restricted to
    ``[lo, hi]`` where they form a basis of the cubic splines with those interior knots."""
    h = (hi - lo) / intervals
    s = (x - lo) / h
    j = np.clip(np.floor(s).astype(int), 0, intervals - 1)
    u = s - j
    u2 = u * u
    u3 = u2 * u
    out = np.zeros((x.size, intervals + 3))
    rows = np.arange(x.size)
    v = 1.0 - u
    out[rows, j] = v * v * v / 6.0
    out[rows, j + 1] = (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0
    out[rows, j + 2] = (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0
    out[rows, j + 3] = u3 / 6.0
    return out


def _second_difference_penalty(n: int) -> FloatArray:
    """``D^T D`` for the second-difference matrix ``D`` of ``n`` coefficients (cached)."""
    got = _PENALTY_CACHE.get(n)
    if got is None:
        d2 = np.diff(np.eye(n), n=2, axis=0)
        got = _PENALTY_CACHE[n] = d2.T @ d2
    return got


_PENALTY_CACHE: dict = {}


def _spline_residuals(x: FloatArray, y: FloatArray, sd: FloatArray, intervals: int) -> FloatArray:
    """Residuals ``y - F(x)`` about the weighted least-squares cubic spline ``F`` with
    ``intervals`` equal knot intervals over the range of ``x`` and a weak second-difference
    penalty on its B-spline coefficients (1e-6 of the data term; it only matters where an
    interval holds no data)."""
    lo, hi = float(np.min(x)), float(np.max(x))
    if not hi > lo:
        hi = lo + 1.0
    basis = _cubic_bspline_basis(x, lo, hi, intervals)
    w = 1.0 / sd
    bw = basis * w[:, None]
    normal = bw.T @ bw
    n_b = basis.shape[1]
    lam = 1e-6 * float(np.trace(normal)) / n_b
    coef = np.linalg.solve(normal + lam * _second_difference_penalty(n_b), bw.T @ (y * w))
    return y - basis @ coef


def collapse_quality(
    phi: ArrayLike,
    rate: ArrayLike,
    sigma: ArrayLike,
    phi_c: float,
    a: float,
    b: float,
    *,
    sigma_err: Optional[ArrayLike] = None,
    intervals: Optional[int] = None,
    min_overlap: float = 0.3,
) -> float:
    """Quality measure of the collapse at ``(phi_c, a, b)``; smaller is better.

    Definition. The points are rescaled (:func:`collapse_coordinates`) and taken in log-log,
    ``X = ln x``, ``Y = ln y``. The two branches, below and above ``phi_c``, have different
    master curves, so each branch gets its own smooth master curve: the least-squares cubic
    B-spline in ``X`` through all the points of that branch, with ``intervals`` equal knot
    intervals over the branch's ``X`` range (default ``round(sqrt(n))`` clipped to [3, 10] for
    ``n`` points on the branch) and a weak curvature penalty. The measure is the mean squared
    deviation of ``Y`` from its branch's master curve over all points, i.e. the squared
    relative spread of the collapse (with ``sigma_err``: each deviation divided by the error
    of ``ln sigma``, a chi^2 per point). No functional form of the master curves is assumed
    beyond smoothness on the scale of the knot spacing, and the measure is a smooth function
    of ``(phi_c, a, b)``.

    The collapse needs both branches and overlapping curves: fewer than two flow curves on a
    branch, or fewer than ``min_overlap`` of a branch's points lying within the rescaled rate
    range of another curve of that branch (curves pushed apart until they no longer overlap
    would collapse trivially), give ``inf``. A ``phi_c`` outside the data or on a data ``phi``
    also gives ``inf``.
    """
    data = _CollapseData(phi, rate, sigma, sigma_err, intervals)
    if not (np.min(data.phis) < phi_c < np.max(data.phis)) or np.any(data.phis == phi_c):
        return math.inf
    return data.measure(float(phi_c), float(a), float(b), min_overlap)


#: Factors on a0 and b0 of the coarse starting grid of :func:`fit_scaling_collapse`.
_GRID_FACTORS = (0.5, 0.7, 1.0, 1.4, 2.0)


def fit_scaling_collapse(
    phi: ArrayLike,
    rate: ArrayLike,
    sigma: ArrayLike,
    phi_c0: Optional[float] = None,
    *,
    a0: float = 1.0,
    b0: float = 2.0,
    sigma_err: Optional[ArrayLike] = None,
    intervals: Optional[int] = None,
    a_bounds: tuple[float, float] = (0.05, 10.0),
    b_bounds: tuple[float, float] = (0.05, 20.0),
    min_overlap: float = 0.3,
) -> ScalingCollapseFit:
    """Finds ``phi_c, a, b`` of the frictionless collapse ``sigma = |dphi|^a F(rate |dphi|^-b)``.

    Parameters
    ----------
    phi, rate, sigma
        One entry per measured point (flattened flow curves): the volume fraction of its run,
        the strain rate and the shear stress (both > 0). Points of one flow curve share the
        same ``phi`` value exactly. There must be at least two curves on each side of the
        jamming density.
    phi_c0
        Optional guess for ``phi_c``. Without it every gap between consecutive ``phi`` values
        with at least two curves on each side is searched; with it, the gap that contains it
        and its two neighbours.
    a0, b0
        Starting exponents. The defaults follow the paper: ``x = a/b ~ 0.5`` and
        ``a - 2b ~ -3`` give ``a ~ 1``, ``b ~ 2``.
    sigma_err
        Optional absolute errors of ``sigma``; they weight the measure and make the parameter
        errors absolute.
    intervals, min_overlap
        See :func:`collapse_quality`.
    a_bounds, b_bounds
        Search bounds of the exponents.

    Method
    ------
    The measure of :func:`collapse_quality` is minimised in each candidate gap (``phi_c``
    strictly between two data ``phi``, so that the assignment of curves to branches is fixed)
    on a coarse grid (phi_c at 1/4, 1/2, 3/4 of the gap and at ``phi_c0``; ``a`` and ``b`` at
    0.5 ... 2 times ``a0``, ``b0``; the valley of the measure is narrow along ``a/b``), then by
    bounded least squares on the residuals from the two best grid points (results that break
    the overlap requirement are discarded); the gap with the smallest measure wins.

    Errors: this is a separable nonlinear least-squares problem (the spline coefficients enter
    linearly and are projected out), so the covariance of ``(phi_c, a, b)`` is
    ``s^2 (J^T J)^-1`` with ``J`` the Jacobian of the projected residuals (finite
    differences) and ``s^2`` the residual variance per degree of freedom
    (``n - n_basis - 3``), or 1 when ``sigma_err`` is given. It is a statistical error only;
    the systematic error of a collapse (finite size, corrections to scaling, the range of the
    data used) is usually larger, as the paper warns.
    """
    data = _CollapseData(phi, rate, sigma, sigma_err, intervals)
    phis = data.phis
    n_curves = phis.size
    gaps = [g for g in range(n_curves - 1) if 1 <= g <= n_curves - 3]
    if not gaps:
        raise ValueError("the collapse needs at least two flow curves (phi values) on each side of phi_c")
    if phi_c0 is not None:
        g0 = int(np.searchsorted(phis, phi_c0, side="right")) - 1
        wanted = {g0 - 1, g0, g0 + 1}
        if phi_c0 in phis:  # on a data curve: the gaps on both sides
            wanted.add(g0 - 2)
        gaps = [g for g in gaps if g in wanted]
        if not gaps:
            raise ValueError("phi_c0 leaves fewer than two flow curves on one side")

    eps = 1e-3
    best: Optional[tuple[float, FloatArray]] = None  # (measure, (phi_c, a, b))
    for g in gaps:
        lo, hi = float(phis[g]), float(phis[g + 1])
        t0 = 0.5
        if phi_c0 is not None and lo < phi_c0 < hi:
            t0 = (phi_c0 - lo) / (hi - lo)

        def objective(v: FloatArray, lo: float = lo, hi: float = hi) -> float:
            return data.measure(lo + v[0] * (hi - lo), v[1], v[2], min_overlap)

        # coarse grid first (the valley of the measure is narrow along a/b), then least
        # squares on the residuals from the two best grid points
        grid = [
            np.array([t, a0 * fa, b0 * fb])
            for t in sorted({t0, 0.25, 0.5, 0.75})
            for fa in _GRID_FACTORS
            for fb in _GRID_FACTORS
            if a_bounds[0] <= a0 * fa <= a_bounds[1] and b_bounds[0] <= b0 * fb <= b_bounds[1]
        ]
        if not grid:
            grid = [np.array([t0, a0, b0])]
        scores = np.array([objective(v) for v in grid])

        def fun(p: FloatArray) -> FloatArray:
            return data.evaluate(p[0], p[1], p[2], min_overlap)[0]

        f = math.inf
        params = np.full(3, np.nan)
        for start in np.argsort(scores)[:2]:
            if not math.isfinite(scores[start]):
                continue
            v0 = grid[int(start)]
            sol = optimize.least_squares(
                fun,
                np.array([lo + v0[0] * (hi - lo), v0[1], v0[2]]),
                bounds=(
                    [lo + eps * (hi - lo), a_bounds[0], b_bounds[0]],
                    [hi - eps * (hi - lo), a_bounds[1], b_bounds[1]],
                ),
                x_scale=np.array([hi - lo, 1.0, 1.0]),
                xtol=1e-12,
                ftol=1e-12,
            )
            f_new = data.measure(*sol.x, min_overlap)
            if f_new < f:
                params, f = sol.x, f_new
        if not math.isfinite(f):
            continue
        if best is None or f < best[0]:
            best = (f, params)
    if best is None:
        raise RuntimeError("no collapse with enough overlap between the flow curves was found")
    f, params = best
    pc, a, b = (float(v) for v in params)

    rn, rr, _, n_basis = data.evaluate(pc, a, b, min_overlap)
    dist = float(np.min(np.abs(phis - pc)))
    steps = np.array([1e-4 * dist, 1e-5 * max(1.0, abs(a)), 1e-5 * max(1.0, abs(b))])
    jac = np.empty((rn.size, 3))
    for q in range(3):
        dp = np.zeros(3)
        dp[q] = steps[q]
        rp = data.evaluate(*(params + dp), min_overlap)[0]
        rm = data.evaluate(*(params - dp), min_overlap)[0]
        jac[:, q] = (rp - rm) / (2 * steps[q])
    dof = rn.size - n_basis - 3
    s2 = 1.0 if data.weighted else (float(rn @ rn) / dof if dof > 0 else math.inf)
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    err = _errors_from_cov(cov)
    return ScalingCollapseFit(
        pc,
        a,
        b,
        float(err[0]),
        float(err[1]),
        float(err[2]),
        cov,
        float(np.mean(rn**2)),
        float(np.sqrt(np.mean(rr**2))),
        int(rn.size),
        int(n_basis),
    )
