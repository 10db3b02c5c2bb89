"""Cells from refined pieces: tunnel flags by vertical rays, tunnel-boundary cuts, merging."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.coacd.pieces import NOISE_VOLUME_M3, Piece, Space, corners


def samples(vertices: np.ndarray) -> np.ndarray:
    """The centroid of ``vertices`` and every vertex pulled 10% towards it."""
    centroid = vertices.mean(axis=0)
    return np.vstack([centroid, centroid + 0.9 * (vertices - centroid)])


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


def is_tunnel(vertices: np.ndarray, pieces: list[ConvexCell]) -> bool:
    """The centroid's ray, or most sample rays, pass through one of ``pieces``."""
    if not pieces:
        return False
    hits = ray_hits(samples(vertices), pieces).any(axis=1)
    return bool(hits[0] or hits.mean() > 0.5)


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
        hits = ray_hits(samples(vertices), tunnel_pieces)
        if hits.any(axis=1).all() or not hits.any():
            done.append((piece, solid))
            continue
        plane = _vertical_plane(vertices, [tunnel_pieces[k] for k in np.nonzero(hits.any(0))[0]])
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
