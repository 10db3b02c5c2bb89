"""Triangle meshes for the layers (numpy and trimesh only, no meshcat): tubes, arrows, spheres.

Every function returns ``(vertices (V, 3) float, faces (F, 3) int)`` in the frame of its inputs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from polyroute.errors import PolyrouteError

Mesh = tuple[np.ndarray, np.ndarray]


def tube(points_m: np.ndarray, radius_m: float, *, sides: int = 12) -> Mesh:
    """A closed tube of ``radius_m`` swept along the polyline ``points_m`` (N, 3).

    The cross-section is carried along with parallel-transport frames (no twist at bends);
    both ends are capped. Consecutive duplicate points are dropped.

    Raises:
        PolyrouteError: fewer than two distinct points or a non-positive radius.
    """
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise PolyrouteError(f"a tube needs (N, 3) points, got shape {pts.shape}")
    if radius_m <= 0:
        raise PolyrouteError(f"a tube needs a positive radius, got {radius_m} m")
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
    pts = pts[keep]
    if len(pts) < 2:
        raise PolyrouteError("a tube needs at least two distinct points")
    seg = np.diff(pts, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tangents = np.vstack([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-12)
    normals = np.empty_like(tangents)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 2]) < 0.9 else np.array([1.0, 0, 0])
    n = np.cross(tangents[0], helper)
    normals[0] = n / np.linalg.norm(n)
    for k in range(1, len(pts)):
        n = normals[k - 1] - np.dot(normals[k - 1], tangents[k]) * tangents[k]
        norm = np.linalg.norm(n)
        if norm < 1e-9:  # a hairpin: keep any perpendicular
            n = np.cross(tangents[k], helper)
            norm = np.linalg.norm(n)
        normals[k] = n / norm
    binormals = np.cross(tangents, normals)
    angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.cos(angles)[None, :, None] * normals[:, None, :]
    ring = ring + np.sin(angles)[None, :, None] * binormals[:, None, :]
    # mitre the joints: stretch each ring along its bend direction by 1 / cos(half bend angle),
    # capped at 2, so the tube keeps its radius round corners instead of pinching
    bend = np.zeros_like(pts)
    bend[1:-1] = seg[1:] - seg[:-1]
    bend_norm = np.linalg.norm(bend, axis=1, keepdims=True)
    bend = np.where(bend_norm > 1e-9, bend / np.maximum(bend_norm, 1e-12), 0.0)
    stretch = 1.0 / np.clip(np.einsum("ij,ij->i", np.vstack([seg[:1], seg]), tangents), 0.5, 1.0)
    along = np.einsum("kaj,kj->ka", ring, bend)[..., None] * bend[:, None, :]
    ring = ring + (stretch[:, None, None] - 1.0) * along
    vertices = (pts[:, None, :] + radius_m * ring).reshape(-1, 3)
    i = np.arange(len(pts) - 1)[:, None]
    j = np.arange(sides)[None, :]
    a = i * sides + j
    b = i * sides + (j + 1) % sides
    c = a + sides
    d = b + sides
    side_faces = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)
    first, last = len(vertices), len(vertices) + 1
    vertices = np.vstack([vertices, pts[0], pts[-1]])
    start = np.column_stack([np.full(sides, first), (j[0] + 1) % sides, j[0]])
    end_ring = (len(pts) - 1) * sides
    end = np.column_stack([np.full(sides, last), end_ring + j[0], end_ring + (j[0] + 1) % sides])
    return vertices, np.vstack([side_faces, start, end]).astype(np.int64)


def arrow(start_m: np.ndarray, end_m: np.ndarray, radius_m: float, *, head: float = 2.8) -> Mesh:
    """A straight arrow from ``start_m`` to ``end_m``: shaft of ``radius_m``, cone head.

    The head is ``head`` times the shaft radius wide and at most a third of the length long.
    A zero-length arrow becomes a small sphere at ``start_m``.
    """
    p0, p1 = np.asarray(start_m, dtype=float), np.asarray(end_m, dtype=float)
    length = float(np.linalg.norm(p1 - p0))
    if length < 1e-9:
        return spheres([p0], radius_m * head)
    head_len = min(length / 3.0, radius_m * head * 2.5)
    shaft = trimesh.creation.cylinder(radius=radius_m, height=length - head_len, sections=12)
    shaft.apply_translation([0.0, 0.0, (length - head_len) / 2.0])
    cone = trimesh.creation.cone(radius=radius_m * head, height=head_len, sections=16)
    cone.apply_translation([0.0, 0.0, length - head_len])
    mesh = trimesh.util.concatenate([shaft, cone])
    T = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], (p1 - p0) / length)
    T[:3, 3] = p0
    mesh.apply_transform(T)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def spheres(centres_m: Sequence[np.ndarray] | np.ndarray, radius_m: float) -> Mesh:
    """One mesh of small icospheres of ``radius_m`` at ``centres_m``."""
    unit = trimesh.creation.icosphere(subdivisions=1, radius=radius_m)
    return concatenate([(np.asarray(unit.vertices) + c, np.asarray(unit.faces)) for c in centres_m])


def concatenate(meshes: Sequence[Mesh]) -> Mesh:
    """Join meshes into one (faces re-indexed)."""
    if not meshes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    vertices = np.vstack([v for v, _ in meshes])
    faces = np.vstack([f + o for (_, f), o in zip(meshes, offsets, strict=True)])
    return vertices, faces


def hull_edges(vertices_m: np.ndarray, faces: np.ndarray, *, angle_tol: float = 1e-6) -> np.ndarray:
    """(E, 2, 3) segments of the feature edges of a convex hull (coplanar seams dropped)."""
    mesh = trimesh.Trimesh(vertices_m, faces, process=False)
    adjacency = mesh.face_adjacency_edges[mesh.face_adjacency_angles > angle_tol]
    return np.asarray(mesh.vertices)[adjacency]
