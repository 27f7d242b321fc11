"""The figures by name: :func:`draw` (a matplotlib Figure), :func:`make` (PNG and PDF files)
and one function per figure."""

from __future__ import annotations

import os
from typing import Any, Callable

from .alignment import _draw_beta_xy, _draw_s2, _draw_snapshot
from .contacts import _draw_r_con
from .data import Runs, load_runs
from .drawing import _check_name, _save
from .jamming import _draw_compress_cycle, _draw_phi_c
from .rheology import _draw_eta_sigma, _draw_flow_curves


_DRAW: dict[str, Callable[..., Any]] = {
    "flow_curves": _draw_flow_curves,
    "s2": _draw_s2,
    "beta_xy": _draw_beta_xy,
    "r_con": _draw_r_con,
    "eta_sigma": _draw_eta_sigma,
    "phi_c": _draw_phi_c,
    "compress_cycle": _draw_compress_cycle,
    "snapshot": _draw_snapshot,
}


def draw(name: str, data_dir: str | os.PathLike | Runs, **options: Any):
    """The :class:`matplotlib.figure.Figure` of figure ``name`` from the runs in ``data_dir``
    (a folder, or what :func:`load_runs` returned). ``options`` are those of the figure's
    function (``ar=``, ``mu=``, ...)."""
    _check_name(name, allow_all=False)
    runs = data_dir if isinstance(data_dir, Runs) else load_runs(data_dir)
    return _DRAW[name](runs, **options)


def make(name: str, data_dir: str | os.PathLike | Runs, out_dir: str | os.PathLike, **options: Any) -> list[str]:
    """Draws figure ``name`` and writes ``NAME.png`` and ``NAME.pdf`` into ``out_dir``; returns
    their paths."""
    fig = draw(name, data_dir, **options)
    return _save(fig, out_dir, name)


def flow_curves(data_dir, out_dir, *, ar: float | None = 1.0, mu: float | None = 1.0) -> list[str]:
    """Shear stress sigma vs strain rate, one curve per volume fraction: the frictional runs
    (friction coefficient nearest ``mu``) and the frictionless ones side by side, at the aspect
    ratio nearest ``ar``, with a Bagnold sigma ~ rate^2 guide; and the scaling plot of the
    frictionless curves, sigma |phi - phi_c|^-a against rate |phi - phi_c|^-b, with phi_c, a, b
    from :func:`spherocyl.analysis.fit_scaling_collapse` (it needs two curves on each side of
    phi_c; otherwise the panel says why it is empty). Returns the PNG and PDF paths."""
    return make("flow_curves", data_dir, out_dir, ar=ar, mu=mu)


def s2(data_dir, out_dir, *, ar: float | None = 1.0, mu: float | None = 1.0) -> list[str]:
    """Nematic order S2 (largest eigenvalue of the time-averaged order tensor) vs strain rate per
    volume fraction, frictional and frictionless panels, at the aspect ratio nearest ``ar``. The
    dashed line is the mean S2 of N random axes, the finite-size floor of S2."""
    return make("s2", data_dir, out_dir, ar=ar, mu=mu)


def beta_xy(data_dir, out_dir, *, ar: float | None = 1.0, mu: float | None = 1.0,
            phi: float | None = None, rate: float | None = None) -> list[str]:
    """P(beta_xy) for mu = 0 (top) and the friction nearest ``mu`` (bottom), at the aspect ratio
    nearest ``ar``, in the fluid regime (by default the lowest density and rate present), with
    its peak angle (:func:`spherocyl.analysis.beta_xy_peak`) and the isotropic level 1/180."""
    return make("beta_xy", data_dir, out_dir, ar=ar, mu=mu, phi=phi, rate=rate)


def r_con(data_dir, out_dir, *, ar: float | None = 0.1) -> list[str]:
    """R_con = side / end contacts per particle vs strain rate for every (mu, phi) at the aspect
    ratio nearest ``ar``, with the surface-area ratio AR as reference (the paper's explanation of
    the frictional value)."""
    return make("r_con", data_dir, out_dir, ar=ar)


def eta_sigma(data_dir, out_dir, *, mu: float | None = 1.0, onset_window: int = 2) -> list[str]:
    """Bagnold viscosity eta = sigma / rate^2 vs sigma for every (AR, phi) with the friction
    nearest ``mu``; stars mark the shear-thickening onset stress where
    :func:`spherocyl.analysis.thickening_onset_stress` finds one (local exponents between
    ``onset_window`` neighbouring rates: 2, the plain difference, suits grids of two or three
    rates per decade)."""
    return make("eta_sigma", data_dir, out_dir, mu=mu, onset_window=onset_window)


def phi_c(data_dir, out_dir) -> list[str]:
    """Jamming density phi_c vs AR per mu, from the compression runs' ``jamming_density`` (left:
    their pressure along the cycle). A cycle whose decompression never unjams (or that never
    jams) gives a bound, drawn as an open triangle at the end of its range."""
    return make("phi_c", data_dir, out_dir)


def compress_cycle(data_dir, out_dir, *, ar: float | None = 0.1, mu: float | None = 0.0) -> list[str]:
    """One compression-decompression cycle (aspect ratio nearest ``ar``, friction nearest
    ``mu``): pressure vs phi on both branches with the jamming density, and the end and side
    contacts per particle with their ratio along the decompression branch."""
    return make("compress_cycle", data_dir, out_dir, ar=ar, mu=mu)


def snapshot(data_dir, out_dir, *, mu: float | None = 1.0, rate: float | None = None) -> list[str]:
    """The last snapshot of one run per aspect ratio (up to three), friction nearest ``mu``, at
    the lowest rate (or ``rate``) and the density with the largest S2 there (the paper's choice):
    each spherocylinder is its spine projected on the xy plane, drawn as a line with round caps
    as wide as its diameter, coloured by s_i."""
    return make("snapshot", data_dir, out_dir, mu=mu, rate=rate)
