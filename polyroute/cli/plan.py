"""``polyroute plan``: the edit plan between a current and a goal configuration.

Single case::

    polyroute plan --current "-1 1 27 28 11 -1" --goal "-1 1 5 11 -1" --tunnels 5 [--json]

Batch (JSON Lines in, JSON Lines out, same order; ``-`` reads stdin)::

    polyroute plan --batch cases.jsonl

Every batch line (split at line feeds only, for a file and stdin alike) gets exactly one output
line, in order: a plan record, or an ``{"line": n, "error": ...}`` record for any bad line (an
empty one included), and the batch goes on.

Exit codes: 0 when every case was planned, 1 when a case failed (single mode: the error goes to
stderr; batch mode: at least one error record), 2 on a usage error or a batch input that cannot
be read. The formats are in ``docs/cli-plan.md``.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import sys
from collections.abc import Iterator
from typing import Any, BinaryIO, TextIO

from polyroute import bounded_json
from polyroute.errors import PolyrouteError, RoutingError
from polyroute.routing import EditPlan, plan_route

#: Keys a batch case may have; ``current`` and ``goal`` are required.
CASE_KEYS = ("current", "goal", "tunnels", "directed", "reduce_slack", "id")
#: The outside vertex, and the largest vertex id accepted (a cell number).
OUTSIDE, MAX_VERTEX = -1, 2**31 - 1
#: Most vertices in one configuration (or tunnel list).
MAX_VERTICES = 100_000
#: Default of ``--max-cells``: most alignment cells, (len(current) + 1) * (len(goal) + 1), of a
#: plan (the backtrace keeps about a byte a cell: 100 MB).
MAX_CELLS = 100_000_000
#: Longest batch line read [bytes]; a longer line is one error record.
MAX_LINE_BYTES = 2**20

#: What a blank line may hold (JSON's whitespace).
JSON_SPACE = " \t\r\n"
#: What a batch line must hold.
ONE_CASE = 'valid: one JSON object per line, such as {"current": [-1, 1], "goal": [1, -1]}'

_INTEGER = re.compile(r"[+-]?[0-9]{1,12}")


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
    parser.add_argument(
        "--max-cells",
        type=int,
        default=MAX_CELLS,
        metavar="N",
        help=f"refuse a plan of more than N alignment cells (default {MAX_CELLS:,}: ~100 MB)",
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
    if args.max_cells < 1:
        print("polyroute plan: error: --max-cells must be at least 1", file=sys.stderr)
        return 2
    current, goal = parse_vertices(args.current, "--current"), parse_vertices(args.goal, "--goal")
    check_size(current, goal, args.max_cells)
    plan = plan_route(
        current,
        goal,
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
    """Parse ``"-1 1 27"`` or ``"-1,1,27"`` into ints (ASCII digits, -1 to MAX_VERTEX)."""
    if not isinstance(text, str):  # argparse gives [] for ``--current=--``
        raise RoutingError(f"{name}: no vertices given; separate vertices by spaces or commas")
    out = []
    for token in re.split(r"[\s,]+", text.strip()):
        if not token:
            continue
        value = int(token) if _INTEGER.fullmatch(token) else token
        if type(value) is not int or not OUTSIDE <= value <= MAX_VERTEX:
            shown = token if len(token) <= 40 else token[:37] + "..."
            raise RoutingError(
                f"{name}: {shown!r} {_why_not_vertex(value)}; separate vertices by spaces or commas"
            )
        out.append(int(token))
    if len(out) > MAX_VERTICES:
        raise RoutingError(f"{name}: {len(out):,} vertices; valid: at most {MAX_VERTICES:,}")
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


class _ReadError(Exception):
    """Reading the batch input failed after ``line`` lines (an OS error, not a bad line)."""

    def __init__(self, line: int, cause: OSError) -> None:
        super().__init__(f"after line {line}: {cause}")


def _run_batch(args: argparse.Namespace) -> int:
    if args.max_cells < 1:
        print("polyroute plan: error: --max-cells must be at least 1", file=sys.stderr)
        return 2
    name = "stdin" if args.batch == "-" else f"batch file {args.batch}"
    try:
        if args.batch == "-":
            if sys.stdin is None:
                raise OSError("stdin is closed")
            source: BinaryIO | TextIO = getattr(sys.stdin, "buffer", sys.stdin)
        else:
            source = open(args.batch, "rb")
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        print(f"polyroute plan: error: cannot read {name}: {exc}", file=sys.stderr)
        return 2
    try:
        failed = _write_batch(source, sys.stdout, keep_slack=args.keep_slack, args=args)
    except _ReadError as exc:
        print(f"polyroute plan: error: cannot read {name} {exc}", file=sys.stderr)
        return 2
    finally:
        if args.batch != "-":
            source.close()
    if failed:
        print(f"polyroute plan: {failed} case(s) failed", file=sys.stderr)
    return 1 if failed else 0


def batch_lines(source: BinaryIO | TextIO) -> Iterator[tuple[int, str | None, str]]:
    """``(number, text, problem)`` of each line of ``source``, split at line feeds only.

    A bare CR stays inside its line, whether the batch comes from a file or stdin; the last
    line needs no line feed. ``text`` is ``None`` and ``problem`` says why for a line longer
    than :data:`MAX_LINE_BYTES` (the rest of it is skipped unread) or not UTF-8. An OS error
    while reading raises :class:`_ReadError`.
    """
    newline = "\n" if isinstance(source, io.TextIOBase) else b"\n"
    number = 0

    def read() -> bytes | str:
        try:
            return source.readline(MAX_LINE_BYTES + 1)
        except OSError as exc:
            raise _ReadError(number, exc) from exc

    while True:
        raw = read()
        if not raw:
            return
        number += 1
        if len(raw) > MAX_LINE_BYTES and not raw.endswith(newline):  # type: ignore[arg-type]
            while raw and not raw.endswith(newline):  # type: ignore[arg-type]
                raw = read()
            yield number, None, f"the line is longer than {MAX_LINE_BYTES:,} bytes"
            continue
        if isinstance(raw, bytes):
            try:
                raw = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                yield number, None, f"the line is not UTF-8 text: {exc}"
                continue
        yield number, raw, ""


def _write_batch(
    source: BinaryIO | TextIO, out: TextIO, *, keep_slack: bool, args: argparse.Namespace | None
) -> int:
    """Answer every line, one output line each, in order; returns the count of error records."""
    max_cells = getattr(args, "max_cells", MAX_CELLS)
    failed = 0
    for number, line, problem in batch_lines(source):
        case: Any = None
        try:
            if line is None:
                raise RoutingError(problem)
            if not line.strip(JSON_SPACE):
                kind = "an empty line" if not line.strip("\r\n") else "a blank line"
                raise RoutingError(f"{kind} holds no case; {ONE_CASE}")
            case = bounded_json.loads(line, what="case", error=RoutingError)
            record = {
                "line": number,
                **_batch_case(case, keep_slack=keep_slack, max_cells=max_cells),
            }
        except PolyrouteError as exc:
            failed += 1
            record = {"line": number, **_echo_id(case), "error": str(exc)}
        except Exception as exc:  # a bug of ours: still one error line, and the batch goes on
            failed += 1
            record = {
                "line": number,
                **_echo_id(case),
                "error": f"internal error, please report it: {type(exc).__name__}: {exc}",
            }
        out.write(json.dumps(record, allow_nan=False) + "\n")
    return failed


def _echo_id(case: Any) -> dict[str, Any]:
    """``{"id": ...}`` of a parsed case when it has one that JSON can write, else ``{}``."""
    if not isinstance(case, dict) or "id" not in case:
        return {}
    try:
        json.dumps(case["id"], allow_nan=False)
    except ValueError:  # NaN or Infinity: not JSON
        return {}
    return {"id": case["id"]}


def _batch_case(case: Any, *, keep_slack: bool, max_cells: int) -> dict[str, Any]:
    if not isinstance(case, dict):
        raise RoutingError(f"a case must be a JSON object, got {_shown(case)}; {ONE_CASE}")
    unknown = sorted(set(case) - set(CASE_KEYS))
    if unknown:
        raise RoutingError(f"unknown key(s) {unknown}; valid keys: {', '.join(CASE_KEYS)}")
    missing = [k for k in ("current", "goal") if k not in case]
    if missing:
        raise RoutingError(f"missing key(s) {missing}; a case needs 'current' and 'goal'")
    if "id" in case and not _echo_id(case):
        raise RoutingError("'id' holds NaN or Infinity, which JSON cannot carry; valid: any JSON")
    sequences = {
        key: check_vertices(case[key], repr(key))
        for key in ("current", "goal", "tunnels")
        if key in case
    }
    for key in ("directed", "reduce_slack"):
        if key in case and not isinstance(case[key], bool):
            raise RoutingError(f"{key!r} must be true or false, got {_shown(case[key])}")
    check_size(sequences["current"], sequences["goal"], max_cells)
    plan = plan_route(
        sequences["current"],
        sequences["goal"],
        tunnels=sequences.get("tunnels", ()),
        directed=case.get("directed", False),
        reduce_slack=case.get("reduce_slack", not keep_slack),
    )
    result = plan_to_json(plan)
    if "id" in case:
        result = {"id": case["id"], **result}
    return result


def check_vertices(values: Any, name: str) -> list[int]:
    """A JSON array of vertex ids: integers (no floats, no booleans) from -1 to MAX_VERTEX."""
    if not isinstance(values, list):
        raise RoutingError(f"{name} must be a JSON array of integers, got {_shown(values)}")
    if len(values) > MAX_VERTICES:
        raise RoutingError(
            f"{name} has {len(values):,} entries; valid: at most {MAX_VERTICES:,} vertices"
        )
    for k, value in enumerate(values):
        if type(value) is not int or not OUTSIDE <= value <= MAX_VERTEX:
            raise RoutingError(f"{name}[{k}] = {_shown(value)} {_why_not_vertex(value)}")
    return values


def check_size(current: list[int], goal: list[int], max_cells: int) -> None:
    """Refuse a plan whose alignment table would exceed ``max_cells`` entries (its memory)."""
    cells = (len(current) + 1) * (len(goal) + 1)
    if cells > max_cells:
        raise RoutingError(
            f"a {len(current)} x {len(goal)} plan needs {cells:,} alignment cells (about a byte "
            f"each), over the limit of {max_cells:,}; raise it with --max-cells"
        )


def _why_not_vertex(value: Any) -> str:
    valid = f"valid: integers from -1 (outside) to {MAX_VERTEX:,}"
    if type(value) is not int:
        return f"is not an integer (no floats, no booleans); {valid}"
    return f"is {'below -1' if value < OUTSIDE else 'above the largest vertex id'}; {valid}"


def _shown(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
