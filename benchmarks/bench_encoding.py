"""Encoding time for 100, 1,000 and 10,000 points, per location method, and next_action.

Run: ``python benchmarks/bench_encoding.py``. Cables are random walks through the bundled
board's graph realised as polylines, resampled to the stated number of input points; the
encoder's own resampling step is set so that it keeps that many samples. Medians of repeated
runs, both methods side by side in one run.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from machine import describe  # noqa: E402

from polyroute.cables import cable_through_walk, random_cable_walk  # noqa: E402
from polyroute.decomposition import decompose  # noqa: E402
from polyroute.encoding import EncodeOptions, encode, read_cable, resample  # noqa: E402
from polyroute.graph import build_graph  # noqa: E402
from polyroute.locate import locator_for  # noqa: E402
from polyroute.manipulation import next_action  # noqa: E402
from polyroute.scene import load_scene  # noqa: E402


def median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    print(describe())
    scene = load_scene("nist_board")
    with tempfile.TemporaryDirectory() as tmp:
        d = decompose(scene, cache_dir=tmp)
    graph = build_graph(d, scene)
    for method in ("grid", "fcl"):
        locator_for(graph, method)  # built once per graph, outside the timings
    rng = np.random.default_rng(0)
    polyline = cable_through_walk(graph, random_cable_walk(graph, rng, min_cells=12))
    length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
    print(f"scene    : nist_board, {len(graph.cells)} cells; cable {length:.3f} m")
    print()
    print(f"{'points':>7} {'grid ms':>9} {'fcl ms':>9} {'fcl/grid':>9} {'us/point grid':>14}")
    previous = None
    for n in (100, 1_000, 10_000):
        points, _ = resample(polyline, length / (n - 1))
        options = {m: EncodeOptions(spacing_m=length / (n - 1), method=m) for m in ("grid", "fcl")}
        repeats = 50 if n <= 1000 else 10
        grid = median_time(partial(encode, points, graph, options=options["grid"]), repeats)
        fcl = median_time(
            partial(encode, points, graph, options=options["fcl"]), max(repeats // 5, 3)
        )
        growth = "" if previous is None else f"   x{grid / previous:.1f} for x10 points"
        previous = grid
        print(
            f"{n:>7} {grid * 1e3:>9.3f} {fcl * 1e3:>9.3f} {fcl / grid:>9.1f} "
            f"{grid / n * 1e6:>14.2f}{growth}"
        )
    print()
    cur = read_cable(scene.folder / "cables" / "current.csv")
    goal = encode(read_cable(scene.folder / "cables" / "goal.csv"), graph)
    cur_len = float(np.linalg.norm(np.diff(cur, axis=0), axis=1).sum())
    cur500, _ = resample(cur, cur_len / 499)
    # a goal without tunnel moves: the current cable with its middle re-routed
    walk_rng = np.random.default_rng(1)
    walk = random_cable_walk(graph, walk_rng)
    while any(graph.is_tunnel(v) for v in walk):
        walk = random_cable_walk(graph, walk_rng)
    simple = encode(cable_through_walk(graph, walk), graph)
    for label, target in (("bundled goal (tunnel move)", goal), ("goal without tunnels", simple)):
        times = [next_action(cur500, target, graph).time_s for _ in range(200)]
        print(
            f"next_action, 500-point cable, {label}: median {statistics.median(times) * 1e3:.3f}"
            f" ms, p95 {np.percentile(times, 95) * 1e3:.3f} ms"
        )


if __name__ == "__main__":
    main()
