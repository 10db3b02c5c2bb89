"""The ``layered`` backend: exact convex columns for 2.5-D work cells, tunnels included.

1. Each fixture piece (convex) casts a footprint (its xy hull) over its height range.
2. All footprint outlines and the board edge are noded into a planar arrangement; every face of
   it has one stack of occupied height intervals above it, hence one list of free intervals.
3. Adjacent faces with the same free intervals are merged into regions; each region is cut by a
   constrained Delaunay triangulation whose corners lie on fixtures or the board edge, and the
   triangles are merged greedily into convex polygons (Hertel-Mehlhorn: drop the longest
   diagonal whose removal keeps both corners convex).
4. Each convex polygon times each maximal free interval is one prism. Prisms stacked with
   nothing between them are one column by construction, so a cable that only rises keeps its
   configuration.
5. Tunnel flags come from the one geometric rule of :mod:`polyroute.decomposition.tunnels`
   (free space straight under fixture material); the prisms already end at every footprint, so
   cells are not cut again, and a cell the rule finds mixed takes its majority's flag.

The result is exact when every piece is a vertical prism (posts, boxes, clips, bridges). Other
pieces (from CoACD on mesh fixtures) are replaced by the prism of their footprint over their
height range, which only removes free space; the removed volume is reported.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon, box

from polyroute.decomposition import tunnels
from polyroute.decomposition.base import ConvexCell
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell

VERSION = "2"
#: Footprint corners are snapped to this grid so that rounding noise makes no sliver faces [m].
GRID_M = 1e-9


@dataclass(frozen=True)
class LayeredOptions:
    """Options of the layered backend.

    Attributes:
        auto_tunnels: mark every cell with a fixture above it as a tunnel (a gripper coming
            down cannot reach it), not only cells under fixtures flagged ``tunnel = true``.
        min_interval_m: free height intervals thinner than this are dropped (their volume is
            reported); such gaps, e.g. under a CoACD piece that hovers a hair above the board,
            cannot hold a cable [m].
        merge_convex: merge triangles into convex polygons (off: one prism per triangle).
        approx_grid_m: grid to which footprints of non-prism pieces (CoACD hulls of mesh
            fixtures) are snapped outward [m].
        max_prism_loss_fraction: the free space the prisms of non-vertical pieces may drop,
            as a fraction of the work volume; beyond it the scene is refused (a leaning or
            overhanging fixture: use the ``coacd`` backend).
    """

    auto_tunnels: bool = True
    min_interval_m: float = 1e-4
    merge_convex: bool = True
    approx_grid_m: float = 2e-4
    max_prism_loss_fraction: float = 1e-3


@dataclass(frozen=True)
class _Footprint:
    polygon: Polygon
    z_lo: float
    z_hi: float
    tunnel: bool


def decompose_layered(
    scene: WorkCell,
    pieces: tuple[tuple[str, ConvexCell], ...],
    *,
    options: LayeredOptions = LayeredOptions(),
    progress: ProgressCallback = no_progress,
) -> tuple[list[ConvexCell], dict[str, object]]:
    """Cut the work volume of ``scene`` minus ``pieces`` (board frame) into convex prisms.

    Returns:
        ``(cells, report)``: cells in the board frame and a JSON-able report.
    """
    height = scene.work_height_m
    half_x, half_y = scene.board_size_m[0] / 2, scene.board_size_m[1] / 2
    board = box(-half_x, -half_y, half_x, half_y)
    footprints, prism_loss = _footprints(pieces, height, options.approx_grid_m)
    refuse_prism_loss(scene, prism_loss, options.max_prism_loss_fraction, "layered")
    progress("layered: arrangement", 0.1)
    regions, dropped_m3 = _regions(board, footprints, height, options.min_interval_m)
    progress("layered: convex partition", 0.4)
    cells: list[ConvexCell] = []
    polygons = 0
    for index, (region, intervals) in enumerate(regions):
        for convex in _convex_partition(region, merge=options.merge_convex):
            polygons += 1
            for z_lo, z_hi, covered, under_tunnel in intervals:
                is_tunnel = under_tunnel or (options.auto_tunnels and covered)
                cells.append(_prism(convex, z_lo, z_hi, is_tunnel))
        progress("layered: convex partition", 0.4 + 0.6 * (index + 1) / len(regions))
    shadows = tunnels.overhangs(pieces, floor_z_m=0.0, auto_tunnels=options.auto_tunnels)
    cells, flag_report = tunnels.reflag(cells, shadows)
    cells.sort(key=_cell_order)
    cells = [_relabel(c, k) for k, c in enumerate(cells)]
    report = {
        "regions": len(regions),
        "polygons": polygons,
        "cells": len(cells),
        "tunnel_cells": sum(c.is_tunnel for c in cells),
        "tunnel_mixed_cells": flag_report["tunnel_mixed_cells"],
        "tunnel_flags_changed": flag_report["tunnel_flags_changed"],
        "prism_approximation_m3": float(sum(prism_loss.values())),
        "dropped_thin_gaps_m3": dropped_m3,
    }
    return cells, report


def refuse_prism_loss(
    scene: WorkCell, loss_by_fixture_m3: dict[str, float], max_fraction: float, backend: str
) -> None:
    """Refuse a scene whose non-vertical pieces would drop too much free space as prisms.

    Raises:
        DecompositionError: the loss exceeds ``max_fraction`` of the work volume; names the
            fixtures that lose most and what to do.
    """
    total_m3 = sum(loss_by_fixture_m3.values())
    work_m3 = scene.board_size_m[0] * scene.board_size_m[1] * scene.work_height_m
    if total_m3 <= max_fraction * work_m3:
        return
    worst = sorted(loss_by_fixture_m3.items(), key=lambda item: -item[1])[:3]
    worst = [(name, loss) for name, loss in worst if loss >= 0.01 * total_m3]
    names = ", ".join(f"{name!r} ({loss * 1e6:.1f} cm^3)" for name, loss in worst)
    raise DecompositionError(
        f"the {backend!r} backend cuts free space into vertical prisms, but fixtures of scene "
        f"{scene.name!r} lean or overhang: as prisms they would drop {total_m3 * 1e6:.1f} cm^3 "
        f"of free space ({100 * total_m3 / work_m3:.2f}% of the work volume, limit "
        f"{100 * max_fraction:.2f}%), most beside {names}. Use the 'coacd' backend "
        f"(--backend coacd), which decomposes the free space under them exactly, or raise "
        f"max_prism_loss_fraction in the {backend} backend's options to accept the loss"
    )


def _footprints(
    pieces: tuple[tuple[str, ConvexCell], ...], height: float, approx_grid_m: float
) -> tuple[list[_Footprint], dict[str, float]]:
    """Footprint prisms of the pieces and, per fixture, the free volume they remove beyond it.

    Pieces that are vertical prisms are kept exactly (corners snapped to 1 nm). Other pieces are
    grown by half a grid step, snapped outward to ``approx_grid_m`` in xy and z, so that the
    near-coincident edges of neighbouring CoACD hulls do not cut slivers out of free space.
    """
    footprints: list[_Footprint] = []
    loss: dict[str, float] = defaultdict(float)
    for name, piece in pieces:
        z_lo = max(float(piece.vertices_m[:, 2].min()), 0.0)
        z_hi = min(float(piece.vertices_m[:, 2].max()), height)
        hull = MultiPoint(piece.vertices_m[:, :2]).convex_hull
        if z_hi - z_lo <= 0 or not isinstance(hull, Polygon) or hull.area <= 0:
            continue
        exact = abs(hull.area * (z_hi - z_lo) - piece.volume_m3) <= 1e-6 * piece.volume_m3
        grid = GRID_M if exact else approx_grid_m
        if not exact:
            hull = hull.buffer(grid / 2, join_style="mitre")
            z_lo = max(np.floor(z_lo / grid) * grid, 0.0)
            z_hi = min(np.ceil(z_hi / grid) * grid, height)
        snapped = shapely.set_precision(hull, grid)
        if not isinstance(snapped, Polygon) or snapped.area <= 0:
            continue
        z_lo, z_hi = round(float(z_lo), 12), round(float(z_hi), 12)
        loss[name] += max(snapped.area * (z_hi - z_lo) - piece.volume_m3, 0.0)
        footprints.append(_Footprint(shapely.normalize(snapped), z_lo, z_hi, piece.is_tunnel))
    return footprints, dict(loss)


def _regions(
    board: Polygon, footprints: list[_Footprint], height: float, min_interval_m: float
) -> tuple[list[tuple[Polygon, tuple[tuple[float, float, bool, bool], ...]]], float]:
    """Faces of the footprint arrangement grouped by their free intervals.

    Also returns the volume of the gaps too thin to keep.
    """
    outlines = [board.exterior, *board.interiors] + [f.polygon.exterior for f in footprints]
    noded = shapely.unary_union(outlines)
    faces = [
        face
        for face in shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
        if face.area > GRID_M**2 and board.contains(face.representative_point())
    ]
    tree = shapely.STRtree([f.polygon for f in footprints]) if footprints else None
    groups: dict[tuple, list[Polygon]] = defaultdict(list)
    dropped_m3 = 0.0
    for face in faces:
        point = face.representative_point()
        covering = [] if tree is None else [footprints[k] for k in tree.query(point, "within")]
        intervals = _free_intervals(covering, height, min_interval_m)
        free_length = height - _occupied_length(covering, height)
        dropped_m3 += face.area * max(free_length - sum(b - a for a, b, _, _ in intervals), 0.0)
        if intervals:
            groups[intervals].append(face)
    regions = []
    for intervals, members in groups.items():
        merged = shapely.union_all(members)
        for part in shapely.get_parts(merged):
            if isinstance(part, Polygon) and part.area > 0:
                regions.append((part, intervals))
    regions.sort(key=lambda r: (round(r[0].centroid.y, 9), round(r[0].centroid.x, 9), r[1]))
    if not regions:
        raise DecompositionError("the fixtures fill the whole work volume: no free space is left")
    return regions, float(dropped_m3)


def _occupied_length(covering: list[_Footprint], height: float) -> float:
    total, z = 0.0, 0.0
    for z_lo, z_hi in sorted((f.z_lo, f.z_hi) for f in covering):
        lo, hi = max(z_lo, z), min(z_hi, height)
        if hi > lo:
            total += hi - lo
        z = max(z, z_hi)
    return total


def _free_intervals(
    covering: list[_Footprint], height: float, min_interval_m: float
) -> tuple[tuple[float, float, bool, bool], ...]:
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


def _convex_partition(region: Polygon, *, merge: bool) -> list[np.ndarray]:
    """Convex polygons (CCW (k, 2) arrays) covering ``region`` exactly."""
    triangles = [
        np.asarray(t.exterior.coords)[:3]
        for t in shapely.get_parts(shapely.constrained_delaunay_triangles(region))
        if t.area > GRID_M**2
    ]
    if not merge:
        return [_ccw(t) for t in triangles]
    return _hertel_mehlhorn(triangles)


def _ccw(points: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    area2 = np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)
    return points if area2 > 0 else points[::-1]


def _hertel_mehlhorn(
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
        cycle = [vid(p) for p in _ccw(tri)]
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


def _prism(polygon_xy: np.ndarray, z_lo: float, z_hi: float, is_tunnel: bool) -> ConvexCell:
    bottom = np.column_stack([polygon_xy, np.full(len(polygon_xy), z_lo)])
    top = np.column_stack([polygon_xy, np.full(len(polygon_xy), z_hi)])
    return ConvexCell.from_points(np.vstack([bottom, top]), is_tunnel=is_tunnel)


def _cell_order(cell: ConvexCell) -> tuple[float, float, float]:
    c = cell.centroid_m
    return (
        round(float(cell.vertices_m[:, 2].min()), 6),
        round(float(c[1]), 6),
        round(float(c[0]), 6),
    )


def _relabel(cell: ConvexCell, number: int) -> ConvexCell:
    z_lo, z_hi = cell.vertices_m[:, 2].min(), cell.vertices_m[:, 2].max()
    return ConvexCell(
        cell.vertices_m,
        cell.faces,
        cell.equations,
        cell.centroid_m,
        cell.volume_m3,
        cell.is_tunnel,
        f"prism {number}: z {z_lo:.4f}..{z_hi:.4f} m",
    )
