"""Analysis of sheared spherocylinder runs: rheology, alignment, contacts and jamming.

This module turns the numbers a `spherocyl` run records (flow curves, particle axes, contact
counts, compression stages) into the observables of the study it reproduces (see
``MODEL.md``, sections "Observables" and "What the paper reports"). It depends on numpy and
scipy only; nothing here imports the rest of the package, so it can be used on any data laid
out the same way.

Units and conventions (those of the engine)
-------------------------------------------
* Lengths in small-particle diameters ``D_s``; stress (and pressure) in ``k_n / D_s``; time in
  ``sqrt(m / k_n)``, so a strain rate ``gd`` is in ``sqrt(k_n / m)`` and the Bagnold viscosity
  ``eta = sigma / gd**2`` is in ``m / D_s`` (``= k_n / D_s * (m / k_n)``). Volume fractions and
  angles are dimensionless (angles in degrees where stated).
* Shear flow ``v_x = gd (y - L_y/2)``: x is the flow direction, y the gradient direction, z the
  vorticity direction. The shear stress is ``sigma = -P_xy``, positive under this flow.
* Particle axes ``u`` are unit vectors along the spine (body z axis); ``u`` and ``-u`` describe
  the same particle. Every function that takes axes normalises them, so any nonzero length is
  accepted.

Contents
--------
Flow curves: :func:`bagnold_viscosity`, :func:`eta_vs_sigma`, :func:`fit_herschel_bulkley`,
:func:`local_exponent`, :func:`thickening_onset_stress`.
Frictionless scaling collapse: :func:`collapse_coordinates`, :func:`collapse_quality`,
:func:`fit_scaling_collapse`.
Alignment: :func:`nematic_tensor`, :func:`s2_and_director`, :func:`local_alignment`,
:func:`beta_xy`, :func:`beta_xy_histogram`, :func:`beta_xy_peak`.
Contacts: :func:`side_end_ratio`.
Jamming: :func:`jamming_density_from_compression`, :func:`jamming_density_from_flow_curves`.
"""


import math
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, special

__all__ = [
    "BetaHistogram",
    "CollapseCoordinates",
    "FlowCurveJammingFit",
    "HerschelBulkleyFit",
    "LocalExponent",
    "NematicOrder",
    "ScalingCollapseFit",
    "ViscosityCurve",
    "bagnold_viscosity",
    "beta_xy",
    "beta_xy_histogram",
    "beta_xy_peak",
    "collapse_coordinates",
    "collapse_quality",
    "eta_vs_sigma",
    "fit_herschel_bulkley",
    "fit_scaling_collapse",
    "jamming_density_from_compression",
    "jamming_density_from_flow_curves",
    "local_alignment",
    "local_exponent",
    "nematic_tensor",
    "s2_and_director",
    "side_end_ratio",
    "thickening_onset_stress",
]

FloatArray = NDArray[np.float64]

#: The exponent of Bagnold scaling, ``sigma ~ gd**2`` (inertial flow of hard particles).
BAGNOLD_EXPONENT = 2.0


# ----------------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------------


def _scalar_or_array(x: NDArray) -> float | FloatArray:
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


# ----------------------------------------------------------------------------------------------
# flow curves
# ----------------------------------------------------------------------------------------------


def bagnold_viscosity(sigma: ArrayLike, rate: ArrayLike) -> float | FloatArray:
    """Bagnold (inertial) viscosity ``eta = sigma / rate**2``.

    Parameters
    ----------
    sigma
        Shear stress ``-P_xy`` in ``k_n / D_s``.
    rate
        Strain rate ``gd`` in ``sqrt(k_n / m)``. Broadcast against ``sigma``.

    Returns
    -------
    The viscosity in ``m / D_s`` (a float for scalar input). A zero rate gives ``inf`` (or
    ``nan`` when the stress is zero too), as plain IEEE division does.
    """
    s = np.asarray(sigma, dtype=float)
    r = np.asarray(rate, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _scalar_or_array(s / r**2)


class ViscosityCurve(NamedTuple):
    """Bagnold viscosity against stress, sorted by increasing stress."""

    sigma: FloatArray
    """Shear stress, ``k_n / D_s``, increasing."""
    eta: FloatArray
    """Bagnold viscosity ``sigma / rate**2`` at those stresses, ``m / D_s``."""


def eta_vs_sigma(rate: ArrayLike, sigma: ArrayLike) -> ViscosityCurve:
    """The viscosity curve ``eta(sigma)`` of one flow curve (the paper's viscosity figure).

    ``eta = sigma / rate**2`` (:func:`bagnold_viscosity`), returned with ``sigma`` sorted in
    increasing order (stable sort, so ties keep their input order). Unpacks as
    ``sigma, eta = eta_vs_sigma(rate, sigma)``.
    """
    r = np.asarray(rate, dtype=float).ravel()
    s = np.asarray(sigma, dtype=float).ravel()
    if r.shape != s.shape:
        raise ValueError("rate and sigma must have the same number of points")
    order = np.argsort(s, kind="stable")
    s = s[order]
    eta = np.asarray(bagnold_viscosity(s, r[order]), dtype=float)
    return ViscosityCurve(s, eta)


@dataclass(frozen=True)
class HerschelBulkleyFit:
    """Result of :func:`fit_herschel_bulkley`: ``sigma = sigma_y + c * rate**exponent``.

    ``sigma_y`` is in ``k_n / D_s``; ``c`` in ``k_n / D_s * (m / k_n)**(exponent / 2)``.
    ``cov`` is the 3x3 covariance matrix of ``(sigma_y, c, exponent)`` in that order; the
    ``*_err`` fields are the square roots of its diagonal. ``chi2_per_dof`` is the sum of the
    squared residuals of ``ln sigma`` divided by ``n - 3``; the residuals are normalised by the
    relative errors ``sigma_err / sigma`` when those were given (then it should be about 1 for a
    good fit), and left as they are otherwise (then it is the variance of the relative scatter
    of the data about the fit).
    """

    sigma_y: float
    c: float
    exponent: float
    sigma_y_err: float
    c_err: float
    exponent_err: float
    cov: FloatArray = field(repr=False)
    chi2_per_dof: float

    def __call__(self, rate: ArrayLike) -> float | FloatArray:
        """The fitted stress at ``rate``."""
        r = np.asarray(rate, dtype=float)
        return _scalar_or_array(self.sigma_y + self.c * r**self.exponent)


def _hb_initial_guess(rate: FloatArray, sigma: FloatArray, rel: FloatArray) -> tuple[float, float, float]:
    """Starting point for the HB fit: a scan over the exponent, with the best nonnegative
    ``(sigma_y, c)`` for each in relative residuals (a linear problem)."""
    best: tuple[float, float, float, float] | None = None
    target = 1.0 / rel
    for x in np.linspace(0.05, 3.0, 60):
        design = np.column_stack([1.0 / sigma, rate**x / sigma]) / rel[:, None]
        coef, res = optimize.nnls(design, target)
        if coef[1] <= 0:
            continue
        if best is None or res < best[0]:
            best = (res, coef[0], coef[1], x)
    if best is None:
        return 0.0, float(sigma[-1] / rate[-1]), 1.0
    return float(best[1]), float(best[2]), float(best[3])


def fit_herschel_bulkley(
    rate: ArrayLike,
    sigma: ArrayLike,
    sigma_err: ArrayLike | None = None,
    p0: tuple[float, float, float] | None = None,
    *,
    exponent_bounds: tuple[float, float] = (0.0, 10.0),
) -> HerschelBulkleyFit:
    """Fits the Herschel-Bulkley law ``sigma = sigma_y + c * rate**exponent`` to a flow curve.

    The flow curves span several decades of rate and stress, so the fit is made on
    ``ln sigma``: the residuals are ``ln sigma_i - ln(sigma_y + c rate_i**x)``, i.e. relative
    residuals, and every decade weighs the same. ``c`` is fitted as ``ln c`` (so it stays
    positive and is scaled like the data) and converted back, with its covariance, at the end.
    ``sigma_y >= 0`` is a bound of the fit (below jamming the fit may sit at ``sigma_y = 0``;
    its error is then the one-sided curvature error and should be read as an upper bound).

    Parameters
    ----------
    rate, sigma
        The flow curve: strain rates (``sqrt(k_n/m)``) and shear stresses (``k_n/D_s``), both
        strictly positive, at least 3 points.
    sigma_err
        Optional absolute standard errors of ``sigma``. When given, the residuals are weighted
        by ``sigma / sigma_err`` and the covariance is absolute; when not, every point has the
        same relative weight and the covariance is scaled by the residual scatter
        (``absolute_sigma=False`` in scipy's terms).
    p0
        Optional start ``(sigma_y, c, exponent)``; by default a scan over the exponent with the
        best linear ``(sigma_y, c)`` for each.
    exponent_bounds
        Bounds of the exponent.

    Returns
    -------
    HerschelBulkleyFit
    """
    r = _positive_1d(rate, "rate")
    s = _positive_1d(sigma, "sigma")
    if r.shape != s.shape:
        raise ValueError("rate and sigma must have the same number of points")
    n = r.size
    if n < 3:
        raise ValueError("a Herschel-Bulkley fit needs at least 3 points")
    if sigma_err is None:
        rel = np.ones(n)
        absolute = False
    else:
        e = np.asarray(sigma_err, dtype=float).ravel()
        if e.shape != s.shape or not np.all(np.isfinite(e) & (e > 0)):
            raise ValueError("sigma_err must be finite, > 0, one per point")
        rel = e / s
        absolute = True
    order = np.argsort(r)
    r, s, rel = r[order], s[order], rel[order]
    lr, ls = np.log(r), np.log(s)

    if p0 is None:
        sy0, c0, x0 = _hb_initial_guess(r, s, rel)
    else:
        sy0, c0, x0 = (float(v) for v in p0)
        if not c0 > 0:
            raise ValueError("p0: c must be > 0")
    xlo, xhi = exponent_bounds
    x0 = min(max(x0, xlo + 1e-9), xhi - 1e-9)
    sy0 = max(sy0, 0.0)

    def model(lr_: FloatArray, sy: float, lnc: float, x: float) -> FloatArray:
        with np.errstate(divide="ignore"):
            return np.logaddexp(np.log(sy), lnc + x * lr_)

    def jac(lr_: FloatArray, sy: float, lnc: float, x: float) -> FloatArray:
        z = lnc + x * lr_
        with np.errstate(divide="ignore", over="ignore"):
            total = np.logaddexp(np.log(sy), z)  # ln(sigma_y + c r^x)
            frac = special.expit(z - np.log(sy)) if sy > 0 else np.ones_like(z)
        return np.column_stack([np.exp(-total), frac, frac * lr_])

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        popt, pcov = optimize.curve_fit(
            model,
            lr,
            ls,
            p0=[sy0, math.log(c0), x0],
            sigma=rel,
            absolute_sigma=absolute,
            bounds=([0.0, -np.inf, xlo], [np.inf, np.inf, xhi]),
            jac=jac,
            x_scale="jac",
            max_nfev=20000,
        )
    sy, lnc, x = (float(v) for v in popt)
    c = math.exp(lnc)
    t = np.diag([1.0, c, 1.0])  # d(sigma_y, c, x) / d(sigma_y, ln c, x)
    cov = t @ pcov @ t.T
    err = _errors_from_cov(cov)
    resid = (ls - model(lr, sy, lnc, x)) / rel
    dof = n - 3
    chi2 = float(np.sum(resid**2) / dof) if dof > 0 else math.nan
    return HerschelBulkleyFit(sy, c, x, float(err[0]), float(err[1]), float(err[2]), cov, chi2)


class LocalExponent(NamedTuple):
    """Local slope of a flow curve in log-log, ``d ln sigma / d ln rate``."""

    rate: FloatArray
    """Where each slope applies: the geometric mean of the rates of its window."""
    sigma: FloatArray
    """The geometric mean of the stresses of the window (the least-squares line passes there)."""
    exponent: FloatArray
    """The slope of the least-squares line of ``ln sigma`` against ``ln rate`` over the window."""


def local_exponent(rate: ArrayLike, sigma: ArrayLike, *, window: int = 3) -> LocalExponent:
    """Local exponent ``d ln sigma / d ln rate`` of a flow curve, from sliding windows.

    The points are sorted by rate; for each run of ``window`` consecutive points the slope of
    the least-squares straight line through ``(ln rate, ln sigma)`` is reported at the window's
    centre of mass. ``window=2`` is the plain finite difference between neighbours (reported at
    the midpoint in log-log); on an evenly spaced log grid ``window=3`` is the central
    difference at each interior point, which is less sensitive to noise.
    """
    r = _positive_1d(rate, "rate")
    s = _positive_1d(sigma, "sigma")
    if r.shape != s.shape:
        raise ValueError("rate and sigma must have the same number of points")
    if window < 2:
        raise ValueError("window must be >= 2")
    order = np.argsort(r)
    lr, ls = np.log(r[order]), np.log(s[order])
    if np.any(np.diff(lr) <= 0):
        raise ValueError("rates must be distinct")
    m = lr.size - window + 1
    if m < 1:
        empty = np.empty(0)
        return LocalExponent(empty, empty, empty)
    xw = np.lib.stride_tricks.sliding_window_view(lr, window)
    yw = np.lib.stride_tricks.sliding_window_view(ls, window)
    xm, ym = xw.mean(axis=1), yw.mean(axis=1)
    dx, dy = xw - xm[:, None], yw - ym[:, None]
    slope = np.sum(dx * dy, axis=1) / np.sum(dx * dx, axis=1)
    return LocalExponent(np.exp(xm), np.exp(ym), slope)


def thickening_onset_stress(
    rate: ArrayLike,
    sigma: ArrayLike,
    *,
    bagnold_exponent: float = BAGNOLD_EXPONENT,
    tolerance: float = 0.1,
    window: int = 3,
) -> float:
    """The stress ``sigma_0`` at which shear thickening sets in, for one flow curve at fixed phi.

    Shear thickening means that the stress grows faster with the rate than Bagnold scaling
    allows, i.e. a local exponent ``d ln sigma / d ln rate`` above 2. Definition used here:
    scanning the local exponent (:func:`local_exponent`, slopes over ``window`` consecutive
    points) from the lowest rate up, ``sigma_0`` is where it first crosses the threshold
    ``bagnold_exponent + tolerance`` from below. Between the two slope estimates that bracket
    the crossing, ``ln sigma`` is interpolated linearly in the exponent. The tolerance keeps
    noise on a Bagnold curve (slope 2 within its errors) from being read as thickening; the
    default 0.1 suits a few points per decade with a few percent noise.

    Returns ``nan`` when there is no such crossing: the exponent stays below the threshold
    (Bagnold flow, frictionless crossover, Herschel-Bulkley flow), or it is above the
    threshold already at the lowest rates (the onset then lies below the data; the curve gives
    no value for it), or the curve is too short for one slope.
    """
    le = local_exponent(rate, sigma, window=window)
    e = le.exponent
    if e.size < 2:
        return math.nan
    thr = bagnold_exponent + tolerance
    above = e > thr
    crossings = np.flatnonzero(~above[:-1] & above[1:])
    if crossings.size == 0:
        return math.nan
    k = int(crossings[0])
    t = (thr - e[k]) / (e[k + 1] - e[k])
    ln_s = math.log(le.sigma[k]) + t * (math.log(le.sigma[k + 1]) - math.log(le.sigma[k]))
    return math.exp(ln_s)


# ----------------------------------------------------------------------------------------------
# scaling collapse (frictionless flow curves)
# ----------------------------------------------------------------------------------------------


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
    roots of its diagonal. ``quality`` is the minimised measure (:func:`collapse_quality`):
    the mean squared deviation in ``ln y``, or a reduced chi^2 (about 2 for a perfect collapse
    of data with the given errors, since both the point and the curve it is compared with are
    noisy) when errors were given. ``spread`` is the rms deviation in ``ln y`` (relative spread
    of the collapse). ``n_pairs`` counts the point/curve comparisons behind it.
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
    n_pairs: int

    @property
    def hb_exponent(self) -> float:
        """The Herschel-Bulkley exponent implied by the collapse, ``x = a / b``."""
        return self.a / self.b

    @property
    def viscosity_exponent(self) -> float:
        """The divergence exponent of the Bagnold viscosity below jamming,
        ``eta ~ |dphi|^-(2b - a)``, i.e. ``2b - a``."""
        return 2.0 * self.b - self.a


class _Pairs(NamedTuple):
    """Frozen comparisons: point ``i`` of curve ``k`` against the segment ``(j, j+1)`` of
    curve ``m`` (indices into the padded arrays of :class:`_CollapseData`)."""

    k: NDArray[np.int_]
    i: NDArray[np.int_]
    m: NDArray[np.int_]
    j: NDArray[np.int_]


_NO_PAIRS = _Pairs(*(np.empty(0, dtype=int) for _ in range(4)))


class _CollapseData:
    """Flow curves grouped by phi (padded arrays, one row per curve), with the collapse
    measure and its frozen-pair residuals."""

    def __init__(
        self, phi: ArrayLike, rate: ArrayLike, sigma: ArrayLike, sigma_err: ArrayLike | None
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
        self.n_points = p.size
        self.phis = np.unique(p)
        groups = [np.flatnonzero(p == v) for v in self.phis]
        groups = [g[np.argsort(r[g], kind="stable")] for g in groups]
        n_curves = len(groups)
        width = max(g.size for g in groups)
        self.lr = np.full((n_curves, width), np.nan)
        self.ls = np.full((n_curves, width), np.nan)
        self.var = np.ones((n_curves, width))
        self.ids = np.full((n_curves, width), -1, dtype=int)
        self.count = np.array([g.size for g in groups])
        for k, g in enumerate(groups):
            self.lr[k, : g.size] = np.log(r[g])
            self.ls[k, : g.size] = np.log(s[g])
            self.var[k, : g.size] = var[g]
            self.ids[k, : g.size] = g
        self.valid = self.ids >= 0

    def _xy(self, phi_c: float, a: float, b: float) -> tuple[FloatArray, FloatArray, NDArray]:
        ln_d = np.log(np.abs(self.phis - phi_c))
        return self.lr - b * ln_d[:, None], self.ls - a * ln_d[:, None], np.sign(self.phis - phi_c)

    def pairs(self, phi_c: float, a: float, b: float, min_overlap: float) -> tuple[_Pairs, bool]:
        """All comparisons at these parameters, and whether the overlap requirement holds."""
        x, _, branch = self._xy(phi_c, a, b)
        n_curves, width = x.shape
        ok = True
        for sgn in (-1.0, 1.0):
            if np.count_nonzero((branch == sgn) & (self.count >= 2)) < 2:
                return _NO_PAIRS, False
        rows = np.arange(n_curves)
        last = np.maximum(self.count - 1, 0)
        xmin, xmax = x[:, 0], x[rows, last]
        xk = x[:, :, None]  # (k, i, 1)
        inside = (
            (xk >= xmin[None, None, :])
            & (xk <= xmax[None, None, :])
            & self.valid[:, :, None]
            & (branch[:, None, None] == branch[None, None, :])
            & (rows[:, None, None] != rows[None, None, :])
            & (self.count[None, None, :] >= 2)
        )
        for sgn in (-1.0, 1.0):
            on = branch == sgn
            total = int(self.count[on].sum())
            covered = int(np.count_nonzero(inside[on].any(axis=2)))
            if total == 0 or covered < min_overlap * total:
                ok = False
        k, i, m = np.nonzero(inside)
        if k.size == 0:
            return _NO_PAIRS, False
        # segment start: number of points of curve m at or left of the point, minus one
        xm = x[m]  # (n_pairs, width), nan padded (nan <= v is False)
        with np.errstate(invalid="ignore"):
            cnt = np.sum(xm <= x[k, i][:, None], axis=1)
        j = np.clip(cnt - 1, 0, self.count[m] - 2)
        return _Pairs(k, i, m, j), ok

    def residuals(
        self, pairs: _Pairs, phi_c: float, a: float, b: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Residuals ``Y_point - Y_interp`` (ln), their variances (ones when unweighted) and
        the interpolation weight ``w`` of each segment start (``1 - w`` for its end)."""
        x, y, _ = self._xy(phi_c, a, b)
        k, i, m, j = pairs
        x0, x1 = x[m, j], x[m, j + 1]
        w = (x1 - x[k, i]) / (x1 - x0)
        res = y[k, i] - (w * y[m, j] + (1.0 - w) * y[m, j + 1])
        if self.weighted:
            var = self.var[k, i] + w**2 * self.var[m, j] + (1.0 - w) ** 2 * self.var[m, j + 1]
        else:
            var = np.ones(res.size)
        return res, var, w

    def measure(self, phi_c: float, a: float, b: float, min_overlap: float) -> tuple[float, int]:
        pairs, ok = self.pairs(phi_c, a, b, min_overlap)
        if not ok:
            return math.inf, 0
        res, var, _ = self.residuals(pairs, phi_c, a, b)
        return float(np.mean(res**2 / var)), int(res.size)

    def noise_variance(self) -> FloatArray:
        """Variance of ln sigma per input point (from sigma_err)."""
        out = np.zeros(self.n_points)
        out[self.ids[self.valid]] = self.var[self.valid]
        return out

    def noise_matrix(self, pairs: _Pairs, w: FloatArray) -> FloatArray:
        """M with residual noise = M e, e the noise of ln sigma at each input point."""
        k, i, m, j = pairs
        mat = np.zeros((k.size, self.n_points))
        rows = np.arange(k.size)
        np.add.at(mat, (rows, self.ids[k, i]), 1.0)
        np.add.at(mat, (rows, self.ids[m, j]), -w)
        np.add.at(mat, (rows, self.ids[m, j + 1]), -(1.0 - w))
        return mat


def collapse_quality(
    phi: ArrayLike,
    rate: ArrayLike,
    sigma: ArrayLike,
    phi_c: float,
    a: float,
    b: float,
    *,
    sigma_err: ArrayLike | None = None,
    min_overlap: float = 0.3,
) -> float:
    """Quality measure of the collapse at ``(phi_c, a, b)``; smaller is better.

    Definition (a curve-against-curve measure in the spirit of Houdayer & Hartmann, Phys. Rev.
    B 70, 014418 (2004), and Bhattacharjee & Seno, J. Phys. A 34, 6375 (2001)). The flow
    curves are the sets of points sharing one ``phi`` value. In log-log coordinates
    ``X = ln x``, ``Y = ln y`` of :func:`collapse_coordinates`, and separately on each branch
    (below and above ``phi_c``, whose master curves differ), every point is compared with every
    other curve of its branch whose ``X`` range contains the point's ``X``: the residual is the
    point's ``Y`` minus that curve's ``Y`` linearly interpolated (in log-log) at the point's
    ``X``. The measure is the mean of the squared residuals over all such pairs, i.e. the
    squared relative spread of the rescaled points about the master curve that the data
    themselves trace; with ``sigma_err`` each squared residual is divided by its variance
    (point plus interpolated curve, in ``ln sigma``). No functional form of the master curves
    is assumed.

    The collapse needs both branches: a branch with fewer than two curves, or one where fewer
    than ``min_overlap`` of its points are compared with any other curve (which would reward
    pushing the curves apart until they no longer overlap), gives ``inf``.
    """
    data = _CollapseData(phi, rate, sigma, sigma_err)
    if not (np.min(data.phis) < phi_c < np.max(data.phis)) or np.any(data.phis == phi_c):
        return math.inf
    return data.measure(float(phi_c), float(a), float(b), min_overlap)[0]


def fit_scaling_collapse(
    phi: ArrayLike,
    rate: ArrayLike,
    sigma: ArrayLike,
    phi_c0: float | None = None,
    *,
    a0: float = 1.0,
    b0: float = 2.0,
    sigma_err: ArrayLike | None = None,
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
        Optional absolute errors of ``sigma`` (see :func:`collapse_quality`); they also make
        the parameter errors absolute.
    a_bounds, b_bounds
        Search bounds of the exponents.
    min_overlap
        See :func:`collapse_quality`.

    Method
    ------
    The measure of :func:`collapse_quality` is minimised by a bounded Nelder-Mead search in
    each candidate gap (``phi_c`` strictly between two data ``phi``; the assignment of curves
    to branches is fixed within a gap), restarted once at its end; the best gap wins. It is
    then polished by least squares with the comparisons held fixed (which makes the residuals
    smooth functions of the parameters), re-pairing until the set of comparisons stops
    changing.

    Errors: at the minimum the residual vector is ``r = r0(p) + M e``, with ``e`` the noise of
    ``ln sigma`` at each point and ``M`` the (exact) matrix of interpolation weights. With the
    Jacobian ``J = dr/dp`` (finite differences, comparisons fixed) and the least-squares
    solution operator ``A = (J^T W J)^-1 J^T W``, the covariance is ``A M V M^T A^T``, ``V``
    the noise covariance: ``diag((sigma_err/sigma)^2)`` when errors are given, otherwise
    ``s^2 I`` with ``s^2 = |r|^2 / tr(M M^T)`` (times ``n/(n-3)``), the noise level the
    residuals imply. This accounts for every point entering many comparisons. It is a
    statistical error only; the systematic error of a collapse (finite size, corrections to
    scaling, the range of data used) is usually larger, as the paper warns.
    """
    data = _CollapseData(phi, rate, sigma, sigma_err)
    phis = data.phis
    n_curves = phis.size
    gaps = [g for g in range(n_curves - 1) if g >= 1 and g <= n_curves - 3]
    if not gaps:
        raise ValueError("the collapse needs at least two flow curves (phi values) on each side of phi_c")
    if phi_c0 is not None:
        g0 = int(np.searchsorted(phis, phi_c0, side="right")) - 1
        wanted = {g0 - 1, g0, g0 + 1}
        if phi_c0 in phis:  # on a data curve: the gaps on both sides
            wanted |= {g0 - 2}
        chosen = [g for g in gaps if g in wanted]
        if not chosen:
            raise ValueError("phi_c0 leaves fewer than two flow curves on one side")
        gaps = chosen

    def objective(v: FloatArray, g: int) -> float:
        lo, hi = phis[g], phis[g + 1]
        pc = lo + v[0] * (hi - lo)
        return data.measure(pc, v[1], v[2], min_overlap)[0]

    eps = 1e-3
    best: tuple[float, float, float, float] | None = None  # (measure, phi_c, a, b)
    for g in gaps:
        lo, hi = phis[g], phis[g + 1]
        t0 = 0.5
        if phi_c0 is not None and lo < phi_c0 < hi:
            t0 = (phi_c0 - lo) / (hi - lo)
        start = np.array([t0, a0, b0], dtype=float)
        bnds = [(eps, 1 - eps), a_bounds, b_bounds]
        v = start
        f = math.inf
        for _ in range(2):
            simplex = np.array(
                [v, v + [0.2, 0, 0], v + [0, 0.15 * v[1], 0], v + [0, 0, 0.15 * v[2]]]
            )
            if simplex[1, 0] > 1 - eps:
                simplex[1, 0] = v[0] - 0.2
            for q, (blo, bhi) in enumerate(bnds):
                simplex[:, q] = np.clip(simplex[:, q], blo, bhi)
            res = optimize.minimize(
                objective,
                v,
                args=(g,),
                method="Nelder-Mead",
                bounds=bnds,
                options={"initial_simplex": simplex, "xatol": 1e-5, "fatol": 1e-10, "maxfev": 3000},
            )
            v, f = res.x, float(res.fun)
        if math.isfinite(f) and (best is None or f < best[0]):
            best = (f, phis[g] + v[0] * (hi - lo), float(v[1]), float(v[2]))
    if best is None:
        raise RuntimeError("no collapse with enough overlap between the flow curves was found")
    f, pc, a, b = best
    g = int(np.searchsorted(phis, pc, side="right")) - 1
    lo, hi = phis[g], phis[g + 1]

    # polish with frozen comparisons
    params = np.array([pc, a, b])
    lower = np.array([lo + eps * (hi - lo), a_bounds[0], b_bounds[0]])
    upper = np.array([hi - eps * (hi - lo), a_bounds[1], b_bounds[1]])
    for _ in range(5):
        pairs, ok = data.pairs(*params, min_overlap)
        if not ok:
            break

        def fun(p: FloatArray, pairs: _Pairs = pairs) -> FloatArray:
            r, var, _ = data.residuals(pairs, *p)
            return r / np.sqrt(var)

        sol = optimize.least_squares(
            fun, params, bounds=(lower, upper), x_scale=np.array([hi - lo, 1.0, 1.0]), xtol=1e-12
        )
        new = sol.x
        f_new, _ = data.measure(*new, min_overlap)
        if not f_new <= f:
            break
        params, f = new, f_new
        new_pairs, _ = data.pairs(*params, min_overlap)
        if new_pairs.k.size == pairs.k.size and np.array_equal(new_pairs.j, pairs.j) and np.array_equal(
            new_pairs.i, pairs.i
        ):
            break
    pc, a, b = (float(v) for v in params)

    # errors
    pairs, _ = data.pairs(pc, a, b, min_overlap)
    r, var, w = data.residuals(pairs, pc, a, b)
    dist = float(np.min(np.abs(phis - pc)))
    steps = np.array([1e-4 * dist, 1e-5 * max(1.0, abs(a)), 1e-5 * max(1.0, abs(b))])
    jac = np.empty((r.size, 3))
    for q in range(3):
        dp = np.zeros(3)
        dp[q] = steps[q]
        rp = data.residuals(pairs, *(params + dp))[0]
        rm = data.residuals(pairs, *(params - dp))[0]
        jac[:, q] = (rp - rm) / (2 * steps[q])
    winv = 1.0 / var
    mmat = data.noise_matrix(pairs, w)
    used = np.any(mmat != 0, axis=0)
    n_used = int(used.sum())
    if data.weighted:
        noise = data.noise_variance()
    else:
        s2 = float(r @ r) / float(np.sum(mmat**2))
        if n_used > 3:
            s2 *= n_used / (n_used - 3)
        noise = np.full(data.n_points, s2)
    jw = jac * winv[:, None]
    try:
        normal_inv = np.linalg.inv(jac.T @ jw)
        op = normal_inv @ jw.T  # (3, n_pairs)
        om = op @ mmat
        cov = (om * noise[None, :]) @ om.T
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    err = _errors_from_cov(cov)
    quality = float(np.mean(r**2 / var))
    spread = float(np.sqrt(np.mean(r**2)))
    return ScalingCollapseFit(
        pc, a, b, float(err[0]), float(err[1]), float(err[2]), cov, quality, spread, int(r.size)
    )


# ----------------------------------------------------------------------------------------------
# alignment
# ----------------------------------------------------------------------------------------------


def nematic_tensor(u: ArrayLike) -> FloatArray:
    """Orientational order tensor ``T = (3/(2N)) sum_i (u_i u_i^T - I/3)`` of one configuration.

    ``u`` has shape ``(N, 3)`` (one axis per particle, normalised here); a stack of
    configurations ``(n, N, 3)`` gives the stack of tensors ``(n, 3, 3)``. ``T`` is symmetric and
    traceless, and insensitive to the sign of each axis; its eigenvalues lie in [-1/2, 1].
    Average the tensors over time before diagonalising (:func:`s2_and_director` does).
    """
    a = _unit_axes(u)
    if a.ndim < 2:
        raise ValueError("axes must have shape (N, 3) or (n, N, 3)")
    n = a.shape[-2]
    if n == 0:
        raise ValueError("no axes")
    q = np.einsum("...ni,...nj->...ij", a, a) / n
    return 1.5 * (q - np.eye(3) / 3.0)


class NematicOrder(NamedTuple):
    """Global nematic order: ``s2, director = s2_and_director(T)``."""

    s2: float
    """The largest eigenvalue of the (time-averaged) order tensor, S2: 1 for perfect alignment,
    ~0 (of order 1/sqrt(N)) for random axes."""
    director: FloatArray
    """Its unit eigenvector, the mean alignment axis, signed so that its x component is >= 0
    (if x is zero, y >= 0; then z >= 0)."""


def s2_and_director(tensors: ArrayLike) -> NematicOrder:
    """S2 and the director from one order tensor ``(3, 3)`` or a time series ``(n, 3, 3)``.

    A time series is averaged first, ``<T>``, as in the paper's definition (the average of the
    tensors, not of their eigenvalues: alignment along directions that wander over time does
    not count as order). The tensor is symmetrised, then diagonalised.
    """
    t = np.asarray(tensors, dtype=float)
    if t.shape == (3, 3):
        mean = t
    elif t.ndim == 3 and t.shape[1:] == (3, 3) and t.shape[0] > 0:
        mean = t.mean(axis=0)
    else:
        raise ValueError(f"expected a (3, 3) tensor or a (n, 3, 3) series, got {t.shape}")
    mean = 0.5 * (mean + mean.T)
    vals, vecs = np.linalg.eigh(mean)
    d = vecs[:, -1].copy()
    for comp in d:
        if abs(comp) > 1e-12:
            if comp < 0:
                d = -d
            break
    return NematicOrder(float(vals[-1]), d)


def local_alignment(u: ArrayLike) -> float | FloatArray:
    """Local alignment with the flow, ``s_i = (3 u_ix^2 - 1) / 2`` (paper, Eq. 4).

    The ``(x, x)`` entry of the particle's own order tensor: 1 along the flow direction x,
    -1/2 perpendicular to it, 0 at the magic angle. ``u``: ``(..., 3)``, normalised here.
    """
    a = _unit_axes(u)
    return _scalar_or_array(1.5 * a[..., 0] ** 2 - 0.5)


def beta_xy(u: ArrayLike) -> float | FloatArray:
    """Alignment angle beta_xy in degrees, in (-90, 90].

    The angle between the flow direction x and the projection of the axis on the flow-gradient
    (xy) plane, ``atan2(u_y, u_x)``, folded with period 180 since ``u`` and ``-u`` are the same
    axis. Positive angles have ``u_x u_y > 0``: the axis is turned from x towards +y, i.e.
    towards the extensional direction of the flow ``v_x = gd (y - L_y/2)``, where the paper
    finds the peak. An axis with no xy projection (along z) gives ``nan``.
    """
    a = np.asarray(u, dtype=float)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"axes must have shape (..., 3), got {a.shape}")
    ux, uy = a[..., 0], a[..., 1]
    ang = _fold_degrees(np.degrees(np.arctan2(uy, ux)))
    ang = np.where((ux == 0) & (uy == 0), np.nan, ang)
    return _scalar_or_array(ang)


class BetaHistogram(NamedTuple):
    """``P(beta_xy)``: ``centres, density = beta_xy_histogram(u)`` (and ``edges``)."""

    centres: FloatArray
    """Bin centres, degrees."""
    density: FloatArray
    """Probability density per degree (integrates to 1 over (-90, 90])."""
    edges: FloatArray
    """Bin edges, degrees, from -90 to 90."""


def beta_xy_histogram(u_or_angles: ArrayLike, bins: int = 36) -> BetaHistogram:
    """Histogram ``P(beta_xy)`` over (-90, 90] with ``bins`` equal bins, as a density per degree.

    Accepts axes (any array of shape ``(..., 3)`` with at least 2 dimensions, e.g. ``(N, 3)`` or
    a trajectory ``(n, N, 3)``; angles from :func:`beta_xy`) or angles in degrees (a 1-d array;
    folded into (-90, 90] first). Undefined angles (nan) are left out. The density is
    ``counts / (n_angles * bin_width)``.
    """
    a = np.asarray(u_or_angles, dtype=float)
    if a.ndim >= 2 and a.shape[-1] == 3:
        ang = np.asarray(beta_xy(a), dtype=float).ravel()
    elif a.ndim <= 1:
        ang = _fold_degrees(a.ravel())
    else:
        raise ValueError("expected axes (..., 3) or a 1-d array of angles")
    ang = ang[np.isfinite(ang)]
    if bins < 1:
        raise ValueError("bins must be >= 1")
    edges = np.linspace(-90.0, 90.0, bins + 1)
    counts, _ = np.histogram(ang, bins=edges)
    width = 180.0 / bins
    with np.errstate(invalid="ignore", divide="ignore"):
        density = counts / (ang.size * width) if ang.size else np.zeros(bins)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return BetaHistogram(centres, density.astype(float), edges)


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


# ----------------------------------------------------------------------------------------------
# contacts
# ----------------------------------------------------------------------------------------------


def side_end_ratio(side: ArrayLike, end: ArrayLike) -> float | FloatArray:
    """Side-to-end contact ratio ``R_con = side / end``, elementwise.

    ``side`` and ``end`` are contact counts (totals or per particle; MODEL.md: a contact is on
    a particle's side when the closest spine point is strictly inside its segment, else on an
    end cap, and each contact counts once for each of its two particles). ``end == 0`` gives
    ``inf`` when ``side > 0`` and 0 when ``side == 0`` (no contacts at all). Negative counts
    are rejected.
    """
    s = np.asarray(side, dtype=float)
    e = np.asarray(end, dtype=float)
    s, e = np.broadcast_arrays(s, e)
    if np.any(s < 0) or np.any(e < 0):
        raise ValueError("contact counts must be >= 0")
    with np.errstate(divide="ignore", invalid="ignore"):
        r = s / e
    r = np.where(e == 0, np.where(s > 0, np.inf, 0.0), r)
    return _scalar_or_array(r)


# ----------------------------------------------------------------------------------------------
# jamming density
# ----------------------------------------------------------------------------------------------


def jamming_density_from_compression(
    phi: ArrayLike,
    pressure: ArrayLike,
    compressing: ArrayLike,
    jammed_pressure: float = 1e-6,
) -> float:
    """Jamming density from an isotropic compression-decompression cycle (no shear).

    The same rule as the engine (``CompressRun::jamming_density``), on the stages in the order
    they were run:

    * The decompression branch is the top stage (the last one with ``compressing`` true)
      followed by every stage with ``compressing`` false, in order.
    * A stage is jammed when its pressure (``k_n / D_s``) exceeds ``jammed_pressure``.
    * Going down the branch, let ``free`` be the first unjammed stage and ``jam`` the one just
      before it (the lowest-phi jammed stage). The linear contact pressure vanishes linearly
      at ``phi_c``, so the two lowest-phi jammed stages (``jam`` and the one before) are
      extrapolated linearly to ``p = 0``; the result is clamped to ``[phi_free, phi_jam]``.
      With only one jammed stage (or a degenerate extrapolation) the midpoint of that interval
      is returned.
    * ``nan`` if the branch never unjams, or if it is unjammed already at the top.

    The error of this estimate is of the order of the step in phi (the paper:
    phi_c ~ 0.68-0.685 for AR = 0.1, "the error stems from the step-size").
    """
    p_phi = np.asarray(phi, dtype=float).ravel()
    p = np.asarray(pressure, dtype=float).ravel()
    comp = np.asarray(compressing, dtype=bool).ravel()
    if not (p_phi.shape == p.shape == comp.shape):
        raise ValueError("phi, pressure and compressing must have one entry per stage")
    up = np.flatnonzero(comp)
    down = np.flatnonzero(~comp)
    if up.size:
        down = np.concatenate([[up[-1]], down])
    free_mask = p[down] <= jammed_pressure
    if not np.any(free_mask):
        return math.nan
    k = int(np.argmax(free_mask))
    if k == 0:
        return math.nan
    jam, free = down[k - 1], down[k]
    est = math.nan
    if k >= 2:
        a_, b_ = down[k - 2], down[k - 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            est = float(p_phi[b_] - p[b_] * (p_phi[a_] - p_phi[b_]) / (p[a_] - p[b_]))
    lo, hi = min(p_phi[free], p_phi[jam]), max(p_phi[free], p_phi[jam])
    if math.isfinite(est):
        return float(min(max(est, lo), hi))
    return float(0.5 * (p_phi[free] + p_phi[jam]))


@dataclass(frozen=True)
class FlowCurveJammingFit:
    """Result of :func:`jamming_density_from_flow_curves`: ``sigma_y = A (phi - phi_c)^alpha``.

    ``cov`` is the covariance of ``(phi_c, amplitude, exponent)`` (the exponent row and column
    are zero when it was held fixed); ``chi2_per_dof`` as in :class:`HerschelBulkleyFit`
    (residuals of ``ln sigma_y``). ``n_points`` is the number of phi values used.
    """

    phi_c: float
    phi_c_err: float
    amplitude: float
    amplitude_err: float
    exponent: float
    exponent_err: float
    cov: FloatArray = field(repr=False)
    chi2_per_dof: float
    n_points: int


def jamming_density_from_flow_curves(
    phi: ArrayLike,
    sigma_y: ArrayLike,
    sigma_y_err: ArrayLike | None = None,
    *,
    exponent: float | None = None,
    min_sigma_y: float = 0.0,
) -> FlowCurveJammingFit:
    """Jamming density under shear: where the Herschel-Bulkley yield stress vanishes.

    Fits ``sigma_y = A (phi - phi_c)^alpha`` (``sigma_y`` from :func:`fit_herschel_bulkley`, one
    per flow curve) over the volume fractions whose yield stress is above ``min_sigma_y``
    (default: positive; below jamming the HB fit sits at its bound ``sigma_y = 0``). The fit is
    on ``ln sigma_y`` (relative residuals; weighted by ``sigma_y / sigma_y_err`` when errors
    are given, and then with absolute covariance), with ``phi_c`` bounded below the lowest
    phi used and above the highest phi below it whose yield stress was not used (if any; else
    above 0). ``exponent`` fixes ``alpha`` (e.g. to the collapse exponent ``a``, which the
    scaling ansatz predicts for it); otherwise it is fitted, in (0, 10].

    Needs at least 3 such phi values with the exponent free (4 for an error estimate without
    ``sigma_y_err``), 2 (3) with it fixed.
    """
    p = np.asarray(phi, dtype=float).ravel()
    sy = np.asarray(sigma_y, dtype=float).ravel()
    if p.shape != sy.shape:
        raise ValueError("phi and sigma_y must have the same length")
    use = np.isfinite(sy) & (sy > min_sigma_y) & (sy > 0) & np.isfinite(p)
    n_par = 2 if exponent is not None else 3
    if use.sum() < n_par:
        raise ValueError(f"need at least {n_par} flow curves with sigma_y > {min_sigma_y}")
    x, y = p[use], sy[use]
    order = np.argsort(x)
    x, y = x[order], y[order]
    if sigma_y_err is None:
        rel = np.ones(x.size)
        absolute = False
    else:
        e = np.asarray(sigma_y_err, dtype=float).ravel()
        if e.shape != sy.shape:
            raise ValueError("sigma_y_err must have one entry per phi")
        rel = (e[use] / sy[use])[order]
        if not np.all(np.isfinite(rel) & (rel > 0)):
            raise ValueError("sigma_y_err must be finite and > 0 where sigma_y is used")
        absolute = True
    hi = float(x[0])
    below = p[~use & np.isfinite(p) & (p < hi)]
    lo = float(below.max()) if below.size else 0.0
    span = hi - lo
    top = hi - 1e-9 * max(span, 1e-12)
    ly = np.log(y)

    # start: scan phi_c, linear least squares in (ln A, alpha) for each
    best: tuple[float, float, float, float] | None = None
    for pc in lo + span * (1.0 - np.geomspace(1.0, 1e-4, 200)):
        if pc >= top:
            continue
        lx = np.log(x - pc)
        if exponent is None:
            design = np.column_stack([np.ones_like(lx), lx]) / rel[:, None]
            coef, *_ = np.linalg.lstsq(design, ly / rel, rcond=None)
            lna, al = coef
            if not 0 < al <= 10:
                continue
        else:
            al = exponent
            lna = float(np.sum((ly - al * lx) / rel**2) / np.sum(1 / rel**2))
        chi = float(np.sum(((ly - lna - al * lx) / rel) ** 2))
        if best is None or chi < best[0]:
            best = (chi, pc, lna, al)
    if best is None:
        best = (math.inf, lo + 0.5 * span, float(np.mean(ly)), 1.0 if exponent is None else exponent)
    _, pc0, lna0, al0 = best

    if exponent is None:

        def model(xx: FloatArray, pc: float, lna: float, al: float) -> FloatArray:
            return lna + al * np.log(np.maximum(xx - pc, 1e-300))

        def jac(xx: FloatArray, pc: float, lna: float, al: float) -> FloatArray:
            dx = np.maximum(xx - pc, 1e-300)
            return np.column_stack([-al / dx, np.ones_like(xx), np.log(dx)])

        p0 = [pc0, lna0, al0]
        bnds = ([lo, -np.inf, 1e-6], [top, np.inf, 10.0])
    else:
        al_fixed = float(exponent)

        def model(xx: FloatArray, pc: float, lna: float) -> FloatArray:  # type: ignore[misc]
            return lna + al_fixed * np.log(np.maximum(xx - pc, 1e-300))

        def jac(xx: FloatArray, pc: float, lna: float) -> FloatArray:  # type: ignore[misc]
            dx = np.maximum(xx - pc, 1e-300)
            return np.column_stack([-al_fixed / dx, np.ones_like(xx)])

        p0 = [pc0, lna0]
        bnds = ([lo, -np.inf], [top, np.inf])
    p0[0] = min(max(p0[0], lo), top)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        popt, pcov = optimize.curve_fit(
            model,
            x,
            ly,
            p0=p0,
            sigma=rel,
            absolute_sigma=absolute,
            bounds=bnds,
            jac=jac,
            x_scale="jac",
            max_nfev=20000,
        )
    pc, lna = float(popt[0]), float(popt[1])
    al = float(popt[2]) if exponent is None else float(exponent)
    amp = math.exp(lna)
    full = np.zeros((3, 3))
    k = len(popt)
    full[:k, :k] = pcov
    t = np.diag([1.0, amp, 1.0])
    cov = t @ full @ t.T
    err = _errors_from_cov(cov)
    resid = (ly - model(x, *popt)) / rel
    dof = x.size - k
    chi2 = float(np.sum(resid**2) / dof) if dof > 0 else math.nan
    return FlowCurveJammingFit(
        pc, float(err[0]), amp, float(err[1]), al, float(err[2]) if exponent is None else 0.0, cov, chi2, int(x.size)
    )
