"""``polyroute demo``: the whole pipeline on a bundled work cell, ending in a meshcat page."""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from polyroute.cli.common import LoadedScene, add_scene_arguments, load, simulator_for
from polyroute.cli.plan import format_table
from polyroute.cli.route import format_robot, format_steps, plan_robot
from polyroute.encoding import Configuration, encode, read_cable
from polyroute.errors import PolyrouteError, SceneError
from polyroute.manipulation import manipulation_plan
from polyroute.routing import plan_route
from polyroute.sim.scenarios import random_cable

#: Length range of the random cables ``--seed`` draws (the study's default) [m].
DEMO_LENGTH_RANGE_M = (0.3, 0.5)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="run the whole pipeline on a bundled work cell",
        description="Decompose a work cell (cached), encode a current and a goal cable, plan "
        "the re-routing, solve the UR3's waypoints and write a meshcat page.",
    )
    add_scene_arguments(parser, positional=False)
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="draw random current and goal cables from this seed (default: the "
        "scene's bundled cables/current.csv and cables/goal.csv)",
    )
    parser.add_argument(
        "--html",
        type=Path,
        default=Path("polyroute-demo.html"),
        help="page to write (default: %(default)s)",
    )
    parser.add_argument("--no-robot", action="store_true", help="skip the UR3 stage")
    parser.set_defaults(func=run)


def demo_cables(
    loaded: LoadedScene, seed: int | None, simulator: Any
) -> tuple[Configuration, Configuration]:
    """The current and goal cables: bundled files, or one random cable's two lies from ``seed``.

    Random cables are drawn as the study draws them (:func:`polyroute.sim.scenarios.random_cable`:
    one length, 0.3-0.5 m, settled in ``simulator``), so the goal is one the cable can reach.
    """
    graph = loaded.graph
    if seed is None:
        folder = loaded.scene.folder
        files = [folder / "cables" / f"{n}.csv" for n in ("current", "goal")] if folder else []
        if not files or not all(f.is_file() for f in files):
            raise SceneError(
                f"scene {loaded.scene.name!r} has no cables/current.csv and cables/goal.csv; "
                f"pass --seed N to draw random cables instead"
            )
        return tuple(encode(read_cable(f), graph) for f in files)  # type: ignore[return-value]
    rng = np.random.default_rng(seed)
    length = float(rng.uniform(*DEMO_LENGTH_RANGE_M))
    goal = random_cable(graph, simulator, length_m=length, rng=rng)
    current = random_cable(graph, simulator, length_m=length, rng=rng)
    return current.configuration, goal.configuration


def run(args: argparse.Namespace) -> int:
    """Run ``polyroute demo``."""
    start = time.perf_counter()
    loaded = load(args)
    g = loaded.graph
    simulator = simulator_for(loaded, "kinematic")
    current, goal = demo_cables(loaded, args.seed, simulator)
    print(
        f"work cell   {loaded.scene.name}: {len(loaded.scene.fixtures)} fixtures, "
        f"{len(g.cells)} convex cells ({len(g.tunnel_vertices)} tunnel cells), "
        f"{g.graph.number_of_edges()} graph edges"
        f"{' (decomposition cached)' if loaded.decomposition.from_cache else ''}"
    )
    for name, config in (("current", current), ("goal", goal)):
        tunnels = [v for v in config.vertices if g.is_tunnel(v)]
        print(f"{name:<8}    {' '.join(map(str, config.vertices))}")
        print(
            f"{'':<8}    {config.length_m:.3f} m, {len(config)} vertices, tunnel cells: "
            f"{' '.join(map(str, tunnels)) or 'none'}"
        )
    # the compiled kernels load once per process (and compile once per machine): not planning
    t_load = time.perf_counter()
    importlib.import_module("polyroute.routing.compiled")
    load_s = time.perf_counter() - t_load
    t_plan = time.perf_counter()
    edit = plan_route(current, goal, graph=g)
    plan = manipulation_plan(edit, g, current_points=current, goal_points=goal, simulator=simulator)
    plan_ms = (time.perf_counter() - t_plan) * 1e3
    print()
    print(format_table(edit))
    print(
        f"planned in {plan_ms:.2f} ms: {len(plan.moves)} moves, {plan.n_steps} pick-and-place "
        f"steps, each move executed on the kinematic engine before the next is planned "
        f"(routing kernels loaded in {load_s:.2f} s before, once per process)"
    )
    print()
    print(format_steps(plan))
    robot_plan, robot = None, None
    if not args.no_robot and plan.steps:
        try:
            robot_plan = plan_robot(loaded, plan)
            from polyroute.robot import UR3

            robot = UR3(T_world_base=loaded.scene.T_world_base)
            print()
            print(format_robot(robot_plan))
        except PolyrouteError as exc:
            print(f"\nrobot: {exc}")
    from polyroute.viz import write_scene_html

    html = write_scene_html(
        args.html,
        scene=loaded.scene,
        decomposition=loaded.decomposition,
        graph=g,
        current=current,
        goal=goal,
        manipulation=plan,
        robot_plan=robot_plan,
        robot=robot,
        title=f"polyroute demo: {loaded.scene.name}",
    )
    print()
    print(f"wrote {html.resolve()}  (open it in a browser; it works offline)")
    print(
        f"live viewer: polyroute view {loaded.scene.name} --cable {_cable_hint(loaded, args.seed)}"
    )
    print(f"total {time.perf_counter() - start:.1f} s", file=sys.stderr)
    return 0


def _cable_hint(loaded: LoadedScene, seed: int | None) -> str:
    folder = loaded.scene.folder
    if seed is None and folder is not None:
        return f"{folder / 'cables' / 'current.csv'} --goal {folder / 'cables' / 'goal.csv'}"
    return "CURRENT.csv --goal GOAL.csv"
