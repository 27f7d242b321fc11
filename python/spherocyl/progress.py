"""Progress of `Simulation.run` where the engine's terminal bar cannot show: in Jupyter
notebooks and when stderr is a pipe or a file.

``Simulation.run(progress=True)`` draws the engine's bar when ``sys.stderr`` is a terminal and
reports through :func:`reporter` otherwise: a tqdm bar (``tqdm.auto``, a widget in a notebook)
when tqdm is installed, else a plain line to ``sys.stderr`` at most every few seconds.
``progress`` may also be any object with the methods of :class:`LineProgress` (``start``,
``update``, ``note``, ``close``).
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


class LineProgress:
    """One line per report on ``stream`` (default ``sys.stderr`` at the time of the report):
    steps done of the total, percent and the engine's message, at most one line every
    ``min_seconds`` and always the last one."""

    def __init__(self, stream: TextIO | None = None, min_seconds: float = 2.0):
        self.stream = stream
        self.min_seconds = min_seconds
        self._last = -float("inf")
        self._total = 0

    def _write(self, text: str) -> None:
        out = self.stream if self.stream is not None else sys.stderr
        print(text, file=out, flush=True)

    def start(self, total: int) -> None:
        self._total = total

    def update(self, done: int, total: int, message: str) -> None:
        now = time.monotonic()
        if done < total and now - self._last < self.min_seconds:
            return
        self._last = now
        pct = 100.0 * done / total if total else 100.0
        self._write(f"{done}/{total} steps ({pct:.0f}%)  {message}")

    def note(self, text: str) -> None:
        self._write(text)

    def close(self, finished: bool) -> None:
        if not finished:
            self._write("stopped before the end")


class TqdmProgress:
    """The same reports as a ``tqdm.auto`` bar (a widget in Jupyter, text elsewhere)."""

    def __init__(self) -> None:
        from tqdm.auto import tqdm

        self._tqdm = tqdm
        self._bar: Any = None

    def start(self, total: int) -> None:
        self._bar = self._tqdm(total=total, unit="step", unit_scale=True)

    def update(self, done: int, total: int, message: str) -> None:
        if self._bar is None:
            self.start(total)
        self._bar.n = done
        self._bar.set_postfix_str(message, refresh=False)
        self._bar.refresh()

    def note(self, text: str) -> None:
        if self._bar is not None:
            self._tqdm.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self, finished: bool) -> None:
        if self._bar is not None:
            self._bar.close()


def _in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    try:
        ip = shell.get_ipython()  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 (any IPython failure means: not a notebook)
        return False
    return ip is not None and "IPKernelApp" in getattr(ip, "config", {})


def reporter() -> Any:
    """What ``progress=True`` reports through: ``None`` when ``sys.stderr`` is a terminal
    outside a notebook (the engine draws its own bar there), else a :class:`TqdmProgress` if
    tqdm is installed, else a :class:`LineProgress`."""
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):
        tty = False
    if tty and not _in_notebook():
        return None
    try:
        return TqdmProgress()
    except ImportError:
        return LineProgress()
