"""Portals: the faces two cells share, read from the cells' geometry alone.

Two cells share a portal when they have opposite, coincident facet planes whose face polygons
overlap with positive area, or nearly opposite planes at most ``Tolerances.portal_gap_m`` apart
with no fixture material between them (a thin gap where a decomposition cut a sliver away) or
overlapping by at most that much (mesh-backend cells sharing a thin slab); a cell's face on a
side wall of the work volume is its portal to the outside. Where cells hold fixture material (the
``corners`` backend), the sections of the fixture pieces in the face's plane are taken off: a face
through fixture material only is no portal, and the centre of a portal is a free point of it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon

from polyroute.decomposition.base import ConvexCell
from polyroute.scene import WorkCell
from polyroute.sequences import OUTSIDE
from polyroute.tolerances import Tolerances

#: Faces across a thin gap (or overlap) may be this far from antiparallel (1 - cos; 5e-5 is
#: 10 mrad): the planes of two CoACD cells on either side of a cut-away sliver are rarely exactly
#: parallel (3 mrad measured between two cells 5 um into each other). It only picks the face
#: pairs to look at: every point of the second face must lie within ``gap_m`` of the first's plane.
GAP_COS_TOL = 5e-5


@dataclass(frozen=True)
class Portal:
    """The shared face between two vertices.

    Attributes:
        u: the smaller vertex number (``-1`` for the outside).
        v: the larger vertex number.
        area_m2: area of the shared face [m^2].
        centre_m: (3,) centre of the shared face, world frame [m].
        normal: (3,) unit normal of the face pointing from ``u`` into ``v`` (for ``u = -1``,
            from the outside into the cell).
        gap_m: width of the free gap between the two cells' faces (0 for a shared face); the
            centre lies in the gap's middle plane [m].
    """

    u: int
    v: int
    area_m2: float
    centre_m: np.ndarray
    normal: np.ndarray
    gap_m: float = 0.0


@dataclass(frozen=True)
class Face:
    """One facet of a cell: its outward plane ``normal . p + offset = 0`` and its vertices."""

    normal: np.ndarray
    offset: float
    points: np.ndarray  # (k, 3) vertices of the cell on this plane


def cell_faces(cell: ConvexCell, plane_tol: float) -> list[Face]:
    """The facets of a cell with at least three vertices on their plane."""
    values = cell.vertices_m @ cell.equations[:, :3].T + cell.equations[:, 3]
    faces = []
    for h, plane in enumerate(cell.equations):
        on_plane = np.abs(values[:, h]) <= plane_tol
        if on_plane.sum() >= 3:
            faces.append(Face(plane[:3], float(plane[3]), cell.vertices_m[on_plane]))
    return faces


def candidate_pairs(cells: Sequence[ConvexCell], tol_m: float) -> Iterable[tuple[int, int]]:
    """Pairs ``a < b`` of cells whose bounding boxes touch (within ``tol_m``)."""
    bounds = np.array([c.bounds_m for c in cells])
    lo, hi = bounds[:, 0] - tol_m, bounds[:, 1] + tol_m
    touching = np.all(lo[:, None, :] <= hi[None, :, :], axis=2) & np.all(
        lo[None, :, :] <= hi[:, None, :], axis=2
    )
    a_idx, b_idx = np.nonzero(np.triu(touching, k=1))
    return zip(a_idx.tolist(), b_idx.tolist(), strict=True)


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(normal, e1)])


def _polygon(points: np.ndarray, basis: np.ndarray) -> Polygon | None:
    hull = MultiPoint(points @ basis.T).convex_hull
    return hull if isinstance(hull, Polygon) else None


def _overlap_portal(
    u: int,
    v: int,
    normal: np.ndarray,
    offset: float,
    pts_u: np.ndarray,
    pts_v: np.ndarray,
    tol: Tolerances,
    blockers: Sequence[Blocker] = (),
    gap_m: float = 0.0,
    slab_offsets: tuple[float, float] | None = None,
) -> Portal | None:
    """The shared face of two coplanar face polygons, less the fixtures cut by the plane.

    With ``slab_offsets`` (the offsets of the two planes that bound a gap or an overlap), less
    the fixture material anywhere between those planes instead.
    """
    basis = _plane_basis(normal)
    poly_u, poly_v = _polygon(pts_u, basis), _polygon(pts_v, basis)
    if poly_u is None or poly_v is None:
        return None
    shared = shapely.intersection(poly_u, poly_v)
    if shared.area <= tol.contact_area_m2:
        return None
    if slab_offsets is None:
        sections = [_section(b, normal, offset, basis, tol.plane_m) for b in blockers]
    else:
        sections = [_slab_section(b, normal, *slab_offsets, basis, tol.plane_m) for b in blockers]
    sections = [p for p in sections if p is not None and p.intersects(shared)]
    if sections:
        shared = shared.difference(shapely.union_all(sections))
        if shared.area <= tol.contact_area_m2:
            return None  # the face runs through fixture material only
    centre_2d = shared.centroid
    if not shared.contains(centre_2d):
        centre_2d = shared.representative_point()
    c2 = np.asarray(centre_2d.coords[0])
    centre = c2 @ basis - offset * normal
    return Portal(
        u=u, v=v, area_m2=float(shared.area), centre_m=centre, normal=normal.copy(), gap_m=gap_m
    )


@dataclass(frozen=True, eq=False)
class Blocker:
    """A convex fixture piece as its vertices and edges, to cut portals with."""

    vertices_m: np.ndarray
    edges: np.ndarray  # (E, 2) vertex indices


def blockers(pieces: Sequence[ConvexCell]) -> list[Blocker]:
    """The pieces' vertices and unique edges, computed once for every portal they may cut."""
    out = []
    for piece in pieces:
        tri = piece.faces
        pairs = np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        out.append(Blocker(piece.vertices_m, np.unique(np.sort(pairs, axis=1), axis=0)))
    return out


def _section(
    blocker: Blocker, normal: np.ndarray, offset: float, basis: np.ndarray, tol_m: float
) -> Polygon | None:
    """Where the plane ``normal . p + offset = 0`` cuts a convex piece, in plane coordinates."""
    vertices, edges = blocker.vertices_m, blocker.edges
    side = vertices @ normal + offset
    if side.min() >= -tol_m or side.max() <= tol_m:
        return None  # the piece lies on one side (touching at most)
    sa, sb = side[edges[:, 0]], side[edges[:, 1]]
    cut = sa * sb < 0
    t = sa[cut] / (sa[cut] - sb[cut])
    pa, pb = vertices[edges[cut, 0]], vertices[edges[cut, 1]]
    points = np.vstack([pa + (pb - pa) * t[:, None], vertices[np.abs(side) <= tol_m]])
    return _polygon(points, basis)


def _slab_section(
    blocker: Blocker,
    normal: np.ndarray,
    offset_a: float,
    offset_b: float,
    basis: np.ndarray,
    tol_m: float,
) -> Polygon | None:
    """The shadow, in plane coordinates, of a convex piece's part between two parallel planes.

    The planes are ``normal . p + offset = 0`` for both offsets. The part's vertices are the
    piece's vertices between the planes and its sections by them, so the shadow is their hull.
    ``None`` when the piece misses the slab or only touches it (within ``tol_m``); a slab
    thinner than ``2 tol_m`` is its middle plane.
    """
    lo, hi = sorted((-offset_a, -offset_b))  # the slab: lo <= normal . p <= hi
    lo, hi = lo + tol_m, hi - tol_m
    if lo > hi:
        return _section(blocker, normal, -(lo + hi) / 2, basis, tol_m)
    side = blocker.vertices_m @ normal
    if side.max() <= lo or side.min() >= hi:
        return None
    points_2d = [blocker.vertices_m[(side >= lo) & (side <= hi)] @ basis.T]
    for level in (lo, hi):
        section = _section(blocker, normal, -level, basis, 0.0)
        if section is not None:
            points_2d.append(np.asarray(section.exterior.coords))
    hull = MultiPoint(np.vstack(points_2d)).convex_hull
    return hull if isinstance(hull, Polygon) else None


def shared_face(
    a: int,
    b: int,
    faces_a: list[Face],
    faces_b: list[Face],
    tol: Tolerances,
    cut_by: Sequence[Blocker] = (),
    gap_cut_by: Sequence[Blocker] = (),
) -> Portal | None:
    """The largest portal between cells ``a`` and ``b`` over their opposite faces.

    Faces on one plane (within ``tol.plane_m``) are cut by ``cut_by``; faces with a thin gap
    between them (up to ``tol.portal_gap_m``) lose the shadow of whatever part of ``gap_cut_by``
    lies between them, so that a gap through fixture material (a thin wall) is no portal.
    """
    best: Portal | None = None
    for fa in faces_a:
        for fb in faces_b:
            cos = float(np.dot(fa.normal, fb.normal))
            if cos > -1 + GAP_COS_TOL:
                continue
            coincident = cos <= -1 + 1e-9 and abs(fa.offset + fb.offset) <= tol.plane_m
            offset, gap_m = fa.offset, 0.0
            if not coincident:
                # nearly parallel: b's face lies beyond a's (a thin gap) or inside a (the two
                # cells overlap in a thin slab, as mesh backends leave them), by at most gap_m
                beyond_m = fb.points @ fa.normal + fa.offset
                if beyond_m.min() < -tol.portal_gap_m or beyond_m.max() > tol.portal_gap_m:
                    continue
                gap_m = max(float(beyond_m.max()), 0.0)
                offset -= float(beyond_m.mean()) / 2  # the gap's (or the slab's) middle plane
                # what lies between the faces blocks: any fixture material in the slab
                slab = (min(float(beyond_m.min()), 0.0), max(float(beyond_m.max()), 0.0))
            portal = _overlap_portal(
                a,
                b,
                fa.normal,
                offset,
                fa.points,
                fb.points,
                tol,
                cut_by if coincident else gap_cut_by,
                gap_m,
                None if coincident else (fa.offset - slab[1], fa.offset - slab[0]),
            )
            if portal is not None and (best is None or portal.area_m2 > best.area_m2):
                best = portal
    return best


def outside_portals(
    faces: list[list[Face]],
    scene: WorkCell,
    tol: Tolerances,
    cut_by: Sequence[Blocker] = (),
) -> dict[int, Portal]:
    """Each cell's largest face on a side wall of the work volume, as its portal to ``-1``."""
    lo, hi = scene.work_bounds_board
    R, t = scene.T_world_board[:3, :3], scene.T_world_board[:3, 3]
    sides = []  # outward world normal and offset of each side wall
    for axis, sign, value in ((0, -1, lo[0]), (0, 1, hi[0]), (1, -1, lo[1]), (1, 1, hi[1])):
        n_board = np.zeros(3)
        n_board[axis] = sign
        normal = R @ n_board
        point = R @ (n_board * abs(value)) + t
        sides.append((normal, -float(normal @ point)))
    portals: dict[int, Portal] = {}
    for k, cell_faces in enumerate(faces):
        for face in cell_faces:
            for normal, offset in sides:
                if (
                    np.dot(face.normal, normal) < 1 - 1e-9
                    or abs(face.offset - offset) > tol.plane_m
                ):
                    continue
                portal = _overlap_portal(
                    OUTSIDE, k, -normal, -offset, face.points, face.points, tol, cut_by
                )
                if portal is not None:
                    previous = portals.get(k)
                    if previous is None or portal.area_m2 > previous.area_m2:
                        portals[k] = portal
    return portals
