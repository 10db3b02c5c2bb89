"""Points of a move on the cable and in the work cell: grasp candidates and place points.

- :class:`CablePoint`: a point on the current cable (position, arc length, tangent, cell).
- :class:`PlacePoint`: where a grasped point is put down.
- :class:`GoalPlaces`: place points on the goal cable (its orientation as planned) or, without
  goal points, cell points at cable height.
- :class:`Graspable`: samples of the current cable a gripper coming from above can reach, with
  room for open fingers (clearance to the fixtures, computed lazily by a numba kernel).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from polyroute.decomposition.base import stack_halfspaces
from polyroute.encoding import Configuration, unit_tangents
from polyroute.errors import ManipulationError
from polyroute.graph import KeepOut, SpatialGraph
from polyroute.lazy import lazy_module
from polyroute.motion.fingers import SUPPORT_TOL_M
from polyroute.transforms import inverse, transform_points

#: Clearance to the fixtures a pick point should have so that open fingers fit around it [m].
GRIPPER_ROOM_M = 0.02


@dataclass(frozen=True, eq=False)
class CablePoint:
    """A point on the current cable.

    Attributes:
        position_m: (3,) world position [m].
        arc_length_m: arc length from the cable's first sample [m].
        tangent: (3,) unit tangent of the cable there.
        sample: index into :attr:`Configuration.samples_m`.
        vertex: cell the point lies in.
        cable: the configuration the point is on (for :meth:`nearby`), or ``None``.
    """

    position_m: np.ndarray
    arc_length_m: float
    tangent: np.ndarray
    sample: int
    vertex: int
    cable: Configuration | None = field(default=None, repr=False)

    def nearby(self, reach_m: float) -> tuple[tuple[np.ndarray, np.ndarray, float], ...]:
        """Other grasp points on the same element: ``(position_m, tangent, shift_m)``.

        The cable's samples within ``reach_m`` of arc length that stay in :attr:`vertex`
        without leaving it (between the same neighbours), nearest first; ``shift_m`` is the
        signed arc length from this point [m]. Empty without :attr:`cable`.
        """
        config = self.cable
        if config is None:
            return ()
        arc, cells = config.arc_length_m, config.sample_vertices
        near = []
        for direction in (-1, 1):
            k = self.sample + direction
            while 0 <= k < len(arc) and cells[k] == self.vertex:
                if abs(arc[k] - self.arc_length_m) > reach_m:
                    break
                near.append(k)
                k += direction
        near.sort(key=lambda k: (abs(arc[k] - self.arc_length_m), k))
        return tuple(
            (config.samples_m[k], config.tangent_at(k), float(arc[k] - self.arc_length_m))
            for k in near
        )


@dataclass(frozen=True, eq=False)
class PlacePoint:
    """Where a picked part of the cable is put down.

    Attributes:
        position_m: (3,) world position [m].
        tangent: (3,) unit direction to lay the cable along, or ``None`` (keep the pick's).
        vertex: cell the point lies in (``-1`` beside the board).
        source: ``"goal cable"``, ``"cell"``, ``"portal"`` or ``"outside"``.
    """

    position_m: np.ndarray
    tangent: np.ndarray | None
    vertex: int
    source: str


class GoalPlaces:
    """Place points on the goal cable, in the goal orientation a move lays it in.

    ``spans``, ``samples`` and ``tangent`` are the goal's, reversed when ``goal_reversed``; without
    goal points (``goal`` is ``None``) ``spans`` is empty and a move places at cell points.
    """

    def __init__(
        self, graph: SpatialGraph, goal: Configuration | None, goal_reversed: bool
    ) -> None:
        self.spans: list[tuple[int, int]] = []
        self.samples = np.empty((0, 3))
        self.vertices = np.empty(0, dtype=np.int64)
        if goal is None:
            return
        # a closed loop keeps its goal: its orientation and the clearances found on it are
        # kept with it (per graph), so later plans to the same goal reuse them
        cache = goal.derived
        key = ("goal view", id(graph), goal_reversed)
        if key not in cache or cache[key][0] is not graph:
            if goal_reversed:
                n = len(goal.samples_m)
                spans = [(n - b, n - a) for a, b in reversed(goal.spans)]
                samples = np.ascontiguousarray(goal.samples_m[::-1])
            else:
                spans, samples = list(goal.spans), goal.samples_m
            vertices = goal.sample_vertices[::-1] if goal_reversed else goal.sample_vertices
            room = _RoomySearch(graph, samples, None)
            cache[key] = (graph, spans, samples, vertices, room, unit_tangents(samples))
        _, self.spans, self.samples, self.vertices, self._room, self._tangents = cache[key]

    def tangent(self, sample: int) -> np.ndarray:
        """(3,) unit tangent of the goal cable at ``sample``."""
        return self._tangents[sample]

    def in_cell(self, k: int, span: tuple[int, int], vertex: int) -> int:
        """The sample of ``span`` nearest ``k`` that lies in ``vertex`` (``k`` if none does).

        An element's span also holds the slack folded into it (loops, detours round a junction),
        which lies in other cells: a cable end placed there would lie in those.
        """
        if self.vertices[k] == vertex:
            return k
        a, b = span
        inside = a + np.flatnonzero(self.vertices[a:b] == vertex)
        return int(inside[np.argmin(np.abs(inside - k))]) if len(inside) else k

    def roomy(self, a: int, b: int, *, target: int | None = None) -> int:
        """The goal sample of ``[a, b)`` nearest ``target`` with room for the gripper.

        ``target`` defaults to the middle; without room anywhere, the sample with the most.
        """
        middle = (a + b - 1) // 2 if target is None else target
        return self._room.nearest(a, b, middle, GRIPPER_ROOM_M)[0]


def cable_point(config: Configuration, sample: int) -> CablePoint:
    """The cable's point at ``sample`` (clamped to the cable)."""
    sample = int(min(max(sample, 0), len(config.samples_m) - 1))
    return CablePoint(
        config.samples_m[sample],
        float(config.arc_length_m[sample]),
        config.tangent_at(sample),
        sample,
        int(config.sample_vertices[sample]),
        config,
    )


def _piece_planes(graph: SpatialGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-spaces of the fixture pieces' columns (padded), their counts and the pieces' tops.

    A gripper comes down from above, so what it can meet of a piece is the piece and everything
    under it: the column (the piece without its downward-facing faces). A point under a bridge
    deck is inside the deck's column, clearance <= 0, as the fingers see it
    (:mod:`polyroute.motion.fingers`).
    """
    if "piece columns and tops" not in graph.derived:
        equations = [_column(p.equations) for _, p in graph.fixture_pieces]
        planes, counts = stack_halfspaces(equations)
        tops = np.array([p.vertices_m[:, 2].max() for _, p in graph.fixture_pieces], dtype=float)
        graph.derived["piece columns and tops"] = (planes, counts, tops)
    return graph.derived["piece columns and tops"]  # type: ignore[return-value]


def _column(equations: np.ndarray) -> np.ndarray:
    """The rows ``a . x + d <= 0`` of a convex piece less those facing down (``a_z < 0``)."""
    up = equations[equations[:, 2] >= -_FLAT_NORMAL_Z]
    return np.ascontiguousarray(up)


#: A face whose unit normal points down by less than this counts as a side face.
_FLAT_NORMAL_Z = 1e-6

#: Pieces whose top is more than this below a point do not count for its clearance: the
#: cable's radius (3 mm; the fingertips close at its bottom, above what it rests on) less the
#: tolerance the fingers allow a support (:data:`polyroute.motion.fingers.SUPPORT_TOL_M`) [m].
_TOP_BELOW_M = 0.003 - SUPPORT_TOL_M


def fixture_clearance_m(graph: SpatialGraph, points_m: np.ndarray) -> np.ndarray:
    """Lower bound of each point's distance to the fixtures a gripper could touch there [m].

    A piece counts as its column (a gripper from above meets a deck's column before the deck),
    and only when its top is less than :data:`_TOP_BELOW_M` below the point (a piece further
    below is what the cable rests on, or one the fingertips stay above). ``inf`` where no
    piece counts.
    """
    planes, counts, tops = _piece_planes(graph)
    points = np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 3))
    out = np.empty(len(points))
    _kernels().clearance(points, planes, counts, tops, _TOP_BELOW_M, out)
    return out


class _RoomySearch:
    """Finds samples of one cable with room for the gripper, computing clearances lazily.

    Sample ``k`` is eligible when ``eligible[k]`` (every sample when ``None``).
    """

    def __init__(
        self, graph: SpatialGraph, samples_m: np.ndarray, eligible: np.ndarray | None
    ) -> None:
        samples_m = np.ascontiguousarray(samples_m, dtype=float)
        if eligible is None:
            eligible = np.ones(len(samples_m), dtype=bool)
        #: clearance of each sample, NaN until computed
        self.known = np.full(len(samples_m), np.nan)
        self._kernel = _kernels().nearest_roomy
        self._head = (samples_m, np.ascontiguousarray(eligible, dtype=bool), self.known)
        self._tail = (*_piece_planes(graph), _TOP_BELOW_M)

    def nearest(self, lo: int, hi: int, target: int, enough_m: float) -> tuple[int, bool]:
        """See :func:`polyroute.halfspace_kernels.nearest_roomy`."""
        return self._kernel(*self._head, lo, hi, target, enough_m, *self._tail)


#: :mod:`polyroute.halfspace_kernels`, imported (with numba) on the first call.
_kernels: Callable[[], Any] = lazy_module("polyroute.halfspace_kernels")


class Graspable:
    """Samples of the current cable that a gripper coming from above can reach.

    A sample is graspable when its cell is open from above (:attr:`SpatialGraph.graspable_mask`)
    and, with a ``keep_out`` disk (a robot base's), it lies out of the disk: the arm folds on
    itself over its own base.
    """

    def __init__(
        self, config: Configuration, graph: SpatialGraph, keep_out: KeepOut | None = None
    ) -> None:
        self.config, self.graph, self.keep_out = config, graph, keep_out
        self.eligible = graph.graspable_mask[config.sample_vertices + 1]
        if keep_out is not None:
            self.eligible = self.eligible & keep_out.outside(
                transform_points(inverse(graph.T_world_board), config.samples_m)
            )
        self.room = _RoomySearch(graph, config.samples_m, self.eligible)
        self._samples: np.ndarray | None = None

    @property
    def samples(self) -> np.ndarray:
        """Indices of the graspable samples, increasing."""
        if self._samples is None:
            self._samples = np.flatnonzero(self.eligible)
            if not len(self._samples):
                disk = self.keep_out
                raise ManipulationError(
                    "no sample of the cable lies in a cell reachable from above"
                    + ("" if disk is None else f" and {disk.radius_m * 1e3:.0f} mm or more "
                       "from the robot base's axis")
                )  # fmt: skip
        return self._samples

    def best_near(self, a: int, b: int, target: int, *, enough_m: float) -> int:
        """The graspable sample of ``[a, b)`` nearest ``target`` with room for the gripper."""
        k, _ = self.room.nearest(a, b, target, enough_m)
        return k if k >= 0 else self.nearest(target)

    def best_in_span(self, span: tuple[int, int], *, enough_m: float) -> int:
        """The graspable sample of ``span`` nearest its middle with room for the gripper.

        Room means at least ``enough_m`` clearance to the fixtures. Where the whole span is too
        tight (a small cell hugging a post), the search widens to the cable on either side,
        up to one span length each way, then takes the sample with the most clearance.
        """
        a, b = span
        middle = (a + b - 1) // 2
        for widen in (0, max(b - a, 1)):
            k, roomy = self.room.nearest(a - widen, b + widen, middle, enough_m)
            if roomy:
                return k
        return k if k >= 0 else self.nearest(middle)

    def nearest(self, sample: int) -> int:
        """The graspable sample nearest ``sample`` (the earlier one on a tie)."""
        if 0 <= sample < len(self.eligible) and self.eligible[sample]:
            return sample
        k = int(np.searchsorted(self.samples, sample))
        options = self.samples[max(k - 1, 0) : k + 1]
        return int(options[np.argmin(np.abs(options - sample))])


#: How far along the cable from an end a grasp of that end may lie (room for the fingers) [m].
END_REACH_M = 0.03
#: Without room that close, how far in a grasp of an end may lie, as a part of the cable.
END_FAR_FRACTION = 0.25


def end_grasp(
    config: Configuration,
    graph: SpatialGraph,
    end: str,
    *,
    reach_m: float = END_REACH_M,
    keep_out: KeepOut | None = None,
) -> tuple[CablePoint, float]:
    """Where to grasp the cable's ``end`` (``head`` or ``tail``), and its arc length from it.

    The graspable sample (:class:`Graspable`, out of ``keep_out``) nearest the end within
    ``reach_m`` of arc length that has room for open fingers (:data:`GRIPPER_ROOM_M`); else the
    one nearest the end with room within :data:`END_FAR_FRACTION` of the cable (an end under
    a deck, hard by a post or over the robot's base is pulled from further in); else the one
    within ``reach_m`` with the most room, else the nearest graspable sample.
    """
    grasp = Graspable(config, graph, keep_out)
    arc, n = config.arc_length_m, len(config.samples_m)
    far_m = max(reach_m, END_FAR_FRACTION * float(arc[-1]))
    if end == "head":
        target = 0
        lo, hi = 0, int(np.searchsorted(arc, arc[0] + reach_m, side="right"))
        far = (0, int(np.searchsorted(arc, arc[0] + far_m, side="right")))
    else:
        target = n - 1
        lo, hi = int(np.searchsorted(arc, arc[-1] - reach_m, side="left")), n
        far = (int(np.searchsorted(arc, arc[-1] - far_m, side="left")), n)
    k, roomy = grasp.room.nearest(lo, hi, target, GRIPPER_ROOM_M)
    if not roomy:
        k_far, roomy_far = grasp.room.nearest(*far, target, GRIPPER_ROOM_M)
        if roomy_far:
            k = k_far
    if k < 0:
        k = grasp.nearest(target)
    return cable_point(config, k), abs(float(arc[k] - arc[target]))
