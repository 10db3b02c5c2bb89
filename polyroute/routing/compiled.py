"""The tunnel-cost dynamic programme and its backtrace, compiled with numba.

This module imports numba, so :mod:`polyroute.routing.plan` imports it only when a plan first
needs it (tunnel costs above :data:`polyroute.routing.plan.PYTHON_MAX_CELLS`); ``import
polyroute.routing`` and small plans never load numba.

:func:`solve` does a whole plan in one compiled call: the forward fill, the reversed goal bounded
by the forward cost, the refill of the reversed goal when it wins, and the backtrace. It computes
the same ``D`` as :func:`polyroute.routing.dp.python_dp` and applies the same tie rule (diagonal,
then remove, then insert), but instead of keeping ``D`` it records, per cell, which of the three
the backtrace will take (one byte per cell: a quarter of an int32 matrix). The kernels are
compiled for one explicit signature when this module is imported, and the machine code is cached
in ``__pycache__`` (``cache=True``), so only the first import on a machine pays the compile time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.sequences import OUTSIDE

#: Per-cell choice of the backtrace, in ``dirs[i - 1, j - 1]`` for ``D[i][j]``.
KEEP, REPLACE, REMOVE, INSERT = 0, 1, 2, 3

#: Rows between two checks of ``bound`` (as in :mod:`polyroute.routing.dp`).
_BOUND_EVERY = 4

_I64 = "int64[::1]"
_MATCH_SIGNATURE = f"boolean({_I64}, int64, {_I64}, int64)"
_FILL_SIGNATURE = f"int64({_I64}, {_I64}, {_I64}, {_I64}, uint8[:, ::1], boolean, int64)"
_SOLVE_SIGNATURE = (
    f"UniTuple(int64, 3)({_I64}, int64, int64, boolean, boolean, uint8[:, ::1], int64[:, ::1])"
)


@njit(_MATCH_SIGNATURE, cache=True, nogil=True)
def outside_match(cur: np.ndarray, i: int, goal: np.ndarray, j: int) -> bool:
    """Whether the ``-1`` at ``cur[i]`` matches the ``-1`` at ``goal[j]``.

    The rule of :func:`polyroute.routing.cost.elements_match`: their neighbours share a vertex,
    or both sequences are the lone ``(-1,)``. Missing neighbours are ``-2`` on one side and ``-3``
    on the other (no vertex is below ``-1``), so they never meet.
    """
    n = cur.shape[0]
    m = goal.shape[0]
    if n == 1 and m == 1:
        return True
    a1 = cur[i - 1] if i > 0 else -2
    a2 = cur[i + 1] if i + 1 < n else -2
    b1 = goal[j - 1] if j > 0 else -3
    b2 = goal[j + 1] if j + 1 < m else -3
    return a1 == b1 or a1 == b2 or a2 == b1 or a2 == b2


@njit(_FILL_SIGNATURE, cache=True, nogil=True)
def fill(
    cur: np.ndarray,
    goal: np.ndarray,
    rem: np.ndarray,
    ins: np.ndarray,
    dirs: np.ndarray,
    store: bool,
    bound: int,
) -> int:
    """Fill ``D`` row by row; return ``D[n][m]``, or ``-1`` once it cannot be below ``bound``.

    Args:
        cur: the current sequence (``n`` vertices, ``-1`` outside).
        goal: the goal sequence (``m`` vertices) in the orientation to fill.
        rem: remove cost of each current element.
        ins: insert cost of each goal element.
        dirs: ``(n, m)`` backtrace choices, written when ``store``.
        store: write ``dirs``.
        bound: give up when the cost cannot be below it; ``-1`` for no bound.
    """
    n = cur.shape[0]
    m = goal.shape[0]
    prev = np.empty(m + 1, dtype=np.int64)
    row = np.empty(m + 1, dtype=np.int64)
    prev[0] = 0
    for j in range(m):
        prev[j + 1] = prev[j] + ins[j]
    for i in range(n):
        ci = cur[i]
        di = rem[i]
        t = di - 1
        x = prev[0] + di
        row[0] = x
        for j in range(m):
            if goal[j] == ci and (ci != OUTSIDE or outside_match(cur, i, goal, j)):
                diag = prev[j]
                d = KEEP
            else:
                diag = prev[j] + ins[j] + t
                d = REPLACE
            up = prev[j + 1] + di
            x += ins[j]
            if up < diag:
                diag = up
                d = REMOVE
            if x < diag:
                d = INSERT
            else:
                x = diag
            row[j + 1] = x
            if store:
                dirs[i, j] = d
        prev, row = row, prev
        if bound >= 0 and i % _BOUND_EVERY == _BOUND_EVERY - 1:
            # Every path from row i + 1 still needs |(n - i - 1) - (m - j)| indels of cost >= 1.
            shift = m - n + i + 1
            low = prev[0] + abs(shift)
            for j in range(1, m + 1):
                here = prev[j] + abs(j - shift)
                if here < low:
                    low = here
            if low >= bound:
                return -1
    cost = prev[m]
    if bound >= 0 and cost >= bound:
        return -1
    return cost


@njit(_SOLVE_SIGNATURE, cache=True, nogil=True)
def solve(
    data: np.ndarray,
    n: int,
    m: int,
    directed: bool,
    backtrace: bool,
    dirs: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int, int]:
    """Cost, orientation and backtrace of the best orientation, in one call.

    Args:
        data: ``current (n), goal (m), remove costs (n), insert costs (m)`` in one array (one
            conversion from Python instead of four).
        n: length of the current sequence.
        m: length of the goal sequence.
        directed: use the goal as given only; else also the reversed goal, which wins only when
            strictly cheaper.
        backtrace: also return the backtrace (else ``dirs`` and ``out`` are not touched).
        dirs: ``(n, m)`` scratch for the backtrace choices.
        out: ``(n + m, 4)`` output rows ``(op, i, j, cost)``, ``-1`` for a missing ``i`` or
            ``j``; ``op`` is :data:`KEEP`, :data:`REPLACE`, :data:`REMOVE` or :data:`INSERT`.

    Returns:
        ``(cost, reversed, start)``: the backtrace is ``out[start:]`` in alignment order
        (``start == n + m`` without a backtrace).
    """
    cur = data[:n]
    goal = data[n : n + m]
    rem = data[n + m : 2 * n + m]
    ins = data[2 * n + m : 2 * n + 2 * m]
    cost = fill(cur, goal, rem, ins, dirs, backtrace, -1)
    rev = 0
    if not directed:
        goal_r = goal[::-1].copy()
        ins_r = ins[::-1].copy()
        cost_r = fill(cur, goal_r, rem, ins_r, dirs, False, cost)
        if cost_r >= 0:
            cost = cost_r
            rev = 1
            goal, ins = goal_r, ins_r
            if backtrace:
                fill(cur, goal, rem, ins, dirs, True, -1)
    k = n + m
    if not backtrace:
        return cost, rev, k
    i = n
    j = m
    while i > 0 or j > 0:
        if i == 0:
            d = INSERT
        elif j == 0:
            d = REMOVE
        else:
            d = dirs[i - 1, j - 1]
        k -= 1
        out[k, 0] = d
        if d == INSERT:
            j -= 1
            out[k, 1] = -1
            out[k, 2] = j
            out[k, 3] = ins[j]
        elif d == REMOVE:
            i -= 1
            out[k, 1] = i
            out[k, 2] = -1
            out[k, 3] = rem[i]
        else:
            i -= 1
            j -= 1
            out[k, 1] = i
            out[k, 2] = j
            out[k, 3] = 0 if d == KEEP else rem[i] + ins[j] - 1
    return cost, rev, k
