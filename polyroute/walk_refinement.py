"""Refinement: a walk of cells whose consecutive cells are all adjacent.

Where two consecutive samples lie in cells that are not adjacent, the segment between them is
cut (:data:`REFINE_SPLIT` parts a round, all such segments in one location call) until every
step is adjacent; a crossing exactly through an edge or a corner (or through a thin gap between
cells, clear of fixtures) takes the shortest walk through the cells near that point, and a jump
across a fixture is an :class:`~polyroute.errors.EncodingError` that names the fixture, or the
cause and both points.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from polyroute.errors import EncodingError
from polyroute.graph import SpatialGraph
from polyroute.locate import CellLocator
from polyroute.sequences import OUTSIDE

if TYPE_CHECKING:
    from polyroute.encoding import EncodeOptions


def refine_rounds(options: EncodeOptions) -> int:
    """Rounds of :data:`REFINE_SPLIT` cuts worth ``options.max_refine_depth`` bisections."""
    return max(int(np.ceil(options.max_refine_depth / np.log2(REFINE_SPLIT))), 1)


#: Each refinement round cuts every segment whose end cells are not adjacent into this many.
REFINE_SPLIT = 8


def refine(
    samples: np.ndarray,
    arc: np.ndarray,
    vertices: np.ndarray,
    graph: SpatialGraph,
    locator: CellLocator,
    options: EncodeOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Insert samples between consecutive samples whose cells are not adjacent.

    All such segments are subdivided together, ``REFINE_SPLIT`` parts a round, one vectorised
    location call a round, until every step is adjacent or a segment is shorter than
    ``tol.merge_m`` (or ``max_refine_depth`` bisections' worth of rounds have run); what is left
    is a crossing exactly through an edge or corner shared by several cells, bridged by
    :func:`_corner_path`, or a jump across a fixture, which is an error.
    """
    t = np.arange(1, REFINE_SPLIT) / REFINE_SPLIT
    rounds = refine_rounds(options)
    for _ in range(rounds):
        bad = _non_adjacent_steps(vertices, graph)
        if not len(bad):
            return samples, arc, vertices
        p, q = samples[bad], samples[bad + 1]
        long_enough = np.linalg.norm(q - p, axis=1) >= options.tol.merge_m
        if not long_enough.any():
            break
        bad, p, q = bad[long_enough], p[long_enough], q[long_enough]
        new_pts = (p[:, None, :] + (q - p)[:, None, :] * t[None, :, None]).reshape(-1, 3)
        new_arc = (arc[bad][:, None] + (arc[bad + 1] - arc[bad])[:, None] * t[None, :]).ravel()
        new_v = locator.locate(new_pts, tol=options.tol)
        samples, arc, vertices = _merge_samples(samples, arc, vertices, new_pts, new_arc, new_v)
    bad = _non_adjacent_steps(vertices, graph)
    if not len(bad):
        return samples, arc, vertices
    extra = [
        _bridge_corner(
            samples[k],
            samples[k + 1],
            int(vertices[k]),
            int(vertices[k + 1]),
            float(arc[k]),
            float(arc[k + 1]),
            graph,
            locator,
            options,
        )
        for k in bad
    ]
    pts = np.array([e[0] for row in extra for e in row]).reshape(-1, 3)
    arcs = np.array([e[1] for row in extra for e in row])
    verts = np.array([e[2] for row in extra for e in row], dtype=np.int64)
    return _merge_samples(samples, arc, vertices, pts, arcs, verts)


def _jump_message(
    p: np.ndarray,
    q: np.ndarray,
    a: int,
    b: int,
    s_p: float,
    locator: CellLocator,
    options: EncodeOptions,
) -> str:
    """Why the cable cannot go from cell ``a`` at ``p`` to cell ``b`` at ``q``, with both points."""
    mid = 0.5 * (p + q)
    holding = locator.cells_near(mid, radius_m=options.tol.plane_m)
    if not holding:
        cause = (
            "no cell holds the point between them: the decomposition leaves a gap there "
            "(the backend report's dropped_thin_gaps_m3 counts such gaps)"
        )
    else:
        cause = (
            f"cells {a} and {b} meet there at an edge or a corner, without a portal a cable can "
            f"pass through (cells there: {', '.join(map(str, sorted(holding)))})"
        )
    return (
        f"the cable jumps from vertex {a} to the non-adjacent vertex {b} between "
        f"{np.round(p, 7).tolist()} and {np.round(q, 7).tolist()} m "
        f"({np.linalg.norm(q - p) * 1e6:.1f} um apart, arc length {s_p:.4f} m): {cause}"
    )


def _non_adjacent_steps(vertices: np.ndarray, graph: SpatialGraph) -> np.ndarray:
    change = np.flatnonzero(vertices[1:] != vertices[:-1])
    has_edge = graph.graph.has_edge
    return np.array(
        [k for k in change.tolist() if not has_edge(int(vertices[k]), int(vertices[k + 1]))],
        dtype=np.int64,
    )


def _merge_samples(
    samples: np.ndarray,
    arc: np.ndarray,
    vertices: np.ndarray,
    new_pts: np.ndarray,
    new_arc: np.ndarray,
    new_v: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    all_a = np.concatenate([arc, new_arc])
    order = np.argsort(all_a, kind="stable")
    return (
        np.vstack([samples, new_pts])[order],
        all_a[order],
        np.concatenate([vertices, new_v])[order],
    )


def _bridge_corner(
    p: np.ndarray,
    q: np.ndarray,
    a: int,
    b: int,
    s_p: float,
    s_q: float,
    graph: SpatialGraph,
    locator: CellLocator,
    options: EncodeOptions,
) -> list[tuple[np.ndarray, float, int]]:
    """Samples between p (in a) and q (in b) through the cells touching their midpoint."""
    path = _corner_path(p, q, a, b, graph, locator)
    if path is None:
        crossed = locator.fixture_near(0.5 * (p + q), radius_m=options.tol.penetration_m)
        if crossed is not None:
            raise EncodingError(
                f"the cable passes through fixture {crossed!r} near "
                f"{np.round(0.5 * (p + q), 5).tolist()} m (arc length {s_p:.4f} m): it "
                f"crosses from cell {a} to cell {b}, which lie on the two sides of it"
            )
        raise EncodingError(_jump_message(p, q, a, b, s_p, locator, options))
    n = len(path)
    return [
        (p + (q - p) * (k + 1) / (n + 1), s_p + (s_q - s_p) * (k + 1) / (n + 1), v)
        for k, v in enumerate(path)
    ]


#: Radii [m] round a crossing point within which cells are taken, smallest first: an edge or a
#: corner shared by several cells (10 um), then a gap between cells where a mesh backend cut a
#: sliver away (up to the 1 mm minimum cell width), tried only where no fixture comes within
#: three times the radius, so the walk found stays in free space round the point.
CORNER_RADII_M = (1e-5, 1e-4, 1e-3)


def _corner_path(
    p: np.ndarray, q: np.ndarray, a: int, b: int, graph: SpatialGraph, locator: CellLocator
) -> list[int] | None:
    """Cells between ``a`` and ``b`` where the cable passes through an edge, corner or thin gap.

    The shortest walk through the cells near that point, within the smallest radius of
    :data:`CORNER_RADII_M` that connects them.
    """
    import networkx as nx

    point = 0.5 * (p + q)
    for k, radius_m in enumerate(CORNER_RADII_M):
        if k and locator.fixture_near(point, radius_m=3 * radius_m) is not None:
            return None
        near = set(locator.cells_near(point, radius_m=radius_m)) | {a, b}
        if OUTSIDE in (a, b):
            near.add(OUTSIDE)
        try:
            path = nx.shortest_path(graph.graph.subgraph(near), a, b)
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            continue
        return [int(v) for v in path[1:-1]]
    return None
