"""Benchmark the coacd decomposition backend on the bundled scenes.

Run ``python benchmarks/bench_decomposition_coacd.py`` (a few minutes on 2 cores) or with
``--scenes two_level --thresholds 0.2`` for a subset.

Columns: ``cold s`` is one ``decompose(scene, backend="coacd", cache_dir=tmp)`` call on an empty
cache (fixture pieces, CoACD, refinement, checks); ``coacd s`` the CoACD call alone; ``hulls`` the
hulls CoACD returned and ``over fix`` how many of them overlap a fixture; ``rounds`` / ``cuts``
refinement rounds and plane cuts; ``cells`` the final count after merging; ``max ov m3`` the
largest measured overlap of a cell with the fixtures; ``vol err m3`` the sum of cell volumes
minus the free volume; ``cached s`` the same ``decompose`` call again (read from the cache).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from polyroute.decomposition import decompose  # noqa: E402
from polyroute.decomposition.coacd_backend import CoacdOptions  # noqa: E402
from polyroute.scene import load_scene  # noqa: E402


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["two_level", "nist_board"])
    parser.add_argument("--thresholds", nargs="+", type=float, default=[0.05, 0.1, 0.2])
    args = parser.parse_args()

    from importlib.metadata import version

    print(f"python {platform.python_version()} on {platform.system()} {platform.machine()}")
    print(f"cpu: {cpu_model()} ({os.cpu_count()} logical cores)")
    print(", ".join(f"{p} {version(p)}" for p in ("coacd", "trimesh", "manifold3d", "numpy")))
    header = (
        f"| {'scene':<10} | {'thresh':>6} | {'cold s':>7} | {'coacd s':>7} | {'hulls':>5} | "
        f"{'over fix':>8} | {'rounds':>6} | {'cuts':>5} | {'cells':>5} | {'max ov m3':>9} | "
        f"{'vol err m3':>10} | {'cached s':>8} |"
    )
    print(header)
    print("|" + "|".join("-" * (len(part)) for part in header.split("|")[1:-1]) + "|")
    for name in args.scenes:
        scene = load_scene(name)
        for threshold in args.thresholds:
            options = CoacdOptions(threshold=threshold)
            with tempfile.TemporaryDirectory() as tmp:
                start = time.perf_counter()
                first = decompose(scene, backend="coacd", options=options, cache_dir=tmp)
                cold_s = time.perf_counter() - start
                start = time.perf_counter()
                second = decompose(scene, backend="coacd", options=options, cache_dir=tmp)
                cached_s = time.perf_counter() - start
            assert second.from_cache and len(second.cells) == len(first.cells)
            r = first.report
            print(
                f"| {name:<10} | {threshold:>6.2f} | {cold_s:>7.1f} | {r['coacd_time_s']:>7.1f} | "
                f"{r['coacd_hulls']:>5} | {r['hulls_overlapping_fixtures']:>8} | "
                f"{r['refine_rounds']:>6} | {r['refine_cuts']:>5} | {len(first.cells):>5} | "
                f"{r['max_fixture_overlap_m3']:>9.1e} | {r['volume_error_m3']:>10.1e} | "
                f"{cached_s:>8.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
