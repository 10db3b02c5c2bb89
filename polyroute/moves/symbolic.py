"""Moves on vertex sequences: which stretch of the cable to re-lay, and what it gives.

An edit plan's alignment splits into *blocks*: maximal runs of non-keep actions between kept
(matched) elements. Re-laying one block replaces the current stretch between its two anchors
(kept elements, or a cable end) by the goal's stretch between the same anchors::

    result = reduce_slack(current[:i1] + goal[j1:j2] + current[i2:], graph.junctions)

Both sequences are walks and the anchors match (the same vertex), so the joins are goal
edges: the result is a walk, and slack reduction keeps it one. It is the encoder's reduction,
with the graph's junctions and along the cable from its head, so a predicted configuration is
the one the cable laid that way encodes to. A move is one or a few
pick-and-place steps doing such a re-lay; every step has its predicted result (a walk) and that
result's edit distance to the goal, and a move is offered only when each step lowers it.

Kinds of move:

- ``end``: the range touches a cable end: grasp that end and lay it along the goal's stretch.
- ``stretch``: a block in the middle without tunnel elements: grasp the current stretch at its
  middle and lay it through the goal stretch, the anchors held.
- ``thread``: an end range whose current stretch passes a tunnel cell away from the end: the
  end cannot be pulled back under the deck in one lay. A ``free_end`` step lays the end by the
  tunnel entrance, a ``thread`` step leads it through the tunnel and along the goal, and
  ``restore`` steps (the ``restores`` style) lay the rest of the goal stretch one element at a time.

Each block is offered as its own move (an end move when it touches an end, a stretch re-lay in
the middle) and as the end move from the nearer end through it, which re-lays the kept
elements on the way as they are and so lowers the distance at least as much per step; with a
tunnel element in a middle block that end move (the tunnel cost model's "free the nearer end,
thread, lay back") is the only one. On equal scores an end move goes first: a loop lifted from
the middle drags its anchors unless they are held, an end does not drag the cable it leaves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

import networkx as nx

from polyroute.graph import SpatialGraph
from polyroute.routing import EditPlan, edit_distance, plan_route
from polyroute.sequences import OUTSIDE, JunctionTable, reduce_slack

MoveKind = Literal["end", "stretch", "thread"]
StepPhase = Literal["end", "stretch", "free_end", "thread", "restore", "stage", "push", "pull"]
End = Literal["head", "tail"]

#: Tiers of the ranking (lower first): the blocks of the plan's own orientation, those of the
#: other orientation, then end moves over several blocks (alternatives on a repeat).
TIER_PLAN, TIER_OTHER_DIRECTION, TIER_END_INSTEAD = 0, 1, 2


@dataclass(frozen=True)
class Block:
    """A maximal run of non-keep actions: ``current[i1:i2]`` becomes ``goal[j1:j2]``.

    The anchors are ``current[i1 - 1] = goal[j1 - 1]`` (none when the block touches the head)
    and ``current[i2] = goal[j2]`` (none when it touches the tail).
    """

    i1: int
    i2: int
    j1: int
    j2: int
    cost: int
    n: int
    m: int

    @property
    def head(self) -> bool:
        """The block starts at the cable's head (no kept element before it)."""
        return self.i1 == 0 and self.j1 == 0

    @property
    def tail(self) -> bool:
        """The block ends at the cable's tail (no kept element after it)."""
        return self.i2 == self.n and self.j2 == self.m


def blocks(plan: EditPlan) -> tuple[Block, ...]:
    """The blocks of ``plan``'s alignment, in order along the cable."""
    n, m = len(plan.current), len(plan.goal)
    out: list[Block] = []
    i_last = j_last = -1
    cost, open_ = 0, False
    for op, i, j, c in plan.alignment.tolist():
        if op == 0:  # keep
            if open_:
                out.append(Block(i_last + 1, i, j_last + 1, j, cost, n, m))
                cost, open_ = 0, False
            i_last, j_last = i, j
        else:
            cost, open_ = cost + c, True
    if open_:
        out.append(Block(i_last + 1, n, j_last + 1, m, cost, n, m))
    return tuple(out)


def relay(
    current: Sequence[int],
    goal: Sequence[int],
    i1: int,
    i2: int,
    j1: int,
    j2: int,
    junctions: JunctionTable | None = None,
) -> tuple[int, ...]:
    """``current[i1:i2]`` re-laid as ``goal[j1:j2]``, slack reduced (with ``junctions``)."""
    laid = (*current[:i1], *goal[j1:j2], *current[i2:])
    return reduce_slack(laid, junctions, reduced_prefix=i1)  # current[:i1] is reduced


@dataclass(frozen=True)
class SymbolicStep:
    """One pick and place of a move, on sequences.

    Attributes:
        phase: ``end``, ``stretch``, ``free_end``, ``thread`` or ``restore``.
        result: the predicted configuration after the step (a walk, slack reduced).
        distance: its edit distance to the goal (the plan's cost model).
        lay: ``(a, b)``: the step lays the cable along ``goal[a:b]`` (goal as oriented by the
            move), or ``None`` (a free-end step).
        through: the current element (index) whose tunnel the step leads the end out of (a
            free-end step: lays the end by).
        staging: the cell a free-end step lays the end in.
    """

    phase: StepPhase
    result: tuple[int, ...]
    distance: int
    lay: tuple[int, int] | None = None
    through: int | None = None
    staging: int | None = None


@dataclass(frozen=True)
class SymbolicMove:
    """A realisable re-lay of ``current[i1:i2]`` as ``goal[j1:j2]``, as steps.

    Attributes:
        kind: ``end``, ``stretch`` or ``thread``.
        end: the cable end grasped (``head``/``tail``), ``None`` for a stretch re-lay.
        i1, i2, j1, j2: the range, in ``current`` and in ``goal`` (the goal as oriented).
        reversed: the goal orientation the range refers to (as :attr:`EditPlan.reversed`).
        current, goal: the sequences (``goal`` as oriented).
        steps: the steps in order; the last result is the move's result.
        start_distance: the edit distance before the move.
        tier: ranking tier (:data:`TIER_PLAN` ...).
        style: ``restores`` for the thread move laying back one element at a time, else empty.
        blocks: the blocks the range covers, ``(first, last + 1)`` in the plan's block order.
    """

    kind: MoveKind
    end: End | None
    i1: int
    i2: int
    j1: int
    j2: int
    reversed: bool
    current: tuple[int, ...]
    goal: tuple[int, ...]
    steps: tuple[SymbolicStep, ...]
    start_distance: int
    tier: int = TIER_PLAN
    style: str = ""
    blocks: tuple[int, int] = field(default=(0, 0))

    @property
    def result(self) -> tuple[int, ...]:
        """The predicted configuration after the whole move."""
        return self.steps[-1].result

    @property
    def distance(self) -> int:
        """The predicted edit distance after the move."""
        return self.steps[-1].distance

    @property
    def n_steps(self) -> int:
        """Elementary pick-and-place steps."""
        return len(self.steps)

    @property
    def decrease(self) -> int:
        """Predicted lowering of the edit distance."""
        return self.start_distance - self.distance

    @property
    def score(self) -> Fraction:
        """Predicted distance decrease per elementary step."""
        return Fraction(self.decrease, self.n_steps)

    @property
    def key(self) -> tuple:
        """What identifies the move on one configuration (the loop's memory)."""
        return (
            self.kind,
            self.end,
            self.reversed,
            self.i1,
            self.i2,
            self.j1,
            self.j2,
            self.style,
        )

    @property
    def valid(self) -> bool:
        """Every step lowers the predicted distance."""
        d = self.start_distance
        for step in self.steps:
            if step.distance >= d:
                return False
            d = step.distance
        return True


class _Distances:
    """Edit distances to one goal, remembered (moves share many results)."""

    def __init__(self, goal: tuple[int, ...], tunnels: frozenset[int], directed: bool) -> None:
        self.goal, self.tunnels, self.directed = goal, tunnels, directed
        self.known: dict[tuple[int, ...], int] = {}

    def __call__(self, sequence: tuple[int, ...]) -> int:
        d = self.known.get(sequence)
        if d is None:
            d = self.known[sequence] = edit_distance(
                sequence, self.goal, tunnels=self.tunnels, directed=self.directed
            )
        return d


def candidate_moves(
    plan: EditPlan,
    graph: SpatialGraph,
    *,
    other_direction: bool = True,
    alternatives: bool = True,
) -> list[SymbolicMove]:
    """The valid moves towards ``plan.goal``, best first.

    Ranked by tier (the moves of the plan's blocks, then those of the other orientation's
    blocks, then end moves from the farther end and over several blocks), then by predicted
    distance decrease per elementary step, then end moves before stretch re-lays, then by
    position along the cable (the first first) and by fewer steps.

    Args:
        plan: the edit plan (its cost model: ``plan.tunnels``; its orientation).
        graph: the spatial graph (tunnel cells: the physics needs threading whatever the costs).
        other_direction: also offer the moves of the other goal orientation (undirected cables).
        alternatives: also offer end moves over several blocks.
    """
    goal_as_given = plan.goal[::-1] if plan.reversed else plan.goal
    distance = _Distances(goal_as_given, plan.tunnels, plan.directed)
    start = distance(plan.current)
    plans = [(plan, TIER_PLAN)]
    if other_direction and not plan.directed:
        flipped = plan_route(
            plan.current, plan.goal[::-1], tunnels=plan.tunnels, directed=True, reduce_slack=False
        )
        plans.append((flipped, TIER_OTHER_DIRECTION))
    seen: set[tuple] = set()
    out: list[SymbolicMove] = []
    for p, tier in plans:
        rev = plan.reversed != (p is not plan)
        for move in _plan_moves(p, rev, graph, distance, start, tier, alternatives):
            if move.valid and move.key not in seen:
                seen.add(move.key)
                out.append(move)
    out.sort(key=lambda mv: (mv.tier, -mv.score, mv.kind == "stretch", mv.i1, mv.n_steps, mv.i2))
    return out


def _plan_moves(
    plan: EditPlan,
    rev: bool,
    graph: SpatialGraph,
    distance: _Distances,
    start: int,
    tier: int,
    alternatives: bool,
) -> list[SymbolicMove]:
    cur, gol = plan.current, plan.goal
    n, m = len(cur), len(gol)
    tunnels = graph.tunnel_vertices
    bl = blocks(plan)
    out: list[SymbolicMove] = []

    def end_range(i1: int, i2: int, j1: int, j2: int, end: End, t: int, span: tuple[int, int]):
        return _end_moves(cur, gol, i1, i2, j1, j2, end, graph, distance, start, t, rev, span)

    for b_index, b in enumerate(bl):
        span = (b_index, b_index + 1)
        if b.head or b.tail:
            for end in ("head", "tail"):
                if (end == "head" and b.head) or (end == "tail" and b.tail):
                    out.extend(end_range(b.i1, b.i2, b.j1, b.j2, end, tier, span))
            continue
        stretch_tunnels = any(v in tunnels for v in cur[b.i1 : b.i2]) or any(
            v in tunnels for v in gol[b.j1 : b.j2]
        )
        if not stretch_tunnels:
            result = relay(cur, gol, b.i1, b.i2, b.j1, b.j2, graph.junctions)
            step = SymbolicStep("stretch", result, distance(result), lay=(b.j1, b.j2))
            out.append(
                SymbolicMove(
                    "stretch",
                    None,
                    b.i1,
                    b.i2,
                    b.j1,
                    b.j2,
                    rev,
                    cur,
                    gol,
                    (step,),
                    start,
                    tier,
                    blocks=span,
                )
            )
        # an end move from the nearer end through the block (the only way with a tunnel in it;
        # without, it does not pull the anchors as a lifted loop does), the far end's later
        head_first = b.i1 <= n - b.i2
        for end in ("head", "tail") if head_first else ("tail", "head"):
            t = tier if end == ("head" if head_first else "tail") else TIER_END_INSTEAD
            if end == "head":
                out.extend(end_range(0, b.i2, 0, b.j2, "head", t, (0, b_index + 1)))
            else:
                out.extend(end_range(b.i1, n, b.j1, m, "tail", t, (b_index, len(bl))))
    if alternatives:
        # end moves over several blocks: from the head through block k, from block k to the tail
        for k, b in enumerate(bl):
            if not b.head:
                out.extend(end_range(0, b.i2, 0, b.j2, "head", TIER_END_INSTEAD, (0, k + 1)))
            if not b.tail:
                out.extend(end_range(b.i1, n, b.j1, m, "tail", TIER_END_INSTEAD, (k, len(bl))))
        if bl:
            for end in ("head", "tail"):
                out.extend(end_range(0, n, 0, m, end, TIER_END_INSTEAD, (0, len(bl))))
    return out


def _end_moves(
    cur: tuple[int, ...],
    gol: tuple[int, ...],
    i1: int,
    i2: int,
    j1: int,
    j2: int,
    end: End,
    graph: SpatialGraph,
    distance: _Distances,
    start: int,
    tier: int,
    rev: bool,
    span: tuple[int, int],
) -> list[SymbolicMove]:
    """End moves over ``cur[i1:i2]`` -> ``gol[j1:j2]`` grasping ``end`` (the range touches it).

    Worked out with the grasped end as the head (the sequences mirrored for the tail), so
    the range is ``[0, i2) -> [0, j2)`` there.
    """
    n, m = len(cur), len(gol)
    if end == "head":
        ch, gh, hi2, hj2 = cur, gol, i2, j2
    else:
        ch, gh, hi2, hj2 = cur[::-1], gol[::-1], n - i1, m - j1

    def back(seq: tuple[int, ...]) -> tuple[int, ...]:
        return seq if end == "head" else seq[::-1]

    def lay(a: int, b: int) -> tuple[int, int]:  # head-frame goal range -> move's goal range
        return (a, b) if end == "head" else (m - b, m - a)

    def through(i: int) -> int:
        return i if end == "head" else n - 1 - i

    def step(phase: StepPhase, laid: Sequence[int], kept: Sequence[int], **kw) -> SymbolicStep:
        # the end laid along ``laid``, then the kept rest of the cable: each is reduced already
        # (a stretch of a configuration, or a shortest path); reduced from the cable's head
        seq = back((*laid, *kept))
        prefix = len(laid) if end == "head" else len(kept)
        result = reduce_slack(seq, graph.junctions, reduced_prefix=prefix)
        return SymbolicStep(phase, result, distance(result), **kw)

    def move(kind: MoveKind, steps: list[SymbolicStep], style: str = "") -> SymbolicMove:
        return SymbolicMove(
            kind, end, i1, i2, j1, j2, rev, cur, gol, tuple(steps), start, tier, style, span
        )

    rest = ch[hi2:]
    deep = [i for i in range(1, hi2) if ch[i] in graph.tunnel_vertices]
    if not deep:
        return [move("end", [step("end", gh[:hj2], rest, lay=lay(0, hj2))])]
    # the end must come back under a deck: lay it by the deepest tunnel's entrance, thread it
    # (the laying-by is left out when it would not lower the distance: then the one step leads
    # the end out through the tunnel and along the goal)
    i_t = deep[-1]
    free: list[SymbolicStep] = []
    if i_t >= 2:
        path = _staging_path(graph, ch[i_t - 1], ch[i_t])
        laid_by = step("free_end", path[:-1], ch[i_t:], staging=path[0], through=through(i_t))
        if laid_by.distance < start:
            free.append(laid_by)
    compact = step("thread", gh[:hj2], rest, lay=lay(0, hj2), through=through(i_t))
    out = [move("thread", [*free, compact])]
    j_s = max(0, hj2 - (hi2 - i_t))
    if j_s > 0:  # lay back one element at a time, as the tunnel cost model counts
        first = step("thread", gh[j_s:hj2], rest, lay=lay(j_s, hj2), through=through(i_t))
        steps = [*free, first]
        for t in range(1, j_s + 1):
            laid = gh[j_s - t : hj2]
            steps.append(step("restore", laid, rest, lay=lay(j_s - t, j_s - t + 1)))
        out.append(move("thread", steps, "restores"))
    return out


def _staging_path(graph: SpatialGraph, preferred: int, tunnel: int) -> list[int]:
    """Walk from the cell a freed end is laid in to ``tunnel`` (``tunnel`` last).

    The cell is ``preferred`` (the element before the tunnel) when a gripper can reach it from
    above, else the reachable cell fewest hops from the tunnel (the lowest number on a tie).
    """
    mask = graph.graspable_mask
    if mask[preferred + 1]:
        return [preferred, tunnel]
    hops = nx.single_source_shortest_path(graph.graph, tunnel)
    reachable = [v for v in hops if v != OUTSIDE and mask[v + 1]]
    if not reachable:
        return [preferred, tunnel]
    best = min(reachable, key=lambda v: (len(hops[v]), v))
    return hops[best][::-1]
