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
5. Tunnels by the rule of every backend (:mod:`polyroute.decomposition.tunnels`): a cell is a
   tunnel when its free space lies straight under fixture material; a cell partly under is cut
   at that boundary first.
6. Neighbouring cells with the same tunnel flag whose union is convex (within ``merge_tol_m3``)
   are merged; cells thinner than ``min_cell_width_m`` are merged into neighbours or cut away
   (:mod:`~polyroute.decomposition.coacd.slivers`).
7. Enforced checks: a cell overlapping fixture material beyond ``overlap_tol_m3`` is refined
   again, else :class:`~polyroute.errors.DecompositionError` names the fixture, the cell and
   the overlap; the same for the volume balance. Cells are sorted like the layered backend's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from polyroute.decomposition import polytopes, tunnels
from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.coacd import cells as _cells
from polyroute.decomposition.coacd import finish as _finish
from polyroute.decomposition.coacd import pieces as _pieces
from polyroute.decomposition.coacd import refine as _refine
from polyroute.decomposition.coacd import slivers as _slivers
from polyroute.decomposition.partition import cell_order
from polyroute.decomposition.pieces import run_coacd
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell
from polyroute.tolerances import TOL

VERSION = "4"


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
        split_tunnel_boundaries: cut cells partly under a fixture at the boundary of the space
            straight under it, so that each cell is wholly under it or wholly not
            (:mod:`polyroute.decomposition.tunnels`); off, a mixed cell takes the flag of most
            of its volume.
        tunnel_tol_m3: a cell's free volume under a fixture (or beside it) up to this much
            counts as none [m^3].
        merge_cells: merge neighbouring cells whose union is convex.
        min_cell_width_m: cells thinner than this (least extent along a face normal) are
            merged into a neighbour, or cut away and reported as ``dropped_thin_gaps_m3`` [m].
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
    tunnel_tol_m3: float = TOL.fixture_overlap_m3
    merge_cells: bool = True
    min_cell_width_m: float = 1e-3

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
        for name in (
            "hull_offset_m",
            "overlap_tol_m3",
            "merge_tol_m3",
            "min_piece_volume_m3",
            "tunnel_tol_m3",
            "min_cell_width_m",
        ):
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
        DecompositionError: no free space is left, CoACD or a boolean failed, refinement did
            not converge within ``max_refine_rounds``, or a cell overlaps a fixture (or the
            cells' volumes miss the free volume) beyond the tolerances after repair.
    """
    start = time.perf_counter()
    m3 = _manifold3d()
    free = _free_solid(m3, scene)
    free_volume = free.volume()
    progress("coacd: decomposing free space", 0.0)
    hulls = _coacd_hulls(scene, options)
    coacd_time = time.perf_counter() - start
    progress("coacd: decomposing free space", 1.0)
    hull_report = _refine.hull_report(m3, free, hulls, options.overlap_tol_m3)
    initial, bases, initial_report = _pieces.initial_pieces(
        m3, free, hulls, offset_m=options.hull_offset_m, min_volume_m3=options.min_piece_volume_m3
    )
    space = _pieces.Space(m3, bases, scene.work_bounds_board)
    refined, refine_report = _refine.refine(space, initial, options, free_volume, progress)
    shadows = tunnels.overhangs(
        fixture_pieces,
        floor_z_m=float(scene.work_bounds_board[0, 2]),
        auto_tunnels=options.auto_tunnels,
        snap_planes=tunnels.surface_planes([f.mesh_board for f in scene.fixtures]),
    )
    records, flat_m3 = _finish.records(refined)
    records, tunnel_report = _finish.flag_tunnels(
        records, shadows, tol_m3=options.tunnel_tol_m3, cut=options.split_tunnel_boundaries
    )
    merges = 0
    if options.merge_cells:
        records, merges = _cells.merge_cells(records, tol_m3=options.merge_tol_m3)
    records, sliver_report = _slivers.absorb_slivers(
        records, min_width_m=options.min_cell_width_m, tol_m3=options.overlap_tol_m3
    )
    progress("coacd: checking", 0.0)
    built = [ConvexCell.from_points(points, is_tunnel=tunnel) for points, _, tunnel in records]
    slack = [cell.volume_m3 - volume for cell, (_, volume, _) in zip(built, records, strict=True)]

    def repair(cell: ConvexCell) -> list[ConvexCell]:
        return _repair(space, cell, shadows, options, free_volume)

    fixtures = [(f.name, f.mesh_board) for f in scene.fixtures]
    built, overlaps, repaired = _finish.enforce_overlap(
        m3, free, built, tol_m3=options.overlap_tol_m3, repair=repair, fixtures=fixtures
    )
    order = sorted(range(len(built)), key=lambda k: cell_order(built[k]))
    cells = [_relabel(built[k], n) for n, k in enumerate(order)]
    volume_sum = float(sum(c.volume_m3 for c in cells))
    dropped = float(refine_report.pop("dropped_volume_m3")) + flat_m3
    thin_gaps = float(sliver_report.pop("dropped_thin_gaps_m3"))
    tol_parts = {
        "dropped_volume_m3": dropped,
        "dropped_thin_gaps_m3": thin_gaps,
        "initial_overlap_m3": float(initial_report["initial_overlap_m3"]),  # type: ignore[arg-type]
        "cells_times_overlap_tol_m3": len(cells) * options.overlap_tol_m3,
        "sliver_slack_m3": float(sliver_report["sliver_slack_m3"]),
    }
    volume_tol = float(sum(tol_parts.values()))
    _finish.check_volume(volume_sum - free_volume, volume_tol, tol_parts)
    widths = [polytopes.width_m(c.vertices_m, c.equations) for c in cells]
    report: dict[str, object] = {
        "coacd_threshold": options.threshold,
        "coacd_hulls": len(hulls),
        "coacd_time_s": coacd_time,
        **hull_report,
        **initial_report,
        **refine_report,
        **tunnel_report,
        "cells_merged": merges,
        **sliver_report,
        "cells_repaired": repaired,
        "cells": len(cells),
        "tunnel_cells": sum(c.is_tunnel for c in cells),
        "dropped_volume_m3": dropped,
        "dropped_thin_gaps_m3": thin_gaps,
        "free_volume_m3": free_volume,
        "cell_volume_sum_m3": volume_sum,
        "volume_error_m3": volume_sum - free_volume,
        "volume_tol_m3": volume_tol,
        "max_cell_slack_m3": float(max(slack, default=0.0)),
        "max_fixture_overlap_m3": float(overlaps.max(initial=0.0)),
        "overlap_tol_m3": options.overlap_tol_m3,
        "min_cell_width_m": float(min(widths, default=0.0)),
        "time_s": time.perf_counter() - start,
    }
    progress("coacd: checking", 1.0)
    return cells, report


def _free_solid(m3: Any, scene: WorkCell) -> Any:
    """The free space of ``scene`` as a manifold (board frame)."""
    from polyroute.decomposition import free_space_mesh

    free_mesh = free_space_mesh(scene)
    free = m3.Manifold(
        m3.Mesh(
            vert_properties=np.ascontiguousarray(free_mesh.vertices, dtype=np.float64),
            tri_verts=np.ascontiguousarray(free_mesh.faces, dtype=np.uint32),
        )
    )
    if free.status() != m3.Error.NoError or free.volume() <= 0:
        raise DecompositionError(
            f"the free space is not a valid solid ({free.status()}, {free.volume():.3e} m^3); "
            f"fixtures must leave some of the work volume free"
        )
    return free


def _coacd_hulls(scene: WorkCell, options: CoacdOptions) -> list[np.ndarray]:
    """CoACD's hulls of the free space, in a stable order."""
    from polyroute.decomposition import free_space_mesh

    hulls = [
        np.asarray(vertices, dtype=np.float64)
        for vertices, _ in run_coacd(
            free_space_mesh(scene),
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
    return sorted((h for h in hulls if len(h) >= 4), key=lambda h: _points_key(h))


def _repair(
    space: _pieces.Space,
    cell: ConvexCell,
    shadows: list[tunnels.Overhang],
    options: CoacdOptions,
    free_volume_m3: float,
) -> list[ConvexCell]:
    """A cell that overlaps a fixture, refined again: its half-spaces cut the free space."""
    piece = _pieces.Piece(np.asarray(cell.equations, dtype=float), 0, -1)
    refined, _ = _refine.refine(space, [piece], options, free_volume_m3, no_progress)
    records, _ = _finish.records(refined)
    records, _ = _finish.flag_tunnels(
        records, shadows, tol_m3=options.tunnel_tol_m3, cut=options.split_tunnel_boundaries
    )
    return [ConvexCell.from_points(points, is_tunnel=tunnel) for points, _, tunnel in records]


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
