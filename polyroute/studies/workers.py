"""Local worker processes that die with their driver, even when it is killed with ``kill -9``.

A ``ProcessPoolExecutor`` worker waits on a queue whose both ends it holds, so it never sees its
driver go: killed drivers left their workers running trials (and then idling) for good. Each
worker here is started with :func:`die_with_parent`, which asks Linux to kill it when its parent
dies (``PR_SET_PDEATHSIG``) and, on every POSIX system, watches its parent id from a thread and
exits once it changes (the worker was re-parented: its driver is gone).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

#: How often a worker checks that its driver is alive [s].
WATCH_INTERVAL_S = 0.5
_PR_SET_PDEATHSIG = 1


def local_pool(workers: int) -> ProcessPoolExecutor:
    """A spawn-context process pool whose workers end when this process ends."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    )


def die_with_parent(parent_pid: int) -> None:
    """Make this process end when the process ``parent_pid`` (its parent) ends."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watcher below still works
            pass
    if os.getppid() != parent_pid:  # the driver died before the request took effect
        os._exit(1)
    watcher = threading.Thread(
        target=_watch, args=(parent_pid,), name="polyroute-driver-watch", daemon=True
    )
    watcher.start()


def _watch(parent_pid: int) -> None:
    stop = threading.Event()
    while not stop.wait(WATCH_INTERVAL_S):
        if os.getppid() != parent_pid:
            os._exit(1)
