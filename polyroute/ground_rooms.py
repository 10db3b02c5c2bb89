"""Ground rooms: stretches of cable on the ground that deform into each other are one.

Mesh backends cut free space into many cells, and a cable swerving under a shelf, under a
leaning loop or across the open board passes other cells than a straight one, over several
junctions: the junction rule of :func:`polyroute.sequences.reduce_slack` leaves such a detour
(docs/encoding.md, "Ground rooms"). Here each such stretch becomes the shortest walk of its
homotopy class on the ground.

- A cell is *ground* when no fixture material lies straight below any of its points: it meets
  the upward shadow of no fixture piece (the hull of the piece and its copy lifted past the work
  volume; :meth:`~polyroute.decomposition.base.ConvexCell.overlaps`, which errs towards
  overlap, so a doubtful cell is not ground). The space under a shelf or a leaning bar is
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

if TYPE_CHECKING:
    from polyroute.graph import SpatialGraph

Word = tuple[int, ...]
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
        neighbours: the graph neighbours of every cell of a complex, sorted.
        groups: per room, the group of its complex (the word of each directed edge).
    """

    room_of: dict[int, int]
    neighbours: dict[int, tuple[int, ...]]
    groups: tuple[Presentation, ...]
    known: dict[tuple[int, int, int, Word], tuple[int, ...] | None] = field(
        default_factory=dict, repr=False
    )
    reach: dict[tuple[int, int], dict[int, int]] = field(default_factory=dict, repr=False)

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
            backward = self._first_shortest(room, b, a, _inverse(word)) if b <= a else None
            if backward is not None and (forward is None or backward < forward):
                walk = backward[::-1]
            else:
                walk = forward
            if len(self.known) >= _KNOWN_MAX:
                self.known.clear()
            self.known[key] = walk
        return stretch if walk is None else walk  # None: the search gave up, the stretch stays

    def _first_shortest(self, room: int, a: int, b: int, word: Word) -> tuple[int, ...] | None:
        """The first shortest walk ``a .. b`` with ``word`` and inner cells in ``room``.

        Its length comes from an A* search through (cell, word) states, guided by the hops left
        to ``b``; then a breadth-first search, neighbours in increasing order and states that
        cannot reach ``b`` within that length left out, finds the first walk of that length
        (the first parent found of a state lies on its first shortest walk; a state's first
        parent can always reach ``b`` in time if the state can). ``None``: the search gave up.
        """
        if a == b and not word:
            return (a,)
        hops = self._hops_to(room, b)
        if a not in hops and a != b:
            return None
        length = self._shortest_length(room, a, b, word, hops)
        if length is None:
            return None
        start: tuple[int, Word] = (a, ())
        parent: dict[tuple[int, Word], tuple[int, Word] | None] = {start: None}
        layer = [start]
        for depth in range(1, length + 1):
            following: list[tuple[int, Word]] = []
            for state in layer:
                for reached in self._moves(room, state, b, start):
                    if reached in parent or depth + hops.get(reached[0], length + 1) > length:
                        continue
                    parent[reached] = state
                    if depth == length and reached == (b, word):
                        return _unwound(parent, reached)
                    following.append(reached)
            if len(parent) > MAX_STATES:
                return None
            layer = following
        return None

    def _moves(self, room: int, state: tuple[int, Word], b: int, start: tuple[int, Word]):
        """The states one step from ``state``: inner cells in ``room``, walks stop at ``b``."""
        u, w = state
        if state is not start and self.room_of.get(u) != room:
            return  # an end cell outside the room: walks stop there
        letters = self.groups[room].words
        for v in self.neighbours[u]:
            if v == b or self.room_of.get(v) == room:
                moved = list(w)
                _times(moved, letters[(u, v)])
                yield v, tuple(moved)

    def _shortest_length(
        self, room: int, a: int, b: int, word: Word, hops: dict[int, int]
    ) -> int | None:
        """Length of the shortest walk ``a .. b`` with ``word`` (A*; ``None``: gave up)."""
        start: tuple[int, Word] = (a, ())
        best = {start: 0}
        queue = [(hops.get(a, 0), 0, 0, start)]
        count = 0
        while queue:
            _, depth, _, state = heapq.heappop(queue)
            if state == (b, word) and depth > 0:
                return depth
            if best.get(state, depth) < depth:
                continue
            for reached in self._moves(room, state, b, start):
                if reached[0] not in hops or best.get(reached, depth + 2) <= depth + 1:
                    continue
                best[reached] = depth + 1
                count += 1
                heapq.heappush(queue, (depth + 1 + hops[reached[0]], depth + 1, count, reached))
            if len(best) > MAX_STATES:
                return None
        return None

    def _hops_to(self, room: int, b: int) -> dict[int, int]:
        """Steps from each cell to ``b`` through cells of ``room`` (kept per room and end)."""
        key = (room, b)
        hops = self.reach.get(key)
        if hops is None:
            hops = {b: 0}
            queue = deque([b])
            while queue:
                v = queue.popleft()
                for u in self.neighbours.get(v, ()):
                    if u not in hops and (v == b or self.room_of.get(v) == room):
                        hops[u] = hops[v] + 1
                        if self.room_of.get(u) == room:
                            queue.append(u)
            if len(self.reach) >= _KNOWN_MAX:
                self.reach.clear()
            self.reach[key] = hops
        return hops


def _unwound(parent: dict, state: tuple[int, Word]) -> tuple[int, ...]:
    """The walk of cells that led the search to ``state``."""
    walk: list[int] = []
    at = state
    while at is not None:
        walk.append(at[0])
        at = parent[at]
    return tuple(walk[::-1])


def _aligned(inner: Sequence[int], sequence: Sequence[int], i: int, j: int) -> list[int]:
    """Increasing positions in ``i..j`` for the elements of ``inner`` (at most ``j + 1 - i``).

    ``i`` first, then the next position holding the same cell, if one is left with room for the
    elements after it, else the next position.
    """
    positions: list[int] = []
    for k, cell in enumerate(inner):
        if not positions:
            positions.append(i)
            continue
        lo, hi = positions[-1] + 1, j - (len(inner) - 1 - k)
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
    neighbours = {c: tuple(sorted(adjacency.neighbors(c))) for c in room_of}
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
    from polyroute.decomposition.base import ConvexCell

    for _, piece in graph.fixture_pieces:
        shadow = ConvexCell.from_points(
            np.vstack([piece.vertices_m, piece.vertices_m + reach_m * up])
        )
        s_lo, s_hi = shadow.bounds_m
        meets = ((lo < s_hi - depth_m) & (hi > s_lo + depth_m)).all(axis=1) & ground
        for c in np.flatnonzero(meets):
            if cells[c].overlaps(shadow, depth_m):
                ground[c] = False
    return {int(c) for c in np.flatnonzero(ground)}


@dataclass(frozen=True)
class Presentation:
    """The group of a junction complex, as the probe and the rooms use it.

    Attributes:
        words: the freely reduced word of each directed edge (empty on the spanning tree).
        generators: edges off the spanning tree.
        relations: cycles of the junctions, before the eliminations.
        left: relations no elimination removed (none: the group is free).
    """

    words: dict[tuple[int, int], Word]
    generators: int
    relations: int
    left: int

    @property
    def free(self) -> bool:
        """No relation is left: equal words are exactly homotopic walks."""
        return not self.left

    @property
    def rank(self) -> int:
        """Generators left after the eliminations (the rank when free)."""
        return len({abs(x) for w in self.words.values() for x in w})

    def word(self, walk: Sequence[int]) -> Word:
        """The freely reduced word of ``walk`` (consecutive cells adjacent in the complex)."""
        out: list[int] = []
        for u, v in zip(walk, walk[1:], strict=False):
            _times(out, self.words[(u, v)])
        return tuple(out)


def presentation(complex_graph: nx.Graph, junctions: Sequence[Sequence[int]]) -> Presentation:
    """The group of the complex of ``complex_graph``'s cells and edges and the junctions.

    Each junction counts restricted to the complex's cells, when three or more stay connected.
    """
    parent = _bfs_parents(complex_graph, sorted(complex_graph.nodes))
    tree = {(min(u, p), max(u, p)) for u, p in parent.items() if p is not None}
    edges = sorted((min(u, v), max(u, v)) for u, v in complex_graph.edges)
    generator = {e: k + 1 for k, e in enumerate(e for e in edges if e not in tree)}

    def letters(u: int, v: int) -> Word:
        k = generator.get((min(u, v), max(u, v)))
        return () if k is None else ((k,) if u < v else (-k,))

    relations: list[list[int]] = []
    for junction in junctions:
        cells = [c for c in junction if c in complex_graph]
        if len(cells) >= 3 and nx.is_connected(complex_graph.subgraph(cells)):
            relations += _junction_cycles(complex_graph, cells, letters)
    image, left = _eliminate(relations)
    words: dict[tuple[int, int], Word] = {}
    for u, v in edges:
        out: list[int] = []
        for x in letters(u, v):
            sub = image.get(abs(x))
            _times(out, [x] if sub is None else (sub if x > 0 else _inverse(tuple(sub))))
        words[(u, v)] = tuple(out)
        words[(v, u)] = _inverse(tuple(out))
    return Presentation(words, len(generator), len(relations), len(left))


def _bfs_parents(
    graph: nx.Graph, roots: Sequence[int], allowed: set[int] | None = None
) -> dict[int, int | None]:
    """A breadth-first spanning forest, neighbours in increasing order."""
    parent: dict[int, int | None] = {}
    for root in roots:
        if root in parent:
            continue
        parent[root] = None
        queue = deque([root])
        while queue:
            u = queue.popleft()
            for v in sorted(graph.neighbors(u)):
                if v not in parent and (allowed is None or v in allowed):
                    parent[v] = u
                    queue.append(v)
    return parent


def _junction_cycles(graph: nx.Graph, cells: list[int], letters) -> list[list[int]]:
    """The words of a cycle basis of the junction's edges (each contracts in the junction)."""
    parent = _bfs_parents(graph, [cells[0]], allowed=set(cells))

    def to_root(c: int) -> list[int]:
        path = [c]
        while (up := parent[path[-1]]) is not None:
            path.append(up)
        return path

    local_tree = {(min(u, p), max(u, p)) for u, p in parent.items() if p is not None}
    cycles = []
    for i, a in enumerate(cells):
        for b in cells[i + 1 :]:
            if graph.has_edge(a, b) and (min(a, b), max(a, b)) not in local_tree:
                walk = to_root(a)[::-1] + to_root(b)
                word: list[int] = []
                for u, v in zip(walk, walk[1:], strict=False):
                    _times(word, letters(u, v))
                if cyclic := _cyclically_reduced(word):
                    cycles.append(cyclic)
    return cycles


def _eliminate(relations: list[list[int]]) -> tuple[dict[int, list[int]], list[list[int]]]:
    """Tietze moves: while a relation holds a generator once, solve it for that generator.

    Returns each eliminated generator's value (a word in the others) and the relations left.
    """
    image: dict[int, list[int]] = {}
    rels = [r for r in map(_cyclically_reduced, relations) if r]
    while True:
        best: tuple[int, int] | None = None
        for i, r in enumerate(rels):
            if best is not None and len(r) >= len(rels[best[0]]):
                continue
            counts: dict[int, int] = {}
            for x in r:
                counts[abs(x)] = counts.get(abs(x), 0) + 1
            once = next((k for k, c in counts.items() if c == 1), None)
            if once is not None:
                best = (i, once)
        if best is None:
            return image, rels
        i, k = best
        r = rels.pop(i)
        p = next(j for j, x in enumerate(r) if abs(x) == k)
        # r = before . x . after = 1, so x = before^-1 after^-1 (x = k) or its inverse
        value = list(_inverse(tuple(r[:p])) + _inverse(tuple(r[p + 1 :])))
        if r[p] < 0:
            value = list(_inverse(tuple(value)))
        value = _freely_reduced(value)

        def substitute(w: list[int], k: int = k, value: list[int] = value) -> list[int]:
            out: list[int] = []
            for x in w:
                _times(
                    out, tuple(value if x > 0 else _inverse(tuple(value))) if abs(x) == k else (x,)
                )
            return out

        rels = [r for r in (_cyclically_reduced(substitute(r)) for r in rels) if r]
        image = {j: substitute(w) for j, w in image.items()}
        image[k] = value


def _times(word: list[int], letters: Sequence[int]) -> None:
    """``word`` times ``letters``, freely reduced (``word`` is)."""
    for x in letters:
        if word and word[-1] == -x:
            word.pop()
        else:
            word.append(x)


def _freely_reduced(word: Sequence[int]) -> list[int]:
    out: list[int] = []
    _times(out, word)
    return out


def _cyclically_reduced(word: Sequence[int]) -> list[int]:
    w = _freely_reduced(word)
    i, j = 0, len(w) - 1
    while i < j and w[i] == -w[j]:
        i, j = i + 1, j - 1
    return w[i : j + 1]


def _inverse(word: Word) -> Word:
    return tuple(-x for x in reversed(word))
