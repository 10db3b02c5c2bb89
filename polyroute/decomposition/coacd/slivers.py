"""Slivers: cells thinner than a minimum are merged into neighbours or cut away.

A cell's width is the least extent of its vertices along one of its face normals. A thin cell
``T`` goes, whole, into a neighbour with the same tunnel flag when the hull of the two exceeds
their free volumes by at most ``tol_m3``. Otherwise each neighbour ``N`` takes the part of
``T`` inside the planes of ``N`` that cross ``T`` (the part of ``T`` right against ``N``: a
wedge on a slab top goes into the cell above it) when that keeps ``N`` convex; the rest of
``T`` is cut into convex pieces along those planes and tried again. What no neighbour can take
joins another sliver whose hull with it is convex (thin slabs side by side), which stays a cell
once wide enough; what is left is dropped: a gap thinner than the minimum, whose volume is
reported.
"""

from __future__ import annotations

import numpy as np

from polyroute.decomposition import polytopes

#: A cell record: (hull points [m], free volume [m^3], is_tunnel).
Record = tuple[np.ndarray, float, bool]
#: Parts smaller than this are boolean noise, dropped silently into the report [m^3].
NOISE_M3 = 1e-15


def absorb_slivers(
    records: list[Record], *, min_width_m: float, tol_m3: float, max_steps: int = 20000
) -> tuple[list[Record], dict[str, float]]:
    """Merge or cut away every record thinner than ``min_width_m``.

    Returns:
        The records left (none thinner than ``min_width_m``) and a report: ``thin_cells``
        (before), ``slivers_merged``, ``sliver_parts_absorbed``, ``slivers_joined`` (slivers
        joined with another), ``slivers_dropped_thin``, ``dropped_thin_gaps_m3`` and
        ``sliver_slack_m3`` (total hull growth of the merges).
    """
    cells = [(np.asarray(p, dtype=float), float(v), bool(t)) for p, v, t in records]
    alive = [True] * len(cells)
    thin = [k for k, c in enumerate(cells) if polytopes.width_m(c[0]) < min_width_m]
    report = {
        "thin_cells": len(thin),
        "slivers_merged": 0,
        "sliver_parts_absorbed": 0,
        "slivers_dropped_thin": 0,
        "slivers_joined": 0,
        "dropped_thin_gaps_m3": 0.0,
        "sliver_slack_m3": 0.0,
    }
    for k in thin:
        alive[k] = False
    pending = [cells[k] for k in thin]
    steps = 0
    while pending and steps < max_steps:
        steps += 1
        sliver = pending.pop(0)
        if sliver[1] <= NOISE_M3:
            report["dropped_thin_gaps_m3"] += max(sliver[1], 0.0)
            continue
        neighbours = _touching(sliver[0], cells, alive, sliver[2])
        merged = _merge_whole(sliver, neighbours, cells, tol_m3)
        if merged is not None:
            k, points, slack = merged
            cells[k] = (points, cells[k][1] + sliver[1], cells[k][2])
            report["slivers_merged"] += 1
            report["sliver_slack_m3"] += slack
            continue
        absorbed = _absorb_part(sliver, neighbours, cells, tol_m3, min_width_m)
        if absorbed is None:
            joined = _join_slivers(sliver, pending, tol_m3)
            if joined is None:
                report["slivers_dropped_thin"] += 1
                report["dropped_thin_gaps_m3"] += sliver[1]
            elif polytopes.width_m(joined[0]) >= min_width_m:
                cells.append(joined)  # side by side, the slivers make a cell wide enough
                alive.append(True)
                report["slivers_joined"] += 1
            else:
                pending.append(joined)
                report["slivers_joined"] += 1
            continue
        k, merged, slack, rest, neighbour_rest = absorbed
        cells[k] = merged
        cells.extend(neighbour_rest)
        alive.extend([True] * len(neighbour_rest))
        report["sliver_parts_absorbed"] += 1
        report["sliver_slack_m3"] += slack
        pending[:0] = rest
    for sliver in pending:  # step budget spent: what is left is cut away
        report["slivers_dropped_thin"] += 1
        report["dropped_thin_gaps_m3"] += sliver[1]
    kept = [c for c, a in zip(cells, alive, strict=True) if a]
    return kept, report


def _touching(
    points: np.ndarray, cells: list[Record], alive: list[bool], tunnel: bool
) -> list[int]:
    """Live cells with the same tunnel flag whose bounds touch those of ``points``."""
    lo, hi = points.min(axis=0) - 1e-7, points.max(axis=0) + 1e-7
    return [
        k
        for k, (p, _, t) in enumerate(cells)
        if alive[k] and t == tunnel and np.all(p.min(axis=0) <= hi) and np.all(lo <= p.max(axis=0))
    ]


def _join_slivers(sliver: Record, pending: list[Record], tol_m3: float) -> Record | None:
    """``sliver`` joined with the pending sliver it grows least with (taken out of ``pending``).

    Candidates have the same tunnel flag and touching bounds, and the hull of the two may exceed
    their free volumes by at most ``tol_m3``; ``None`` when there is none. Thin slabs that CoACD
    cut side by side, each too thin to keep, make one that may be wide enough; dropped one by
    one they would leave a gap wider than any portal spans.
    """
    best = None
    for i in _touching(sliver[0], pending, [True] * len(pending), sliver[2]):
        points, free_m3, _ = pending[i]
        built = polytopes.hull(np.vstack([points, sliver[0]]))
        if built is None:
            continue
        slack = built[2] - free_m3 - sliver[1]
        if slack <= tol_m3 and (best is None or slack < best[1]):
            best = (i, slack, built[0], free_m3)
    if best is None:
        return None
    i, _, points, free_m3 = best
    del pending[i]
    return points, free_m3 + sliver[1], sliver[2]


def _merge_whole(
    sliver: Record, neighbours: list[int], cells: list[Record], tol_m3: float
) -> tuple[int, np.ndarray, float] | None:
    """The neighbour whose hull with the whole sliver grows least, within ``tol_m3``."""
    best = None
    for k in neighbours:
        built = polytopes.hull(np.vstack([cells[k][0], sliver[0]]))
        if built is None:
            continue
        slack = built[2] - cells[k][1] - sliver[1]
        if slack <= tol_m3 and (best is None or slack < best[2]):
            best = (k, built[0], slack)
    return best


def _absorb_part(
    sliver: Record, neighbours: list[int], cells: list[Record], tol_m3: float, min_width_m: float
) -> tuple[int, Record, float, list[Record], list[Record]] | None:
    """A neighbour that takes the part of the sliver against it.

    First the neighbour as it is takes the part of the sliver inside its crossing planes; else
    the neighbour is cut along the sliver's crossing planes too, so that the two parts face
    each other exactly (a thin layer under a wider cell), if no cut-off piece of it is thin.

    Returns:
        ``(neighbour index, merged record, slack, rest of the sliver, rest of the neighbour)``.
    """
    points, free_m3, tunnel = sliver
    ratio = _free_ratio(sliver)
    for k in neighbours:
        planes = _crossing_planes(points, cells[k][0])
        if planes is None:
            continue
        part = polytopes.clip_all(points, planes)
        part_m3 = polytopes.volume_m3(part) * ratio
        if part is None or part_m3 <= NOISE_M3:
            continue
        rest = _outside_parts(points, planes, ratio, tunnel)
        built = polytopes.hull(np.vstack([cells[k][0], part]))
        if built is not None and built[2] - cells[k][1] - part_m3 <= tol_m3:
            slack = built[2] - cells[k][1] - part_m3
            return k, (built[0], cells[k][1] + part_m3, tunnel), slack, rest, []
        cut = _facing_part(cells[k], points, part, part_m3, tol_m3, min_width_m)
        if cut is not None:
            merged, slack, neighbour_rest = cut
            return k, merged, slack, rest, neighbour_rest
    return None


def _facing_part(
    neighbour: Record,
    sliver_points: np.ndarray,
    part: np.ndarray,
    part_m3: float,
    tol_m3: float,
    min_width_m: float,
) -> tuple[Record, float, list[Record]] | None:
    """The neighbour cut along the sliver's crossing planes, its facing piece merged with part.

    ``None`` when the union is not convex or a cut-off piece of the neighbour would be thin.
    """
    points, _, tunnel = neighbour
    planes = _crossing_planes(points, sliver_points)
    if planes is None or not len(planes):
        return None
    ratio = _free_ratio(neighbour)
    facing = polytopes.clip_all(points, planes)
    if facing is None:
        return None
    facing_m3 = polytopes.volume_m3(facing) * ratio
    built = polytopes.hull(np.vstack([facing, part]))
    if built is None or built[2] - facing_m3 - part_m3 > tol_m3:
        return None
    rest = _outside_parts(points, planes, ratio, tunnel)
    pieces = [built[0], *(p for p, _, _ in rest)]
    if any(polytopes.width_m(p) < min_width_m for p in pieces):
        return None
    return (built[0], facing_m3 + part_m3, tunnel), built[2] - facing_m3 - part_m3, rest


def _free_ratio(record: Record) -> float:
    """Free volume per hull volume of a record."""
    total = polytopes.volume_m3(record[0])
    return record[1] / total if total > 0 else 1.0


def _crossing_planes(points: np.ndarray, neighbour: np.ndarray) -> np.ndarray | None:
    """The face planes of ``neighbour`` that cut ``points`` (``None``: one lies wholly outside).

    Planes the sliver lies wholly outside of separate the two; they are left out, since the
    part to absorb lies on their far side. With no separating plane the two overlap: None.
    """
    built = polytopes.hull(neighbour)
    if built is None:
        return None
    values = points @ built[1][:, :3].T + built[1][:, 3]
    outside = values.min(axis=0) >= -polytopes.ON_PLANE_M
    if not outside.any():
        return None
    crossing = (values.min(axis=0) < -polytopes.ON_PLANE_M) & (
        values.max(axis=0) > polytopes.ON_PLANE_M
    )
    return built[1][crossing]


def _outside_parts(
    points: np.ndarray, planes: np.ndarray, free_ratio: float, tunnel: bool
) -> list[Record]:
    """Convex pieces of ``hull(points)`` outside the intersection of ``planes``, as records."""
    return [
        (part, polytopes.volume_m3(part) * free_ratio, tunnel)
        for part in polytopes.outside_parts(points, planes)
    ]
