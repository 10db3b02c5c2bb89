"""Small exact operations on convex polytopes given by their points: hull, clip, width."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

#: A point this close to a plane lies on it [m].
ON_PLANE_M = 1e-9


def hull(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """``(vertices, equations, volume)`` of the hull of ``points_m``; ``None`` if flat."""
    try:
        h = ConvexHull(np.asarray(points_m, dtype=float))
    except (QhullError, ValueError):
        return None
    if h.volume <= 0.0:
        return None
    return h.points[h.vertices], h.equations, float(h.volume)


def volume_m3(points_m: np.ndarray | None) -> float:
    """Volume of the hull of ``points_m`` (0 when flat or ``None``) [m^3]."""
    if points_m is None or len(points_m) < 4:
        return 0.0
    built = hull(points_m)
    return 0.0 if built is None else built[2]


def clip(points_m: np.ndarray, plane: np.ndarray) -> np.ndarray | None:
    """Vertices of ``hull(points_m)`` intersected with ``n . x + d <= 0``; ``None`` if empty.

    The intersection of a convex polytope with a half-space is the hull of its points inside
    and of the points where segments between an inside and an outside point cross the plane.
    """
    points = np.asarray(points_m, dtype=float)
    values = points @ plane[:3] + plane[3]
    inside = values <= ON_PLANE_M
    if inside.all():
        return points
    if not inside.any():
        return None
    a, b, va, vb = points[inside], points[~inside], values[inside], values[~inside]
    t = va[:, None] / (va[:, None] - vb[None, :])
    crossing = a[:, None, :] + t[..., None] * (b[None, :, :] - a[:, None, :])
    built = hull(np.vstack([a, crossing.reshape(-1, 3)]))
    return None if built is None else built[0]


def clip_all(points_m: np.ndarray, planes: np.ndarray) -> np.ndarray | None:
    """Vertices of ``hull(points_m)`` intersected with every half-space of ``planes``."""
    current: np.ndarray | None = np.asarray(points_m, dtype=float)
    for plane in planes:
        current = clip(current, plane)
        if current is None:
            return None
    return current


def split(points_m: np.ndarray, plane: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The parts of ``hull(points_m)`` on the inner (``n . x + d <= 0``) and outer side."""
    return clip(points_m, plane), clip(points_m, -np.asarray(plane, dtype=float))


def width_m(points_m: np.ndarray, equations: np.ndarray | None = None) -> float:
    """Thickness of a convex polytope: the least extent along one of its face normals [m]."""
    points = np.asarray(points_m, dtype=float)
    if equations is None:
        built = hull(points)
        if built is None:
            return 0.0
        equations = built[1]
    projected = points @ np.asarray(equations)[:, :3].T
    return float((projected.max(axis=0) - projected.min(axis=0)).min())


def crosses(points_m: np.ndarray, plane: np.ndarray, *, margin_m: float = ON_PLANE_M) -> bool:
    """``plane`` has points of the polytope strictly on both of its sides."""
    values = np.asarray(points_m) @ plane[:3] + plane[3]
    return bool(values.min() < -margin_m and values.max() > margin_m)
