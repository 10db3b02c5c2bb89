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


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_terminal_progress_draws_a_bar_per_stage_on_a_terminal():
    stream = _Terminal()
    with TerminalProgress(stream, keep_after_s=0.0) as bar:
        for k in range(4):  # one stage, named by the text before ':'
            bar(f"robot: step {k + 1}/4", k / 4)
        bar("robot: 4 steps", 1.0)
        bar("page: writing", 0.0)  # left unfinished: closed by the context manager
    text = stream.getvalue()
    assert "robot: step 1/4" in text and "%|" in text  # tqdm's live bar
    kept = [line.split("\r")[-1] for line in text.split("\n") if line.strip()]
    assert kept[0].startswith("robot") and "100%" in kept[0]
    assert kept[1].startswith("page") and "(stopped)" in kept[1]


def test_quick_stages_leave_no_line_on_a_terminal():
    stream = _Terminal()
    bar = TerminalProgress(stream, keep_after_s=60.0)
    bar("cables", 0.0)
    bar("cables", 1.0)
    assert "\n" not in stream.getvalue()  # the bar was drawn and cleared, nothing kept
