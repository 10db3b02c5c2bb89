"""The on-first-use module import the compiled stages go through."""

from __future__ import annotations

import importlib
import sys

from polyroute.lazy import lazy_module


def test_lazy_module_imports_on_the_first_call_only(monkeypatch):
    calls = []
    real = importlib.import_module
    monkeypatch.setattr(importlib, "import_module", lambda name: calls.append(name) or real(name))
    get = lazy_module("json")
    assert calls == []  # nothing imported when made
    assert get() is sys.modules["json"]
    assert get() is get()
    assert calls == ["json"]
