"""Joint waypoints for a manipulation plan: IK per waypoint, collision checks, records.

For every step the pick waypoints (``pre_grasp`` .. ``lift``) are solved for both grasp yaws
(180 degrees apart), the one needing less joint motion from the previous waypoint first; the
place waypoints (``transfer`` .. ``retreat``) likewise. Each IK is seeded from the previous
waypoint so the arm stays on one branch, and a converged pose in collision counts as a failed
IK start (the next start is tried). Every waypoint must be collision-free with clearance
``>= min_clearance_m`` to the work cell, and every straight joint-space segment between
consecutive waypoints (including the transit from the previous step) is sampled so that no joint
moves more than ``max_joint_step_rad`` between samples, each sample checked for collision.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from polyroute.errors import RobotError
from polyroute.robot.collision import BoardSpec, CollisionWorld, FixturePiece
from polyroute.robot.errors import MotionPlanningError
from polyroute.robot.grasps import (
    GripperState,
    ManipulationPlanLike,
    ManipulationStep,
    WaypointTarget,
    grasp_point,
    grasp_yaw_candidates,
    pick_targets,
    place_targets,
)
from polyroute.robot.ik import IKOptions, IKResult, solve_ik
from polyroute.robot.model import RobotModel


@dataclass(frozen=True)
class MotionOptions:
    """Settings of :func:`plan_motions`.

    Attributes:
        clearance_m: height of the safe plane above the highest fixture top (or the board) [m].
        grasp_min_height_m: lowest TCP height above the board top at a grasp or release [m].
        min_clearance_m: smallest distance to the work cell accepted at a waypoint [m].
        max_joint_step_rad: largest joint step between collision samples of a segment [rad].
        check_segments: check the joint-space segments between waypoints (not only the ends).
        branch_attempts: IK starts per grasp yaw for the low waypoint of a pick or a place
            (seeded from the previous waypoint, then the home/via configuration, then seeded
            random configurations); distinct solutions are tried in order of joint motion.
        use_scene_base: stand the robot at ``scene.T_world_base`` when the scene has one (the
            scene owns the base pose); otherwise the robot's own ``T_world_base`` is used.
        ik: IK solver settings; more restarts than a plain solve, because a converged pose in
            collision counts as a failed start and the free IK branch must still be found.
        release_lifts_m: heights above the place point tried, in order, when the gripper
            cannot reach the place point itself without touching a fixture (a cable pressed
            into a clip slot or laid between close posts is released from above) [m].
    """

    clearance_m: float = 0.05
    grasp_min_height_m: float = 0.003
    min_clearance_m: float = 0.0
    max_joint_step_rad: float = 0.02
    check_segments: bool = True
    branch_attempts: int = 8
    use_scene_base: bool = True
    ik: IKOptions = field(default_factory=lambda: IKOptions(max_restarts=30))
    release_lifts_m: tuple[float, ...] = (0.0, 0.01, 0.02, 0.03)

    def __post_init__(self) -> None:
        if self.clearance_m <= 0 or self.grasp_min_height_m < 0 or self.max_joint_step_rad <= 0:
            raise RobotError(
                "clearance_m and max_joint_step_rad must be positive and grasp_min_height_m "
                f"non-negative, got {self}"
            )


@dataclass(frozen=True)
class Waypoint:
    """One joint-space waypoint.

    Attributes:
        name: ``pre_grasp``, ``grasp``, ``close``, ``lift``, ``transfer``, ``lower``, ``open``
            or ``retreat``.
        q: joint values [rad].
        T_world_tcp: 4x4 TCP pose reached (forward kinematics of ``q``).
        min_clearance_m: distance to the work cell at ``q`` [m].
        gripper: gripper state on arrival.
    """

    name: str
    q: np.ndarray
    T_world_tcp: np.ndarray
    min_clearance_m: float
    gripper: GripperState


@dataclass(frozen=True)
class StepMotion:
    """The waypoints of one manipulation step."""

    step_name: str
    waypoints: tuple[Waypoint, ...]

    @property
    def min_clearance_m(self) -> float:
        """Smallest waypoint clearance of the step [m]."""
        return min(w.min_clearance_m for w in self.waypoints)


@dataclass(frozen=True)
class RobotPlan:
    """Joint waypoints for a whole manipulation plan.

    Attributes:
        steps: one motion per manipulation step, in order.
        q_start: the configuration the plan starts from [rad].
        T_world_base: the base pose used [4x4].
        joint_names: joint names in ``q`` order.
        min_clearance_m: smallest waypoint clearance to the work cell [m].
        planning_time_s: wall-clock planning time [s].
        ik_solves: number of IK solves run.
    """

    steps: tuple[StepMotion, ...]
    q_start: np.ndarray
    T_world_base: np.ndarray
    joint_names: tuple[str, ...]
    min_clearance_m: float
    planning_time_s: float
    ik_solves: int


def plan_motions(
    robot: RobotModel,
    manipulation_plan: ManipulationPlanLike,
    scene: Any,
    *,
    fixture_pieces: Iterable[FixturePiece] = (),
    options: MotionOptions | None = None,
    q_start: np.ndarray | None = None,
) -> RobotPlan:
    """Turn every pick-and-place step into collision-checked joint waypoints.

    Args:
        robot: the arm (see :func:`~polyroute.robot.model.UR3`).
        manipulation_plan: an object with ``.steps`` (see :class:`ManipulationPlanLike`).
        scene: the work cell: ``board_size_m``, ``board_thickness_m``, ``T_world_board`` and
            optionally ``T_world_base``.
        fixture_pieces: convex fixture pieces in the world frame (``ConvexCell`` or
            ``(name, ConvexCell)``, e.g. ``Decomposition.fixture_pieces``).
        options: planning settings.
        q_start: starting configuration (default: the robot's home turned to face the board).

    Raises:
        MotionPlanningError: a waypoint is unreachable, or reachable only in collision, or a
            segment collides; names the step and the waypoint and carries the best IK attempt.
    """
    t0 = time.perf_counter()
    options = options or MotionOptions()
    base = getattr(scene, "T_world_base", None)
    if options.use_scene_base and base is not None:
        robot = robot.with_base(np.asarray(base, dtype=float))
    board = BoardSpec.from_scene(scene)
    pieces = tuple(fixture_pieces)
    world = CollisionWorld(robot, board=board, fixture_pieces=pieces)
    tops = [board.top_z_m] + [float(_cell(p).vertices_m[:, 2].max()) for p in pieces]
    safe_z = max(tops) + options.clearance_m
    planner = _Planner(robot, world, options, safe_z, board.top_z_m)

    if q_start is None:
        q_prev = facing(robot, board.T_world_board[:3, 3])
    else:
        q_prev = robot.check_q(q_start)
    start_report = world.clearance(q_prev)
    if start_report.in_collision:
        raise MotionPlanningError(
            "(start)", "q_start", f"the start configuration is in collision {start_report}", None
        )
    q0 = q_prev.copy()
    q_via = facing(robot, board.T_world_board[:3, 3])
    if not world.in_collision(q_via):
        planner.q_via = q_via
    motions = []
    for index, step in enumerate(manipulation_plan.steps):
        name = str(getattr(step, "name", f"step {index}"))
        waypoints = planner.plan_step(name, step, q_prev)
        motions.append(StepMotion(name, waypoints))
        q_prev = waypoints[-1].q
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


@dataclass
class _Failure:
    waypoint: str
    reason: str
    best: IKResult | None


class _Planner:
    """Per-call planning state (the collision world and counters)."""

    def __init__(
        self,
        robot: RobotModel,
        world: CollisionWorld,
        options: MotionOptions,
        safe_z_m: float,
        board_top_z_m: float,
    ) -> None:
        self.robot = robot
        self.world = world
        self.options = options
        self.safe_z_m = safe_z_m
        self.board_top_z_m = board_top_z_m
        self.ik_solves = 0
        self.q_via: np.ndarray | None = None

    def plan_step(
        self, name: str, step: ManipulationStep, q_prev: np.ndarray
    ) -> tuple[Waypoint, ...]:
        opts = self.options
        pick_p = grasp_point(
            step.pick.position_m,
            board_top_z_m=self.board_top_z_m,
            grasp_min_height_m=opts.grasp_min_height_m,
        )
        place_p = grasp_point(
            step.place.position_m,
            board_top_z_m=self.board_top_z_m,
            grasp_min_height_m=opts.grasp_min_height_m,
        )
        pick_t = np.asarray(step.pick.tangent, dtype=float)
        place_t = step.place.tangent
        place_t = pick_t if place_t is None else np.asarray(place_t, dtype=float)
        for label, p in (("pick", pick_p), ("place", place_p)):
            if p[2] >= self.safe_z_m:
                raise MotionPlanningError(
                    name, "grasp" if label == "pick" else "lower",
                    f"the {label} point z={p[2]:.3f} m is above the safe height "
                    f"{self.safe_z_m:.3f} m (highest fixture top + clearance_m)",
                    None,
                )  # fmt: skip
        picks = [
            pick_targets(T, safe_z_m=self.safe_z_m) for T in grasp_yaw_candidates(pick_p, pick_t)
        ]
        first = self._solve_group(name, picks, q_prev)
        places = [
            place_targets(T, safe_z_m=self.safe_z_m)
            for lift in self.options.release_lifts_m
            if place_p[2] + lift < self.safe_z_m
            for T in grasp_yaw_candidates(place_p + np.array([0.0, 0.0, lift]), place_t)
        ]
        second = self._solve_group(name, places, first[-1].q)
        return first + second

    def _solve_group(
        self, step: str, candidates: Sequence[tuple[WaypointTarget, ...]], q_prev: np.ndarray
    ) -> tuple[Waypoint, ...]:
        """Solve a pick or place group for the first grasp yaw and IK branch that works.

        Candidates are tried a pair at a time (the two poses of one grasp axis), in the given
        order: square to the cable first, then slanted, then lifted releases. The low waypoint
        (``grasp`` / ``lower``, index 1) is the most constrained: it is solved first, the others
        are seeded from it so the whole group stays on one IK branch. Branch attempts beyond the
        first start from seeded random configurations.
        """
        rng = np.random.default_rng(self.options.ik.seed)
        seeds = [q_prev, self.robot.q_home if self.q_via is None else self.q_via]
        seeds += [
            rng.uniform(self.robot.q_lower, self.robot.q_upper)
            for _ in range(self.options.branch_attempts - 2)
        ]
        first_failure: dict[int, _Failure] = {}
        failures: list[_Failure] = []
        # candidates come in pairs 180 degrees apart (one grasp axis): solve a pair, try its
        # solutions by joint motion, and move to the next (slanted, lifted) pair only if needed
        for tier in range(0, len(candidates), 2):
            keys: list[tuple[float, int, IKResult]] = []
            for k in range(tier, min(tier + 2, len(candidates))):
                group = candidates[k]
                if not self.world.gripper_clear(group[1].T_world_tcp):
                    first_failure.setdefault(k, self._gripper_failure(group[1]))
                    continue
                seen: list[np.ndarray] = []
                for j, seed in enumerate(seeds):
                    result = self._ik(group[1], seed, restart_seed=self.options.ik.seed + j)
                    if not result.success:
                        first_failure.setdefault(k, self._ik_failure(group[1], result))
                        continue
                    if any(np.max(np.abs(result.q - q)) < 1e-3 for q in seen):
                        continue
                    seen.append(result.q)
                    keys.append((float(np.linalg.norm(result.q - q_prev)), k, result))
            for _, k, key in sorted(keys, key=lambda item: (item[0], item[1])):
                result = self._try_group(candidates[k], q_prev, key)
                if isinstance(result, tuple):
                    return result
                failures.append(result)
        failures = failures[:1] + list(first_failure.values()) + failures[1:]
        if not failures:
            raise MotionPlanningError(step, "grasp", "no grasp candidates were given", None)
        worst = failures[0]
        others = "; ".join(f"{f.waypoint}: {f.reason}" for f in failures[1:3])
        raise MotionPlanningError(
            step,
            worst.waypoint,
            worst.reason + (f" (other attempts: {others})" if others else ""),
            worst.best,
        )

    def _ik(
        self, target: WaypointTarget, q_seed: np.ndarray, *, restart_seed: int | None = None
    ) -> IKResult:
        self.ik_solves += 1
        ik = self.options.ik
        if restart_seed is not None:
            ik = dataclasses.replace(ik, seed=restart_seed)
        return solve_ik(
            self.robot,
            target.T_world_tcp,
            q_init=q_seed,
            options=ik,
            accept=self._acceptable,
        )

    def _acceptable(self, q: np.ndarray) -> bool:
        return not self.world.in_collision(q)

    def _gripper_failure(self, target: WaypointTarget) -> _Failure:
        return _Failure(
            target.name,
            "the gripper itself is in collision with a fixture or the board at this pose "
            "(whatever the arm does)",
            None,
        )

    def _ik_failure(self, target: WaypointTarget, result: IKResult) -> _Failure:
        if result.rejected:
            report = self.world.clearance(result.q)
            why = (
                f"every IK solution found is in collision (closest: {report.closest[0]} vs "
                f"{report.closest[1]}, clearance {report.min_clearance_m:.4f} m; "
                f"self-collision: {report.self_collision})"
            )
        else:
            why = (
                f"unreachable: IK did not converge (best position error "
                f"{result.error_pos_m * 1e3:.1f} mm, rotation error {result.error_rot_rad:.3f} "
                f"rad) for the TCP at {np.round(target.T_world_tcp[:3, 3], 4).tolist()} m"
            )
        return _Failure(target.name, why, result)

    def _try_group(
        self, targets: tuple[WaypointTarget, ...], q_prev: np.ndarray, key: IKResult
    ) -> tuple[Waypoint, ...] | _Failure:
        results: list[IKResult | None] = []
        for i, target in enumerate(targets):
            if i == 1:
                results.append(key)
            elif target.same_as_previous:
                results.append(None)
            else:
                result = self._ik(target, key.q)
                if not result.success:
                    return self._ik_failure(target, result)
                results.append(result)
        out: list[Waypoint] = []
        q_last = q_prev
        for target, result in zip(targets, results, strict=True):
            if result is None:
                prev = out[-1]
                out.append(
                    Waypoint(target.name, prev.q, prev.T_world_tcp, prev.min_clearance_m,
                             target.gripper)
                )  # fmt: skip
                continue
            report = self.world.clearance(result.q)
            if report.min_clearance_m < self.options.min_clearance_m:
                return _Failure(
                    target.name,
                    f"clearance {report.min_clearance_m:.4f} m to {report.closest[1]} below "
                    f"min_clearance_m={self.options.min_clearance_m} m",
                    result,
                )
            if self.options.check_segments:
                hit = self._segment_hit(q_last, result.q)
                if hit is not None and not out and self._via_free(q_last, result.q):
                    out.append(self._via_waypoint(targets[0].gripper))
                    hit = None
                if hit is not None:
                    return _Failure(
                        target.name,
                        f"the joint-space motion into this waypoint collides ({hit[:3]})",
                        result,
                    )
            out.append(
                Waypoint(target.name, result.q, self.robot.fk(result.q),
                         report.min_clearance_m, target.gripper)
            )  # fmt: skip
            q_last = result.q
        return tuple(out)

    def _segment_hit(self, q_from: np.ndarray, q_to: np.ndarray) -> list[tuple[str, str]] | None:
        hit = self.world.first_collision_on_segment(
            q_from, q_to, max_step_rad=self.options.max_joint_step_rad
        )
        return None if hit is None else self.world.colliding_pairs(hit)

    def _via_free(self, q_from: np.ndarray, q_to: np.ndarray) -> bool:
        if self.q_via is None:
            return False
        return self._segment_hit(q_from, self.q_via) is None and (
            self._segment_hit(self.q_via, q_to) is None
        )

    def _via_waypoint(self, gripper: GripperState) -> Waypoint:
        assert self.q_via is not None  # checked by _via_free
        report = self.world.clearance(self.q_via)
        return Waypoint(
            "via", self.q_via, self.robot.fk(self.q_via), report.min_clearance_m, gripper
        )
