"""Obstacles of the ``corners`` backend shrunk to skeletons: the corners of the open cells.

A standing obstacle becomes a point per piece (its centre) or, for an elongated piece, a segment
along its length, the points of one obstacle joined by a spanning tree inside it. At the
``HULL`` level the skeleton is the obstacle's convex hull outline instead; ``EXACT`` obstacles
are cut exactly and have none.
"""

from __future__ import annotations

from collections import defaultdict
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from polyroute.decomposition.arrangement import Footprint
from polyroute.decomposition.faithful import SNAP_M

if TYPE_CHECKING:
    from polyroute.decomposition.corners import CornersOptions

#: Refinement levels of an obstacle: shrunk to its skeleton, to its convex hull, or cut exactly.
SKELETON, HULL, EXACT = 0, 1, 2


def obstacle_skeletons(
    components: list[Polygon],
    coarse: list[int],
    level: dict[int, int],
    footprints: list[Footprint],
    standing: list[bool],
    options: CornersOptions,
) -> tuple[dict[int, tuple[list[np.ndarray], list[tuple[int, int]]]], set[int]]:
    """Points and segments (index pairs into the points) of each coarse component's skeleton.

    At level ``HULL`` the skeleton is the component's convex hull outline. Components whose
    skeleton would leave the component are returned as bad.
    """
    skeletons: dict[int, tuple[list[np.ndarray], list[tuple[int, int]]]] = {}
    bad: set[int] = set()
    tree = shapely.STRtree(components) if components else None
    parts: dict[int, list[Polygon]] = defaultdict(list)
    for f, s in zip(footprints, standing, strict=True):
        if not s or f.z_hi < options.min_obstacle_height_m or tree is None:
            continue
        for k in tree.query(f.polygon.representative_point(), "within"):
            # at the hull level only what stands on other pieces keeps its point inside
            if level[int(k)] == SKELETON or f.z_lo > options.floor_tol_m:
                parts[int(k)].append(f.polygon)
    for k in coarse:
        component = components[k]
        points: list[np.ndarray] = []
        segments: list[tuple[int, int]] = []
        if level[k] == HULL:
            ring = np.asarray(component.convex_hull.exterior.coords)[:-1]
            ids = [_add_point(points, p) for p in ring]
            segments.extend(zip(ids, ids[1:] + ids[:1], strict=True))
        anchors: list[int] = []
        for polygon in parts.get(k, []) or ([] if level[k] == HULL else [component]):
            ends = _piece_skeleton(polygon.intersection(component), options.max_point_aspect)
            first = _add_point(points, ends[0])
            if len(ends) == 2:
                segments.append((first, _add_point(points, ends[1])))
            anchors.append(first)
        segments.extend(_spanning_segments(points, sorted(set(anchors))))
        if not all(component.distance(Point(p)) <= SNAP_M for p in points) or not all(
            LineString([points[a], points[b]]).difference(component).length <= SNAP_M
            for a, b in segments
            if a != b
        ):
            bad.add(k)
        skeletons[k] = (points, [(a, b) for a, b in segments if a != b])
    return skeletons, bad


def _piece_skeleton(polygon: object, max_aspect: float) -> list[np.ndarray]:
    """The centre of a fat footprint, or the two ends of an elongated one's centre line."""
    polygon = max(shapely.get_parts(polygon), key=lambda p: p.area)
    centre = np.asarray(polygon.centroid.coords[0])
    if not polygon.contains(Point(centre)):
        centre = np.asarray(polygon.representative_point().coords[0])
    rect = np.asarray(polygon.minimum_rotated_rectangle.exterior.coords)[:4]
    sides = np.linalg.norm(np.roll(rect, -1, axis=0) - rect, axis=1)
    long_side, short_side = float(sides.max()), float(sides.min())
    if short_side <= 0 or long_side / short_side <= max_aspect:
        return [centre]
    k = int(np.argmax(sides))
    axis = (rect[(k + 1) % 4] - rect[k]) / long_side
    half = long_side / 2 - short_side / 2
    return [centre - half * axis, centre + half * axis]


def _add_point(points: list[np.ndarray], p: np.ndarray) -> int:
    for k, q in enumerate(points):
        if np.linalg.norm(q - p) <= SNAP_M:
            return k
    points.append(np.asarray(p, dtype=float))
    return len(points) - 1


def _spanning_segments(points: list[np.ndarray], anchors: list[int]) -> list[tuple[int, int]]:
    """Segments of a minimum spanning tree over ``anchors`` (Prim, Euclidean)."""
    if len(anchors) < 2:
        return []
    joined, rest, edges = [anchors[0]], set(anchors[1:]), []
    while rest:
        a, b = min(
            ((a, b) for a in joined for b in rest),
            key=lambda e: (float(np.linalg.norm(points[e[0]] - points[e[1]])), e),
        )
        edges.append((a, b))
        joined.append(b)
        rest.remove(b)
    return edges
