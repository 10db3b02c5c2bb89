"""A wall-clock bound on Python work in the calling thread, without a second process.

``with Deadline(seconds): ...`` raises :class:`TimeUp` in the thread that entered it once
``seconds`` have passed: a timer thread schedules the exception with the CPython C API
(``PyThreadState_SetAsyncExc``), so it is raised between two bytecodes of whatever Python code
runs then, as ``KeyboardInterrupt`` is. A long call into compiled code finishes first. When the
block ends, the timer is cancelled and joined (nothing is left running) and an exception that
was scheduled but not yet raised is withdrawn.
"""

from __future__ import annotations

import ctypes
import numbers
import threading
from types import TracebackType

from polyroute.errors import PolyrouteError

_API = ("PyThreadState_SetAsyncExc", ctypes.pythonapi)
#: Schedule an exception in a thread, and withdraw one (the same C function, NULL exception).
_schedule = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.py_object)(_API)
_withdraw = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(_API)


class TimeUp(BaseException):
    """Raised inside a :class:`Deadline` block when its time is up.

    A ``BaseException``, so that the ``except Exception`` of the code it interrupts does not
    swallow it; the owner of the deadline turns it into its own error.
    """


class TimeLimitError(PolyrouteError, ValueError):
    """A time limit that is not a positive number of seconds."""


class Deadline:
    """Context manager: :class:`TimeUp` in this thread after ``seconds`` (``None``: never).

    Raises:
        TimeLimitError: ``seconds`` is not ``None`` or a positive number (NaN, a boolean, a
            string); ``name`` is how the message calls it.
    """

    def __init__(self, seconds: float | None, *, name: str = "time_limit_s") -> None:
        if seconds is not None and (
            not isinstance(seconds, numbers.Real)
            or isinstance(seconds, bool)
            or not seconds > 0  # NaN too
        ):
            raise TimeLimitError(
                f"{name} must be a positive number of seconds (or None: no limit), got {seconds!r}"
            )
        # threading's timer takes at most TIMEOUT_MAX (~292 years): a longer one is none
        self.seconds = None if seconds is None or seconds >= threading.TIMEOUT_MAX else seconds
        self._lock = threading.Lock()
        self._done = False
        self._fired = False
        self._thread_id = threading.get_ident()
        self._timer: threading.Timer | None = None

    @property
    def fired(self) -> bool:
        """Whether the time ran out (the block may still have finished first)."""
        return self._fired

    def __enter__(self) -> Deadline:
        self._thread_id = threading.get_ident()
        if self.seconds is not None:
            self._timer = threading.Timer(float(self.seconds), self._fire)
            self._timer.daemon = True
            self._timer.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        with self._lock:
            self._done = True
            fired = self._fired
        if self._timer is not None:
            self._timer.cancel()
            if self._timer is not threading.current_thread():
                self._timer.join()
        if fired and exc_type is not TimeUp:
            _withdraw(self._thread_id, None)  # scheduled, not raised: the block finished first

    def _fire(self) -> None:
        with self._lock:
            if self._done:
                return
            self._fired = True
            _schedule(self._thread_id, TimeUp)
