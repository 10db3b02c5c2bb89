"""The planar arrangement of fixture footprints that the prism backends cut free space from.

1. Each fixture piece (convex) casts a footprint (its xy hull) over its height range.
2. All footprint outlines and the board edge are noded into a planar arrangement; every face of
   it has one stack of occupied height intervals above it, hence one list of free intervals.
3. Faces thinner than the minimum cell width join a neighbour, and adjacent faces with the same
   free intervals are merged into regions; thin arms of regions go to a neighbour they widen or
   are cut away (:mod:`polyroute.decomposition.thin_parts`).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon

from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.partition import GRID_M, snap_to_grid
from polyroute.decomposition.thin_parts import (
    Intervals,
    interval_length,
    merge_thin_faces,
    trim_thin_arms,
)
from polyroute.errors import DecompositionError


@dataclass(frozen=True)
class Footprint:
    """A fixture piece as a vertical prism: its xy outline over ``[z_lo, z_hi]`` [m]."""

    polygon: Polygon
    z_lo: float
    z_hi: float
    tunnel: bool


@dataclass(frozen=True)
class Regions:
    """Regions of the arrangement and the volume bookkeeping of building them.

    Attributes:
        regions: ``(polygon, free intervals)`` per region, in a deterministic order.
        dropped_m3: free volume left out: gaps thinner than the minimum interval, slivers'
            free space their neighbour lacks, and slivers with no free neighbour.
        sliver_faces: faces thinner than the minimum width that joined a neighbour.
        arms_moved: thin arms of regions given to a neighbouring region they widen.
        arms_cut: thin arms of regions cut away (slots between fixtures, sharp tips).
    """

    regions: list[tuple[Polygon, Intervals]]
    dropped_m3: float
    sliver_faces: int
    arms_moved: int
    arms_cut: int


def footprints(
    pieces: tuple[tuple[str, ConvexCell], ...], height: float, approx_grid_m: float
) -> tuple[list[Footprint], dict[str, float]]:
    """Footprint prisms of the pieces and, per fixture, the free volume they remove beyond it.

    A fixture whose pieces are all vertical prisms (primitives) is kept exactly (corners snapped
    to 1 nm). Every piece of any other fixture (CoACD hulls of a mesh) is grown by half a grid
    step and snapped outward to ``approx_grid_m`` in xy and z, all on the same grid, so that the
    near-coincident edges of neighbouring hulls become one edge instead of cutting slivers out of
    free space.
    """
    shapes = []
    approximate: set[str] = set()
    for name, piece in pieces:
        z_lo = max(float(piece.vertices_m[:, 2].min()), 0.0)
        z_hi = min(float(piece.vertices_m[:, 2].max()), height)
        hull = MultiPoint(piece.vertices_m[:, :2]).convex_hull
        if z_hi - z_lo <= 0 or not isinstance(hull, Polygon) or hull.area <= 0:
            continue
        if abs(hull.area * (z_hi - z_lo) - piece.volume_m3) > 1e-6 * piece.volume_m3:
            approximate.add(name)
        shapes.append((name, piece, hull, z_lo, z_hi))
    found: list[Footprint] = []
    loss: dict[str, float] = defaultdict(float)
    for name, piece, hull, z_lo, z_hi in shapes:
        grid = approx_grid_m if name in approximate else GRID_M
        if name in approximate:
            z_lo = max(np.round(z_lo / grid) * grid, 0.0)
            z_hi = min(np.round(z_hi / grid) * grid, height)
        snapped = snap_to_grid(hull, grid)
        if not isinstance(snapped, Polygon) or snapped.area <= 0:
            continue
        z_lo, z_hi = round(float(z_lo), 12), round(float(z_hi), 12)
        loss[name] += max(snapped.area * (z_hi - z_lo) - piece.volume_m3, 0.0)
        found.append(Footprint(shapely.normalize(snapped), z_lo, z_hi, piece.is_tunnel))
    return found, dict(loss)


def regions(
    board: Polygon,
    footprints: list[Footprint],
    height: float,
    *,
    min_interval_m: float,
    min_width_m: float,
) -> Regions:
    """Faces of the footprint arrangement over ``board``, slivers merged, grouped by free intervals.

    Raises:
        DecompositionError: the fixtures leave no free space over ``board``.
    """
    outlines = [board.exterior, *board.interiors] + [f.polygon.exterior for f in footprints]
    noded = shapely.unary_union(outlines)
    faces = [
        face
        for face in shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
        if face.area > GRID_M**2 and board.contains(face.representative_point())
    ]
    tree = shapely.STRtree([f.polygon for f in footprints]) if footprints else None
    intervals: list[Intervals] = []
    dropped_m3 = 0.0
    for face in faces:
        point = face.representative_point()
        covering = [] if tree is None else [footprints[k] for k in tree.query(point, "within")]
        face_intervals = free_intervals(covering, height, min_interval_m)
        free_length = height - occupied_length(covering, height)
        dropped_m3 += face.area * max(free_length - interval_length(face_intervals), 0.0)
        intervals.append(face_intervals)
    slivers = merge_thin_faces(faces, intervals, min_width_m)
    groups: dict[Intervals, list[Polygon]] = defaultdict(list)
    for face, face_intervals in zip(faces, slivers.intervals, strict=True):
        if face_intervals:
            groups[face_intervals].append(face)
    found = []
    for group_intervals, members in groups.items():
        for part in shapely.get_parts(shapely.union_all(members)):
            if isinstance(part, Polygon) and part.area > 0:
                found.append((part, group_intervals))
    arms = trim_thin_arms(found, min_width_m)
    found = arms.regions
    found.sort(key=lambda r: (round(r[0].centroid.y, 9), round(r[0].centroid.x, 9), r[1]))
    if not found:
        raise DecompositionError("the fixtures fill the whole work volume: no free space is left")
    return Regions(
        found,
        float(dropped_m3 + slivers.dropped_m3 + arms.dropped_m3),
        slivers.merged,
        arms.moved,
        arms.cut,
    )


def occupied_length(covering: list[Footprint], height: float) -> float:
    """Total height over ``[0, height]`` that the ``covering`` footprints occupy [m]."""
    total, z = 0.0, 0.0
    for z_lo, z_hi in sorted((f.z_lo, f.z_hi) for f in covering):
        lo, hi = max(z_lo, z), min(z_hi, height)
        if hi > lo:
            total += hi - lo
        z = max(z, z_hi)
    return total


def free_intervals(covering: list[Footprint], height: float, min_interval_m: float) -> Intervals:
    """Free ``(z_lo, z_hi, covered, under_tunnel)`` intervals of one stack of obstacles."""
    occupied = sorted((f.z_lo, f.z_hi, f.tunnel) for f in covering)
    free: list[tuple[float, float, bool, bool]] = []
    z = 0.0
    for z_lo, z_hi, tunnel in occupied:
        if z_lo - z > min_interval_m:
            free.append((round(z, 12), round(z_lo, 12), True, tunnel))
        z = max(z, z_hi)
    if height - z > min_interval_m:
        free.append((round(z, 12), round(height, 12), False, False))
    return tuple(free)
