"""Cables made from graph walks: polylines that pass through exactly the cells of a walk.

A cable through the walk ``v0 v1 ... vk`` visits, in order, a point of each cell and the portal
between consecutive cells. Each straight piece joins two points of one convex cell, so it stays
inside that cell: encoding the cable gives back the walk (slack reduced).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from polyroute.errors import GraphError
from polyroute.graph import SpatialGraph
from polyroute.sequences import OUTSIDE
from polyroute.transforms import inverse, transform_points


def cell_point(graph: SpatialGraph, vertex: int, *, height_m: float) -> np.ndarray:
    """World point in ``vertex`` at ``height_m`` above the cell's floor (mid-height at most)."""
    return graph.representative_point(vertex, height_m=height_m)


def portal_point(graph: SpatialGraph, u: int, v: int, *, height_m: float) -> np.ndarray:
    """World point on the face shared by ``u`` and ``v``, lowered toward its bottom edge."""
    portal = graph.portal(u, v)
    T_board_world = inverse(graph.T_world_board)
    centre = transform_points(T_board_world, portal.centre_m[None])[0]
    cells = [graph.cells[w] for w in (u, v) if w != OUTSIDE]
    floors = [transform_points(T_board_world, c.vertices_m)[:, 2].min() for c in cells]
    floor = max(floors)
    top = centre[2]
    centre[2] = min(floor + height_m, centre[2]) if height_m > 0 else centre[2]
    point = transform_points(graph.T_world_board, centre[None])[0]
    if graph.cells_hold_fixtures:
        # the portal's free part may start higher up (a face over a fixture's top): rise in
        # 1 mm steps toward the free centre until the point is clear of the fixtures
        for z in np.arange(centre[2], top + 1e-9, 1e-3):
            centre[2] = z
            point = transform_points(graph.T_world_board, centre[None])[0]
            if _clear(graph, point, point, margin_m=height_m):
                break
    return point


def outside_route(graph: SpatialGraph, from_m: np.ndarray, to_m: np.ndarray) -> np.ndarray:
    """World points leading around the outside of the work volume from ``from_m`` to ``to_m``.

    Both points are projected onto a rectangle 2 % of the board size outside the side walls;
    the route follows that rectangle the shorter way round, corners included.
    """
    T_board_world = inverse(graph.T_world_board)
    lo, hi = graph.work_bounds_board
    margin = 0.02 * float(max(hi[0] - lo[0], hi[1] - lo[1]))
    x0, y0, x1, y1 = lo[0] - margin, lo[1] - margin, hi[0] + margin, hi[1] + margin
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    sides = np.diff(np.vstack([corners, corners[:1]]), axis=0)
    lengths = np.linalg.norm(sides, axis=1)
    offsets = np.concatenate([[0.0], np.cumsum(lengths)])
    perimeter = float(offsets[-1])

    def param(point_board: np.ndarray) -> float:
        best, best_d = 0.0, np.inf
        for k in range(4):
            t = np.clip(np.dot(point_board[:2] - corners[k], sides[k]) / lengths[k] ** 2, 0, 1)
            d = np.linalg.norm(corners[k] + t * sides[k] - point_board[:2])
            if d < best_d:
                best, best_d = offsets[k] + t * lengths[k], d
        return float(best)

    def at(s: float) -> np.ndarray:
        s %= perimeter
        k = min(int(np.searchsorted(offsets, s, side="right")) - 1, 3)
        return corners[k] + (s - offsets[k]) / lengths[k] * sides[k]

    a_board = transform_points(T_board_world, np.asarray(from_m)[None])[0]
    b_board = transform_points(T_board_world, np.asarray(to_m)[None])[0]
    s_a, s_b = param(a_board), param(b_board)
    forward = (s_b - s_a) % perimeter
    step = forward if forward <= perimeter / 2 else forward - perimeter
    passed = [
        c + shift
        for c in offsets[:4]
        for shift in (0.0, perimeter, -perimeter)
        if 0 < (c + shift - s_a) * np.sign(step) < abs(step)
    ]
    params = [s_a, *sorted(passed, key=lambda c: (c - s_a) * np.sign(step)), s_a + step]
    z = np.linspace(a_board[2], b_board[2], len(params))
    route = np.array([[*at(s), zk] for s, zk in zip(params, z, strict=True)])
    return transform_points(graph.T_world_board, route)


def cable_through_walk(
    graph: SpatialGraph, walk: Sequence[int], *, height_m: float = 0.003
) -> np.ndarray:
    """(N, 3) world polyline through the cells of ``walk`` in order.

    Outside stretches (``-1``) run around the work volume, never across it.

    Raises:
        GraphError: two consecutive vertices of ``walk`` are not adjacent.
    """
    if len(walk) < 1:
        raise GraphError("a walk needs at least one vertex")
    for a, b in zip(walk, walk[1:], strict=False):
        if not graph.has_edge(a, b):
            raise GraphError(f"walk step {a} -> {b} is not an edge of the graph")
    portals = [
        portal_point(graph, a, b, height_m=height_m) for a, b in zip(walk, walk[1:], strict=False)
    ]
    points: list[np.ndarray] = []
    for k, vertex in enumerate(walk):
        if vertex != OUTSIDE:
            points.append(cell_point(graph, vertex, height_m=height_m))
        else:
            before = portals[k - 1] if k > 0 else None
            after = portals[k] if k < len(portals) else None
            if before is not None and after is not None:
                points.extend(
                    outside_route(graph, graph.outside_point(before), graph.outside_point(after))
                )
            else:
                points.append(graph.outside_point(before if before is not None else after))
        if k < len(portals):
            if graph.cells_hold_fixtures and vertex != OUTSIDE:
                points.extend(_around_corner(graph, points[-1], portals[k], walk[k], walk[k + 1]))
            points.append(portals[k])
            if graph.cells_hold_fixtures and walk[k + 1] != OUTSIDE and k + 1 < len(walk):
                after = cell_point(graph, walk[k + 1], height_m=height_m)
                points.extend(_around_corner(graph, after, portals[k], walk[k + 1], vertex)[::-1])
    if len(points) == 1:  # one vertex: a short cable inside that cell (or beside the board)
        vertex = walk[0]
        target = (
            graph.outside_point(graph.outside_point())
            if vertex == OUTSIDE
            else graph.cells[vertex].centroid_m
        )
        points.append(0.5 * (points[0] + target) if vertex != OUTSIDE else target)
        if np.allclose(points[0], points[1]):
            points[1] = points[0] + np.array([1e-4, 0.0, 0.0])
    return np.array(points)


def _around_corner(
    graph: SpatialGraph, cell_m: np.ndarray, portal_m: np.ndarray, inside: int, beyond: int
) -> list[np.ndarray]:
    """Points to pass between a cell point and a portal when the straight piece clips a fixture.

    Cells of the ``corners`` backend hold fixture wedges at their corners; the detour steps
    back from the portal into the cell along the portal's normal until both pieces are clear.
    """
    if _clear(graph, cell_m, portal_m):
        return []
    portal = graph.portal(inside, beyond)
    into = -portal.normal if portal.u == inside else portal.normal
    for back_m in (0.005, 0.01, 0.02, 0.04):
        via = portal_m + back_m * into
        if graph.cells[inside].contains(via[None])[0] and _clear(graph, cell_m, via):
            if _clear(graph, via, portal_m):
                return [via]
    return _over_the_top(graph, cell_m, portal_m, graph.cells[inside], depth=6)


def _over_the_top(
    graph: SpatialGraph, p: np.ndarray, q: np.ndarray, cell: object, *, depth: int
) -> list[np.ndarray]:
    """Points between p and q lifted over the fixture tops in the way, staying in ``cell``.

    A cable draped over a step; empty where no such lift helps.
    """
    if depth == 0 or _clear(graph, p, q):
        return []
    mid = 0.5 * (p + q)
    up = graph.T_world_board[:3, 2]
    for _, piece in graph.fixture_pieces:
        if piece.signed_distance_bound(mid[None])[0] <= 1e-4:
            rise = float((piece.vertices_m @ up).max() - mid @ up) + 0.003
            mid = mid + max(rise, 0.0) * up
    if not cell.contains(mid[None])[0]:  # type: ignore[attr-defined]
        return []
    return [
        *_over_the_top(graph, p, mid, cell, depth=depth - 1),
        mid,
        *_over_the_top(graph, mid, q, cell, depth=depth - 1),
    ]


def _clear(graph: SpatialGraph, p: np.ndarray, q: np.ndarray, *, margin_m: float = 1e-4) -> bool:
    """The segment p-q keeps ``margin_m`` away from every fixture piece (1 mm steps)."""
    steps = max(int(np.linalg.norm(q - p) / 1e-3), 2)
    points = p + (q - p) * np.linspace(0.0, 1.0, steps)[:, None]
    return bool((graph.fixture_distance_m(points) > margin_m).all())


def random_walk(
    graph: SpatialGraph, *, steps: int, rng: np.random.Generator, start: int = OUTSIDE
) -> list[int]:
    """A walk of ``steps`` moves from ``start`` that never steps straight back."""
    walk = [start]
    for _ in range(steps):
        options = [v for v in graph.neighbors(walk[-1]) if len(walk) < 2 or v != walk[-2]]
        if not options:
            options = list(graph.neighbors(walk[-1]))
        walk.append(int(rng.choice(options)))
    return walk


def random_cable_walk(
    graph: SpatialGraph, rng: np.random.Generator, *, min_cells: int = 4, max_cells: int = 24
) -> list[int]:
    """A random self-avoiding walk that enters the work cell from ``-1`` and leaves it again.

    After ``min_cells`` cells the walk leaves as soon as it touches the outside; it restarts
    (deterministically, from ``rng``) when it gets stuck or grows past ``max_cells``.
    """
    for _ in range(1000):
        walk = [OUTSIDE]
        while len(walk) <= max_cells:
            options = [v for v in graph.neighbors(walk[-1]) if v not in walk]
            if len(walk) > min_cells and graph.has_edge(walk[-1], OUTSIDE):
                return [*walk, OUTSIDE]
            if not options:
                break
            walk.append(int(rng.choice(options)))
    raise GraphError("no random walk from the outside back to it was found in 1000 tries")
