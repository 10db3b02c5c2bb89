"""The cable-simulator interface: what the study loop needs from a physics engine.

A simulator holds one cable lying on the board among the fixtures. :meth:`CableSimulator.reset`
lays it along given points and lets it settle, :meth:`CableSimulator.execute` grasps it at the
point nearest a gripper motion's first knot, carries that point along the motion (a
:class:`~polyroute.motion.GripperMotion`: the modelled gripper's, or the robot's own TCP path),
releases it and lets the cable settle; :meth:`CableSimulator.pick_and_place` does the same with
the modelled gripper's motion from a pick point; :meth:`CableSimulator.cable_points` is what the
encoder reads. Another engine plugs in by
implementing this protocol.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from polyroute.errors import PolyrouteError
from polyroute.motion.carry import CarryOptions, GripperMotion, plan_carry
from polyroute.motion.footprints import Footprints
from polyroute.motion.push import plan_push


class SimulationError(PolyrouteError):
    """The simulator cannot do what was asked, or the simulation became unstable."""


@dataclass(frozen=True)
class CableParams:
    """Physical model of the cable: a chain of capsules joined by ball joints.

    Attributes:
        segments: number of capsules (the chain has ``segments + 1`` points).
        radius_m: capsule radius [m]; ``None`` takes the scene's ``cable_radius_m``.
        density_kg_m3: density of the capsules [kg/m^3] (1500: a PVC-jacketed copper wire).
        bend_stiffness_nm2: bending stiffness ``EI`` of the cable [N m^2]; each ball joint gets
            the spring ``EI / segment length`` toward straight [N m/rad].
        damping_nms_rad: damping of each ball joint [N m s/rad].
        friction: sliding friction coefficient against the board and the fixtures.
    """

    segments: int = 24
    radius_m: float | None = None
    density_kg_m3: float = 1500.0
    bend_stiffness_nm2: float = 3e-5
    damping_nms_rad: float = 5e-4
    friction: float = 0.8


@dataclass(frozen=True)
class SimOptions:
    """Integration, gripper-motion and settling options.

    Attributes:
        timestep_s: integration step [s].
        solver_iterations: constraint-solver iterations per step.
        gripper_speed_m_s: speed of the gripper along its trajectory [m/s].
        clearance_m: height kept above the tallest fixture near the transfer path [m].
        min_lift_m: smallest lift above the pick point [m].
        grasp_timeconst_s: time constant of the grasp weld, ten times the contacts' (``None``:
            two steps, as stiff as the step allows): a soft, force-limited grasp that lets the
            grasped capsule lag behind the gripper rather than press into a fixture [s].
        grasp_torquescale: weight of the orientation part of the grasp weld (1: the gripper
            holds the segment's orientation as firmly as its position; small: the segment may
            turn in the fingers and follow its neighbours, as a cable in a two-finger grasp).
        dwell_s: time the gripper holds still at each waypoint, letting the grasped segment
            catch up with it [s].
        hold_max_s: longest time the gripper holds the cable still at the place point, waiting
            for the rest of it to stop moving, before it lets go [s].
        place_lift_m: height of the released segment's centre above the cable's resting height
            (the drop) [m].
        settle_min_s: shortest settling time after a release or a reset [s].
        settle_max_s: longest settling time; the cable is said to be at rest earlier when every
            segment moves slower than ``rest_speed_m_s`` [s].
        rest_speed_m_s: speed under which the cable counts as at rest [m/s].
        max_length_change: largest relative change of the chain length before the simulation
            counts as unstable.
        finger_reach_m: horizontal reach of the modelled gripper's fingers from the held point
            (see :class:`~polyroute.motion.CarryOptions`) [m]; 0 models a point gripper, whose
            motions may carry the cable where no fingers fit.
    """

    timestep_s: float = 0.002
    solver_iterations: int = 10
    gripper_speed_m_s: float = 0.3
    clearance_m: float = 0.015
    min_lift_m: float = 0.02
    grasp_torquescale: float = 1.0
    grasp_timeconst_s: float | None = 0.02
    dwell_s: float = 0.05
    hold_max_s: float = 0.5
    place_lift_m: float = 0.001
    settle_min_s: float = 0.1
    settle_max_s: float = 1.0
    rest_speed_m_s: float = 0.005
    max_length_change: float = 0.05
    finger_reach_m: float = CarryOptions.finger_reach_m

    @property
    def carry(self) -> CarryOptions:
        """The modelled gripper's lift heights (see :func:`polyroute.motion.plan_carry`)."""
        return CarryOptions(
            clearance_m=self.clearance_m,
            min_lift_m=self.min_lift_m,
            place_lift_m=self.place_lift_m,
            finger_reach_m=self.finger_reach_m,
        )


@dataclass(frozen=True)
class SimResult:
    """What one simulator call did.

    Attributes:
        sim_time_s: simulated time the call took [s].
        wall_time_s: wall-clock time the call took [s].
        at_rest: the cable was at rest when the call returned.
        max_speed_m_s: fastest segment speed at the end [m/s].
        picked_segment: index of the grasped segment (``None`` for a reset or a settle).
        pick_error_m: distance from the pick point to the grasped segment's axis [m].
        place_error_m: distance from the grasped point of the segment to the place point at
            the moment of release [m].
    """

    sim_time_s: float
    wall_time_s: float
    at_rest: bool
    max_speed_m_s: float
    picked_segment: int | None = None
    pick_error_m: float | None = None
    place_error_m: float | None = None


@runtime_checkable
class CableSimulator(Protocol):
    """A physics engine simulating one cable on a work cell."""

    @property
    def cable(self) -> CableParams:
        """The cable model in use (radius resolved)."""
        ...

    @property
    def length_m(self) -> float:
        """Rest length of the current cable [m]."""
        ...

    def reset(self, points_m: np.ndarray, *, settle: bool = True) -> SimResult:
        """Lay a cable of the polyline's length along ``points_m`` (world, [m]) and settle it."""
        ...

    def pick_and_place(
        self,
        pick_m: np.ndarray,
        place_m: np.ndarray,
        *,
        place_tangent: np.ndarray | None = None,
        hold_m: Sequence[np.ndarray] = (),
        via_m: Sequence[np.ndarray] = (),
    ) -> SimResult:
        """Grasp at ``pick_m``, carry the grasped point to ``place_m``, release, settle.

        Args:
            pick_m: (3,) world point on or near the cable [m]; the gripper grasps the nearest
                segment at the point of its axis nearest ``pick_m``.
            place_m: (3,) world point where the grasped point is put down [m].
            place_tangent: (3,) direction the grasped segment should lie along at the place
                point, or ``None`` to keep its heading.
            hold_m: world points where helper grippers hold the cable still during the move
                (the step's fixed points); engines may cap their number and skip holds the
                move cannot respect.
            via_m: world points [m] the gripper passes through in turn, in straight lines,
                after the lift and before it lowers onto ``place_m`` (instead of the transfer
                at the clearance height); they may be low, e.g. under a bridge deck to thread a
                tunnel. Empty: the engine's own lift, transfer and lower.
        """
        ...

    def gripper_motion(
        self,
        grasp_m: np.ndarray,
        place_m: np.ndarray,
        *,
        pick_m: np.ndarray | None = None,
        place_tangent: np.ndarray | None = None,
        via_m: Sequence[np.ndarray] = (),
    ) -> GripperMotion:
        """The modelled gripper's motion from ``grasp_m`` (:class:`ModelledGripper` gives it)."""
        ...

    def execute(self, motion: GripperMotion, *, hold_m: Sequence[np.ndarray] = ()) -> SimResult:
        """Grasp the cable nearest ``motion.grasp_m``, carry it along the motion, release, settle.

        The one motion of a step (:class:`~polyroute.motion.GripperMotion`): the modelled
        gripper's, or the robot's own TCP path. ``pick_and_place`` is this with the modelled
        gripper's motion from the grasped point.
        """
        ...

    def settle(self, *, max_time_s: float | None = None) -> SimResult:
        """Let the cable come to rest (at most ``max_time_s``)."""
        ...

    def cable_points(self) -> np.ndarray:
        """(segments + 1, 3) world points along the cable's centre line [m]."""
        ...


class ModelledGripper:
    """The modelled parallel gripper's motions, shared by the engines.

    An engine sets ``options`` (:class:`SimOptions`), ``T_world_board`` and ``_footprints``
    (the fixtures seen from above, in its board frame).
    """

    options: SimOptions
    T_world_board: np.ndarray
    _footprints: Footprints

    def gripper_motion(
        self,
        grasp_m: np.ndarray,
        place_m: np.ndarray,
        *,
        pick_m: np.ndarray | None = None,
        place_tangent: np.ndarray | None = None,
        via_m: Sequence[np.ndarray] = (),
    ) -> GripperMotion:
        """The modelled gripper's motion from ``grasp_m`` (see :func:`polyroute.motion.plan_carry`).

        Raises:
            SimulationError: malformed points.
            MotionError: no free way is found (round the fixtures, under the one over the
                place): no gripper can make this step.
        """
        return plan_carry(
            finite_point(grasp_m, "grasp_m"),
            finite_point(place_m, "place_m"),
            self._footprints,
            self.T_world_board,
            pick_m=pick_m,
            place_tangent=place_tangent,
            via_m=[finite_point(v, "via_m") for v in via_m],
            options=self.options.carry,
        )

    def push_motion(
        self,
        end: Literal["head", "tail"],
        place_m: np.ndarray,
        *,
        via_m: Sequence[np.ndarray] = (),
    ) -> GripperMotion:
        """The modelled gripper's push of the cable's ``end`` along ``via_m`` to ``place_m``.

        See :func:`polyroute.motion.push.plan_push`; the cable is taken as it lies now.

        Raises:
            SimulationError: malformed points.
            MotionError: no gripper can push that end there.
        """
        return plan_push(
            self.cable_points(),  # type: ignore[attr-defined]
            end,
            [finite_point(v, "via_m") for v in via_m],
            finite_point(place_m, "place_m"),
            self._footprints,
            self.T_world_board,
            options=self.options.carry,
        )


def cable_polyline(points_m: object, radius_m: float) -> tuple[np.ndarray, float]:
    """The (N, 3) points of a cable to lay, checked, and the polyline's length [m].

    Raises:
        SimulationError: not a finite (N >= 2, 3) polyline, or too short for the radius.
    """
    points = np.asarray(points_m, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise SimulationError(f"cable points must have shape (N >= 2, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise SimulationError("cable points must be finite numbers [m]")
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    if length <= 10 * radius_m:
        raise SimulationError(f"a {length:.4f} m cable is too short for a {radius_m} m radius")
    return points, length


def evenly_spaced(points: np.ndarray, segments: int) -> np.ndarray:
    """``segments + 1`` points at equal arc-length steps along a polyline, ends kept."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    keep = np.concatenate([[True], steps > 0])
    s = np.linspace(0.0, float(arc[-1]), segments + 1)
    return np.column_stack([np.interp(s, arc[keep], points[keep][:, k]) for k in range(3)])


def finite_point(value: object, name: str) -> np.ndarray:
    """``value`` as a finite (3,) point [m].

    Raises:
        SimulationError: naming ``name``, when it is not one.
    """
    point = np.asarray(value, dtype=float).reshape(-1)
    if point.shape != (3,) or not np.isfinite(point).all():
        raise SimulationError(f"{name} must be a finite (3,) point [m], got {value!r}")
    return point
