"""What ground rooms cost and what they fix, with and without them on the same graphs.

Run: ``python benchmarks/bench_rooms.py [--walks 200] [--draws 3000]``. For each bundled scene
and the ``layered`` and ``coacd`` backends (the ones with junctions) it prints:

- the time to build the junctions and the rooms (once per graph);
- the median time to reduce a random walk of 5-30 steps with the rooms and with the junction
  rule alone (``rooms=None``), memories cleared, interleaved in one run;
- random straight cables against a detour by a third point on the open board, with the ground
  truth of ``tests/test_decomposition_corners.py`` (the triangle encloses a tall fixture or
  not): same-routing pairs that encode apart, and pairs round a fixture that encode alike,
  with the rooms and without.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402
import test_decomposition_corners as corners_test  # noqa: E402  (the detour ground truth)
from machine import describe  # noqa: E402
from shapely.geometry import LineString, Polygon  # noqa: E402
from shapely.ops import unary_union  # noqa: E402

from polyroute.cables import random_walk  # noqa: E402
from polyroute.decomposition import auto_backend, decompose  # noqa: E402
from polyroute.encoding import encode  # noqa: E402
from polyroute.errors import PolyrouteError  # noqa: E402
from polyroute.graph import build_graph  # noqa: E402
from polyroute.ground_rooms import ground_rooms  # noqa: E402
from polyroute.junctions import junction_table  # noqa: E402
from polyroute.scene import available_scenes, load_scene  # noqa: E402
from polyroute.sequences import reduce_slack  # noqa: E402


def reduce_medians_us(graph, table, walks: list[list[int]], repeats: int = 3) -> tuple[float, ...]:
    """Median microseconds per walk with the rooms and without, interleaved ``repeats`` times."""
    bare = dataclasses.replace(table, rooms=None)
    out: dict[str, list[float]] = {"rooms": [], "none": []}
    for _ in range(repeats):
        for key, t in (("rooms", table), ("none", bare)):
            t.known.clear()
            if t.rooms:
                t.rooms.known.clear()
                t.rooms.reach.clear()
            per = []
            for walk in walks:
                t0 = time.perf_counter()
                reduce_slack(walk, t)
                per.append(time.perf_counter() - t0)
            out[key].append(statistics.median(per) * 1e6)
    return statistics.median(out["rooms"]), statistics.median(out["none"])


def detour_errors(scene, graph, draws: int) -> dict[str, list[int]]:
    """``{"rooms": [...], "none": [...]}``: same-routing pairs apart, pairs round a fixture
    alike, and the pairs judged."""
    footprints = corners_test._tall_footprints(scene)
    covered = unary_union(
        [
            Polygon(m.vertices[:, :2]).convex_hull
            for f in scene.fixtures
            for m in (f.parts_board or (f.mesh_board,))
            if m.bounds[0][2] > 1e-6 or f.kind == "mesh"
        ]
    ).buffer(0.005)
    bare = dataclasses.replace(graph.junctions, rooms=None)
    rng = np.random.default_rng(7)
    half = np.array(scene.board_size_m) / 2 - 0.01
    out = {"rooms": [0, 0, 0], "none": [0, 0, 0]}
    for _ in range(draws):
        a, b, w = rng.uniform(-half, half, size=(3, 2))
        straight, detour = LineString([a, b]), LineString([a, w, b])
        if not (
            corners_test._free(scene, straight, footprints)
            and corners_test._free(scene, detour, footprints)
        ):
            continue
        triangle = Polygon([a, w, b])
        if triangle.intersects(covered) or straight.intersects(covered):
            continue  # tunnels and overhangs: no clean ground truth in the plane
        enclosed = [f for f in footprints if triangle.contains(f)]
        if len(enclosed) != sum(triangle.intersects(f.buffer(0.002)) for f in footprints):
            continue  # a fixture half inside the triangle
        try:
            c1 = encode(corners_test._cable([a, b]), graph)
            c2 = encode(corners_test._cable([a, w, b]), graph)
        except PolyrouteError:
            continue
        for key, table in (("rooms", graph.junctions), ("none", bare)):
            apart = reduce_slack(c1.unreduced, table) != reduce_slack(c2.unreduced, table)
            out[key][0] += bool(not enclosed and apart)
            out[key][1] += bool(enclosed and not apart)
            out[key][2] += 1
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=200)
    parser.add_argument("--draws", type=int, default=3000)
    args = parser.parse_args()
    print(describe())
    print(
        "| backend | scene | table ms (rooms in it) | rooms ms | reduce us, rooms | without | "
        "same routing apart, rooms | without | round a fixture alike, rooms | without | pairs |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for backend in ("layered", "coacd"):
        for name in available_scenes():
            scene = load_scene(name)
            if backend != "coacd" and auto_backend(scene) == "coacd":
                continue  # layered refuses leaning fixtures
            graph = build_graph(decompose(scene, backend=backend), scene)
            t0 = time.perf_counter()
            table = junction_table(graph)
            t1 = time.perf_counter()
            ground_rooms(graph, table.junctions)
            t2 = time.perf_counter()
            graph.derived["junctions"] = table
            rng = np.random.default_rng(0)
            walks = [
                random_walk(graph, steps=int(rng.integers(5, 31)), rng=rng, start=-1)
                for _ in range(args.walks)
            ]
            with_rooms, without = reduce_medians_us(graph, table, walks)
            errors = detour_errors(scene, graph, args.draws)
            r, n = errors["rooms"], errors["none"]
            print(
                f"| {backend} | {name} | {(t1 - t0) * 1e3:.0f} | {(t2 - t1) * 1e3:.0f} | "
                f"{with_rooms:.0f} | {without:.0f} | {r[0]} | {n[0]} | {r[1]} | {n[1]} | {r[2]} |"
            )


if __name__ == "__main__":
    main()
