"""Another checkout's ``polyroute`` imported beside ours, for side-by-side benchmarks.

``--baseline DIR`` names a directory holding another checkout's ``polyroute`` package (for
example from ``git archive <commit> polyroute | tar -x -C DIR``). Its modules are imported under
the name ``polyroute`` and then taken out of ``sys.modules`` again, so that ours stay the
``polyroute`` of this process; their functions keep their own module globals. A checkout imports
some modules lazily, inside functions (``from polyroute.routing import compiled``): run it inside
:func:`active`, or it gets ours. A benchmark with a baseline calls :func:`compile_both_here`
first (numba kernels of two checkouts must be compiled in one process).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import SimpleNamespace


def _polyroute_modules() -> dict[str, object]:
    return {k: v for k, v in sys.modules.items() if k == "polyroute" or k.startswith("polyroute.")}


def load_checkout(directory: str | None, modules: Sequence[str]) -> SimpleNamespace:
    """``polyroute.<m>`` for each of ``modules`` from ``directory`` (ours if ``None``).

    The namespace has one attribute per module, ``name`` (``"ours"`` or ``"before"``) and
    ``sys_modules`` (``None`` for ours).
    """
    if directory is None:
        loaded = {m: importlib.import_module(f"polyroute.{m}") for m in modules}
        return SimpleNamespace(**loaded, name="ours", sys_modules=None)
    ours = _polyroute_modules()
    for k in ours:
        del sys.modules[k]
    sys.path.insert(0, directory)
    try:
        loaded = {m: importlib.import_module(f"polyroute.{m}") for m in modules}
        root = Path(next(iter(loaded.values())).__file__).resolve()
        if not root.is_relative_to(Path(directory).resolve()):
            raise SystemExit(f"--baseline {directory}: no polyroute package there")
    finally:
        sys.path.remove(directory)
        theirs = _polyroute_modules()
        for k in theirs:
            del sys.modules[k]
        sys.modules.update(ours)
    return SimpleNamespace(**loaded, name="before", sys_modules=theirs)


@contextlib.contextmanager
def active(pkg: SimpleNamespace) -> Iterator[None]:
    """Make ``pkg``'s modules the ``polyroute`` of ``sys.modules`` while inside.

    What it imports while active is kept with it. Ours (``sys_modules`` ``None``): no change.
    """
    if pkg.sys_modules is None:
        yield
        return
    ours = _polyroute_modules()
    for k in ours:
        del sys.modules[k]
    sys.modules.update(pkg.sys_modules)
    try:
        yield
    finally:
        pkg.sys_modules = _polyroute_modules()
        for k in pkg.sys_modules:
            del sys.modules[k]
        sys.modules.update(ours)


_FRESH_FLAG = "POLYROUTE_BENCH_ONE_NUMBA_PROCESS"


def compile_both_here() -> None:
    """Run this benchmark again in a child process with an empty numba cache, and exit with it.

    numba names a compiled function's environment (its constants) after the module, the
    function, its types and a counter of the process that compiled it. Two checkouts' kernels
    loaded from caches made by different processes can get the same name, and then one runs
    with the other's constants (``SystemError: ... returned a result with an exception set``).
    Compiled in one process, the counter tells them apart; that costs the compile time of both
    (about a minute). The child's cache is removed afterwards. In the child: no change.
    """
    if os.environ.get(_FRESH_FLAG) == "1":
        return
    cache = tempfile.mkdtemp(prefix="polyroute-bench-numba-")
    try:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, **{_FRESH_FLAG: "1"})
        code = subprocess.call([sys.executable, *sys.argv], env=env)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    raise SystemExit(code)
