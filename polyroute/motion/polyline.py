"""Polylines: the point nearest a given one, and the knots that keep a polyline to a tolerance."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from polyroute.lazy import lazy_module


def simplify_polyline(points: np.ndarray, tol_m: float) -> np.ndarray:
    """Indices of the knots that keep a polyline within ``tol_m`` of ``points``.

    The ends, and every knot where a straight run from the last kept knot would leave the
    tolerance: from the kept knot ``a``, the run to ``j`` holds while every point between them
    lies within ``tol_m`` of the segment ``a``-``j``; the first ``j`` where one does not makes
    ``j - 1`` the next kept knot (:func:`polyroute.motion.polyline_kernel.greedy_knots`).
    """
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 2:
        return np.zeros(len(points), dtype=np.int64)
    return _kernel().greedy_knots(points, float(tol_m))


#: :mod:`polyroute.motion.polyline_kernel`, compiled (numba) on the first call.
_kernel: Callable[[], Any] = lazy_module("polyroute.motion.polyline_kernel")


def nearest_on_polyline(
    points: np.ndarray, point: np.ndarray
) -> tuple[int, float, np.ndarray, float]:
    """Segment, parameter along it, point and distance of the polyline point nearest ``point``."""
    a, ab = points[:-1], np.diff(points, axis=0)
    lengths = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum(lengths, 1e-18), 0.0, 1.0)
    closest = a + t[:, None] * ab
    dist = np.linalg.norm(closest - point, axis=1)
    k = int(np.argmin(dist))
    return k, float(t[k]), closest[k].copy(), float(dist[k])
