"""Continuous joint paths: straight Cartesian TCP lines by seeded differential IK, joint moves.

A line is tracked from a known configuration: the TCP target moves along the straight segment
(position linear, rotation along the geodesic) in knots at most ``knot_step_m`` / ``knot_step_rad``
apart; each knot is solved by damped least squares seeded from the previous knot, with joints
clamped to the hardware limits and never wrapped, so the path stays on one IK branch. A knot
whose joint step exceeds ``max_knot_joint_step_rad`` (a branch change or a singularity) ends the
line with an error. Between knots the TCP deviation from the line is measured at the midpoint of
the joint interpolation; a midpoint off by more than ``max_deviation_m`` gets a knot of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polyroute.backends import import_pinocchio
from polyroute.robot.errors import PathError
from polyroute.robot.model import RobotModel


@dataclass(frozen=True)
class LineOptions:
    """Settings of :func:`track_line`.

    Attributes:
        knot_step_m: largest TCP translation between knots [m].
        knot_step_rad: largest TCP rotation between knots [rad].
        max_deviation_m: largest TCP distance from the line at a knot or a knot midpoint [m].
        max_knot_joint_step_rad: largest joint change between consecutive knots [rad].
        tol_pos_m: IK position tolerance at a knot [m].
        tol_rot_rad: IK rotation tolerance at a knot [rad].
        max_iterations: IK iterations per knot.
    """

    knot_step_m: float = 0.002
    knot_step_rad: float = 0.02
    max_deviation_m: float = 0.002
    max_knot_joint_step_rad: float = 0.1
    tol_pos_m: float = 1e-5
    tol_rot_rad: float = 1e-4
    max_iterations: int = 30


@dataclass(frozen=True)
class JointPath:
    """A joint path: knots joined by straight joint-space moves.

    Attributes:
        q: (N, nq) knots, first to last [rad].
        max_deviation_m: largest TCP distance from the straight line measured at the knots and
            the knot midpoints [m] (``nan`` for a joint move, which follows no line).
        max_tool_tilt_rad: largest angle between tool z and world -z at the knots [rad].
    """

    q: np.ndarray
    max_deviation_m: float
    max_tool_tilt_rad: float

    def reversed(self) -> JointPath:
        """The same path run backwards."""
        return JointPath(self.q[::-1].copy(), self.max_deviation_m, self.max_tool_tilt_rad)

    @property
    def max_joint_step_rad(self) -> float:
        """Largest joint change between consecutive knots [rad]."""
        return float(np.max(np.abs(np.diff(self.q, axis=0)))) if len(self.q) > 1 else 0.0


def tool_tilt_rad(T_world_tcp: np.ndarray) -> float:
    """Angle between the tool z axis and world -z [rad] (0: pointing straight down)."""
    return float(np.arccos(np.clip(-T_world_tcp[2, 2], -1.0, 1.0)))


def hardware_limits(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """The URDF joint limits (wider than the planning limits ``q_lower``/``q_upper``) [rad]."""
    lo = np.array(robot.model.lowerPositionLimit, dtype=float)
    hi = np.array(robot.model.upperPositionLimit, dtype=float)
    return lo, hi


def unwrap_to(robot: RobotModel, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """``q`` with each joint shifted by whole turns to lie nearest ``q_ref`` (hardware limits).

    The pose is unchanged (revolute joints); a joint is left where it is when the nearer turn is
    outside its limits.
    """
    lo, hi = hardware_limits(robot)
    q = np.asarray(q, dtype=float)
    near = q_ref + np.mod(q - q_ref + np.pi, 2.0 * np.pi) - np.pi
    ok = (near >= lo - 1e-12) & (near <= hi + 1e-12)
    return np.where(ok, near, q)


def joint_move(q_from: np.ndarray, q_to: np.ndarray) -> JointPath:
    """The straight joint-space move between two configurations (two knots)."""
    return JointPath(np.array([q_from, q_to], dtype=float), float("nan"), float("nan"))


def track_line(
    robot: RobotModel,
    q_start: np.ndarray,
    T_world_goal: np.ndarray,
    *,
    options: LineOptions | None = None,
) -> JointPath:
    """Follow the straight TCP line from ``fk(q_start)`` to ``T_world_goal``.

    Raises:
        PathError: a knot does not converge, leaves the hardware limits or needs a joint step
            above ``max_knot_joint_step_rad``; the message gives the fraction of the line done.
    """
    pin = import_pinocchio()
    opts = options or LineOptions()
    T0 = robot.T_base_world @ robot.fk(q_start)
    T1 = robot.T_base_world @ np.asarray(T_world_goal, dtype=float)
    p0, p1 = T0[:3, 3], T1[:3, 3]
    R0 = T0[:3, :3]
    w = pin.log3(R0.T @ T1[:3, :3])
    length = float(np.linalg.norm(p1 - p0))
    n = max(
        1,
        int(np.ceil(length / opts.knot_step_m)),
        int(np.ceil(np.linalg.norm(w) / opts.knot_step_rad)),
    )

    def pose(s: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = R0 @ pin.exp3(s * w)
        T[:3, 3] = p0 + s * (p1 - p0)
        return T

    def deviation(q: np.ndarray) -> float:
        p = (robot.T_base_world @ robot.fk(q))[:3, 3]
        if length < 1e-12:
            return float(np.linalg.norm(p - p0))
        u = (p1 - p0) / length
        s = np.clip((p - p0) @ u, 0.0, length)
        return float(np.linalg.norm(p - (p0 + s * u)))

    knots = [np.asarray(q_start, dtype=float)]
    worst = 0.0
    s_prev = 0.0
    pending = [k / n for k in range(1, n + 1)]
    while pending:
        s = pending.pop(0)
        q = _solve_knot(pin, robot, pose(s), knots[-1], opts)
        if q is None:
            raise PathError(
                f"unreachable along the TCP line: IK does not converge after {s_prev:.0%} of it"
            )
        step = float(np.max(np.abs(q - knots[-1])))
        if step > opts.max_knot_joint_step_rad:
            raise PathError(
                f"the TCP line stops at {s_prev:.0%}: a joint would move {step:.3f} rad between "
                f"knots (limit {opts.max_knot_joint_step_rad} rad; a branch change or singularity)"
            )
        mid = deviation(0.5 * (q + knots[-1]))
        if mid > opts.max_deviation_m and s - s_prev > 1e-4:
            pending.insert(0, s)
            pending.insert(0, 0.5 * (s + s_prev))
            continue
        worst = max(worst, mid, deviation(q))
        knots.append(q)
        s_prev = s
    qs = np.array(knots)
    tilt = max(tool_tilt_rad(robot.fk(q)) for q in qs)
    return JointPath(qs, worst, tilt)


def _solve_knot(
    pin: object, robot: RobotModel, T_base_target: np.ndarray, seed: np.ndarray, opts: LineOptions
) -> np.ndarray | None:
    """Damped least squares from ``seed``, clamped to the hardware limits, never wrapped."""
    model, data = robot.model, robot.data
    lo, hi = hardware_limits(robot)
    fid = robot.tcp_frame_id
    target = pin.SE3(T_base_target)
    q = seed.copy()
    for _ in range(opts.max_iterations):
        pin.computeJointJacobians(model, data, q)
        current = pin.updateFramePlacement(model, data, fid)
        T_err = current.actInv(target)
        err = pin.log6(T_err).vector
        if (
            np.linalg.norm(T_err.translation) <= opts.tol_pos_m
            and np.linalg.norm(err[3:]) <= opts.tol_rot_rad
        ):
            return q
        J = pin.Jlog6(T_err.inverse()) @ pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        dq = J.T @ np.linalg.solve(J @ J.T + (1e-8 + 1e-3 * float(err @ err)) * np.eye(6), err)
        q_new = np.clip(q + dq, lo, hi)
        if np.any(q + dq < lo) or np.any(q + dq > hi):
            return None  # the line runs into a joint limit
        q = q_new
    return None
