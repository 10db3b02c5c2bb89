"""Junctions: three or more cells round a common point of free space, found from the geometry.

A loop of the cable through the cells of one junction encloses no fixture, so slack reduction
removes it (see :func:`polyroute.sequences.reduce_slack_with_origin` and docs/encoding.md).
Candidate points are the cells' vertices (a vertex of one cell on a face or an edge of another,
a T-junction, included); a point belongs to every cell whose closure holds it within
``tol.plane_m``. A junction needs a point at least :data:`FREE_MARGIN_M` from every fixture
piece, and only cells that hold no fixture material take part (``corners`` cells hold wedges
of the fixtures at their corners: round such a corner a loop may enclose the fixture).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from polyroute.ground_rooms import ground_rooms
from polyroute.sequences import JunctionTable
from polyroute.tolerances import TOL, Tolerances

if TYPE_CHECKING:
    from polyroute.decomposition.base import ConvexCell
    from polyroute.graph import SpatialGraph

#: A junction's point keeps at least this far from every fixture piece [m].
FREE_MARGIN_M = 1e-5
#: A cell reaching less deep than this into a fixture piece counts as fixture-free [m]: mesh
#: backends leave overlaps of a few microns along slanted fixture faces, far below the
#: perception tolerance, while a fixture held by a cell (a ``corners`` wedge) reaches centimetres.
OVERLAP_DEPTH_M = 1e-4


def junction_table(graph: SpatialGraph, *, tol: Tolerances = TOL) -> JunctionTable:
    """The junctions of ``graph``: maximal sets of free cells round a common free point."""
    points = _candidate_points(graph.cells, tol.merge_m)
    clearance_m = graph.fixture_distance_m(points)
    free_point = clearance_m > FREE_MARGIN_M
    # across a thin gap (a portal of tol.gap_m) cells meet within gap_m of a point; that point
    # must then keep gap_m from every fixture, so no fixture fits between it and the cells
    roomy = clearance_m > tol.gap_m + FREE_MARGIN_M
    members = _members(graph.cells, points, np.where(roomy, tol.gap_m, tol.plane_m))
    overlapping = _cells_overlapping_fixtures(graph, members, OVERLAP_DEPTH_M)
    found: dict[tuple[int, ...], np.ndarray] = {}
    groups: dict[tuple[int, ...], list[int]] = {}
    for k, cells in enumerate(members):
        cells = tuple(c for c in cells if c not in overlapping)
        if len(cells) >= 3:
            groups.setdefault(cells, []).append(k)
    for cells, indices in groups.items():
        point = _free_common_point(graph, cells, points[indices], free_point[indices], tol)
        if point is not None:
            found[cells] = point
    maximal = _maximal(found)
    return JunctionTable(
        junctions=tuple(maximal),
        points_m=tuple(tuple(float(x) for x in found[cells]) for cells in maximal),
        edges=_edges_within(graph, maximal),
        rooms=ground_rooms(graph, maximal) if maximal else None,
    )


def _candidate_points(cells: Sequence[ConvexCell], merge_m: float) -> np.ndarray:
    """Every cell vertex once (vertices closer than ``merge_m`` merged)."""
    points = np.concatenate([cell.vertices_m for cell in cells])
    keys = np.round(points / merge_m).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return points[np.sort(first)]


def _members(
    cells: Sequence[ConvexCell], points: np.ndarray, reach_m: np.ndarray
) -> list[list[int]]:
    """For each point, the cells whose closure holds it (within the point's ``reach_m``)."""
    members: list[list[int]] = [[] for _ in range(len(points))]
    reach = reach_m[:, None]
    for index, cell in enumerate(cells):
        lo, hi = cell.bounds_m
        near = np.flatnonzero(((points >= lo - reach) & (points <= hi + reach)).all(axis=1))
        inside = near[cell.signed_distance_bound(points[near]) <= reach_m[near]]
        for k in inside.tolist():
            members[k].append(index)
    return members


def _cells_overlapping_fixtures(
    graph: SpatialGraph, members: list[list[int]], depth_m: float
) -> set[int]:
    """Cells among the candidates that share more than ``depth_m`` of depth with a piece.

    See :meth:`~polyroute.decomposition.base.ConvexCell.overlaps`: a pair apart only along an
    edge direction counts as overlapping, which only leaves a cell out of junctions.
    """
    pieces = [piece for _, piece in graph.fixture_pieces]
    if not pieces:
        return set()
    piece_lo = np.array([piece.vertices_m.min(axis=0) for piece in pieces])
    piece_hi = np.array([piece.vertices_m.max(axis=0) for piece in pieces])
    out: set[int] = set()
    for c in sorted({c for cells in members if len(cells) >= 3 for c in cells}):
        cell = graph.cells[c]
        lo, hi = cell.vertices_m.min(axis=0), cell.vertices_m.max(axis=0)
        boxes_meet = ((piece_lo < hi - depth_m) & (piece_hi > lo + depth_m)).all(axis=1)
        if any(cell.overlaps(pieces[k], depth_m) for k in np.flatnonzero(boxes_meet)):
            out.add(c)
    return out


def _free_common_point(
    graph: SpatialGraph,
    cells: tuple[int, ...],
    points: np.ndarray,
    free: np.ndarray,
    tol: Tolerances,
) -> np.ndarray | None:
    """A free point in the closures of all ``cells``: a candidate, or the candidates' mean.

    The mean covers a common edge whose two ends both lie on fixtures (the points with the
    same cells span the convex common part, so their mean lies in it).
    """
    if free.any():
        return points[int(np.argmax(free))]
    mean = points.mean(axis=0)
    if graph.fixture_distance_m(mean[None])[0] <= FREE_MARGIN_M:
        return None
    inside = all(graph.cells[c].signed_distance_bound(mean[None])[0] <= tol.plane_m for c in cells)
    return mean if inside else None


def _maximal(found: dict[tuple[int, ...], np.ndarray]) -> list[tuple[int, ...]]:
    """The sets not contained in another, sorted."""
    by_size = sorted(found, key=lambda cells: (-len(cells), cells))
    kept: list[tuple[int, ...]] = []
    for cells in by_size:
        if not any(set(cells) <= set(other) for other in kept):
            kept.append(cells)
    return sorted(kept)


def _edges_within(graph: SpatialGraph, junctions: list[tuple[int, ...]]) -> frozenset:
    """Graph edges between two cells of one junction, ``(min, max)``."""
    return frozenset(
        (u, v)
        for cells in junctions
        for i, u in enumerate(cells)
        for v in cells[i + 1 :]
        if graph.has_edge(u, v)
    )
