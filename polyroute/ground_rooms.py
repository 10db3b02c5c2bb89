"""Ground rooms: stretches of cable on the ground that deform into each other are one.

Mesh backends cut free space into many cells, and a cable swerving under a shelf, under a
leaning loop or across the open board passes other cells than a straight one, over several
junctions: the junction rule of :func:`polyroute.sequences.reduce_slack` leaves such a detour
(docs/encoding.md, "Ground rooms"). Here each such stretch becomes the shortest walk of its
homotopy class on the ground.

- A cell is *ground* when no fixture material lies straight below any of its points: it shares
  no ball deeper than :data:`SHADOW_DEPTH_M` with the upward shadow of any fixture piece (the
  hull of the piece and its copy lifted past the work volume; separating planes first, then the
  deepest common point by linear programming). The space under a shelf or a leaning bar is
  ground; the space over a post, a clip or a shelf is not.
- A *room* is a connected set of ground cells. Its *complex* has the room's cells as vertices,
  the graph edges among them, and the junctions among them as faces (a loop within a junction
  contracts onto its free common point). Homotopy in it never lifts the cable over a fixture,
  since every cell is ground: the two sides of a post stay apart, a swerve under a shelf or
  through a leaning loop's opening is the straight cable.
- Its *group*: generators are the edges off a spanning tree, relations the cycles of each
  junction, and a generator occurring once in a relation is eliminated (Tietze moves). Every
  walk gets a freely reduced word; walks with the same ends and word are homotopic.
- A *stretch* is a maximal run of one room's cells; its first and last cells stay. It becomes,
  of all the walks through the room with its ends and its word, the shortest, first in
  lexicographic order over both directions (so a reversed cable gives the reversed stretch).

When no relation is left after the eliminations the group is free and the words decide
homotopy exactly, so homotopic stretches become one walk; otherwise equal words are still
enough for the rewrite to be right.
"""

from __future__ import annotations

import heapq
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from polyroute.decomposition.base import ConvexCell
from polyroute.junction_group import Presentation, Word, inverse, presentation, times

if TYPE_CHECKING:
    from polyroute.graph import SpatialGraph

#: A cell sharing less depth than this with a piece's shadow is still ground [m]: mesh
#: backends leave micron overlaps along slanted faces.
SHADOW_DEPTH_M = 1e-4
#: States (cell, word) one search may visit before it gives up and keeps the stretch.
MAX_STATES = 50_000
#: Canonical stretches remembered per graph.
_KNOWN_MAX = 4096


@dataclass(frozen=True, eq=False)
class GroundRooms:
    """The rooms of a graph, with what the rewrite of a stretch needs.

    Attributes:
        room_of: the room of every ground cell.
        neighbours: the neighbours of every ground cell in its room, sorted.
        groups: per room, the group of its complex (the word of each directed edge).
    """

    room_of: dict[int, int]
    neighbours: dict[int, tuple[int, ...]]
    groups: tuple[Presentation, ...]
    known: dict[tuple[int, int, int, Word], tuple[int, ...] | None] = field(
        default_factory=dict, repr=False
    )
    reach: dict[int, dict[int, int]] = field(default_factory=dict, repr=False)

    def __bool__(self) -> bool:
        return bool(self.room_of)

    @property
    def free(self) -> tuple[bool, ...]:
        """Per room, whether its group came out free (the words decide homotopy)."""
        return tuple(group.free for group in self.groups)

    def canonical(self, sequence: Sequence[int], origin: Sequence[int]) -> tuple[list, list]:
        """Every stretch of ``sequence`` rewritten; ``origin`` follows (see the module doc).

        ``origin[k]`` is where element ``k`` starts in the caller's input; a rewritten stretch
        is never longer than the run it replaces, and its elements take origins of that run in
        order (the first keeps the first, the others that of the same cell where the order
        allows), so spans stay increasing and cover the same samples.
        """
        out: list[int] = []
        out_origin: list[int] = []
        n, i = len(sequence), 0
        room_of = self.room_of
        while i < n:
            room = room_of.get(sequence[i])
            j = i
            while room is not None and j + 1 < n and room_of.get(sequence[j + 1]) == room:
                j += 1
            stretch = tuple(sequence[i : j + 1])
            walk = self._canonical_stretch(room, stretch) if len(stretch) > 2 else stretch
            out.extend(walk)
            out_origin.extend(origin[k] for k in _aligned(walk, sequence, i, j))
            i = j + 1
        return out, out_origin

    def _canonical_stretch(self, room: int, stretch: tuple[int, ...]) -> tuple[int, ...]:
        a, b = stretch[0], stretch[-1]
        word = self.groups[room].word(stretch)
        key = (room, a, b, word)
        if key in self.known:
            walk = self.known[key]
        else:
            forward = self._first_shortest(room, a, b, word) if a <= b else None
            backward = self._first_shortest(room, b, a, inverse(word)) if b <= a else None
            if backward is not None and (forward is None or backward < forward):
                walk = backward[::-1]
            else:
                walk = forward
            if len(self.known) >= _KNOWN_MAX:
                self.known.clear()
            self.known[key] = walk
        return stretch if walk is None else walk  # None: the search gave up, the stretch stays

    def _first_shortest(self, room: int, a: int, b: int, word: Word) -> tuple[int, ...] | None:
        """The first shortest walk ``a .. b`` through ``room`` with ``word``.

        Its length comes from an A* search through (cell, word) states, guided by the hops left
        to ``b``; then a breadth-first search, neighbours in increasing order and states that
        cannot reach ``b`` within that length left out, finds the first walk of that length
        (the first parent found of a state lies on its first shortest walk; a state's first
        parent can always reach ``b`` in time if the state can). ``None``: the search gave up.
        """
        if a == b and not word:
            return (a,)
        hops = self._hops_to(b)
        length = self._shortest_length(room, a, b, word, hops)
        if length is None:
            return None
        start: tuple[int, Word] = (a, ())
        parent: dict[tuple[int, Word], tuple[int, Word] | None] = {start: None}
        layer = [start]
        for depth in range(1, length + 1):
            following: list[tuple[int, Word]] = []
            for state in layer:
                for reached in self._moves(room, state):
                    if reached in parent or depth + hops[reached[0]] > length:
                        continue
                    parent[reached] = state
                    if depth == length and reached == (b, word):
                        return _unwound(parent, reached)
                    following.append(reached)
            if len(parent) > MAX_STATES:
                return None
            layer = following
        return None

    def _moves(self, room: int, state: tuple[int, Word]):
        """The states one step from ``state`` (a cell of ``room`` and a word)."""
        u, w = state
        letters = self.groups[room].words
        for v in self.neighbours[u]:
            moved = list(w)
            times(moved, letters[(u, v)])
            yield v, tuple(moved)

    def _shortest_length(
        self, room: int, a: int, b: int, word: Word, hops: dict[int, int]
    ) -> int | None:
        """Length of the shortest walk ``a .. b`` with ``word`` (A*; ``None``: gave up)."""
        start: tuple[int, Word] = (a, ())
        best = {start: 0}
        queue = [(hops[a], 0, 0, start)]
        count = 0
        while queue:
            _, depth, _, state = heapq.heappop(queue)
            if state == (b, word) and depth > 0:
                return depth
            if best.get(state, depth) < depth:
                continue
            for reached in self._moves(room, state):
                if best.get(reached, depth + 2) <= depth + 1:
                    continue
                best[reached] = depth + 1
                count += 1
                heapq.heappush(queue, (depth + 1 + hops[reached[0]], depth + 1, count, reached))
            if len(best) > MAX_STATES:
                return None
        return None

    def _hops_to(self, b: int) -> dict[int, int]:
        """Steps from each cell of ``b``'s room to ``b`` (kept per end)."""
        hops = self.reach.get(b)
        if hops is None:
            hops = {b: 0}
            queue = deque([b])
            while queue:
                v = queue.popleft()
                for u in self.neighbours[v]:
                    if u not in hops:
                        hops[u] = hops[v] + 1
                        queue.append(u)
            if len(self.reach) >= _KNOWN_MAX:
                self.reach.clear()
            self.reach[b] = hops
        return hops


def _unwound(parent: dict, state: tuple[int, Word]) -> tuple[int, ...]:
    """The walk of cells that led the search to ``state``."""
    walk: list[int] = []
    at = state
    while at is not None:
        walk.append(at[0])
        at = parent[at]
    return tuple(walk[::-1])


def _aligned(walk: Sequence[int], sequence: Sequence[int], i: int, j: int) -> list[int]:
    """Increasing positions in ``i..j`` for the elements of ``walk`` (at most ``j + 1 - i``).

    ``i`` first, then the next position holding the same cell, if one is left with room for the
    elements after it, else the next position.
    """
    positions: list[int] = []
    for k, cell in enumerate(walk):
        if not positions:
            positions.append(i)
            continue
        lo, hi = positions[-1] + 1, j - (len(walk) - 1 - k)
        same = next((p for p in range(lo, hi + 1) if sequence[p] == cell), lo)
        positions.append(same)
    return positions


NO_ROOMS = GroundRooms({}, {}, ())


def ground_rooms(graph: SpatialGraph, junctions: Sequence[Sequence[int]]) -> GroundRooms:
    """The rooms of ``graph`` and their groups, given its junctions (maximal cell sets)."""
    return rooms_of(graph.graph, ground_cells(graph), junctions)


def rooms_of(
    adjacency: nx.Graph, ground: set[int], junctions: Sequence[Sequence[int]]
) -> GroundRooms:
    """The rooms of a cell graph whose ``ground`` cells are given (see the module doc)."""
    if not ground:
        return NO_ROOMS
    rooms = sorted(
        (sorted(c) for c in nx.connected_components(adjacency.subgraph(ground))),
        key=lambda cells: cells[0],
    )
    room_of = {c: r for r, cells in enumerate(rooms) for c in cells}
    neighbours = {
        c: tuple(sorted(v for v in adjacency.neighbors(c) if room_of.get(v) == r))
        for c, r in room_of.items()
    }
    groups = [presentation(adjacency.subgraph(cells), junctions) for cells in rooms]
    return GroundRooms(room_of, neighbours, tuple(groups))


def ground_cells(graph: SpatialGraph, depth_m: float = SHADOW_DEPTH_M) -> set[int]:
    """The cells no fixture piece lies straight below (by more than ``depth_m``)."""
    up = np.asarray(graph.T_world_board, dtype=float)[:3, 2]
    cells = graph.cells
    if not cells:
        return set()
    lo = np.array([c.vertices_m.min(axis=0) for c in cells])
    hi = np.array([c.vertices_m.max(axis=0) for c in cells])
    reach_m = float(np.ptp(np.vstack([lo, hi]) @ up)) + 1.0
    ground = np.ones(len(cells), dtype=bool)
    for _, piece in graph.fixture_pieces:
        shadow = ConvexCell.from_points(
            np.vstack([piece.vertices_m, piece.vertices_m + reach_m * up])
        )
        s_lo, s_hi = shadow.bounds_m
        meets = ((lo < s_hi - depth_m) & (hi > s_lo + depth_m)).all(axis=1) & ground
        for c in np.flatnonzero(meets):
            cell = cells[c]
            if cell.overlaps(shadow, depth_m) and cell.common_depth_m(shadow) > depth_m:
                ground[c] = False
    return {int(c) for c in np.flatnonzero(ground)}
