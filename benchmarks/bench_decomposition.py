"""Decomposition time, cold and cached, for each backend and bundled scene.

Run: ``python benchmarks/bench_decomposition.py [--backends corners,layered,coacd] [--repeats 3]``.
Cold runs use a fresh cache folder each time; cached runs read the entry the cold run wrote.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from machine import describe  # noqa: E402

from polyroute.decomposition import decompose  # noqa: E402
from polyroute.errors import DecompositionError  # noqa: E402
from polyroute.graph import build_graph  # noqa: E402
from polyroute.scene import available_scenes, load_scene  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--backends", default="corners,layered,coacd")
    parser.add_argument("--repeats", type=int, default=3, help="cold runs per case (median)")
    args = parser.parse_args()
    print(describe())
    print()
    print(
        f"{'scene':<12} {'backend':<8} {'cells':>6} {'cold s':>9} {'cached ms':>10} "
        f"{'graph ms':>9} {'cold/cached':>12}"
    )
    for name in available_scenes():
        scene = load_scene(name)
        for backend in args.backends.split(","):
            repeats = 1 if backend == "coacd" else args.repeats
            cold, cached = [], []
            with tempfile.TemporaryDirectory() as tmp:
                for k in range(repeats):
                    folder = Path(tmp) / f"run{k}"
                    t = time.perf_counter()
                    try:
                        d = decompose(scene, backend=backend, cache_dir=folder)
                    except DecompositionError as exc:
                        print(f"{name:<12} {backend:<8} refused: {str(exc)[:60]}...")
                        break
                    cold.append(time.perf_counter() - t)
                    for _ in range(5):
                        t = time.perf_counter()
                        decompose(scene, backend=backend, cache_dir=folder)
                        cached.append(time.perf_counter() - t)
            if not cold:
                continue
            t = time.perf_counter()
            build_graph(d, scene)
            graph_ms = (time.perf_counter() - t) * 1e3
            c, w = statistics.median(cold), statistics.median(cached)
            print(
                f"{name:<12} {backend:<8} {len(d.cells):>6} {c:>9.3f} {w * 1e3:>10.2f} "
                f"{graph_ms:>9.1f} {c / w:>12.0f}"
            )


if __name__ == "__main__":
    main()
