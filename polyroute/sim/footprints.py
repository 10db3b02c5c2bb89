"""Fixtures seen from above: clearance heights and ways under tunnels for gripper paths.

Each convex fixture piece becomes its footprint (the 2-D hull of its vertices in the board
frame) with its height range. The simulator's gripper paths ask three things: is a point under
(or within a margin of) a fixture, how tall are the fixtures near a straight path, and where to
enter and leave the way under the fixture over a place point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from polyroute.decomposition.base import ConvexCell
from polyroute.sim.base import SimulationError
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

    def covered(self, xy: np.ndarray, z_m: float, margin_m: float) -> bool:
        """A fixture piece lies above height ``z_m`` within ``margin_m`` of ``xy``."""
        return any(f.z_max_m > z_m and f.distance_bound(xy)[0] <= margin_m for f in self.items)

    def clear_height(self, a_xy: np.ndarray, b_xy: np.ndarray) -> float:
        """Top of the tallest fixture near the straight path from a to b (board frame) [m]."""
        count = max(int(np.linalg.norm(b_xy - a_xy) / 0.005), 1) + 1
        path = np.linspace(a_xy, b_xy, count)
        margin = 2 * self.radius_m + 0.01
        tops = [f.z_max_m for f in self.items if f.distance_bound(path).min() <= margin]
        return max(tops, default=0.0)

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
        raise SimulationError(
            f"no way found to slide the cable under the fixture above {np.round(place, 4)} m "
            f"(board frame): nothing is free within {MAX_ENTRY_M} m"
        )

    def clear_along(self, place: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        """First point from ``place`` along ``u`` clear of every footprint, plus 1 cm."""
        r = self.radius_m
        for d in np.arange(0.004, MAX_ENTRY_M, 0.002):
            xy = place[:2] + d * u
            if not any(f.distance_bound(xy)[0] <= r + 0.002 for f in self.items):
                return np.array([*(xy + 0.01 * u), place[2]])
        return None


def _footprint(piece: ConvexCell, T_board_world: np.ndarray) -> Footprint:
    board = transform_points(T_board_world, piece.vertices_m)
    hull = ConvexHull(board[:, :2])
    return Footprint(hull.equations, float(board[:, 2].min()), float(board[:, 2].max()))
