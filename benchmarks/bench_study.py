"""Benchmark study throughput: trials per minute, locally (1 and 2 workers) and on Dask.

Run ``python benchmarks/bench_study.py`` (a few minutes) or ``--quick`` (8 trials each);
``--engines kinematic,mujoco`` chooses the engines (default both; the kinematic engine runs
``--kinematic-trials`` trials, default 200, as it is about 100x faster).

Every configuration runs the same trials (seed 0) of the ``modified`` policy on the bundled
NIST board with the engine's defaults (MuJoCo: 24 capsules, 2 ms steps) and an action cap of
30, into a fresh temporary folder; the rate counts trials per wall-clock minute, process
start-up (spawn) and the workers' scene/graph/simulator set-up included. The Dask rows use a
two-worker ``distributed.LocalCluster`` (one thread per worker process) started here.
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

from polyroute.studies import StudyOptions, run_study  # noqa: E402


def _rate(options: StudyOptions, **kwargs) -> tuple[float, float, int]:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        summary = run_study(options, folder, plots=False, **kwargs)
        wall = time.perf_counter() - start
    matched = sum(v["matched"] for v in summary["variants"].values())
    return options.trials / wall * 60.0, wall, matched


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="8 trials per configuration")
    parser.add_argument("--trials", type=int, default=None, help="MuJoCo trials per row")
    parser.add_argument("--kinematic-trials", type=int, default=200)
    parser.add_argument("--engines", default="kinematic,mujoco")
    args = parser.parse_args()
    trials = args.trials or (8 if args.quick else 24)
    print(
        f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; modified policy, cap 30"
    )
    print(
        f"{'engine':<10}{'configuration':<30}{'trials':>7}{'trials/min':>11}{'wall s':>9}"
        f"{'matched':>9}"
    )
    try:
        import distributed
    except ImportError:
        distributed = None
        print("dask.distributed is not installed: Dask rows skipped")
    for engine in args.engines.split(","):
        n = args.kinematic_trials if engine == "kinematic" else trials
        options = StudyOptions(trials=n, policies=("modified",), max_actions=30, engine=engine)
        rows = [("local, 1 worker", {"workers": 1}), ("local, 2 workers", {"workers": 2})]
        for label, kwargs in rows:
            rate, wall, matched = _rate(options, **kwargs)
            print(f"{engine:<10}{label:<30}{n:>7}{rate:>11.1f}{wall:>9.1f}{matched:>9}")
        if distributed is None:
            continue
        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            rate, wall, matched = _rate(options, dask_client=client)
        label = "dask LocalCluster, 2 workers"
        print(f"{engine:<10}{label:<30}{n:>7}{rate:>11.1f}{wall:>9.1f}{matched:>9}")


if __name__ == "__main__":
    main()
