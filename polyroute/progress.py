"""Progress reporting for long stages: a callback type and a terminal bar for the CLI."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

#: ``progress(stage, fraction)`` with ``fraction`` in [0, 1]; called from long-running stages.
ProgressCallback = Callable[[str, float], None]


def no_progress(stage: str, fraction: float) -> None:
    """A progress callback that does nothing."""


class TerminalProgress:
    """Draws ``stage [#####-----] 50% 3.2 s`` on one line of a terminal stream (stderr).

    On a stream that is not a terminal (a log file, CI) only finished stages are written, one
    line each.
    """

    def __init__(self, stream: TextIO | None = None, *, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.width = width
        self._start = time.perf_counter()
        self._last_done = ""

    def __call__(self, stage: str, fraction: float) -> None:
        """Redraw the bar for ``stage`` at ``fraction``."""
        fraction = min(max(float(fraction), 0.0), 1.0)
        filled = int(round(fraction * self.width))
        elapsed = time.perf_counter() - self._start
        line = (
            f"\r{stage[:40]:<40} [{'#' * filled}{'-' * (self.width - filled)}] "
            f"{fraction * 100:3.0f}% {elapsed:6.1f} s"
        )
        if self.stream.isatty():
            self.stream.write(line + ("\n" if fraction >= 1.0 else ""))
            self.stream.flush()
        elif fraction >= 1.0 and stage != self._last_done:
            self.stream.write(line.lstrip("\r") + "\n")
            self.stream.flush()
            self._last_done = stage


def announce_kernel_compile(module_file: str, what: str) -> bool:
    """Log, once per machine, that importing ``module_file`` compiles its numba kernels.

    Numba keeps compiled kernels in the module's ``__pycache__`` (or, when it is set, under
    ``NUMBA_CACHE_DIR``); when no cache index of the module is found there, the import is about
    to compile for tens of seconds, and a user deserves to know why nothing happens. The message
    goes to the ``polyroute`` logger at INFO (the CLI shows it). Returns whether it was logged.
    """
    import logging
    import os
    from pathlib import Path

    source = Path(module_file)
    pattern = f"{source.stem}.*.nbi"
    # numba uses NUMBA_CACHE_DIR instead of __pycache__ when it is set
    place = Path(os.environ.get("NUMBA_CACHE_DIR") or source.parent / "__pycache__")
    if place.is_dir() and next(place.rglob(pattern), None) is not None:
        return False
    logging.getLogger("polyroute").info(
        "compiling the %s kernels for this machine (once, about half a minute; later runs load "
        "them from the cache)",
        what,
    )
    return True
