"""``python -m spherocyl.figures``: see :func:`spherocyl.figures.main`."""

import sys

import matplotlib

matplotlib.use("Agg")

from .cli import main  # noqa: E402 (after the backend is chosen)

sys.exit(main())
