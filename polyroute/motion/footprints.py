"""Fixtures seen from above: clearance heights and ways under tunnels for gripper paths.

Each convex fixture piece becomes its footprint (the 2-D hull of its vertices in the board
frame) with its height range. The simulators' gripper paths ask four things: is a point under
(or within a margin of) a fixture, how tall are the fixtures near a straight path, where to
enter and leave the way under the fixture over a place point, and how high the gripper can lift
before heading straight for a via point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull

from polyroute.decomposition.base import ConvexCell, stack_halfspaces
from polyroute.errors import MotionError
from polyroute.transforms import transform_points

#: How far a tunnel entry may lie from the place point before the slide gives up [m].
MAX_ENTRY_M = 0.12


@dataclass(frozen=True)
class Footprint:
    """A fixture piece seen from above, in the board frame."""

    equations: np.ndarray  # (H, 3) a x + b y + c <= 0 inside
    z_min_m: float
    z_max_m: float

    def distance_bound(self, xy: np.ndarray) -> np.ndarray:
        """Largest half-plane value per (N, 2) point: <= 0 inside the footprint."""
        return (np.atleast_2d(xy) @ self.equations[:, :2].T + self.equations[:, 2]).max(axis=1)


class Footprints:
    """The footprints of every fixture piece of a work cell, in its board frame.

    Args:
        pieces: convex fixture pieces ``(name, cell)`` in the world frame.
        T_board_world: 4x4 transform from world to board coordinates.
        cable_radius_m: radius of the cable the paths carry [m].
    """

    def __init__(
        self,
        pieces: Sequence[tuple[str, ConvexCell]],
        T_board_world: np.ndarray,
        cable_radius_m: float,
    ) -> None:
        self.radius_m = float(cable_radius_m)
        self.items = tuple(_footprint(piece, T_board_world) for _, piece in pieces)
        self.names = tuple(str(name) for name, _ in pieces)
        self._grown: dict[float, GrownFootprints] = {}
        # every footprint's half-planes in one (pieces, rows, 3) array, padded with 0 x + 0 y - 1
        self._planes, _ = stack_halfspaces([f.equations for f in self.items])
        self._z = np.array([[f.z_min_m, f.z_max_m] for f in self.items]).reshape(-1, 2)

    def grown(self, margin_m: float) -> GrownFootprints:
        """Every footprint grown by ``margin_m`` (cached per margin, board frame).

        Each grown polygon holds every point within ``margin_m`` of its footprint: the
        footprint's Minkowski sum with a regular polygon circumscribing the disc of that radius.
        """
        key = float(margin_m)
        if key not in self._grown:
            self._grown[key] = GrownFootprints(
                key, tuple(_grown_outline(f.equations, key) for f in self.items)
            )
        return self._grown[key]

    @property
    def heights_m(self) -> np.ndarray:
        """(pieces, 2) bottom and top of every piece (board frame) [m]."""
        return self._z

    def bounds(self, xy: np.ndarray) -> np.ndarray:
        """(pieces, N) largest half-plane value of every footprint at (N, 2) points."""
        xy = np.atleast_2d(xy)
        return (self._planes[:, :, :2] @ xy.T + self._planes[:, :, 2:]).max(axis=1)

    def covered(self, xy: np.ndarray, z_m: float, margin_m: float) -> bool:
        """A fixture piece lies above height ``z_m`` within ``margin_m`` of ``xy``."""
        if not self.items:
            return False
        near = self.bounds(xy)[:, 0] <= margin_m
        return bool((near & (self._z[:, 1] > z_m)).any())

    def clear_height(self, a_xy: np.ndarray, b_xy: np.ndarray, *more_xy: np.ndarray) -> float:
        """Top of the tallest fixture near the straight path a, b, ... (board frame) [m]."""
        if not self.items:
            return 0.0
        route = [a_xy, b_xy, *more_xy]
        path = np.vstack(
            [
                np.linspace(p, q, max(int(np.linalg.norm(q - p) / 0.005), 1) + 1)
                for p, q in zip(route, route[1:], strict=False)
            ]
        )
        margin = 2 * self.radius_m + 0.01
        near = self.bounds(path).min(axis=1) <= margin
        return float(self._z[near, 1].max()) if near.any() else 0.0

    def clear_segment(self, a: np.ndarray, b: np.ndarray, margin_m: float) -> bool:
        """The straight segment a-b (board frame) keeps ``margin_m`` from every piece.

        Each piece counts as the prism of its footprint over its height range; points within
        2 mm of the ends are not tested (a cable point may touch a fixture).
        """
        length = float(np.linalg.norm(b - a))
        if length <= 0.004 or not self.items:
            return True
        f = np.arange(0.002, length - 0.002, 0.002) / length
        path = a + f[:, None] * (b - a)
        values = self.bounds(path[:, :2])
        z = path[:, 2]
        hit = (
            (values <= margin_m)
            & (z >= self._z[:, :1] - margin_m)
            & (z <= self._z[:, 1:] + margin_m)
        )
        return not bool(hit.any())

    def support_top(self, point: np.ndarray) -> float:
        """Top of the highest piece under a cable lying at ``point`` (board frame) [m].

        The pieces whose footprint holds the point and whose top is at or below the cable's
        bottom (``radius_m`` under the point, 1 mm tolerance): what the cable rests on, which
        the fingertips stop above. The board top, 0, when none is.
        """
        if not self.items:
            return 0.0
        tops = self._z[:, 1]
        under = (self.bounds(point[:2])[:, 0] <= 0.0) & (tops <= point[2] - self.radius_m + 1e-3)
        return float(max(tops[under].max(), 0.0)) if under.any() else 0.0

    def headroom(self, point: np.ndarray) -> float:
        """Highest a grasp at ``point`` can be lifted straight up: under any piece above it [m].

        Board frame; ``inf`` with nothing above.
        """
        if not self.items:
            return np.inf
        r = self.radius_m
        bottoms = self._z[:, 0]
        over = (bottoms > point[2]) & (self.bounds(point[:2])[:, 0] <= r)
        return float(bottoms[over].min() - r - 1e-3) if over.any() else np.inf

    def lift_height(self, grasp: np.ndarray, first: np.ndarray, top_m: float) -> float:
        """Highest lift above ``grasp`` (at most ``top_m``) with a clear way on to ``first``.

        Tries ``top_m`` and seven heights down toward the grasp: the lift straight up and the
        straight line from there to ``first`` must both keep half a cable radius from every
        piece (:meth:`clear_segment`); the grasp's own height when none does (board frame).
        """
        margin = 0.5 * self.radius_m
        for z in np.linspace(top_m, grasp[2], 9)[:-1]:
            lifted = np.array([grasp[0], grasp[1], z])
            if self.clear_segment(grasp, lifted, margin) and self.clear_segment(
                lifted, first, margin
            ):
                return float(z)
        return float(grasp[2])

    def via_waypoints(
        self,
        grasp: np.ndarray,
        vias: Sequence[np.ndarray],
        place: np.ndarray,
        *,
        min_lift_m: float,
        clearance_m: float,
    ) -> np.ndarray:
        """Board-frame waypoints grasp, lift, via points, place of a path through ``vias``.

        The lift goes up to ``clearance_m`` above the fixtures near the route (at least
        ``min_lift_m`` above the grasp), lower when the way on to the first via point needs it
        (:meth:`lift_height`); via points are kept at least a cable radius above the board.
        """
        r = self.radius_m
        vias = [np.array([v[0], v[1], max(float(v[2]), r)]) for v in vias]
        tops = self.clear_height(*(p[:2] for p in (grasp, *vias, place)))
        top = max(grasp[2] + min_lift_m, tops + clearance_m + r)
        z = self.lift_height(grasp, vias[0], top)
        return np.array([grasp, [grasp[0], grasp[1], z], *vias, place], dtype=float)

    def passage(
        self, place: np.ndarray, pick: np.ndarray, tangent: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Entry and exit points of the way under the fixture over ``place`` (board frame).

        The way runs along the place tangent (else toward the pick), entered from the side
        facing the pick; when the tangent's line is blocked, directions turned away from it are
        tried. Entry and exit are the first points clear of every fixture footprint (plus 1 cm)
        on each side; the exit is ``None`` when the far side is closed.
        """
        towards = pick[:2] - place[:2]
        if tangent is not None and np.linalg.norm(tangent[:2]) > 1e-6:
            axis = tangent[:2] / np.linalg.norm(tangent[:2])
            direction = axis if np.dot(axis, towards) >= 0 else -axis
        else:
            norm = float(np.linalg.norm(towards))
            direction = towards / norm if norm > 1e-9 else np.array([1.0, 0.0])
        for angle in np.radians([0, 180, 30, -30, 150, -150, 60, -60, 120, -120, 90, -90]):
            c, s = np.cos(angle), np.sin(angle)
            u = np.array([c * direction[0] - s * direction[1], s * direction[0] + c * direction[1]])
            entry = self.clear_along(place, u)
            if entry is not None:
                return entry, self.clear_along(place, -u)
        raise MotionError(
            f"no way found to slide the cable under the fixture above {np.round(place, 4)} m "
            f"(board frame): nothing is free within {MAX_ENTRY_M} m"
        )

    def clear_along(self, place: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """First point from ``place`` along ``u`` clear of every footprint, plus 1 cm."""
        r = self.radius_m
        d = np.arange(0.004, MAX_ENTRY_M, 0.002)
        xy = place[:2] + d[:, None] * u
        clear = ~(self.bounds(xy) <= r + 0.002).any(axis=0) if self.items else np.ones(len(d), bool)
        if not clear.any():
            return None
        first = xy[int(np.argmax(clear))]
        return np.array([*(first + 0.01 * u), place[2]])


@dataclass(frozen=True, eq=False)
class GrownFootprints:
    """Footprints grown by a margin (:meth:`Footprints.grown`), in the board frame.

    Attributes:
        margin_m: how far every footprint is grown [m].
        vertices_m: (V, 2) counter-clockwise vertices of every grown footprint [m].
    """

    margin_m: float
    vertices_m: tuple[np.ndarray, ...]

    @cached_property
    def planes(self) -> np.ndarray:
        """(pieces, rows, 3) half-planes ``a x + b y + c <= 0`` inside, padded with ``-1 <= 0``."""
        edges = [_edge_planes(v) for v in self.vertices_m]
        return stack_halfspaces(edges)[0] if edges else np.zeros((0, 1, 3))

    @cached_property
    def extent_m(self) -> np.ndarray:
        """(pieces, 2, 2) low and high corners of every grown footprint's bounding box [m]."""
        corners = [[v.min(axis=0), v.max(axis=0)] for v in self.vertices_m]
        return np.array(corners, dtype=float).reshape(-1, 2, 2)

    @cached_property
    def overlaps(self) -> np.ndarray:
        """(pieces, pieces) the grown footprints of two pieces touch or overlap."""
        n = len(self.vertices_m)
        if n == 0:
            return np.zeros((0, 0), dtype=bool)
        width = max(len(v) for v in self.vertices_m)
        corners = np.stack(
            [np.vstack([v, np.repeat(v[:1], width - len(v), 0)]) for v in self.vertices_m]
        )
        # (i, plane, j, vertex) value of piece j's corners in piece i's half-planes
        values = np.einsum("ihd,jvd->ihjv", self.planes[:, :, :2], corners)
        values += self.planes[:, :, 2][:, :, None, None]
        apart = (values.min(axis=3) > 0).any(axis=1)
        return ~(apart | apart.T)


def _grown_outline(equations: np.ndarray, margin_m: float, sides: int = 16) -> np.ndarray:
    """Counter-clockwise vertices of the footprint ``equations`` grown by ``margin_m``."""
    n, e = equations[:, :2], equations[:, 2]
    i, j = np.triu_indices(len(n), 1)
    det = n[i, 0] * n[j, 1] - n[i, 1] * n[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    x = (-e[i] * n[j, 1] + e[j] * n[i, 1]) / det
    y = (-n[i, 0] * e[j] + n[j, 0] * e[i]) / det
    corners = np.column_stack([x, y])
    corners = corners[(corners @ n.T + e).max(axis=1) <= 1e-9]
    if margin_m > 0:
        angle = 2 * np.pi * np.arange(sides) / sides
        ring = margin_m / np.cos(np.pi / sides) * np.column_stack([np.cos(angle), np.sin(angle)])
        corners = (corners[:, None, :] + ring[None]).reshape(-1, 2)
    hull = ConvexHull(corners)
    return hull.points[hull.vertices]


def _edge_planes(vertices: np.ndarray) -> np.ndarray:
    """(V, 3) outward unit half-planes of the counter-clockwise polygon ``vertices``."""
    edge = np.roll(vertices, -1, axis=0) - vertices
    normal = np.column_stack([edge[:, 1], -edge[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return np.column_stack([normal, -(normal * vertices).sum(axis=1)])


def _footprint(piece: ConvexCell, T_board_world: np.ndarray) -> Footprint:
    board = transform_points(T_board_world, piece.vertices_m)
    hull = ConvexHull(board[:, :2])
    return Footprint(hull.equations, float(board[:, 2].min()), float(board[:, 2].max()))
