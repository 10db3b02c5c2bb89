"""The greedy knot choice of :func:`polyroute.motion.polyline.simplify_polyline`, compiled."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit("int64[::1](float64[:, ::1], float64)", cache=True, nogil=True)
def greedy_knots(points: np.ndarray, tol_m: float) -> np.ndarray:
    """Indices of the kept knots of the (N >= 2, 3) polyline ``points`` (see the caller).

    For each candidate end ``j`` the run from the last kept knot ``a`` is tested point by
    point: the distance of ``p_i`` (``a < i < j``) to the segment ``a``-``j`` is
    ``|a + clip(t, 0, 1) (j - a) - p_i|`` with ``t = (p_i - a) . (j - a) / |j - a|^2``.
    """
    n = points.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    count, anchor = 1, 0
    tol2 = tol_m * tol_m
    for j in range(2, n):
        ax, ay, az = points[anchor, 0], points[anchor, 1], points[anchor, 2]
        bx, by, bz = points[j, 0] - ax, points[j, 1] - ay, points[j, 2] - az
        length2 = max(bx * bx + by * by + bz * bz, 1e-18)
        for i in range(anchor + 1, j):
            px, py, pz = points[i, 0] - ax, points[i, 1] - ay, points[i, 2] - az
            t = min(max((px * bx + py * by + pz * bz) / length2, 0.0), 1.0)
            dx, dy, dz = t * bx - px, t * by - py, t * bz - pz
            if dx * dx + dy * dy + dz * dz > tol2:
                anchor = j - 1
                keep[count] = anchor
                count += 1
                break
    keep[count] = n - 1
    return keep[: count + 1]
