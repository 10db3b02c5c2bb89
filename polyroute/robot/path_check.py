"""The proven path check of :class:`~polyroute.robot.collision.CollisionWorld`: a leveled walk.

A joint path is walked piece by piece. Each checked configuration gets the largest clearance
level ``c`` (a multiple of ``margin_m``) it passes, one collision query with security margin
``c`` per level tried; the next check is where no robot point has moved more than
``c / 2 + margin_m / 2`` (the link-motion bound of :mod:`polyroute.robot.link_motion`). Any
configuration between two passed checks is then at least ``margin_m / 2`` from the work cell
and from the arm itself.

A query asks only the pairs (self and work cell) that the piece can bring within the top level:
along a piece every point of a moving geometry stays within ``r @ |dq|`` of where it is at the
piece's start, so that geometry's box grown by as much holds it for the whole piece, and a pair
whose grown boxes are further apart than the top level passes every level there. Leaving such
a pair out changes no answer, it only saves its query.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from polyroute.backends import import_pinocchio
from polyroute.robot.model import RobotModel


class PathWalk:
    """The leveled walk along joint paths, with its own collision data per clearance level.

    Args:
        robot: the robot (its model and data are used for the kinematics).
        gm: the geometry model (its collision pairs are the ones checked).
        levels_m: clearance levels, increasing from ``margin_m`` [m].
        radii: (n_moving, nq) link-motion radii of the moving geometries [m].
        pair_boxes: the box distance of every pair at ``q``, each moving geometry's box grown
            by the given amounts first (a lower bound of the pair distances) [m].
    """

    def __init__(
        self,
        robot: RobotModel,
        gm: Any,
        *,
        levels_m: Sequence[float],
        radii: np.ndarray,
        pair_boxes: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        self._pin = pin = import_pinocchio()
        self.robot = robot
        self._gm = gm
        self.levels_m = tuple(levels_m)
        self.margin_m = self.levels_m[0]
        self._radii = radii
        self._pair_boxes = pair_boxes
        self._data = [security_data(pin, gm, level) for level in self.levels_m]
        self._active: list[Any] = [None] * len(self.levels_m)  # the flags each data now has

    def motion_bound_m(self, dq: np.ndarray) -> float:
        """Bound on how far any robot point moves along a straight joint move of ``dq`` [m]."""
        return float(np.max(self._radii @ np.abs(np.asarray(dq, dtype=float))))

    def walk(self, q_path: np.ndarray) -> tuple[np.ndarray | None, int]:
        """The first configuration of ``q_path`` closer than ``margin_m`` (or ``None``), checks."""
        qs = np.asarray(q_path, dtype=float)
        top = len(self.levels_m) - 1
        level = self._level(qs[0], top, self._near_pairs(qs[0], np.zeros_like(qs[0])))
        checks = 1
        if level < 0:
            return qs[0], checks
        half = self.margin_m / 2.0
        for a, b in zip(qs[:-1], qs[1:], strict=True):
            length = self.motion_bound_m(b - a)  # robot-point motion bound of the whole piece
            near = self._near_pairs(a, b - a)
            s = 0.0
            while s < 1.0:
                step = self.levels_m[level] / 2.0 + half
                s = 1.0 if length <= 0.0 else min(1.0, s + step / length)
                q = a + (b - a) * s
                level = self._level(q, min(level + 1, top), near)
                checks += 1
                if level < 0:
                    return q, checks
        return None, checks

    def _near_pairs(self, q: np.ndarray, dq: np.ndarray) -> Any:
        """The pairs to query on the move ``q -> q + dq``, as ``activeCollisionPairs`` flags.

        The pairs whose boxes, grown by the motion bound, come closer than the top level plus
        ``margin_m`` (a spare for the solver's tolerance).
        """
        lower = self._pair_boxes(q, self._radii @ np.abs(dq))
        return self._pin.StdVec_Bool((lower < self.levels_m[-1] + self.margin_m).tolist())

    def _level(self, q: np.ndarray, start: int, active: Any) -> int:
        """The largest clearance level ``<= start`` that ``q`` passes, ``-1`` for none."""
        pin, r = self._pin, self.robot
        for level in range(start, -1, -1):
            gd = self._data[level]
            if self._active[level] is not active:
                gd.activeCollisionPairs = active
                self._active[level] = active
            if not pin.computeCollisions(r.model, r.data, self._gm, gd, q, True):
                return level
        return -1


def security_data(pin: Any, gm: Any, security_margin_m: float) -> Any:
    """A ``GeometryData`` of ``gm`` whose collision queries ask for ``security_margin_m``."""
    gd = pin.GeometryData(gm)
    for request in gd.collisionRequests:
        request.security_margin = security_margin_m
    return gd


__all__ = ["PathWalk", "security_data"]
