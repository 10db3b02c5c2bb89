"""Manipulation: edit actions become pick points on the cable and place points in the work cell.

Section IV of the paper, made concrete:

- replace ``s_i`` by ``g_j``: pick where the cable passes through ``s_i``, place at ``g_j``;
- remove ``s_i``: pick at ``s_i``, place where the goal crosses from ``g_(j-1)`` to ``g_j``;
- insert ``g_j``: pick where the cable crosses from ``s_(i-1)`` into ``s_i``, place at ``g_j``.

With goal points the place points lie on the goal cable; with only a goal configuration they are
cell points (on the board, at cable height) and portal centres. A tunnel action of cost
``1 + 2k`` expands into ``k`` steps freeing the nearer cable end back to the tunnel, the tunnel
move, and ``k`` steps laying the freed part back. No pick point lies in a tunnel cell.
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from polyroute.cables import portal_point
from polyroute.encoding import Configuration, EncodeOptions, encode, unit_tangents
from polyroute.errors import ManipulationError
from polyroute.graph import SpatialGraph
from polyroute.lazy import lazy_module
from polyroute.routing import EditAction, EditPlan, plan_route
from polyroute.sequences import OUTSIDE

Phase = Literal["move", "free_end", "tunnel_move", "restore"]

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
    """

    position_m: np.ndarray
    arc_length_m: float
    tangent: np.ndarray
    sample: int
    vertex: int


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


@dataclass(frozen=True, eq=False)
class ManipulationStep:
    """One pick-and-place.

    Attributes:
        name: ``"a<action>.<k>"``, unique in the plan.
        action_index: index of the edit action in :attr:`EditPlan.actions`.
        kind: the edit operation (``replace``, ``remove``, ``insert``).
        phase: ``move`` (the action itself), or for tunnel actions ``free_end``,
            ``tunnel_move`` and ``restore``.
        pick: the pick point on the current cable.
        place: the place point.
        fixed_before: nearest kept (fixed) point before the pick, for a second arm.
        fixed_after: nearest kept point after the pick, for a third arm.
        description: one line for people.
    """

    name: str
    action_index: int
    kind: str
    phase: Phase
    pick: CablePoint
    place: PlacePoint
    fixed_before: CablePoint | None
    fixed_after: CablePoint | None
    description: str


@dataclass(frozen=True, eq=False)
class ManipulationPlan:
    """The steps realising an edit plan, in order."""

    edit_plan: EditPlan
    steps: tuple[ManipulationStep, ...]
    current: Configuration

    @property
    def n_steps(self) -> int:
        """Number of elementary pick-and-place steps (equals the edit cost)."""
        return len(self.steps)


class _Goal:
    """Place points from goal points (a Configuration) or from the goal sequence alone."""

    def __init__(
        self, graph: SpatialGraph, plan: EditPlan, goal: Configuration | None, height_m: float
    ) -> None:
        self.graph, self.plan, self.height_m = graph, plan, height_m
        self.config = goal
        self._room: _RoomySearch | None = None
        self._tangents: np.ndarray | None = None
        if goal is None:
            return
        # a closed loop keeps its goal: its orientation and the clearances found on it are
        # kept with it (per graph), so later plans to the same goal reuse them
        cache = goal.derived
        key = ("goal view", id(graph), plan.reversed)
        if key not in cache or cache[key][0] is not graph:
            if plan.reversed:
                n = len(goal.samples_m)
                spans = [(n - b, n - a) for a, b in reversed(goal.spans)]
                samples = np.ascontiguousarray(goal.samples_m[::-1])
            else:
                spans, samples = list(goal.spans), goal.samples_m
            vertices = goal.sample_vertices[::-1] if plan.reversed else goal.sample_vertices
            room = _RoomySearch(graph, samples, vertices, None)
            cache[key] = (graph, spans, samples, room, unit_tangents(samples))
        _, self.spans, self.samples, self._room, self._tangents = cache[key]

    def _tangent(self, sample: int) -> np.ndarray:
        return self._tangents[sample]

    @property
    def _clearance(self) -> np.ndarray:
        """Clearance of the goal samples, NaN where not computed yet (goal points only)."""
        return self._room.known

    def _roomy(self, a: int, b: int, *, target: int | None = None) -> int:
        """The sample of ``[a, b)`` nearest ``target`` with room for the gripper.

        ``target`` defaults to the middle; without room anywhere, the sample with the most.
        """
        middle = (a + b - 1) // 2 if target is None else target
        return self._room.nearest(a, b, middle, GRIPPER_ROOM_M)[0]

    def at(self, j: int) -> PlacePoint:
        vertex = self.plan.goal[j]
        if self.config is not None and len(self.spans) == len(self.plan.goal):
            k = self._roomy(*self.spans[j])
            on_goal = PlacePoint(self.samples[k], self._tangent(k), vertex, "goal cable")
            if self._clearance[k] >= GRIPPER_ROOM_M or vertex == OUTSIDE:
                return on_goal
            # no room on the goal cable in this cell: the cell point if it has more room
            point = self.graph.representative_point(vertex, height_m=self.height_m)
            if fixture_clearance_m(self.graph, point[None])[0] > self._clearance[k]:
                return PlacePoint(point, self._tangent(k), vertex, "cell")
            return on_goal
        if vertex == OUTSIDE:
            return PlacePoint(self.graph.outside_point(), None, OUTSIDE, "outside")
        point = self.graph.representative_point(vertex, height_m=self.height_m)
        return PlacePoint(point, None, vertex, "cell")

    def crossing(self, j: int) -> PlacePoint:
        """Where the goal crosses from ``g_(j-1)`` into ``g_j`` (clamped to the ends)."""
        goal = self.plan.goal
        if not goal:
            raise ManipulationError("the goal configuration is empty: nothing to place onto")
        if j <= 0 or j >= len(goal):
            return self.at(min(max(j, 0), len(goal) - 1))
        if self.config is not None and len(self.spans) == len(goal):
            k = self._roomy(self.spans[j - 1][0], self.spans[j][1], target=self.spans[j][0])
            vertex = goal[j] if k >= self.spans[j][0] else goal[j - 1]
            return PlacePoint(self.samples[k], self._tangent(k), vertex, "goal cable")
        a, b = goal[j - 1], goal[j]
        if self.graph.has_edge(a, b):
            p = portal_point(self.graph, a, b, height_m=self.height_m)
            return PlacePoint(p, None, b, "portal")
        return self.at(j)


def _cable_point(config: Configuration, sample: int) -> CablePoint:
    sample = int(min(max(sample, 0), len(config.samples_m) - 1))
    return CablePoint(
        config.samples_m[sample],
        float(config.arc_length_m[sample]),
        config.tangent_at(sample),
        sample,
        int(config.sample_vertices[sample]),
    )


def _piece_planes(graph: SpatialGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-spaces of the fixture pieces (padded), their counts and the pieces' top heights."""
    if "piece planes and tops" not in graph.derived:
        planes, counts = graph.piece_planes
        tops = np.array([p.vertices_m[:, 2].max() for _, p in graph.fixture_pieces], dtype=float)
        graph.derived["piece planes and tops"] = (planes, counts, tops)
    return graph.derived["piece planes and tops"]  # type: ignore[return-value]


#: Pieces whose top is more than this below a point do not count for its clearance [m].
_TOP_BELOW_M = 1e-4


def fixture_clearance_m(graph: SpatialGraph, points_m: np.ndarray) -> np.ndarray:
    """Lower bound of each point's distance to the fixtures a gripper could touch there [m].

    Pieces whose top lies below the point (the platform or deck a cable rests on) are not
    counted: fingers closing around a cable lying on them do not reach down into them. ``inf``
    where no piece counts.
    """
    planes, counts, tops = _piece_planes(graph)
    points = np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 3))
    out = np.empty(len(points))
    _kernels().clearance(points, planes, counts, tops, _TOP_BELOW_M, out)
    return out


class _RoomySearch:
    """Finds samples of one cable with room for the gripper, computing clearances lazily.

    Sample ``k`` is eligible when ``vertex_ok[vertices[k] + 1]`` (every sample without a mask).
    """

    def __init__(
        self,
        graph: SpatialGraph,
        samples_m: np.ndarray,
        vertices: np.ndarray,
        vertex_ok: np.ndarray | None,
    ) -> None:
        samples_m = np.ascontiguousarray(samples_m, dtype=float)
        if vertex_ok is None:
            vertex_ok = np.ones(len(graph.cells) + 1, dtype=bool)
        #: clearance of each sample, NaN until computed
        self.known = np.full(len(samples_m), np.nan)
        self._kernel = _kernels().nearest_roomy
        self._head = (
            samples_m,
            np.ascontiguousarray(vertices, dtype=np.int64),
            vertex_ok,
            self.known,
        )
        self._tail = (*_piece_planes(graph), _TOP_BELOW_M)

    def nearest(self, lo: int, hi: int, target: int, enough_m: float) -> tuple[int, bool]:
        """See :func:`polyroute.halfspace_kernels.nearest_roomy`."""
        return self._kernel(*self._head, lo, hi, target, enough_m, *self._tail)


#: :mod:`polyroute.halfspace_kernels`, imported (with numba) on the first call.
_kernels: Callable[[], Any] = lazy_module("polyroute.halfspace_kernels")


class _Graspable:
    """Samples of the current cable that a gripper coming from above can reach."""

    def __init__(self, config: Configuration, graph: SpatialGraph) -> None:
        self.config, self.graph = config, graph
        self.vertex_ok = graph.graspable_mask
        self.room = _RoomySearch(graph, config.samples_m, config.sample_vertices, self.vertex_ok)
        self._samples: np.ndarray | None = None

    @property
    def samples(self) -> np.ndarray:
        """Indices of the graspable samples, increasing."""
        if self._samples is None:
            mask = self.vertex_ok[self.config.sample_vertices + 1]
            self._samples = np.flatnonzero(mask)
            if not len(self._samples):
                raise ManipulationError(
                    "no sample of the cable lies in a cell reachable from above"
                )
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
        vertices = self.config.sample_vertices
        if 0 <= sample < len(vertices) and self.vertex_ok[vertices[sample] + 1]:
            return sample
        k = int(np.searchsorted(self.samples, sample))
        options = self.samples[max(k - 1, 0) : k + 1]
        return int(options[np.argmin(np.abs(options - sample))])


def manipulation_plan(
    edit_plan: EditPlan,
    graph: SpatialGraph,
    *,
    current_points: Configuration | np.ndarray,
    goal_points: Configuration | np.ndarray | None = None,
    cable_height_m: float = 0.003,
    encode_options: EncodeOptions | None = None,
    max_actions: int | None = None,
    max_steps: int | None = None,
) -> ManipulationPlan:
    """Turn ``edit_plan`` into pick-and-place steps on the current cable.

    Args:
        edit_plan: the plan from :func:`polyroute.plan_route` on the configurations of
            ``current_points`` (and of ``goal_points`` when given).
        graph: the spatial graph both were encoded on.
        current_points: the current cable, as its :class:`Configuration` or (N, 3) points.
        goal_points: the goal cable (configuration or points), or ``None`` to place at cell
            points and portal centres.
        cable_height_m: height of the cable's centre line above a cell floor [m].
        encode_options: options used when points must be encoded here.
        max_actions: expand only the first this many non-keep actions (``None``: all).
        max_steps: stop after this many elementary steps (``None``: all).

    Raises:
        ManipulationError: the plan does not belong to these configurations.
    """
    current = _as_config(current_points, graph, encode_options)
    goal = None if goal_points is None else _as_config(goal_points, graph, encode_options)
    if tuple(current.vertices) != tuple(edit_plan.current):
        raise ManipulationError(
            f"the edit plan was made for current configuration {list(edit_plan.current)}, but "
            f"the current cable encodes as {list(current.vertices)}"
        )
    places = _Goal(graph, edit_plan, goal, cable_height_m)
    # The plan's alignment rows, not its records: the closed loop expands one action of many.
    rows = edit_plan.alignment.tolist()
    kept = [i for op, i, _, _ in rows if op == 0]  # increasing
    steps: list[ManipulationStep] = []
    grasp = _Graspable(current, graph) if edit_plan.cost else None
    # one record per expanded action; all of them at once when every action is expanded
    action_at = edit_plan.action if max_actions is not None else edit_plan.actions.__getitem__
    i_next, j_next, expanded = 0, 0, 0
    for index, (op, i, j, _) in enumerate(rows):
        if op:
            if max_actions is not None and expanded >= max_actions:
                break
            if max_steps is not None and len(steps) >= max_steps:
                break
            action = action_at(index)
            for step in _expand(index, action, i_next, j_next, current, graph, places, kept, grasp):
                steps.append(step)
                if max_steps is not None and len(steps) >= max_steps:
                    break
            expanded += 1
        if i >= 0:
            i_next = i + 1
        if j >= 0:
            j_next = j + 1
    return ManipulationPlan(edit_plan=edit_plan, steps=tuple(steps), current=current)


def _as_config(
    value: Configuration | np.ndarray, graph: SpatialGraph, options: EncodeOptions | None
) -> Configuration:
    return value if isinstance(value, Configuration) else encode(value, graph, options=options)


def _expand(
    index: int,
    action: EditAction,
    i_next: int,
    j_next: int,
    current: Configuration,
    graph: SpatialGraph,
    places: _Goal,
    kept: list[int],
    grasp: _Graspable,
) -> Iterator[ManipulationStep]:
    n = len(current.vertices)
    # the action's own pick and place are computed only when a step needs them: the first
    # step of a tunnel action is a free-end step, which needs neither
    if action.op == "insert":
        what = f"insert goal vertex {action.vertex_to} (j={action.j})"
    elif action.op == "remove":
        what = f"remove vertex {action.vertex_from} (i={action.i})"
    else:
        what = f"replace vertex {action.vertex_from} (i={action.i}) by {action.vertex_to}"

    def move_pick() -> CablePoint:
        if action.op == "insert":
            i_at = min(i_next, n - 1)
            lo = current.spans[max(i_at - 1, 0)][0]
            sample = grasp.best_near(
                lo, current.spans[i_at][1], current.spans[i_at][0], enough_m=GRIPPER_ROOM_M
            )
        else:
            sample = grasp.best_in_span(current.spans[action.i], enough_m=GRIPPER_ROOM_M)
        return _cable_point(current, grasp.nearest(sample))

    def move_place() -> PlacePoint:
        return places.crossing(j_next) if action.op == "remove" else places.at(action.j)

    before, after = _fixed_points(
        current, grasp, kept, action.i if action.i is not None else i_next - 0.5
    )
    extra_cur = _extra(action.i, n, action.vertex_from, graph)
    extra_goal = _extra(action.j, len(places.plan.goal), action.vertex_to, graph)
    k_total = (extra_cur + extra_goal) // 2
    name = f"a{index}"

    def step(k: int, phase: Phase, pick_pt: CablePoint, place_pt: PlacePoint, text: str):
        return ManipulationStep(
            f"{name}.{k}", index, action.op, phase, pick_pt, place_pt, before, after, text
        )

    if k_total == 0:
        yield step(0, "move", move_pick(), move_place(), what)
        return
    # free the nearer end: at the head if the tunnel element sits in the first half
    i_ref = action.i if action.i is not None else min(i_next, n - 1)
    head = i_ref <= (n - 1) - i_ref
    # the elements freed, nearest the end first (clamped: a tunnel step may count more steps
    # than the cable has elements on that side)
    order = range(k_total) if head else range(n - 1, n - 1 - k_total, -1)
    last = min(max(order[-1], 0), n - 1)
    tunnel_vertex = (
        action.vertex_from
        if action.vertex_from is not None and graph.is_tunnel(action.vertex_from)
        else action.vertex_to
    )
    end_sample = current.spans[last][0] if head else current.spans[last][1] - 1
    staging_vertex = _staging_vertex(
        graph,
        current.vertices[min(max(i_ref - 1 if head else i_ref + 1, 0), n - 1)],
        tunnel_vertex,
        current.samples_m[end_sample],
    )
    staging = PlacePoint(
        graph.representative_point(staging_vertex, height_m=places.height_m),
        None,
        staging_vertex,
        "cell",
    )
    # a generator: a caller that needs only the first steps does not pay for the rest
    for t, unclamped in enumerate(order):
        element = min(max(unclamped, 0), n - 1)
        sample = grasp.best_in_span(current.spans[element], enough_m=GRIPPER_ROOM_M)
        yield step(
            t,
            "free_end",
            _cable_point(current, sample),
            staging,
            f"free the cable end: lift element {element} out, lay it by the tunnel",
        )
    # the freed end lies at the staging point: the tunnel move and the restores pick it there
    gathered = CablePoint(
        position_m=staging.position_m,
        arc_length_m=float(current.arc_length_m[end_sample]),
        tangent=current.tangent_at(end_sample),
        sample=int(end_sample),
        vertex=staging.vertex,
    )
    yield step(k_total, "tunnel_move", gathered, move_place(), f"tunnel move: {what}")
    for t, unclamped in enumerate(reversed(order)):
        element = min(max(unclamped, 0), n - 1)
        sample = grasp.best_in_span(current.spans[element], enough_m=GRIPPER_ROOM_M)
        back = PlacePoint(
            current.samples_m[sample],
            current.tangent_at(sample),
            int(current.sample_vertices[sample]),
            "cell",
        )
        yield step(
            k_total + 1 + t,
            "restore",
            gathered,
            back,
            f"lay the freed part back: element {element}",
        )


def _staging_vertex(
    graph: SpatialGraph, preferred: int, tunnel_vertex: int | None, end_m: np.ndarray
) -> int:
    """The on-board cell where a freed cable end is laid by the tunnel, reachable from above.

    ``preferred`` (the element next to the tunnel element on the freed end's side) when a
    gripper can reach it, else the reachable cell nearest the tunnel in the graph (hops, then
    distance from the cable end ``end_m``).
    """
    mask = graph.graspable_mask
    if mask[preferred + 1]:
        return preferred
    start = tunnel_vertex if tunnel_vertex is not None and tunnel_vertex >= 0 else preferred
    frontier, seen = [start], {start}
    while frontier:
        ring = sorted(
            {w for v in frontier for w in graph.neighbors(v) if w not in seen and w != OUTSIDE}
        )
        reachable = [w for w in ring if mask[w + 1]]
        if reachable:
            return min(
                reachable,
                key=lambda w: float(np.linalg.norm(graph.representative_point(w) - end_m)),
            )
        seen.update(ring)
        frontier = ring
    raise ManipulationError(
        f"no cell reachable from above is connected to tunnel vertex {tunnel_vertex}; "
        "the freed cable end has nowhere to lie"
    )


def _extra(k: int | None, length: int, vertex: int | None, graph: SpatialGraph) -> int:
    if k is None or vertex is None or not graph.is_tunnel(vertex):
        return 0
    return 2 * min(k, length - 1 - k)


def _fixed_points(
    current: Configuration, grasp: _Graspable, kept: list[int], i_pick: float
) -> tuple[CablePoint | None, CablePoint | None]:
    """Points on the nearest kept elements before and after ``i_pick`` (``kept`` increasing)."""
    k = bisect.bisect_left(kept, i_pick)
    before = kept[k - 1] if k > 0 else None
    after_k = k + 1 if k < len(kept) and kept[k] == i_pick else k
    after = kept[after_k] if after_k < len(kept) else None

    def point(i: int) -> CablePoint:
        return _cable_point(current, grasp.best_in_span(current.spans[i], enough_m=GRIPPER_ROOM_M))

    return (
        point(before) if before is not None else None,
        point(after) if after is not None else None,
    )


@dataclass(frozen=True, eq=False)
class NextAction:
    """The paper's loop step: the first pick-and-place towards the goal.

    Attributes:
        step: the first step, or ``None`` when the cable already matches the goal.
        edit_plan: the full edit plan.
        plan: the manipulation plan of the first non-keep action only.
        time_s: wall time of encode + plan + mapping [s].
    """

    step: ManipulationStep | None
    edit_plan: EditPlan
    plan: ManipulationPlan
    time_s: float


def next_action(
    current_points: np.ndarray,
    goal: Configuration | np.ndarray | tuple[int, ...] | list[int],
    graph: SpatialGraph,
    *,
    directed: bool = False,
    encode_options: EncodeOptions | None = None,
) -> NextAction:
    """Encode the current cable, plan to ``goal`` and return the first step."""
    start = time.perf_counter()
    current = encode(current_points, graph, options=encode_options)
    if isinstance(goal, Configuration):
        goal_config, goal_seq = goal, goal.vertices
    elif isinstance(goal, np.ndarray) and goal.ndim == 2:
        goal_config = encode(goal, graph, options=encode_options)
        goal_seq = goal_config.vertices
    else:
        goal_config, goal_seq = None, goal
    edit = plan_route(current.vertices, goal_seq, directed=directed, graph=graph)
    plan = manipulation_plan(
        edit, graph, current_points=current, goal_points=goal_config, max_actions=1, max_steps=1
    )
    return NextAction(
        step=plan.steps[0] if plan.steps else None,
        edit_plan=edit,
        plan=plan,
        time_s=time.perf_counter() - start,
    )
