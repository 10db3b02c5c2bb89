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
    if values.max() <= ON_PLANE_M:
        return points
    if values.min() >= -ON_PLANE_M:  # nothing strictly inside: empty, or flat on the plane
        return None
    inside = values <= ON_PLANE_M
    a, b, va, vb = points[inside], points[~inside], values[inside], values[~inside]
    t = np.clip(va[:, None] / (va[:, None] - vb[None, :]), 0.0, 1.0)  # va may be > 0 (on)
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


def vertical_extent(planes: np.ndarray, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where vertical lines meet polytopes: ``(z_lo, z_hi)`` of each line in each polytope.

    Args:
        planes: (P, H, 4) half-spaces of P polytopes (padded rows ``0 . x - 1 <= 0`` allowed),
            or (H, 4) for one.
        xy_m: (M, 2) positions of the lines [m].

    Returns:
        (P, M) arrays (or (M,) for one polytope); ``z_lo > z_hi`` where a line misses [m].
    """
    one = np.ndim(planes) == 2
    planes = np.asarray(planes, dtype=float)[None] if one else np.asarray(planes, dtype=float)
    xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
    rest = -(planes[:, :, :2] @ xy.T + planes[:, :, 3:])  # (P, H, M): n_z z <= rest
    n_z = planes[:, :, 2:3]
    up, down = n_z > 1e-12, n_z < -1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = rest / n_z
    z_hi = np.where(up, bound, np.inf).min(axis=1)
    z_lo = np.where(down, bound, -np.inf).max(axis=1)
    misses = np.where(~(up | down), rest < 0, False).any(axis=1)
    z_lo = np.where(misses, np.inf, z_lo)
    z_hi = np.where(misses, -np.inf, z_hi)
    return (z_lo[0], z_hi[0]) if one else (z_lo, z_hi)


def outside_parts(points_m: np.ndarray, planes: np.ndarray) -> list[np.ndarray]:
    """Convex pieces (vertex arrays) of ``hull(points_m)`` outside the intersection of ``planes``.

    A cut along each plane in turn: the piece beyond it is kept, the rest goes on.
    """
    parts: list[np.ndarray] = []
    current: np.ndarray | None = np.asarray(points_m, dtype=float)
    for plane in planes:
        if current is None:
            break
        inner, outer = split(current, plane)
        if outer is not None and volume_m3(outer) > 0.0:
            parts.append(outer)
        current = inner
    return parts
