"""One step done: its gripper motion made once, run by the arm when there is one, executed.

:func:`run_step` is the one place where a manipulation step (pick, place, via and hold points)
becomes cable motion, for :func:`polyroute.manipulation_plan` and the study's closed loop alike:
the simulator's modelled gripper makes the motion from the grasp (``gripper_motion``); an arm in
the loop (``robot.follow``, e.g. :class:`polyroute.robot.MotionFollower`) plans it and returns
the motion it really runs (its TCP path); the simulator executes that motion (``execute``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from polyroute.motion.carry import GripperMotion
from polyroute.motion.polyline import nearest_on_polyline


@dataclass(frozen=True, eq=False)
class StepRun:
    """What one step did.

    Attributes:
        motion: the motion the simulator executed (the arm's, when there is one).
        result: the simulator's ``SimResult``.
        robot: the arm's record of the step (e.g. ``StepMotion``), or ``None`` without an arm.
    """

    motion: GripperMotion
    result: Any
    robot: Any | None = None


def run_step(
    simulator: Any,
    name: str,
    *,
    pick_m: np.ndarray,
    grasp_tangent: np.ndarray,
    place_m: np.ndarray,
    place_tangent: np.ndarray | None = None,
    via_m: Sequence[np.ndarray] = (),
    hold_m: Sequence[np.ndarray] = (),
    robot: Any | None = None,
    push: bool = False,
) -> StepRun:
    """Make the step's motion from ``pick_m``, have ``robot`` run it, execute it on the cable.

    ``push``: ``pick_m`` is by a cable end, and that end is pushed ahead of the fingers along
    ``via_m`` to ``place_m`` (``simulator.push_motion``: :func:`polyroute.motion.push.plan_push`)
    instead of carried; an arm runs the held point's path and the same lead is pushed ahead.

    Raises:
        SimulationError: the motion cannot be made or executed.
        RobotError: the arm cannot run the motion (nothing was executed).
    """
    if push:
        points = simulator.cable_points()
        near = np.linalg.norm(points[[0, -1]] - np.asarray(pick_m, dtype=float), axis=1)
        end = "head" if near[0] <= near[1] else "tail"
        motion = simulator.push_motion(end, place_m, via_m=via_m)
    else:
        motion = simulator.gripper_motion(
            pick_m, place_m, pick_m=pick_m, place_tangent=place_tangent, via_m=via_m
        )
    record = None
    if robot is not None:
        planned = motion
        record, motion = robot.follow(name, motion, grasp_tangent=grasp_tangent)
        if planned.lead_m > 0:  # the arm holds the same stub and pushes it along its own way
            motion = replace(motion, lead_m=planned.lead_m, ahead_m=planned.ahead_m)
    return StepRun(motion, simulator.execute(motion, hold_m=hold_m), record)


def cable_tangent(points_m: np.ndarray, near_m: np.ndarray) -> np.ndarray:
    """(3,) unit direction of the cable polyline's segment nearest ``near_m``."""
    points = np.asarray(points_m, dtype=float)
    k, *_ = nearest_on_polyline(points, np.asarray(near_m, dtype=float))
    step = points[k + 1] - points[k]
    return step / max(float(np.linalg.norm(step)), 1e-12)
