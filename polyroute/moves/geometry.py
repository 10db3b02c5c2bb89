"""Moves in the work cell: pick points, place points, via points and hold points of each step.

A :class:`~polyroute.moves.symbolic.SymbolicMove` says which stretch to re-lay; here its steps get
their points on the current cable and in the work cell:

- ``end``: grasp the cable's end (the first sample out of a tunnel cell when the end lies under
  a deck) and carry it along the goal's stretch, from the anchor outward (via points: goal
  cable samples about every 2 cm, or portal and cell points of the goal's cells), to the goal's
  end, which is under the deck when the goal ends in a tunnel cell (never beyond it); the anchor
  is the hold point.
- ``stretch``: grasp the current stretch between the anchors at its arc-length middle, carry it
  from the left anchor's portal along the goal stretch to the goal stretch's middle; the two
  anchors are the hold points.
- ``free_end``: lay the end in the staging cell, by the tunnel entrance.
- ``thread``: grasp the end, lead it through the tunnel cell (straight to the current cable's
  first sample beyond it, then its samples back to the anchor), then along the goal stretch
  from the anchor outward.
- ``restore``: grasp the end, lay it along one more goal element.
- ``stage``, ``push``, ``pull``: an end step whose way passes under a deck, split where it
  does (:mod:`polyroute.moves.push`): fingers never go under a deck, they push the end
  through and pull it on from the far side.

``variant`` (the loop's retry of a move tried before on the same configuration) puts the last
place point elsewhere in its cell: the cell's centre, then a quarter and three quarters along
the goal cable's stretch in that cell.

Hold points need arms: with ``arms`` arms one carries the grasp and the other ``arms - 1`` may
hold the cable, so a step gets at most ``arms - 1`` hold points, the anchors nearest the grasp
along the cable first; with one arm (a lone UR3) it gets none.
"""

from __future__ import annotations

import numpy as np

from polyroute.cables import portal_point
from polyroute.encoding import Configuration
from polyroute.graph import KeepOut, SpatialGraph
from polyroute.locate import locator_for
from polyroute.motion.carry import CarryOptions
from polyroute.motion.footprints import Footprints
from polyroute.moves.outside import place_out_of_disk, round_disk
from polyroute.moves.points import (
    GRIPPER_ROOM_M,
    CablePoint,
    GoalPlaces,
    Graspable,
    PlacePoint,
    cable_point,
    end_grasp,
)
from polyroute.moves.push import pushed_steps
from polyroute.moves.samples import arc_middle, element_of, simplified, stretch_m, thin
from polyroute.moves.steps import Move, MoveStep, checked_arms
from polyroute.moves.symbolic import End, SymbolicMove, SymbolicStep
from polyroute.sequences import OUTSIDE
from polyroute.transforms import inverse

#: The modelled fingers' reach from the held point (:class:`polyroute.motion.CarryOptions`) [m].
FINGER_REACH_M = CarryOptions().finger_reach_m
#: A place moved out of the robot base's disk keeps this much more than the cable's height
#: (centre line) to every fixture piece [m].
PLACE_CLEARANCE_M = 0.002


def realise(
    move: SymbolicMove,
    graph: SpatialGraph,
    *,
    current: Configuration,
    goal: Configuration | None,
    variant: int = 0,
    cable_height_m: float = 0.003,
    keep_out: KeepOut | None = None,
    arms: int = 1,
    push_under_decks: bool = True,
) -> Move:
    """The points of ``move``'s steps on ``current`` towards ``goal`` (points or ``None``).

    ``keep_out``: outside places stay out of this disk (a robot base's, see
    :meth:`SpatialGraph.outside_point`); ``None``: no robot is known. ``arms``: the arms that
    can grasp the cable; each step gets at most ``arms - 1`` hold points (none with one).
    ``push_under_decks``: split a thread step whose way passes under a deck into stage, push
    and pull where a push is predicted possible (:mod:`polyroute.moves.push`); ``False``: the
    step as one carry, which the fingers lift over the deck.

    Raises:
        ManipulationError: ``arms`` is not a positive integer.
    """
    arms = checked_arms(arms)
    realiser = _Realiser(
        move, graph, current, goal, variant, cable_height_m, keep_out, arms, push_under_decks
    )
    return Move(move, tuple(realiser), variant, realiser.slack_m())


class _Realiser:
    def __init__(
        self,
        move: SymbolicMove,
        graph: SpatialGraph,
        current: Configuration,
        goal: Configuration | None,
        variant: int,
        height_m: float,
        keep_out: KeepOut | None = None,
        arms: int = 1,
        push_under_decks: bool = True,
    ) -> None:
        self.move, self.graph, self.current, self.variant = move, graph, current, variant
        self.height_m, self.keep_out, self.arms = height_m, keep_out, arms
        self.push_under_decks = push_under_decks
        self.grasp = Graspable(current, graph, keep_out)
        self.places = GoalPlaces(graph, goal, move.reversed)
        self.points = goal is not None and len(self.places.spans) == len(move.goal)
        if self.points:
            gaps = np.linalg.norm(np.diff(self.places.samples, axis=0), axis=1)
            self.goal_arc = np.concatenate([[0.0], np.cumsum(gaps)])

    def __iter__(self):
        move = self.move
        last = len(move.steps) - 1
        tip_at: np.ndarray | None = None  # where the grasped end lies after a previous step
        samples = self.current.samples_m
        behind = samples if move.end == "head" else samples[::-1]  # the cable from the end
        for k, step in enumerate(move.steps):
            out = self._step(step, tip_at, k == last)
            parts = (out,)
            if self.push_under_decks:
                T_board_world = inverse(self.graph.T_world_board)
                parts = pushed_steps(out, self._footprints(), T_board_world,
                                     reach_m=FINGER_REACH_M, behind_m=behind,
                                     locate=self._locate)  # fmt: skip
            for part in parts:
                tip_at = part.place.position_m
                if part.pick_end is not None:  # the cable trails the end along its way
                    way = [part.place.position_m, *part.via_m[::-1], part.pick.position_m]
                    behind = np.vstack([np.array(way), behind])
                yield part

    def _locate(self, point_m: np.ndarray) -> int:
        return int(locator_for(self.graph).locate(np.asarray(point_m)[None])[0])

    def _footprints(self) -> Footprints:
        """The fixtures seen from above (board frame), for the ways under a deck.

        Made once per graph and cable height (kept in ``graph.derived``): every move of every
        decision realised on the graph sees the same footprints.
        """
        key = f"footprints at cable height {self.height_m!r}"
        if key not in self.graph.derived:
            T_board_world = inverse(self.graph.T_world_board)
            self.graph.derived[key] = Footprints(
                self.graph.fixture_pieces, T_board_world, self.height_m
            )
        return self.graph.derived[key]  # type: ignore[return-value]

    # -- steps ---------------------------------------------------------------------------------

    def _step(self, step: SymbolicStep, tip_at: np.ndarray | None, last: bool) -> MoveStep:
        move = self.move
        tunnels = self.graph.tunnel_vertices
        laid = () if step.lay is None else move.goal[step.lay[0] : step.lay[1]]
        tunnel = step.phase in ("free_end", "thread") or any(v in tunnels for v in laid)
        if step.phase == "stretch":
            pick, pick_end, offset = self._stretch_pick(), None, 0.0
            place, via = self._stretch_place(last)
            holds = self._holds((move.i1 - 1, move.i2), pick.sample)
        else:
            pick, pick_end, offset = self._tip_pick()
            if tip_at is not None:  # the end lies where the previous step put it
                pick = CablePoint(tip_at, pick.arc_length_m, pick.tangent, pick.sample, -1)
            anchor = move.i2 if move.end == "head" else move.i1 - 1
            holds = self._holds((anchor,), pick.sample)
            if step.phase == "free_end":
                place, via = self._staging(step, pick.sample)
            else:
                place, via = self._end_place(step, offset, last)
                if step.phase != "restore":
                    via = (*self._retrace(step, pick.sample), *via)
        place = self._kept_out(place)
        if self.keep_out is not None:
            via = round_disk(self.graph, pick.position_m, tuple(via), place.position_m,
                             self.keep_out)  # fmt: skip
        via = simplified(pick.position_m, via, place.position_m)
        return MoveStep(
            step.phase, pick, pick_end, place, via, holds, step.result, step.distance, tunnel
        )

    def _tip_pick(self) -> tuple[CablePoint, End | None, float]:
        """A grasp of the end and its arc length from the end.

        :func:`end_grasp`, or, when the end lies under a deck, the sample nearest the end out
        of the tunnel cell with room for the fingers (the first one out when none has).
        """
        c, head = self.current, self.move.end == "head"
        n = len(c.samples_m)
        k = 0 if head else n - 1
        vertex = int(c.sample_vertices[k])
        end: End = "head" if head else "tail"
        if vertex == OUTSIDE or self.graph.graspable_mask[vertex + 1]:
            pick, arc_m = end_grasp(c, self.graph, end, keep_out=self.keep_out)
            return pick, end, arc_m
        inward, roomy = self.grasp.room.nearest(0, n, k, GRIPPER_ROOM_M)
        if not roomy:
            order = range(n) if head else range(n - 1, -1, -1)
            inward = next((i for i in order if self.grasp.eligible[i]), k)
        arc = abs(float(c.arc_length_m[inward] - c.arc_length_m[k]))
        return cable_point(c, inward), None, arc

    def _stretch_pick(self) -> CablePoint:
        c, move = self.current, self.move
        lo, hi = c.spans[move.i1 - 1][1], c.spans[move.i2][0]
        if hi > lo:
            target = arc_middle(c.arc_length_m, lo, hi)
            k = self.grasp.best_near(lo, hi, target, enough_m=GRIPPER_ROOM_M)
        else:  # nothing between the anchors: grasp at their crossing
            a, b = c.spans[move.i1 - 1][0], c.spans[move.i2][1]
            k = self.grasp.best_near(a, b, lo, enough_m=GRIPPER_ROOM_M)
        return cable_point(c, self.grasp.nearest(k))

    def _stretch_place(self, last: bool) -> tuple[PlacePoint, tuple[np.ndarray, ...]]:
        move, g = self.move, self.move.goal
        j1, j2 = move.j1, move.j2
        if not self.points:
            if j2 > j1:
                middle = (j1 + j2 - 1) // 2
                place = self._cell_place(g[middle], g[middle - 1] if middle > 0 else None)
                via = self._cell_path(list(range(j1, middle + 1)), entry=g[j1 - 1])[:-1]
            else:
                p = portal_point(self.graph, g[j1 - 1], g[j2], height_m=self.height_m)
                place, via = PlacePoint(p, None, g[j2], "portal"), []
            return self._varied(place, None, last), tuple(via)
        spans = self.places.spans
        lo, hi = spans[j1 - 1][1], spans[j2][0]
        if hi > lo:
            k = self.places.roomy(lo, hi, target=arc_middle(self.goal_arc, lo, hi))
        else:
            k = lo
        element = element_of(spans, k)
        k = self.places.in_cell(k, spans[element], g[element])
        place = PlacePoint(self.places.samples[k], self.places.tangent(k), g[element], "goal cable")
        via = self._thinned(range(lo, k))
        return self._varied(place, element, last), via

    def _staging(self, step: SymbolicStep, tip: int) -> tuple[PlacePoint, tuple[np.ndarray, ...]]:
        """Lay the end by the tunnel entrance, carried back along the cable's own path.

        Carried back along itself the end folds the cable instead of dragging it (a pulled end
        slides the whole cable along its path). When the staging cell is not the element before
        the tunnel (that one is out of reach), the end is laid halfway from the staging cell's
        centre to its portal toward the tunnel.
        """
        c, staging = self.current, int(step.staging)  # type: ignore[arg-type]
        head = self.move.end == "head"
        i = int(step.through)  # type: ignore[arg-type]
        before = i - 1 if head else i + 1
        if 0 <= before < len(c.vertices) and c.vertices[before] == staging:
            a, b = c.spans[before]
            # by the tunnel's mouth, where open fingers fit around the end to thread it
            mouth = self.grasp.best_near(a, b, b - 1 if head else a, enough_m=GRIPPER_ROOM_M)
            indices = range(tip, mouth) if head else range(tip, mouth, -1)
            place = PlacePoint(c.samples_m[mouth], None, staging, "cell")
            return place, thin(c.samples_m, c.arc_length_m, indices)
        centre = self.graph.representative_point(staging, height_m=self.height_m)
        rest = step.result  # the cable after the step: the staging cell, then toward the tunnel
        toward = (rest[1] if head else rest[-2]) if len(rest) > 1 else c.vertices[i]
        if self.graph.has_edge(staging, toward):
            gate = portal_point(self.graph, staging, toward, height_m=self.height_m)
            centre = 0.5 * (centre + gate)
        return PlacePoint(centre, None, staging, "cell"), ()

    def _end_place(
        self, step: SymbolicStep, offset_m: float, last: bool
    ) -> tuple[PlacePoint, tuple[np.ndarray, ...]]:
        """Carry the end along ``step.lay`` outward (a thread step: once through the tunnel)."""
        move, g = self.move, self.move.goal
        a, b = step.lay  # type: ignore[misc]
        head = move.end == "head"
        through: list[np.ndarray] = []  # a thread step's retrace leads it through
        outer = a if head else b - 1  # the goal element the step ends in
        if not self.points:
            order = list(range(b - 1, a - 1, -1)) if head else list(range(a, b))
            entry = None
            if head and b < len(g):
                entry = g[b]
            elif not head and a > 0:
                entry = g[a - 1]
            cells = self._cell_path(order, entry=entry) if order else []
            inner = outer + 1 if head else outer - 1
            neighbour = g[inner] if 0 <= inner < len(g) else None
            place = cells[-1] if cells else self._cell_place(g[outer], neighbour).position_m
            vertex = g[outer] if order else (g[b] if head else g[a - 1])
            placed = PlacePoint(np.asarray(place), None, vertex, "cell")
            return self._varied(placed, None, last), (*through, *cells[:-1])
        spans, samples = self.places.spans, self.places.samples
        if head:
            lo = spans[a][0] if a > 0 else 0
            hi = spans[b - 1][1] if b > a else spans[a][0]
            k = lo
            if a == 0 and offset_m > 0:
                k = int(np.searchsorted(self.goal_arc, offset_m))
        else:
            lo = spans[a][0] if b > a else spans[b - 1][1]
            hi = spans[b - 1][1] if b > a else lo
            k = hi - 1 if b > a else lo
            if b == len(g) and offset_m > 0:
                k = int(np.searchsorted(self.goal_arc, self.goal_arc[-1] - offset_m))
        k = int(min(max(k, 0), len(samples) - 1))
        element = element_of(spans, k)
        k = self.places.in_cell(k, spans[element], g[element])
        via = self._thinned(range(hi - 1, k, -1) if head else range(lo, k))
        place = PlacePoint(samples[k], self.places.tangent(k), g[element], "goal cable")
        return self._varied(place, element, last), (*through, *via)

    def _retrace(self, step: SymbolicStep, tip: int) -> tuple[np.ndarray, ...]:
        """Current samples from the grasped end (or the tunnel's far side) back to the anchor.

        Carrying the end back along the cable's own path before laying it along the goal keeps
        the dragged stretch on the sides of the fixtures it passes, instead of pulling it
        across them in a straight line.
        """
        c, move = self.current, self.move
        n = len(c.samples_m)
        head = move.end == "head"
        anchor = c.spans[move.i2][0] if head and move.i2 < len(c.vertices) else None
        if not head and move.i1 > 0:
            anchor = c.spans[move.i1 - 1][1] - 1
        if step.phase == "thread":
            a, b = c.spans[int(step.through)]  # type: ignore[arg-type]
            tip = b if head else a - 1
        if head:
            stop = n if anchor is None else anchor
            indices = range(tip, stop)
        else:
            stop = -1 if anchor is None else anchor
            indices = range(tip, stop, -1)
        return thin(c.samples_m, c.arc_length_m, indices)

    def slack_m(self) -> float | None:
        """The current stretch's arc length less the goal stretch's (``None``: no goal points)."""
        if not self.points:
            return None
        move, c = self.move, self.current
        return stretch_m(c.arc_length_m, c.spans, move.i1, move.i2) - stretch_m(
            self.goal_arc, self.places.spans, move.j1, move.j2
        )

    # -- helpers -------------------------------------------------------------------------------

    def _holds(self, anchors: tuple[int, ...], grasped: int) -> tuple[np.ndarray, ...]:
        """Points on the graspable ``anchors`` for the ``arms - 1`` other arms.

        The anchor nearest the ``grasped`` sample along the cable first (the one whose cable
        the pull reaches first); none with one arm.
        """
        if self.arms < 2:
            return ()
        c, mask = self.current, self.graph.graspable_mask
        found = []
        for i in anchors:
            if 0 <= i < len(c.vertices) and mask[c.vertices[i] + 1]:
                k = self.grasp.best_in_span(c.spans[i], enough_m=GRIPPER_ROOM_M)
                found.append((abs(float(c.arc_length_m[k] - c.arc_length_m[grasped])), k))
        found.sort(key=lambda hold: hold[0])  # stable: the left anchor first on a tie
        return tuple(np.array(c.samples_m[k]) for _, k in found[: self.arms - 1])

    def _thinned(self, indices: range) -> tuple[np.ndarray, ...]:
        """Goal samples of ``indices`` about :data:`VIA_SPACING_M` apart (the first kept)."""
        return thin(self.places.samples, self.goal_arc, indices)

    def _cell_place(self, vertex: int, neighbour: int | None = None) -> PlacePoint:
        """A place in ``vertex``; outside, just beyond the side wall by ``neighbour``'s portal."""
        if vertex == OUTSIDE:
            near = None
            if neighbour is not None and neighbour != OUTSIDE:
                if self.graph.has_edge(neighbour, OUTSIDE):
                    near = portal_point(self.graph, neighbour, OUTSIDE, height_m=self.height_m)
                else:
                    near = self.graph.representative_point(neighbour, height_m=self.height_m)
            return PlacePoint(self.graph.outside_point(near), None, OUTSIDE, "outside")
        point = self.graph.representative_point(vertex, height_m=self.height_m)
        return PlacePoint(point, None, vertex, "cell")

    def _kept_out(self, place: PlacePoint) -> PlacePoint:
        """``place`` out of the robot base's disk (:func:`~.outside.place_out_of_disk`)."""
        if self.keep_out is None:
            return place
        return place_out_of_disk(self.graph, place, self.keep_out, retry=bool(self.variant),
                                 clear_m=self.height_m + PLACE_CLEARANCE_M)  # fmt: skip

    def _cell_path(self, order: list[int], *, entry: int | None) -> list[np.ndarray]:
        """Portal and cell points through goal elements ``order`` (from ``entry``'s portal)."""
        g, out = self.move.goal, []
        previous = entry
        for j in order:
            if previous is not None and self.graph.has_edge(previous, g[j]):
                out.append(portal_point(self.graph, previous, g[j], height_m=self.height_m))
            out.append(self._cell_place(g[j], previous).position_m)
            previous = g[j]
        return out

    def _varied(self, place: PlacePoint, element: int | None, last: bool) -> PlacePoint:
        """Variant ``v`` of the last place point: elsewhere in the same cell."""
        v = self.variant % 4 if last else 0
        if v == 0 or place.vertex == OUTSIDE or self.graph.is_tunnel(place.vertex):
            return place
        if v == 1 or element is None or not self.points:
            centre = self.graph.representative_point(place.vertex, height_m=self.height_m)
            return PlacePoint(centre, place.tangent, place.vertex, "cell")
        a, b = self.places.spans[element]
        k = a + (b - a) // 4 if v == 2 else a + (3 * (b - a)) // 4
        k = self.places.in_cell(min(max(k, a), b - 1), (a, b), place.vertex)
        return PlacePoint(
            self.places.samples[k], self.places.tangent(k), place.vertex, "goal cable"
        )
