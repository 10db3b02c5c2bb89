"""How the kinematic kernels are compiled: numba, with one cache stamp for the whole package.

Numba stamps a cached kernel with the source of its own file only, so a kernel calling one from
another file would keep stale machine code after that file changed (numba issue #1833). Here
every entry point (:func:`kernel`, an explicit signature, compiled on import) is cached with the
SHA-256 digest of every module of this package as its stamp: a change to any of them recompiles
all the entry points, and nothing else does. Helpers are plain ``njit`` functions compiled into
the entry points that call them. The cache lives where numba's would (``NUMBA_CACHE_DIR``, the
package's ``__pycache__``, the user's cache folder).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

from numba import njit
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)

from polyroute.progress import announce_kernel_compile

announce_kernel_compile(str(Path(__file__).with_name("settle.py")), "kinematic cable")

#: Array types of the signatures: 1-, 2- and 3-d float64, 1-d int64, 1-d bool (C order).
F1, F2, F3 = "float64[::1]", "float64[:, ::1]", "float64[:, :, ::1]"
I1, B1 = "int64[::1]", "boolean[::1]"
#: The fixture geometry every kernel takes, in this order: planes, boxes, index, grid.
GEOMETRY = f"{F3}, {F2}, {I1}, {F1}"


@cache
def package_digest() -> bytes:
    """SHA-256 over the sources of this package's modules, in name order."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.digest()


class _PackageStamp:
    def get_source_stamp(self) -> bytes:
        return package_digest()


class _UserProvided(_PackageStamp, UserProvidedCacheLocator):
    pass


class _InTree(_PackageStamp, InTreeCacheLocator):
    pass


class _UserWide(_PackageStamp, UserWideCacheLocator):
    pass


class _PackageCacheImpl(CompileResultCacheImpl):
    _locator_classes = [_UserProvided, _InTree, _UserWide]


class _PackageCache(FunctionCache):
    _impl_class = _PackageCacheImpl


def kernel(signature: str) -> Callable[[Callable[..., Any]], Any]:
    """``njit(signature, cache=True, nogil=True)``, stamped with :func:`package_digest`."""

    def compiled(py_func: Callable[..., Any]) -> Any:
        dispatcher = njit(nogil=True)(py_func)
        dispatcher._cache = _PackageCache(py_func)  # what enable_caching() does, our stamp
        dispatcher.compile(signature)
        dispatcher.disable_compile()
        return dispatcher

    return compiled
