"""Errors of the robot stage, all subclasses of :class:`polyroute.errors.RobotError`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from polyroute.errors import NotFoundError, RobotError

if TYPE_CHECKING:
    from polyroute.robot.ik import IKProblem, IKResult


class FrameNotFoundError(NotFoundError, RobotError):
    """A frame name is unknown to the robot model; the message lists the valid frame names."""


class IKError(RobotError):
    """Inverse kinematics failed or was asked something malformed."""


class NoSolutionFound(IKError):
    """No restart of the IK solver reached the target within tolerance.

    Attributes:
        problem: the IK problem that was solved.
        results: one result per restart, in the order they were tried.
        best: the result with the smallest pose error.
    """

    def __init__(self, problem: IKProblem, results: Sequence[IKResult]) -> None:
        self.problem = problem
        self.results = tuple(results)
        self.best = min(self.results, key=lambda r: (r.error_pos_m, r.error_rot_rad))
        super().__init__(
            f"inverse kinematics found no solution after {len(self.results)} start(s); best "
            f"attempt: position error {self.best.error_pos_m * 1e3:.2f} mm, rotation error "
            f"{self.best.error_rot_rad:.4f} rad (tolerances "
            f"{problem.options.tol_pos_m * 1e3:.3f} mm, {problem.options.tol_rot_rad:.1e} rad); "
            f"the target may be out of reach or outside the joint limits"
        )


class PathError(RobotError):
    """A straight TCP line or a joint path cannot be followed (IK, limits, branch change)."""


class MotionPlanningError(RobotError):
    """A waypoint of a manipulation step cannot be reached, or only in collision.

    Attributes:
        step: name of the manipulation step.
        waypoint: name of the waypoint (``pre_grasp``, ``grasp``, ...).
        reason: why it failed, in words.
        best: the best IK attempt for that waypoint (``None`` when IK was not the problem).
    """

    def __init__(self, step: str, waypoint: str, reason: str, best: IKResult | None) -> None:
        self.step = step
        self.waypoint = waypoint
        self.reason = reason
        self.best = best
        super().__init__(f"step {step!r}, waypoint {waypoint!r}: {reason}")
