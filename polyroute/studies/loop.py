"""One trial on a worker: draw its start and goal, then run the closed loop per variant.

Perceive (encode the simulated cable), stop when it matches the goal or the action cap is
reached, else route, do the chosen action's elementary steps in the simulator, repeat. Every
failure becomes a record; :func:`run_task` never raises.
"""

from __future__ import annotations

import itertools
import json
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from polyroute.encoding import Configuration, encode
from polyroute.errors import EncodingError, MotionError, PolyrouteError, RobotError
from polyroute.manipulation import MAX_REFUSALS
from polyroute.motion import cable_tangent, run_step
from polyroute.moves.points import end_grasp
from polyroute.routing import edit_distance
from polyroute.sim.base import SimulationError
from polyroute.studies.options import StudyOptions, TrialSpec, variant_name
from polyroute.studies.policies import PolicyState, decide
from polyroute.studies.records import Iteration, StudyError, TrialRecord


@dataclass(frozen=True, eq=False)
class _Context:
    scene: Any
    graph: Any
    simulator: Any
    goals: dict[str, np.ndarray]
    follower: Any | None = None  # the arm in the loop (a MotionFollower), or None
    keep_out: Any | None = None  # the disk about its base that outside places avoid


_LOCAL = threading.local()  # one context per worker thread: simulators are not thread-safe


def worker_context(options: StudyOptions) -> _Context:
    """Scene, graph and simulator of this worker thread, built on first use.

    The compiled kernels the trials use (encoding, routing) are loaded here too, once per worker
    like the graph, not inside the first trial's time.
    """
    key = json.dumps(options.to_json(), sort_keys=True)
    cached = getattr(_LOCAL, "context", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    import importlib

    for kernels in ("polyroute.halfspace_kernels", "polyroute.routing.compiled"):
        importlib.import_module(kernels)
    from polyroute.decomposition import decompose
    from polyroute.graph import build_graph
    from polyroute.scene import load_scene
    from polyroute.sim import make_simulator
    from polyroute.sim.scenarios import hand_made_goals

    scene = load_scene(options.scene)
    decomposition = decompose(
        scene,
        backend=options.backend,
        cache=options.cache,
        cache_dir=options.cache_dir,
        time_limit_s=options.time_limit_s,
    )
    graph = build_graph(decomposition, scene)
    simulator = make_simulator(
        scene,
        graph.fixture_pieces,
        engine=options.engine,  # type: ignore[arg-type]  # validated by StudyOptions
        cable=options.cable,
        options=options.sim,
    )
    follower = keep_out = None
    if options.robot == "ur3":
        from polyroute.robot import UR3, MotionFollower

        robot = UR3(T_world_base=scene.T_world_base)
        follower = MotionFollower(robot, scene, fixture_pieces=graph.fixture_pieces)
        keep_out = robot.keep_out(scene.T_world_board)
    goals = dict(hand_made_goals(scene))
    context = _Context(scene, graph, simulator, goals, follower, keep_out)
    _LOCAL.context = (key, context)
    return context


def run_task(
    options: StudyOptions, spec: TrialSpec, variants: Sequence[tuple[str, str]]
) -> list[dict[str, Any]]:
    """Run the ``variants`` of one trial; returns their records as JSON (never raises)."""
    start = time.perf_counter()
    try:
        context = worker_context(options)
        return [r.to_json() for r in run_trial(context, options, spec, variants)]
    except Exception as exc:  # noqa: BLE001 - a bad trial is a record, never a crashed study
        reason = f"error: {type(exc).__name__}: {exc}"
        return [
            _failed(options, spec, p, c, reason, time.perf_counter() - start).to_json()
            for p, c in variants
        ]


def run_trial(
    context: _Context,
    options: StudyOptions,
    spec: TrialSpec,
    variants: Sequence[tuple[str, str]],
) -> list[TrialRecord]:
    """Draw the trial's start and goal, then run the closed loop once per variant."""
    from polyroute.sim.scenarios import random_cable

    start_time = time.perf_counter()
    rng = np.random.default_rng(np.random.SeedSequence(list(spec.seed)))
    graph, sim = context.graph, context.simulator
    try:
        if spec.goal_kind == "hand-made":
            goal_points = context.goals[spec.goal_name]
            goal = encode(goal_points, graph)
            length = goal.length_m
            goal_attempts = 0
        else:
            length = float(rng.uniform(*options.length_range_m))
            drawn = random_cable(graph, sim, length_m=length, rng=rng)
            goal_points, goal, goal_attempts = drawn.points_m, drawn.configuration, drawn.attempts
        start = random_cable(graph, sim, length_m=length, rng=rng)
    except PolyrouteError as exc:
        elapsed = time.perf_counter() - start_time
        return [_failed(options, spec, p, c, f"scenario: {exc}", elapsed) for p, c in variants]
    scenario_time = time.perf_counter() - start_time
    d0 = edit_distance(start.configuration.vertices, goal.vertices, graph=graph)
    return [
        closed_loop(
            context,
            options,
            spec,
            (policy, costs),
            start.points_m,
            goal,
            start_distance=d0,
            setup_time_s=scenario_time,
            attempts=start.attempts + goal_attempts,
            goal_points=goal_points,
        )
        for policy, costs in variants
    ]


def closed_loop(
    context: _Context,
    options: StudyOptions,
    spec: TrialSpec,
    variant: tuple[str, str],
    start_points: np.ndarray,
    goal: Configuration,
    *,
    start_distance: int,
    setup_time_s: float,
    attempts: int,
    goal_points: np.ndarray,
) -> TrialRecord:
    """Run one variant of a trial: perceive, route, act until matched, capped or failed.

    Every failure (encoding after a simulated step, simulation, planning) becomes the record's
    outcome ``failed`` with its reason; nothing is raised.
    """
    policy, costs = variant
    t0 = time.perf_counter()
    graph, sim = context.graph, context.simulator
    state = PolicyState()
    arms = options.arms_for(context.scene.arms)
    iterations: list[Iteration] = []
    actions = tunnel_steps = 0
    sim_time = 0.0
    outcome, reason, last_tunnel = "gave_up", "", False
    start_config: Configuration | None = None
    follower, refusals, refused = context.follower, [], 0
    if follower is not None:
        follower.reset()
    try:
        sim_time += sim.reset(start_points).sim_time_s
        for index in itertools.count():  # each decision acts, or is a refusal (both bounded)
            e0 = time.perf_counter()
            current = encode(sim.cable_points(), graph)
            encode_time = time.perf_counter() - e0
            start_config = start_config or current
            distance = edit_distance(current.vertices, goal.vertices, graph=graph)
            if distance == 0:
                iterations.append(
                    Iteration(index, list(current.vertices), 0, 0, None, [], encode_time)
                )
                outcome, last_tunnel = "matched", False
                break
            if actions >= options.max_actions:
                iterations.append(
                    Iteration(index, list(current.vertices), distance, None, None, [], encode_time)
                )
                reason = f"gave up after {actions} actions (cap {options.max_actions})"
                break
            decision = decide(
                policy, current, goal, graph, state=state, tunnel_costs=costs, arms=arms,
                keep_out=context.keep_out,
            )  # fmt: skip
            if not decision.steps:
                raise StudyError(f"the {policy} policy found no step at distance {distance}")
            steps, step_sim, step_wall = [], 0.0, 0.0
            last_tunnel = any(s.tunnel for s in decision.steps) or _tunnel_action(decision, graph)
            for step in decision.steps:
                if actions >= options.max_actions:
                    break
                pick = step.pick_m
                if step.pick_end is not None and steps:  # the end as it lies now
                    lies = encode(sim.cable_points(), graph)
                    grasp, _ = end_grasp(lies, graph, step.pick_end, keep_out=context.keep_out)
                    pick = grasp.position_m
                holds = step.hold_m
                try:
                    run = run_step(
                        sim,
                        f"a{actions + 1}",
                        pick_m=pick,
                        grasp_tangent=cable_tangent(sim.cable_points(), pick),
                        place_m=step.place_m,
                        place_tangent=step.place_tangent,
                        via_m=step.via_m,
                        hold_m=holds,
                        robot=follower,
                        push=step.phase == "push",
                    )
                except (RobotError, MotionError) as exc:  # no gripper can: try an alternative
                    refusals.append(f"a{actions + 1} ({step.phase}): {exc}")
                    break
                result = run.result
                if step.phase == "push":  # held a stub behind the end, where the motion grasped
                    pick = run.motion.grasp_m
                actions += 1
                tunnel_steps += step.tunnel
                step_sim += result.sim_time_s
                step_wall += result.wall_time_s
                steps.append(
                    {
                        "phase": step.phase,
                        "pick_m": np.round(pick, 5).tolist(),
                        "place_m": np.round(step.place_m, 5).tolist(),
                        "segment": result.picked_segment,
                        "holds": len(holds),
                        "via": len(step.via_m),
                        "place_error_m": result.place_error_m,
                        **({} if step.predicted is None else {"predicted": list(step.predicted)}),
                    }
                )
            refused = 0 if steps else refused + 1
            if refused >= MAX_REFUSALS:
                raise RobotError(f"the robot could not: {refused} decisions in a row refused; "
                                 f"{refusals[-1]}")  # fmt: skip
            sim_time += step_sim
            a = decision.action
            iterations.append(
                Iteration(
                    index,
                    list(current.vertices),
                    distance,
                    decision.policy_cost,
                    None if a is None else [a.op, a.vertex_from, a.vertex_to, a.cost],
                    steps,
                    encode_time,
                    decision.route_time_s,
                    decision.plan_time_s,
                    step_sim,
                    step_wall,
                    decision.move,
                    decision.alternative,
                )
            )
    except RobotError as exc:
        outcome, reason = "failed", str(exc)
    except EncodingError as exc:
        outcome, reason = "failed", f"encoding: {exc}"
    except SimulationError as exc:
        outcome, reason = "failed", f"simulation: {exc}"
    except PolyrouteError as exc:
        outcome, reason = "failed", f"planning: {type(exc).__name__}: {exc}"
    start_vertices = list(start_config.vertices) if start_config is not None else []
    robot_time = None if follower is None else _timed_steps(follower, iterations)
    return TrialRecord(
        trial=spec.trial,
        seed=list(spec.seed),
        variant=variant_name(policy, costs),
        policy=policy,
        tunnel_costs=costs,
        scene=context.scene.name,
        goal_kind=spec.goal_kind,
        goal_name=spec.goal_name,
        length_m=float(goal.length_m),
        start=start_vertices,
        goal=list(goal.vertices),
        start_distance=start_distance,
        outcome=outcome,  # type: ignore[arg-type]
        reason=reason,
        actions=actions,
        max_actions=options.max_actions,
        tunnel_steps=tunnel_steps,
        failed_at_tunnel=outcome != "matched" and last_tunnel,
        iterations=iterations,
        sim_time_s=sim_time,
        wall_time_s=setup_time_s + time.perf_counter() - t0,
        scenario_attempts=attempts,
        robot_refusals=refusals,
        robot_time_s=robot_time,
    )


def _timed_steps(follower: Any, iterations: list[Iteration]) -> float | None:
    """Time the arm's steps (toppra), write each one's ``duration_s``; the total [s].

    The arm followed one motion per executed step, in the order of the iterations' steps.
    ``None`` when the timing fails (the record says the trial's outcome all the same).
    """
    try:
        plan = follower.plan()
    except PolyrouteError:
        return None
    durations = [m.trajectory.duration_s for m in plan.steps]
    executed = [s for it in iterations for s in it.steps]
    for step, duration in zip(executed, durations, strict=False):
        step["duration_s"] = round(float(duration), 4)
    return float(sum(durations))


def _tunnel_action(decision: Any, graph: Any) -> bool:
    a = decision.action
    return a is not None and any(
        v is not None and graph.is_tunnel(v) for v in (a.vertex_from, a.vertex_to)
    )


def _failed(
    options: StudyOptions, spec: TrialSpec, policy: str, costs: str, reason: str, wall_s: float
) -> TrialRecord:
    return TrialRecord(
        trial=spec.trial,
        seed=list(spec.seed),
        variant=variant_name(policy, costs),
        policy=policy,
        tunnel_costs=costs,
        scene=options.scene,
        goal_kind=spec.goal_kind,
        goal_name=spec.goal_name,
        length_m=float("nan"),
        start=[],
        goal=[],
        start_distance=None,
        outcome="failed",
        reason=reason,
        actions=0,
        max_actions=options.max_actions,
        tunnel_steps=0,
        failed_at_tunnel=False,
        iterations=[],
        sim_time_s=0.0,
        wall_time_s=wall_s,
    )


# -- driver ----------------------------------------------------------------------------------
