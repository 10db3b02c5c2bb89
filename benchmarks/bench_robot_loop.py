"""Robot-in-the-loop study trials, timed on two source trees side by side in one run.

Runs the given trials of ``polyroute study nist_board --policy modified --engine kinematic
--robot ur3`` (seed 0, the study's trial seeds) once per tree and repeat, the trees taking turns
so that they share the host's load, each in its own process with ``PYTHONPATH`` set to the tree.
Prints the machine, then per tree: the median trial wall time, the median ``follow`` time of an
accepted and of a refused step (planned; refusals answered from the follower's memory are
counted apart), and each trial's outcome, actions and refusals (which must agree between the
trees). Informative only: no test asserts a time.

    python benchmarks/bench_robot_loop.py --trees OLD_TREE NEW_TREE [--trials 2 3 5 7] [--repeat 1]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from machine import describe, host_speed_us

WORKER = """
import json, sys, time
import polyroute
from polyroute.robot import MotionFollower
from polyroute.robot import follow as follow_module
from polyroute.robot.errors import MotionPlanningError
from polyroute.scene import load_scene
from polyroute.sim.base import CableParams
from polyroute.sim.scenarios import hand_made_goals
from polyroute.studies.loop import run_trial, worker_context
from polyroute.studies.options import StudyOptions, trial_specs

follows = []
plain = MotionFollower.follow


key_of = getattr(follow_module, "_request_key", None)  # the refusal memory, where there is one


def timed(self, name, motion, *, grasp_tangent):
    known = key_of is not None and key_of(name, self.q_prev, motion, grasp_tangent) in self._refused
    t0 = time.perf_counter()
    try:
        out = plain(self, name, motion, grasp_tangent=grasp_tangent)
    except MotionPlanningError:
        follows.append(("remembered" if known else "refused", time.perf_counter() - t0))
        raise
    follows.append(("accepted", time.perf_counter() - t0))
    return out


MotionFollower.follow = timed
options = StudyOptions(scene="nist_board", trials=max(TRIALS) + 1, seed=0,
                       policies=("modified",), engine="kinematic", robot="ur3",
                       cable=CableParams())
specs = trial_specs(options, [name for name, _ in hand_made_goals(load_scene(options.scene))])
context = worker_context(options)
rows = []
for t in TRIALS:
    t0 = time.perf_counter()
    record = run_trial(context, options, specs[t], options.variants)[0]
    rows.append(dict(trial=t, wall_s=time.perf_counter() - t0, outcome=record.outcome,
                     actions=record.actions, refusals=len(record.robot_refusals)))
print(json.dumps(dict(file=polyroute.__file__, trials=rows, follows=follows)))
"""


def run_tree(tree: Path, trials: list[int]) -> dict:
    """One process on ``tree``: the trials' records and every ``follow`` call's time."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    code = WORKER.replace("TRIALS", repr(trials))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=tree, check=True, capture_output=True,
        text=True,
    ).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def _median_ms(values: list[float]) -> str:
    return f"{statistics.median(values) * 1e3:.0f}" if values else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs="+", type=Path, required=True, help="source trees")
    parser.add_argument("--trials", nargs="+", type=int, default=[2, 3, 5, 7])
    parser.add_argument("--repeat", type=int, default=1, help="runs per tree")
    args = parser.parse_args()
    results: dict[Path, list[dict]] = {tree: [] for tree in args.trees}
    started = time.perf_counter()
    for _ in range(args.repeat):
        for tree in args.trees:
            results[tree].append(run_tree(tree, args.trials))
    print(describe())
    load = os.getloadavg()[0]
    elapsed = time.perf_counter() - started
    print(f"host     : sum(range(1000)) {host_speed_us():.1f} us; load {load:.1f}; {elapsed:.0f} s")
    print(f"trials   : {args.trials} of the nist_board robot study (seed 0), x{args.repeat}")
    print()
    print("| tree | trial median s | trial total s | follow accepted ms | follow refused ms "
          "| steps (accepted/refused/remembered) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for tree, runs in results.items():
        walls = [r["wall_s"] for run in runs for r in run["trials"]]
        totals = [sum(r["wall_s"] for r in run["trials"]) for run in runs]
        follows = [f for run in runs for f in run["follows"]]
        acc = [t for kind, t in follows if kind == "accepted"]
        ref = [t for kind, t in follows if kind == "refused"]
        memo = sum(kind == "remembered" for kind, _ in follows)
        counts = f"{len(acc)}/{len(ref)}/{memo}"
        print(f"| {tree} | {statistics.median(walls):.2f} | {statistics.median(totals):.1f} "
              f"| {_median_ms(acc)} | {_median_ms(ref)} | {counts} |")  # fmt: skip
    print()
    print("| tree | trial | outcome | actions | refusals | wall s |")
    print("|---|---|---|---|---|---|")
    for tree, runs in results.items():
        for r in runs[0]["trials"]:
            print(f"| {tree} | {r['trial']} | {r['outcome']} | {r['actions']} | {r['refusals']} "
                  f"| {r['wall_s']:.2f} |")  # fmt: skip


if __name__ == "__main__":
    main()
