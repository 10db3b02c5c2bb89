"""Cells from refined pieces: tunnel flags by footprint overlaps, tunnel-boundary cuts, merging."""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from scipy.spatial import ConvexHull, QhullError
from shapely.geometry import MultiPoint

from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.coacd.pieces import NOISE_VOLUME_M3, Piece, Space, corners

#: Footprint areas below this are numerical noise [m^2] (0.1 mm x 0.1 mm).
FOOTPRINT_AREA_TOL_M2 = 1e-8


def ray_hits(points: np.ndarray, pieces: list[ConvexCell]) -> np.ndarray:
    """(points, pieces) mask: the upward vertical ray from the point passes through the piece."""
    hits = np.zeros((len(points), len(pieces)), dtype=bool)
    for k, piece in enumerate(pieces):
        normal_z = piece.equations[:, 2]
        value = points @ piece.equations[:, :3].T + piece.equations[:, 3]
        up, down = normal_z > 1e-12, normal_z < -1e-12
        flat = ~(up | down)
        with np.errstate(divide="ignore", invalid="ignore"):
            limit = -value / normal_z  # inside while value + t * normal_z <= 0
        t_hi = np.where(up, limit, np.inf).min(axis=1)
        t_lo = np.maximum(np.where(down, limit, -np.inf).max(axis=1), 0.0)
        inside_flat = np.where(flat, value, -np.inf).max(axis=1) < -1e-9
        hits[:, k] = inside_flat & (t_hi - t_lo > 1e-9)
    return hits


def footprint(vertices: np.ndarray) -> shapely.Geometry:
    """The convex footprint (projection on the board plane) of a point set."""
    return MultiPoint(np.asarray(vertices)[:, :2]).convex_hull


def _column_midpoint(equations: np.ndarray, x_m: float, y_m: float) -> np.ndarray | None:
    """The middle of the polytope ``equations`` on the vertical line at ``(x_m, y_m)``."""
    normal_z = equations[:, 2]
    value = equations[:, 0] * x_m + equations[:, 1] * y_m + equations[:, 3]
    up, down = normal_z > 1e-12, normal_z < -1e-12
    z_hi = np.min(-value[up] / normal_z[up]) if up.any() else np.inf
    z_lo = np.max(-value[down] / normal_z[down]) if down.any() else -np.inf
    if not np.isfinite(z_hi) or not np.isfinite(z_lo) or z_hi < z_lo:
        return None
    return np.array([x_m, y_m, 0.5 * (z_lo + z_hi)])


def under_tunnel(vertices: np.ndarray, pieces: list[ConvexCell]) -> tuple[float, float, list[int]]:
    """How much of a convex piece's footprint has a tunnel piece above it.

    A convex piece that overlaps no fixture lies wholly below or wholly above a convex tunnel
    piece where their footprints overlap, so one column test per overlap decides which.

    Returns:
        ``(area_under_m2, area_total_m2, indices)``: the footprint area under tunnel pieces, the
        whole footprint area, and the tunnel pieces that are above part of it.
    """
    own = footprint(vertices)
    total = float(own.area)
    if not pieces or total <= 0.0:
        return 0.0, total, []
    covering, indices = [], []
    equations = None  # the piece's half-spaces, computed once, on the first overlap
    for k, piece in enumerate(pieces):
        overlap = own.intersection(footprint(piece.vertices_m))
        if overlap.area <= FOOTPRINT_AREA_TOL_M2:
            continue
        if equations is None:
            try:
                equations = ConvexHull(vertices).equations
            except (QhullError, ValueError):
                break
        anchor = overlap.representative_point()
        midpoint = _column_midpoint(equations, anchor.x, anchor.y)
        if midpoint is not None and ray_hits(midpoint[None, :], [piece])[0, 0]:
            covering.append(overlap)
            indices.append(k)
    if not covering:
        return 0.0, total, []
    return float(shapely.unary_union(covering).area), total, indices


def is_tunnel(vertices: np.ndarray, pieces: list[ConvexCell]) -> bool:
    """More than half of the piece's footprint lies under tunnel pieces."""
    under_m2, total_m2, _ = under_tunnel(vertices, pieces)
    return total_m2 > 0.0 and under_m2 > 0.5 * total_m2


def split_tunnel_boundaries(
    space: Space,
    pieces: list[tuple[Piece, Any]],
    tunnel_pieces: list[ConvexCell],
    *,
    min_volume_m3: float,
) -> tuple[list[tuple[Piece, Any]], dict[str, int]]:
    """Cut ``(piece, solid)`` pairs partly under a tunnel piece along its vertical faces.

    Each cut uses a plane that strictly crosses the piece, and no descendant is crossed by it
    again, so this terminates. Pieces no vertical face divides stay mixed (counted).
    """
    done: list[tuple[Piece, Any]] = []
    pending = list(pieces)
    cuts = mixed = 0
    while pending:
        piece, solid = pending.pop(0)
        vertices = corners(solid)
        if len(vertices) < 4 or not tunnel_pieces:
            done.append((piece, solid))
            continue
        under_m2, total_m2, covering = under_tunnel(vertices, tunnel_pieces)
        if under_m2 <= FOOTPRINT_AREA_TOL_M2 or total_m2 - under_m2 <= FOOTPRINT_AREA_TOL_M2:
            done.append((piece, solid))
            continue
        plane = _vertical_plane(vertices, [tunnel_pieces[k] for k in covering])
        if plane is None:
            mixed += 1
            done.append((piece, solid))
            continue
        cuts += 1
        children = []
        for child in piece.cut(*plane):
            child_solid = space.solid(child)
            if child_solid.volume() >= min_volume_m3:
                children.append((child, child_solid))
        pending[:0] = children
    return done, {"tunnel_boundary_cuts": cuts, "tunnel_mixed_cells": mixed}


def _vertical_plane(
    vertices: np.ndarray, pieces: list[ConvexCell]
) -> tuple[np.ndarray, float] | None:
    """The vertical face plane of ``pieces`` that divides ``vertices`` most evenly."""
    best, best_balance = None, np.inf
    for piece in pieces:
        for n_x, n_y, n_z, d in piece.equations:
            if abs(n_z) > 1e-9:
                continue
            side = vertices @ np.array([n_x, n_y, 0.0]) + d
            if side.min() > -1e-7 or side.max() < 1e-7:
                continue
            balance = abs(int((side > 0).sum()) - int((side < 0).sum()))
            if balance < best_balance:
                best, best_balance = (np.array([n_x, n_y, 0.0]), float(-d)), balance
    return best


def merge_cells(
    cells: list[tuple[np.ndarray, float, bool]], *, tol_m3: float
) -> tuple[list[tuple[np.ndarray, float, bool]], int]:
    """Greedily merge neighbours whose union is convex within ``tol_m3``.

    Args:
        cells: ``(points, free_volume_m3, is_tunnel)`` per cell.
        tol_m3: largest ``hull volume - free volume`` of a merged cell [m^3].

    Returns:
        The merged cells (in input order of their first member) and the number of merges.
    """
    points = [np.asarray(p) for p, _, _ in cells]
    free = [v for _, v, _ in cells]
    tunnel = [t for _, _, t in cells]
    alive = [True] * len(cells)
    lo = np.array([p.min(axis=0) for p in points]) - 1e-7
    hi = np.array([p.max(axis=0) for p in points]) + 1e-7
    merges = 0
    changed = True
    while changed:
        changed = False
        for i in range(len(points)):
            if not alive[i]:
                continue
            touching = np.nonzero(np.all(lo[i] <= hi, axis=1) & np.all(lo <= hi[i], axis=1))[0]
            best, best_slack = None, np.inf
            for j in touching:
                if j == i or not alive[j] or tunnel[j] != tunnel[i]:
                    continue
                merged = _hull_points(np.vstack([points[i], points[j]]))
                if merged is None:
                    continue
                slack = merged[1] - free[i] - free[j]
                if slack <= tol_m3 and slack < best_slack:
                    best, best_slack = (int(j), merged[0]), slack
            if best is None:
                continue
            j, merged_points = best
            points[i], free[i], alive[j] = merged_points, free[i] + free[j], False
            lo[i], hi[i] = merged_points.min(axis=0) - 1e-7, merged_points.max(axis=0) + 1e-7
            merges += 1
            changed = True
    kept = [(points[k], free[k], tunnel[k]) for k in range(len(points)) if alive[k]]
    return kept, merges


def _hull_points(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    if hull.volume <= NOISE_VOLUME_M3:
        return None
    return points[hull.vertices], float(hull.volume)
