"""IK and motion-planning benchmark for the UR3 (run: python benchmarks/bench_ik.py [--quick]).

Prints the machine, then per target set: success rate, median and 95th-percentile time per
solve, median and 95th-percentile iterations; then plan_motions time for a few synthetic steps.
Timings are informative only; no test asserts them.
"""

from __future__ import annotations

import argparse
import itertools
import platform
import sys
import time
from dataclasses import dataclass, field
from importlib.metadata import version

import numpy as np

from polyroute.decomposition.base import ConvexCell
from polyroute.robot import (
    UR3,
    BoardSpec,
    CollisionWorld,
    IKResult,
    RobotModel,
    grasp_yaw_candidates,
    plan_motions,
    solve_ik,
)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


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


@dataclass(frozen=True)
class Point:
    position_m: np.ndarray
    tangent: np.ndarray | None = None


@dataclass(frozen=True)
class Step:
    name: str
    pick: Point
    place: Point


@dataclass(frozen=True)
class Plan:
    steps: tuple[Step, ...]


@dataclass(frozen=True)
class Scene:
    board_size_m: tuple[float, float] = (0.38, 0.38)
    board_thickness_m: float = 0.01
    T_world_board: np.ndarray = field(default_factory=lambda: np.eye(4))


def box(lo, hi) -> ConvexCell:
    pts = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    return ConvexCell.from_points(np.array(pts, dtype=float))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer targets")
    args = parser.parse_args()
    print(f"platform : {platform.platform()}")
    print(f"cpu      : {cpu_model()}")
    print(f"python   : {sys.version.split()[0]}")
    print(f"numpy    : {np.__version__}")
    print(f"pinocchio: {version('pin')}  coal: {version('coal') if _has('coal') else '?'}")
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
