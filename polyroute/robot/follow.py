"""The robot runs a step's gripper motion: grasp, the carried point's own path, release.

A step's motion (:class:`polyroute.motion.GripperMotion`) is the path of the grasped cable
point. The arm joins the previous configuration by a joint move to ``pre_grasp`` above the
grasp, descends along a straight vertical TCP line, closes, then tracks a straight TCP line to
every knot of the motion in turn (``carry``: the fingers keep the grasped point at the same
place, the yaw turns to the release's along the legs where the motion turns; a leg whose line
cannot be tracked is a joint move with the tool kept pointing down, and then the TCP leaves the
line), opens and retreats straight up. Everything stays on one IK branch and every motion is
contact-checked (:class:`~polyroute.robot.planner.StepPlanner`); the plan's steps are timed
joint trajectories within the arm's limits (:mod:`polyroute.robot.timing`). The TCP path the
arm really runs, by forward kinematics of its joint knots, is returned as the motion the cable
simulator executes.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from polyroute.motion.carry import GripperMotion, plan_carry
from polyroute.motion.footprints import Footprints
from polyroute.robot.collision import BoardSpec, CollisionWorld, FixturePiece
from polyroute.robot.errors import MotionPlanningError
from polyroute.robot.grasps import (
    WaypointTarget,
    closing_axis,
    grasp_point,
    grasp_yaw_candidates,
)
from polyroute.robot.model import RobotModel
from polyroute.robot.planner import Failure, StepPlanner
from polyroute.robot.records import MotionOptions, RobotPlan, StepMotion, Waypoint
from polyroute.robot.timing import time_plan
from polyroute.transforms import inverse, transform_points


class MotionFollower:
    """The arm of a work cell, planning one step's motion after the other from where it is.

    Args:
        robot: the arm (see :func:`~polyroute.robot.model.UR3`).
        scene: the work cell: ``board_size_m``, ``board_thickness_m``, ``T_world_board`` and
            optionally ``T_world_base`` and ``cable_radius_m`` (default 3 mm).
        fixture_pieces: convex fixture pieces in the world frame (``ConvexCell`` or
            ``(name, ConvexCell)``).
        options: planning settings.
        q_start: starting configuration (default: the robot's home turned to face the board).

    Raises:
        MotionPlanningError: the start configuration is in collision.
    """

    def __init__(
        self,
        robot: RobotModel,
        scene: Any,
        *,
        fixture_pieces: Iterable[FixturePiece] = (),
        options: MotionOptions | None = None,
        q_start: np.ndarray | None = None,
    ) -> None:
        self.options = options = options or MotionOptions()
        base = getattr(scene, "T_world_base", None)
        if options.use_scene_base and base is not None:
            robot = robot.with_base(np.asarray(base, dtype=float))
        self.robot = robot
        self.board = board = BoardSpec.from_scene(scene)
        pieces = tuple(fixture_pieces)
        self.world = world = CollisionWorld(
            robot, board=board, fixture_pieces=pieces, margin_m=options.margin_m,
            levels=options.clearance_levels,
        )  # fmt: skip
        tops = [board.top_z_m] + [float(_cell(p).vertices_m[:, 2].max()) for p in pieces]
        self.safe_z_m = max(tops) + options.clearance_m
        self.planner = StepPlanner(robot, world, options, self.safe_z_m)
        self.radius_m = float(getattr(scene, "cable_radius_m", 0.003))
        named = [p if isinstance(p, tuple) else (f"piece {k}", p) for k, p in enumerate(pieces)]
        self.T_board_world = inverse(board.T_world_board)
        self.footprints = Footprints(named, self.T_board_world, self.radius_m)
        q_face = facing(robot, board.T_world_board[:3, 3])
        q_prev = q_face if q_start is None else robot.check_q(q_start)
        report = world.clearance(q_prev)
        if report.in_collision:
            raise MotionPlanningError(
                "(start)", "q_start",
                f"the start configuration is in collision ({report.closest[0]} vs "
                f"{report.closest[1]}; self-collision: {report.self_collision})",
                None,
            )  # fmt: skip
        self.q_start = q_prev.copy()
        self.q_prev = q_prev
        self.start_clearance_m = report.min_clearance_m
        if not world.within_margin(q_face):
            self.planner.q_via = q_face
        self.motions: list[StepMotion] = []
        self._refused: dict[bytes, MotionPlanningError] = {}

    def reset(self) -> None:
        """Start again from the start configuration, with no step followed."""
        self.q_prev = self.q_start.copy()
        self.motions = []
        self._refused.clear()

    def modelled_motion(self, step: Any) -> GripperMotion:
        """The modelled gripper's motion of a step given by its pick, place and via points."""
        return plan_carry(
            np.asarray(step.pick.position_m, dtype=float),
            np.asarray(step.place.position_m, dtype=float),
            self.footprints,
            self.board.T_world_board,
            place_tangent=getattr(step.place, "tangent", None),
            via_m=tuple(getattr(step, "via_m", ())),
        )

    def follow(
        self, name: str, motion: GripperMotion, *, grasp_tangent: np.ndarray
    ) -> tuple[StepMotion, GripperMotion]:
        """Plan ``motion`` on the arm from where it is; the waypoints and the motion it runs.

        On success the arm is left at the step's end (the next step starts there). The plan
        depends on the arm's configuration and the arguments only: a refusal is remembered until
        the arm moves, and the same request made again (the loop decides again after a refusal)
        is refused again, with the same error, without planning.

        Raises:
            MotionPlanningError: no grasp branch reaches the grasp, tracks every leg of the
                motion and retreats contact-free; names the step and the waypoint.
        """
        key = _request_key(name, self.q_prev, motion, grasp_tangent)
        known = self._refused.get(key)
        if known is not None:
            raise MotionPlanningError(known.step, known.waypoint, known.reason, known.best)
        try:
            step, executed = self._follow(name, motion, grasp_tangent)
        except MotionPlanningError as exc:
            self._refused[key] = exc
            raise
        self._refused.clear()  # the arm moved: no request at the old configuration repeats
        return step, executed

    def _follow(
        self, name: str, motion: GripperMotion, grasp_tangent: np.ndarray
    ) -> tuple[StepMotion, GripperMotion]:
        o = self.options
        top = self.board.top_z_m
        grasp_board = transform_points(self.T_board_world, motion.grasp_m[None])[0]
        rests_on = self.footprints.support_top(grasp_board)
        tcp_grasp = grasp_point(motion.grasp_m, board_top_z_m=top + rests_on,
                                cable_radius_m=self.radius_m,
                                board_clearance_m=o.grasp_board_clearance_m)  # fmt: skip
        offset = motion.grasp_m - tcp_grasp
        if offset[2] <= 0.0:
            raise MotionPlanningError(
                name, "grasp",
                f"the fingertips cannot get below the cable's centre line: the grasp is "
                f"{(motion.grasp_m[2] - top - rests_on) * 1e3:.1f} mm above what it rests on "
                f"(the board or a piece's top), the fingertips stop "
                f"{o.grasp_board_clearance_m * 1e3:.1f} mm above that",
                None,
            )  # fmt: skip
        floor = top + o.grasp_board_clearance_m
        knots = motion.carry_m - offset
        knots[:, 2] = np.maximum(knots[:, 2], floor)
        if knots[:, 2].max() >= self.safe_z_m:
            raise MotionPlanningError(
                name, "carry", f"the motion rises above the safe height {self.safe_z_m:.3f} m", None
            )
        picks = grasp_yaw_candidates(knots[0], grasp_tangent)
        tangent = grasp_tangent if motion.place_tangent is None else motion.place_tangent
        waypoints = self._plan(name, picks, knots, closing_axis(tangent), motion.turn)
        self.q_prev = waypoints[-1].q
        step = StepMotion(name, waypoints)
        self.motions.append(step)
        return step, self._executed(step, offset, motion)

    def plan(self, planning_time_s: float = 0.0) -> RobotPlan:
        """The plan of every step followed so far, each step a timed joint trajectory."""
        values = [m.min_clearance_m for m in self.motions]
        plan = RobotPlan(
            steps=tuple(self.motions),
            q_start=self.q_start,
            T_world_base=self.robot.T_world_base.copy(),
            joint_names=self.robot.joint_names,
            min_clearance_m=min(values) if values else self.start_clearance_m,
            planning_time_s=planning_time_s,
            ik_solves=self.planner.ik_solves,
        )
        return time_plan(plan, self.robot)

    # -- inside -------------------------------------------------------------------------------

    def _plan(
        self,
        name: str,
        picks: tuple[np.ndarray, ...],
        knots: np.ndarray,
        release_axis: np.ndarray,
        turn: np.ndarray,
    ) -> tuple[Waypoint, ...]:
        planner, failures = self.planner, []
        keys = planner.grasp_keys(picks, self.q_prev, failures)
        for key in keys[: self.options.max_grasp_branches]:
            pick = planner.pick_group(key, self.q_prev, failures)
            if pick is None:
                continue
            for flip in (False, True):  # the release square to the tangent, either way round
                carry = self._carry(pick[-1], knots, release_axis, turn, failures, flip=flip)
                if carry is not None:
                    return pick + carry
        if not failures:
            raise MotionPlanningError(name, "grasp", "no grasp candidates were given", None)
        worst = failures[0]
        others = "; ".join(f"{f.waypoint}: {f.reason}" for f in failures[1:3])
        raise MotionPlanningError(
            name, worst.waypoint, worst.reason + (f" (other attempts: {others})" if others else ""),
            worst.best,
        )  # fmt: skip

    def _carry(
        self,
        closed: Waypoint,
        knots: np.ndarray,
        release_axis: np.ndarray,
        turn: np.ndarray,
        failures: list[Failure],
        *,
        flip: bool = False,
    ) -> tuple[Waypoint, ...] | None:
        """``carry`` lines through the knots, ``open``, ``retreat``; ``None`` when one fails.

        The release closes the fingers square to the place tangent, the way round with the
        smaller turn from the grasp (``flip``: the other way round).
        """
        planner = self.planner
        R_grasp = closed.T_world_tcp[:3, :3]
        y_grasp = R_grasp[:, 1]
        axis = release_axis if float(release_axis @ y_grasp) >= 0 else -release_axis
        axis = -axis if flip else axis
        yaw_total = float(np.arctan2(np.cross(y_grasp, axis)[2], float(y_grasp @ axis)))
        out: list[Waypoint] = []
        q = closed.q
        for k in range(1, len(knots)):
            if np.linalg.norm(knots[k] - knots[k - 1]) < 1e-6 and turn[k] == turn[k - 1]:
                continue
            T = _yawed(R_grasp, yaw_total * float(turn[k]), knots[k])
            path, kind = planner.line(q, T, "carry", failures, holding=True), "line"
            if path is None:
                path, kind = planner.tilted_move(q, T, "carry", failures), "joint"
            if path is None:
                return None
            out.append(planner.record(WaypointTarget("carry", T, "closed"), path, kind,
                                      holding=True))  # fmt: skip
            q = path.q[-1]
        T_open = out[-1].T_world_tcp if out else closed.T_world_tcp
        opened = planner.still(WaypointTarget("open", T_open, "open"), q)
        above = T_open.copy()
        above[2, 3] = self.safe_z_m
        up = planner.line(q, above, "retreat", failures, holding=False)
        if up is None:
            return None
        retreat = planner.record(WaypointTarget("retreat", above, "open"), up, "line",
                                 holding=False)  # fmt: skip
        return (*out, opened, retreat)

    def _executed(
        self, step: StepMotion, offset: np.ndarray, motion: GripperMotion
    ) -> GripperMotion:
        """The grasped point's path by forward kinematics of the held knots."""
        rows = [w.q[None, :] for w in step.waypoints if w.name == "close"]
        rows += [w.segment.q_path[1:] for w in step.waypoints if w.name == "carry"]
        q = np.vstack(rows)
        poses = [self.robot.fk(qk) for qk in q]
        y0 = poses[0][:3, 1]
        yaw = np.array([np.arctan2(np.cross(y0, T[:3, 1])[2], float(y0 @ T[:3, 1])) for T in poses])
        return GripperMotion.from_tcp_path(
            np.array([T[:3, 3] for T in poses]),
            grasp_offset_m=offset,
            yaw_rad=np.unwrap(yaw),
            place_tangent=motion.place_tangent,
        )


def _request_key(
    name: str, q: np.ndarray, motion: GripperMotion, grasp_tangent: np.ndarray
) -> bytes:
    """Everything :meth:`MotionFollower.follow` plans from, as bytes (exact, no rounding)."""
    parts = [q, motion.carry_m, motion.turn, motion.place_tangent, grasp_tangent]
    arrays = [b"-" if a is None else np.asarray(a, dtype=float).tobytes() for a in parts]
    shapes = repr([None if a is None else np.shape(a) for a in parts]).encode()
    return b"|".join([name.encode(), shapes, *arrays])


def _yawed(R_grasp: np.ndarray, yaw_rad: float, p: np.ndarray) -> np.ndarray:
    """The TCP pose at ``p``: the grasp's orientation turned by ``yaw_rad`` about world z."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R_grasp
    T[:3, 3] = p
    return T


def facing(robot: RobotModel, p_world_m: np.ndarray) -> np.ndarray:
    """The robot's home configuration with the first joint turned towards ``p_world_m``.

    Assumes the first joint turns about the base z axis and the home configuration reaches
    along base x (true for the UR arms).
    """
    p = robot.T_base_world[:3, :3] @ np.asarray(p_world_m, dtype=float) + robot.T_base_world[:3, 3]
    q = robot.q_home.copy()
    q[0] = np.clip(q[0] + np.arctan2(p[1], p[0]), robot.q_lower[0], robot.q_upper[0])
    return q


def _cell(piece: FixturePiece) -> Any:
    return piece[1] if isinstance(piece, tuple) else piece


__all__ = ["MotionFollower", "facing"]
