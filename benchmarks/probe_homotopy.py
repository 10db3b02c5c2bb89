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
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import audit  # noqa: E402  (tests/audit.py: the crafted pairs)
import numpy as np  # noqa: E402
from machine import describe  # noqa: E402

from polyroute.decomposition import auto_backend, decompose  # noqa: E402
from polyroute.encoding import encode  # noqa: E402
from polyroute.errors import PolyrouteError  # noqa: E402
from polyroute.graph import SpatialGraph, build_graph  # noqa: E402
from polyroute.junction_group import Presentation, presentation  # noqa: E402
from polyroute.scene import WorkCell, available_scenes, load_scene  # noqa: E402


def junction_group(g: SpatialGraph, cells: set[int] | None = None) -> Presentation:
    """The group of ``g``'s junction complex (kept to ``cells``), as the ground rooms write it."""
    return presentation(
        g.graph if cells is None else g.graph.subgraph(cells), g.junctions.junctions
    )


def homotopic(group: Presentation, a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    """Same ends and the same freely reduced word."""
    return a[0] == b[0] and a[-1] == b[-1] and group.word(a) == group.word(b)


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
                group = groups[complex_name] = junction_group(g, cells)
                seconds = time.perf_counter() - t0
                n = g.n_cells if cells is None else len(cells) - 1
                print(
                    f"| {backend} | {name} | {complex_name} | {n} | {group.generators} | "
                    f"{group.relations} | {group.free} | {group.rank} | {seconds:.3f} |"
                )
            for pair, a, b, must_differ in audit.cable_pairs(scene):
                try:
                    va, vb = encode(a, g).vertices, encode(b, g).vertices
                except PolyrouteError:
                    continue
                same = homotopic(groups["all"], va, vb)
                if set(va) | set(vb) <= ground:
                    on_ground = str(homotopic(groups["ground"], va, vb))
                else:
                    on_ground = "off the ground"
                wrong = [same == must_differ, on_ground == str(must_differ)]
                if any(wrong) or (va != vb) != must_differ:
                    row = (backend, name, pair, must_differ, same, on_ground, va != vb)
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
