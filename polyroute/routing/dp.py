"""Dynamic programmes for the routing edit distance, and their backtraces.

Every kernel computes the same matrix ``D`` (``D[i][j]`` is the cheapest way to turn the first
``i`` current elements into the first ``j`` goal elements) and applies the same backtrace rule;
:mod:`polyroute.routing.plan` chooses among them:

* up to ``PYTHON_MAX_CELLS`` cells, pure Python, so that tiny plans never load numba:

  * :func:`bitparallel` / :func:`bitparallel_pair` -- unit costs (no tunnel away from the ends):
    Hyyrö's bit-parallel Levenshtein on Python ints, one column of ``D`` per goal element in a
    few int operations; the pair runs the goal and the reversed goal on two lanes of one int.
    The match predicate is a bit mask per column, so the outside rule costs nothing extra. The
    column deltas ``(VP, VN)`` are kept (``2 * n * m`` bits) and ``D[i][j]`` is recovered by
    popcounts during the backtrace.
  * :func:`python_dp` -- tunnel costs: a tight loop over Python lists.

* above it, the compiled kernels of :mod:`polyroute.routing.compiled` (numba), reached through
  :func:`compiled_unit_plan` (the same bit-parallel algorithm on 64-bit words) and
  :func:`compiled_plan` (the general-cost DP); each does both orientations and the backtrace in
  one call.

Backtrace rule: walking back from ``(n, m)``, take the diagonal (keep or replace) when it is
optimal, else remove (up), else insert (left). Read forwards, removals and insertions therefore
come as early as the optimum allows: ``[1, 2] -> [3]`` is "remove 1, replace 2 by 3", not
"replace 1 by 3, remove 2".

With ``bound`` given, :func:`python_dp` (and the compiled general-cost fill) give up as soon as
the final cost cannot be below ``bound``: every path through row ``i`` at column ``j`` still needs
``|(n - i) - (m - j)|`` unit-or-dearer insertions or removals.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from operator import add
from typing import Any

import numpy as np

from polyroute.errors import RoutingError
from polyroute.lazy import lazy_module
from polyroute.routing.cost import Problem, outside_matches
from polyroute.sequences import OUTSIDE

#: One backtrace step: ``(op, i, j, vertex_from, vertex_to, cost)``.
Step = tuple[str, int | None, int | None, int | None, int | None, int]

#: Rows between two checks of ``bound`` in the row-wise kernels.
_BOUND_EVERY = 4


def column_masks(current: tuple[int, ...], goal: tuple[int, ...]) -> list[int]:
    """For each goal index ``j``, the bit mask of the current indices ``i`` that match it."""
    by_vertex: dict[int, int] = {}
    get = by_vertex.get
    bit = 1
    for vertex in current:
        by_vertex[vertex] = get(vertex, 0) | bit
        bit <<= 1
    masks = [get(vertex, 0) for vertex in goal]
    if OUTSIDE in by_vertex and OUTSIDE in goal:
        # The outside rule replaces plain equality for the -1.
        for j, rows in outside_matches(current, goal).items():
            mask = 0
            for i in rows:
                mask |= 1 << i
            masks[j] = mask
    return masks


def bitparallel(masks: list[int], n: int, *, store: bool) -> tuple[int, Any]:
    """Unit-cost distance by Hyyrö's bit-parallel algorithm.

    Args:
        masks: :func:`column_masks` of the problem.
        n: length of the current sequence.
        store: keep what :func:`bitparallel_backtrace` needs.

    Returns:
        ``(cost, state)``; ``state`` is ``(masks, vp_columns, vn_columns)`` when ``store`` (for
        :func:`bitparallel_backtrace`), else ``None``.
    """
    full = (1 << n) - 1
    vp, vn = full, 0
    vps = [vp] if store else None
    vns = [vn] if store else None
    for x in masks:
        x |= vn
        d0 = ((((x & vp) + vp) ^ vp) | x) & full
        hp = vn | (full ^ (d0 | vp))
        hn = d0 & vp
        hp = ((hp << 1) | 1) & full
        hn = (hn << 1) & full
        vp = hn | (full ^ (d0 | hp))
        vn = hp & d0
        if store:
            vps.append(vp)  # type: ignore[union-attr]
            vns.append(vn)  # type: ignore[union-attr]
    cost = len(masks) + vp.bit_count() - vn.bit_count()
    return cost, ((masks, vps, vns) if store else None)


def bitparallel_pair(masks: list[int], n: int, *, store: bool) -> tuple[int, int, Any]:
    """:func:`bitparallel` of the goal and of the reversed goal in one pass, on two bit lanes.

    The forward lane is bits ``0 .. n - 1`` of one int, the reversed lane bits
    ``n + 1 .. 2 n``, with a guard bit ``n`` between them that every mask clears: the carry of the
    addition and the shifts that leave the low lane stop there, so each lane computes exactly
    what :func:`bitparallel` computes, at the interpreter cost of one.

    Returns:
        ``(cost, cost_reversed, packed)``; with ``store``, :func:`bitparallel_lane` turns
        ``packed`` into the ``state`` of either orientation.
    """
    shift = n + 1
    low = (1 << n) - 1
    full = low | (low << shift)
    ones = (1 | (1 << shift)) & full
    vp, vn = full, 0
    vps = [vp] if store else None
    vns = [vn] if store else None
    for x in [f | (r << shift) for f, r in zip(masks, reversed(masks), strict=True)]:
        x |= vn
        d0 = ((((x & vp) + vp) ^ vp) | x) & full
        hp = vn | (full ^ (d0 | vp))
        hn = d0 & vp
        hp = ((hp << 1) | ones) & full
        hn = (hn << 1) & full
        vp = hn | (full ^ (d0 | hp))
        vn = hp & d0
        if store:
            vps.append(vp)  # type: ignore[union-attr]
            vns.append(vn)  # type: ignore[union-attr]
    m = len(masks)
    cost = m + (vp & low).bit_count() - (vn & low).bit_count()
    cost_r = m + (vp >> shift).bit_count() - (vn >> shift).bit_count()
    return cost, cost_r, ((masks, vps, vns, shift) if store else None)


def bitparallel_lane(packed: Any, *, reverse: bool) -> Any:
    """The :func:`bitparallel` ``state`` of one lane of :func:`bitparallel_pair`."""
    masks, vps, vns, shift = packed
    if not reverse:
        # The backtrace reads bits below n only, so the upper lane can stay.
        return masks, vps, vns
    return masks[::-1], [v >> shift for v in vps], [v >> shift for v in vns]


def bitparallel_backtrace(
    cur: tuple[int, ...], goal: tuple[int, ...], state: Any, cost: int
) -> list[Step]:
    """Backtrace of :func:`bitparallel` (unit costs) of ``cur -> goal``, in alignment order."""
    masks, vps, vns = state
    i, j, d = len(cur), len(goal), cost
    steps: list[Step] = []
    append = steps.append
    while i and j:
        if (masks[j - 1] >> (i - 1)) & 1:
            i -= 1
            j -= 1
            append(("keep", i, j, cur[i], goal[j], 0))
            continue
        low = (1 << (i - 1)) - 1
        diag = j - 1 + (vps[j - 1] & low).bit_count() - (vns[j - 1] & low).bit_count()
        if diag + 1 == d:
            i -= 1
            j -= 1
            append(("replace", i, j, cur[i], goal[j], 1))
            d = diag
            continue
        up = d - ((vps[j] >> (i - 1)) & 1) + ((vns[j] >> (i - 1)) & 1)
        if up + 1 == d:
            i -= 1
            append(("remove", i, None, cur[i], None, 1))
            d = up
        else:
            j -= 1
            append(("insert", None, j, None, goal[j], 1))
            d -= 1
    while i:
        i -= 1
        append(("remove", i, None, cur[i], None, 1))
    while j:
        j -= 1
        append(("insert", None, j, None, goal[j], 1))
    steps.reverse()
    return steps


def _outside_rows(problem: Problem) -> dict[int, set[int]]:
    rows: dict[int, set[int]] = {}
    for j, matched in problem.outside.items():
        for i in matched:
            rows.setdefault(i, set()).add(j)
    return rows


def _abs_table(n: int, m: int) -> tuple[list[int], int]:
    """``table[k + zero] == abs(k)`` for ``-(n + m + 1) <= k <= n + m + 1``."""
    zero = n + m + 1
    return [abs(k) for k in range(-zero, zero + 1)], zero


def python_dp(problem: Problem, *, store: bool, bound: int | None = None) -> tuple[int | None, Any]:
    """General-cost distance with a tight pure-Python loop (best for small inputs).

    Returns:
        ``(cost, rows)``: ``rows`` is the full matrix as a list of lists when ``store``; ``cost`` is
        ``None`` when ``bound`` was given and the cost cannot be below it.
    """
    cur, goal, rem, ins = problem.current, problem.goal, problem.remove, problem.insert
    n, m = len(cur), len(goal)
    prev = [0]
    total = 0
    for c in ins:
        total += c
        prev.append(total)
    rows = [prev] if store else None
    outside_rows = _outside_rows(problem)
    if bound is not None:
        table, zero = _abs_table(n, m)
    for i in range(n):
        ci = cur[i]
        di = rem[i]
        t = di - 1
        # diag[j] = D[i][j] + replace cost of (i, j); then the up and left neighbours.
        if ci == OUTSIDE:
            js = outside_rows.get(i, ())
            diag = [
                pd if j in js else pd + c + t
                for j, (pd, c) in enumerate(zip(prev, ins, strict=False))
            ]
        else:
            diag = [
                pd if g == ci else pd + c + t for pd, g, c in zip(prev, goal, ins, strict=False)
            ]
        x = prev[0] + di
        row = [x]
        append = row.append
        above = iter(prev)
        next(above)
        for y, up, c in zip(diag, above, ins, strict=True):
            up += di
            if up < y:
                y = up
            x += c
            if y < x:
                x = y
            append(x)
        if store:
            rows.append(row)  # type: ignore[union-attr]
        prev = row
        if bound is not None and i % _BOUND_EVERY == _BOUND_EVERY - 1:
            start = zero - (m - n + i + 1)
            if min(map(add, row, table[start : start + m + 1])) >= bound:
                return None, None
    cost = prev[-1]
    if bound is not None and cost >= bound:
        return None, None
    return cost, rows


def backtrace(problem: Problem, matrix: Any) -> list[Step]:
    """Backtrace of :func:`python_dp` (general costs), in alignment order."""
    cur, goal, rem, ins = problem.current, problem.goal, problem.remove, problem.insert
    i, j = len(cur), len(goal)
    steps: list[Step] = []
    append = steps.append
    while i or j:
        here = matrix[i][j]
        if i and j:
            if problem.matches(i - 1, j - 1):
                if matrix[i - 1][j - 1] == here:
                    i -= 1
                    j -= 1
                    append(("keep", i, j, cur[i], goal[j], 0))
                    continue
            else:
                step = rem[i - 1] + ins[j - 1] - 1
                if matrix[i - 1][j - 1] + step == here:
                    i -= 1
                    j -= 1
                    append(("replace", i, j, cur[i], goal[j], step))
                    continue
        if i and matrix[i - 1][j] + rem[i - 1] == here:
            i -= 1
            append(("remove", i, None, cur[i], None, rem[i]))
        else:
            j -= 1
            append(("insert", None, j, None, goal[j], ins[j]))
    steps.reverse()
    return steps


#: ``limit`` of the compiled kernels' screen when no vertex is out of range.
NO_LIMIT = 2**62


def compiled_plan(
    current: tuple[int, ...],
    goal: tuple[int, ...],
    remove: list[int],
    insert: list[int],
    *,
    directed: bool,
    backtrace: bool,
    record: type = tuple,
) -> tuple[int, bool, list[Step] | None]:
    """Cost, orientation and backtrace by the compiled general-cost kernel.

    Imports :mod:`polyroute.routing.compiled` (and so numba) on first use. The big buffers are
    allocated here, with numpy, so that ``tracemalloc`` sees them.

    Args:
        current: the current sequence.
        goal: the goal sequence as given.
        remove: remove cost of each current element.
        insert: insert cost of each goal element.
        directed: use the goal as given only; else the cheaper orientation (a tie keeps it).
        backtrace: also return the steps.
        record: the tuple type each step is built as (fields of :data:`Step`, in order).

    Returns:
        ``(cost, reversed, steps)``, ``steps`` in alignment order (``None`` without backtrace),
        with ``j`` and ``vertex_to`` referring to the goal in the orientation used.
    """
    compiled = _compiled()
    n, m = len(current), len(goal)
    data = _int64([*current, *goal, *remove, *insert])
    dirs, out = _general_buffers(n, m, backtrace)
    cost, rev, start = compiled.solve(data, n, m, directed, backtrace, dirs, out)
    del dirs
    return cost, bool(rev), _backtrace(current, goal, rev, out[start:], backtrace, record)


def compiled_tunnel_plan(
    current: tuple[int, ...],
    goal: tuple[int, ...],
    tunnels: frozenset[int],
    *,
    directed: bool,
    backtrace: bool,
    record: type | None = tuple,
    limit: int = NO_LIMIT,
    check_slack: bool = False,
) -> tuple[int, bool, Any]:
    """:func:`compiled_plan` with the element costs computed in the kernel from ``tunnels``.

    With ``record=None`` the backtrace is returned as its ``(K, 4)`` rows ``(op, i, j, cost)``
    (codes of :data:`OPS`, ``-1`` for a missing index) instead of steps. With ``limit`` or
    ``check_slack`` the kernel first screens the sequences (see
    :func:`polyroute.routing.compiled.screen`); a negative cost is the reason it found, and
    nothing was solved.
    """
    compiled = _compiled()
    n, m = len(current), len(goal)
    data = _int64([*current, *goal, *_sorted_tunnels(tunnels)])
    rows = compiled.tunnel_choice_rows(n, m, backtrace)
    scratch = _scratch(rows * m)
    out = _out_rows(n, m, backtrace)
    cost, rev, start = compiled.solve_tunnels(
        data, n, m, directed, backtrace, scratch, rows, out, limit, check_slack
    )
    del scratch
    return cost, bool(rev), _backtrace(current, goal, rev, out[start:], backtrace, record)


def _int64(values: list[int]) -> np.ndarray:
    """``values`` as the int64 array the kernels read; a vertex beyond int64 is an error."""
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError:
        bits = max(int(v).bit_length() for v in values)
        raise RoutingError(
            f"a vertex of {bits} bits does not fit in 64 bits; valid vertices are -1 (outside) "
            f"and cell numbers 0, 1, 2, ..."
        ) from None


#: :mod:`polyroute.routing.compiled`, imported (with numba) on the first call.
_compiled: Callable[[], Any] = lazy_module("polyroute.routing.compiled")


_LAST_TUNNELS: tuple[Any, tuple[int, ...]] = (None, ())


def _sorted_tunnels(tunnels: frozenset[int]) -> tuple[int, ...]:
    """``tuple(sorted(tunnels))``, kept for the last set seen (a loop plans with one set).

    A frozenset cannot change, so its identity says the contents are the same; the pair is
    replaced in one assignment, so threads never see one set's key with another's value.
    """
    global _LAST_TUNNELS
    last = _LAST_TUNNELS
    if last[0] is tunnels:
        return last[1]
    ordered = tuple(sorted(tunnels))
    if type(tunnels) is frozenset:
        _LAST_TUNNELS = (tunnels, ordered)
    return ordered


#: Scratch buffers up to this size are kept per thread and reused by the next plan; larger
#: plans allocate theirs (and free it after the call).
SCRATCH_KEEP_BYTES = 1 << 20

_SCRATCH = threading.local()


def _scratch(nbytes: int) -> np.ndarray:
    """At least ``nbytes`` bytes of kernel scratch (uint8, 8-byte aligned), not to be kept.

    Small buffers are the calling thread's own and are reused by its next plan (the compiled
    kernels release the GIL, so threads must not share one).
    """
    buf = getattr(_SCRATCH, "buf", None)
    if buf is not None and buf.shape[0] >= nbytes:
        return buf
    if nbytes > SCRATCH_KEEP_BYTES:
        return _aligned_bytes(nbytes)
    buf = _SCRATCH.buf = _aligned_bytes(max(nbytes, 4096))
    return buf


def _aligned_bytes(nbytes: int) -> np.ndarray:
    """``nbytes`` uninitialised bytes starting at an 8-byte boundary (they hold 64-bit words)."""
    return np.empty((nbytes + 7) // 8, dtype=np.uint64).view(np.uint8)[:nbytes]


def _general_buffers(n: int, m: int, backtrace: bool) -> tuple[np.ndarray, np.ndarray]:
    """The choice matrix and the output rows of a general-cost kernel."""
    return np.empty((n, m) if backtrace else (0, 0), dtype=np.uint8), _out_rows(n, m, backtrace)


def _out_rows(n: int, m: int, backtrace: bool) -> np.ndarray:
    """The buffer a compiled kernel writes its backtrace rows ``(op, i, j, cost)`` into."""
    return np.empty((n + m if backtrace else 0, 4), dtype=np.int64)


def compiled_unit_plan(
    current: tuple[int, ...],
    goal: tuple[int, ...],
    *,
    directed: bool,
    backtrace: bool,
    record: type | None = tuple,
    limit: int = NO_LIMIT,
    check_slack: bool = False,
) -> tuple[int, bool, Any]:
    """:func:`compiled_tunnel_plan` for unit costs, by the compiled bit-parallel kernel."""
    compiled = _compiled()
    n, m = len(current), len(goal)
    data = _int64([*current, *goal])
    scratch = _scratch(compiled.unit_scratch_bytes(n, m, backtrace))
    out = _out_rows(n, m, backtrace)
    cost, rev, start = compiled.solve_unit(
        data, n, m, directed, backtrace, scratch, out, limit, check_slack
    )
    del scratch
    return cost, bool(rev), _backtrace(current, goal, rev, out[start:], backtrace, record)


def _backtrace(
    current: tuple[int, ...],
    goal: tuple[int, ...],
    rev: int,
    rows: np.ndarray,
    backtrace: bool,
    record: type | None,
) -> Any:
    """What the compiled plans return for their backtrace rows: nothing, the rows or steps."""
    if not backtrace:
        return None
    if record is None:
        return rows
    return steps_from_rows(current, goal[::-1] if rev else goal, rows, record)


#: Operation of each op code in the compiled kernels' rows.
OPS = ("keep", "replace", "remove", "insert")


def steps_from_rows(
    current: tuple[int, ...], goal_used: tuple[int, ...], rows: Any, record: type = tuple
) -> list[Step]:
    """Rows ``(op, i, j, cost)`` of a compiled backtrace as steps of type ``record``.

    ``goal_used`` is the goal in the orientation the rows refer to.
    """
    ops = OPS
    new = tuple.__new__
    steps: list[Step] = []
    append = steps.append
    for op, i, j, c in rows.tolist() if isinstance(rows, np.ndarray) else rows:
        if op == 2:
            append(new(record, ("remove", i, None, current[i], None, c)))
        elif op == 3:
            append(new(record, ("insert", None, j, None, goal_used[j], c)))
        else:
            append(new(record, (ops[op], i, j, current[i], goal_used[j], c)))
    return steps
