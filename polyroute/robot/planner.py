"""The per-step search of the robot stage: grasp branches, the pick group, lines, records.

The pick group solves the grasp pose (seeded from the previous configuration, the via
configuration, then seeded random ones), tracks the straight vertical line up to the safe height
(the descent is that line run backwards) and joins the previous configuration by a joint move
(through ``via`` when the direct one collides). The rest of a step (the carried point's path,
the release, the retreat) is tracked by :mod:`polyroute.robot.follow` with :meth:`StepPlanner.line`.
Every path is checked by :meth:`CollisionWorld.first_contact_on_path`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from polyroute.robot.collision import CollisionWorld
from polyroute.robot.errors import PathError
from polyroute.robot.grasps import GripperState, WaypointTarget, pick_targets
from polyroute.robot.ik import IKResult, solve_ik
from polyroute.robot.model import RobotModel
from polyroute.robot.paths import (
    JointPath,
    hardware_limits,
    joint_move,
    tool_tilt_rad,
    track_line,
    unwrap_to,
)
from polyroute.robot.records import MotionOptions, Segment, Waypoint


@dataclass
class Failure:
    """Why one candidate failed: the waypoint, in words, and the IK attempt if IK failed."""

    waypoint: str
    reason: str
    best: IKResult | None = None


class StepPlanner:
    """Per-call planning state: the collision world, options, safe height and counters."""

    def __init__(
        self, robot: RobotModel, world: CollisionWorld, options: MotionOptions, safe_z_m: float
    ) -> None:
        self.robot = robot
        self.world = world
        self.options = options
        self.safe_z_m = safe_z_m
        self.ik_solves = 0
        self.q_via: np.ndarray | None = None

    # ------------------------------------------------------------------ groups
    def grasp_keys(
        self, picks: Sequence[np.ndarray], q_prev: np.ndarray, failures: list[Failure]
    ) -> list[tuple[np.ndarray, IKResult]]:
        """Distinct collision-free IK solutions of the grasp poses, pair by pair, nearest first.

        Solutions on the home configuration's arm branch (:func:`same_branch`) come first: with
        the tool pointing down, each branch reaches only an annulus about the base (the UR3's
        home branch from 0.21 m to past the bundled board's far corners at the cable's
        height, the wrist-flipped one only from 0.16 to 0.35 m), and a held cable cannot be
        carried from one branch to the other.
        """
        rng = np.random.default_rng(self.options.ik.seed)
        seeds = [q_prev, self.robot.q_home if self.q_via is None else self.q_via]
        seeds += [
            rng.uniform(self.robot.q_lower, self.robot.q_upper)
            for _ in range(self.options.branch_attempts - 2)
        ]
        out: list[tuple[np.ndarray, IKResult]] = []
        for tier in range(0, len(picks), 2):
            keys: list[tuple[float, int, np.ndarray, IKResult]] = []
            for k in range(tier, min(tier + 2, len(picks))):
                T = picks[k]
                if not self.world.gripper_clear(T, rise_m=self.safe_z_m - T[2, 3]):
                    failures.append(Failure("grasp", _GRIPPER_HIT))
                    continue
                seen: list[np.ndarray] = []
                hard = False  # a solve with every restart failed: later seeds try only themselves
                for j, seed in enumerate(seeds):
                    result = self._ik(T, seed, restart_seed=self.options.ik.seed + j, local=hard)
                    if not result.success:
                        failures.append(self._ik_failure("grasp", T, result))
                        hard = True
                        continue
                    q = unwrap_to(self.robot, result.q, q_prev)
                    if any(np.max(np.abs(q - s)) < 1e-3 for s in seen):
                        continue
                    seen.append(q)
                    keys.append((float(np.linalg.norm(q - q_prev)), k, T, result))
            home = self.robot.q_home
            keys.sort(key=lambda item: (not same_branch(item[3].q, home), *item[:2]))
            out += [(T, r) for _, _, T, r in keys]
        return out

    def pick_group(
        self,
        key: tuple[np.ndarray, IKResult],
        q_prev: np.ndarray,
        failures: list[Failure],
    ) -> tuple[Waypoint, ...] | None:
        """``pre_grasp`` (joined from ``q_prev``), ``grasp`` and ``close`` of a grasp branch."""
        T_grasp, result = key
        targets = pick_targets(T_grasp, safe_z_m=self.safe_z_m)
        up = self.line(result.q, targets[0].T_world_tcp, "pre_grasp", failures, holding=False)
        if up is None:
            return None
        q_pre = up.q[-1]
        shift = unwrap_to(self.robot, q_pre, q_prev) - q_pre
        lo, hi = hardware_limits(self.robot)
        if np.all(up.q + shift >= lo) and np.all(up.q + shift <= hi):
            up = JointPath(up.q + shift, up.max_deviation_m, up.max_tool_tilt_rad)
        approach = self._transit(q_prev, up.q[-1], targets[0].gripper, failures)
        if approach is None:
            return None
        down = up.reversed()
        return (
            *approach,
            self.record(targets[1], down, "line", holding=False),
            self.still(targets[2], down.q[-1]),
        )

    # ------------------------------------------------------------------- paths
    def line(
        self,
        q_from: np.ndarray,
        T_goal: np.ndarray,
        waypoint: str,
        failures: list[Failure],
        *,
        holding: bool,
        check: bool = True,
    ) -> JointPath | None:
        """The straight TCP line to ``T_goal``; ``check``: contact-checked too (else the caller)."""
        try:
            path = track_line(self.robot, q_from, T_goal, options=self.options.line)
        except PathError as exc:
            failures.append(Failure(waypoint, str(exc)))
            return None
        if holding and path.max_tool_tilt_rad > self.options.max_tool_tilt_rad:
            failures.append(Failure(waypoint, _tilt_reason(path.max_tool_tilt_rad, self.options)))
            return None
        if check and not self._clear(path.q, waypoint, "the straight line", failures):
            return None
        return path

    def _clear(self, q_path: np.ndarray, waypoint: str, what: str, failures: list[Failure]) -> bool:
        """Whether ``q_path`` is contact-free; its last configuration is checked first.

        A last configuration inside the margin fails the path check anyway (the walk ends
        there), so one query refuses it instead of a walk along the whole path.
        """
        if self.world.within_margin(q_path[-1]):
            hit = q_path[-1]
        else:
            hit = self.world.first_contact_on_path(q_path)
        if hit is not None:
            failures.append(Failure(waypoint, self._contact_reason(what, hit)))
            return False
        return True

    def tilted_move(
        self, q_from: np.ndarray, T_goal: np.ndarray, waypoint: str, failures: list[Failure]
    ) -> JointPath | None:
        """The joint move to ``T_goal`` (same branch), if the tool stays down and clear.

        What a held leg falls back on when its straight TCP line cannot be tracked: the TCP
        then leaves the line, and the cable follows the TCP path the arm really runs.
        """
        result = self._ik(T_goal, q_from, local=True)
        if not result.success:
            failures.append(self._ik_failure(waypoint, T_goal, result))
            return None
        move = joint_move(q_from, unwrap_to(self.robot, result.q, q_from))
        n = max(2, int(np.ceil(move.max_joint_step_rad / _TILT_CHECK_STEP_RAD)))
        q_knots = np.linspace(*move.q, n + 1)
        tilt = max(tool_tilt_rad(self.robot.fk(q)) for q in q_knots)
        if tilt > self.options.max_tool_tilt_rad:
            failures.append(Failure(waypoint, _tilt_reason(tilt, self.options)))
            return None
        if not self._clear(q_knots, waypoint, "the joint move", failures):
            return None
        return JointPath(q_knots, float("nan"), tilt)

    def _transit(
        self, q_from: np.ndarray, q_to: np.ndarray, gripper: GripperState, failures: list[Failure]
    ) -> tuple[Waypoint, ...] | None:
        """``pre_grasp`` reached by a joint move, or through ``via`` when the direct one hits."""
        target = WaypointTarget("pre_grasp", self.robot.fk(q_to), gripper)
        direct = joint_move(q_from, q_to)
        hit = self.world.first_contact_on_path(direct.q)
        if hit is None:
            return (self.record(target, direct, "joint", holding=False),)
        if self.q_via is not None:
            q_via = unwrap_to(self.robot, self.q_via, q_from)
            legs = joint_move(q_from, q_via), joint_move(q_via, q_to)
            if all(self.world.first_contact_on_path(leg.q) is None for leg in legs):
                via = WaypointTarget("via", self.robot.fk(q_via), gripper)
                return (
                    self.record(via, legs[0], "joint", holding=False),
                    self.record(target, legs[1], "joint", holding=False),
                )
        failures.append(Failure("pre_grasp", self._contact_reason("the joint move", hit)))
        return None

    # ----------------------------------------------------------------- records
    def record(
        self, target: WaypointTarget, path: JointPath, kind: str, *, holding: bool
    ) -> Waypoint:
        """The waypoint ``target`` reached by ``path``, with its clearances measured."""
        q = path.q[-1]
        every = max(1, int(round(self.options.clearance_every_m / self.options.line.knot_step_m)))
        knots = list(range(0, len(path.q), every if kind == "line" else len(path.q)))
        knots.append(len(path.q) - 1)
        clearances = [self.world.clearance(path.q[i]).min_clearance_m for i in sorted(set(knots))]
        segment = Segment(
            kind=kind,  # type: ignore[arg-type]  # "line" or "joint"
            q_path=path.q,
            holding=holding,
            min_clearance_m=min(clearances),
            clearance_bound_m=self.world.margin_m / 2.0,
            max_deviation_m=path.max_deviation_m,
            max_tool_tilt_rad=path.max_tool_tilt_rad,
        )
        return Waypoint(target.name, q, self.robot.fk(q), clearances[-1], target.gripper, segment)

    def still(self, target: WaypointTarget, q: np.ndarray) -> Waypoint:
        """The waypoint ``target`` at ``q`` where only the gripper moves."""
        report = self.world.clearance(q)
        return Waypoint(target.name, q, self.robot.fk(q), report.min_clearance_m, target.gripper)

    # -------------------------------------------------------------------- misc
    def _ik(
        self,
        T: np.ndarray,
        q_seed: np.ndarray,
        *,
        restart_seed: int | None = None,
        local: bool = False,
    ) -> IKResult:
        """IK refusing poses within the margin; ``local``: from ``q_seed`` only (no restarts)."""
        self.ik_solves += 1
        ik = self.options.ik
        changes: dict[str, int] = {} if restart_seed is None else {"seed": restart_seed}
        if local:
            changes["max_restarts"] = 0
        if changes:
            ik = dataclasses.replace(ik, **changes)
        return solve_ik(self.robot, T, q_init=q_seed, options=ik,
                        accept=lambda q: not self.world.within_margin(q))  # fmt: skip

    def _ik_failure(self, waypoint: str, T: np.ndarray, result: IKResult) -> Failure:
        if result.rejected:
            report = self.world.clearance(result.q)
            where = f"{report.closest[0]} vs {report.closest[1]}"
            if report.self_collision:
                why = "the arm touches itself"
            elif report.min_clearance_m <= 0.0:
                why = f"in contact ({where})"
            else:
                why = (
                    f"closer than the margin {self.world.margin_m * 1e3:.1f} mm ({where}, "
                    f"{report.min_clearance_m * 1e3:.2f} mm)"
                )
            return Failure(waypoint, f"every IK solution found is rejected: {why}", result)
        return Failure(
            waypoint,
            f"unreachable: IK did not converge (best position error {result.error_pos_m * 1e3:.1f}"
            f" mm, rotation error {result.error_rot_rad:.3f} rad) for the TCP at "
            f"{np.round(T[:3, 3], 4).tolist()} m",
            result,
        )

    def _contact_reason(self, what: str, q: np.ndarray) -> str:
        """Why ``q`` (a configuration the path check refused) is refused, naming the pair."""
        world = self.world
        report = world.clearance(q)
        margin = world.margin_m * 1e3
        close = world.colliding_pairs(q, within_margin=True)
        self_close = [pair for pair in close if world.is_self_pair(pair)]
        if report.self_collision:
            return f"{what} makes the arm touch itself ({' and '.join(self_close[0])})"
        if self_close and (report.min_clearance_m > world.margin_m or not close[len(self_close) :]):
            return (
                f"{what} brings {' and '.join(self_close[0])} (the arm and itself) within the "
                f"{margin:.1f} mm safety margin"
            )
        where = f"{report.closest[0]} and {report.closest[1]}"
        if report.min_clearance_m <= 0.0:
            return f"{what} collides ({where} touch)"
        return (
            f"{what} passes {report.min_clearance_m * 1e3:.2f} mm from contact ({where}), inside "
            f"the {margin:.1f} mm safety margin"
        )


#: Joint step at which a held joint move's tool tilt is checked, and its knots are kept [rad].
_TILT_CHECK_STEP_RAD = 0.02

_GRIPPER_HIT = (
    "the gripper itself, on its straight vertical way down to this pose, is in collision with "
    "a fixture or the board or closer to it than the safety margin (whatever the arm does)"
)


def _tilt_reason(tilt_rad: float, options: MotionOptions) -> str:
    return (
        f"holding the cable, the tool would tilt {np.degrees(tilt_rad):.1f} deg from straight down "
        f"(limit {np.degrees(options.max_tool_tilt_rad):.1f} deg)"
    )


def same_branch(q_a: np.ndarray, q_b: np.ndarray) -> bool:
    """Whether two UR configurations lie on the same elbow and wrist branch.

    The elbow (joint 3) and the wrist (joint 5) bend the same way round: the signs of their
    angles agree. Moving between branches passes a singularity, which no held line can.
    """
    return bool(np.sign(q_a[2]) == np.sign(q_b[2]) and np.sign(q_a[4]) == np.sign(q_b[4]))
