"""Fuzz every surface that reads user input and count the outcomes (issue 14).

Run: ``python benchmarks/fuzz_inputs.py [--cases 10000] [--surface NAME ...] [--seed 0]``.
Inputs come from ``tests/fuzz_corpus.py`` (mutations of the bundled scenes and cables, garbage
JSON Lines). Each surface runs in a worker process that reports every case; a case that takes
longer than ``--timeout-s`` counts as a hang (the worker is killed and restarted after it), a
worker that dies counts its case as another exception (a process crash). The table:

    surface | inputs | ok | PolyrouteError | other exceptions | hangs

For ``plan --batch`` an input is a line: a line (an empty one too) without exactly one answer,
in order, or with an ``internal error`` answer, counts as another exception.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import random
import select
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from machine import describe  # noqa: E402

SURFACES = ("load_scene", "decompose", "read_cable", "encode", "plan_route", "plan --batch")
#: Lines per ``polyroute plan --batch`` run.
BATCH_CHUNK = 100


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=10_000, help="inputs per surface")
    parser.add_argument("--surface", action="append", choices=SURFACES, help="default: all")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout-s", type=float, default=30.0, help="a case over it hangs")
    parser.add_argument("--examples", action="store_true", help="show one input per escape")
    parser.add_argument("--worker", choices=SURFACES, help=argparse.SUPPRESS)
    parser.add_argument("--start", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return _worker(args.worker, args.seed, args.start, args.cases)
    print(describe())
    print(f"seed {args.seed}, {args.cases} inputs per surface, hang after {args.timeout_s:g} s")
    rows = []
    for surface in args.surface or SURFACES:
        start = time.perf_counter()
        counts, escapes = _run_surface(surface, args)
        rows.append((surface, counts, time.perf_counter() - start))
        for kind, example in sorted(escapes.items()):
            print(f"  {surface}: {kind}: {counts[kind]} (case {example})", flush=True)
    print()
    print("| surface | inputs | ok | PolyrouteError | other exceptions | hangs | time s |")
    print("|---|---|---|---|---|---|---|")
    for surface, counts, seconds in rows:
        other = sum(v for k, v in counts.items() if k.startswith("other"))
        print(
            f"| `{surface}` | {sum(counts.values()):,} | {counts['ok']:,} | "
            f"{counts['polyroute']:,} | {other:,} | {counts['hang']:,} | {seconds:.0f} |"
        )
    return 0


def _run_surface(surface: str, args: argparse.Namespace) -> tuple[collections.Counter, dict]:
    """Run cases ``0..cases-1`` in workers; returns outcome counts and one case per escape."""
    counts: collections.Counter = collections.Counter(ok=0, polyroute=0, hang=0)
    examples: dict[str, int] = {}
    step = BATCH_CHUNK if surface == "plan --batch" else 1
    timeout_s = args.timeout_s * (10 if step > 1 else 1)
    next_case = 0
    while next_case < args.cases:
        command = [sys.executable, __file__, "--worker", surface, "--seed", str(args.seed)]
        command += ["--start", str(next_case), "--cases", str(args.cases)]
        worker = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, bufsize=1)
        assert worker.stdout is not None
        started = False
        while next_case < args.cases:
            limit = timeout_s + (60.0 if not started else 0.0)  # imports and set-up first
            ready, _, _ = select.select([worker.stdout], [], [], limit)
            if not ready:
                for case in range(next_case, min(next_case + step, args.cases)):
                    counts["hang"] += 1
                    examples.setdefault("hang", case)
                next_case += step
                worker.kill()
                break
            line = worker.stdout.readline()
            if not line:
                worker.wait()
                kind = f"other: process crash (exit {worker.returncode})"
                for case in range(next_case, min(next_case + step, args.cases)):
                    counts[kind] += 1
                    examples.setdefault(kind, case)
                next_case += step
                break
            started = True
            case_text, kind = line.rstrip("\n").split(" ", 1)
            case = int(case_text)
            counts[kind] += 1
            if kind not in ("ok", "polyroute"):
                examples.setdefault(kind, case)
            next_case = case + 1
        worker.stdout.close()
        worker.wait()
    return counts, examples


# --- the worker: one surface, cases from --start on, one report line each -------------------


def _worker(surface: str, seed: int, start: int, stop: int) -> int:
    import fuzz_corpus

    from polyroute.errors import PolyrouteError

    run = _surface_runner(surface, fuzz_corpus)
    step = BATCH_CHUNK if surface == "plan --batch" else 1
    with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
        for first in range(start, stop, step):
            rng = random.Random(f"{surface}/{seed}/{first}")
            folder = Path(tmp) / str(first)
            if step > 1:
                for case, kind in run(rng, folder, first, min(first + step, stop)):
                    print(case, kind, flush=True)
                continue
            try:
                run(rng, folder)
                kind = "ok"
            except PolyrouteError:
                kind = "polyroute"
            except Exception as exc:  # what the issue counts: anything else
                where = traceback.extract_tb(exc.__traceback__)[-1]
                kind = f"other: {type(exc).__name__} at {Path(where.filename).name}:{where.lineno}"
            print(first, kind, flush=True)
    return 0


def _surface_runner(surface: str, corpus: Any) -> Any:
    if surface == "load_scene":
        from polyroute.scene import load_scene

        return lambda rng, folder: load_scene(corpus.scene_case(rng, folder))
    if surface == "decompose":
        return _decompose_runner(corpus)
    if surface == "read_cable":
        from polyroute.encoding import read_cable

        return lambda rng, folder: read_cable(corpus.cable_case(rng, folder))
    if surface == "encode":
        return _encode_runner(corpus)
    if surface == "plan_route":
        from polyroute.routing import plan_route

        def route(rng: random.Random, folder: Path) -> None:
            current, goal, kwargs = corpus.route_case(rng)
            plan_route(current, goal, **kwargs)

        return route
    return _batch_runner(corpus)


def _decompose_runner(corpus: Any) -> Any:
    """``decompose`` (layered, then corners, in turn) on small fuzzed scenes that load."""
    import inspect

    from polyroute.decomposition import decompose
    from polyroute.errors import PolyrouteError
    from polyroute.scene import scene_from_dict

    bounded = "time_limit_s" in inspect.signature(decompose).parameters
    extra = {"time_limit_s": 20.0} if bounded else {}

    def run(rng: random.Random, folder: Path) -> None:
        for _ in range(500):  # the first scene of the case that loads
            try:
                scene = scene_from_dict(corpus.small_scene(rng))
                break
            except PolyrouteError:
                continue
        else:
            raise RuntimeError("no loadable scene in 500 tries")
        backend = rng.choice(["layered", "corners"])
        decompose(scene, backend=backend, cache=False, **extra)

    return run


def _encode_runner(corpus: Any) -> Any:
    from polyroute.decomposition import decompose
    from polyroute.encoding import EncodeOptions, encode
    from polyroute.graph import build_graph
    from polyroute.scene import load_scene

    scene = load_scene("nist_board")
    graph = build_graph(decompose(scene, cache=False), scene)

    def run(rng: random.Random, folder: Path) -> None:
        options = corpus.encode_options(rng)
        encode(corpus.points_case(rng), graph, options=EncodeOptions(**options))

    return run


def _batch_runner(corpus: Any) -> Any:
    """Runs ``polyroute plan --batch`` in-process on chunks of lines, checking every answer."""
    import contextlib
    import io

    import polyroute.cli as cli

    def run(rng: random.Random, folder: Path, first: int, stop: int) -> list[tuple[int, str]]:
        lines = [
            corpus.batch_line(random.Random(f"{rng.random()}/{k}")) for k in range(first, stop)
        ]
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "cases.jsonl"
        path.write_bytes(b"\n".join(lines) + b"\n")
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                cli.main(["plan", "--batch", str(path)])
        except BaseException as exc:  # noqa: B036 -- counted as the run's escape
            answers = _answers(out.getvalue())
            crash = f"other: {type(exc).__name__} ends the run"
            return [
                (first + k, _judge(lines[k], answers.get(k + 1), crash)) for k in range(len(lines))
            ]
        answers = _answers(out.getvalue())
        return [(first + k, _judge(lines[k], answers.get(k + 1), None)) for k in range(len(lines))]

    return run


def _answers(text: str) -> dict[int, dict]:
    answers: dict[int, dict] = {}
    for row in text.splitlines():
        try:
            record = json.loads(row)
            answers[record["line"]] = record
        except (ValueError, KeyError, TypeError):
            continue
    return answers


def _judge(line: bytes, answer: dict | None, crash: str | None) -> str:
    if answer is None:
        return crash or "other: line unanswered"
    if "error" in answer:
        return "other: internal error" if "internal error" in answer["error"] else "polyroute"
    return "ok"


if __name__ == "__main__":
    os.environ.setdefault("POLYROUTE_CACHE_DIR", tempfile.mkdtemp(prefix="fuzz-cache-"))
    sys.exit(main())
