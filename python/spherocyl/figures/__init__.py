"""The figures of the study ``spherocyl`` reproduces, drawn from a folder of run files.

>>> from spherocyl import figures
>>> figures.make_quick_data("flow_curves", "data")             # doctest: +SKIP
>>> figures.flow_curves("data", "figs")                        # doctest: +SKIP
['figs/flow_curves.png', 'figs/flow_curves.pdf']

or, from a shell, ``python -m spherocyl.figures all --data data --out figs --quick``.

Every figure function takes a data folder (searched recursively for ``*.h5`` run files, which
are told apart by the configuration stored in them, not by their names) and an output folder,
and writes ``NAME.png`` and ``NAME.pdf`` there. :func:`draw` gives the
:class:`matplotlib.figure.Figure` itself. No pyplot state is used, so the module works under
any matplotlib backend (the command line selects Agg).

=============  =================================================================================
name           what it shows
=============  =================================================================================
flow_curves    shear stress vs strain rate per volume fraction, frictional and frictionless
               panels, and the scaling collapse of the frictionless curves
s2             nematic order S2 vs strain rate per volume fraction, frictional and frictionless
beta_xy        P(beta_xy), the distribution of the in-plane alignment angle, mu = 0 and mu > 0,
               with the peak angle marked
r_con          ratio of side to end contacts vs strain rate (the paper: AR = 0.1 near phi_c)
eta_sigma      Bagnold viscosity eta = sigma / rate^2 vs stress for several aspect ratios
phi_c          jamming density vs aspect ratio per friction coefficient, from compression-
               decompression cycles (with the pressure of the cycles alongside)
compress_cycle one compression-decompression cycle (the paper: frictionless AR = 0.1, phi 0.64
               to 0.74 and back): pressure, and end and side contacts per particle, vs phi
snapshot       particles projected on the flow-gradient (xy) plane, coloured by their local
               alignment s_i = (3 u_x^2 - 1) / 2
=============  =================================================================================

The quick data of a figure is its sweep file of the quick budget,
``spherocyl/paper/quick/NAME.toml`` (:func:`quick_datasets`; the same sweeps as
``python -m spherocyl.reproduce --budget quick``, so the two share their run files):
:func:`make_quick_data` runs it (small N, short strains) to draw the figure in about a minute
on two cores. These are smoke-test numbers: with N ~ 120 and strains of 0.2 the flow is far
from the paper's steady states (for example S2 stays at the level that a finite sample of
random axes has), so the quick figures show the layout and the analysis chain, not the
physics.

Units are the engine's: lengths in small-particle diameters, stresses in k_n / D_s, rates in
sqrt(k_n / m).

Modules: :mod:`.quick` (the quick data), :mod:`.data` (reading a data folder),
:mod:`.drawing` (names, sizes and shared drawing helpers), the figures by group
(:mod:`.rheology`: flow_curves, eta_sigma; :mod:`.alignment`: s2, beta_xy, snapshot;
:mod:`.contacts`: r_con; :mod:`.jamming`: phi_c, compress_cycle), :mod:`.api` (the figures by
name) and :mod:`.cli` (the command line, also ``python -m spherocyl.figures``).
"""

from .api import beta_xy, compress_cycle, draw, eta_sigma, flow_curves, make, phi_c, r_con, s2, snapshot
from .cli import main
from .data import FigureDataError, Runs, load_runs, restrict
from .drawing import DPI, FIGURE_SIZES, FIGURES
from .quick import make_quick_data, quick_datasets

__all__ = [
    "DPI",
    "FIGURES",
    "FIGURE_SIZES",
    "FigureDataError",
    "Runs",
    "beta_xy",
    "compress_cycle",
    "draw",
    "eta_sigma",
    "flow_curves",
    "load_runs",
    "main",
    "make",
    "make_quick_data",
    "phi_c",
    "quick_datasets",
    "r_con",
    "restrict",
    "s2",
    "snapshot",
]
