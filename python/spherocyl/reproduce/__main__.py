"""``python -m spherocyl.reproduce``: see :func:`spherocyl.reproduce.main`."""

import sys

from .cli import main

sys.exit(main())
