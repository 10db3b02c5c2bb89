"""Free-space pieces: convex half-space sets intersected with a base solid, refined by cuts.

A piece is ``(planes, base)``: the convex set ``{x : n . x + d <= 0}`` of its planes intersected
with one base solid (the free space, or what the CoACD hulls left uncovered). Its solid is always
recomputed from those two with one boolean, so cuts never accumulate boolean error: a cut adds
one plane to each child.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from polyroute.errors import DecompositionError

#: A face lies inside its piece's hull (is concave) when deeper than this [m].
FACE_DEPTH_M = 1e-9
#: Boolean noise: solids smaller than this are empty [m^3].
NOISE_VOLUME_M3 = 1e-16


@dataclass(frozen=True, eq=False)
class Piece:
    """A piece of free space: ``base`` solid cut by the half-spaces ``planes`` ((k, 4))."""

    planes: np.ndarray
    base: int
    source: int

    def cut(self, normal: np.ndarray, offset: float) -> tuple[Piece, Piece]:
        """The children on the ``normal . x >= offset`` and ``<= offset`` sides."""
        above = np.append(-normal, offset)[None, :]
        below = np.append(normal, -offset)[None, :]
        return (
            Piece(np.vstack([self.planes, above]), self.base, self.source),
            Piece(np.vstack([self.planes, below]), self.base, self.source),
        )


class Space:
    """Manifold solids of pieces: the base solids and the padded work box."""

    def __init__(self, m3: Any, bases: list[Any], box_bounds: np.ndarray) -> None:
        self.m3 = m3
        self.bases = bases
        lo, hi = box_bounds[0] - 1e-3, box_bounds[1] + 1e-3
        self.box = m3.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))

    def convex(self, planes: np.ndarray) -> Any:
        """The convex solid of the half-spaces (clipped to the padded work box)."""
        solid = self.box
        for n_x, n_y, n_z, d in _tightest(planes):
            solid = solid.trim_by_plane((-float(n_x), -float(n_y), -float(n_z)), float(d))
        return solid

    def solid(self, piece: Piece) -> Any:
        """The piece as a manifold solid."""
        return self.bases[piece.base] ^ self.convex(piece.planes)


def _tightest(planes: np.ndarray) -> np.ndarray:
    """The planes without repeats: of parallel planes (same normal) only the tightest."""
    if not len(planes):
        return planes
    keys = np.round(planes[:, :3], 9)
    order = np.lexsort((-planes[:, 3], *keys.T[::-1]))
    keep = [order[0]]
    for k in order[1:]:
        if np.any(keys[k] != keys[keep[-1]]):
            keep.append(k)
    return planes[sorted(keep)]


def mesh_arrays(solid: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, triangles)`` of a manifold solid, in float64."""
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties[:, :3], dtype=float), np.asarray(mesh.tri_verts)


def corners(solid: Any) -> np.ndarray:
    """Vertices of a solid where its surface bends (incident triangles not all coplanar).

    Booleans against coincident planes can leave zero-volume spikes lying flat in a face; their
    tips are flat vertices, so the hull of the corners is the hull of the solid without them.
    """
    vertices, faces = mesh_arrays(solid)
    if not len(faces):
        return vertices
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    normal = normal / np.maximum(length, 1e-300)[:, None]
    normal[length <= 1e-300] = 0.0
    first = np.zeros_like(vertices)
    first[faces.ravel()[::-1]] = np.repeat(normal, 3, axis=0)[::-1]  # some incident normal
    dots = np.full(len(vertices), 1.0)
    incident = np.einsum("ij,ij->i", np.repeat(normal, 3, axis=0), first[faces.ravel()])
    np.minimum.at(dots, faces.ravel(), np.abs(incident))  # a folded spike faces backwards
    return vertices[dots < 1.0 - 1e-9]


def hull_planes(points: np.ndarray) -> np.ndarray | None:
    """(H, 4) outward half-spaces of the hull of ``points``; ``None`` when degenerate."""
    try:
        return ConvexHull(points).equations
    except (QhullError, ValueError):
        return None


def concavity(solid: Any) -> tuple[float, np.ndarray | None]:
    """``hull volume - volume`` of a solid and its hull's half-spaces."""
    vertices = corners(solid)
    try:
        hull = ConvexHull(vertices)
    except (QhullError, ValueError):
        return 0.0, None
    return max(float(hull.volume) - solid.volume(), 0.0), hull.equations


def initial_pieces(
    m3: Any, free: Any, hulls: list[np.ndarray], *, offset_m: float, min_volume_m3: float
) -> tuple[list[Piece], list[Any], dict[str, object]]:
    """One piece per CoACD hull, grown and separated so that the pieces tile the free space.

    Each hull's facets are pushed out by ``offset_m`` (CoACD returns float32 vertices and leaves
    ~1 um gaps between parts); each pair of neighbouring hulls is then separated by the plane
    midway across its best-separating facet, so the grown pieces meet without overlapping.
    What no piece covers becomes a second base solid, cut like any other piece.
    """
    planes = [_grown(h, offset_m) for h in hulls]
    lo = np.array([h.min(axis=0) for h in hulls]) - 2 * offset_m
    hi = np.array([h.max(axis=0) for h in hulls]) + 2 * offset_m
    separators = []
    for i in range(len(hulls)):
        for j in range(i + 1, len(hulls)):
            if np.all(lo[i] < hi[j]) and np.all(lo[j] < hi[i]):
                separator = _separator(hulls[i], hulls[j], offset_m)
                if separator is not None:
                    separators.append((i, j, *separator))
    for i, j, normal, mid in _snap(separators, offset_m):
        planes[i].append(np.append(normal, -mid))
        planes[j].append(np.append(-normal, mid))
    pieces = [Piece(np.array(p), 0, k) for k, p in enumerate(planes)]
    space = Space(m3, [free], np.stack([free.bounding_box()[:3], free.bounding_box()[3:]]))
    solids = [space.solid(p) for p in pieces]
    union = m3.Manifold.batch_boolean(solids, m3.OpType.Add) if solids else m3.Manifold()
    overlap = sum(s.volume() for s in solids) - union.volume()
    left = free - union
    bases = [free]
    if left.volume() > min_volume_m3:
        bases.append(left)
        pieces.append(Piece(np.zeros((0, 4)), 1, len(pieces)))
    report = {
        "initial_overlap_m3": float(max(overlap, 0.0)),
        "initial_uncovered_m3": float(max(left.volume(), 0.0)),
    }
    return pieces, bases, report


def _snap(
    separators: list[tuple[int, int, np.ndarray, float]], offset_m: float
) -> list[tuple[int, int, np.ndarray, float]]:
    """Give nearly equal separating planes one common plane.

    A half-space applies to the whole piece, so a piece bounded by two nearly equal planes from
    two neighbours would leave a thin gap (or overlap) against a third; with one plane per
    cluster, the pieces on either side of a CoACD cut share it exactly.
    """
    canonical = []
    for i, j, normal, mid in separators:
        flip = -1.0 if tuple(np.round(normal, 4)) < tuple(np.round(-normal, 4)) else 1.0
        canonical.append((i, j, flip, flip * normal, flip * mid))
    canonical.sort(key=lambda s: (tuple(np.round(s[3], 4)), s[4]))
    snapped: list[tuple[int, int, np.ndarray, float]] = []
    k = 0
    while k < len(canonical):
        end = k + 1
        while (
            end < len(canonical)
            and np.abs(canonical[end][3] - canonical[k][3]).max() < 1e-4
            and canonical[end][4] - canonical[end - 1][4] < offset_m
        ):
            end += 1
        cluster = canonical[k:end]
        normal = cluster[0][3]
        mid = float(np.mean([c[4] for c in cluster]))
        snapped.extend((i, j, flip * normal, flip * mid) for i, j, flip, _, _ in cluster)
        k = end
    return snapped


def _grown(points: np.ndarray, offset_m: float) -> list[np.ndarray]:
    equations = hull_planes(points)
    if equations is None:
        return []
    return [np.append(e[:3], e[3] - offset_m) for e in equations]


def _separator(a: np.ndarray, b: np.ndarray, offset_m: float) -> tuple[np.ndarray, float] | None:
    """A plane between point sets ``a`` (below) and ``b`` (above), or ``None`` if far apart.

    Prefers the facet of either hull that the other touches along a face (three or more
    vertices within ``offset_m`` of its closest one), then along an edge, then the widest gap.
    """
    best, best_score, widest = None, None, -np.inf
    for sign, first, second in ((1.0, a, b), (-1.0, b, a)):
        equations = hull_planes(first)
        if equations is None:
            continue
        for e in equations:
            top = float((first @ e[:3]).max())
            beyond = second @ e[:3] - top
            gap = float(beyond.min())
            widest = max(widest, gap)
            if gap < -offset_m:
                continue
            touching = int((beyond <= gap + offset_m).sum())
            score = (min(touching, 3), -gap if touching >= 2 else gap)
            if best_score is None or score > best_score:
                best_score, best = score, (sign * e[:3], sign * (top + gap / 2))
    if widest > 4 * offset_m:
        return None
    if best is None:  # interpenetrating hulls: the plane bisecting their centroids
        normal = b.mean(axis=0) - a.mean(axis=0)
        normal /= max(float(np.linalg.norm(normal)), 1e-300)
        return normal, float(normal @ (a.mean(axis=0) + b.mean(axis=0)) / 2)
    return best


def _widest_gap(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The hull facet plane of ``a`` or ``b`` with the widest gap to the other, moved midway."""
    best, best_gap = None, 0.0
    if len(a) < 4 or len(b) < 4:
        return None
    for first, second in ((a, b), (b, a)):
        equations = hull_planes(first)
        for e in [] if equations is None else equations:
            top = float((first @ e[:3]).max())
            gap = float((second @ e[:3]).min()) - top
            if gap > best_gap:
                best_gap, best = gap, (e[:3], top + gap / 2)
    return best


def concave_planes(solid: Any, equations: np.ndarray | None) -> list[tuple[np.ndarray, float]]:
    """``(normal, offset)`` of the planes of faces inside the hull, largest area first."""
    if equations is None:
        return []
    vertices, faces = mesh_arrays(solid)
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(cross, axis=1)
    centroid = tri.mean(axis=1)
    depth = -(centroid @ equations[:, :3].T + equations[:, 3]).max(axis=1)
    planes: dict[tuple, list] = {}
    for f in np.nonzero((area2 > 1e-18) & (depth > FACE_DEPTH_M))[0]:
        normal = cross[f] / area2[f]
        offset = float(normal @ centroid[f])
        key = (*np.round(normal, 6), round(offset, 9))
        planes.setdefault(key, [0.0, normal, offset])[0] += area2[f] / 2.0
    ranked = sorted(planes.items(), key=lambda kv: (-round(kv[1][0], 12), kv[0]))
    return [(normal, offset) for _, (_, normal, offset) in ranked]


def best_cut(
    solid: Any, equations: np.ndarray | None, *, max_planes: int, tol_m3: float
) -> tuple[np.ndarray, float, bool]:
    """The concave-face plane whose cut leaves the least concavity, then fewest concave planes.

    Returns:
        ``(normal, offset, by_face)``; ``by_face`` is false for the fallback (halving the solid
        across its largest extent), used when no face plane divides it.
    """
    parts = sorted(solid.decompose(), key=lambda p: -p.volume())
    if len(parts) > 1 and parts[1].volume() > NOISE_VOLUME_M3:
        separator = _widest_gap(corners(parts[0]), corners(parts[1]))
        if separator is not None:
            return separator[0], separator[1], True
    best, best_score = None, (np.inf, np.inf)
    for normal, offset in concave_planes(solid, equations)[:max_planes]:
        above, below = solid.split_by_plane(tuple(float(v) for v in normal), offset)
        if min(above.volume(), below.volume()) <= NOISE_VOLUME_M3:
            continue
        total, count = 0.0, 0
        for part in [*above.decompose(), *below.decompose()]:
            value, part_equations = concavity(part)
            total += value
            count += len(concave_planes(part, part_equations)) if value > tol_m3 else 0
        score = (round(total / max(tol_m3, 1e-300)), count)
        if score < best_score:
            best, best_score = (normal, offset), score
    if best is not None:
        return best[0], best[1], True
    vertices = corners(solid)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    axis = int(np.argmax(hi - lo))
    if hi[axis] - lo[axis] <= 0:
        raise DecompositionError(f"cannot cut a degenerate piece of {solid.volume():.3e} m^3")
    return np.eye(3)[axis], float((lo[axis] + hi[axis]) / 2), False


def solid_key(solid: Any) -> tuple[float, ...]:
    """A stable sort key of a solid: its bounds, rounded."""
    x0, y0, z0, x1, y1, z1 = (float(v) for v in solid.bounding_box())
    return (round(z0, 6), round((y0 + y1) / 2, 6), round((x0 + x1) / 2, 6), round(z1, 6))
