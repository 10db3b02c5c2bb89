"""``polyroute plan``: the edit plan between a current and a goal configuration.

Single case::

    polyroute plan --current "-1 1 27 28 11 -1" --goal "-1 1 5 11 -1" --tunnels 5 [--json]

Batch (JSON Lines in, JSON Lines out, same order; ``-`` reads stdin)::

    polyroute plan --batch cases.jsonl

Exit codes: 0 when every case was planned, 1 when a case failed (single mode: the error goes to
stderr; batch mode: an ``{"line": n, "error": ...}`` record takes that case's place and the batch
goes on), 2 on a usage error or an unreadable batch file. The formats are in ``docs/cli-plan.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Iterable
from typing import Any, TextIO

from polyroute.errors import PolyrouteError, RoutingError
from polyroute.routing import EditPlan, plan_route

#: Keys a batch case may have; ``current`` and ``goal`` are required.
CASE_KEYS = ("current", "goal", "tunnels", "directed", "reduce_slack", "id")


def register(subparsers: Any) -> None:
    """Add the ``plan`` subcommand."""
    parser = subparsers.add_parser(
        "plan",
        help="edit actions from a current to a goal configuration",
        description=(
            "Align a current configuration to a goal configuration with the tunnel-aware edit "
            "distance and print the actions. Vertices are integers separated by spaces or "
            "commas; -1 is the outside."
        ),
    )
    parser.add_argument("--current", metavar="VERTICES", help='e.g. "-1 1 27 28 11 -1"')
    parser.add_argument("--goal", metavar="VERTICES", help="the goal configuration")
    parser.add_argument("--tunnels", metavar="VERTICES", default="", help='e.g. "5 6"')
    parser.add_argument(
        "--directed", action="store_true", help="fixed head and tail: never reverse the goal"
    )
    parser.add_argument(
        "--keep-slack", action="store_true", help="do not reduce slack (x y x -> x) first"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--batch",
        metavar="FILE",
        help="JSON Lines file of cases ('-' for stdin); writes one JSON result per line",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``polyroute plan``; returns the exit code."""
    if args.batch is not None:
        if args.current is not None or args.goal is not None:
            print("polyroute plan: error: --batch excludes --current/--goal", file=sys.stderr)
            return 2
        return _run_batch(args)
    if args.current is None or args.goal is None:
        print("polyroute plan: error: give --current and --goal, or --batch", file=sys.stderr)
        return 2
    plan = plan_route(
        parse_vertices(args.current, "--current"),
        parse_vertices(args.goal, "--goal"),
        tunnels=parse_vertices(args.tunnels, "--tunnels"),
        directed=args.directed,
        reduce_slack=not args.keep_slack,
    )
    if args.json:
        print(json.dumps(plan_to_json(plan)))
    else:
        print(format_table(plan))
    return 0


def parse_vertices(text: str, name: str) -> list[int]:
    """Parse ``"-1 1 27"`` or ``"-1,1,27"`` into ints."""
    out = []
    for token in re.split(r"[\s,]+", text.strip()):
        if not token:
            continue
        try:
            out.append(int(token))
        except ValueError:
            raise RoutingError(
                f"{name}: {token!r} is not an integer; give vertices as integers separated by "
                f"spaces or commas, -1 for the outside"
            ) from None
    return out


def plan_to_json(plan: EditPlan) -> dict[str, Any]:
    """The stable JSON form of a plan (see ``docs/cli-plan.md``)."""
    return {
        "cost": plan.cost,
        "reversed": plan.reversed,
        "directed": plan.directed,
        "current": list(plan.current),
        "goal": list(plan.goal),
        "tunnels": sorted(plan.tunnels),
        "actions": [
            {
                "op": a.op,
                "i": a.i,
                "j": a.j,
                "vertex_from": a.vertex_from,
                "vertex_to": a.vertex_to,
                "cost": a.cost,
            }
            for a in plan.actions
        ],
    }


def format_table(plan: EditPlan) -> str:
    """The plan as a readable table with a summary line."""

    def cell(value: int | None) -> str:
        return "-" if value is None else str(value)

    rows = [("step", "op", "i", "j", "from", "to", "cost")]
    for step, a in enumerate(plan.actions, 1):
        rows.append(
            (str(step), a.op, cell(a.i), cell(a.j), cell(a.vertex_from), cell(a.vertex_to),
             str(a.cost))
        )  # fmt: skip
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = [
        "  ".join(
            v.ljust(w) if c == 1 else v.rjust(w)
            for c, (v, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.append(
        f"total cost: {plan.cost}   reversed: {'yes' if plan.reversed else 'no'}   "
        f"directed: {'yes' if plan.directed else 'no'}   "
        f"edits: {len(plan.edits)} of {len(plan.actions)} steps"
    )
    return "\n".join(lines)


def _run_batch(args: argparse.Namespace) -> int:
    try:
        if args.batch == "-":
            lines = list(sys.stdin)
        else:
            with open(args.batch, encoding="utf-8") as handle:
                lines = handle.readlines()
    except (OSError, UnicodeDecodeError) as exc:
        print(f"polyroute plan: error: cannot read batch file {args.batch}: {exc}", file=sys.stderr)
        return 2
    failed = _write_batch(lines, sys.stdout, keep_slack=args.keep_slack)
    if failed:
        print(f"polyroute plan: {failed} case(s) failed", file=sys.stderr)
    return 1 if failed else 0


def _write_batch(lines: Iterable[str], out: TextIO, *, keep_slack: bool) -> int:
    """Plan every non-blank line; returns the number of failed cases."""
    failed = 0
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            record = {"line": number, **_batch_case(line, keep_slack=keep_slack)}
        except PolyrouteError as exc:
            failed += 1
            record = {"line": number, **_peek_id(line), "error": str(exc)}
        out.write(json.dumps(record) + "\n")
    return failed


def _peek_id(line: str) -> dict[str, Any]:
    """``{"id": ...}`` of a case line when it has one (for error records), else ``{}``."""
    try:
        case = json.loads(line)
    except json.JSONDecodeError:
        return {}
    return {"id": case["id"]} if isinstance(case, dict) and "id" in case else {}


def _batch_case(line: str, *, keep_slack: bool) -> dict[str, Any]:
    try:
        case = json.loads(line)
    except json.JSONDecodeError as exc:
        raise RoutingError(f"not valid JSON: {exc}") from None
    if not isinstance(case, dict):
        raise RoutingError(f"a case must be a JSON object, got {type(case).__name__}")
    unknown = sorted(set(case) - set(CASE_KEYS))
    if unknown:
        raise RoutingError(f"unknown key(s) {unknown}; valid keys: {', '.join(CASE_KEYS)}")
    missing = [k for k in ("current", "goal") if k not in case]
    if missing:
        raise RoutingError(f"missing key(s) {missing}; a case needs 'current' and 'goal'")
    for key in ("current", "goal", "tunnels"):
        if key in case and not isinstance(case[key], list):
            raise RoutingError(f"{key!r} must be a JSON array of integers")
        for value in case.get(key, ()):
            if isinstance(value, float) and not math.isfinite(value):
                raise RoutingError(f"{key!r} contains {value}; entries must be integers")
    for key in ("directed", "reduce_slack"):
        if key in case and not isinstance(case[key], bool):
            raise RoutingError(f"{key!r} must be true or false")
    plan = plan_route(
        case["current"],
        case["goal"],
        tunnels=case.get("tunnels", ()),
        directed=case.get("directed", False),
        reduce_slack=case.get("reduce_slack", not keep_slack),
    )
    result = plan_to_json(plan)
    if "id" in case:
        result = {"id": case["id"], **result}
    return result
