"""Parts of the footprint arrangement thinner than the minimum cell width, and what becomes of them.

No cable fits into free space narrower than the minimum cell width (1 mm against a cable of a
few mm), but a cell that thin breaks what is computed from cells (portals, widths, place points).
Two kinds arise:

- **thin faces**, slivers between near-coincident edges of different pieces; a thin face joins
  the neighbouring face it shares most boundary with and takes its free intervals, preferring a
  neighbour whose free space lies inside the sliver's (the sliver's extra free space is dropped,
  never fixture material taken in). Joining keeps the cells on both sides of a sliver adjacent.
- **thin arms** of a region (a slot between two fixtures, a strip left along a region's side,
  a sharp tip), found by a morphological opening with a disk of the minimum width. An arm goes
  to a neighbouring region that it widens rather than lengthens (it survives that region's
  opening) and whose free space lies inside the arm's; otherwise it is cut away.

Every volume dropped is counted, so the decomposition report accounts for the gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import shapely
from shapely.geometry import Polygon

from polyroute.decomposition.partition import GRID_M, snap_to_grid

#: Free ``(z_lo, z_hi, covered, under_tunnel)`` height intervals over one face [m].
Intervals = tuple[tuple[float, float, bool, bool], ...]

#: Pieces of a region's difference with its opening smaller than this are rounding noise [m^2].
NOISE_AREA_M2 = 1e-12


@dataclass(frozen=True)
class ThinFaces:
    """Free intervals of every face after thin faces joined a neighbour, with the bookkeeping."""

    intervals: list[Intervals]
    merged: int
    dropped_m3: float


def merge_thin_faces(
    faces: list[Polygon], intervals: list[Intervals], min_width_m: float
) -> ThinFaces:
    """Give every free face thinner than ``min_width_m`` the free intervals of a wide neighbour.

    Only a neighbour whose free space lies within the sliver's qualifies (the sliver never takes
    in fixture material); of those, the one sharing most boundary. Slivers next to a wide free
    face join it first; slivers next only to other slivers join through them, pass by pass. A
    sliver with no qualifying neighbour reachable this way is cut away.
    """
    result = list(intervals)
    thin = [bool(result[k]) and _eroded(face, min_width_m).is_empty for k, face in enumerate(faces)]
    pending = {k for k, is_thin in enumerate(thin) if is_thin}
    if not pending:
        return ThinFaces(result, 0, 0.0)
    tree = shapely.STRtree(faces)
    settled = [bool(result[k]) and not thin[k] for k in range(len(faces))]
    merged, dropped_m3 = 0, 0.0
    while pending:
        choices = {}
        for k in sorted(pending):
            best = None
            for j in tree.query(faces[k], predicate="intersects"):
                if j == k or not settled[j]:
                    continue
                shared = _contact_m(faces[k], faces[j])
                if shared <= GRID_M or not _free_within(result[j], result[k]):
                    continue
                if best is None or shared > best[0]:
                    best = (shared, int(j))
            if best is not None:
                choices[k] = best[1]
        if not choices:
            break
        for k, j in choices.items():
            area = faces[k].area
            dropped_m3 += area * interval_length(minus(result[k], result[j]))
            result[k] = result[j]
            settled[k] = True
            merged += 1
        pending -= set(choices)
    for k in pending:  # no cable fits there, and no neighbour can take it in
        dropped_m3 += faces[k].area * interval_length(result[k])
        result[k] = ()
    return ThinFaces(result, merged, dropped_m3)


def interval_length(intervals: Intervals) -> float:
    """Total height of ``intervals`` [m]."""
    return float(sum(z_hi - z_lo for z_lo, z_hi, _, _ in intervals))


def minus(a: Intervals, b: Intervals) -> Intervals:
    """The parts of intervals ``a`` outside every interval of ``b``."""
    out = []
    for a_lo, a_hi, covered, tunnel in a:
        pieces = [(a_lo, a_hi)]
        for b_lo, b_hi, _, _ in b:
            pieces = [
                part
                for lo, hi in pieces
                for part in ((lo, min(hi, b_lo)), (max(lo, b_hi), hi))
                if part[1] - part[0] > 0
            ]
        out.extend((lo, hi, covered, tunnel) for lo, hi in pieces)
    return tuple(out)


@dataclass(frozen=True)
class ThinArms:
    """Regions with their thin arms moved or cut, and the counts and volume of doing so."""

    regions: list[tuple[Polygon, Intervals]]
    moved: int
    cut: int
    dropped_m3: float


def _eroded(polygon: Polygon, width_m: float) -> Polygon:
    """Where a disk of diameter ``width_m`` inside ``polygon`` can be centred (mitred)."""
    return polygon.buffer(-width_m / 2, join_style="mitre")


def _contact_m(a: Polygon, b: Polygon) -> float:
    """Length of the boundary two polygons share [m]."""
    return a.boundary.intersection(b.boundary).length


def _free_within(a: Intervals, b: Intervals) -> bool:
    """Free intervals ``a`` lie within ``b`` (taking ``a`` over takes in no fixture material)."""
    return interval_length(minus(a, b)) <= GRID_M


def opening(polygon: Polygon, width_m: float) -> Polygon:
    """The part of ``polygon`` that a disk of diameter ``width_m`` sweeps (mitred corners)."""
    inner = _eroded(polygon, width_m)
    if inner.is_empty:
        return inner
    return inner.buffer(width_m / 2, join_style="mitre").intersection(polygon)


def trim_thin_arms(regions: list[tuple[Polygon, Intervals]], min_width_m: float) -> ThinArms:
    """Move each arm of a region thinner than ``min_width_m`` to a neighbour it widens, or cut."""
    polygons = [polygon for polygon, _ in regions]
    intervals = [region_intervals for _, region_intervals in regions]
    moved = cut = 0
    dropped_m3 = 0.0
    for a in range(len(polygons)):
        thin = polygons[a].difference(opening(polygons[a], min_width_m))
        arms = [p for p in shapely.get_parts(thin) if p.area > NOISE_AREA_M2]
        if not arms:
            continue
        polygons[a] = polygons[a].difference(shapely.union_all(arms))
        for arm in arms:
            target = _widened_neighbour(arm, a, polygons, intervals, min_width_m)
            if target is None:
                cut += 1
                dropped_m3 += arm.area * interval_length(intervals[a])
                continue
            moved += 1
            dropped_m3 += arm.area * interval_length(minus(intervals[a], intervals[target]))
            polygons[target] = polygons[target].union(arm)
    kept = [
        (part, region_intervals)
        for polygon, region_intervals in zip(polygons, intervals, strict=True)
        for part in shapely.get_parts(snap_to_grid(polygon, GRID_M))
        if isinstance(part, Polygon) and part.area > NOISE_AREA_M2
    ]
    return ThinArms(kept, moved, cut, dropped_m3)


def _widened_neighbour(
    arm: Polygon,
    owner: int,
    polygons: list[Polygon],
    intervals: list[Intervals],
    min_width_m: float,
) -> int | None:
    """The neighbour that ``arm`` widens, with free space inside the owner's; longest contact."""
    best: tuple[float, int] | None = None
    for r, polygon in enumerate(polygons):
        if r == owner or not polygon.intersects(arm):
            continue
        shared = _contact_m(polygon, arm)
        if shared <= GRID_M or not _free_within(intervals[r], intervals[owner]):
            continue
        kept = opening(polygon.union(arm), min_width_m).intersection(arm).area
        if kept < 0.99 * arm.area:
            continue
        if best is None or shared > best[0]:
            best = (shared, r)
    return None if best is None else best[1]
