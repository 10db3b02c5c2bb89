"""The carried point's path of one step: grasp, lift, the way to the place, release.

A gripper can make it: every leg keeps the carried cable clear of the fixtures (round, over or
under pieces: :func:`~polyroute.motion.free_path.free_path`), and the held point is raised
wherever the fingers would meet a piece, a deck above included
(:func:`~polyroute.motion.fingers.lift_for_fingers`).

:func:`plan_carry` makes the path once for every consumer. Without via points the grasped point
is lifted to ``clearance_m`` above the fixtures near the straight way to the place (never into
a piece above the grasp), carried across and lowered; a place under a fixture (a tunnel) is
reached through its passage: lowered beside the fixture on the side facing the pick, slid
under it along the place tangent and out of its far side. With via points the lift goes as high
as the way on to the first one allows and the path runs through them in straight lines: they
are the way. Everything is computed in the board frame and returned in the world frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from polyroute.errors import MotionError
from polyroute.motion.fingers import lift_for_fingers
from polyroute.motion.footprints import Footprints
from polyroute.motion.free_path import free_path
from polyroute.motion.polyline import simplify_polyline
from polyroute.transforms import inverse, transform_points


@dataclass(frozen=True)
class CarryOptions:
    """How the modelled gripper carries the grasped point.

    Attributes:
        clearance_m: height kept above the tallest fixture near the transfer path [m].
        min_lift_m: smallest lift above the grasp [m].
        place_lift_m: height of the released point above the cable's resting height [m].
        material_clearance_m: distance kept between the carried cable's surface and every
            fixture piece (:func:`~polyroute.motion.free_path.free_path`) [m].
        finger_reach_m: horizontal reach of the fingers from the held point: half the diagonal
            of the finger pair seen from above (``GripperSpec``'s 10 mm wide, 6 mm thick
            fingers 16 mm apart: 14.9 mm, plus 1 mm) [m]; 0 models a point gripper.
        finger_clearance_m: height kept between the fingertips and the top of a piece within
            reach (:func:`~polyroute.motion.fingers.lift_for_fingers`) [m].
    """

    clearance_m: float = 0.015
    min_lift_m: float = 0.02
    place_lift_m: float = 0.001
    material_clearance_m: float = 0.001
    finger_reach_m: float = 0.016
    finger_clearance_m: float = 0.003


@dataclass(frozen=True, eq=False)
class GripperMotion:
    """The world path of the grasped cable point from the grasp to the release.

    Attributes:
        carry_m: (N >= 2, 3) knots, joined by straight lines: the grasp first, the release last
            [m, world].
        turn: (N,) part of the turn toward ``place_tangent`` done at each knot, from 0 at the
            grasp to 1 (linear along each leg); ``None``: the whole turn along the leg after the
            lift (knots 1 to 2).
        place_tangent: (3,) world direction the cable should lie along at the release, or
            ``None`` to keep its heading.
        source: ``gripper`` (the modelled gripper's path) or ``robot`` (the robot's TCP path).
        time_s: (N,) time of each knot from the grasp [s], or ``None`` when untimed (the
            simulators then move at their gripper speed).
        lead_m: cable length ahead of the grasp, out to the cable end that far from it, that
            the gripper pushes along its own path (a short stiff end guided into a channel:
            :func:`~polyroute.motion.push.plan_push`) [m]; 0: the cable is only dragged.
        ahead_m: (K, 3) the pushed end's way on from where it lies, in order [m, world]: the
            lead slides along the stub as it lies, then along these knots, as far as the grasp
            has walked (an arm's path runs the grasp, the lead keeps to this way).
    """

    carry_m: np.ndarray
    turn: np.ndarray | None = None
    place_tangent: np.ndarray | None = None
    source: Literal["gripper", "robot"] = "gripper"
    time_s: np.ndarray | None = None
    lead_m: float = 0.0
    ahead_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        carry = np.array(self.carry_m, dtype=float)
        if carry.ndim != 2 or carry.shape[1] != 3 or len(carry) < 2:
            raise MotionError(f"a gripper motion needs (N >= 2, 3) knots, got {carry.shape}")
        if not np.isfinite(carry).all():
            raise MotionError("a gripper motion's knots must be finite [m]")
        carry.setflags(write=False)
        object.__setattr__(self, "carry_m", carry)
        if self.time_s is not None:
            times = np.array(self.time_s, dtype=float)
            if times.shape != (len(carry),) or np.any(np.diff(times) < 0):
                raise MotionError("time_s must hold one non-decreasing time per knot [s]")
            object.__setattr__(self, "time_s", times)
        if self.turn is None:
            turn = np.clip(np.arange(len(carry), dtype=float) - 1.0, 0.0, 1.0)
            turn[-1] = 1.0
        else:
            turn = np.array(self.turn, dtype=float)
            if turn.shape != (len(carry),) or not np.isfinite(turn).all():
                raise MotionError("turn must hold one finite fraction per knot")
        turn.setflags(write=False)
        object.__setattr__(self, "turn", turn)
        if not np.isfinite(self.lead_m) or self.lead_m < 0:
            raise MotionError(f"lead_m must be a length of at least 0 [m], got {self.lead_m!r}")
        ahead = np.array(self.ahead_m, dtype=float).reshape(-1, 3)
        if not np.isfinite(ahead).all():
            raise MotionError("a gripper motion's ahead_m knots must be finite [m]")
        ahead.setflags(write=False)
        object.__setattr__(self, "lead_m", float(self.lead_m))
        object.__setattr__(self, "ahead_m", ahead)

    @classmethod
    def from_tcp_path(
        cls,
        tcp_m: np.ndarray,
        *,
        grasp_offset_m: np.ndarray,
        yaw_rad: np.ndarray,
        place_tangent: np.ndarray | None,
        time_s: np.ndarray | None = None,
        tol_m: float = 5e-4,
    ) -> GripperMotion:
        """The motion a robot's TCP path gives the grasped point (``source="robot"``).

        Args:
            tcp_m: (N, 3) TCP positions while the cable is held, grasp to release [m, world].
            grasp_offset_m: (3,) the grasped cable point from the TCP (fixed in the fingers)
                [m, world].
            yaw_rad: (N,) the tool's yaw at each knot from the grasp's [rad].
            place_tangent: (3,) world direction of the cable at the release, or ``None``.
            time_s: (N,) knot times [s], or ``None``.
            tol_m: knots within this of the straight line between their kept neighbours are
                dropped (the path is kept to ``tol_m``) [m].
        """
        points = np.asarray(tcp_m, dtype=float) + np.asarray(grasp_offset_m, dtype=float)
        keep = simplify_polyline(points, tol_m)
        yaw = np.asarray(yaw_rad, dtype=float)
        total = float(yaw[-1])
        turn = yaw / total if abs(total) > 1e-9 else np.ones(len(yaw))
        return cls(
            points[keep],
            turn=turn[keep],
            place_tangent=place_tangent,
            source="robot",
            time_s=None if time_s is None else np.asarray(time_s, dtype=float)[keep],
        )

    @property
    def grasp_m(self) -> np.ndarray:
        """(3,) where the cable is grasped [m, world]."""
        return self.carry_m[0]

    @property
    def release_m(self) -> np.ndarray:
        """(3,) where the cable is released [m, world]."""
        return self.carry_m[-1]

    @property
    def length_m(self) -> float:
        """Length of the carried point's path [m]."""
        return float(np.linalg.norm(np.diff(self.carry_m, axis=0), axis=1).sum())

    def duration_s(self, speed_m_s: float) -> float:
        """The motion's duration: its own timing, else its length at ``speed_m_s`` [s]."""
        if self.time_s is not None:
            return float(self.time_s[-1] - self.time_s[0])
        return self.length_m / speed_m_s


def plan_carry(
    grasp_m: np.ndarray,
    place_m: np.ndarray,
    footprints: Footprints,
    T_world_board: np.ndarray,
    *,
    pick_m: np.ndarray | None = None,
    place_tangent: np.ndarray | None = None,
    via_m: Sequence[np.ndarray] = (),
    options: CarryOptions | None = None,
) -> GripperMotion:
    """The modelled gripper's motion for one step (see the module docstring).

    Args:
        grasp_m: (3,) the grasped cable point [m, world].
        place_m: (3,) where it is released [m, world]; kept at least a cable radius above the
            board.
        footprints: the fixtures seen from above, in the board frame of ``T_world_board``.
        T_world_board: 4x4 board pose.
        pick_m: (3,) the planned pick (the side a tunnel is entered from faces it; default the
            grasp).
        place_tangent: (3,) world direction to lay the cable along at the release.
        via_m: world points to pass through in turn, instead of the transfer.
        options: lift heights.

    Raises:
        MotionError: no way is found under the fixture over a place point.
    """
    o = options or CarryOptions()
    T_board_world = inverse(np.asarray(T_world_board, dtype=float))
    r = footprints.radius_m
    grasp, place = (transform_points(T_board_world, _point(p)[None])[0] for p in (grasp_m, place_m))
    pick = grasp if pick_m is None else transform_points(T_board_world, _point(pick_m)[None])[0]
    place[2] = max(place[2], r) + o.place_lift_m
    tangent_world = None if place_tangent is None else _point(place_tangent)
    if via_m:
        vias = transform_points(T_board_world, np.array([_point(v) for v in via_m]))
        points = footprints.via_waypoints(
            grasp, list(vias), place, min_lift_m=o.min_lift_m, clearance_m=o.clearance_m
        )
    else:
        tangent = None if tangent_world is None else T_board_world[:3, :3] @ tangent_world
        covered = footprints.covered(place[:2], place[2], r)
        entry, exit_ = footprints.passage(place, pick, tangent) if covered else (None, None)
        target = place if entry is None else entry
        tail = [place] if entry is None else [entry, place] + ([] if exit_ is None else [exit_])
        z = max(
            grasp[2] + o.min_lift_m,
            footprints.clear_height(grasp[:2], target[:2]) + o.clearance_m + r,
        )
        z = max(min(z, footprints.headroom(grasp)), grasp[2])
        points = np.array([grasp, [grasp[0], grasp[1], z], [target[0], target[1], z], *tail])
    points = free_path(points, footprints, clearance_m=r + o.material_clearance_m)
    points = lift_for_fingers(
        points, footprints, reach_m=o.finger_reach_m, clearance_m=o.finger_clearance_m
    )
    return GripperMotion(
        transform_points(np.asarray(T_world_board, dtype=float), np.asarray(points, dtype=float)),
        place_tangent=tangent_world,
    )


def _point(value: object) -> np.ndarray:
    point = np.asarray(value, dtype=float).reshape(-1)
    if point.shape != (3,) or not np.isfinite(point).all():
        raise MotionError(f"a motion point must be a finite (3,) point [m], got {value!r}")
    return point
