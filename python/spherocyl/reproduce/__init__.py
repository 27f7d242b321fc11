"""The reproduction of the study: run the sweeps behind every figure, draw the figures, fit.

``python -m spherocyl.reproduce --budget standard --out DIR`` runs every point of the budget's
sweeps that is not finished yet (interrupted ones resume from their checkpoints, finished ones
are read back), then writes into ``DIR``:

=====================  =========================================================================
``runs/``              the run files (H5MD), one per point, shared between the figures
``figures/NAME.png``   each figure (and ``.pdf``)
``fits.json``          every fitted or measured number behind the report, with its error
``results.csv``        one row per run: every configuration key and every averaged result
``report.md``          the numbers of ``fits.json`` as tables, and the compute spent
=====================  =========================================================================

The sweeps are the TOML files of ``spherocyl/paper/<budget>/`` (in the source tree also
``examples/paper/``), one per figure, each runnable on its own with ``spherocyl sweep FILE
--out-dir DIR/runs``. A point that two figures share (the S2 curves are the flow-curve runs) is
run once. Budgets:

``quick``     N = 100-120, strains of 0.2: a smoke test of the chain (about a minute on 2 cores)
``standard``  N = 1000, strain 0.5 + 1.5, rates 3e-4 to 3e-2, a few volume fractions per curve
``targeted``  the claims the standard budget left open: rates to 1e-4, three seeds near jamming,
              N = 4000 beside N = 1000, cycles in steps of 0.005, phi_c under shear (about 2.3 h
              on 2 cores)
``full``      the paper's ranges: rates 5e-5 to 5e-2, dense phi grids, strain 2 + 5, two seeds
              (for a GPU or a Dask cluster: ``--scheduler ADDRESS``)

``--plan`` prints the points and their cost in particle-steps without running anything.

Modules: :mod:`.points` (the sweep files, the points they expand to, running them),
:mod:`.fits` (every number, by figure), :mod:`.report` (``results.csv`` and ``report.md``),
:mod:`.pipeline` (:func:`reproduce`, the whole chain) and :mod:`.cli` (the command line, also
``python -m spherocyl.reproduce``).
"""

from .cli import main
from .fits import ONSET_WINDOW, select_matched_viscosity
from .pipeline import FIGURE_OPTIONS, reproduce
from .points import BUDGETS, Point, plan, run_points, sweep_files
from .report import results_table, write_report

__all__ = ["BUDGETS", "FIGURE_OPTIONS", "Point", "main", "plan", "reproduce", "sweep_files"]
