"""Faithfulness checks of a partition whose cells hold fixture material around their corners.

The ``corners`` backend accepts a partition of the open area only when these hold, in the
board plane:

- (a) a cell's free part (the cell minus the obstacles) is empty or one polygon without holes;
- (b) two neighbouring cells share one connected free portal (no obstacle splits their side);
- (c) every corner away from the board edge lies on an obstacle (no straight angle at an
  obstacle's centre after a merge).

Together they make the free space, up to deformation, the graph of cells and portals, so the
reduced cell sequence of a cable is a complete description of which sides it passes.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from polyroute.errors import DecompositionError

#: Lengths below this are rounding, not free space [m].
SNAP_M = 1e-7


def violations(
    triangles: list[np.ndarray],
    components: list[Polygon],
    coarse: list[int],
) -> set[int]:
    """Obstacle components that make a triangle or a shared edge unfaithful."""
    coarse_polys = [components[k] for k in coarse]
    if not coarse_polys:
        return set()
    tree = shapely.STRtree(coarse_polys)
    bad: set[int] = set()
    edges: dict[tuple, int] = defaultdict(int)
    for tri in triangles:
        polygon = Polygon(tri)
        near = [coarse[int(i)] for i in tree.query(polygon) if polygon.intersects(coarse_polys[i])]
        together = shapely.union_all([components[k] for k in near]) if near else None
        if near and not simple_free_part(polygon, together):
            alone = {k for k in near if not simple_free_part(polygon, components[k])}
            bad |= alone or set(near)
        keys = [tuple(np.round(p, 12)) for p in tri]
        for a, b in ((0, 1), (1, 2), (2, 0)):
            edges[tuple(sorted((keys[a], keys[b])))] += 1
    for (p, q), count in edges.items():
        if count < 2:
            continue
        line = LineString([p, q])
        near = [coarse[int(i)] for i in tree.query(line) if line.intersects(coarse_polys[i])]
        if near and free_parts(line, shapely.union_all([components[k] for k in near])) > 1:
            alone = {k for k in near if free_parts(line, components[k]) > 1}
            bad |= alone or set(near)
    return bad


def simple_free_part(polygon: Polygon, obstacles: object) -> bool:
    """The part of ``polygon`` outside ``obstacles`` is empty, or one polygon without holes."""
    free = polygon.difference(obstacles)
    parts = [p for p in shapely.get_parts(free) if isinstance(p, Polygon) and p.area > 1e-12]
    if not parts:
        return True
    return len(parts) == 1 and len(parts[0].interiors) == 0


def free_parts(line: object, obstacles: object) -> int:
    """Number of separate free stretches of ``line`` outside ``obstacles``."""
    free = line.difference(obstacles)
    return sum(1 for p in shapely.get_parts(free) if p.length > SNAP_M)


def faithful_cell(xy: np.ndarray, obstacles: object, skeleton_xy: set[tuple]) -> bool:
    """A merged polygon stays faithful: simple free part, no flat corner on an obstacle."""
    n = len(xy)
    for k in range(n):
        if tuple(np.round(xy[k], 12)) not in skeleton_xy:
            continue
        a, b, c = xy[k - 1], xy[k], xy[(k + 1) % n]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if cross <= 1e-12 * max(np.linalg.norm(b - a) * np.linalg.norm(c - b), 1e-30):
            return False
    return simple_free_part(Polygon(xy), obstacles)


def check_portals(polygons: list[np.ndarray], obstacles: object) -> None:
    """Every two open cells share at most one connected free portal (a final guard)."""
    shapes = [Polygon(p) for p in polygons]
    tree = shapely.STRtree(shapes)
    for a, shape in enumerate(shapes):
        for b in tree.query(shape):
            if b <= a:
                continue
            shared = shape.intersection(shapes[b])
            if shared.length <= SNAP_M:
                continue
            if free_parts(shared, obstacles) > 1:
                raise DecompositionError(
                    f"corners partition: open cells {a} and {b} share a portal split by a "
                    f"fixture; use the 'layered' backend for this scene"
                )
