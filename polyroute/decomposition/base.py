"""The cell type every decomposition backend returns."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull


@dataclass(frozen=True, eq=False)
class ConvexCell:
    """One convex polytope of free space, in the world frame.

    Attributes:
        vertices_m: (V, 3) hull vertices [m].
        faces: (F, 3) triangles indexing ``vertices_m``, outward-wound.
        equations: (H, 4) half-spaces ``n . p + d <= 0`` inside, ``n`` unit and outward.
        centroid_m: (3,) centre of volume [m].
        volume_m3: volume [m^3].
        is_tunnel: the cell lies under a fixture marked as a tunnel, or cannot be reached from
            straight above.
        label: backend-specific provenance (e.g. ``"layer 2, polygon 14"``).
    """

    vertices_m: np.ndarray
    faces: np.ndarray
    equations: np.ndarray
    centroid_m: np.ndarray
    volume_m3: float
    is_tunnel: bool = False
    label: str = ""

    @classmethod
    def from_points(
        cls, points_m: np.ndarray, *, is_tunnel: bool = False, label: str = ""
    ) -> ConvexCell:
        """Build a cell as the convex hull of ``points_m`` (at least 4 non-coplanar points)."""
        hull = ConvexHull(np.asarray(points_m, dtype=float))
        vertices = hull.points[hull.vertices]
        remap = -np.ones(len(hull.points), dtype=np.int64)
        remap[hull.vertices] = np.arange(len(hull.vertices))
        faces = remap[hull.simplices]
        # orient every triangle outward using the facet normal
        tri = vertices[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        flip = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
        faces[flip] = faces[flip][:, ::-1]
        equations = _unique_planes(hull.equations)
        centroid, volume = _centroid_volume(vertices, faces)
        return cls(
            vertices_m=vertices,
            faces=faces,
            equations=equations,
            centroid_m=centroid,
            volume_m3=volume,
            is_tunnel=is_tunnel,
            label=label,
        )

    @property
    def bounds_m(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds [m]."""
        return np.stack([self.vertices_m.min(axis=0), self.vertices_m.max(axis=0)])

    def signed_distance_bound(self, points_m: np.ndarray) -> np.ndarray:
        """Largest half-space value per point: ``<= 0`` inside, else a distance lower bound."""
        points = np.atleast_2d(points_m)
        return (points @ self.equations[:, :3].T + self.equations[:, 3]).max(axis=1)

    def contains(self, points_m: np.ndarray, *, tol_m: float = 1e-9) -> np.ndarray:
        """Boolean mask of the points inside the cell (boundary included within ``tol_m``)."""
        return self.signed_distance_bound(points_m) <= tol_m

    def overlaps(self, other: ConvexCell, depth_m: float) -> bool:
        """Whether the two cells share more than ``depth_m`` of depth.

        Two convex polytopes are apart when a facet plane of one leaves the other's vertices
        within ``depth_m`` of its outer side; without such a plane they count as overlapping (a
        pair apart only along an edge direction counts too: the test errs towards overlap).
        """
        return not (
            _apart(self.equations, other.vertices_m, depth_m)
            or _apart(other.equations, self.vertices_m, depth_m)
        )

    def common_depth_m(self, other: ConvexCell) -> float:
        """Radius of the largest ball inside both cells [m] (negative when they are apart).

        The Chebyshev centre of the intersection, by linear programming (HiGHS): exact where
        :meth:`overlaps` only errs towards overlap. The planes are unit normed.
        """
        from scipy.optimize import linprog

        planes = np.vstack([self.equations, other.equations])
        a_ub = np.column_stack([planes[:, :3], np.ones(len(planes))])
        bounds = [(None, None)] * 3 + [(None, 1.0)]
        result = linprog([0, 0, 0, -1], A_ub=a_ub, b_ub=-planes[:, 3], bounds=bounds)
        return float(-result.fun) if result.status == 0 else -np.inf  # (never infeasible)

    def with_tunnel(self, is_tunnel: bool) -> ConvexCell:
        """A copy with the tunnel flag set."""
        return ConvexCell(
            self.vertices_m,
            self.faces,
            self.equations,
            self.centroid_m,
            self.volume_m3,
            is_tunnel,
            self.label,
        )

    def transformed(self, T_new_old: np.ndarray) -> ConvexCell:
        """The cell moved by the rigid transform ``T_new_old`` (4x4)."""
        R, t = T_new_old[:3, :3], T_new_old[:3, 3]
        normals = self.equations[:, :3] @ R.T
        offsets = self.equations[:, 3] - normals @ t
        return ConvexCell(
            self.vertices_m @ R.T + t,
            self.faces.copy(),
            np.column_stack([normals, offsets]),
            R @ self.centroid_m + t,
            self.volume_m3,
            self.is_tunnel,
            self.label,
        )


@dataclass(frozen=True, eq=False)
class Decomposition:
    """Cells of free space plus the convex pieces of the fixtures, as one backend produced them.

    Attributes:
        cells: convex cells of free space, in a stable order.
        fixture_pieces: convex pieces of every fixture as ``(fixture_name, ConvexCell)``; the
            robot and the simulator collide against these.
        backend: name of the backend that made the cells.
        free_volume_m3: volume of the work volume minus the fixtures [m^3].
        report: what the backend did (timings, refinement rounds, counts), JSON-serialisable.
        from_cache: the result was read from the disk cache.
    """

    cells: tuple[ConvexCell, ...]
    fixture_pieces: tuple[tuple[str, ConvexCell], ...]
    backend: str
    free_volume_m3: float
    report: dict[str, Any] = field(default_factory=dict)
    from_cache: bool = False


def _apart(equations: np.ndarray, vertices_m: np.ndarray, depth_m: float) -> bool:
    """A plane of ``equations`` has every vertex at most ``depth_m`` inside it."""
    values = vertices_m @ equations[:, :3].T + equations[:, 3]
    return bool((values.min(axis=0) >= -depth_m).any())


def stack_halfspaces(equations: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Half-spaces of several polytopes in one padded array, and the real rows of each.

    Rows ``a . x + d <= 0`` of width ``w``; polytope ``k`` fills the first ``counts[k]`` rows of
    ``planes[k]``, the rest are ``0 . x - 1 <= 0`` (always satisfied), so numpy can take the
    largest value over all rows, and compiled kernels read only the real ones.
    """
    width = next((e.shape[1] for e in equations if len(e)), 4)
    counts = np.array([len(e) for e in equations], dtype=np.int64)
    padding = np.zeros(width)
    padding[-1] = -1.0
    planes = np.tile(padding, (len(equations), int(counts.max(initial=1)), 1))
    for k, e in enumerate(equations):
        planes[k, : len(e)] = e
    return planes, counts


def _unique_planes(equations: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """Drop the duplicate facet planes qhull reports for coplanar triangles."""
    eq = np.asarray(equations, dtype=float)
    same = np.abs(eq[:, None, :] - eq[None, :, :]).max(axis=2) < tol
    first = np.argmax(same, axis=1)  # index of the first plane equal to each plane
    return eq[first == np.arange(len(eq))]


def _centroid_volume(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre of volume and volume of a closed outward-wound triangle mesh."""
    origin = vertices.mean(axis=0)
    tri = vertices[faces] - origin
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    volume = float(six_vol.sum() / 6.0)
    if volume <= 0:
        return origin, 0.0
    centroid = origin + (six_vol[:, None] * tri.sum(axis=1)).sum(axis=0) / (24.0 * volume)
    return centroid, volume
