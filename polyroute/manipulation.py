"""Manipulation: an edit plan becomes moves a cable can do, as pick-and-place steps.

The edit distance (:func:`polyroute.plan_route`) says what to change; a *move*
(:mod:`polyroute.moves`) is what one or a few pick and places can do to a cable: move an end
along the goal's cells, re-lay a stretch between two kept elements, or free an end, thread it
through a tunnel and lay it back. Every step turns a walk in the graph into a walk and lowers the
distance to the goal (its ``predicted`` configuration and ``predicted_distance``).

Where the cable lies after a move decides the next one, so a whole plan needs a prediction of
the cable: given a ``simulator`` (the kinematic engine is the paper's assumption made explicit,
MuJoCo the physics), :func:`manipulation_plan` executes each move on it, encodes the cable it
gives and plans the next move from there, until the goal is reached; every step's pick is then
where the simulated cable lies when the step starts. Without one it gives the first move alone.

Hold points need arms that exist: with ``arms`` arms (the scene's, or an option) each step holds
the cable at up to ``arms - 1`` fixed points while one arm carries the grasp; with one arm (the
default: a lone UR3) steps have no hold points.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from polyroute.encoding import Configuration, EncodeOptions, encode
from polyroute.errors import (
    EncodingError,
    ManipulationError,
    MotionError,
    PolyrouteError,
    RobotError,
)
from polyroute.graph import KeepOut, SpatialGraph
from polyroute.manipulation_records import ManipulationPlan, ManipulationStep, PlannedMove
from polyroute.motion import GripperMotion, run_step
from polyroute.moves import (
    CablePoint,
    MoveMemory,
    MoveStep,
    PlacePoint,
    checked_arms,
    choose_move,
    fixture_clearance_m,
)
from polyroute.moves.points import GRIPPER_ROOM_M, end_grasp
from polyroute.routing import EditPlan, plan_route
from polyroute.sequences import OUTSIDE

__all__ = [
    "GRIPPER_ROOM_M",
    "CablePoint",
    "ManipulationPlan",
    "ManipulationStep",
    "NextAction",
    "PlacePoint",
    "PlannedMove",
    "fixture_clearance_m",
    "manipulation_plan",
    "next_action",
]

#: Moves a plan does at most unless told otherwise (a plan that needs more is stopped).
DEFAULT_MAX_MOVES = 40
#: Moves in a row the arm may refuse before a plan stops ("the robot could not").
MAX_REFUSALS = 8


def manipulation_plan(
    edit_plan: EditPlan,
    graph: SpatialGraph,
    *,
    current_points: Configuration | np.ndarray,
    goal_points: Configuration | np.ndarray | None = None,
    simulator: Any | None = None,
    max_moves: int | None = None,
    cable_height_m: float = 0.003,
    encode_options: EncodeOptions | None = None,
    keep_out: KeepOut | None = None,
    arms: int = 1,
    robot: Any | None = None,
) -> ManipulationPlan:
    """The moves that take the current cable to the goal of ``edit_plan``, as steps.

    Args:
        edit_plan: the plan from :func:`polyroute.plan_route` on the configuration of
            ``current_points`` (its cost model and direction are kept for every later move).
        graph: the spatial graph both were encoded on.
        current_points: the current cable, as its :class:`Configuration` or (N, 3) points.
        goal_points: the goal cable (configuration or points), or ``None`` to place at cell
            points and portals.
        simulator: a :class:`~polyroute.sim.CableSimulator` to execute the moves on, one after
            the other, each planned on the cable the previous one left; ``None``: the first move
            alone (where the cable lies after it decides the next).
        max_moves: stop after this many moves (``None``: :data:`DEFAULT_MAX_MOVES`).
        cable_height_m: height of the cable's centre line above a cell floor [m].
        encode_options: options used when points must be encoded here.
        keep_out: the robot base's disk no outside place may fall in (e.g.
            ``robot.keep_out(graph.T_world_board)``); ``None``: no robot is known and
            outside places are just beyond the nearest side wall.
        arms: the arms that can grasp the cable (e.g. the scene's ``WorkCell.arms``): one
            carries each pick and place, the others hold the cable still at up to
            ``arms - 1`` of the step's fixed points (the simulator gets them); 1: no hold
            points.
        robot: the arm in the loop (e.g. :class:`polyroute.robot.MotionFollower`; needs a
            ``simulator``): each step's gripper motion is planned on it first and the simulator
            executes the motion the arm runs. A move the arm cannot make is replaced by the
            next alternative from the cable as it lies (``ManipulationPlan.refusals``); the
            plan stops when :data:`MAX_REFUSALS` moves in a row are refused.

    Raises:
        ManipulationError: the plan does not belong to these configurations, or ``max_moves``
            or ``arms`` is not a positive integer.
    """
    current = _as_config(current_points, graph, encode_options)
    goal = None if goal_points is None else _as_config(goal_points, graph, encode_options)
    if tuple(current.vertices) != tuple(edit_plan.current):
        raise ManipulationError(
            f"the edit plan was made for current configuration {list(edit_plan.current)}, but "
            f"the current cable encodes as {list(current.vertices)}"
        )
    limit = DEFAULT_MAX_MOVES if max_moves is None else max_moves
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise ManipulationError(f"max_moves must be a positive integer, got {max_moves!r}")
    arms = checked_arms(arms)
    start = current
    if simulator is not None:  # the cable as the simulator lays it (settled)
        simulator.reset(current.samples_m)
        start = _encoded(simulator, graph, encode_options)
    run = _Run(edit_plan, graph, goal, simulator, cable_height_m, encode_options, keep_out, arms)
    run.robot = robot
    stopped = run.go(start, limit)
    return ManipulationPlan(
        edit_plan=edit_plan,
        current=current,
        moves=tuple(run.moves),
        steps=tuple(run.steps),
        final=run.final,
        reached_goal=run.distance == 0,
        stopped=stopped,
        simulated=simulator is not None,
        arms=arms,
        refusals=tuple(run.refusals),
    )


class _Run:
    """The loop of :func:`manipulation_plan`: plan, choose a move, execute it, again."""

    def __init__(
        self,
        edit_plan: EditPlan,
        graph: SpatialGraph,
        goal: Configuration | None,
        simulator: Any | None,
        height_m: float,
        encode_options: EncodeOptions | None,
        keep_out: KeepOut | None = None,
        arms: int = 1,
    ) -> None:
        self.edit_plan, self.graph, self.goal, self.sim = edit_plan, graph, goal, simulator
        self.keep_out, self.arms = keep_out, arms
        self.height_m, self.encode_options = height_m, encode_options
        given = edit_plan.goal[::-1] if edit_plan.reversed else edit_plan.goal
        self.goal_as_given = tuple(given)
        self.memory = MoveMemory()
        self.robot: Any | None = None
        self.refusals: list[str] = []
        self.moves: list[PlannedMove] = []
        self.steps: list[ManipulationStep] = []
        self.final: tuple[int, ...] = tuple(edit_plan.current)
        self.distance = int(edit_plan.cost)

    def plan(self, vertices: tuple[int, ...]) -> EditPlan:
        if vertices == tuple(self.edit_plan.current):
            return self.edit_plan
        p = self.edit_plan
        return plan_route(vertices, self.goal_as_given, tunnels=p.tunnels, directed=p.directed)

    def go(self, current: Configuration, limit: int) -> str:
        plan = self.plan(tuple(current.vertices))
        self.final, self.distance = tuple(current.vertices), int(plan.cost)
        refused = 0  # moves refused in a row by the arm
        while len(self.moves) < limit:
            if plan.cost == 0:
                return "goal reached"
            try:
                choice = choose_move(
                    plan,
                    self.graph,
                    current=current,
                    goal=self.goal,
                    memory=self.memory,
                    cable_height_m=self.height_m,
                    keep_out=self.keep_out,
                    arms=self.arms,
                )
            except ManipulationError as exc:
                if not self.moves:
                    raise  # the cable as given: the caller's input
                return f"no move from where the simulated cable lies: {exc}"
            if choice is None:
                return f"no move lowers the distance {plan.cost}"
            move = choice.move.symbolic
            index = len(self.moves)
            self.moves.append(
                PlannedMove(
                    move.kind,
                    move.end,
                    tuple(current.vertices),
                    int(plan.cost),
                    move.result,
                    move.distance,
                    len(choice.move.steps),  # a step under a deck is a stage, a push, a pull
                    choice.why,
                )
            )
            if self.sim is None:
                self._add_steps(index, choice.move.steps, None)
                self.final, self.distance = move.result, move.distance
                return "first move only: the next depends on where the cable lies after it"
            try:
                current, done = self._execute(index, choice.move.steps)
            except EncodingError as exc:
                return f"the simulated cable could not be encoded: {exc}"
            except ManipulationError as exc:  # a later step cannot grasp the cable as it lies
                return f"no move from where the simulated cable lies: {exc}"
            except PolyrouteError as exc:
                return f"the simulator failed: {exc}"
            if done is not None:  # the arm refused a step: `done` steps of the move were made
                self.refusals.append(done[1])
                refused = refused + 1 if done[0] == 0 else 0
                if done[0] == 0:
                    self.moves.pop()  # nothing happened: the next alternative is chosen
                if refused >= MAX_REFUSALS:
                    return f"the robot could not: {refused} moves in a row refused; {done[1]}"
            else:
                refused = 0
            plan = self.plan(tuple(current.vertices))
            self.final, self.distance = tuple(current.vertices), int(plan.cost)
        return "goal reached" if plan.cost == 0 else f"move limit {limit} reached"

    def _execute(
        self, index: int, steps: tuple[MoveStep, ...]
    ) -> tuple[Configuration, tuple[int, str] | None]:
        """Do the move's steps: the cable's configuration after them, and what the arm refused.

        The second value is ``None``, or ``(steps done, why)`` when the arm refused a step.
        """
        sim, config = self.sim, None
        for k, step in enumerate(steps):
            pick = step.pick
            if step.pick_end is not None:  # the end as it lies now
                if config is None:
                    config = _encoded(sim, self.graph, self.encode_options)
                pick, _ = end_grasp(config, self.graph, step.pick_end, keep_out=self.keep_out)
            name = f"m{index + 1}.{k + 1}"
            try:
                run = run_step(
                    sim,
                    name,
                    pick_m=pick.position_m,
                    grasp_tangent=pick.tangent,
                    place_m=step.place.position_m,
                    place_tangent=step.place.tangent,
                    via_m=step.via_m,
                    hold_m=step.hold_m,  # none with one arm: the other arms hold these
                    robot=self.robot,
                    push=step.phase == "push",
                )
            except (RobotError, MotionError) as exc:
                config = config or _encoded(sim, self.graph, self.encode_options)
                return config, (k, f"{name} ({step.phase}): {exc}")
            config = _encoded(sim, self.graph, self.encode_options)
            if step.phase == "push":  # held a stub behind the end, where the motion grasped
                pick = replace(pick, position_m=np.array(run.motion.grasp_m))
            self._add_steps(index, (step,), tuple(config.vertices), pick=pick, k=k,
                            motion=run.motion)  # fmt: skip
        assert config is not None
        return config, None

    def _add_steps(
        self,
        index: int,
        steps: tuple[MoveStep, ...],
        executed: tuple[int, ...] | None,
        *,
        pick: CablePoint | None = None,
        k: int = 0,
        motion: GripperMotion | None = None,
    ) -> None:
        kind = self.moves[index].kind
        for offset, step in enumerate(steps):
            self.steps.append(
                ManipulationStep(
                    name=f"m{index + 1}.{k + offset + 1}",
                    move_index=index,
                    kind=kind,
                    phase=step.phase,
                    pick=pick or step.pick,
                    pick_end=step.pick_end,
                    place=step.place,
                    via_m=step.via_m,
                    hold_m=step.hold_m,
                    predicted=step.result,
                    predicted_distance=step.distance,
                    executed=executed,
                    tunnel=step.tunnel,
                    description=_describe(step, pick or step.pick),
                    motion=motion,
                )
            )


def _describe(step: MoveStep, pick: CablePoint) -> str:
    what = {
        "end": "move the end",
        "stretch": "re-lay the stretch",
        "free_end": "free the end by the tunnel",
        "thread": "thread the end through the tunnel",
        "restore": "lay the end back",
        "stage": "bring the end to the tunnel mouth",
        "push": "push the end through the tunnel",
        "pull": "pull the end on beyond the tunnel",
    }[step.phase]
    grasp = f"the {step.pick_end}" if step.pick_end else f"cell {pick.vertex}"
    to = "beside the board" if step.place.vertex == OUTSIDE else f"cell {step.place.vertex}"
    via = f" via {len(step.via_m)} points" if step.via_m else ""
    n = len(step.hold_m)
    holds = f" ({n} hold point{'s' if n > 1 else ''})" if n else ""
    return (
        f"{what}: grasp {grasp}, carry it{via} to {to}{holds}; "
        f"gives {' '.join(map(str, step.result))} (distance {step.distance})"
    )


def _as_config(
    value: Configuration | np.ndarray, graph: SpatialGraph, options: EncodeOptions | None
) -> Configuration:
    return value if isinstance(value, Configuration) else encode(value, graph, options=options)


def _encoded(sim: Any, graph: SpatialGraph, options: EncodeOptions | None) -> Configuration:
    return encode(sim.cable_points(), graph, options=options)


@dataclass(frozen=True, eq=False)
class NextAction:
    """The first move towards a goal and its steps.

    Attributes:
        step: the move's first step (``None`` when the cable already matches the goal).
        edit_plan: the plan it comes from.
        plan: the manipulation plan of that one move (all its steps).
        time_s: encode, plan and map time [s].
    """

    step: ManipulationStep | None
    edit_plan: EditPlan
    plan: ManipulationPlan
    time_s: float


def next_action(
    current_points: np.ndarray,
    goal: Configuration | np.ndarray | tuple[int, ...] | list[int],
    graph: SpatialGraph,
    *,
    directed: bool = False,
    encode_options: EncodeOptions | None = None,
    arms: int = 1,
) -> NextAction:
    """Encode the current cable, plan to ``goal`` and return the first move's steps.

    ``arms``: as in :func:`manipulation_plan` (one arm: no hold points).
    """
    start = time.perf_counter()
    current = encode(current_points, graph, options=encode_options)
    if isinstance(goal, Configuration):
        goal_config, goal_seq = goal, goal.vertices
    elif isinstance(goal, np.ndarray) and goal.ndim == 2:
        goal_config = encode(goal, graph, options=encode_options)
        goal_seq = goal_config.vertices
    else:
        goal_config, goal_seq = None, goal
    edit = plan_route(current.vertices, goal_seq, directed=directed, graph=graph)
    plan = manipulation_plan(
        edit, graph, current_points=current, goal_points=goal_config, max_moves=1, arms=arms
    )
    return NextAction(
        step=plan.steps[0] if plan.steps else None,
        edit_plan=edit,
        plan=plan,
        time_s=time.perf_counter() - start,
    )
