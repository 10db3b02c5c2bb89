"""Junctions: three or more cells round a common point of free space, found from the geometry.

A loop of the cable through the cells of one junction encloses no fixture, so slack reduction
removes it (see :func:`polyroute.sequences.reduce_slack_with_origin` and docs/encoding.md).
Candidate points are the cells' vertices (a vertex of one cell on a face or an edge of another,
a T-junction, included); a point belongs to every cell whose closure holds it within
``tol.plane_m``. A junction needs a point at least :data:`FREE_MARGIN_M` from every fixture
piece, and only cells that hold no fixture material take part (``corners`` cells hold wedges
of the fixtures at their corners: round such a corner a loop may enclose the fixture).

:func:`visibility_stars` finds the larger sets a sounder rule could use (docs/encoding.md,
"Visibility stars"); the reduction does not use them yet.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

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

    Two convex polytopes are apart when a facet plane of one leaves the other's vertices on
    its outer side; without such a plane they count as overlapping (a pair apart only along
    an edge direction counts too, which only leaves a cell out of junctions).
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
        if any(_overlap(cell, pieces[k], depth_m) for k in np.flatnonzero(boxes_meet)):
            out.add(c)
    return out


def _overlap(a: ConvexCell, b: ConvexCell, depth_m: float) -> bool:
    apart = _apart(a.equations, b.vertices_m, depth_m) or _apart(b.equations, a.vertices_m, depth_m)
    return not apart


def _apart(equations: np.ndarray, vertices: np.ndarray, depth_m: float) -> bool:
    values = vertices @ equations[:, :3].T + equations[:, 3]
    return bool((values.min(axis=0) >= -depth_m).any())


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


# --- visibility stars (issue 13 item 4, groundwork: not used by the reduction yet) -------------


@dataclass(frozen=True)
class VisibilityStars:
    """Maximal visibility stars of a graph: cells whose cone from a common free centre is free.

    The star of a free point ``p`` is the set of fixture-free cells ``C`` with no fixture
    material in ``conv({p} U C)`` (penetration depth at most :data:`OVERLAP_DEPTH_M` with every
    fixture piece, decided exactly by :func:`polyroute.visibility_kernels.seen_cells`). Any two
    walks inside one star with the same ends are homotopic in free space (the straight-line
    homotopy to ``p``). A thin-gap edge counts inside a star only when the cone over the hull
    of its two cells is free too. Centres: every junction point and every free cell centroid.

    Attributes:
        stars: the cells of each star (three or more), sorted; maximal sets only.
        centres_m: a centre of each star, world frame [m].
        gap_edges: per star, the thin-gap edges ``(u, v)`` usable inside it.
        build_time_s: wall time of :func:`visibility_stars` [s].
    """

    stars: tuple[tuple[int, ...], ...]
    centres_m: tuple[tuple[float, float, float], ...]
    gap_edges: tuple[frozenset[tuple[int, int]], ...]
    build_time_s: float


def visibility_stars(graph: SpatialGraph, *, depth_m: float = OVERLAP_DEPTH_M) -> VisibilityStars:
    """The maximal visibility stars of ``graph`` (see :class:`VisibilityStars`)."""
    from polyroute.decomposition.base import ConvexCell

    start_s = time.perf_counter()
    pieces = [piece for _, piece in graph.fixture_pieces]
    everything = [list(range(graph.n_cells))]
    held = _cells_overlapping_fixtures(graph, everything, depth_m)
    free = [c for c in range(graph.n_cells) if c not in held]
    centres = np.array(
        [*graph.junctions.points_m, *(graph.cells[c].centroid_m for c in free)], dtype=float
    ).reshape(-1, 3)
    centres = np.ascontiguousarray(centres[graph.fixture_distance_m(centres) > FREE_MARGIN_M])
    held_free = set(free)
    gaps = sorted(
        key
        for key, portal in graph.portals.items()
        if portal.gap_m > 0 and key[0] in held_free and key[1] in held_free
    )
    hulls = [
        ConvexCell.from_points(np.vstack([graph.cells[u].vertices_m, graph.cells[v].vertices_m]))
        for u, v in gaps
    ]
    polys = [graph.cells[c] for c in free] + hulls
    if pieces and polys and len(centres):
        from polyroute.visibility_kernels import seen_cells

        seen = seen_cells(centres, *_padded(polys), *_padded(pieces), depth_m)
    else:
        seen = np.ones((len(centres), len(polys)), dtype=bool)
    found: dict[frozenset[int], tuple[frozenset[tuple[int, int]], np.ndarray]] = {}
    for row, centre in zip(seen, centres, strict=True):
        cells = frozenset(c for c, s in zip(free, row[: len(free)], strict=True) if s)
        if len(cells) < 3:
            continue
        usable = frozenset(
            e for e, s in zip(gaps, row[len(free) :], strict=True) if s and set(e) <= cells
        )
        before = found.get(cells)
        found[cells] = (usable | before[0], before[1]) if before else (usable, centre)
    kept: list[frozenset[int]] = []
    for cells in sorted(found, key=lambda s: (-len(s), sorted(s))):
        if not any(cells <= other for other in kept):
            kept.append(cells)
    kept.sort(key=sorted)
    return VisibilityStars(
        stars=tuple(tuple(sorted(cells)) for cells in kept),
        centres_m=tuple(tuple(float(x) for x in found[cells][1]) for cells in kept),
        gap_edges=tuple(found[cells][0] for cells in kept),
        build_time_s=time.perf_counter() - start_s,
    )


def _padded(polys: Sequence[ConvexCell]) -> tuple[np.ndarray, ...]:
    """Vertices, edges and planes of convex polytopes, padded, with counts and boxes."""
    edges = []
    for poly in polys:
        f = poly.faces
        pairs = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        edges.append(np.unique(np.sort(pairs, axis=1), axis=0))
    n = len(polys)
    v_max = max(len(p.vertices_m) for p in polys)
    e_max = max(len(e) for e in edges)
    f_max = max(len(p.equations) for p in polys)
    vertices, planes = np.zeros((n, v_max, 3)), np.zeros((n, f_max, 4))
    edge_rows = np.zeros((n, e_max, 2), dtype=np.int64)
    counts = np.zeros((3, n), dtype=np.int64)
    for i, (poly, e) in enumerate(zip(polys, edges, strict=True)):
        vertices[i, : len(poly.vertices_m)] = poly.vertices_m
        edge_rows[i, : len(e)] = e
        planes[i, : len(poly.equations)] = poly.equations
        counts[:, i] = len(poly.vertices_m), len(e), len(poly.equations)
    lo = np.ascontiguousarray([p.vertices_m.min(axis=0) for p in polys], dtype=float)
    hi = np.ascontiguousarray([p.vertices_m.max(axis=0) for p in polys], dtype=float)
    return vertices, counts[0].copy(), edge_rows, counts[1].copy(), planes, counts[2].copy(), lo, hi
