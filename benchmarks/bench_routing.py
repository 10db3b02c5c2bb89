"""Benchmark the routing stage against a naive DP and rapidfuzz.

Run ``python benchmarks/bench_routing.py`` (about two minutes) or ``--quick`` (seconds). With
``--baseline DIR`` (a directory holding another checkout's ``polyroute`` package, e.g. from
``git archive <commit> polyroute | tar -x -C DIR``) that version's ``plan_route`` is timed in the
same run, row by row, and its plans are checked to be identical (both checkouts' numba kernels
are then compiled in one child process with an empty cache, see ``baseline.compile_both_here``).

Inputs: slack-free sequences of cells ``0..63`` framed by ``-1`` (outside), ``n = m``. "near":
the goal is the current with a quarter of its elements replaced (the usual closed-loop case),
"random": an unrelated goal. "tunnels": 6 of the 64 cells are tunnels, so most sequences have a
few tunnel elements away from the ends; without them the cost is unit (bit-parallel kernel).

Columns, all medians of repeated ``time.perf_counter_ns`` runs, in microseconds:

* ``kernel``: the kernel ``plan_route`` uses: ``bits`` (unit costs, bit-parallel) or ``dp``
  (tunnel costs), in pure Python (``/py``, up to ``PYTHON_MAX_CELLS``) or compiled (``/jit``).
* ``plan``: ``plan_route`` (validation, slack reduction, both directions, backtrace as the
  plan's ``alignment`` rows; the ``EditAction`` records are built on first read of ``actions``).
* ``+records``: ``plan_route`` and then reading ``plan.actions`` (every record built).
* ``cost``: ``edit_distance`` (both directions, no backtrace).
* ``naive``: the plainest pure-Python DP with the same cost model: full matrix for both
  directions, then backtrace (skipped above n = 1000).
* ``rapidfuzz``: ``rapidfuzz.distance.Levenshtein.editops`` on both directions (unit costs,
  plain equality: not our cost model, the practical limit for the unit case).
* ``peak MB``: ``tracemalloc`` peak of one ``plan_route`` call (numpy arrays included; the
  compiled kernels' scratch is allocated with numpy, only their O(n + m) rows are not traced;
  a scratch of at most ``polyroute.routing.dp.SCRATCH_KEEP_BYTES`` is the thread's kept buffer,
  allocated by an earlier call, so small plans show 0.0).
* ``paired``, ``before``, ``before/paired``: with ``--baseline`` only, ``plan_route`` of ours
  and of the baseline checkout timed in alternating blocks of calls in one loop (so both see
  the same host speed), and their ratio.

The header also gives the one-off cost of the compiled kernels in a fresh process: the first
``plan_route`` that needs them imports numba and loads the cached machine code (``cache warm``),
or compiles it when there is no cache yet (``cache cold``, measured with an empty
``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from functools import partial
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline import active, compile_both_here, load_checkout  # noqa: E402
from machine import host_speed_us  # noqa: E402

from polyroute.routing import edit_distance, is_unit_cost, plan_route  # noqa: E402
from polyroute.routing.plan import PYTHON_MAX_CELLS  # noqa: E402

CELLS = 64
TUNNELS = frozenset(range(0, CELLS, 11))  # 6 tunnel cells


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def slack_free(rng: random.Random, n: int) -> list[int]:
    """``-1``, then ``n - 2`` cells with no repeat and no ``x y x``, then ``-1``."""
    body: list[int] = []
    while len(body) < n - 2:
        v = rng.randrange(CELLS)
        if body and v == body[-1] or len(body) >= 2 and v == body[-2]:
            continue
        body.append(v)
    return [-1, *body, -1]


def perturb(rng: random.Random, seq: list[int], fraction: float) -> list[int]:
    out = list(seq)
    for k in rng.sample(range(1, len(seq) - 1), int(fraction * (len(seq) - 2))):
        while True:
            v = rng.randrange(CELLS)
            near = out[max(0, k - 2) : k] + out[k + 1 : k + 3]
            if v not in near:
                out[k] = v
                break
    return out


def naive_plan(cur: list[int], goal: list[int], tunnels: frozenset[int]) -> int:
    """Plainest DP: full matrix per direction, min() of three, backtrace of the winner."""

    def nb(s, k):
        return {s[x] for x in (k - 1, k + 1) if 0 <= x < len(s)}

    def one(a, b):
        n, m = len(a), len(b)
        ca = [1 + (2 * min(k, n - 1 - k) if v in tunnels else 0) for k, v in enumerate(a)]
        cb = [1 + (2 * min(k, m - 1 - k) if v in tunnels else 0) for k, v in enumerate(b)]

        def sub(i, j):
            if a[i] == b[j] and (a[i] != -1 or nb(a, i) & nb(b, j)):
                return 0
            return ca[i] + cb[j] - 1

        d = [[0] * (m + 1) for _ in range(n + 1)]
        for i in range(1, n + 1):
            d[i][0] = d[i - 1][0] + ca[i - 1]
        for j in range(1, m + 1):
            d[0][j] = d[0][j - 1] + cb[j - 1]
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                d[i][j] = min(
                    d[i - 1][j - 1] + sub(i - 1, j - 1),
                    d[i - 1][j] + ca[i - 1],
                    d[i][j - 1] + cb[j - 1],
                )
        return d, sub, ca, cb

    results = [one(cur, goal), one(cur, goal[::-1])]
    best = min(results, key=lambda r: r[0][-1][-1])
    d, sub, ca, cb = best
    i, j, ops = len(d) - 1, len(d[0]) - 1, []
    while i or j:
        if i and j and d[i - 1][j - 1] + sub(i - 1, j - 1) == d[i][j]:
            i, j = i - 1, j - 1
        elif i and d[i - 1][j] + ca[i - 1] == d[i][j]:
            i -= 1
        else:
            j -= 1
        ops.append((i, j))
    return d[-1][-1]


def both_editops(levenshtein, cur, goal, rgoal):
    return levenshtein.editops(cur, goal), levenshtein.editops(cur, rgoal)


def load_baseline(directory: str) -> SimpleNamespace:
    """The routing package of the checkout in ``directory`` (run it inside ``active``)."""
    return load_checkout(directory, ("routing",))


def plan_key(plan) -> tuple:
    """Everything a plan says, as plain values (to compare plans of two versions)."""
    actions = [(a.op, a.i, a.j, a.vertex_from, a.vertex_to, a.cost) for a in plan.actions]
    return plan.cost, plan.reversed, plan.current, plan.goal, actions, plan.directed, plan.tunnels


def first_call_s(cache_dir: str) -> float:
    """Seconds of the first compiled ``plan_route`` in a fresh process using ``cache_dir``."""
    code = (
        "import time, polyroute.routing as r\n"
        "a = [-1, *range(1, 19), -1]; b = [-1, *range(3, 21), -1]\n"
        "t = time.perf_counter(); r.plan_route(a, b, tunnels={5}); u = time.perf_counter()\n"
        "r.plan_route(a, b); print(u - t + time.perf_counter() - u)\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True, check=True
    )
    return float(out.stdout)


def median_us(fn, budget_s: float, max_reps: int) -> float:
    fn()  # warm-up
    times = []
    deadline = time.perf_counter() + budget_s
    while len(times) < max_reps and (len(times) < 3 or time.perf_counter() < deadline):
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1000.0


def median_pair_us(fn, fn_before, budget_s: float, max_reps: int, before) -> tuple[float, float]:
    """:func:`median_us` of ``fn`` and of ``fn_before`` (run with ``before`` active), interleaved.

    The two alternate in blocks of :data:`PAIR_BLOCK` calls in one loop (the first call of each
    block, after the switch of packages, is not counted), so both see the same host speed: it
    drifts within seconds here, and two separate timing windows give unfair ratios.
    """
    times: list[int] = []
    times_before: list[int] = []
    deadline = time.perf_counter() + budget_s

    def block(run, out: list[int]) -> None:
        run()
        for _ in range(PAIR_BLOCK):
            t0 = time.perf_counter_ns()
            run()
            out.append(time.perf_counter_ns() - t0)

    while len(times) < max_reps and (len(times) < 3 * PAIR_BLOCK or time.perf_counter() < deadline):
        block(fn, times)
        with active(before):
            block(fn_before, times_before)
    return statistics.median(times) / 1000.0, statistics.median(times_before) / 1000.0


#: Calls per block of :func:`median_pair_us`.
PAIR_BLOCK = 20


def peak_mb(fn) -> float:
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:,.0f}" if x >= 100 else f"{x:.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, short budgets")
    parser.add_argument("--baseline", metavar="DIR", help="time this checkout's plan_route too")
    args = parser.parse_args()
    if args.baseline:
        compile_both_here()  # the two checkouts' kernels, compiled in one process
    before = load_baseline(args.baseline) if args.baseline else None
    sizes = (10, 20, 50, 100) if args.quick else (10, 20, 50, 100, 1000, 5000)
    budget = 0.1 if args.quick else 0.6
    try:
        from rapidfuzz.distance import Levenshtein
    except ImportError:
        Levenshtein = None  # noqa: N806

    print(f"platform : {platform.platform()}")
    print(f"cpu      : {cpu_model()} ({__import__('os').cpu_count()} logical CPUs)")
    print(f"python   : {platform.python_version()}   numpy {np.__version__}", end="")
    if Levenshtein is not None:
        import rapidfuzz

        print(f"   rapidfuzz {rapidfuzz.__version__}")
    else:
        print("   rapidfuzz not installed")
    import numba

    with tempfile.TemporaryDirectory() as cache:
        cold, warm = first_call_s(cache), first_call_s(cache)
    print(
        f"numba    : {numba.__version__}; first compiled plan in a fresh process: "
        f"{cold:.2f} s cache cold (compile), {warm:.2f} s cache warm (import + load)"
    )
    print(f"host     : sum(range(1000)) takes {host_speed_us():.1f} us in this process")
    print("times: median microseconds; ratios: naive/plan and plan/rapidfuzz")
    header = (
        f"{'n=m':>5} {'tunnels':>7} {'goal':>6} {'cost':>6} {'kernel':>9} {'plan':>9} "
        f"{'+records':>9} {'cost-only':>9} {'naive':>11} {'rapidfuzz':>9} {'naive/plan':>10} "
        f"{'plan/rf':>8} {'peak MB':>8}"
    )
    if before is not None:
        header += f" {'paired':>9} {'before':>9} {'before/paired':>11}"
    print(header)
    print("-" * len(header))
    rng = random.Random(20240611)
    for n in sizes:
        cur = slack_free(rng, n)
        goals = {"near": perturb(rng, cur, 0.25), "random": slack_free(rng, n)}
        for tunnels in (frozenset(), TUNNELS):
            for kind, goal in goals.items():
                reps = 20000 if n <= 100 else 50
                cost = edit_distance(cur, goal, tunnels=tunnels)
                run_plan = partial(plan_route, cur, goal, tunnels=tunnels)
                t_plan = median_us(run_plan, budget, reps)
                t_records = median_us(lambda run=run_plan: run().actions, budget, reps)
                t_cost = median_us(partial(edit_distance, cur, goal, tunnels=tunnels), budget, reps)
                t_naive = None
                if n <= 1000:
                    assert naive_plan(cur, goal, tunnels) == cost
                    t_naive = median_us(
                        partial(naive_plan, cur, goal, tunnels), budget, reps if n < 1000 else 3
                    )
                t_rf = None
                if Levenshtein is not None:
                    run_rf = partial(both_editops, Levenshtein, cur, goal, goal[::-1])
                    t_rf = median_us(run_rf, budget, reps)
                mem = peak_mb(run_plan)
                unit = is_unit_cost(cur, goal, tunnels=tunnels)
                jit = (len(cur) + 1) * (len(goal) + 1) > PYTHON_MAX_CELLS
                kernel = ("bits" if unit else "dp") + ("/jit" if jit else "/py")
                line = (
                    f"{n:>5} {'yes' if tunnels else 'no':>7} {kind:>6} {cost:>6} {kernel:>9} "
                    f"{fmt(t_plan):>9} {fmt(t_records):>9} {fmt(t_cost):>9} "
                    f"{fmt(t_naive) if t_naive else 'skipped':>11} {fmt(t_rf):>9} "
                    f"{fmt(t_naive / t_plan) if t_naive else '-':>10} "
                    f"{fmt(t_plan / t_rf) if t_rf else '-':>8} {mem:>8.1f}"
                )
                if before is not None:
                    run_before = partial(before.routing.plan_route, cur, goal, tunnels=tunnels)
                    ours_key = plan_key(run_plan())
                    with active(before):  # its lazily imported kernels are its own
                        assert plan_key(run_before()) == ours_key, (n, kind)
                    t_pair, t_before = median_pair_us(
                        run_plan, run_before, 2 * budget, reps, before
                    )
                    line += f" {fmt(t_pair):>9} {fmt(t_before):>9} {fmt(t_before / t_pair):>11}"
                print(line, flush=True)
    print("naive is skipped above n = 1000 (it would take minutes); rapidfuzz times two editops")
    print("calls (goal and reversed goal) with plain equality and unit costs.")
    print(f"host     : sum(range(1000)) takes {host_speed_us():.1f} us at the end")


if __name__ == "__main__":
    main()
