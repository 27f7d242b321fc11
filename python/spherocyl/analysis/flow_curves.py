"""Flow curves: the Bagnold viscosity, Herschel-Bulkley fits, local exponents and the
shear-thickening onset."""

import math
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple, Optional

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, special

from ._arrays import FloatArray, FloatOrArray, _errors_from_cov, _positive_1d, _scalar_or_array

#: The exponent of Bagnold scaling, ``sigma ~ gd**2`` (inertial flow of hard particles).
BAGNOLD_EXPONENT = 2.0


def bagnold_viscosity(sigma: ArrayLike, rate: ArrayLike) -> FloatOrArray:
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

    def __call__(self, rate: ArrayLike) -> FloatOrArray:
        """The fitted stress at ``rate``."""
        r = np.asarray(rate, dtype=float)
        return _scalar_or_array(self.sigma_y + self.c * r**self.exponent)


def _hb_initial_guess(rate: FloatArray, sigma: FloatArray, rel: FloatArray) -> tuple[float, float, float]:
    """Starting point for the HB fit: a scan over the exponent, with the best nonnegative
    ``(sigma_y, c)`` for each in relative residuals (a linear problem)."""
    best: Optional[tuple[float, float, float, float]] = None
    target = 1.0 / rel
    for x in np.linspace(0.05, 3.0, 60):
        design = np.column_stack([1.0 / sigma, rate**x / sigma]) / rel[:, None]
        scale = np.linalg.norm(design, axis=0)  # columns differ by many decades
        coef, res = optimize.nnls(design / scale, target)
        coef = coef / scale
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
    sigma_err: Optional[ArrayLike] = None,
    p0: Optional[tuple[float, float, float]] = None,
    *,
    exponent_bounds: tuple[float, float] = (0.0, 10.0),
) -> HerschelBulkleyFit:
    """Fits the Herschel-Bulkley law ``sigma = sigma_y + c * rate**exponent`` to a flow curve.

    The flow curves span several decades of rate and stress, so the fit is made on
    ``ln sigma``: the residuals are ``ln sigma_i - ln(sigma_y + c rate_i**x)``, i.e. relative
    residuals, and every decade weighs the same. ``c`` is fitted as ``ln c`` (so it stays
    positive and is scaled like the data) and converted back, with its covariance, at the end.
    ``sigma_y >= 0`` is a bound of the fit (below jamming the fit may sit at ``sigma_y = 0``;
    its error, from the curvature at the bound, is then only indicative).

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
