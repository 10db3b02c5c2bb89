"""Tunnel cells by geometry, one rule for every backend.

A cell is a *tunnel* when its free space has fixture material straight above it: a gripper
coming down cannot reach it. The space straight under a convex fixture piece is the union of
one convex prism per face of the piece that faces down (an :class:`Overhang`: the face on top,
vertical sides through the face's outline, the board below), whatever the piece's shape:
slanted, leaning, curved (many small faces) or overhanging. :func:`tunnel_verdict` measures,
exactly, how much of a convex cell lies in those prisms:

- none (within ``tol_m3``): not a tunnel;
- all of it (within ``tol_m3``): a tunnel;
- part of it: the cell is mixed, and the verdict names the plane of the overhang's boundary to
  cut it along (:func:`split_points` cuts until every part is one or the other).

Cells that hold fixture material (the ``corners`` backend's open cells) count only their free
part: the material of the pieces inside is subtracted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from polyroute.decomposition import polytopes
from polyroute.decomposition.base import ConvexCell

#: A face whose normal has a z component below ``-FACE_DOWN_NZ`` faces down.
FACE_DOWN_NZ = 1e-9
#: Faces whose projection on the board is smaller than this overhang nothing [m^2].
MIN_FACE_AREA_M2 = 1e-10
#: A piece's face plane within this cosine and offset of a fixture surface plane takes it.
SNAP_COS, SNAP_M = 1.0 - 1e-7, 1e-5
#: Default volume below which a cell's share under an overhang is nothing [m^3] (1 mm^3).
TUNNEL_TOL_M3 = 1e-9


@dataclass(frozen=True, eq=False)
class Overhang:
    """The space straight under one downward face of a fixture piece.

    Attributes:
        piece: index of the piece in the list given to :func:`overhangs`.
        fixture: name of the piece's fixture.
        equations: (k, 4) half-spaces ``n . x + d <= 0`` of the prism.
        bounds_m: (2, 3) bounds of the prism [m].
    """

    piece: int
    fixture: str
    equations: np.ndarray
    bounds_m: np.ndarray


def overhangs(
    pieces: Sequence[tuple[str, ConvexCell]],
    *,
    floor_z_m: float,
    auto_tunnels: bool = True,
    snap_planes: np.ndarray | None = None,
) -> list[Overhang]:
    """The prisms under every downward face of ``pieces`` (board frame).

    Args:
        pieces: ``(fixture name, convex piece)`` pairs.
        floor_z_m: height of the board top: the prisms end there [m].
        auto_tunnels: every piece makes tunnels; otherwise only pieces flagged ``is_tunnel``.
        snap_planes: (K, 4) planes of the fixtures' own surfaces. A face plane of a piece
            within ``SNAP_COS`` and ``SNAP_M`` of one takes it, so that cuts along it meet the
            cells bounded by that surface exactly (CoACD pieces have float32 vertices).
    """
    out: list[Overhang] = []
    for index, (name, piece) in enumerate(pieces):
        if not (auto_tunnels or piece.is_tunnel):
            continue
        for plane in piece.equations:
            if plane[2] >= -FACE_DOWN_NZ:
                continue
            on_face = np.abs(piece.vertices_m @ plane[:3] + plane[3]) <= 1e-8
            face = piece.vertices_m[on_face]
            plane = _snapped(plane, snap_planes)
            if len(face) < 3 or face[:, 2].max() <= floor_z_m + polytopes.ON_PLANE_M:
                continue
            sides = _outline_planes(face[:, :2])
            if sides is None:
                continue
            floor = np.array([[0.0, 0.0, -1.0, floor_z_m]])
            equations = np.vstack([-plane[None, :], sides, floor])
            lo = np.append(face[:, :2].min(axis=0), floor_z_m)
            hi = np.append(face[:, :2].max(axis=0), face[:, 2].max())
            out.append(Overhang(index, name, equations, np.stack([lo, hi])))
    return out


def _snapped(plane: np.ndarray, snap_planes: np.ndarray | None) -> np.ndarray:
    """The plane of ``snap_planes`` nearly equal to ``plane``, else ``plane``."""
    if snap_planes is None or not len(snap_planes):
        return plane
    cos = snap_planes[:, :3] @ plane[:3]
    near = (cos >= SNAP_COS) & (np.abs(snap_planes[:, 3] - plane[3]) <= SNAP_M)
    if not near.any():
        return plane
    candidates = np.flatnonzero(near)
    return snap_planes[candidates[np.argmax(cos[candidates])]]


def surface_planes(meshes: Sequence[object]) -> np.ndarray:
    """(K, 4) distinct outward face planes ``n . x + d = 0`` of trimesh meshes."""
    planes = []
    for mesh in meshes:
        normals = np.asarray(mesh.face_normals, dtype=float)  # type: ignore[attr-defined]
        origins = np.asarray(mesh.triangles[:, 0], dtype=float)  # type: ignore[attr-defined]
        planes.append(np.column_stack([normals, -np.einsum("ij,ij->i", normals, origins)]))
    if not planes:
        return np.zeros((0, 4))
    stacked = np.vstack(planes)
    _, first = np.unique(np.round(stacked, 9), axis=0, return_index=True)
    return stacked[np.sort(first)]


def _outline_planes(xy: np.ndarray) -> np.ndarray | None:
    """Vertical outward half-spaces of the convex outline of ``xy`` (None when too small)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        outline = ConvexHull(xy)
    except (QhullError, ValueError):
        return None
    if outline.volume <= MIN_FACE_AREA_M2:  # a 2-D hull's volume is its area
        return None
    eq = outline.equations  # (a, b, c): a x + b y + c <= 0 inside, (a, b) unit
    return np.column_stack([eq[:, 0], eq[:, 1], np.zeros(len(eq)), eq[:, 2]])


@dataclass(frozen=True)
class Verdict:
    """Whether a cell is a tunnel, or where to cut it first.

    Attributes:
        is_tunnel: most of the cell's free space lies under an overhang (exact unless ``cut``).
        cut: ``None`` when the cell is wholly under overhangs or wholly not; else the plane
            ``n . x + d = 0`` of an overhang's boundary that divides it.
        under_m3: free volume of the cell under fixture material [m^3].
        free_m3: free volume of the cell [m^3].
    """

    is_tunnel: bool
    cut: np.ndarray | None
    under_m3: float
    free_m3: float


def tunnel_verdict(
    points_m: np.ndarray,
    shadows: Sequence[Overhang],
    *,
    tol_m3: float = TUNNEL_TOL_M3,
    material: Sequence[ConvexCell] = (),
) -> Verdict:
    """The tunnel rule for the convex cell ``hull(points_m)``.

    Args:
        points_m: points whose hull is the cell (board frame) [m].
        shadows: the overhangs of the fixture pieces (:func:`overhangs`).
        tol_m3: free volume under (or outside) the overhangs that counts as none [m^3].
        material: fixture pieces whose material the cell may hold; it is not free space.
    """
    points = np.asarray(points_m, dtype=float)
    lo, hi = points.min(axis=0), points.max(axis=0)
    free = polytopes.volume_m3(points) - _material_m3(points, material)
    tol = min(tol_m3, 0.01 * max(free, 0.0))  # a tiny cell is judged by its own scale
    partial: list[tuple[float, Overhang, np.ndarray]] = []
    for shadow in shadows:
        if np.any(shadow.bounds_m[0] >= hi) or np.any(lo >= shadow.bounds_m[1]):
            continue
        part = polytopes.clip_all(points, shadow.equations)
        if part is None:
            continue
        volume = polytopes.volume_m3(part) - _material_m3(part, material)
        if volume > tol:
            partial.append((volume, shadow, part))
    if not partial:
        return Verdict(False, None, 0.0, free)
    partial.sort(key=lambda item: -item[0])
    under = partial[0][0]
    if len(partial) > 1 and free - under > tol:  # overhangs may cover the cell together
        under = _union_m3(points, [shadow for _, shadow, _ in partial], material)
    if free - under <= tol:
        return Verdict(True, None, under, free)
    for _, shadow, part in partial:
        plane = _boundary_plane(points, part, shadow.equations, tol_m3)
        if plane is not None:
            return Verdict(under > free / 2, plane, under, free)
    return Verdict(under > free / 2, None, under, free)


def _union_m3(
    points: np.ndarray, shadows: Sequence[Overhang], material: Sequence[ConvexCell]
) -> float:
    """Free volume of ``hull(points)`` under the union of ``shadows`` [m^3].

    Each overhang takes its share of what the previous ones left, which is kept as convex
    pieces (the parts outside each overhang's planes).
    """
    left = [points]
    under = 0.0
    for shadow in shadows:
        rest: list[np.ndarray] = []
        for piece in left:
            part = polytopes.clip_all(piece, shadow.equations)
            if part is None:  # wholly outside this overhang
                rest.append(piece)
                continue
            under += polytopes.volume_m3(part) - _material_m3(part, material)
            rest.extend(polytopes.outside_parts(piece, shadow.equations))
        left = rest
    return under


def _material_m3(points: np.ndarray, material: Sequence[ConvexCell]) -> float:
    """Volume of the pieces of ``material`` inside ``hull(points)`` (pieces are disjoint)."""
    if not len(material):
        return 0.0
    lo, hi = points.min(axis=0), points.max(axis=0)
    total = 0.0
    for piece in material:
        p_lo, p_hi = piece.bounds_m
        if np.any(p_lo >= hi) or np.any(lo >= p_hi):
            continue
        total += polytopes.volume_m3(polytopes.clip_all(points, piece.equations))
    return total


def _boundary_plane(
    points: np.ndarray, part: np.ndarray, planes: np.ndarray, tol_m3: float
) -> np.ndarray | None:
    """The plane of ``planes`` bounding ``part`` with the largest face that divides the cell.

    Both sides of the cut must hold more than ``tol_m3``.
    """
    ranked = []
    for plane in planes:
        if not polytopes.crosses(points, plane):
            continue
        on = part[np.abs(part @ plane[:3] + plane[3]) <= 1e-8]
        ranked.append((-_face_area_m2(on, plane[:3]), len(ranked), plane))
    for _, _, plane in sorted(ranked, key=lambda r: r[:2]):
        inner, outer = polytopes.split(points, plane)
        if polytopes.volume_m3(inner) > tol_m3 and polytopes.volume_m3(outer) > tol_m3:
            return np.asarray(plane, dtype=float)
    return None


def _face_area_m2(points: np.ndarray, normal: np.ndarray) -> float:
    """Area of the convex hull of ``points`` lying in a plane of unit ``normal`` [m^2]."""
    if len(points) < 3:
        return 0.0
    from scipy.spatial import ConvexHull, QhullError

    axis = int(np.argmax(np.abs(normal)))
    keep = [k for k in range(3) if k != axis]
    try:
        return float(ConvexHull(points[:, keep]).volume / abs(normal[axis]))
    except (QhullError, ValueError):
        return 0.0


def split_points(
    cells: Sequence[np.ndarray],
    shadows: Sequence[Overhang],
    *,
    tol_m3: float = TUNNEL_TOL_M3,
    material: Sequence[ConvexCell] = (),
    cut: bool = True,
) -> tuple[list[tuple[np.ndarray, bool, int]], dict[str, int]]:
    """Cut convex cells (point sets) at the tunnel boundary and flag every part.

    Args:
        cells: points whose hulls are the cells.
        shadows: overhangs (:func:`overhangs`).
        tol_m3: see :func:`tunnel_verdict`.
        material: see :func:`tunnel_verdict`.
        cut: cut mixed cells; off, a mixed cell is flagged by the majority of its free volume.

    Returns:
        ``([(points, is_tunnel, source index)], report)``; parts of one cell follow each other
        in place of it. The report counts ``tunnel_boundary_cuts`` and ``tunnel_mixed_cells``.
    """
    out: list[tuple[np.ndarray, bool, int]] = []
    cuts = mixed = 0
    for index, points in enumerate(cells):
        pending = [np.asarray(points, dtype=float)]
        while pending:
            current = pending.pop(0)
            verdict = tunnel_verdict(current, shadows, tol_m3=tol_m3, material=material)
            if verdict.cut is not None and cut:
                inner, outer = polytopes.split(current, verdict.cut)
                pending[:0] = [p for p in (inner, outer) if p is not None]
                cuts += 1
                continue
            mixed += verdict.cut is not None
            out.append((current, verdict.is_tunnel, index))
    return out, {"tunnel_boundary_cuts": cuts, "tunnel_mixed_cells": mixed}


def split_cells(
    cells: Sequence[ConvexCell],
    shadows: Sequence[Overhang],
    *,
    tol_m3: float = TUNNEL_TOL_M3,
    material: Sequence[ConvexCell] = (),
    cut: bool = True,
) -> tuple[list[ConvexCell], dict[str, int]]:
    """:func:`split_points` for cells; each part keeps its cell's label."""
    parts, report = split_points(
        [c.vertices_m for c in cells], shadows, tol_m3=tol_m3, material=material, cut=cut
    )
    out = []
    for points, is_tunnel, index in parts:
        cell = cells[index]
        if points is cell.vertices_m or np.array_equal(points, cell.vertices_m):
            out.append(cell.with_tunnel(is_tunnel))
        else:
            out.append(ConvexCell.from_points(points, is_tunnel=is_tunnel, label=cell.label))
    return out, report


def reflag(
    cells: Sequence[ConvexCell],
    shadows: Sequence[Overhang],
    *,
    tol_m3: float = TUNNEL_TOL_M3,
    material: Sequence[ConvexCell] = (),
) -> tuple[list[ConvexCell], dict[str, int]]:
    """Flag cells by the rule without cutting them (a mixed cell takes its majority's flag).

    For backends whose cells are cut at the tunnel boundary by construction (footprint prisms).
    The report adds ``tunnel_flags_changed``: cells whose given flag the rule overrode.
    """
    out, report = split_cells(cells, shadows, tol_m3=tol_m3, material=material, cut=False)
    changed = sum(a.is_tunnel != b.is_tunnel for a, b in zip(cells, out, strict=True))
    return out, {**report, "tunnel_flags_changed": changed}
