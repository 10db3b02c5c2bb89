"""Broken pipes handled as Unix tools do: ``polyroute ... | head`` ends quietly."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

#: Exit code of a process ended by SIGPIPE (128 + 13), as a shell reports it.
EXIT_BROKEN_PIPE = 141


def run_piped(func: Callable[[], int]) -> int:
    """Run ``func`` and flush stdout; a reader that stopped early gives a quiet 141.

    stdout is pointed at ``/dev/null`` afterwards, so the interpreter's own flush at exit does
    not print ``Exception ignored ... BrokenPipeError`` either.
    """
    try:
        code = func()
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE
