"""Atomic writes: a full disk or a crash leaves the old file and no temporary file behind."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from polyroute.atomic_write import atomic_file, write_atomic
from polyroute.decomposition import cache as decomposition_cache
from polyroute.decomposition.base import Decomposition
from polyroute.errors import CacheError, PolyrouteError


def _full_disk(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


class _FullDisk:
    """A file whose writes fail as on a full disk once ``room`` bytes are written."""

    def __init__(self, handle, room: int) -> None:
        self.handle, self.room = handle, room

    def write(self, data):
        if len(data) > self.room:
            self.handle.write(data[: self.room])
            self.handle.flush()
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= len(data)
        return self.handle.write(data)

    def __getattr__(self, name):
        return getattr(self.handle, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.handle.close()


def fill_the_disk(monkeypatch, room: int = 10) -> None:
    """Every file opened by the atomic writer holds ``room`` bytes, then ENOSPC."""
    real = os.fdopen
    monkeypatch.setattr(os, "fdopen", lambda *a, **k: _FullDisk(real(*a, **k), room))


def test_writes_text_and_bytes(tmp_path):
    target = tmp_path / "a.json"
    assert write_atomic(target, '{"a": 1}\n') == target
    assert target.read_text(encoding="utf-8") == '{"a": 1}\n'
    write_atomic(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert oct(target.stat().st_mode & 0o777) == "0o644"
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


@pytest.mark.parametrize("where", ["write", "fsync"])
def test_a_full_disk_keeps_the_old_file_and_no_temp_file(tmp_path, monkeypatch, where):
    target = tmp_path / "study.json"
    target.write_text("old", encoding="utf-8")
    if where == "write":
        fill_the_disk(monkeypatch)
    else:
        monkeypatch.setattr(os, "fsync", _full_disk)
    with pytest.raises(PolyrouteError, match="No space left") as info:
        write_atomic(target, "x" * 100_000)
    assert "study.json" in str(info.value)
    monkeypatch.undo()
    assert target.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["study.json"]


def test_an_error_inside_the_block_removes_the_temp_file(tmp_path):
    target = tmp_path / "plot.png"
    with pytest.raises(RuntimeError), atomic_file(target, binary=True) as handle:
        handle.write(b"half a plot")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


def test_a_missing_folder_is_a_clear_error(tmp_path):
    with pytest.raises(CacheError, match="does not exist"):
        write_atomic(tmp_path / "nope" / "x.json", "{}", error=CacheError)


def test_cache_write_on_a_full_disk_leaves_no_temp_file(tmp_path, monkeypatch):
    from polyroute.decomposition.base import ConvexCell

    cell = ConvexCell.from_points(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]))
    d = Decomposition(cells=(cell,), fixture_pieces=(), backend="corners", free_volume_m3=1 / 6)
    path = tmp_path / "entry.npz"
    decomposition_cache.save(path, d)
    good = path.read_bytes()
    fill_the_disk(monkeypatch, room=100)
    with pytest.raises(CacheError, match="No space left"):
        decomposition_cache.save(path, d)
    monkeypatch.undo()
    assert path.read_bytes() == good
    assert [p.name for p in tmp_path.iterdir()] == ["entry.npz"]
    assert decomposition_cache.load(path) is not None
