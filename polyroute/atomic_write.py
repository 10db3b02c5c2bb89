"""Atomic file writes: a temporary file in the target's folder, fsync, then ``os.replace``.

Every file polyroute writes for a user (HTML pages, study JSON, plots, the decomposition cache)
goes through :func:`atomic_file` or :func:`write_atomic`, so a crash, a kill or a full disk leaves
either the old file or the new one, never a torn one, and never a temporary file behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from polyroute.errors import PolyrouteError

#: Permissions of a written file (``mkstemp`` makes it 0600).
FILE_MODE = 0o644


@contextlib.contextmanager
def atomic_file(
    target: str | os.PathLike[str],
    *,
    binary: bool = False,
    error: type[PolyrouteError] = PolyrouteError,
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``target``; on a clean exit it replaces ``target``.

    The data is flushed and fsynced before the rename, and the folder is fsynced after it. Any
    exception inside the block, or while finishing, removes the temporary file and leaves
    ``target`` as it was.

    Args:
        target: the file to write.
        binary: yield a binary handle (default: text, UTF-8).
        error: the :class:`PolyrouteError` subclass an ``OSError`` is re-raised as.

    Raises:
        PolyrouteError: (``error``) the folder is missing or not writable, or a write failed
            (for example the disk is full); the message names the file.
    """
    path = Path(target)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise error(f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise error(f"cannot write into {str(folder)!r}: {exc.strerror or exc}") from exc
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else _TEXT)) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, FILE_MODE)
        os.replace(tmp_name, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        if isinstance(exc, OSError):
            raise error(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
        raise
    _fsync_folder(folder)


def write_atomic(
    target: str | os.PathLike[str],
    data: str | bytes,
    *,
    error: type[PolyrouteError] = PolyrouteError,
) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``target`` atomically; returns the path.

    Raises:
        PolyrouteError: (``error``) as :func:`atomic_file`.
    """
    with atomic_file(target, binary=isinstance(data, bytes), error=error) as handle:
        handle.write(data)
    return Path(target)


_TEXT = {"encoding": "utf-8", "newline": "\n"}


def _fsync_folder(folder: Path) -> None:
    """Make the rename durable (POSIX); a platform that cannot open a folder is skipped."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
