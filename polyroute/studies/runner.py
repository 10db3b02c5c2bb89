"""Closed-loop routing trials: perceive, route, do one action, repeat until the goal matches.

A study is a list of trials; trial ``t`` draws its cable length, goal and start from the seed
``[seed, t]`` alone, so every variant (policy and tunnel cost model) of a trial sees the same
start and goal, and a trial is the same whichever worker runs it. One task runs every missing
variant of one trial; tasks run in this process (``workers=1``), in a process pool (spawn
context, each worker building its scene, graph and simulator once), or on a Dask cluster
(:mod:`polyroute.studies.dask_runner`). Records are appended to ``trials.jsonl`` as tasks end.
"""

from __future__ import annotations

import json
import os
import platform
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from polyroute.encoding import Configuration, encode
from polyroute.errors import EncodingError, PolyrouteError
from polyroute.routing import edit_distance
from polyroute.sim.base import CableParams, SimOptions, SimulationError
from polyroute.studies.policies import (
    POLICIES,
    TUNNEL_COSTS,
    PolicyError,
    PolicyState,
    decide,
)
from polyroute.studies.records import (
    STUDY_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    Iteration,
    RecordWriter,
    StudyError,
    TrialRecord,
    read_records,
    summarize,
)

#: ``progress(done_tasks, total_tasks, matched_records, finished_records)``.
StudyProgress = Callable[[int, int, int, int], None]


@dataclass(frozen=True)
class StudyOptions:
    """What a study runs.

    Attributes:
        scene: scene name or path.
        trials: number of trials.
        seed: study seed; trial ``t`` uses ``SeedSequence([seed, t])``.
        policies: policies to compare (``modified``, ``plain``, ``naive``).
        tunnel_costs: tunnel cost models for the ``modified`` policy (``paper``, ``unit``).
        max_actions: elementary steps after which a trial gives up.
        length_range_m: range of the uniform cable length of random-goal trials [m].
        hand_made_per_20: of every 20 trials, how many use a hand-made goal (the paper: 30 of
            200); 0 when the scene has no ``goals/`` folder.
        cable: cable model of the simulator.
        sim: simulator options.
        backend: decomposition backend.
        cache_dir: decomposition cache folder (``None``: the default).
    """

    scene: str = "nist_board"
    trials: int = 200
    seed: int = 0
    policies: tuple[str, ...] = ("modified", "plain", "naive")
    tunnel_costs: tuple[str, ...] = ("paper",)
    max_actions: int = 30
    length_range_m: tuple[float, float] = (0.3, 0.5)
    hand_made_per_20: int = 3
    cable: CableParams = field(default_factory=CableParams)
    sim: SimOptions = field(default_factory=SimOptions)
    backend: str = "layered"
    cache_dir: str | None = None

    def __post_init__(self) -> None:
        for name in self.policies:
            if name not in POLICIES:
                raise PolicyError(f"unknown policy {name!r}; valid policies: {', '.join(POLICIES)}")
        for name in self.tunnel_costs:
            if name not in TUNNEL_COSTS:
                raise PolicyError(
                    f"unknown tunnel cost model {name!r}; valid: {', '.join(TUNNEL_COSTS)}"
                )
        if self.trials < 0 or self.max_actions < 1:
            raise StudyError("trials must be >= 0 and max_actions >= 1")
        lo, hi = self.length_range_m
        if not 0 < lo <= hi:
            raise StudyError(f"length_range_m must be 0 < low <= high, got {self.length_range_m}")
        if not 0 <= self.hand_made_per_20 <= 20:
            raise StudyError(f"hand_made_per_20 must be in 0..20, got {self.hand_made_per_20}")

    @property
    def variants(self) -> tuple[tuple[str, str], ...]:
        """``(policy, tunnel_costs)`` pairs: ``modified`` once per cost model, the others once."""
        out = []
        for policy in self.policies:
            if policy == "modified":
                out.extend(("modified", costs) for costs in self.tunnel_costs)
            else:
                out.append((policy, "unit" if policy == "plain" else "paper"))
        return tuple(out)

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON form (written to ``study.json``)."""
        data = asdict(self)
        data["policies"], data["tunnel_costs"] = list(self.policies), list(self.tunnel_costs)
        data["length_range_m"] = list(self.length_range_m)
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> StudyOptions:
        """Rebuild from :meth:`to_json`."""
        data = dict(data)
        data["cable"] = CableParams(**data["cable"])
        data["sim"] = SimOptions(**data["sim"])
        for key in ("policies", "tunnel_costs", "length_range_m"):
            data[key] = tuple(data[key])
        return cls(**data)


def variant_name(policy: str, tunnel_costs: str) -> str:
    """``modified/paper``, ``modified/unit``, ``plain``, ``naive``."""
    return f"{policy}/{tunnel_costs}" if policy == "modified" else policy


@dataclass(frozen=True)
class TrialSpec:
    """One trial: its index, its seed and its goal kind."""

    trial: int
    seed: tuple[int, int]
    goal_kind: str
    goal_name: str


def trial_specs(options: StudyOptions, goal_names: Sequence[str]) -> list[TrialSpec]:
    """The trials of a study: hand-made goals (cycled) at positions 17..19 of every 20."""
    specs, used = [], 0
    for t in range(options.trials):
        hand = bool(goal_names) and t % 20 >= 20 - options.hand_made_per_20
        name = goal_names[used % len(goal_names)] if hand else "random"
        used += hand
        specs.append(TrialSpec(t, (options.seed, t), "hand-made" if hand else "random", name))
    return specs


# -- worker side -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Context:
    scene: Any
    graph: Any
    simulator: Any
    goals: dict[str, np.ndarray]


_LOCAL = threading.local()  # one context per worker thread: simulators are not thread-safe


def worker_context(options: StudyOptions) -> _Context:
    """Scene, graph and simulator of this worker thread, built on first use."""
    key = json.dumps(options.to_json(), sort_keys=True)
    cached = getattr(_LOCAL, "context", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    from polyroute.decomposition import decompose
    from polyroute.graph import build_graph
    from polyroute.scene import load_scene
    from polyroute.sim import make_simulator
    from polyroute.sim.scenarios import hand_made_goals

    scene = load_scene(options.scene)
    decomposition = decompose(scene, backend=options.backend, cache_dir=options.cache_dir)
    graph = build_graph(decomposition, scene)
    simulator = make_simulator(
        scene, graph.fixture_pieces, cable=options.cable, options=options.sim
    )
    context = _Context(scene, graph, simulator, dict(hand_made_goals(scene)))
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
    iterations: list[Iteration] = []
    actions = tunnel_steps = 0
    sim_time = 0.0
    outcome, reason, last_tunnel = "gave_up", "", False
    start_config: Configuration | None = None
    try:
        sim_time += sim.reset(start_points).sim_time_s
        for index in range(options.max_actions + 1):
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
            decision = decide(policy, current, goal, graph, state=state, tunnel_costs=costs)
            if not decision.steps:
                raise StudyError(f"the {policy} policy found no step at distance {distance}")
            steps, step_sim, step_wall = [], 0.0, 0.0
            last_tunnel = any(s.tunnel for s in decision.steps) or _tunnel_action(decision, graph)
            for step in decision.steps:
                if actions >= options.max_actions:
                    break
                pick = step.pick_m
                if step.pick_end is not None:
                    pick = sim.cable_points()[0 if step.pick_end == "head" else -1]
                result = sim.pick_and_place(pick, step.place_m, place_tangent=step.place_tangent)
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
                        "place_error_m": result.place_error_m,
                    }
                )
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
                )
            )
    except EncodingError as exc:
        outcome, reason = "failed", f"encoding: {exc}"
    except SimulationError as exc:
        outcome, reason = "failed", f"simulation: {exc}"
    except PolyrouteError as exc:
        outcome, reason = "failed", f"planning: {type(exc).__name__}: {exc}"
    start_vertices = list(start_config.vertices) if start_config is not None else []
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
    )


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


Task = tuple[TrialSpec, tuple[tuple[str, str], ...]]


def run_study(
    options: StudyOptions,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    dask_address: str | None = None,
    dask_client: Any = None,
    resume: bool = False,
    progress: StudyProgress | None = None,
    command: str = "",
    plots: bool = True,
) -> dict[str, Any]:
    """Run (or continue) a study into ``out_dir``; returns the summary document.

    Args:
        options: what to run.
        out_dir: study folder: ``study.json``, ``trials.jsonl``, ``summary.json``, plots.
        workers: local worker processes (``None``: the CPU count; 1 runs in this process).
        dask_address: address of a running Dask scheduler to run the trials on.
        dask_client: an existing ``distributed.Client`` (takes precedence over the address).
        resume: continue a study in ``out_dir``, skipping the finished trials.
        progress: called after every finished task.
        command: the command line, recorded in the summary.
        plots: write the PNG plots.

    Raises:
        StudyError: ``out_dir`` holds another study, or results without ``resume``.
    """
    from polyroute.scene import load_scene
    from polyroute.sim.scenarios import hand_made_goals

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _check_folder(out, options, resume)
    goal_names = [name for name, _ in hand_made_goals(load_scene(options.scene))]
    if not goal_names:
        options = _replace_hand_made(options)
    done = {r.key for r in read_records(out / TRIALS_FILE)}
    tasks: list[Task] = []
    for spec in trial_specs(options, goal_names):
        missing = tuple(v for v in options.variants if (spec.trial, variant_name(*v)) not in done)
        if missing:
            tasks.append((spec, missing))
    started = time.perf_counter()
    matched = finished = 0
    if progress:
        progress(0, len(tasks), 0, 0)
    with RecordWriter(out / TRIALS_FILE) as writer:
        for count, records in enumerate(
            _results(options, tasks, workers, dask_address, dask_client), start=1
        ):
            for data in records:
                record = TrialRecord.from_json(data)
                writer.write(record)
                finished += 1
                matched += record.outcome == "matched"
            if progress:
                progress(count, len(tasks), matched, finished)
    summary = {
        "schema": 1,
        "scene": options.scene,
        "options": options.to_json(),
        "command": command,
        "machine": machine_info(workers, dask_address or (dask_client and "client")),
        "run_wall_time_s": time.perf_counter() - started,
        "variants": summarize(read_records(out / TRIALS_FILE)),
    }
    (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if plots:
        from polyroute.studies.plots import write_plots

        summary["plots"] = write_plots(read_records(out / TRIALS_FILE), out)
        (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


def _replace_hand_made(options: StudyOptions) -> StudyOptions:
    from dataclasses import replace

    return replace(options, hand_made_per_20=0)


def _check_folder(out: Path, options: StudyOptions, resume: bool) -> None:
    study = out / STUDY_FILE
    trials = out / TRIALS_FILE
    mine = options.to_json()
    if study.is_file():
        theirs = json.loads(study.read_text(encoding="utf-8"))
        same = {k: v for k, v in theirs.items() if k != "trials"} == {
            k: v for k, v in mine.items() if k != "trials"
        }
        if resume and not same:
            raise StudyError(
                f"{out} holds a study with other options (see {study}); resume it with the same "
                f"options (only --trials may grow) or use another --out folder"
            )
    has_results = trials.is_file() and trials.stat().st_size > 0
    if has_results and not resume:
        raise StudyError(
            f"{out} already holds results ({trials.name}); pass --resume to continue that study "
            f"or choose another --out folder"
        )
    study.write_text(json.dumps(mine, indent=2) + "\n", encoding="utf-8")


def _results(
    options: StudyOptions,
    tasks: list[Task],
    workers: int | None,
    dask_address: str | None,
    dask_client: Any,
) -> Iterator[list[dict[str, Any]]]:
    if not tasks:
        return
    if dask_client is not None or dask_address is not None:
        from polyroute.studies.dask_runner import run_on_dask

        yield from run_on_dask(options, tasks, address=dask_address, client=dask_client)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for spec, variants in tasks:
            yield run_task(options, spec, variants)
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(run_task, options, spec, variants) for spec, variants in tasks]
        for future in as_completed(futures):
            yield future.result()


def machine_info(workers: int | None, dask: object = None) -> dict[str, Any]:
    """Where a study ran: CPU, cores, Python, MuJoCo and numpy versions, workers."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from importlib.metadata import version

        mujoco_version = version("mujoco")
    except Exception:  # noqa: BLE001 - informational only
        mujoco_version = "unknown"
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco_version,
        "workers": workers or os.cpu_count(),
        "dask": str(dask) if dask else None,
    }
