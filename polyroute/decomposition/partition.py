"""Convex partition of polygons and the prisms built on them, shared by the prism backends.

A polygon is cut by a constrained Delaunay triangulation whose corners are the polygon's own, and
the triangles are merged greedily into convex polygons (Hertel-Mehlhorn: drop the longest
diagonal whose removal keeps both corners convex, so at most four times the optimum count).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import shapely
from shapely.geometry import Polygon

from polyroute.decomposition.base import ConvexCell

#: Footprint corners are snapped to this grid so that rounding noise makes no sliver faces [m].
GRID_M = 1e-9


def snap_to_grid(geometry: shapely.Geometry, grid_m: float) -> shapely.Geometry:
    """``geometry`` with its coordinates rounded to ``grid_m``, as a plain floating geometry.

    ``shapely.set_precision`` also attaches its grid to the result, and every later operation on
    it (unions, buffers) would silently round to that grid too; the grid is dropped here.
    """
    return shapely.set_precision(shapely.set_precision(geometry, grid_m), 0.0)


def convex_partition(region: Polygon, *, merge: bool) -> list[np.ndarray]:
    """Convex polygons (CCW (k, 2) arrays) covering ``region`` exactly."""
    triangles = [
        np.asarray(t.exterior.coords)[:3]
        for t in shapely.get_parts(shapely.constrained_delaunay_triangles(region))
        if t.area > GRID_M**2
    ]
    if not merge:
        return [ccw(t) for t in triangles]
    return hertel_mehlhorn(triangles)


def ccw(points: np.ndarray) -> np.ndarray:
    """The (k, 2) polygon ``points`` in counter-clockwise order."""
    x, y = points[:, 0], points[:, 1]
    area2 = np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)
    return points if area2 > 0 else points[::-1]


def hertel_mehlhorn(
    triangles: list[np.ndarray], *, accept: Callable[[np.ndarray], bool] | None = None
) -> list[np.ndarray]:
    """Greedily merge triangles across the longest diagonals that keep polygons convex.

    ``accept(merged_xy)``, when given, must also hold for a merge to be made.
    """
    index: dict[tuple[float, float], int] = {}
    coords: list[np.ndarray] = []

    def vid(point: np.ndarray) -> int:
        key = (round(float(point[0]), 12), round(float(point[1]), 12))
        if key not in index:
            index[key] = len(coords)
            coords.append(np.array(key))
        return index[key]

    polygons: dict[int, list[int]] = {}
    owner: dict[tuple[int, int], int] = {}  # directed edge -> polygon holding it
    for pid, tri in enumerate(triangles):
        cycle = [vid(p) for p in ccw(tri)]
        polygons[pid] = cycle
        for a, b in zip(cycle, cycle[1:] + cycle[:1], strict=True):
            owner[(a, b)] = pid
    xy = np.array(coords)
    diagonals = sorted(
        {(min(a, b), max(a, b)) for (a, b) in owner if (b, a) in owner},
        key=lambda e: (-float(np.linalg.norm(xy[e[0]] - xy[e[1]])), e),
    )
    for u, v in diagonals:
        if (u, v) not in owner or (v, u) not in owner:
            continue
        pa, pb = owner[(u, v)], owner[(v, u)]
        if pa == pb:
            continue
        merged = _splice(polygons[pa], polygons[pb], u, v)
        if not (_convex_at(merged, u, xy) and _convex_at(merged, v, xy)):
            continue
        if accept is not None and not accept(xy[merged]):
            continue
        del polygons[pb]
        del owner[(u, v)], owner[(v, u)]
        polygons[pa] = merged
        for a, b in zip(merged, merged[1:] + merged[:1], strict=True):
            owner[(a, b)] = pa
    return [xy[cycle] for _, cycle in sorted(polygons.items())]


def _splice(a: list[int], b: list[int], u: int, v: int) -> list[int]:
    """Join polygon ``a`` (holding edge u->v) and ``b`` (holding v->u) along that edge."""
    iv = a.index(v)
    a_rot = a[iv:] + a[:iv]  # v ... u
    iu = b.index(u)
    b_rot = b[iu:] + b[:iu]  # u ... v
    return a_rot + b_rot[1:-1]


def _convex_at(cycle: list[int], vertex: int, xy: np.ndarray, *, tol: float = 1e-15) -> bool:
    k = cycle.index(vertex)
    prev_p, p, next_p = xy[cycle[k - 1]], xy[vertex], xy[cycle[(k + 1) % len(cycle)]]
    cross = (p[0] - prev_p[0]) * (next_p[1] - p[1]) - (p[1] - prev_p[1]) * (next_p[0] - p[0])
    return cross >= -tol


def prism(polygon_xy: np.ndarray, z_lo: float, z_hi: float, is_tunnel: bool) -> ConvexCell:
    """The vertical prism of a convex polygon over ``[z_lo, z_hi]`` [m]."""
    bottom = np.column_stack([polygon_xy, np.full(len(polygon_xy), z_lo)])
    top = np.column_stack([polygon_xy, np.full(len(polygon_xy), z_hi)])
    return ConvexCell.from_points(np.vstack([bottom, top]), is_tunnel=is_tunnel)


def cell_order(cell: ConvexCell) -> tuple[float, float, float]:
    """Sort key of a cell: floor height, then centroid y and x (rounded to 1 um)."""
    c = cell.centroid_m
    return (
        round(float(cell.vertices_m[:, 2].min()), 6),
        round(float(c[1]), 6),
        round(float(c[0]), 6),
    )
