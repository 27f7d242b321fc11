"""Jamming densities: from a compression-decompression cycle (the engine's rule) and from
the yield stresses of the flow curves."""

import math
import warnings
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from .. import _core
from ._arrays import FloatArray, _errors_from_cov


def jamming_density_from_compression(
    phi: ArrayLike,
    pressure: ArrayLike,
    compressing: ArrayLike,
    jammed_pressure: float = 1e-6,
) -> float:
    """Jamming density from an isotropic compression-decompression cycle (no shear): the
    engine's rule (``protocol::jamming_density``, what ``CompressRun`` stores as the run's
    ``jamming_density``), on the stages in the order they were run:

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

    ``phi``, ``pressure`` and ``compressing`` (truthy while compressing) have one entry per
    stage. The error of this estimate is of the order of the step in phi (the paper:
    phi_c ~ 0.68-0.685 for AR = 0.1, "the error stems from the step-size").
    """
    p_phi = np.asarray(phi, dtype=float).ravel()
    p = np.asarray(pressure, dtype=float).ravel()
    comp = np.asarray(compressing, dtype=bool).ravel()
    if not (p_phi.shape == p.shape == comp.shape):
        raise ValueError("phi, pressure and compressing must have one entry per stage")
    return float(_core.jamming_density(p_phi, p, comp.astype(float), float(jammed_pressure)))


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
