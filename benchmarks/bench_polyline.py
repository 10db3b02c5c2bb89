"""simplify_polyline against its one-end-at-a-time definition, side by side.

``python benchmarks/bench_polyline.py``: random walks of 50 to 800 knots (3 mm steps with 1 mm
wiggle, the finger profiles' kind) and straight runs, at the fingers' 0.5 mm tolerance; prints
the machine and a table of medians.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from machine import describe, host_speed_us

from polyroute.motion.polyline import simplify_polyline


def greedy(points: np.ndarray, tol_m: float) -> np.ndarray:
    """The definition: one candidate end at a time (the loop simplify_polyline replaced)."""
    keep, anchor = [0], 0
    for j in range(2, len(points)):
        a, b = points[anchor], points[j]
        inner = points[anchor + 1 : j]
        ab = b - a
        t = np.clip((inner - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        if np.linalg.norm(a + t[:, None] * ab - inner, axis=1).max() > tol_m:
            anchor = j - 1
            keep.append(anchor)
    if len(points) > 1:
        keep.append(len(points) - 1)
    return np.array(keep)


def _median_ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(describe())
    print(f"host     : sum(range(1000)) {host_speed_us():.1f} us")
    print()
    print("| input | knots | kept | definition ms | simplify_polyline ms | ratio |")
    print("|---|---|---|---|---|---|")
    for kind in ("wiggle", "straight"):
        for n in (50, 200, 800):
            wiggle = 0.001 if kind == "wiggle" else 0.0
            steps = rng.normal(size=(n, 3)) * wiggle + np.array([0.003, 0.0, 0.0])
            points = np.cumsum(steps, axis=0)
            kept = simplify_polyline(points, 5e-4)
            assert np.array_equal(kept, greedy(points, 5e-4))
            old = _median_ms(lambda p=points: greedy(p, 5e-4), args.repeat)
            new = _median_ms(lambda p=points: simplify_polyline(p, 5e-4), args.repeat)
            print(f"| {kind} | {n} | {len(kept)} | {old:.3f} | {new:.3f} | {old / new:.1f}x |")


if __name__ == "__main__":
    main()
