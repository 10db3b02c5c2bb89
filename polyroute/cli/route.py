"""``polyroute route SCENE CURRENT GOAL``: encode, plan and map a re-routing onto the cable."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from polyroute.cli.common import (
    LoadedScene,
    add_arms_argument,
    add_scene_arguments,
    arms_for,
    load,
    positive_int,
    print_json,
    progress_for,
    simulator_for,
)
from polyroute.cli.plan import format_table, plan_to_json
from polyroute.encoding import Configuration, configuration_from_string, encode, read_cable
from polyroute.manipulation import DEFAULT_MAX_MOVES, ManipulationPlan, manipulation_plan
from polyroute.progress import ProgressCallback, no_progress
from polyroute.routing import plan_route
from polyroute.sequences import check_walk
from polyroute.sim import ENGINES


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``route`` subcommand."""
    parser = subparsers.add_parser(
        "route",
        help="plan the pick-and-place steps from a current to a goal cable",
        description="Encode CURRENT (cable points file), plan to GOAL (a cable points file or "
        "a configuration such as '-1 4 7 -1') and print the pick-and-place steps of its "
        "moves: each move is executed on a cable simulator and the next one planned on the "
        "cable it left.",
    )
    add_scene_arguments(parser)
    parser.add_argument("current", metavar="CURRENT", help="current cable points file")
    parser.add_argument("goal", metavar="GOAL", help="goal cable points file or configuration")
    parser.add_argument(
        "--directed",
        action="store_true",
        help="the cable has a fixed head and tail: do not try the reversed goal",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="kinematic",
        help="cable simulator the moves are executed on, one after the other, each planned on "
        "the cable the previous one left (default: kinematic, a pick and place does what it "
        "says; mujoco: physics)",
    )
    parser.add_argument(
        "--max-moves",
        type=positive_int,
        default=DEFAULT_MAX_MOVES,
        help="stop after this many moves (default: %(default)s)",
    )
    parser.add_argument(
        "--robot",
        choices=("ur3",),
        default=None,
        help="also solve the arm's joint waypoints for every step",
    )
    add_arms_argument(parser)
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def goal_argument(
    text: str, loaded: LoadedScene, *, name: str = "goal"
) -> Configuration | tuple[int, ...]:
    """A goal given as a cable file (encoded) or as a configuration string, checked to be a walk.

    Raises:
        EncodingError: the file cannot be read or encoded, or a token is not a vertex.
        RoutingError: the configuration is not a walk in the scene's graph.
    """
    path = Path(text)
    if path.suffix.lower() in (".npy", ".csv", ".json") or path.is_file():
        return checked_cable(path, loaded, name=name)
    return check_walk(configuration_from_string(text, name=name), loaded.graph, name=name)


def checked_cable(path: str | Path, loaded: LoadedScene, *, name: str) -> Configuration:
    """Encode the cable points file ``path``, checked to be a walk in the graph."""
    configuration = encode(read_cable(path), loaded.graph)
    check_walk(configuration.vertices, loaded.graph, name=f"{name} ({path})")
    return configuration


def step_rows(plan: ManipulationPlan) -> list[dict[str, Any]]:
    """One JSON-able row per pick-and-place step."""

    def point(p: Any) -> list[float]:
        return np.round(np.asarray(p, dtype=float), 5).tolist()

    return [
        {
            "name": s.name,
            "move": s.move_index,
            "kind": s.kind,
            "phase": s.phase,
            "pick_m": point(s.pick.position_m),
            "pick_end": s.pick_end,
            "pick_vertex": s.pick.vertex,
            "place_m": point(s.place.position_m),
            "place_vertex": s.place.vertex,
            "place_source": s.place.source,
            "via_m": [point(v) for v in s.via_m],
            "hold_m": [point(h) for h in s.hold_m],
            "predicted": list(s.predicted),
            "predicted_distance": s.predicted_distance,
            "executed": None if s.executed is None else list(s.executed),
            "tunnel": s.tunnel,
            "description": s.description,
        }
        for s in plan.steps
    ]


def plan_summary(plan: ManipulationPlan) -> dict[str, Any]:
    """The plan's outcome, JSON-able."""
    return {
        "moves": len(plan.moves),
        "steps": plan.n_steps,
        "reached_goal": plan.reached_goal,
        "final": list(plan.final),
        "stopped": plan.stopped,
        "simulated": plan.simulated,
        "arms": plan.arms,
        "robot_refusals": list(plan.refusals),
    }


def format_steps(plan: ManipulationPlan) -> str:
    """The steps as a readable table (positions in millimetres), then the outcome."""

    def mm(p: np.ndarray) -> str:
        return "(" + ", ".join(f"{v * 1000:6.1f}" for v in p) + ")"

    lines = [f"{'step':<7} {'phase':<9} {'pick [mm]':<26} {'place [mm]':<26} what"]
    for s in plan.steps:
        lines.append(
            f"{s.name:<7} {s.phase:<9} {mm(s.pick.position_m):<26} "
            f"{mm(s.place.position_m):<26} {s.description}"
        )
        if s.executed is not None and not s.as_predicted:
            lines.append(f"{'':<7} executed: {' '.join(map(str, s.executed))} (re-planned)")
    outcome = "reaches the goal" if plan.reached_goal else f"stops: {plan.stopped}"
    how = "executed on the simulator" if plan.simulated else "predicted"
    arms = f"{plan.arms} arm{'s' if plan.arms > 1 else ''}"
    lines.append(
        f"{len(plan.moves)} moves, {plan.n_steps} pick-and-place steps ({how}, {arms}); {outcome}"
    )
    return "\n".join(lines)


def robot_rows(robot_plan: Any) -> list[dict[str, Any]]:
    """Joint waypoints per step, JSON-able."""
    return [
        {
            "step": motion.step_name,
            "waypoints": [
                {
                    "name": w.name,
                    "q_rad": np.round(w.q, 5).tolist(),
                    "tcp_m": np.round(w.T_world_tcp[:3, 3], 5).tolist(),
                    "min_clearance_m": round(float(w.min_clearance_m), 5),
                }
                for w in motion.waypoints
            ],
            "trajectory": trajectory_row(motion),
        }
        for motion in robot_plan.steps
    ]


#: The JSON carries every this many control periods' sample (8 ms -> 40 ms) and every rest.
JSON_SAMPLE_EVERY = 5


def trajectory_row(motion: Any) -> dict[str, Any] | None:
    """A step's timed trajectory, JSON-able: duration, waypoint times and (t, q) samples."""
    from polyroute.robot.timing import waypoint_times_s

    tr = motion.trajectory
    if tr is None:
        return None
    rests = np.rint(tr.rest_t_s / tr.control_period_s).astype(int)
    keep = np.unique(np.r_[np.arange(0, len(tr.t_s), JSON_SAMPLE_EVERY), rests])
    return {
        "duration_s": round(float(tr.duration_s), 3),
        "control_period_s": tr.control_period_s,
        "sample_every": JSON_SAMPLE_EVERY,
        "waypoint_t_s": np.round(waypoint_times_s(motion), 3).tolist(),
        "t_s": np.round(tr.t_s[keep], 3).tolist(),
        "q_rad": np.round(tr.q[keep], 5).tolist(),
    }


def robot_document(robot_plan: Any) -> dict[str, Any]:
    """The UR3's waypoints and timed steps, JSON-able (``route --robot ur3 --json``, ``demo``).

    ``robot_plan`` is timed (``MotionFollower.plan`` and ``plan_motions`` time every step).
    """
    return {
        "name": "ur3",
        "joint_names": list(robot_plan.joint_names),
        "min_clearance_m": robot_plan.min_clearance_m,
        "duration_s": round(float(robot_plan.duration_s), 3),
        "steps": robot_rows(robot_plan),
    }


def format_robot(robot_plan: Any) -> str:
    """The joint waypoints as a readable table (degrees)."""
    lines = [f"{'step':<7} {'waypoint':<10} {'joints [deg]':<52} clearance [mm]"]
    for motion in robot_plan.steps:
        for w in motion.waypoints:
            q = " ".join(f"{np.degrees(v):7.1f}" for v in w.q)
            lines.append(
                f"{motion.step_name:<7} {w.name:<10} {q:<52} {w.min_clearance_m * 1000:7.1f}"
            )
    lines.append(
        f"{sum(len(m.waypoints) for m in robot_plan.steps)} waypoints, min clearance "
        f"{robot_plan.min_clearance_m * 1000:.1f} mm, {robot_plan.ik_solves} IK solves, "
        f"{robot_plan.planning_time_s:.2f} s"
    )
    return "\n".join(lines)


def robot_keep_out(loaded: LoadedScene) -> Any:
    """The UR3 base's disk that outside places avoid (imports pinocchio), for the scene's base."""
    from polyroute.graph import KeepOut
    from polyroute.robot.model import UR3_KEEP_OUT_M

    scene = loaded.scene
    return KeepOut.around(scene.T_world_base[:3, 3], UR3_KEEP_OUT_M, scene.T_world_board)


def robot_follower(loaded: LoadedScene, progress: ProgressCallback = no_progress) -> Any:
    """The UR3 at the scene's base, in the loop: it plans every step before it is executed."""
    from polyroute.robot import UR3, MotionFollower

    progress("robot: loading the UR3", 0.0)
    follower = MotionFollower(
        UR3(T_world_base=loaded.scene.T_world_base),
        loaded.scene,
        fixture_pieces=loaded.decomposition.fixture_pieces,
    )
    progress("robot", 1.0)
    return follower


def run(args: argparse.Namespace) -> int:
    """Run ``polyroute route``."""
    with progress_for(args) as progress:
        loaded = load(args, progress)
        progress("encoding: the current and goal cables", 0.0)
        goal = goal_argument(args.goal, loaded)  # a typo in a typed goal fails first
        current = checked_cable(args.current, loaded, name="current")
        progress("encoding", 1.0)
        follower = robot_follower(loaded, progress) if args.robot else None
        progress(f"planning: moves on the {args.engine} engine", 0.0)
        t0 = time.perf_counter()
        edit = plan_route(current, goal, directed=args.directed, graph=loaded.graph)
        plan = manipulation_plan(
            edit,
            loaded.graph,
            current_points=current,
            goal_points=goal if isinstance(goal, Configuration) else None,
            simulator=simulator_for(loaded, args.engine),
            max_moves=args.max_moves,
            keep_out=robot_keep_out(loaded) if args.robot else None,
            arms=arms_for(args, loaded),
            robot=follower,
        )
        progress("planning", 1.0)
        robot_plan = None if follower is None else follower.plan(time.perf_counter() - t0)
    if args.json:
        document: dict[str, Any] = {
            "scene": loaded.scene.name,
            "plan": plan_to_json(edit),
            "outcome": plan_summary(plan),
            "steps": step_rows(plan),
        }
        if robot_plan is not None:
            document["robot"] = robot_document(robot_plan)
        print_json(document)
        return 0
    print(format_table(edit))
    print()
    print(format_steps(plan))
    if robot_plan is not None:
        print()
        print(format_robot(robot_plan))
    return 0
