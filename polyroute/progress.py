"""Progress reporting for long stages: a callback type and a terminal bar for the CLI."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

#: ``progress(stage, fraction)`` with ``fraction`` in [0, 1]; called from long-running stages.
ProgressCallback = Callable[[str, float], None]


def no_progress(stage: str, fraction: float) -> None:
    """A progress callback that does nothing."""


class NullProgress:
    """A progress callback and context manager that shows nothing (``--quiet``)."""

    def __call__(self, stage: str, fraction: float) -> None:
        """Ignore the call."""

    def close(self) -> None:
        """Nothing to close."""

    def __enter__(self) -> NullProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


class TerminalProgress:
    """Shows each stage of ``progress(stage, fraction)`` calls on a stream (stderr).

    A stage is named by the text before its first ``:`` (``"robot: m1.2 grasp"`` is stage
    ``robot``, the rest its detail); a new name, or a fraction that goes back, starts the next
    stage. On a terminal each stage is a live ``tqdm`` bar with its elapsed and remaining time,
    which is replaced, once the stage ends, by one kept line when it took ``keep_after_s`` or
    more (quick stages leave nothing). On a stream that is not a terminal (a log file, CI) only
    finished stages are written, one line each. Call :meth:`close` (or use it as a context
    manager) when the work stops early, so an unfinished bar does not linger.
    """

    def __init__(self, stream: TextIO | None = None, *, keep_after_s: float = 1.0) -> None:
        self.stream = stream or sys.stderr
        self.keep_after_s = keep_after_s
        self._tty = _isatty(self.stream)
        self._bar: Any = None
        self._key: str | None = None
        self._stage = ""
        self._fraction = 0.0
        self._started = 0.0

    def __call__(self, stage: str, fraction: float) -> None:
        """Show ``stage`` at ``fraction`` (in [0, 1]; 1 ends the stage)."""
        fraction = min(max(float(fraction), 0.0), 1.0)
        key = stage.split(":", 1)[0].strip()
        if self._key is not None and (key != self._key or fraction < self._fraction):
            self._end(finished=False)
        if self._key is None:
            self._start(key, stage)
        self._stage, self._fraction = stage, fraction
        if self._bar is not None:
            self._bar.set_description_str(stage[:48], refresh=False)
            self._bar.update(round(fraction * _STEPS) - self._bar.n)
        if fraction >= 1.0:
            self._end(finished=True)

    def close(self) -> None:
        """End the current stage as it is (an interrupted run)."""
        if self._key is not None:
            self._end(finished=False)

    def __enter__(self) -> TerminalProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start(self, key: str, stage: str) -> None:
        self._key, self._started, self._fraction = key, time.perf_counter(), 0.0
        if self._tty:
            from tqdm import tqdm

            self._bar = tqdm(
                total=_STEPS,
                desc=stage[:48],
                file=self.stream,
                leave=False,
                dynamic_ncols=True,
                mininterval=0.1,
                bar_format="{desc:<48} {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
            )

    def _end(self, *, finished: bool) -> None:
        elapsed = time.perf_counter() - self._started
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        keep = elapsed >= self.keep_after_s if self._tty else finished
        if keep:
            what = "100%" if finished else f"{self._fraction * 100:3.0f}% (stopped)"
            self.stream.write(f"{(self._key or '')[:48]:<48} {what} {elapsed:6.1f} s\n")
            self.stream.flush()
        self._key = None


#: Resolution of a bar (a stage's fraction is shown in steps of 0.1%).
_STEPS = 1000


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or odd stream
        return False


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
