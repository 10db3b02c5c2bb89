"""The final merge: neighbouring cells whose union is convex become one."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from polyroute.decomposition.coacd.pieces import NOISE_VOLUME_M3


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
