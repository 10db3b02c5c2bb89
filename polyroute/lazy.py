"""Modules imported on first use (the compiled kernels load numba, which takes about a second)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType


def lazy_module(name: str) -> Callable[[], ModuleType]:
    """A function returning module ``name``, imported on its first call (later: one check)."""
    module: ModuleType | None = None

    def get() -> ModuleType:
        nonlocal module
        if module is None:
            module = importlib.import_module(name)
        return module

    return get
