"""Kinematic cable engine: a pick and place does what it says, or says why it cannot.

The paper's assumption made explicit, and the deterministic reference the physics is compared
against. The cable is an inextensible rope, a polyline of nodes about ``segment_m`` apart, moved
quasi-statically (2.5-D: it lies on the board or on fixture tops, it is lifted only where the
gripper holds it up); everything happens in the board frame (the board top is ``z = 0``):

- **Fixtures** are the convex fixture pieces, inflated by the cable radius (their planes,
  within their bounds grown by the radius): a node centre outside them keeps the cable outside
  the fixtures. A piece standing on the board and taller than ``tall_m`` is *tall* (a post, a
  clip wall, a bridge leg); one standing on the board and lower is *low* (a clip base); one
  with free space under it is a *deck* (a bridge deck).
- **Invariants**, after every gripper step and every settle: the grasped node is at the
  gripper's point; no segment is longer than ``1 + max_strain`` rest lengths; no node and no
  point of a segment is more than ``max_node_depth_m`` into an inflated piece. ``trace``
  records them (:class:`KinematicTrace`).
- **Reset** resamples the polyline to the node count of its length and settles it.
- **Pick and place** grasps the node nearest the pick point (moved onto the nearest point of the
  polyline) and carries it along the gripper path in steps of at most ``step_m``, exactly at
  the gripper's point. A path that carries the cable into a fixture is refused before anything
  moves (a gripper cannot do it). After each step the rest follows: outward from the grasp, a
  node farther than the rest length from its inner neighbour is pulled to the rest length
  (slack never pushes; a lifted node hangs under its neighbour), then *placed*: moved to the
  nearest point within the rest length of that neighbour that is outside the inflated pieces,
  above the board, with the segment between them clear (it slides round a fixture instead of
  being pushed through it). Held nodes (``hold_m``) never move; when the rope between a held
  node and the grasp is too short to go on, the gripper stops there (``place_error_m``). With
  a place tangent the next nodes are laid along it where free. The grippers hold on while the
  cable settles, then let go.
- **Settle** drops every node to its support (the board, a low piece's top, a deck's top when
  the node is above it); nodes over a tall piece slide off it horizontally first, a run of
  them to one side; then sets the segments back to the rest length along the cable from the
  grasp outward, relaxes them, and places every node again outward from the grasp. A cable
  that breaks an invariant even so is a :class:`~polyroute.sim.base.SimulationError` naming
  the fixture; never silently.

The gripper path is the modelled gripper's (:func:`polyroute.motion.plan_carry`) or the robot's
(:meth:`KinematicCableSimulator.execute` takes any :class:`~polyroute.motion.GripperMotion`).
``sim_time_s`` is the motion's duration (its length over the gripper speed when untimed). The
numba kernels (:mod:`polyroute.sim.kinematic_kernels`) load on the first simulator built.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from typing import Any

import numpy as np

from polyroute.decomposition.base import ConvexCell
from polyroute.lazy import lazy_module
from polyroute.motion.carry import GripperMotion
from polyroute.motion.footprints import Footprints
from polyroute.motion.polyline import nearest_on_polyline
from polyroute.scene import WorkCell
from polyroute.sim.base import (
    CableParams,
    ModelledGripper,
    SimOptions,
    SimResult,
    SimulationError,
    cable_polyline,
    evenly_spaced,
    finite_point,
)
from polyroute.sim.kinematic_fixtures import fixture_arrays
from polyroute.sim.kinematic_lead import push
from polyroute.sim.kinematic_records import KinematicOptions, KinematicTrace
from polyroute.transforms import inverse, transform_points

_kernels = lazy_module("polyroute.sim.kinematic_kernels")

__all__ = ["KinematicCableSimulator", "KinematicOptions", "KinematicTrace"]


class KinematicCableSimulator(ModelledGripper):
    """A :class:`~polyroute.sim.base.CableSimulator` without physics (see the module docstring).

    Args:
        scene: the work cell (board pose, cable radius).
        fixture_pieces: convex fixture pieces ``(name, cell)`` in the world frame, e.g.
            ``graph.fixture_pieces``.
        cable: cable model (``radius_m=None``: the scene's ``cable_radius_m``); only the radius
            is used, the node count follows from the cable's length.
        options: gripper options (``gripper_speed_m_s``, ``clearance_m``, ``min_lift_m``).
        kinematic: resolution and tolerances of this engine.
    """

    def __init__(
        self,
        scene: WorkCell,
        fixture_pieces: Sequence[tuple[str, ConvexCell]],
        *,
        cable: CableParams | None = None,
        options: SimOptions | None = None,
        kinematic: KinematicOptions | None = None,
    ) -> None:
        cable = cable or CableParams()
        if cable.radius_m is None:
            cable = replace(cable, radius_m=float(scene.cable_radius_m))
        if not cable.radius_m or cable.radius_m <= 0:
            raise SimulationError(f"cable radius must be positive, got {cable.radius_m}")
        self._cable = cable
        self.options = options or SimOptions()
        self.kinematic = kinematic or KinematicOptions()
        if self.kinematic.segment_m <= 0 or self.kinematic.step_m <= 0:
            raise SimulationError("segment_m and step_m must be positive lengths [m]")
        self.T_world_board = np.array(scene.T_world_board, dtype=float)
        self._T_board_world = inverse(self.T_world_board)
        self._names = tuple(name for name, _ in fixture_pieces)
        radius = float(cable.radius_m)
        self._footprints = Footprints(fixture_pieces, self._T_board_world, radius)
        self._geometry, self._shapes = fixture_arrays(
            [piece for _, piece in fixture_pieces], self._T_board_world, radius, self.kinematic
        )
        self._k = _kernels()
        self.trace: KinematicTrace | None = None
        self._rows: list[tuple[str, np.ndarray]] = []
        self._nodes: np.ndarray | None = None
        self._rest_m = 0.0
        self._length_m = 0.0

    # -- the protocol -------------------------------------------------------------------------

    @property
    def cable(self) -> CableParams:
        """The cable model in use: radius resolved, ``segments`` of the current cable."""
        return self._cable

    @property
    def length_m(self) -> float:
        """Rest length of the current cable [m] (0 before the first reset)."""
        return self._length_m

    @property
    def segment_length_m(self) -> float:
        """Rest length of one segment [m] (0 before the first reset)."""
        return self._rest_m

    def reset(self, points_m: np.ndarray, *, settle: bool = True) -> SimResult:
        """Lay a cable of the polyline's length along ``points_m`` (world [m]), then settle.

        Raises:
            SimulationError: the points are not a finite (N, 3) polyline of positive length, or
                the settled cable passes through a fixture.
        """
        start = time.perf_counter()
        points, length = cable_polyline(points_m, float(self._cable.radius_m))
        segments = max(int(round(length / self.kinematic.segment_m)), 2)
        nodes = evenly_spaced(transform_points(self._T_board_world, points), segments)
        self._nodes = np.ascontiguousarray(nodes)
        self._rest_m = length / segments
        self._length_m = length
        self._cable = replace(self._cable, segments=segments)
        if settle:
            pinned = np.zeros(len(nodes), dtype=np.bool_)
            self._k.push_all(self._nodes, pinned, *self._geometry, self._radius)
            with self._traced():
                self._settle(pinned, anchor=segments // 2)
        return SimResult(0.0, time.perf_counter() - start, settle, 0.0)

    def pick_and_place(
        self,
        pick_m: np.ndarray,
        place_m: np.ndarray,
        *,
        place_tangent: np.ndarray | None = None,
        hold_m: Sequence[np.ndarray] = (),
        via_m: Sequence[np.ndarray] = (),
    ) -> SimResult:
        """Grasp the cable nearest ``pick_m``, carry it to ``place_m``, release, settle.

        The modelled gripper's motion (:func:`polyroute.motion.plan_carry` from the grasped
        point) executed by :meth:`execute`.

        Args:
            pick_m: (3,) world point; the node nearest the polyline point nearest it is grasped
                (moved onto that point).
            place_m: (3,) world point where the grasped node is put down [m].
            place_tangent: (3,) world direction to lay the next nodes along, or ``None``.
            hold_m: world points whose nearest nodes are held still (any number; one on the
                grasped node is left out).
            via_m: world points the gripper passes through in straight lines after the lift,
                instead of the transfer (e.g. low, under a bridge deck, to thread a tunnel).

        Raises:
            SimulationError: no cable yet, malformed points, no way under the fixture over the
                place, or the settled cable passes through a fixture.
        """
        nodes = self._require_cable()
        pick = finite_point(pick_m, "pick_m")
        pick_board = _board_point(self._T_board_world, pick, "pick_m")
        *_, grasp_board, _ = nearest_on_polyline(nodes, pick_board)
        motion = self.gripper_motion(
            transform_points(self.T_world_board, grasp_board[None])[0],
            place_m,
            pick_m=pick,
            place_tangent=place_tangent,
            via_m=via_m,
        )
        return self.execute(motion, hold_m=hold_m)

    def execute(self, motion: GripperMotion, *, hold_m: Sequence[np.ndarray] = ()) -> SimResult:
        """Grasp the cable nearest the motion's first knot, carry it along the motion, release.

        The grasped node is at the gripper's point at every step of at most ``step_m``; the
        nodes nearest ``hold_m`` are held still meanwhile (one on the grasped node is left out).
        When the rope between the grasp and a held node is too short to go on, the gripper
        stops there, lets go and the cable settles (``place_error_m``: how far short). With a
        place tangent the next nodes are laid along it where free; the grippers hold on while
        the cable settles, then let go. A refused move leaves the cable as it was.

        Raises:
            SimulationError: no cable yet; malformed points; the gripper path enters a fixture
                (carries the cable's surface more than ``max_node_depth_m`` into it: the
                message names the fixture and the point, world frame); a node behind the grasp
                cannot follow without going through a fixture; or the settled cable breaks the
                invariants (see :meth:`_check`).
        """
        nodes = self._require_cable()
        start = time.perf_counter()
        to_board, o, k = self._T_board_world, self.kinematic, self._k
        holds = [_board_point(to_board, h, "hold_m") for h in hold_m]
        path = np.ascontiguousarray(transform_points(to_board, motion.carry_m))
        segment, t, grasp_point, pick_error = nearest_on_polyline(nodes, path[0])
        grasp = segment + 1 if t >= 0.5 else segment
        path[0] = grasp_point
        pinned = np.zeros(len(nodes), dtype=np.bool_)
        for hold in holds:
            held = int(np.argmin(np.linalg.norm(nodes - hold, axis=1)))
            pinned[held] = held != grasp
        rest = self._rest_m
        fixtures = (*self._geometry, self._radius, o.max_node_depth_m, o.taut_strain)
        before = nodes.copy()
        with self._traced():
            try:
                self._check_path(path)
                nodes[grasp] = grasp_point
                steps = _step_count(path, o.step_m) if o.trace else 0
                trace = np.full((steps, k.TRACE_COLUMNS), np.nan)
                if motion.lead_m > 0:  # a push: the lead slides ahead of the grasp
                    ahead = transform_points(to_board, motion.ahead_m).reshape(-1, 3)
                    walked, outcome, node, piece = push(
                        k, nodes, grasp, path, ahead, motion.lead_m, rest, pinned, fixtures,
                        o.step_m, self._check_path, lambda g, p: self._record("push", g, p),
                    )  # fmt: skip
                else:
                    walked, outcome, node, piece = k.drag(
                        nodes, grasp, path, o.step_m, pinned, rest, *fixtures, trace
                    )
                self._rows += [("drag", row) for row in trace if np.isfinite(row[0])]
                if outcome == k.CAUGHT:
                    what = f"node {node} behind the grasp cannot follow the gripper without "
                    self._fail(piece, nodes[node], what + "going through it")
                flat = np.zeros(3)
                if motion.place_tangent is not None and outcome == k.DONE:
                    flat = (to_board[:3, :3] @ motion.place_tangent) * [1.0, 1.0, 0.0]
                if np.linalg.norm(flat) > 1e-9:
                    flat = flat / np.linalg.norm(flat)
                    k.lay(nodes, grasp, flat, o.lay_nodes, pinned, rest, *fixtures)
                    self._record("lay", grasp, path[-1])
                place_error = float(np.linalg.norm(nodes[grasp] - path[-1]))
                pinned[grasp] = True  # the grippers hold on until the rest lies still, then let go
                self._settle(pinned, anchor=grasp, held=(grasp, nodes[grasp].copy()))
                if outcome == k.HALTED:  # let go where the gripper stopped, the holds held
                    pinned[grasp] = False
                    self._settle(pinned, anchor=grasp)
            except SimulationError:
                nodes[:] = before
                raise
        return SimResult(
            sim_time_s=motion.duration_s(self.options.gripper_speed_m_s)
            if motion.time_s is not None
            else walked / self.options.gripper_speed_m_s,
            wall_time_s=time.perf_counter() - start,
            at_rest=True,
            max_speed_m_s=0.0,
            picked_segment=segment,
            pick_error_m=pick_error,
            place_error_m=place_error,
        )

    def settle(self, *, max_time_s: float | None = None) -> SimResult:
        """Drop and relax the cable (``max_time_s`` is ignored: a settle takes no time)."""
        self._require_cable()
        start = time.perf_counter()
        with self._traced():
            self._settle(np.zeros(len(self._nodes), dtype=np.bool_), anchor=len(self._nodes) // 2)
        return SimResult(0.0, time.perf_counter() - start, True, 0.0)

    def cable_points(self) -> np.ndarray:
        """(segments + 1, 3) world points: the nodes of the cable [m]."""
        return transform_points(self.T_world_board, self._require_cable())

    # -- inside -------------------------------------------------------------------------------

    @property
    def _radius(self) -> float:
        return float(self._cable.radius_m)

    def _require_cable(self) -> np.ndarray:
        if self._nodes is None:
            raise SimulationError("no cable in the simulator yet: call reset(points) first")
        return self._nodes

    def _record(self, phase: str, grasp: int = -1, point: np.ndarray | None = None) -> None:
        """With ``trace`` on, measure the invariants now (``grasp`` held at ``point``)."""
        if not self.kinematic.trace:
            return
        row = np.zeros(self._k.TRACE_COLUMNS)
        self._k.measure(self._nodes, self._rest_m, *self._geometry, row)
        if grasp >= 0 and point is not None:
            row[0] = float(np.linalg.norm(self._nodes[grasp] - point))
        self._rows.append((phase, row))

    @contextmanager
    def _traced(self) -> Iterator[None]:
        """With ``trace`` on, keep the rows recorded meanwhile as :attr:`trace`, also on error."""
        self._rows = []
        try:
            yield
        finally:
            if self.kinematic.trace:
                phases = [phase for phase, _ in self._rows]
                rows = np.array([row for _, row in self._rows]).reshape(-1, self._k.TRACE_COLUMNS)
                self.trace = KinematicTrace.from_rows(phases, rows, self._names)
            self._rows = []

    def _settle(
        self, pinned: np.ndarray, *, anchor: int, held: tuple[int, np.ndarray] | None = None
    ) -> None:
        """Drop and relax, then exact rest lengths outward from node ``anchor``; check.

        ``held``: the grasped node and the gripper's point, for the trace.
        """
        o = self.kinematic
        self._k.settle(
            self._nodes,
            pinned,
            anchor,
            self._rest_m,
            *self._geometry,
            *self._shapes,
            self._radius,
            o.settle_rounds,
            o.relax_iterations,
            o.length_tol_m,
            o.max_node_depth_m,
            o.taut_strain,
        )
        self._record("settle", *(held or ()))
        self._check()

    def _check(self) -> None:
        """Raise unless the cable keeps the invariants.

        No node centre and no point of a segment deeper than ``max_node_depth_m`` in an
        inflated fixture piece (the cable's surface that far into the fixture), no segment
        longer than ``1 + max_strain`` times the rest length.
        """
        nodes, o = self._nodes, self.kinematic
        depth, which, piece = self._k.deepest(nodes, *self._geometry)
        if depth > o.max_node_depth_m:
            self._fail(piece, nodes[which], f"node {which} is {depth * 1e3:.2f} mm in")
        row = np.zeros(self._k.TRACE_COLUMNS)
        self._k.measure(nodes, self._rest_m, *self._geometry, row)
        strain, strained, _, depth, segment, piece = row[1:]
        if depth > o.max_node_depth_m:
            middle = 0.5 * (nodes[int(segment)] + nodes[int(segment) + 1])
            self._fail(int(piece), middle, f"segment {int(segment)} is {depth * 1e3:.2f} mm in")
        if strain > o.max_strain:
            at = int(strained)
            world = transform_points(self.T_world_board, nodes[at : at + 1])[0]
            raise SimulationError(
                f"the kinematic cable is stretched: segment {at} near "
                f"{np.round(world, 4).tolist()} m (world frame) is {strain:.1%} over its rest "
                f"length (at most {o.max_strain:.0%})"
            )

    def _check_path(self, path: np.ndarray) -> None:
        """Raise when the gripper path (board frame) carries the cable into a fixture."""
        tol = self.kinematic.max_node_depth_m
        leg, t, piece, depth = self._k.path_entry(path, tol, *self._geometry)
        if leg < 0:
            return
        point = path[leg] + t * (path[leg + 1] - path[leg])
        world = transform_points(self.T_world_board, point[None])[0]
        raise SimulationError(
            f"the gripper path enters fixture {self._names[piece]!r} at "
            f"{np.round(world, 4).tolist()} m (world frame): leg {leg} of the motion carries the "
            f"cable's surface {depth * 1e3:.1f} mm into it (at most {tol * 1e3:.1f} mm); a "
            "gripper cannot move the cable through a fixture, the motion needs a free path"
        )

    def _fail(self, piece: int, point_board: np.ndarray, what: str) -> None:
        world = transform_points(self.T_world_board, point_board[None])[0]
        raise SimulationError(
            f"the kinematic cable cannot be kept out of fixture {self._names[piece]!r}: {what} "
            f"near {np.round(world, 4).tolist()} m (world frame)"
        )


def _step_count(path: np.ndarray, step_m: float) -> int:
    """Gripper steps of the drag along ``path`` (as the ``drag`` kernel makes them)."""
    legs = np.diff(path, axis=0)
    lengths = np.sqrt(legs[:, 0] * legs[:, 0] + legs[:, 1] * legs[:, 1] + legs[:, 2] * legs[:, 2])
    return int(np.maximum(np.ceil(lengths / step_m), 1).sum())


def _board_point(T_board_world: np.ndarray, value: Any, name: str) -> np.ndarray:
    return transform_points(T_board_world, finite_point(value, name)[None])[0]
