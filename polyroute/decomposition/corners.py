"""The ``corners`` backend: paper-scale cells with the fixtures at their corners.

The paper cuts its board into convex polygons whose corners are the components; a post is a
point, not a 16-gon. This backend does the same in 2.5-D and checks that the result is faithful:

1. Fixture pieces cast footprints (as in the ``layered`` backend). A piece *stands* when it
   rests on the board or on standing pieces; the others overhang free space (bridge decks,
   shelves, the upper parts of leaning fixtures). Standing pieces at least
   ``min_obstacle_height_m`` tall are *obstacles*; their footprints, united, are obstacle
   components. Lower ones (a clip's base plate) are steps the cable lies on.
2. The *exact area* is everything under an overhang plus the obstacle components that touch it
   or the board edge. There the free space is cut exactly, as the ``layered`` backend does it,
   one convex prism per free height interval (a bridge gives a tunnel cell under its deck and a
   cell over it).
3. The *open area* is the rest of the board. Each obstacle component in it shrinks to its
   skeleton (a point per piece, a segment for elongated pieces, joined inside the component),
   and the open area is triangulated with the skeletons as vertices and constraints (Shewchuk's
   Triangle), then triangles are merged into convex polygons. Each polygon is one cell over the
   whole work height; it may hold fixture material around its corners.
4. Every open cell is checked: its free part (cell minus obstacles) is connected and has no
   hole, every two cells share one connected free portal, and every corner away from the board
   edge lies on an obstacle. These make the reduced cell sequence change exactly when a cable
   changes which side of an obstacle it passes. An obstacle involved in a failed check moves to
   the exact area and the open area is cut again.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box

from polyroute.decomposition import tunnels
from polyroute.decomposition.arrangement import Footprint
from polyroute.decomposition.arrangement import footprints as piece_footprints
from polyroute.decomposition.arrangement import regions as free_regions
from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.faithful import SNAP_M, check_portals, faithful_cell, violations
from polyroute.decomposition.layered import refuse_prism_loss
from polyroute.decomposition.partition import (
    GRID_M,
    cell_order,
    convex_partition,
    hertel_mehlhorn,
    prism,
    snap_to_grid,
)
from polyroute.decomposition.skeletons import EXACT, SKELETON, obstacle_skeletons
from polyroute.decomposition.thin_parts import NOISE_AREA_M2
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell

VERSION = "4"


@dataclass(frozen=True)
class CornersOptions:
    """Options of the corners backend.

    Attributes:
        auto_tunnels: mark every cell with a fixture above it as a tunnel (a gripper coming
            down cannot reach it), not only cells under fixtures flagged ``tunnel = true``.
        min_obstacle_height_m: standing fixtures lower than this are steps the cable lies
            on, not sides it passes (a clip's base plate) [m].
        max_point_aspect: a standing piece whose footprint is longer than this many times its
            width shrinks to a segment along its length, else to its centre point.
        floor_tol_m: a piece this close to the board, or to the top of a standing piece,
            rests on it [m].
        min_interval_m: free gaps thinner than this are dropped in the exact area [m].
        min_cell_width_m: faces of the exact area thinner than this join a neighbour [m].
        approx_grid_m: grid to which footprints of non-prism pieces are snapped outward [m].
        max_rounds: rounds of moving obstacles to the exact area before giving up.
        max_prism_loss_fraction: the free space the prisms of non-vertical pieces may drop,
            as a fraction of the work volume; beyond it the scene is refused (a leaning or
            overhanging fixture: use the ``coacd`` backend).
    """

    auto_tunnels: bool = True
    min_obstacle_height_m: float = 0.01
    max_point_aspect: float = 3.0
    floor_tol_m: float = 1e-4
    min_interval_m: float = 1e-4
    min_cell_width_m: float = 1e-3
    approx_grid_m: float = 2e-4
    max_rounds: int = 64
    max_prism_loss_fraction: float = 1e-3


def decompose_corners(
    scene: WorkCell,
    pieces: tuple[tuple[str, ConvexCell], ...],
    *,
    options: CornersOptions = CornersOptions(),
    progress: ProgressCallback = no_progress,
) -> tuple[list[ConvexCell], dict[str, object]]:
    """Cut the work volume of ``scene`` into paper-scale convex cells (board frame).

    Returns:
        ``(cells, report)``: cells in the board frame and a JSON-able report.

    Raises:
        DecompositionError: no free space, or no faithful partition within ``max_rounds``.
    """
    height = scene.work_height_m
    half_x, half_y = scene.board_size_m[0] / 2, scene.board_size_m[1] / 2
    board = box(-half_x, -half_y, half_x, half_y)
    footprints, prism_loss = piece_footprints(pieces, height, options.approx_grid_m)
    refuse_prism_loss(scene, prism_loss, options.max_prism_loss_fraction, "corners")
    standing = _standing(footprints, options.floor_tol_m)
    covered = shapely.union_all(
        [f.polygon for f, s in zip(footprints, standing, strict=True) if not s]
    ).intersection(board)
    tall = [
        f.polygon
        for f, s in zip(footprints, standing, strict=True)
        if s and f.z_hi >= options.min_obstacle_height_m
    ]
    components = _obstacle_components(tall, options.min_cell_width_m)
    # refinement level of each obstacle: its skeleton, its hull, or exact
    level = {
        k: EXACT if c.distance(board.exterior) <= SNAP_M or c.intersects(covered) else SKELETON
        for k, c in enumerate(components)
    }
    progress("corners: open area", 0.1)
    rounds = 0
    while rounds < options.max_rounds:
        rounds += 1
        exact = {k for k, v in level.items() if v == EXACT}
        exact_area = shapely.union_all([covered, *[components[k] for k in sorted(exact)]])
        open_area = board.difference(exact_area)
        coarse = [k for k in range(len(components)) if k not in exact]
        skeletons, bad = obstacle_skeletons(
            components, coarse, level, footprints, standing, options
        )
        if not bad:
            triangles = _triangulate(open_area, skeletons)
            bad = violations(triangles, components, coarse)
        if not bad:
            break
        for k in bad:
            level[k] += 1
    if bad:
        raise DecompositionError(
            f"no faithful corners partition after {options.max_rounds} rounds; use the "
            f"'layered' backend for this scene"
        )
    progress("corners: convex partition", 0.5)
    obstacle_union = shapely.union_all([components[k] for k in coarse])
    skeleton_xy = {tuple(np.round(p, 12)) for k in coarse for p in skeletons[k][0]}
    polygons = hertel_mehlhorn(
        triangles, accept=lambda xy: faithful_cell(xy, obstacle_union, skeleton_xy)
    )
    check_portals(polygons, obstacle_union)
    shadows = tunnels.overhangs(pieces, floor_z_m=0.0, auto_tunnels=options.auto_tunnels)
    material = [piece for _, piece in pieces]
    cells, open_flags = tunnels.reflag(
        [prism(p, 0.0, height, False) for p in polygons], shadows, material=material
    )
    exact_cells, dropped_m3 = _exact_cells(exact_area, footprints, height, options)
    exact_cells, exact_flags = tunnels.reflag(exact_cells, shadows)
    cells.extend(exact_cells)
    cells.sort(key=cell_order)
    cells = [_relabel(c, k) for k, c in enumerate(cells)]
    progress("corners: cells", 1.0)
    report = {
        "cells": len(cells),
        "open_cells": len(polygons),
        "exact_cells": len(exact_cells),
        "tunnel_cells": sum(c.is_tunnel for c in cells),
        "tunnel_mixed_cells": open_flags["tunnel_mixed_cells"] + exact_flags["tunnel_mixed_cells"],
        "tunnel_flags_changed": (
            open_flags["tunnel_flags_changed"] + exact_flags["tunnel_flags_changed"]
        ),
        "obstacles": len(components),
        "obstacles_at_corners": len(coarse),
        "obstacles_exact": len(exact),
        "rounds": rounds,
        "cells_hold_fixtures": True,
        "prism_approximation_m3": float(sum(prism_loss.values())),
        "dropped_thin_gaps_m3": dropped_m3,
    }
    return cells, report


def _standing(footprints: list[Footprint], floor_tol_m: float) -> list[bool]:
    """Which pieces rest on the board or on standing pieces (no free space right under them)."""
    order = sorted(range(len(footprints)), key=lambda k: footprints[k].z_lo)
    standing = [False] * len(footprints)
    for k in order:
        f = footprints[k]
        if f.z_lo <= floor_tol_m:
            standing[k] = True
            continue
        support = [
            footprints[j].polygon
            for j in order
            if standing[j] and abs(footprints[j].z_hi - f.z_lo) <= floor_tol_m
        ]
        bare = f.polygon.difference(shapely.union_all(support)) if support else f.polygon
        standing[k] = bare.area <= 1e-6 * f.polygon.area
    return standing


def _obstacle_components(outlines: list[Polygon], min_width_m: float) -> list[Polygon]:
    """Connected obstacles: footprints closer than ``min_width_m`` are one, gap filled.

    No cable passes between them, and a gap that thin would only make sliver cells.
    """
    if not outlines:
        return []
    union = shapely.union_all(outlines)
    closed = union.buffer(min_width_m / 2, join_style="mitre").buffer(
        -min_width_m / 2, join_style="mitre"
    )
    gaps = [g for g in shapely.get_parts(closed.difference(union)) if g.area > NOISE_AREA_M2]
    if gaps:
        union = snap_to_grid(shapely.union_all([union, *gaps]), GRID_M)
    return [c for c in shapely.get_parts(union) if isinstance(c, Polygon)]


def _triangulate(
    open_area: object, skeletons: dict[int, tuple[list[np.ndarray], list[tuple[int, int]]]]
) -> list[np.ndarray]:
    """Constrained triangulation of the open area with the skeletons as vertices and edges."""
    import triangle

    index: dict[tuple[float, float], int] = {}
    xy: list[tuple[float, float]] = []
    segments: list[tuple[int, int]] = []

    def vid(p: object) -> int:
        key = (round(float(p[0]), 12), round(float(p[1]), 12))  # type: ignore[index]
        if key not in index:
            index[key] = len(xy)
            xy.append(key)
        return index[key]

    holes = []
    for part in shapely.get_parts(open_area):
        if not isinstance(part, Polygon) or part.area <= 0:
            continue
        for ring in (part.exterior, *part.interiors):
            ids = [vid(p) for p in np.asarray(ring.coords)[:-1]]
            segments.extend(zip(ids, ids[1:] + ids[:1], strict=True))
        for ring in part.interiors:
            holes.append(np.asarray(Polygon(ring).representative_point().coords[0]))
    for points, skeleton_segments in skeletons.values():
        ids = [vid(p) for p in points]
        segments.extend((ids[a], ids[b]) for a, b in skeleton_segments)
    data: dict[str, np.ndarray] = {
        "vertices": np.array(xy, dtype=float),
        "segments": np.array(segments, dtype=np.int32).reshape(-1, 2),
    }
    if holes:
        data["holes"] = np.array(holes, dtype=float)
    out = triangle.triangulate(data, "pQ")
    vertices, triangles = out["vertices"], out.get("triangles", np.zeros((0, 3), int))
    kept = []
    for tri in triangles:
        corners = vertices[tri]
        (ax, ay), (bx, by) = corners[1] - corners[0], corners[2] - corners[0]
        area = 0.5 * abs(ax * by - ay * bx)
        if area <= 1e-14 or open_area.distance(Point(corners.mean(axis=0))) > SNAP_M:
            continue
        kept.append(corners)
    return kept


def _exact_cells(
    exact_area: object, footprints: list[Footprint], height: float, options: CornersOptions
) -> tuple[list[ConvexCell], float]:
    """Exact convex prisms of the free space over the exact area, one per free interval."""
    cells: list[ConvexCell] = []
    dropped_m3 = 0.0
    for part in shapely.get_parts(exact_area):
        if not isinstance(part, Polygon) or part.area <= 1e-12:
            continue
        try:
            arrangement = free_regions(
                part,
                footprints,
                height,
                min_interval_m=options.min_interval_m,
                min_width_m=options.min_cell_width_m,
            )
        except DecompositionError:
            continue  # fully occupied: no free space over this part
        dropped_m3 += arrangement.dropped_m3
        by_interval: dict[tuple, list[Polygon]] = defaultdict(list)
        for polygon, intervals in arrangement.regions:
            for interval in intervals:
                by_interval[interval].append(polygon)
        for (z_lo, z_hi, covered, under_tunnel), members in sorted(by_interval.items()):
            is_tunnel = under_tunnel or (options.auto_tunnels and covered)
            for region in shapely.get_parts(shapely.union_all(members)):
                if not isinstance(region, Polygon) or region.area <= 1e-12:
                    continue
                for convex in convex_partition(region, merge=True):
                    cells.append(prism(convex, z_lo, z_hi, is_tunnel))
    return cells, float(dropped_m3)


def _relabel(cell: ConvexCell, number: int) -> ConvexCell:
    z_lo, z_hi = cell.vertices_m[:, 2].min(), cell.vertices_m[:, 2].max()
    kind = "tunnel" if cell.is_tunnel else "cell"
    return ConvexCell(
        cell.vertices_m,
        cell.faces,
        cell.equations,
        cell.centroid_m,
        cell.volume_m3,
        cell.is_tunnel,
        f"{kind} {number}: {len(cell.vertices_m) // 2}-gon, z {z_lo:.4f}..{z_hi:.4f} m",
    )
