"""A study's summary as Markdown tables, next to the paper's reported figures.

``python -m polyroute.studies.report DIR`` prints the tables for the study folder ``DIR`` (its
``summary.json``); :func:`summary_markdown` returns the same text.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from polyroute.studies.records import SUMMARY_FILE, StudyError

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
        "| matched (random goals) | matched (hand-made goals) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, row in variants.items():
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(row["failure_reasons"].items())) or "-"
        kinds = row.get("by_goal_kind", {})

        def kind(k: str, kinds: dict[str, Any] = kinds) -> str:
            entry = kinds.get(k)
            return "-" if not entry else f"{entry['matched']} of {entry['trials']}"

        lines.append(
            f"| {name} | {row['gave_up']} | {row['failed']} | {reasons} | {row['tunnel_steps']} "
            f"| {row['failed_at_tunnel']} | {kind('random')} | {kind('hand-made')} |"
        )
    machine = summary.get("machine", {})
    lines += [
        "",
        f"Command: `{summary.get('command', '')}`; run time "
        f"{summary.get('run_wall_time_s', 0.0) / 60:.1f} min on {machine.get('cpu', '?')} "
        f"({machine.get('cores', '?')} cores, {machine.get('workers', '?')} workers), "
        f"Python {machine.get('python', '?')}, MuJoCo {machine.get('mujoco', '?')}.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the Markdown report of the study folder given as the only argument."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        sys.stderr.write("usage: python -m polyroute.studies.report STUDY_DIR\n")
        return 2
    path = Path(args[0]) / SUMMARY_FILE
    try:
        summary = json.loads(path.read_text())
        sys.stdout.write(summary_markdown(summary))
    except (OSError, json.JSONDecodeError, StudyError) as exc:
        sys.stderr.write(f"polyroute: cannot report {path}: {exc}\n")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
