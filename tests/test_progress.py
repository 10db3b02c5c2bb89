from __future__ import annotations

import io
import logging

from polyroute.progress import TerminalProgress, announce_kernel_compile


def test_kernel_compile_is_announced_only_without_a_cache(tmp_path, monkeypatch, caplog):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    module = tmp_path / "kernels.py"
    module.write_text("")
    with caplog.at_level(logging.INFO, logger="polyroute"):
        assert announce_kernel_compile(str(module), "geometry")
    assert "compiling the geometry kernels" in caplog.text
    # numba's cache index beside the module: nothing to say
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "__pycache__" / "kernels.solve-12.py311.nbi").write_bytes(b"")
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="polyroute"):
        assert not announce_kernel_compile(str(module), "geometry")
    assert caplog.text == ""
    # or under NUMBA_CACHE_DIR, in numba's per-source subfolders
    other = tmp_path / "elsewhere.py"
    other.write_text("")
    cache = tmp_path / "cache" / "some" / "folder"
    cache.mkdir(parents=True)
    (cache / "elsewhere.fill-3.py311.nbi").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    assert not announce_kernel_compile(str(other), "routing")
    # with NUMBA_CACHE_DIR set, numba does not look in __pycache__: an empty one means a compile
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    assert announce_kernel_compile(str(module), "geometry")


def test_terminal_progress_writes_finished_stages_to_a_log():
    stream = io.StringIO()
    bar = TerminalProgress(stream)
    bar("decompose", 0.5)
    bar("decompose", 1.0)
    assert stream.getvalue().count("decompose") == 1
    assert "100%" in stream.getvalue()
