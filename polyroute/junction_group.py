"""The fundamental group of a junction complex, as generators, relations and edge words.

The complex: cells as vertices, graph edges, and junctions as faces (a loop within a junction
contracts onto its free common point, docs/encoding.md). Generators are the edges off a
breadth-first spanning tree; each junction gives a cycle basis of its edges as relations; a
generator occurring once in a relation is eliminated (Tietze moves). When no relation is left the
group is free, and walks with the same ends are homotopic in the complex exactly when their
freely reduced words agree. Used by :mod:`polyroute.ground_rooms` and
``benchmarks/probe_homotopy.py``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx

Word = tuple[int, ...]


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
            times(out, self.words[(u, v)])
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
            times(out, [x] if sub is None else (sub if x > 0 else inverse(tuple(sub))))
        words[(u, v)] = tuple(out)
        words[(v, u)] = inverse(tuple(out))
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
                    times(word, letters(u, v))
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
        value = list(inverse(tuple(r[:p])) + inverse(tuple(r[p + 1 :])))
        if r[p] < 0:
            value = list(inverse(tuple(value)))
        value = _freely_reduced(value)

        def substitute(w: list[int], k: int = k, value: list[int] = value) -> list[int]:
            out: list[int] = []
            for x in w:
                times(
                    out, tuple(value if x > 0 else inverse(tuple(value))) if abs(x) == k else (x,)
                )
            return out

        rels = [r for r in (_cyclically_reduced(substitute(r)) for r in rels) if r]
        image = {j: substitute(w) for j, w in image.items()}
        image[k] = value


def times(word: list[int], letters: Sequence[int]) -> None:
    """``word`` times ``letters``, freely reduced (``word`` is)."""
    for x in letters:
        if word and word[-1] == -x:
            word.pop()
        else:
            word.append(x)


def _freely_reduced(word: Sequence[int]) -> list[int]:
    out: list[int] = []
    times(out, word)
    return out


def _cyclically_reduced(word: Sequence[int]) -> list[int]:
    w = _freely_reduced(word)
    i, j = 0, len(w) - 1
    while i < j and w[i] == -w[j]:
        i, j = i + 1, j - 1
    return w[i : j + 1]


def inverse(word: Word) -> Word:
    """The inverse of a word: letters reversed and negated."""
    return tuple(-x for x in reversed(word))
