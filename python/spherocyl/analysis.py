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
from typing import NamedTuple, Optional, Union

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
#: A float for scalar input, an array otherwise.
FloatOrArray = Union[float, FloatArray]

#: The exponent of Bagnold scaling, ``sigma ~ gd**2`` (inertial flow of hard particles).
BAGNOLD_EXPONENT = 2.0


# ----------------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------------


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


# ----------------------------------------------------------------------------------------------
# flow curves
# ----------------------------------------------------------------------------------------------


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


def local_alignment(u: ArrayLike) -> FloatOrArray:
    """Local alignment with the flow, ``s_i = (3 u_ix^2 - 1) / 2`` (paper, Eq. 4).

    The ``(x, x)`` entry of the particle's own order tensor: 1 along the flow direction x,
    -1/2 perpendicular to it, 0 at the magic angle. ``u``: ``(..., 3)``, normalised here.
    """
    a = _unit_axes(u)
    return _scalar_or_array(1.5 * a[..., 0] ** 2 - 0.5)


def beta_xy(u: ArrayLike) -> FloatOrArray:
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


def side_end_ratio(side: ArrayLike, end: ArrayLike) -> FloatOrArray:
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
    sigma_y_err: Optional[ArrayLike] = None,
    *,
    exponent: Optional[float] = None,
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

    # start: scan phi_c, weighted linear least squares in (ln A, alpha) for each candidate
    pcs = lo + span * (1.0 - np.geomspace(1.0, 1e-4, 200))
    pcs = pcs[pcs < top]
    wts = 1.0 / rel**2
    lx = np.log(x[None, :] - pcs[:, None])  # (candidates, points)
    sw = wts.sum()
    sx, sy = lx @ wts, float(ly @ wts)
    if exponent is None:
        sxx, sxy = (lx**2) @ wts, lx @ (wts * ly)
        with np.errstate(divide="ignore", invalid="ignore"):
            als = (sw * sxy - sx * sy) / (sw * sxx - sx**2)
    else:
        als = np.full(pcs.size, float(exponent))
    lnas = (sy - als * sx) / sw
    chis = ((ly[None, :] - lnas[:, None] - als[:, None] * lx) ** 2) @ wts
    chis = np.where(np.isfinite(chis) & (als > 0) & (als <= 10), chis, np.inf)
    if pcs.size and np.isfinite(chis.min()):
        q = int(np.argmin(chis))
        best = (float(chis[q]), float(pcs[q]), float(lnas[q]), float(als[q]))
    else:
        best = (math.inf, lo + 0.5 * span, float(np.mean(ly)), 1.0 if exponent is None else float(exponent))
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
        pc,
        float(err[0]),
        amp,
        float(err[1]),
        al,
        float(err[2]) if exponent is None else 0.0,
        cov,
        chi2,
        int(x.size),
    )
