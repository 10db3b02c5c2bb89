"""The ``coacd`` backend: CoACD on the free-space mesh, refined into an exact convex partition.

CoACD at its usual thresholds (0.03 and above) returns hulls that swallow thin posts and bridge
legs, with float32 vertices and ~1 um gaps between parts. This backend uses the hulls as a first,
coarse partition and then makes it exact (geometry in :mod:`polyroute.decomposition.coacd`):

1. Free space ``F`` = work volume minus the fixtures (manifold boolean).
2. CoACD on ``F`` (hull merging off, so the hulls are disjoint) gives hulls ``H_1..H_n``.
3. Each hull becomes a *piece*: its half-spaces pushed out by ``hull_offset_m``, plus the plane
   midway between it and each neighbouring hull, intersected with ``F``. The pieces meet without
   overlapping; what none covers is kept as one more piece. A piece's solid is always recomputed
   from its half-spaces and its base solid with one boolean, so cutting never accumulates error.
4. Refinement, in rounds: a piece whose hull exceeds it by more than ``overlap_tol_m3`` (it
   straddles a fixture, or wraps a concave corner) is cut along the plane of one of its faces
   lying inside its hull, chosen among the largest such planes as the one leaving the least
   concavity, then the fewest concave planes. A plane never divides a descendant of the piece
   it cut, so this terminates. A piece's cell is its hull, which exceeds it by at most
   ``overlap_tol_m3``: that bounds the cell's overlap with the fixtures and with other cells.
5. Tunnels: a cell is a tunnel when vertical rays from its centroid (or most of its shrunk
   vertices) pass through a fixture piece flagged as a tunnel (any piece, with
   ``auto_tunnels``). Cells partly under such a piece are first cut by its vertical face planes.
6. Neighbouring cells with the same tunnel flag whose union is convex (within ``merge_tol_m3``)
   are merged, then cells are sorted like the layered backend's and labelled.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.coacd import cells as _cells
from polyroute.decomposition.coacd import pieces as _pieces
from polyroute.decomposition.pieces import run_coacd
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell
from polyroute.tolerances import TOL

VERSION = "1"


@dataclass(frozen=True)
class CoacdOptions:
    """Options of the coacd backend.

    Attributes:
        threshold: CoACD concavity threshold. Refinement makes any threshold correct; larger is
            faster in CoACD and leaves more to refinement (see ``docs/decomposition-coacd.md``).
        max_convex_hull: CoACD's cap on the number of hulls (``-1``: no cap).
        preprocess_mode: CoACD's manifold pre-processing (``auto`` skips it for the manifold
            free-space mesh).
        preprocess_resolution: CoACD's voxel resolution for that pre-processing.
        resolution: CoACD's sampling resolution of its concavity metric.
        mcts_iterations: CoACD's Monte-Carlo tree search iterations per cut.
        coacd_merge: let CoACD merge its parts; merged hulls overlap their neighbours, so it is
            off by default (the final merge step does it exactly instead).
        seed: CoACD random seed.
        hull_offset_m: how far each hull is grown to close CoACD's gaps between parts [m].
        overlap_tol_m3: largest volume by which a cell (a hull) may exceed its free piece: it
            bounds the cell's overlap with the fixtures and with other cells [m^3].
        merge_tol_m3: same bound for merging two cells into one [m^3].
        max_refine_rounds: refinement rounds before giving up with an error.
        max_candidate_planes: concave-face planes tried per cut (largest area first).
        min_piece_volume_m3: pieces smaller than this are dropped; their volume is reported
            [m^3].
        auto_tunnels: a cell with any fixture above it is a tunnel, not only cells under
            fixtures flagged ``tunnel = true``.
        split_tunnel_boundaries: cut cells partly under a tunnel fixture along its vertical
            faces, so that each cell is wholly under it or wholly not.
        merge_cells: merge neighbouring cells whose union is convex.
    """

    threshold: float = 0.2
    max_convex_hull: int = -1
    preprocess_mode: Literal["auto", "on", "off"] = "auto"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_iterations: int = 150
    coacd_merge: bool = False
    seed: int = 0
    hull_offset_m: float = 1e-5
    overlap_tol_m3: float = TOL.fixture_overlap_m3
    merge_tol_m3: float = 1e-12
    max_refine_rounds: int = 100
    max_candidate_planes: int = 6
    min_piece_volume_m3: float = 1e-12
    auto_tunnels: bool = True
    split_tunnel_boundaries: bool = True
    merge_cells: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise DecompositionError(f"threshold must be in (0, 1], got {self.threshold!r}")
        if self.max_convex_hull != -1 and self.max_convex_hull < 1:
            raise DecompositionError(
                f"max_convex_hull must be -1 (no cap) or >= 1, got {self.max_convex_hull!r}"
            )
        if self.preprocess_mode not in ("auto", "on", "off"):
            raise DecompositionError(
                f"preprocess_mode must be 'auto', 'on' or 'off', got {self.preprocess_mode!r}"
            )
        for name in (
            "preprocess_resolution",
            "resolution",
            "mcts_iterations",
            "max_refine_rounds",
            "max_candidate_planes",
        ):
            if getattr(self, name) < 1:
                raise DecompositionError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("hull_offset_m", "overlap_tol_m3", "merge_tol_m3", "min_piece_volume_m3"):
            if not getattr(self, name) >= 0.0:
                raise DecompositionError(f"{name} must be >= 0, got {getattr(self, name)!r}")


def decompose_coacd(
    scene: WorkCell,
    fixture_pieces: tuple[tuple[str, ConvexCell], ...],
    *,
    options: CoacdOptions = CoacdOptions(),
    progress: ProgressCallback = no_progress,
) -> tuple[list[ConvexCell], dict[str, object]]:
    """Cut the free space of ``scene`` into convex cells with CoACD plus exact refinement.

    Args:
        scene: the work cell.
        fixture_pieces: convex pieces of the fixtures in the board frame (with tunnel flags).
        options: backend options.
        progress: ``progress(stage, fraction)`` callback.

    Returns:
        ``(cells, report)``: cells in the board frame, in a stable order, and a JSON-able report.

    Raises:
        DecompositionError: no free space is left, CoACD or a boolean failed, or refinement did
            not converge within ``max_refine_rounds``.
    """
    from polyroute.decomposition import free_space_mesh

    start = time.perf_counter()
    m3 = _manifold3d()
    free_mesh = free_space_mesh(scene)
    free = m3.Manifold(
        m3.Mesh(
            vert_properties=np.ascontiguousarray(free_mesh.vertices, dtype=np.float64),
            tri_verts=np.ascontiguousarray(free_mesh.faces, dtype=np.uint32),
        )
    )
    free_volume = free.volume()
    if free.status() != m3.Error.NoError or free_volume <= 0:
        raise DecompositionError(
            f"the free space is not a valid solid ({free.status()}, {free_volume:.3e} m^3); "
            f"fixtures must leave some of the work volume free"
        )
    progress("coacd: decomposing free space", 0.0)
    hulls = [
        np.asarray(vertices, dtype=np.float64)
        for vertices, _ in run_coacd(
            free_mesh,
            threshold=options.threshold,
            seed=options.seed,
            max_convex_hull=options.max_convex_hull,
            preprocess_mode=options.preprocess_mode,
            preprocess_resolution=options.preprocess_resolution,
            resolution=options.resolution,
            mcts_iterations=options.mcts_iterations,
            merge=options.coacd_merge,
        )
    ]
    hulls = sorted((h for h in hulls if len(h) >= 4), key=lambda h: _points_key(h))
    coacd_time = time.perf_counter() - start
    progress("coacd: decomposing free space", 1.0)
    hull_report = _hull_report(m3, free, hulls, options.overlap_tol_m3)
    initial, bases, initial_report = _pieces.initial_pieces(
        m3, free, hulls, offset_m=options.hull_offset_m, min_volume_m3=options.min_piece_volume_m3
    )
    space = _pieces.Space(m3, bases, scene.work_bounds_board)
    refined, refine_report = _refine(space, initial, options, free_volume, progress)
    tunnel_pieces = [p for _, p in fixture_pieces if p.is_tunnel or options.auto_tunnels]
    tunnel_report: dict[str, int] = {"tunnel_boundary_cuts": 0, "tunnel_mixed_cells": 0}
    if options.split_tunnel_boundaries:
        refined, tunnel_report = _cells.split_tunnel_boundaries(
            space, refined, tunnel_pieces, min_volume_m3=options.min_piece_volume_m3
        )
    records = []
    degenerate_m3 = 0.0
    for _, solid in refined:
        vertices = _pieces.corners(solid)
        if _pieces.hull_planes(vertices) is None:  # a flat remnant: no cell, volume reported
            degenerate_m3 += max(solid.volume(), 0.0)
            continue
        records.append((vertices, solid.volume(), _cells.is_tunnel(vertices, tunnel_pieces)))
    merges = 0
    if options.merge_cells:
        records, merges = _cells.merge_cells(records, tol_m3=options.merge_tol_m3)
    built = [
        (ConvexCell.from_points(points, is_tunnel=tunnel), volume)
        for points, volume, tunnel in records
    ]
    built.sort(key=lambda pair: _cell_order(pair[0]))
    cells = [_relabel(cell, k) for k, (cell, _) in enumerate(built)]
    progress("coacd: checking", 0.0)
    slack = [cell.volume_m3 - volume for cell, volume in built]
    fixture_overlap = [
        max(c.volume_m3 - (m3.Manifold.hull_points(c.vertices_m) ^ free).volume(), 0.0)
        for c in cells
    ]
    volume_sum = float(sum(c.volume_m3 for c in cells))
    dropped = float(refine_report.pop("dropped_volume_m3")) + degenerate_m3
    report: dict[str, object] = {
        "coacd_threshold": options.threshold,
        "coacd_hulls": len(hulls),
        "coacd_time_s": coacd_time,
        **hull_report,
        **initial_report,
        **refine_report,
        **tunnel_report,
        "cells_merged": merges,
        "cells": len(cells),
        "tunnel_cells": sum(c.is_tunnel for c in cells),
        "dropped_volume_m3": dropped,
        "free_volume_m3": free_volume,
        "cell_volume_sum_m3": volume_sum,
        "volume_error_m3": volume_sum - free_volume,
        "volume_tol_m3": _volume_tol(options, len(cells), dropped, initial_report),
        "max_cell_slack_m3": float(max(slack, default=0.0)),
        "max_fixture_overlap_m3": float(max(fixture_overlap, default=0.0)),
        "overlap_tol_m3": options.overlap_tol_m3,
        "time_s": time.perf_counter() - start,
    }
    progress("coacd: checking", 1.0)
    return cells, report


def _volume_tol(
    options: CoacdOptions, cells: int, dropped_m3: float, initial: dict[str, object]
) -> float:
    """Bound on ``|sum of cell volumes - free volume|`` [m^3].

    Each cell's hull exceeds its piece by at most ``overlap_tol_m3``; pieces overlap by at most
    ``initial_overlap_m3``; dropped slivers are missing.
    """
    overlap = float(initial["initial_overlap_m3"])  # type: ignore[arg-type]
    return dropped_m3 + overlap + cells * options.overlap_tol_m3


def _refine(
    space: _pieces.Space,
    pieces: list[_pieces.Piece],
    options: CoacdOptions,
    free_volume_m3: float,
    progress: ProgressCallback,
) -> tuple[list[tuple[_pieces.Piece, Any]], dict[str, object]]:
    """Cut pieces along concave-face planes until each is convex within ``overlap_tol_m3``."""
    accepted: list[tuple[_pieces.Piece, Any]] = []
    pending = [(piece, space.solid(piece)) for piece in pieces]
    rounds = cuts = fallback = slivers = 0
    dropped = max_concavity = done = 0.0
    refined: set[int] = set()
    while pending:
        if rounds >= options.max_refine_rounds:
            raise DecompositionError(
                f"refinement did not converge in {options.max_refine_rounds} rounds "
                f"({len(pending)} pieces still not convex); raise max_refine_rounds or lower "
                f"threshold (now {options.threshold})"
            )
        next_pending = []
        for piece, solid in pending:
            volume = solid.volume()
            if volume < options.min_piece_volume_m3:
                slivers += volume > _pieces.NOISE_VOLUME_M3
                dropped, done = dropped + max(volume, 0.0), done + max(volume, 0.0)
                continue
            concavity, equations = _pieces.concavity(solid)
            if concavity <= options.overlap_tol_m3:
                accepted.append((piece, solid))
                max_concavity, done = max(max_concavity, concavity), done + volume
                continue
            normal, offset, by_face = _pieces.best_cut(
                solid,
                equations,
                max_planes=options.max_candidate_planes,
                tol_m3=options.overlap_tol_m3,
            )
            cuts, fallback = cuts + 1, fallback + (not by_face)
            refined.add(piece.source)
            next_pending.extend((child, space.solid(child)) for child in piece.cut(normal, offset))
        progress("coacd: refining", min(done / free_volume_m3, 1.0))
        pending = next_pending
        rounds += bool(pending)
    report = {
        "pieces_initial": len(pieces),
        "pieces_refined": len(refined),
        "refine_rounds": rounds,
        "refine_cuts": cuts,
        "refine_fallback_cuts": fallback,
        "slivers_dropped": slivers,
        "dropped_volume_m3": dropped,
        "max_piece_concavity_m3": max_concavity,
    }
    return accepted, report


def _hull_report(m3: Any, free: Any, hulls: list[np.ndarray], tol_m3: float) -> dict[str, object]:
    """How far the raw CoACD hulls are from a partition: fixture overlap, mutual overlap, gaps."""
    solids = [m3.Manifold.hull_points(h) for h in hulls]
    outside = [s.volume() - (s ^ free).volume() for s in solids]
    union = m3.Manifold.batch_boolean(solids, m3.OpType.Add) if solids else m3.Manifold()
    covered = (union ^ free).volume()
    return {
        "hulls_overlapping_fixtures": int(sum(v > tol_m3 for v in outside)),
        "max_hull_fixture_overlap_m3": float(max(outside, default=0.0)),
        "hull_mutual_overlap_m3": float(
            max(sum((s ^ free).volume() for s in solids) - covered, 0.0)
        ),
        "hull_uncovered_m3": float(max(free.volume() - covered, 0.0)),
    }


def _manifold3d() -> Any:
    try:
        import manifold3d
    except ImportError as exc:  # a trimesh boolean dependency, but say so clearly
        raise DecompositionError(
            "the coacd backend needs manifold3d; install it with `pip install manifold3d`"
        ) from exc
    return manifold3d


def _points_key(points: np.ndarray) -> tuple[float, ...]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    mid = (lo + hi) / 2
    return (round(lo[2], 6), round(mid[1], 6), round(mid[0], 6), round(hi[2], 6))


def _cell_order(cell: ConvexCell) -> tuple[float, float, float]:
    c = cell.centroid_m
    return (
        round(float(cell.vertices_m[:, 2].min()), 6),
        round(float(c[1]), 6),
        round(float(c[0]), 6),
    )


def _relabel(cell: ConvexCell, number: int) -> ConvexCell:
    z_lo, z_hi = cell.vertices_m[:, 2].min(), cell.vertices_m[:, 2].max()
    return ConvexCell(
        cell.vertices_m,
        cell.faces,
        cell.equations,
        cell.centroid_m,
        cell.volume_m3,
        cell.is_tunnel,
        f"coacd cell {number}: z {z_lo:.4f}..{z_hi:.4f} m",
    )
