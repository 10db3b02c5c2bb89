"""Study records: one JSON object per trial, appended to a JSON Lines file as each trial ends.

A line is written and flushed the moment its trial finishes, so an interrupted study keeps every
trial it finished; a truncated last line (the process killed mid-write) is skipped on reading.
The summary aggregates the records per variant (policy and tunnel cost model).
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any, Literal, TextIO

import numpy as np

from polyroute.errors import PolyrouteError

#: Version of the trial and summary documents.
RECORD_SCHEMA = 1
#: File names in a study folder.
TRIALS_FILE = "trials.jsonl"
SUMMARY_FILE = "summary.json"
STUDY_FILE = "study.json"

Outcome = Literal["matched", "gave_up", "failed"]


class StudyError(PolyrouteError):
    """A study cannot be run or continued as asked (folder, resume, options)."""


@dataclass(frozen=True)
class Iteration:
    """One iteration of the loop: perceive, route, act.

    Attributes:
        index: iteration number, from 0.
        configuration: the perceived configuration (encoded cable) before acting.
        distance: modified edit distance (paper's tunnel costs) to the goal.
        policy_cost: the policy's own cost of its plan.
        action: the chosen edit action as ``[op, vertex_from, vertex_to, cost]``, or ``None``.
        steps: the elementary steps done: ``phase``, ``pick_m``, ``place_m``, ``segment``,
            ``holds`` (the hold points the other arms held), ``via``, ``place_error_m`` and,
            for moves, ``predicted``.
        encode_time_s: time to encode the perceived cable [s].
        route_time_s: routing time (edit distance and backtrace) [s].
        plan_time_s: routing plus mapping to pick and place points [s].
        sim_time_s: simulated time of the steps [s].
        sim_wall_time_s: wall time the simulator took for them [s].
        move: the move done (``modified`` policy): ``kind``, ``end``, ``reversed``,
            ``current_range``, ``goal_range``, ``variant``, ``predicted`` (configuration) and
            ``predicted_distance``; ``None`` for the other policies.
        alternative: why the policy did not take its first choice (a repeat on an unchanged
            configuration, a 2-cycle) and what it took instead; empty when it did, and in
            records written before this field existed.
    """

    index: int
    configuration: list[int]
    distance: int
    policy_cost: int | None = None
    action: list[Any] | None = None
    steps: list[dict[str, Any]] = field(default_factory=list)
    encode_time_s: float = 0.0
    route_time_s: float | None = None
    plan_time_s: float | None = None
    sim_time_s: float = 0.0
    sim_wall_time_s: float = 0.0
    move: dict[str, Any] | None = None
    alternative: str = ""

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Iteration:
        """Rebuild an iteration; fields a record lacks (older records) take their defaults."""
        return cls(**{k: v for k, v in data.items() if k in _ITERATION_FIELDS})


@dataclass(frozen=True)
class TrialRecord:
    """The record of one trial of one variant.

    Attributes:
        trial: trial index in the study.
        seed: the trial's own seed (``[study seed, trial]`` as a numpy ``SeedSequence``).
        variant: ``policy`` or ``policy/tunnel_costs``.
        policy: ``modified``, ``plain`` or ``naive``.
        tunnel_costs: ``paper`` or ``unit`` (what the planner used).
        scene: scene name.
        goal_kind: ``random`` or ``hand-made``.
        goal_name: hand-made goal file stem, or ``random``.
        length_m: cable length [m].
        start: start configuration.
        goal: goal configuration.
        start_distance: modified edit distance of the start to the goal.
        outcome: ``matched``, ``gave_up`` (the action cap was reached) or ``failed``.
        reason: why it gave up or failed (empty when matched).
        actions: executed elementary pick-and-place steps.
        max_actions: the cap.
        tunnel_steps: steps that were part of a tunnel action.
        failed_at_tunnel: the trial did not match and its last action involved a tunnel.
        iterations: every iteration, in order.
        sim_time_s: simulated time of the loop [s].
        wall_time_s: wall time of the trial, scenario included [s].
        scenario_attempts: random draws it took to make settled start and goal cables.
        robot_refusals: every step the arm in the loop could not make, with why (each was
            replaced by the next alternative; empty without an arm).
        robot_time_s: how long the arm in the loop takes to run the trial's steps, each a
            timed joint trajectory from rest to rest within the joint limits (each step's
            ``duration_s`` in the iterations); ``None`` without an arm [s].
        schema: record schema version.
    """

    trial: int
    seed: list[int]
    variant: str
    policy: str
    tunnel_costs: str
    scene: str
    goal_kind: str
    goal_name: str
    length_m: float
    start: list[int]
    goal: list[int]
    start_distance: int | None
    outcome: Outcome
    reason: str
    actions: int
    max_actions: int
    tunnel_steps: int
    failed_at_tunnel: bool
    iterations: list[Iteration]
    sim_time_s: float
    wall_time_s: float
    scenario_attempts: int = 1
    robot_refusals: list[str] = field(default_factory=list)
    robot_time_s: float | None = None
    schema: int = RECORD_SCHEMA

    @property
    def key(self) -> tuple[int, str]:
        """``(trial, variant)``: what ``--resume`` uses to skip finished work."""
        return (self.trial, self.variant)

    @property
    def hold_points(self) -> int:
        """Hold points the other arms held, over every step (0 with one arm)."""
        return sum(int(s.get("holds", 0)) for it in self.iterations for s in it.steps)

    @property
    def held_steps(self) -> int:
        """Steps during which at least one other arm held the cable."""
        return sum(int(s.get("holds", 0)) > 0 for it in self.iterations for s in it.steps)

    def to_json(self) -> dict[str, Any]:
        """The record as plain JSON types."""
        return _plain(asdict(self))

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialRecord:
        """Rebuild a record from :meth:`to_json`."""
        fields = dict(data)
        fields["iterations"] = [Iteration.from_json(it) for it in fields.get("iterations", [])]
        return cls(**fields)


_ITERATION_FIELDS = frozenset(f.name for f in dataclass_fields(Iteration))


class RecordWriter:
    """Appends records to a JSON Lines file, one line per trial, flushed as each is written."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        partial = self.path.is_file() and self.path.stat().st_size > 0 and not self._ends_line()
        self._stream: TextIO = self.path.open("a", encoding="utf-8")
        if partial:  # a write was cut off: end that line so the next record starts its own
            self._stream.write("\n")

    def _ends_line(self) -> bool:
        with self.path.open("rb") as f:
            f.seek(-1, os.SEEK_END)
            return f.read(1) == b"\n"

    def write(self, record: TrialRecord) -> None:
        """Append ``record`` and flush it to disk."""
        self._stream.write(json.dumps(record.to_json(), separators=(",", ":")) + "\n")
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Close the file."""
        self._stream.close()

    def __enter__(self) -> RecordWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_records(path: str | Path) -> list[TrialRecord]:
    """Every complete record of a JSON Lines file (a truncated or garbled line is skipped)."""
    path = Path(path)
    if not path.is_file():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        try:
            out.append(TrialRecord.from_json(json.loads(line)))
        except (json.JSONDecodeError, TypeError, KeyError):
            continue
    return out


def percentile(values: Iterable[float], q: float) -> float | None:
    """The ``q``-th percentile of ``values`` (``None`` when empty)."""
    array = np.asarray(list(values), dtype=float)
    return float(np.percentile(array, q)) if len(array) else None


def summarize(records: Iterable[TrialRecord]) -> dict[str, dict[str, Any]]:
    """Per-variant figures: success rate, actions (mean, max), holds, planning times, failures."""
    groups: dict[str, list[TrialRecord]] = defaultdict(list)
    for record in records:
        groups[record.variant].append(record)
    out = {}
    for variant, group in sorted(groups.items()):
        group.sort(key=lambda r: r.trial)
        matched = [r for r in group if r.outcome == "matched"]
        route = [it.route_time_s for r in group for it in r.iterations if it.route_time_s]
        plan = [it.plan_time_s for r in group for it in r.iterations if it.plan_time_s]
        reasons: dict[str, int] = defaultdict(int)
        for r in group:
            if r.outcome == "failed":
                reasons[r.reason.split(":")[0]] += 1
        actions = [r.actions for r in matched]
        out[variant] = {
            "policy": group[0].policy,
            "tunnel_costs": group[0].tunnel_costs,
            "trials": len(group),
            "matched": len(matched),
            "gave_up": sum(r.outcome == "gave_up" for r in group),
            "failed": sum(r.outcome == "failed" for r in group),
            "failure_reasons": dict(sorted(reasons.items())),
            "success_rate": len(matched) / len(group),
            "mean_actions_matched": float(np.mean(actions)) if actions else None,
            "max_actions_matched": int(max(actions)) if actions else None,
            "mean_actions_all": float(np.mean([r.actions for r in group])),
            "mean_start_distance": _mean(r.start_distance for r in group),
            "mean_actions_per_start_distance": _mean(
                r.actions / r.start_distance for r in matched if r.start_distance
            ),
            "tunnel_steps": int(sum(r.tunnel_steps for r in group)),
            "held_steps": int(sum(r.held_steps for r in group)),
            "hold_points": int(sum(r.hold_points for r in group)),
            "failed_at_tunnel": int(sum(r.failed_at_tunnel for r in group)),
            "robot_refusals": int(sum(len(r.robot_refusals) for r in group)),
            "robot_time_mean_s": _mean(r.robot_time_s for r in group if r.robot_time_s),
            "route_time_median_s": percentile(route, 50),
            "route_time_p99_s": percentile(route, 99),
            "route_time_max_s": max(route, default=None),
            "plan_time_median_s": percentile(plan, 50),
            "plan_time_p99_s": percentile(plan, 99),
            "sim_time_s": float(sum(r.sim_time_s for r in group)),
            "wall_time_s": float(sum(r.wall_time_s for r in group)),
            "by_goal_kind": {
                kind: {
                    "trials": sum(r.goal_kind == kind for r in group),
                    "matched": sum(r.goal_kind == kind for r in matched),
                }
                for kind in sorted({r.goal_kind for r in group})
            },
        }
    return out


def _mean(values: Iterable[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value
