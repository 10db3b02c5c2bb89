"""Decomposition stage: the free space of a work cell cut into convex cells.

``decompose(scene, backend=...)`` runs one backend (``corners``, ``layered`` or ``coacd``),
caches the result on disk (content-addressed, see :mod:`polyroute.decomposition.cache`) and
returns the cells in the world frame.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from polyroute.deadline import Deadline, TimeUp
from polyroute.decomposition import cache as _cache
from polyroute.decomposition.base import ConvexCell, Decomposition
from polyroute.decomposition.corners import VERSION as CORNERS_VERSION
from polyroute.decomposition.corners import CornersOptions, decompose_corners
from polyroute.decomposition.layered import VERSION as LAYERED_VERSION
from polyroute.decomposition.layered import LayeredOptions, decompose_layered
from polyroute.decomposition.pieces import PieceOptions, fixture_pieces
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell

__all__ = [
    "BACKENDS",
    "DEFAULT_TIME_LIMIT_S",
    "ConvexCell",
    "CornersOptions",
    "Decomposition",
    "LayeredOptions",
    "PieceOptions",
    "decompose",
    "free_space_mesh",
]

Backend = Literal["auto", "corners", "layered", "coacd"]
BACKENDS: tuple[str, ...] = ("auto", "corners", "layered", "coacd")
#: Default wall-clock bound of :func:`decompose` [s] (the bundled scenes take 0.1-20 s cold).
DEFAULT_TIME_LIMIT_S = 600.0
#: A fixture face whose normal is this close to horizontal or vertical counts as either.
_AXIS_TOL = 1e-6


def free_space_mesh(scene: WorkCell) -> trimesh.Trimesh:
    """Work volume minus the fixtures (manifold boolean), in the board frame."""
    work = scene.work_box_board()
    if not scene.fixtures:
        return work
    try:
        return trimesh.boolean.difference(
            [work, *[f.mesh_board for f in scene.fixtures]], engine="manifold"
        )
    except Exception as exc:  # manifold3d raises plain exceptions
        raise DecompositionError(f"the free-space boolean failed: {exc}") from exc


def decompose(
    scene: WorkCell,
    *,
    backend: Backend = "auto",
    options: object | None = None,
    pieces: PieceOptions | None = None,
    cache: bool = True,
    cache_dir: str | Path | None = None,
    progress: ProgressCallback = no_progress,
    time_limit_s: float | None = DEFAULT_TIME_LIMIT_S,
) -> Decomposition:
    """Cut the free space of ``scene`` into convex cells.

    Args:
        scene: the work cell.
        backend: ``"corners"`` (paper-scale cells with the fixtures at their corners),
            ``"layered"`` (exact convex columns for 2.5-D boards), ``"coacd"`` (CoACD on the
            free-space mesh, refined until no cell straddles a fixture), or ``"auto"`` (the
            default: :func:`auto_backend`).
        options: the backend's options dataclass (``LayeredOptions`` or ``CoacdOptions``);
            ``None`` for its defaults.
        pieces: how mesh fixtures are split into convex pieces (``None``: defaults).
        cache: read and write the disk cache.
        cache_dir: cache folder (default :func:`~polyroute.decomposition.cache.default_cache_dir`).
        progress: ``progress(stage, fraction)`` callback for long work.
        time_limit_s: wall-clock bound on the work (``None``: none); past it the work stops
            (nothing is left running, nothing is cached) with a :class:`DecompositionError`.

    Returns:
        The decomposition with cells and fixture pieces in the world frame.

    Raises:
        DecompositionError: unknown backend, wrong options type, a backend failure, or
            the work ran past ``time_limit_s``.
    """
    if cache_dir is not None and not isinstance(cache_dir, str | os.PathLike):
        raise DecompositionError(
            f"cache_dir must be a folder path (str or os.PathLike), got {type(cache_dir).__name__}"
        )
    if backend == "auto":
        backend = auto_backend(scene)
    run, version, options = _backend(backend, options)
    pieces = pieces or PieceOptions()
    key_options = {"backend": dataclasses.asdict(options), "pieces": dataclasses.asdict(pieces)}
    key = _cache.cache_key(scene.geometry_digest(), backend, version, key_options)
    path = Path(cache_dir) if cache_dir is not None else _cache.default_cache_dir()
    entry = path / f"{backend}-{key}.npz"
    board_frame = _cache.load(entry) if cache else None
    if board_frame is None:
        start = time.perf_counter()
        try:
            with Deadline(time_limit_s):
                fixture_parts = fixture_pieces(scene, options=pieces, progress=progress)
                cells, report = run(scene, fixture_parts, options=options, progress=progress)
                free = free_space_mesh(scene)
        except TimeUp:
            raise DecompositionError(
                f"the {backend} decomposition did not finish within time_limit_s = "
                f"{time_limit_s:g} s; pass decompose(..., time_limit_s=...) a larger bound (or "
                f"--time-limit-s on the command line), or simplify the scene"
            ) from None
        report = {**report, "decompose_time_s": time.perf_counter() - start}
        board_frame = Decomposition(
            cells=tuple(cells),
            fixture_pieces=fixture_parts,
            backend=backend,
            free_volume_m3=float(free.volume),
            report=report,
        )
        if cache:
            _cache.save(entry, board_frame)
        progress("decomposition", 1.0)
    return _to_world(board_frame, scene.T_world_board)


def auto_backend(scene: WorkCell) -> str:
    """``"corners"`` when every fixture is vertical-sided, else ``"coacd"``.

    A fixture is vertical-sided when each face of its mesh is horizontal or vertical: then its
    convex pieces are vertical prisms, which ``corners`` and ``layered`` cut exactly. A leaning
    or slanted fixture (a tilted loop, a chamfer) needs ``coacd``, which decomposes the free
    space under it exactly (``corners`` and ``layered`` refuse a scene whose prisms would drop
    more than a stated fraction of free space).
    """
    for fixture in scene.fixtures:
        normals_z = np.abs(np.asarray(fixture.mesh_board.face_normals)[:, 2])
        if np.any((normals_z > _AXIS_TOL) & (normals_z < 1 - _AXIS_TOL)):
            return "coacd"
    return "corners"


def _backend(backend: str, options: object | None):  # noqa: ANN202 - internal dispatch
    if backend == "corners":
        run, version, kind = decompose_corners, CORNERS_VERSION, CornersOptions
    elif backend == "layered":
        run, version, kind = decompose_layered, LAYERED_VERSION, LayeredOptions
    elif backend == "coacd":
        from polyroute.decomposition.coacd_backend import VERSION, CoacdOptions, decompose_coacd

        run, version, kind = decompose_coacd, VERSION, CoacdOptions
    else:
        raise DecompositionError(
            f"unknown decomposition backend {backend!r}; valid backends: {', '.join(BACKENDS)}"
        )
    if options is None:
        options = kind()
    if not isinstance(options, kind):
        raise DecompositionError(
            f"backend {backend!r} takes {kind.__name__}, got {type(options).__name__}"
        )
    return run, version, options


def _to_world(decomposition: Decomposition, T_world_board: np.ndarray) -> Decomposition:
    if np.allclose(T_world_board, np.eye(4)):
        return decomposition
    return dataclasses.replace(
        decomposition,
        cells=tuple(c.transformed(T_world_board) for c in decomposition.cells),
        fixture_pieces=tuple(
            (name, p.transformed(T_world_board)) for name, p in decomposition.fixture_pieces
        ),
    )
