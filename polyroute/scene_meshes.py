"""Mesh fixture files: read within the budgets of :class:`~polyroute.scene_schema.SceneLimits`.

The file's size (and a binary STL's face count, from its header) is checked before trimesh
reads it; the mesh it holds must then be a finite, watertight solid whose extent lies between
``min_size_m`` and ``max_size_m`` once scaled.
"""

from __future__ import annotations

import errno
import stat
import struct
from pathlib import Path

import numpy as np
import trimesh

from polyroute import bounded_json
from polyroute.errors import SceneError
from polyroute.scene_schema import SceneLimits

MESH_SUFFIXES = (".stl", ".obj", ".glb", ".gltf", ".ply", ".off")


def read_mesh(path: Path, where: str, *, scale: float, limits: SceneLimits) -> trimesh.Trimesh:
    """The watertight mesh in ``path``, scaled by ``scale`` to metres.

    Raises:
        SceneError: an unsupported type, a path the OS refuses, a file over the budget, or a
            mesh that is unreadable, empty, open, not finite, too small or too large.
    """
    shown = repr(str(path))
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(
            f"{where}: mesh file {path.name!r} has an unsupported type; valid: "
            f"{', '.join(MESH_SUFFIXES)}"
        )
    size = file_size(path, f"{where}: mesh file")
    if path.suffix.lower() == ".gltf":
        size += _gltf_buffer_bytes(path, where)
    if size > limits.max_mesh_file_bytes:
        raise SceneError(
            f"{where}: mesh file {shown} holds {size:,} bytes, over the budget; "
            f"{limits.raise_hint('max_mesh_file_bytes')}"
        )
    claimed = _binary_stl_faces(path, size)
    if claimed is not None and claimed > limits.max_mesh_faces:
        raise SceneError(
            f"{where}: mesh file {shown} declares {claimed:,} triangles, over the budget; "
            f"{limits.raise_hint('max_mesh_faces')}"
        )
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types on malformed files
        raise SceneError(
            f"{where}: cannot read mesh {shown}: {type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise SceneError(f"{where}: {shown} holds no triangle mesh")
    if len(loaded.faces) > limits.max_mesh_faces or len(loaded.vertices) > limits.max_mesh_faces:
        raise SceneError(
            f"{where}: mesh {shown} has {len(loaded.vertices):,} vertices and "
            f"{len(loaded.faces):,} faces, over the budget; {limits.raise_hint('max_mesh_faces')}"
        )
    if not np.all(np.isfinite(loaded.vertices)):
        raise SceneError(f"{where}: {shown} has NaN or infinite vertex coordinates")
    if not loaded.is_watertight:
        raise SceneError(
            f"{where}: mesh {shown} is not watertight ({len(loaded.faces)} faces, "
            f"open edges present); fixtures must be closed solids"
        )
    if loaded.volume < 0:
        loaded.invert()
    loaded.apply_scale(scale)
    extent = loaded.extents
    if extent.min() < limits.min_size_m or extent.max() > limits.max_size_m:
        raise SceneError(
            f"{where}: mesh {shown} scaled by {scale:g} spans {np.round(extent, 6).tolist()} m; "
            f"valid: every extent from min_size_m = {limits.min_size_m:g} m to max_size_m = "
            f"{limits.max_size_m:g} m (check 'scale': the file's units to metres)"
        )
    if not loaded.volume > limits.min_size_m**3:
        raise SceneError(
            f"{where}: mesh {shown} encloses {loaded.volume:.3g} m^3, too little to matter; "
            f"valid: a solid of at least {limits.min_size_m**3:g} m^3"
        )
    return loaded


def file_size(path: Path, what: str) -> int:
    """Size of the regular file at ``path``; a :class:`SceneError` if the OS refuses it."""
    try:
        info = path.stat()
    except ValueError as exc:  # an embedded NUL byte
        raise SceneError(f"{what} {str(path)!r} is not a valid path: {exc}") from None
    except OSError as exc:
        raise SceneError(f"{what} {str(path)!r} {os_reason(exc)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise SceneError(f"{what} {str(path)!r} is a directory, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise SceneError(f"{what} {str(path)!r} is not a regular file")
    return info.st_size


def os_reason(exc: OSError) -> str:
    """Why the OS refused a path, as the end of a sentence about it."""
    if exc.errno in (errno.ENOENT, errno.ENOTDIR):
        return "does not exist"
    if exc.errno == errno.ENAMETOOLONG:
        return "cannot be used: the name is too long for the file system"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "cannot be read: permission denied"
    return f"cannot be read: {exc.strerror or exc}"


def _binary_stl_faces(path: Path, size: int) -> int | None:
    """The face count a binary STL's header declares (``None`` for other files)."""
    if path.suffix.lower() != ".stl" or size < 84:
        return None
    try:
        with open(path, "rb") as handle:
            head = handle.read(84)
    except OSError as exc:
        raise SceneError(f"mesh file {str(path)!r} {os_reason(exc)}") from None
    if head[:5].lower() == b"solid" and size != 84 + 50 * struct.unpack("<I", head[80:84])[0]:
        return None  # ASCII STL
    return struct.unpack("<I", head[80:84])[0]


def _gltf_buffer_bytes(path: Path, where: str) -> int:
    """Total size of the external buffer files a ``.gltf`` names (read with it)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{where}: cannot read glTF file {str(path)!r}: {exc}") from None
    document = bounded_json.loads(text, what=f"{where}: {path.name}", error=SceneError)
    buffers = document.get("buffers", []) if isinstance(document, dict) else []
    total = 0
    for buffer in buffers if isinstance(buffers, list) else []:
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if isinstance(uri, str) and not uri.startswith("data:"):
            total += file_size(path.parent / uri, f"{where}: glTF buffer")
    return total


__all__ = ["MESH_SUFFIXES", "file_size", "os_reason", "read_mesh"]
