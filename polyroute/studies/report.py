"""A study's summary as Markdown tables, next to the paper's reported figures.

``python -m polyroute.studies.report DIR`` prints the tables for the study folder ``DIR`` (its
``summary.json``, and its ``trials.jsonl`` for the progress table); :func:`summary_markdown`
and :func:`progress_markdown` return the same text.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from polyroute.studies.records import (
    SUMMARY_FILE,
    TRIALS_FILE,
    StudyError,
    TrialRecord,
    read_records,
)

#: What the paper reports for its 200 simulated trials on the NIST board (Section V).
PAPER = {"mean_actions": 4.34, "max_actions": 9, "step_time": "< 1 ms"}


def _ms(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds * 1e3:.3f}"


def _num(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def summary_markdown(summary: dict[str, Any]) -> str:
    """Markdown tables of a study summary (``summary.json``), with the paper's row first."""
    try:
        variants: dict[str, dict[str, Any]] = summary["variants"]
    except (KeyError, TypeError) as exc:
        raise StudyError("not a study summary: it has no 'variants' table") from exc
    lines = [
        "| variant | trials | matched | success | mean actions (matched) | max | mean actions "
        "(all) | mean start distance | actions / start distance | routing ms median | p99 | "
        "planning ms median | p99 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        f"| paper (Section V) | 200 | - | - | {PAPER['mean_actions']} | {PAPER['max_actions']} "
        f"| - | - | - | {PAPER['step_time']} | - | - | - |",
    ]
    for name, row in variants.items():
        mean, start = row.get("mean_actions_matched"), row.get("mean_start_distance")
        ratio = row.get("mean_actions_per_start_distance")
        lines.append(
            f"| {name} | {row['trials']} | {row['matched']} | {row['success_rate'] * 100:.1f}% "
            f"| {_num(mean)} | {row.get('max_actions_matched') or '-'} "
            f"| {_num(row.get('mean_actions_all'))} | {_num(start)} | {_num(ratio)} "
            f"| {_ms(row.get('route_time_median_s'))} | {_ms(row.get('route_time_p99_s'))} "
            f"| {_ms(row.get('plan_time_median_s'))} | {_ms(row.get('plan_time_p99_s'))} |"
        )
    lines += [
        "",
        "| variant | gave up | failed | failure reasons | tunnel steps | failed at a tunnel "
        "| matched (random goals) | matched (hand-made goals) | held steps (hold points) "
        "| robot refusals | robot s / trial |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in variants.items():
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(row["failure_reasons"].items())) or "-"
        kinds = row.get("by_goal_kind", {})

        def kind(k: str, kinds: dict[str, Any] = kinds) -> str:
            entry = kinds.get(k)
            return "-" if not entry else f"{entry['matched']} of {entry['trials']}"

        held = row.get("held_steps")  # summaries written before holds were counted: "-"
        holds = "-" if held is None else f"{held} ({row.get('hold_points', 0)})"
        lines.append(
            f"| {name} | {row['gave_up']} | {row['failed']} | {reasons} | {row['tunnel_steps']} "
            f"| {row['failed_at_tunnel']} | {kind('random')} | {kind('hand-made')} | {holds} "
            f"| {row.get('robot_refusals', '-')} | {_num(row.get('robot_time_mean_s'), 1)} |"
        )
    machine = summary.get("machine", {})
    engine = summary.get("engine", "mujoco")
    simulator = f"MuJoCo {machine.get('mujoco', '?')}" if engine == "mujoco" else f"{engine} engine"
    arms = summary.get("arms")  # summaries written before arms were options: not shown
    arms_text = "" if arms is None else f", {arms} arm{'s' if arms > 1 else ''}"
    lines += [
        "",
        f"Engine: {engine}. Command: `{summary.get('command', '')}`; run time "
        f"{summary.get('run_wall_time_s', 0.0) / 60:.1f} min on {machine.get('cpu', '?')} "
        f"({machine.get('cores', '?')} cores, {machine.get('workers', '?')} workers), "
        f"Python {machine.get('python', '?')}, {simulator}{arms_text}.",
    ]
    return "\n".join(lines) + "\n"


def progress_markdown(records: Sequence[TrialRecord]) -> str:
    """How each decision changed the distance to the goal, per variant.

    A decision is one policy call and the elementary steps it executed; its effect is the
    modified edit distance perceived after it minus the one before. In the paper's model every
    action lowers the distance by its cost; in a physics engine it can do less, or undo work.
    """
    changes: dict[str, list[int]] = defaultdict(list)
    steps: dict[str, int] = defaultdict(int)
    for record in records:
        its = record.iterations
        for before, after in zip(its, its[1:], strict=False):
            changes[record.variant].append(after.distance - before.distance)
            steps[record.variant] += len(before.steps)
    lines = [
        "| variant | decisions | distance lowered | unchanged | raised | mean change per "
        "decision | mean change per elementary step |",
        "|---|---|---|---|---|---|---|",
    ]
    for variant in sorted(changes):
        delta = changes[variant]
        n = len(delta)
        lower = sum(d < 0 for d in delta)
        same = sum(d == 0 for d in delta)
        per_step = sum(delta) / steps[variant] if steps[variant] else 0.0
        lines.append(
            f"| {variant} | {n} | {lower / n * 100:.1f}% | {same / n * 100:.1f}% "
            f"| {(n - lower - same) / n * 100:.1f}% | {sum(delta) / n:+.2f} | {per_step:+.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the Markdown report of a study folder (``--help`` for the usage)."""
    import argparse

    from polyroute.cli.pipes import run_piped

    parser = argparse.ArgumentParser(
        prog="python -m polyroute.studies.report",
        description="Print a study's summary (summary.json) and, when it has trials.jsonl, "
        "how each decision changed the distance to the goal, as Markdown tables.",
    )
    parser.add_argument("study_dir", metavar="STUDY_DIR", type=Path, help="the study folder")
    args = parser.parse_args(argv)
    return run_piped(lambda: _report(args.study_dir))


def _report(folder: Path) -> int:
    path = folder / SUMMARY_FILE
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
        text = summary_markdown(summary)
        records = read_records(folder / TRIALS_FILE)
    except OSError as exc:
        sys.stderr.write(f"polyroute: cannot report {path}: {exc.strerror or exc}\n")
        return 1
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        sys.stderr.write(
            f"polyroute: cannot report {path}: not valid JSON ({exc}); the study did not finish "
            f"writing it: run the study again with --resume to write it anew\n"
        )
        return 1
    except StudyError as exc:
        sys.stderr.write(f"polyroute: cannot report {path}: {exc}\n")
        return 1
    sys.stdout.write(text)
    if records:
        sys.stdout.write("\n" + progress_markdown(records))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
