"""Content-addressed disk cache of decompositions: plain ``.npz`` arrays, never pickle.

The key hashes the board-frame geometry, the backend, its version and its options. Entries are
written atomically (temporary file, then rename) and carry a checksum of their arrays, so a
corrupt or truncated entry is detected, removed and recomputed.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from polyroute.atomic_write import atomic_file
from polyroute.decomposition.base import ConvexCell, Decomposition
from polyroute.errors import CacheError

#: Environment variable that overrides the cache folder.
CACHE_ENV = "POLYROUTE_CACHE_DIR"
#: Bump when the stored layout changes.
FORMAT_VERSION = 1


def default_cache_dir() -> Path:
    """``$POLYROUTE_CACHE_DIR``, else ``$XDG_CACHE_HOME/polyroute``, else ``~/.cache/polyroute``."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "polyroute"


def cache_key(geometry_digest: str, backend: str, version: str, options: dict[str, Any]) -> str:
    """Hex key of a decomposition request."""
    payload = json.dumps(
        {
            "geometry": geometry_digest,
            "backend": backend,
            "version": version,
            "options": options,
            "format": FORMAT_VERSION,
        },
        sort_keys=True,
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:32]


def _pack_cells(prefix: str, cells: list[ConvexCell]) -> dict[str, np.ndarray]:
    def counts(arrays: list[np.ndarray]) -> np.ndarray:
        return np.array([len(a) for a in arrays], dtype=np.int64)

    def concat(arrays: list[np.ndarray], width: int, dtype: str) -> np.ndarray:
        return np.concatenate(arrays).astype(dtype) if arrays else np.zeros((0, width), dtype)

    return {
        f"{prefix}vertices": concat([c.vertices_m for c in cells], 3, "<f8"),
        f"{prefix}vertex_counts": counts([c.vertices_m for c in cells]),
        f"{prefix}faces": concat([c.faces for c in cells], 3, "<i8"),
        f"{prefix}face_counts": counts([c.faces for c in cells]),
        f"{prefix}equations": concat([c.equations for c in cells], 4, "<f8"),
        f"{prefix}equation_counts": counts([c.equations for c in cells]),
        f"{prefix}centroids": np.array([c.centroid_m for c in cells], "<f8").reshape(-1, 3),
        f"{prefix}volumes": np.array([c.volume_m3 for c in cells], "<f8"),
        f"{prefix}tunnels": np.array([c.is_tunnel for c in cells], bool),
    }


def _unpack_cells(prefix: str, data: dict[str, np.ndarray], labels: list[str]) -> list[ConvexCell]:
    def split(name: str, counts: str) -> list[np.ndarray]:
        ends = np.cumsum(data[f"{prefix}{counts}_counts"])[:-1]
        return np.split(data[f"{prefix}{name}"], ends)

    vertices = split("vertices", "vertex")
    faces = split("faces", "face")
    equations = split("equations", "equation")
    if not data[f"{prefix}vertex_counts"].size:
        return []
    return [
        ConvexCell(
            vertices_m=v,
            faces=f,
            equations=e,
            centroid_m=c,
            volume_m3=float(vol),
            is_tunnel=bool(t),
            label=label,
        )
        for v, f, e, c, vol, t, label in zip(
            vertices,
            faces,
            equations,
            data[f"{prefix}centroids"],
            data[f"{prefix}volumes"],
            data[f"{prefix}tunnels"],
            labels,
            strict=True,
        )
    ]


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for name in sorted(arrays):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(arrays[name]).tobytes())
    return digest.hexdigest()


def save(path: Path, decomposition: Decomposition) -> None:
    """Write ``decomposition`` (board-frame cells) to ``path`` atomically."""
    cells = list(decomposition.cells)
    pieces = [piece for _, piece in decomposition.fixture_pieces]
    arrays = {**_pack_cells("cell_", cells), **_pack_cells("piece_", pieces)}
    meta = {
        "backend": decomposition.backend,
        "free_volume_m3": decomposition.free_volume_m3,
        "report": decomposition.report,
        "cell_labels": [c.label for c in cells],
        "piece_labels": [p.label for p in pieces],
        "piece_fixtures": [name for name, _ in decomposition.fixture_pieces],
    }
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    arrays["checksum"] = np.frombuffer(_checksum(arrays).encode(), dtype=np.uint8)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_file(path, binary=True, error=CacheError) as handle:
            np.savez(handle, **arrays)
    except (OSError, CacheError) as exc:
        raise CacheError(
            f"cannot write the decomposition cache at {path.parent}: {exc}; set "
            f"{CACHE_ENV} to a writable folder or pass cache=False"
        ) from exc


def load(path: Path) -> Decomposition | None:
    """Read a cache entry; ``None`` (and the entry removed) when missing, corrupt or truncated."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as handle:
            arrays = {name: handle[name] for name in handle.files}
        stored = bytes(arrays.pop("checksum")).decode()
        if stored != _checksum(arrays):
            raise ValueError("checksum mismatch")
        meta = json.loads(bytes(arrays["meta"]).decode())
        cells = _unpack_cells("cell_", arrays, meta["cell_labels"])
        pieces = _unpack_cells("piece_", arrays, meta["piece_labels"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError):
        path.unlink(missing_ok=True)
        return None
    return Decomposition(
        cells=tuple(cells),
        fixture_pieces=tuple(zip(meta["piece_fixtures"], pieces, strict=True)),
        backend=meta["backend"],
        free_volume_m3=float(meta["free_volume_m3"]),
        report=meta["report"],
        from_cache=True,
    )
