"""Encoding time for 100, 1,000 and 10,000 points, per path, and the closed-loop next_action.

Run: ``python benchmarks/bench_encoding.py`` (about a minute; ``--backend layered`` or
``coacd`` for another decomposition than ``corners``). With ``--baseline DIR`` (a
directory holding another checkout's ``polyroute`` package, e.g. from
``git archive <commit> polyroute | tar -x -C DIR``) that version is timed in the same run,
interleaved call by call with ours, on its own decomposition of the same scene, and its
configurations are checked to be the same as ours (where our graph has junctions, the baseline
may reduce less slack: the table then says so). Both checkouts' numba kernels are then compiled
in one child process with an empty cache (about a minute more; see
``baseline.compile_both_here``).

Cables are random walks through the bundled board's graph realised as polylines, resampled to
the stated number of input points; the encoder's own resampling step is set so that it keeps
that many samples. Columns (medians of repeated runs, all paths interleaved in one run):

* ``compiled``: the default, ``encode`` with the grid locator, resampling, location and
  refinement in one compiled call (``EncodeOptions.fast_path``);
* ``steps``: the same grid locator, step by step (``fast_path=False``): numpy resampling,
  compiled location, refinement rounds in numpy;
* ``fcl``: python-fcl's AABB tree as the broad phase, step by step;
* ``before``: the ``--baseline`` checkout's default ``encode``.

``next_action`` (encode a 500-point cable, plan to the goal, choose and realise the first move) is
timed on the bundled current cable for the bundled goal (whose first move threads a tunnel) and
for a goal without tunnels, with the three stages timed inside the same loop. A ``*`` after the
goal means the baseline's first step is not ours (a baseline from before the moves maps one edit
action: a different job, timed side by side all the same). The host line gives the
median of ``sum(range(1000))`` in this process: this machine's speed varies from run to run, and
that number says how fast it was during this one.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from baseline import active, compile_both_here, load_checkout  # noqa: E402
from machine import describe, host_speed_us  # noqa: E402

from polyroute.routing import plan_route  # noqa: E402

MODULES = ("scene", "decomposition", "graph", "encoding", "manipulation", "cables", "locate")


def load(directory: str | None) -> SimpleNamespace:
    """The pipeline modules of ours, or of the checkout in ``directory``."""
    return load_checkout(directory, MODULES)


def setup(pkg: SimpleNamespace, cache_dir: str, backend: str) -> SimpleNamespace:
    """Scene, graph (with its grid and fcl locators built) and cables for one package."""
    # the scene file of our checkout (a baseline package has no meshes/ folder beside it)
    path = str(importlib.import_module("polyroute.scene").resolve_scene_path("nist_board"))
    with active(pkg):
        scene = pkg.scene.load_scene(path)
        decomposition = pkg.decomposition.decompose(scene, backend=backend, cache_dir=cache_dir)
        graph = pkg.graph.build_graph(decomposition, scene)
        for method in ("grid", "fcl"):
            pkg.locate.locator_for(graph, method)  # built once per graph, outside the timings
    return SimpleNamespace(pkg=pkg, scene=scene, graph=graph)


def interleaved(
    fns: dict[str, object], repeats: int, before: SimpleNamespace | None = None
) -> dict[str, list[float]]:
    """Run every function once per round, ``repeats`` rounds; times in seconds.

    The function keyed ``"before"`` runs with the baseline package active (outside the timer).
    """

    def run(key: str, fn) -> float:
        with active(before.pkg) if key == "before" and before else contextlib.nullcontext():
            t = time.perf_counter()
            fn()
            return time.perf_counter() - t

    for key, fn in fns.items():
        run(key, fn)  # warm-up (compilation, caches)
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for key, fn in fns.items():
            times[key].append(run(key, fn))
    return times


def encoding_table(ours: SimpleNamespace, before: SimpleNamespace | None) -> None:
    enc = ours.pkg.encoding
    cables = ours.pkg.cables
    rng = np.random.default_rng(0)
    polyline = cables.cable_through_walk(
        ours.graph, cables.random_cable_walk(ours.graph, rng, min_cells=12)
    )
    length = float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
    junctions = len(ours.graph.junctions.junctions)
    print(
        f"scene    : nist_board, {len(ours.graph.cells)} cells, {junctions} junctions; "
        f"cable {length:.3f} m"
    )
    print()
    head = f"{'points':>7} {'compiled':>9} {'steps':>9} {'fcl':>9} {'steps/c':>8} {'fcl/c':>7}"
    if before is not None:
        head += f" {'before':>9} {'before/c':>9}"
    print("encode, median ms")
    print(head + f" {'us/point':>9}")
    for n in (100, 1_000, 10_000):
        points, _ = enc.resample(polyline, length / (n - 1))
        spacing = length / (n - 1)
        fns = {
            "compiled": lambda p=points, s=spacing: enc.encode(
                p, ours.graph, options=enc.EncodeOptions(spacing_m=s)
            ),
            "steps": lambda p=points, s=spacing: enc.encode(
                p, ours.graph, options=enc.EncodeOptions(spacing_m=s, fast_path=False)
            ),
            "fcl": lambda p=points, s=spacing: enc.encode(
                p, ours.graph, options=enc.EncodeOptions(spacing_m=s, method="fcl")
            ),
        }
        if before is not None:
            fns["before"] = lambda p=points, s=spacing, e=before.pkg.encoding: e.encode(
                p, before.graph, options=e.EncodeOptions(spacing_m=s)
            )
            ours_v = fns["compiled"]().vertices
            with active(before.pkg):
                theirs = fns["before"]().vertices
            if theirs != ours_v and not junctions:
                raise SystemExit(f"{n} points: the baseline encodes the cable differently")
            if theirs != ours_v:
                print(
                    f"        ({n} points: the baseline reduces {len(theirs)} elements to ours "
                    f"{len(ours_v)})"
                )
        repeats = 30 if n <= 1000 else 6
        t = {k: statistics.median(v) * 1e3 for k, v in interleaved(fns, repeats, before).items()}
        row = (
            f"{n:>7} {t['compiled']:>9.3f} {t['steps']:>9.3f} {t['fcl']:>9.2f} "
            f"{t['steps'] / t['compiled']:>8.1f} {t['fcl'] / t['compiled']:>7.0f}"
        )
        if before is not None:
            row += f" {t['before']:>9.3f} {t['before'] / t['compiled']:>9.1f}"
        print(row + f" {t['compiled'] / n * 1e3:>9.2f}")


def loop_case(side: SimpleNamespace, goal_points: np.ndarray | None):
    """(current 500-point cable, goal configuration) on one package's graph."""
    enc = side.pkg.encoding
    cur = enc.read_cable(side.scene.folder / "cables" / "current.csv")
    cur_len = float(np.linalg.norm(np.diff(cur, axis=0), axis=1).sum())
    cur500, _ = enc.resample(cur, cur_len / 499)
    if goal_points is None:
        goal_points = enc.read_cable(side.scene.folder / "cables" / "goal.csv")
    return cur500, enc.encode(goal_points, side.graph)


def next_action_table(ours: SimpleNamespace, before: SimpleNamespace | None) -> None:
    cables = ours.pkg.cables
    walk_rng = np.random.default_rng(1)
    walk = cables.random_cable_walk(ours.graph, walk_rng)
    while any(ours.graph.is_tunnel(v) for v in walk):
        walk = cables.random_cable_walk(ours.graph, walk_rng)
    simple = cables.cable_through_walk(ours.graph, walk)
    print()
    print("next_action, 500-point cable, median ms (p95); stages timed inside the same loop")
    head = f"{'goal':<28} {'next_action':>14} {'encode':>8} {'plan':>8} {'mapping':>8}"
    if before is not None:
        head += f" {'before':>14} {'before/ours':>12}"
    print(head)
    for label, goal_points in (("bundled goal (tunnel move)", None), ("no tunnels", simple)):
        print(next_action_row(label, goal_points, ours, before))


def next_action_row(
    label: str,
    goal_points: np.ndarray | None,
    ours: SimpleNamespace,
    before: SimpleNamespace | None,
) -> str:
    cur500, goal = loop_case(ours, goal_points)
    manip = ours.pkg.manipulation
    stages: dict[str, list[float]] = {"encode": [], "plan": [], "mapping": []}

    def chain() -> None:
        t0 = time.perf_counter()
        config = ours.pkg.encoding.encode(cur500, ours.graph)
        t1 = time.perf_counter()
        edit = plan_route(config.vertices, goal.vertices, graph=ours.graph)
        t2 = time.perf_counter()
        manip.manipulation_plan(
            edit, ours.graph, current_points=config, goal_points=goal, max_moves=1
        )
        t3 = time.perf_counter()
        for key, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            stages[key].append(dt)

    fns = {"ours": lambda: manip.next_action(cur500, goal, ours.graph), "chain": chain}
    if before is not None:
        with active(before.pkg):
            b_cur, b_goal = loop_case(before, goal_points)
        fns["before"] = lambda: before.pkg.manipulation.next_action(b_cur, b_goal, before.graph)
        a = fns["ours"]().step
        with active(before.pkg):
            b = fns["before"]().step
        if (a is None) != (b is None):
            raise SystemExit(f"{label}: only one of the baseline and ours has a first step")
        if a is not None and (a.name, a.phase) != (b.name, b.phase):
            label += " *"  # a different first step (e.g. a move against a single edit action)
    t = interleaved(fns, 300, before)
    ms = {k: statistics.median(v) * 1e3 for k, v in t.items()}
    p95 = np.percentile(t["ours"], 95) * 1e3
    st = {k: statistics.median(v) * 1e3 for k, v in stages.items()}
    row = (
        f"{label:<28} {ms['ours']:>7.3f} ({p95:.2f}) {st['encode']:>8.3f} {st['plan']:>8.3f} "
        f"{st['mapping']:>8.3f}"
    )
    if before is not None:
        bp95 = np.percentile(t["before"], 95) * 1e3
        row += f" {ms['before']:>7.3f} ({bp95:.2f}) {ms['before'] / ms['ours']:>12.1f}"
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="DIR", help="time this checkout's encoder too")
    parser.add_argument("--backend", default="corners", help="decomposition backend")
    args = parser.parse_args()
    if args.baseline:
        compile_both_here()  # the two checkouts' kernels, compiled in one process
    print(describe())
    ours_pkg = load(None)
    before_pkg = load(args.baseline) if args.baseline else None
    with tempfile.TemporaryDirectory() as tmp:
        ours = setup(ours_pkg, tmp, args.backend)
        before = setup(before_pkg, tmp + "/before", args.backend) if before_pkg else None
    print(f"host     : sum(range(1000)) takes {host_speed_us():.1f} us in this process")
    encoding_table(ours, before)
    next_action_table(ours, before)
    print(f"host     : sum(range(1000)) takes {host_speed_us():.1f} us at the end")


if __name__ == "__main__":
    main()
