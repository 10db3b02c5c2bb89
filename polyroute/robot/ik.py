"""Inverse kinematics: damped least squares on SE(3) with restarts.

Build, then solve, then return a record (pink's split): :func:`build_ik` freezes the target, the
seed and the options into an :class:`IKProblem`; :func:`solve_ik` runs the solver and returns an
:class:`IKResult`.

The error is ``e = log6(T_tcp^-1 T_target)`` in the TCP frame. Its Jacobian is
``J_e = Jlog6(T_tcp^-1 T_target)^-1-corrected``, i.e. ``Jlog6(T_target^-1 T_tcp) @ J_local``
(pinocchio's recipe), and each iteration takes the damped step
``dq = J_e^T (J_e J_e^T + lambda I)^-1 e`` with the adaptive damping
``lambda = damping + damping_gain * |e|^2`` (large far from the target, vanishing near it), then
projects ``q`` back into the joint limits. A start that stalls is restarted from the next seed:
the caller's ``q_init``, the robot's home configuration, then seeded random configurations.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from polyroute.backends import import_pinocchio
from polyroute.robot.errors import IKError, NoSolutionFound
from polyroute.robot.model import RobotModel


@dataclass(frozen=True)
class IKOptions:
    """Solver settings.

    Attributes:
        frame: the frame to place at the target.
        tol_pos_m: position tolerance [m].
        tol_rot_rad: rotation tolerance [rad].
        max_iterations: iterations per start.
        max_restarts: extra starts after the first one.
        damping: constant part of the damping (keeps singular steps bounded).
        damping_gain: damping added per squared unit of error.
        max_step_rad: largest joint step per iteration (infinity norm) [rad].
        stall_ratio: a start is abandoned when the error shrinks by less than this factor over
            ``stall_window`` iterations.
        stall_window: iterations over which progress is judged.
        seed: seed of the random restarts (the solver is deterministic).
    """

    frame: str = "tcp"
    tol_pos_m: float = 1e-5
    tol_rot_rad: float = 1e-4
    max_iterations: int = 100
    max_restarts: int = 10
    damping: float = 1e-6
    damping_gain: float = 1e-2
    max_step_rad: float = 0.5
    stall_ratio: float = 0.98
    stall_window: int = 15
    seed: int = 0

    def __post_init__(self) -> None:
        if min(self.tol_pos_m, self.tol_rot_rad, self.max_step_rad) <= 0:
            raise IKError(f"IK tolerances and max_step_rad must be positive, got {self}")
        if self.max_iterations < 1 or self.max_restarts < 0:
            raise IKError(f"max_iterations >= 1 and max_restarts >= 0 required, got {self}")


@dataclass(frozen=True)
class IKProblem:
    """A frozen IK request.

    Attributes:
        T_world_target: 4x4 target pose of ``options.frame`` in the world.
        q_init: first seed [rad], or ``None`` for the robot's home configuration.
        options: solver settings.
    """

    T_world_target: np.ndarray
    q_init: np.ndarray | None
    options: IKOptions


@dataclass(frozen=True)
class IKResult:
    """What one solve returned.

    Attributes:
        q: the best configuration found, inside the joint limits [rad].
        converged: position and rotation errors are within tolerance.
        iterations: iterations summed over all starts.
        error_pos_m: remaining position error [m].
        error_rot_rad: remaining rotation error [rad].
        solve_time_s: wall-clock time of the solve [s].
        restarts: starts after the first one that were needed.
        rejected: the pose was reached but the caller's ``accept`` test refused ``q`` (for
            example: in collision); such a result is not a success.
    """

    q: np.ndarray
    converged: bool
    iterations: int
    error_pos_m: float
    error_rot_rad: float
    solve_time_s: float
    restarts: int
    rejected: bool = False

    @property
    def success(self) -> bool:
        """Converged and accepted."""
        return self.converged and not self.rejected


def build_ik(
    robot: RobotModel,
    T_world_target: np.ndarray,
    *,
    q_init: np.ndarray | None = None,
    options: IKOptions | None = None,
) -> IKProblem:
    """Check and freeze an IK request.

    Raises:
        IKError: the target is not a 4x4 rigid transform or ``q_init`` has the wrong shape.
        FrameNotFoundError: ``options.frame`` is not a frame of the robot.
    """
    options = options or IKOptions()
    T = np.asarray(T_world_target, dtype=float)
    if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
        raise IKError(f"the IK target must be a 4x4 rigid transform, got\n{T}")
    robot.frame_id(options.frame)
    q0 = None if q_init is None else robot.check_q(q_init)
    return IKProblem(T_world_target=T, q_init=q0, options=options)


def solve_ik(
    robot: RobotModel,
    T_world_tcp: np.ndarray,
    *,
    q_init: np.ndarray | None = None,
    options: IKOptions | None = None,
    strict: bool = False,
    accept: Callable[[np.ndarray], bool] | None = None,
) -> IKResult:
    """Find joint values that put ``options.frame`` (the TCP) at ``T_world_tcp``.

    Args:
        robot: the robot model.
        T_world_tcp: 4x4 target pose in the world.
        q_init: first seed; seeding from the previous waypoint keeps the arm on one branch.
        options: solver settings.
        strict: raise :class:`NoSolutionFound` instead of returning an unconverged result.
        accept: extra test of a converged ``q`` (e.g. collision-free); a start whose solution
            fails it counts as failed and the next start is tried.

    Returns:
        The result of the first start that converged (and passed ``accept``), else the best
        attempt with ``success`` false.
    """
    return solve_problem(
        robot,
        build_ik(robot, T_world_tcp, q_init=q_init, options=options),
        strict=strict,
        accept=accept,
    )


def solve_problem(
    robot: RobotModel,
    problem: IKProblem,
    *,
    strict: bool = False,
    accept: Callable[[np.ndarray], bool] | None = None,
) -> IKResult:
    """Solve a problem made by :func:`build_ik` (see :func:`solve_ik`)."""
    pin = import_pinocchio()
    opts = problem.options
    t0 = time.perf_counter()
    target = pin.SE3(robot.T_base_world @ problem.T_world_target)
    fid = robot.frame_id(opts.frame)
    rng = np.random.default_rng(opts.seed)
    first = robot.q_home if problem.q_init is None else problem.q_init
    attempts: list[IKResult] = []
    iterations = 0
    for start in range(opts.max_restarts + 1):
        if start == 0:
            seed = first
        elif start == 1 and problem.q_init is not None:
            seed = robot.q_home
        else:
            seed = rng.uniform(robot.q_lower, robot.q_upper)
        q, n, err_p, err_r = _descend(pin, robot, fid, target, seed, opts)
        iterations += n
        ok = err_p <= opts.tol_pos_m and err_r <= opts.tol_rot_rad
        rejected = ok and accept is not None and not accept(q)
        elapsed = time.perf_counter() - t0
        attempts.append(IKResult(q, ok, iterations, err_p, err_r, elapsed, start, rejected))
        if ok and not rejected:
            return attempts[-1]
    # best attempt: a reached-but-rejected pose first, then the smallest pose error
    best = min(attempts, key=lambda r: (not r.converged, r.error_pos_m + 0.1 * r.error_rot_rad))
    result = dataclasses.replace(
        best,
        iterations=iterations,
        solve_time_s=time.perf_counter() - t0,
        restarts=opts.max_restarts,
    )
    if strict:
        raise NoSolutionFound(problem, [*attempts[:-1], result] if attempts else [result])
    return result


def _descend(
    pin: object, robot: RobotModel, fid: int, target: object, seed: np.ndarray, opts: IKOptions
) -> tuple[np.ndarray, int, float, float]:
    """One damped-least-squares descent from ``seed``: ``(q, iterations, err_pos, err_rot)``."""
    model, data = robot.model, robot.data
    lower, upper = robot.q_lower, robot.q_upper
    wraps = (upper - lower) >= 2.0 * np.pi - 1e-9  # a full turn of range: wrap, do not clamp
    q = _project(np.asarray(seed, dtype=float), lower, upper, wraps)
    eye6 = np.eye(6)
    history: list[float] = []
    err_p = err_r = np.inf
    for it in range(opts.max_iterations + 1):
        pin.computeJointJacobians(model, data, q)  # forward kinematics and joint Jacobians
        current = pin.updateFramePlacement(model, data, fid)
        T_cur_tgt = current.actInv(target)
        err = pin.log6(T_cur_tgt).vector
        err_p = float(np.linalg.norm(T_cur_tgt.translation))
        err_r = float(np.linalg.norm(err[3:]))
        if (err_p <= opts.tol_pos_m and err_r <= opts.tol_rot_rad) or it == opts.max_iterations:
            return q, it, err_p, err_r
        size = float(err @ err)
        history.append(size)
        if len(history) > opts.stall_window:
            if history[-1] > opts.stall_ratio * history[-1 - opts.stall_window]:
                return q, it, err_p, err_r
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        J_err = pin.Jlog6(T_cur_tgt.inverse()) @ J
        damping = opts.damping + opts.damping_gain * size
        dq = J_err.T @ np.linalg.solve(J_err @ J_err.T + damping * eye6, err)
        step = float(np.max(np.abs(dq)))
        if step > opts.max_step_rad:
            dq *= opts.max_step_rad / step
        q = _project(q + dq, lower, upper, wraps)
    return q, opts.max_iterations, err_p, err_r


def _project(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, wraps: np.ndarray) -> np.ndarray:
    """Bring ``q`` into the limits: wrap joints whose range spans a full turn, clamp others."""
    wrapped = np.where(wraps, lower + np.mod(q - lower, 2.0 * np.pi), q)
    return np.clip(wrapped, lower, upper)
