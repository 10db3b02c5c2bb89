"""Joint motions for a manipulation plan: straight TCP lines, one IK branch, proven clearance.

For every step the robot joins the previous configuration by a joint move to ``pre_grasp``,
descends along a straight vertical TCP line to the grasp, lifts along the same line, carries the
cable along a straight line at the safe height (or a joint move keeping the tool within
``max_tool_tilt_rad`` of straight down), descends to the release and retreats up the same line.
The whole pick-and-place stays on one IK branch (every line knot is seeded from the previous
one, joints are never wrapped). Every motion is checked for contact with a step derived from a
bound on link motion per radian (see :meth:`CollisionWorld.first_contact_on_path`). The search
over grasp yaws and IK branches is in :mod:`polyroute.robot.planner`.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

import numpy as np

from polyroute.progress import ProgressCallback, no_progress
from polyroute.robot.collision import BoardSpec, CollisionWorld, FixturePiece
from polyroute.robot.errors import MotionPlanningError
from polyroute.robot.grasps import (
    PICK_WAYPOINTS,
    YAW_OFFSETS_RAD,
    ManipulationPlanLike,
    grasp_point,
    grasp_yaw_candidates,
)
from polyroute.robot.model import RobotModel
from polyroute.robot.planner import StepPlanner
from polyroute.robot.records import MotionOptions, RobotPlan, Segment, StepMotion, Waypoint

__all__ = [
    "MotionOptions",
    "RobotPlan",
    "Segment",
    "StepMotion",
    "Waypoint",
    "facing",
    "plan_motions",
]


def plan_motions(
    robot: RobotModel,
    manipulation_plan: ManipulationPlanLike,
    scene: Any,
    *,
    fixture_pieces: Iterable[FixturePiece] = (),
    options: MotionOptions | None = None,
    q_start: np.ndarray | None = None,
    progress: ProgressCallback = no_progress,
) -> RobotPlan:
    """Turn every pick-and-place step into continuous, collision-checked joint motions.

    Args:
        robot: the arm (see :func:`~polyroute.robot.model.UR3`).
        manipulation_plan: an object with ``.steps`` (see :class:`ManipulationPlanLike`).
        scene: the work cell: ``board_size_m``, ``board_thickness_m``, ``T_world_board`` and
            optionally ``T_world_base`` and ``cable_radius_m`` (default 3 mm).
        fixture_pieces: convex fixture pieces in the world frame (``ConvexCell`` or
            ``(name, ConvexCell)``, e.g. ``Decomposition.fixture_pieces``).
        options: planning settings.
        q_start: starting configuration (default: the robot's home turned to face the board).
        progress: called as ``progress("robot: step i/n", fraction)`` before each step and
            once at the end.

    Raises:
        MotionPlanningError: a waypoint is unreachable, or reachable only in collision, or a
            motion cannot be made straight or contact-free; names the step and the waypoint and
            carries the best IK attempt.
    """
    t0 = time.perf_counter()
    options = options or MotionOptions()
    base = getattr(scene, "T_world_base", None)
    if options.use_scene_base and base is not None:
        robot = robot.with_base(np.asarray(base, dtype=float))
    board = BoardSpec.from_scene(scene)
    pieces = tuple(fixture_pieces)
    world = CollisionWorld(robot, board=board, fixture_pieces=pieces, margin_m=options.margin_m,
                           levels=options.clearance_levels)  # fmt: skip
    tops = [board.top_z_m] + [float(_cell(p).vertices_m[:, 2].max()) for p in pieces]
    safe_z = max(tops) + options.clearance_m
    planner = StepPlanner(robot, world, options, safe_z)
    radius_m = float(getattr(scene, "cable_radius_m", 0.003))

    if q_start is None:
        q_prev = facing(robot, board.T_world_board[:3, 3])
    else:
        q_prev = robot.check_q(q_start)
    start_report = world.clearance(q_prev)
    if start_report.in_collision:
        raise MotionPlanningError(
            "(start)", "q_start",
            f"the start configuration is in collision ({start_report.closest[0]} vs "
            f"{start_report.closest[1]}; self-collision: {start_report.self_collision})",
            None,
        )  # fmt: skip
    q0 = q_prev.copy()
    q_via = facing(robot, board.T_world_board[:3, 3])
    if not world.within_margin(q_via):
        planner.q_via = q_via
    steps = list(manipulation_plan.steps)
    motions = []
    for index, step in enumerate(steps):
        progress(f"robot: step {index + 1}/{len(steps)}", index / max(len(steps), 1))
        name = str(getattr(step, "name", f"step {index}"))
        waypoints, shift_m = _plan_step(planner, name, step, q_prev, board.top_z_m, radius_m)
        motions.append(StepMotion(name, waypoints, shift_m))
        q_prev = waypoints[-1].q
    progress(f"robot: {len(steps)} steps", 1.0)
    clearances = [m.min_clearance_m for m in motions]
    return RobotPlan(
        steps=tuple(motions),
        q_start=q0,
        T_world_base=robot.T_world_base.copy(),
        joint_names=robot.joint_names,
        min_clearance_m=min(clearances) if clearances else start_report.min_clearance_m,
        planning_time_s=time.perf_counter() - t0,
        ik_solves=planner.ik_solves,
    )


def _plan_step(
    planner: StepPlanner,
    name: str,
    step: Any,
    q_prev: np.ndarray,
    board_top_z_m: float,
    radius_m: float,
) -> tuple[tuple[Waypoint, ...], float]:
    """Plan one step at its pick point, else at grasp points shifted along the cable.

    The shifted points are the cable's samples within ``grasp_shift_m`` of the pick on the same
    element (``step.pick.nearby``), nearest first, at most ``max_grasp_shifts``; the place point
    moves by the same arc length along the place tangent. Shifts are tried only while the step
    fails at the pick (``pre_grasp``, ``grasp``, ``lift``). Returns the waypoints and the shift.

    Raises:
        MotionPlanningError: every grasp point failed; the first failure, and what was tried.
    """
    options = planner.options
    pick_t = np.asarray(step.pick.tangent, dtype=float)
    place_t = step.place.tangent
    place_t = pick_t if place_t is None else np.asarray(place_t, dtype=float)
    place_u = place_t / max(float(np.linalg.norm(place_t)), 1e-12)
    nearby = getattr(step.pick, "nearby", None)
    shifted = nearby(options.grasp_shift_m)[: options.max_grasp_shifts] if nearby else ()
    candidates = [(np.asarray(step.pick.position_m, dtype=float), pick_t, 0.0), *shifted]
    first = last = None
    tried: list[float] = []
    for p_pick, t_pick, shift_m in candidates:
        p_place = np.asarray(step.place.position_m, dtype=float) + shift_m * place_u
        try:
            picks, places = _grasp_poses(
                name, (p_pick, t_pick), (p_place, place_t), board_top_z_m, radius_m,
                planner.safe_z_m, options,
            )  # fmt: skip
            return planner.plan_step(name, picks, places, q_prev), shift_m
        except MotionPlanningError as exc:
            first, last = first or exc, exc
            tried.append(abs(shift_m))
            if exc.waypoint not in PICK_WAYPOINTS:
                break  # the grasp itself was reached: moving it does not help the place
    assert first is not None and last is not None
    shifts = [s for s in tried if s > 0.0]
    if not shifts:
        raise first
    if last.waypoint in PICK_WAYPOINTS:
        outcome = "the grasp failed at every one"
    else:
        outcome = f"at {shifts[-1] * 1e3:.1f} mm it was reached, then {last.waypoint}: "
        outcome += last.reason
    raise MotionPlanningError(
        name, first.waypoint,
        f"{first.reason}; also tried {len(shifts)} grasp point(s) shifted along the cable on "
        f"the same element, {min(shifts) * 1e3:.1f} to {max(shifts) * 1e3:.1f} mm from the pick "
        f"(place shifted alike), each with yaw offsets "
        f"{', '.join(f'{np.degrees(y):+.0f}' for y in YAW_OFFSETS_RAD)} deg: {outcome}",
        first.best,
    )  # fmt: skip


def _grasp_poses(
    name: str,
    pick: tuple[np.ndarray, np.ndarray],
    place: tuple[np.ndarray, np.ndarray],
    board_top_z_m: float,
    radius_m: float,
    safe_z_m: float,
    options: MotionOptions,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Candidate TCP poses of the grasp and the release (yaw pairs; lifted releases last)."""
    out: list[list[np.ndarray]] = []
    for label, (point, tangent), lifts in (
        ("pick", pick, (0.0,)),
        ("place", place, options.release_lifts_m),
    ):
        waypoint = "grasp" if label == "pick" else "lower"
        p = grasp_point(point, board_top_z_m=board_top_z_m, cable_radius_m=radius_m,
                        board_clearance_m=options.grasp_board_clearance_m)  # fmt: skip
        centre_z = float(np.asarray(point, dtype=float)[2])
        if p[2] >= centre_z:
            raise MotionPlanningError(
                name, waypoint,
                f"the fingertips cannot get below the cable's centre line: the {label} point is "
                f"{(centre_z - board_top_z_m) * 1e3:.1f} mm above the board top, the fingertips "
                f"stop {options.grasp_board_clearance_m * 1e3:.1f} mm above it",
                None,
            )  # fmt: skip
        if p[2] >= safe_z_m:
            raise MotionPlanningError(
                name, waypoint,
                f"the {label} point z={p[2]:.3f} m is above the safe height {safe_z_m:.3f} m "
                "(highest fixture top + clearance_m)",
                None,
            )  # fmt: skip
        out.append([
            T
            for lift in lifts
            if p[2] + lift < safe_z_m
            for T in grasp_yaw_candidates(p + np.array([0.0, 0.0, lift]), tangent)
        ])  # fmt: skip
    return out[0], out[1]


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
