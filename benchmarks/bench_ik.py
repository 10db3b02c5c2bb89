"""IK and motion-planning benchmark for the UR3 (run: python benchmarks/bench_ik.py [--quick]).

Prints the machine, then per target set: success rate, median and 95th-percentile time per
solve, median and 95th-percentile iterations; then plan_motions time for a few synthetic steps.
With ``--motions N``: the nist_board pipeline (bundled goals and N random start/goal pairs drawn
by ``polyroute.sim.scenarios.random_cable``, seed 16) through ``plan_motions``, one row per plan:
steps planned, max TCP deviation on line segments, max knot joint step while holding, flips
(elbow or wrist-2 sign change between knots while holding, or a knot step > 0.5 rad), wraps
(a knot step > pi), max tool tilt while holding, and contacts under an independent dense check
(every knot gap re-sampled at 0.005 rad with the exact, margin-free collision test).
``--compare`` also plans the bundled goals with a uniform margin step (the path
check before the clearance levels) in the same run; ``--budget-s S`` starts no random pair after S
seconds (the table shows how many ran). Timings are informative only; no test asserts them.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from machine import describe  # noqa: E402
from robot_stubs import Plan, Point, Scene, Step, box  # noqa: E402

from polyroute.robot import (  # noqa: E402
    UR3,
    BoardSpec,
    CollisionWorld,
    IKResult,
    RobotModel,
    grasp_yaw_candidates,
    plan_motions,
    solve_ik,
)
from polyroute.robot.link_motion import segment_samples  # noqa: E402


def random_fk_targets(robot: RobotModel, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [robot.fk(rng.uniform(robot.q_lower, robot.q_upper)) for _ in range(n)]


def board_targets(n_side: int) -> list[np.ndarray]:
    grid = np.linspace(-0.19, 0.19, n_side)
    heights = (0.005, 0.03, 0.055, 0.08, 0.10)
    rng = np.random.default_rng(1)
    out = []
    for x, y, h in itertools.product(grid, grid, heights):
        yaw = rng.uniform(0.0, np.pi)
        out.append(
            grasp_yaw_candidates(np.array([x, y, h]), np.array([np.cos(yaw), np.sin(yaw), 0.0]))[0]
        )
    return out


def run(robot: RobotModel, targets: list[np.ndarray], accept=None) -> list[IKResult]:
    return [solve_ik(robot, T, accept=accept) for T in targets]


def row(name: str, results: list[IKResult]) -> str:
    t = np.array([r.solve_time_s for r in results]) * 1e3
    it = np.array([r.iterations for r in results])
    ok = sum(r.success for r in results)
    return (
        f"| {name:<34} | {ok:>4}/{len(results):<4} {100.0 * ok / len(results):5.1f}% "
        f"| {np.median(t):7.3f} | {np.percentile(t, 95):7.3f} | {np.median(it):5.0f} "
        f"| {np.percentile(it, 95):5.0f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer targets")
    parser.add_argument(
        "--motions",
        type=int,
        default=None,
        metavar="N",
        help="only the pipeline motions: bundled goals and N random pairs",
    )
    parser.add_argument(
        "--compare",
        action="store_true",
        help="with --motions: also plan the bundled goals with a uniform margin step",
    )
    parser.add_argument(
        "--budget-s",
        type=float,
        default=None,
        help="with --motions: start no random pair after this many seconds",
    )
    parser.add_argument(
        "--no-keep-out",
        action="store_true",
        help="with --motions: outside places ignore the robot base (as before the keep-out)",
    )
    args = parser.parse_args()
    print(describe())
    print(f"pinocchio: {version('pin')}  coal: {version('coal') if _has('coal') else '?'}")
    if args.motions is not None:
        motion_table(args.motions, compare=args.compare, budget_s=args.budget_s,
                     keep_out=not args.no_keep_out)  # fmt: skip
        return
    robot = UR3()
    T = robot.T_world_base
    print(
        f"robot    : UR3, base at {T[:3, 3].round(3).tolist()} m, tcp_offset_m = "
        f"{robot.gripper.tcp_offset_m}"
    )
    n_fk, n_side = (100, 5) if args.quick else (500, 9)
    fk_targets = random_fk_targets(robot, n_fk)
    top = board_targets(n_side)
    world = CollisionWorld(robot, board=BoardSpec((0.38, 0.38), 0.01, np.eye(4)))
    print()
    head = "| target set                         | success          | med ms  | p95 ms  | it50 "
    print(head + " | it95  |")
    print("|" + "-" * 36 + "|" + "-" * 18 + "|---------|---------|-------|-------|")
    print(row("random-FK (joint space +-pi)", run(robot, fk_targets)))
    print(row(f"top-down board grid ({len(top)})", run(robot, top)))
    print(
        row(
            "top-down grid, collision-free",
            run(robot, top, accept=lambda q: not world.in_collision(q)),
        )
    )
    fixtures = (
        ("block", box((-0.03, -0.03, 0.0), (0.03, 0.03, 0.04))),
        ("post", box((0.10, 0.08, 0.0), (0.12, 0.10, 0.06))),
    )
    rng = np.random.default_rng(2)
    steps = []
    for k in range(3 if args.quick else 6):
        while True:  # pick and place points at least 3 cm from every fixture
            a, b = rng.uniform([-0.15, -0.12], [0.15, 0.15], size=(2, 2))
            pts = np.array([[*a, 0.003], [*b, 0.003]])
            if all(c.signed_distance_bound(pts).min() > 0.03 for _, c in fixtures):
                break
        ta = rng.normal(size=3)
        ta[2] = 0.0
        steps.append(
            Step(
                f"s{k}",
                Point(np.array([*a, 0.003]), ta / np.linalg.norm(ta)),
                Point(np.array([*b, 0.003])),
            )
        )
    plan_ok = []
    t0 = time.perf_counter()
    for step in steps:
        try:
            plan_ok.append(plan_motions(robot, Plan((step,)), Scene(), fixture_pieces=fixtures))
        except Exception as exc:  # noqa: BLE001 - report and go on
            print(
                f"  pick {step.pick.position_m.round(3).tolist()} place "
                f"{step.place.position_m.round(3).tolist()}: {exc}"
            )
    dt = time.perf_counter() - t0
    print()
    print(
        f"plan_motions: {len(plan_ok)}/{len(steps)} single steps planned (2 box fixtures), "
        f"{dt / len(steps) * 1e3:.0f} ms per step, "
        f"{np.mean([p.ik_solves for p in plan_ok]):.0f} IK solves per step, "
        f"min clearance {min(p.min_clearance_m for p in plan_ok) * 1e3:.1f} mm"
    )
    chain = tuple(Step(p.steps[0].step_name, *_endpoints(steps, p)) for p in plan_ok[:3])
    t0 = time.perf_counter()
    whole = plan_motions(robot, Plan(chain), Scene(), fixture_pieces=fixtures)
    print(
        f"plan_motions: {len(chain)} chained steps in {(time.perf_counter() - t0) * 1e3:.0f} ms, "
        f"{sum(len(m.waypoints) for m in whole.steps)} waypoints, "
        f"min clearance {whole.min_clearance_m * 1e3:.1f} mm"
    )


def pipeline_plans(n_random: int, keep_out=None):
    """The nist_board scene, its decomposition and a lazy (name, ManipulationPlan) iterator.

    ``keep_out``: the robot's place keep-out (``robot.keep_out(T_world_board)``).
    """
    from polyroute.cable_files import read_cable
    from polyroute.decomposition import decompose
    from polyroute.encoding import encode
    from polyroute.graph import build_graph
    from polyroute.manipulation import manipulation_plan
    from polyroute.routing import plan_route
    from polyroute.scene import load_scene
    from polyroute.sim import make_simulator
    from polyroute.sim.scenarios import random_cable

    scene = load_scene("nist_board")
    dec = decompose(scene, backend="auto")
    graph = build_graph(dec, scene)

    def sim():
        return make_simulator(scene, graph.fixture_pieces, engine="kinematic")

    def plans():
        current = encode(read_cable(scene.folder / "cables" / "current.csv"), graph)
        files = sorted((scene.folder / "goals").glob("*.csv"))
        for f in [*files, scene.folder / "cables/goal.csv"]:
            goal = encode(read_cable(f), graph)
            edit = plan_route(current, goal, graph=graph)
            plan = manipulation_plan(edit, graph, current_points=current, goal_points=goal,
                                     simulator=sim(), keep_out=keep_out)  # fmt: skip
            yield f.stem, plan
        rng = np.random.default_rng(16)
        for k in range(n_random):
            a = random_cable(graph, sim(), length_m=scene.cable_length_m, rng=rng)
            b = random_cable(graph, sim(), length_m=scene.cable_length_m, rng=rng)
            edit = plan_route(a.configuration, b.configuration, graph=graph)
            plan = manipulation_plan(edit, graph, current_points=a.points_m,
                                     goal_points=b.points_m, simulator=sim(),
                                     keep_out=keep_out)  # fmt: skip
            yield f"random_{k}", plan

    return scene, dec, plans()


def motion_metrics(robot_plan, world) -> dict[str, float]:
    """Invariants of a RobotPlan measured from its knots (see the module docstring)."""
    dev = step_hold = tilt = 0.0
    flips = wraps = contacts = 0
    for motion in robot_plan.steps:
        for _, seg in motion.segments:
            q = seg.q_path
            dq = np.abs(np.diff(q, axis=0))
            wraps += int(np.sum(dq.max(axis=1) > np.pi))
            if seg.kind == "line":
                dev = max(dev, seg.max_deviation_m)
            if seg.holding:
                step_hold = max(step_hold, float(dq.max()))
                tilt = max(tilt, seg.max_tool_tilt_rad)
                sign = np.sign(np.column_stack([q[:, 2], np.sin(q[:, 4])]))
                changed = np.any(sign[1:] != sign[:-1], axis=1) | (dq.max(axis=1) > 0.5)
                flips += int(np.sum(changed)) if seg.kind == "line" else 0
            for a, b in zip(q[:-1], q[1:], strict=True):
                contacts += sum(
                    world.in_collision(s) for s in segment_samples(a, b, max_step_rad=0.005)
                )
    return {"dev": dev, "step": step_hold, "tilt": tilt, "flips": flips, "wraps": wraps,
            "contacts": contacts}  # fmt: skip


def motion_table(
    n_random: int, *, compare: bool = False, budget_s: float | None = None, keep_out: bool = True
) -> None:
    """Print one row per pipeline plan and the totals.

    ``keep_out``: the manipulation plans keep outside places out of the UR3's place keep-out
    (``robot.keep_out``, as ``route --robot`` and ``demo`` do); ``False``: as before it.

    ``compare``: the bundled goals are also planned with a uniform margin step (clearance levels
    ``(1.0,)``, the check before the levels), in the same run. ``budget_s``: no random pair is
    started after that many seconds (the count run is printed).
    """
    from polyroute.robot import MotionOptions, MotionPlanningError

    t_start = time.perf_counter()
    from polyroute.scene import load_scene

    base_scene = load_scene("nist_board")
    robot = UR3(T_world_base=base_scene.T_world_base)
    disk = robot.keep_out(base_scene.T_world_board) if keep_out else None
    scene, dec, plans = pipeline_plans(n_random, keep_out=disk)
    world = CollisionWorld(robot, board=BoardSpec.from_scene(scene),
                           fixture_pieces=dec.fixture_pieces)  # fmt: skip
    print(f"robot    : UR3, base {scene.T_world_base[:3, 3].round(3).tolist()} m (scene [robot])")
    places = f"keep-out {disk.radius_m:.2f} m about the base axis" if disk else "no keep-out"
    print(f"places   : {places}")
    print()
    extra = " uniform s/step |" if compare else ""
    print(f"| plan | steps | planned | s/step |{extra} dev mm | hold step rad "
          "| tilt deg | flips | wraps | contacts | min clr mm |")  # fmt: skip
    print("|---|---|---|---|" + ("---|" if compare else "") + "---|---|---|---|---|---|---|")
    totals = {"plans": 0, "ok": 0, "flips": 0, "wraps": 0, "contacts": 0, "dev": 0.0}
    per_step: list[float] = []
    per_step_uniform: list[float] = []
    uniform = MotionOptions(clearance_levels=(1.0,))
    for name, plan in plans:
        if (
            budget_s is not None
            and name.startswith("random")
            and (time.perf_counter() - t_start > budget_s)
        ):
            print(f"(time budget {budget_s:.0f} s reached: random pairs after {name} not run)")
            break
        n = max(len(plan.steps), 1)
        base = ""
        if compare and not name.startswith("random"):
            t0 = time.perf_counter()
            try:
                plan_motions(robot, plan, scene, fixture_pieces=dec.fixture_pieces,
                             options=uniform)  # fmt: skip
                per_step_uniform.append((time.perf_counter() - t0) / n)
                base = f" {per_step_uniform[-1]:.2f} |"
            except MotionPlanningError as exc:
                base = f" failed {exc.step}/{exc.waypoint} |"
        elif compare:
            base = " |"
        t0 = time.perf_counter()
        totals["plans"] += 1
        try:
            rp = plan_motions(robot, plan, scene, fixture_pieces=dec.fixture_pieces)
        except MotionPlanningError as exc:
            dt = (time.perf_counter() - t0) / n
            print(f"| {name} | {len(plan.steps)} | failed at {exc.step}/{exc.waypoint} | "
                  f"{dt:.2f} |{base} | | | | | | |", flush=True)  # fmt: skip
            print(f"  {exc}", flush=True)
            continue
        dt = (time.perf_counter() - t0) / n
        per_step.append(dt)
        m = motion_metrics(rp, world)
        totals["ok"] += 1
        for key in ("flips", "wraps", "contacts"):
            totals[key] += m[key]
        totals["dev"] = max(totals["dev"], m["dev"])
        print(f"| {name} | {len(plan.steps)} | yes | {dt:.2f} |{base} "
              f"{m['dev'] * 1e3:.3f} | {m['step']:.3f} | {np.degrees(m['tilt']):.2f} | "
              f"{m['flips']} | {m['wraps']} | {m['contacts']} | {rp.min_clearance_m * 1e3:.2f} |",
              flush=True)  # fmt: skip
    print()
    print(f"planned {totals['ok']}/{totals['plans']} plans; on those: {totals['flips']} flips, "
          f"{totals['wraps']} wraps, max line deviation {totals['dev'] * 1e3:.3f} mm, "
          f"{totals['contacts']} dense-check contacts; median {np.median(per_step):.2f} s/step "
          f"(planned plans)")  # fmt: skip
    if per_step_uniform:
        print(f"bundled goals, uniform margin step: median {np.median(per_step_uniform):.2f} "
              f"s/step over {len(per_step_uniform)} planned plans")  # fmt: skip
    print(f"total {time.perf_counter() - t_start:.0f} s")


def _endpoints(steps: list[Step], planned) -> tuple[Point, Point]:
    step = next(s for s in steps if s.name == planned.steps[0].step_name)
    return step.pick, step.place


def _has(name: str) -> bool:
    try:
        version(name)
    except Exception:  # noqa: BLE001
        return False
    return True


if __name__ == "__main__":
    main()
