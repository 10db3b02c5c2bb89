"""Timed joint trajectories: each step's knots, run within the arm's joint speed and acceleration.

A :class:`~polyroute.robot.records.Segment` is a chain of knots joined by straight joint moves,
and the collision check proved those moves. The arm has to keep to that path (the cable follows
the gripper), so the timing is a path parameterisation, not a new interpolation: toppra
(TOPP-RA, reachability analysis) finds the fastest speed along a given geometric path within
per-joint velocity and acceleration limits. ruckig, the other candidate, plans jerk-limited
motions through waypoints and leaves the path between them, so it is not used.

The geometric path of a piece of knots is the cubic spline through them in chord length (joint
arc length, [rad]): it passes through every knot, in order, and is straight where the knots
are collinear. A spline that strays more than ``max_path_deviation_rad`` from the straight moves
between two knots is split at a knot, where the arm stops; pieces also end at rest where the
gripper closes or opens, and at the ends. Each piece is stretched in time, if need be, so that
its samples keep every limit and it lasts a whole number of control periods.

The pieces, their splines, toppra's parameterisation and the sampling are in
:mod:`polyroute.robot.timing_pieces`. toppra is imported here only, inside the functions that
use it (``import polyroute`` does not load it); a missing toppra raises
:class:`~polyroute.errors.BackendMissingError`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from polyroute.backends import _load
from polyroute.errors import RobotError
from polyroute.robot.model import UR3_URDF, RobotModel
from polyroute.robot.records import RobotPlan, StepMotion, TimedTrajectory
from polyroute.robot.timing_pieces import Piece, assemble, rest_pieces, split_deviating

#: UR3 datasheet joint speeds: base, shoulder, elbow 180 deg/s, the three wrists 360 deg/s
#: [rad/s]. The URDF's ``velocity`` limits (2.16, 2.16, 3.15, 3.2, 3.2, 3.2) are used where
#: lower; the elbow's 3.15 is 0.3 % above the datasheet's pi.
UR3_DATASHEET_SPEED_RAD_S = (math.pi, math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
#: Joint acceleration when none is given: the default of URScript's ``movej`` (``a=1.4``,
#: about 80 deg/s^2, also PolyScope's default joint acceleration) [rad/s^2]. URDFs carry none.
UR_DEFAULT_JOINT_ACCEL_RAD_S2 = 1.4


@dataclass(frozen=True, kw_only=True)
class TimingOptions:
    """Settings of :func:`time_path` and :func:`time_plan`.

    Attributes:
        max_joint_speed_rad_s: per-joint speed limits (one value for all joints, or one per
            joint) [rad/s]; ``None``: the robot model's URDF limits (for the UR3 also no more
            than :data:`UR3_DATASHEET_SPEED_RAD_S`).
        max_joint_accel_rad_s2: per-joint acceleration limits (one value, or one per joint)
            [rad/s^2]; default :data:`UR_DEFAULT_JOINT_ACCEL_RAD_S2`.
        velocity_scale: factor in (0, 1] applied to the speed limits.
        control_period_s: sample period of the trajectory, the controller's cycle (a CB3 UR
            controller runs at 125 Hz) [s].
        max_path_deviation_rad: largest distance (Euclidean, in joint space) of the timed
            path from the straight moves between knots; 1e-4 rad moves no gripper point more
            than 0.12 mm (1e-4 times the norm of the fingers' motion radii, ``docs/robot.md``)
            [rad].
        grid_step_rad: largest spacing, in joint arc length, of toppra's grid [rad].
    """

    max_joint_speed_rad_s: float | tuple[float, ...] | None = None
    max_joint_accel_rad_s2: float | tuple[float, ...] = UR_DEFAULT_JOINT_ACCEL_RAD_S2
    velocity_scale: float = 1.0
    control_period_s: float = 0.008
    max_path_deviation_rad: float = 1e-4
    grid_step_rad: float = 0.01

    def __post_init__(self) -> None:
        for name in ("max_joint_speed_rad_s", "max_joint_accel_rad_s2"):
            value = getattr(self, name)
            if value is None:
                continue
            values = np.atleast_1d(np.asarray(value, dtype=float))
            if (
                values.ndim != 1
                or values.size == 0
                or not np.all(np.isfinite(values) & (values > 0))
            ):
                raise RobotError(
                    f"{name} must be a positive finite number or a sequence of them (one per "
                    f"joint), got {value!r}"
                )
            normal = float(values[0]) if np.ndim(value) == 0 else tuple(values.tolist())
            object.__setattr__(self, name, normal)
        scalars = (self.control_period_s, self.max_path_deviation_rad, self.grid_step_rad)
        if not (0.0 < self.velocity_scale <= 1.0) or not all(
            math.isfinite(v) and v > 0.0 for v in scalars
        ):
            raise RobotError(
                "velocity_scale must be in (0, 1] and control_period_s, max_path_deviation_rad "
                f"and grid_step_rad positive and finite, got {self}"
            )


def import_toppra() -> ModuleType:
    """Import toppra (and its ``algorithm`` and ``constraint`` modules).

    Raises:
        BackendMissingError: toppra is not installed; the message says how to install it.
    """
    toppra = _load("toppra")
    _load("toppra.algorithm")
    _load("toppra.constraint")
    return toppra


def joint_limits(
    robot: RobotModel | None, options: TimingOptions, nq: int
) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint speed [rad/s] (``velocity_scale`` applied) and acceleration [rad/s^2] limits.

    Raises:
        RobotError: no speed limit is known (no robot and none in ``options``, or a URDF
            without one), or a limit has the wrong number of entries.
    """
    if options.max_joint_speed_rad_s is not None:
        speed = _per_joint(options.max_joint_speed_rad_s, nq, "max_joint_speed_rad_s")
    elif robot is not None:
        speed = np.array(robot.model.velocityLimit, dtype=float)
        if Path(robot.urdf_path).name == Path(UR3_URDF).name:
            speed = np.minimum(speed, UR3_DATASHEET_SPEED_RAD_S)
        if speed.shape != (nq,) or not np.all(np.isfinite(speed) & (speed > 0)):
            raise RobotError(
                f"the URDF {robot.urdf_path} gives no usable joint speed limits ({speed}); pass "
                "TimingOptions(max_joint_speed_rad_s=...) with positive values [rad/s]"
            )
    else:
        raise RobotError(
            "no joint speed limits: pass a robot model or "
            "TimingOptions(max_joint_speed_rad_s=...) [rad/s]"
        )
    accel = _per_joint(options.max_joint_accel_rad_s2, nq, "max_joint_accel_rad_s2")
    return speed * options.velocity_scale, accel


def _per_joint(value: float | tuple[float, ...], nq: int, name: str) -> np.ndarray:
    values = np.asarray(value, dtype=float)
    if values.ndim == 0:
        return np.full(nq, float(values))
    if values.shape != (nq,):
        raise RobotError(f"{name} must have one value or {nq} (one per joint), got {value!r}")
    return values


def time_path(
    q_path: np.ndarray,
    robot: RobotModel | None = None,
    options: TimingOptions | None = None,
    *,
    rest_at: Sequence[int] = (),
) -> TimedTrajectory:
    """Time a chain of joint knots from rest to rest, within the joint speed and acceleration.

    Args:
        q_path: (N, nq) knots joined by straight joint moves [rad].
        robot: the arm whose URDF gives the speed limits (not needed when ``options`` has them).
        options: limits and settings.
        rest_at: indices of knots where the arm must stand still (a gripper acts there).

    Returns:
        The trajectory sampled every ``control_period_s``; it passes through every knot in
        order (``knot_t_s``), starts and ends at rest.

    Raises:
        RobotError: malformed knots, limits or rest indices, or toppra found no
            parameterisation.
        BackendMissingError: toppra is not installed.
    """
    options = options or TimingOptions()
    q = np.asarray(q_path, dtype=float)
    nq = _joint_count(q, robot, options)
    if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != nq or nq < 1:
        raise RobotError(
            f"q_path must be an (N, {nq if nq > 0 else 'nq'}) array of joint knots [rad] with "
            f"N >= 1, got shape {q.shape}"
        )
    bad = np.flatnonzero(~np.all(np.isfinite(q), axis=1))
    if bad.size:
        raise RobotError(f"q_path must be finite; knot {int(bad[0])} is {q[bad[0]].tolist()}")
    rests = sorted({int(i) for i in rest_at})
    if rests and (rests[0] < 0 or rests[-1] >= len(q)):
        raise RobotError(f"rest_at must be knot indices in [0, {len(q) - 1}], got {list(rest_at)}")
    speed, accel = joint_limits(robot, options, nq)
    ta = import_toppra()
    parts = [Piece.fit(ta, q, a, b) for a, b in rest_pieces(q, rests)]
    return assemble(ta, q, split_deviating(ta, q, parts, options), speed, accel, options)


def _joint_count(q: np.ndarray, robot: RobotModel | None, options: TimingOptions) -> int:
    """The robot's joints, else the knots' width, else the length of a per-joint limit."""
    if robot is not None or q.ndim == 2:
        return robot.nq if robot is not None else q.shape[1]
    limits = (options.max_joint_speed_rad_s, options.max_joint_accel_rad_s2)
    return next((len(v) for v in limits if isinstance(v, tuple)), -1)


def time_step(
    motion: StepMotion, robot: RobotModel | None = None, options: TimingOptions | None = None
) -> TimedTrajectory:
    """Time one step's knots from where it starts to its last waypoint, at rest at close/open."""
    knots, _, rests = step_knots(motion)
    return time_path(knots, robot, options, rest_at=rests)


def time_plan(
    plan: RobotPlan, robot: RobotModel | None = None, options: TimingOptions | None = None
) -> RobotPlan:
    """A copy of ``plan`` with every step's :attr:`~StepMotion.trajectory` timed.

    Each step runs from rest to rest (the cable is perceived again between steps), so
    ``plan.duration_s`` is the sum of the steps' durations.
    """
    options = options or TimingOptions()
    steps = tuple(
        dataclasses.replace(m, trajectory=time_step(m, robot, options)) for m in plan.steps
    )
    return dataclasses.replace(plan, steps=steps)


def step_knots(motion: StepMotion) -> tuple[np.ndarray, tuple[int, ...], tuple[int, ...]]:
    """A step's knots in order, the knot index each waypoint ends at, and the rest knots.

    The rest knots are those of the waypoints without a segment (``close``, ``open``: only the
    gripper moves), which repeat the previous knot.
    """
    rows: list[np.ndarray] = []
    ends: list[int] = []
    rests: list[int] = []
    for w in motion.waypoints:
        seg = w.segment
        if not rows:
            rows.append(np.asarray(seg.q_path[0] if seg is not None else w.q, dtype=float))
        if seg is None:
            rows.append(np.asarray(w.q, dtype=float))
            rests.append(len(rows) - 1)
        else:
            rows.extend(np.asarray(seg.q_path[1:], dtype=float))
        ends.append(len(rows) - 1)
    if not rows:
        raise RobotError(f"step {motion.step_name!r} has no waypoints to time")
    return np.vstack(rows), tuple(ends), tuple(rests)


def waypoint_times_s(motion: StepMotion) -> tuple[float, ...]:
    """When each waypoint of a timed step is reached, from the step's start [s].

    Raises:
        RobotError: the step has no trajectory (see :func:`time_plan`).
    """
    if motion.trajectory is None:
        raise RobotError(f"step {motion.step_name!r} is not timed; call time_plan first")
    _, ends, _ = step_knots(motion)
    return tuple(float(motion.trajectory.knot_t_s[i]) for i in ends)
