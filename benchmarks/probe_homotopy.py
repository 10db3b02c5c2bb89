"""Exact homotopy of walks in the junction complex, and what it says of the crafted cable pairs.

Run: ``python benchmarks/probe_homotopy.py [--backend coacd ...]``. For each bundled scene and
backend this builds the 2-complex whose vertices are the cells, whose edges are the graph's
portals and whose faces are the junctions (every closed walk inside one junction contracts, see
docs/encoding.md), writes its fundamental group as generators (edges off a spanning tree) and
relations (a cycle basis of each junction), and eliminates generators that occur once in a
relation (Tietze moves). When no relation is left the group is free, and two walks with the same
ends are homotopic in the complex exactly when their freely reduced words agree. The script
prints the group per graph, then every crafted pair of ``tests/audit.py`` where that exact test
and the encoder's answer disagree with what the pair must be, also in the "ground" complex
(only the cells most of whose points have no fixture material straight below). It is a probe
for docs/encoding.md (why exact 3-D homotopy is not the configuration's notion of sameness), not
a library stage.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import deque
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import audit  # noqa: E402  (tests/audit.py: the crafted pairs)
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
from machine import describe  # noqa: E402

from polyroute.decomposition import auto_backend, decompose  # noqa: E402
from polyroute.encoding import encode  # noqa: E402
from polyroute.errors import PolyrouteError  # noqa: E402
from polyroute.graph import SpatialGraph, build_graph  # noqa: E402
from polyroute.scene import WorkCell, available_scenes, load_scene  # noqa: E402

Word = list[int]  # generator k as +k, its inverse as -k


def freely_reduced(word: Word) -> Word:
    out: Word = []
    for letter in word:
        if out and out[-1] == -letter:
            out.pop()
        else:
            out.append(letter)
    return out


def cyclically_reduced(word: Word) -> Word:
    w = freely_reduced(word)
    i, j = 0, len(w) - 1
    while i < j and w[i] == -w[j]:
        i, j = i + 1, j - 1
    return w[i : j + 1]


def inverse(word: Word) -> Word:
    return [-x for x in reversed(word)]


def _bfs_parents(graph, roots, allowed=None) -> dict[int, int | None]:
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


class JunctionGroup:
    """The fundamental groupoid of a graph's junction complex, as a presented group."""

    def __init__(self, g: SpatialGraph, cells: set[int] | None = None) -> None:
        G = g.graph if cells is None else g.graph.subgraph(cells)
        parent = _bfs_parents(G, sorted(G.nodes))
        tree = {(min(u, p), max(u, p)) for u, p in parent.items() if p is not None}
        edges = sorted((min(u, v), max(u, v)) for u, v in G.edges)
        self.generator = {e: k + 1 for k, e in enumerate(e for e in edges if e not in tree)}
        kept = [tuple(c for c in j if c in G) for j in g.junctions.junctions]
        kept = [j for j in kept if len(j) >= 3 and nx.is_connected(G.subgraph(j))]
        relations = [r for j in kept for r in self._relations(G, j)]
        self.n_relations = len(relations)
        self.image, self.left = _tietze(relations)

    def letters(self, u: int, v: int) -> Word:
        k = self.generator.get((min(u, v), max(u, v)))
        return [] if k is None else [k if u < v else -k]

    def _relations(self, G, cells: tuple[int, ...]) -> list[Word]:
        parent = _bfs_parents(G, [cells[0]], allowed=set(cells))

        def to_root(a: int) -> list[int]:
            path = [a]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])  # type: ignore[arg-type]
            return path

        local_tree = {(min(u, p), max(u, p)) for u, p in parent.items() if p is not None}
        out = []
        for a in cells:
            for b in cells:
                if a < b and G.has_edge(a, b) and (a, b) not in local_tree:
                    walk = list(reversed(to_root(a))) + to_root(b)
                    steps = zip(walk, walk[1:], strict=False)
                    word = [x for u, v in steps for x in self.letters(u, v)]
                    if word := cyclically_reduced(word):
                        out.append(word)
        return out

    @property
    def free(self) -> bool:
        return not self.left

    @property
    def rank(self) -> int:
        return len(self.generator) - len(self.image)

    def word(self, walk: tuple[int, ...]) -> Word:
        out: Word = []
        for u, v in zip(walk, walk[1:], strict=False):
            for x in self.letters(u, v):
                sub = self.image.get(abs(x))
                out += [x] if sub is None else (sub if x > 0 else inverse(sub))
        return freely_reduced(out)

    def homotopic(self, a: tuple[int, ...], b: tuple[int, ...]) -> bool:
        return a[0] == b[0] and a[-1] == b[-1] and self.word(a) == self.word(b)


def ground_cells(
    scene: WorkCell, g: SpatialGraph, rng: np.random.Generator, samples: int = 64
) -> set[int]:
    """Cells (and ``-1``) most of whose points have no fixture material straight below them
    (a downward ray of :func:`audit.material_above` from random points of each cell)."""
    points = np.vstack(
        [rng.dirichlet(np.ones(len(c.vertices_m)), size=samples) @ c.vertices_m for c in g.cells]
    )
    down = -scene.T_world_board[:3, 2]
    below = audit.material_above(scene.fixture_meshes_world(), points, down)
    share = below.reshape(len(g.cells), samples).mean(axis=1)
    return {-1, *(int(k) for k in np.flatnonzero(share < 0.5))}


def _tietze(relations: list[Word]) -> tuple[dict[int, Word], list[Word]]:
    """Eliminate, shortest relation first, a generator occurring once in it."""
    image: dict[int, Word] = {}
    rels = [r for r in map(cyclically_reduced, relations) if r]
    while True:
        best = None
        for i, r in enumerate(rels):
            counts: dict[int, int] = {}
            for x in r:
                counts[abs(x)] = counts.get(abs(x), 0) + 1
            once = [k for k, c in counts.items() if c == 1]
            if once and (best is None or len(r) < len(rels[best[0]])):
                best = (i, once[0])
        if best is None:
            return image, rels
        i, k = best
        r = rels.pop(i)
        p = next(j for j, x in enumerate(r) if abs(x) == k)
        before, after = r[:p], r[p + 1 :]
        value = freely_reduced(inverse(before) + inverse(after) if r[p] > 0 else after + before)

        def substitute(w: Word, k: int = k, value: Word = value) -> Word:
            out: Word = []
            for x in w:
                out += (value if x > 0 else inverse(value)) if abs(x) == k else [x]
            return out

        rels = [r for r in (cyclically_reduced(substitute(r)) for r in rels) if r]
        image = {j: freely_reduced(substitute(w)) for j, w in image.items()}
        image[k] = value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", action="append", choices=("corners", "layered", "coacd"))
    args = parser.parse_args()
    print(describe())
    print("| backend | scene | complex | cells | generators | relations | free | rank | s |")
    print("|---|---|---|---|---|---|---|---|---|")
    disagreements = []
    for backend in args.backend or ["corners", "layered", "coacd"]:
        for name in available_scenes():
            scene = load_scene(name)
            if backend != "coacd" and auto_backend(scene) == "coacd":
                continue  # corners and layered refuse leaning fixtures
            g = build_graph(decompose(scene, backend=backend), scene)
            ground = ground_cells(scene, g, np.random.default_rng(0))
            groups = {}
            for complex_name, cells in (("all", None), ("ground", ground)):
                t0 = time.perf_counter()
                group = groups[complex_name] = JunctionGroup(g, cells)
                seconds = time.perf_counter() - t0
                n = g.n_cells if cells is None else len(cells) - 1
                print(
                    f"| {backend} | {name} | {complex_name} | {n} | {len(group.generator)} | "
                    f"{group.n_relations} | {group.free} | {group.rank} | {seconds:.3f} |"
                )
            for pair, a, b, must_differ in audit.cable_pairs(scene):
                try:
                    va, vb = encode(a, g).vertices, encode(b, g).vertices
                except PolyrouteError:
                    continue
                homotopic = groups["all"].homotopic(va, vb)
                if set(va) | set(vb) <= ground:
                    on_ground = str(groups["ground"].homotopic(va, vb))
                else:
                    on_ground = "off the ground"
                wrong = [homotopic == must_differ, on_ground == str(must_differ)]
                if any(wrong) or (va != vb) != must_differ:
                    row = (backend, name, pair, must_differ, homotopic, on_ground, va != vb)
                    disagreements.append(row)
    print(
        "\n| backend | scene | pair | must differ | homotopic | homotopic on the ground "
        "| encodings differ |"
    )
    print("|---|---|---|---|---|---|---|")
    for row in disagreements:
        print("| " + " | ".join(map(str, row)) + " |")


if __name__ == "__main__":
    main()
