"""The routing kernels compiled with numba: general costs and unit costs, with backtraces.

This module imports numba, so :mod:`polyroute.routing.dp` imports it only when a plan first needs
it (more than :data:`polyroute.routing.plan.PYTHON_MAX_CELLS` cells); ``import polyroute.routing``
and tiny plans never load numba.

:func:`solve` (tunnel costs) and :func:`solve_unit` (unit costs) each do a whole plan in one
call: the goal as given, the reversed goal (it wins only when strictly cheaper), the refill of the
reversed goal when it wins, and the backtrace, with the tie rule of :mod:`polyroute.routing.dp`
(diagonal, then remove, then insert).

* :func:`fill` computes the ``D`` of :func:`polyroute.routing.dp.python_dp` in its ``E`` form
  (see there) and keeps, instead of ``D``, one byte per cell: the choice the backtrace will make
  there (a quarter of an int32 matrix). The reversed goal is filled cost-only, bounded by the
  forward cost.
* :func:`bits_fill` is :func:`polyroute.routing.dp.bitparallel` on 64-bit words.

Every kernel has one explicit signature, so it is compiled when this module is imported, and
``cache=True`` keeps the machine code in ``__pycache__``: only the first import on a machine (or
after this file changes) compiles; later processes load the cache.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.progress import announce_kernel_compile
from polyroute.sequences import OUTSIDE

announce_kernel_compile(__file__, "routing")

#: Per-cell choice of the backtrace, in ``dirs[i - 1, j - 1]`` for ``D[i][j]``.
KEEP, REPLACE, REMOVE, INSERT = 0, 1, 2, 3

#: Rows between two checks of ``bound`` (as in :mod:`polyroute.routing.dp`).
_BOUND_EVERY = 4

_I64 = "int64[::1]"
_MATCH_SIGNATURE = f"boolean({_I64}, int64, {_I64}, int64)"
_FILL_SIGNATURE = (
    f"int64({_I64}, {_I64}, {_I64}, {_I64}, uint8[:, ::1], boolean, int64, int64[:, ::1], "
    "uint8[::1])"
)
_SOLVE_SIGNATURE = (
    f"UniTuple(int64, 3)({_I64}, int64, int64, boolean, boolean, uint8[:, ::1], int64[:, ::1])"
)
_TUNNELS_SIGNATURE = (
    f"UniTuple(int64, 3)({_I64}, int64, int64, boolean, boolean, uint8[::1], int64, "
    "int64[:, ::1], int64, boolean)"
)
_SCREEN_SIGNATURE = f"int64({_I64}, int64, int64, int64, boolean)"
_ELEMENT_COST_SIGNATURE = f"int64(int64, int64, int64, {_I64})"
_U64_2D = "uint64[:, ::1]"
_MASKS_SIGNATURE = f"void({_I64}, {_I64}, {_U64_2D})"
_BITS_SIGNATURE = f"int64({_U64_2D}, int64, boolean, {_U64_2D}, {_U64_2D}, boolean)"
_PREFIX_SIGNATURE = "int64(uint64[::1], int64)"
_UNIT_SIGNATURE = (
    f"UniTuple(int64, 3)({_I64}, int64, int64, boolean, boolean, uint8[::1], int64[:, ::1], "
    "int64, boolean)"
)

#: :func:`screen` results, returned negated as the cost of :func:`solve_tunnels` and
#: :func:`solve_unit`: a vertex at or above the limit, slack (a repeat or ``x y x``) to reduce.
UNKNOWN_VERTEX, HAS_SLACK = 1, 2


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
    work: np.ndarray,
    choice: np.ndarray,
) -> int:
    """Fill the DP row by row; return ``D[n][m]``, or ``-1`` once it cannot be below ``bound``.

    The rows hold ``E[i][j] = D[i][j] - R[i] - C[j]`` (``R``, ``C``: prefix sums of the remove
    and insert costs), which turns the recurrence into
    ``E[i][j] = min(E[i-1][j-1] - w, E[i-1][j], E[i][j-1])`` with ``w = 1`` on a mismatch and
    ``rem[i-1] + ins[j-1]`` on a match, and the borders into zeros. The three candidates differ
    from those of ``D`` by the same ``R[i] + C[j]``, so the comparisons (and the choices) are
    those of ``D``; only the serial dependency along the row gets shorter (a ``min``, no add).

    Args:
        cur: the current sequence (``n`` vertices, ``-1`` outside).
        goal: the goal sequence (``m`` vertices) in the orientation to fill.
        rem: remove cost of each current element.
        ins: insert cost of each goal element.
        dirs: ``(n, m)`` backtrace choices, written when ``store``.
        store: write ``dirs``.
        bound: give up when the cost cannot be below it; ``-1`` for no bound.
        work: ``(4, m + 1)`` scratch (two rows, the row's best candidates, the insert prefix).
        choice: ``(m,)`` scratch for the row's choices when they are not stored.
    """
    n = cur.shape[0]
    m = goal.shape[0]
    prev = work[0]
    row = work[1]
    best = work[2]  # min(diagonal, up) of the row being filled (first m entries)
    prefix = work[3]
    for j in range(m + 1):
        prev[j] = 0
    row[0] = 0  # the border; the rows swap, so both keep a zero there
    prefix[0] = 0
    for j in range(m):
        prefix[j + 1] = prefix[j] + ins[j]
    # the choices go straight into their row of dirs when stored (no copy per row)
    chosen = dirs.reshape(-1) if store else choice
    total_rem = 0
    for i in range(n):
        ci = cur[i]
        di = rem[i]
        total_rem += di
        at = i * m if store else 0
        # Two passes per row: the diagonal and up candidates depend on the row above only (a
        # branch-free loop LLVM can vectorise, except for an outside row, which needs the
        # outside rule); then the left neighbour, a running minimum. Same choices, same ties.
        if ci == OUTSIDE:
            for j in range(m):
                if goal[j] == ci and outside_match(cur, i, goal, j):
                    diag = prev[j] - di - ins[j]
                    d = KEEP
                else:
                    diag = prev[j] - 1
                    d = REPLACE
                up = prev[j + 1]
                if up < diag:
                    diag = up
                    d = REMOVE
                best[j] = diag
                chosen[at + j] = d
        else:
            for j in range(m):
                match = goal[j] == ci
                diag = prev[j] - di - ins[j] if match else prev[j] - 1
                up = prev[j + 1]
                lower = up < diag
                best[j] = up if lower else diag
                chosen[at + j] = REMOVE if lower else (KEEP if match else REPLACE)
        x = 0
        for j in range(m):
            t = best[j]
            if x < t:
                chosen[at + j] = INSERT
            else:
                x = t
            row[j + 1] = x
        prev, row = row, prev
        if bound >= 0 and i % _BOUND_EVERY == _BOUND_EVERY - 1:
            # Every path from row i + 1 still needs |(n - i - 1) - (m - j)| indels of cost >= 1.
            shift = m - n + i + 1
            low = abs(shift)
            for j in range(1, m + 1):
                here = prev[j] + prefix[j] + abs(j - shift)
                if here < low:
                    low = here
            if low + total_rem >= bound:
                return -1
    cost = prev[m] + total_rem + prefix[m]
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
        dirs: ``(n, m)`` scratch for the backtrace choices, or ``(2 n, m)``: then the reversed
            goal keeps its choices in the lower half as it is filled, and a reversed goal that
            wins is not filled a second time.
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
    work = np.empty((4, m + 1), dtype=np.int64)
    choice = np.empty(m, dtype=np.uint8)
    both = backtrace and n > 0 and dirs.shape[0] == 2 * n
    cost = fill(cur, goal, rem, ins, dirs[:n], backtrace, -1, work, choice)
    rev = 0
    if not directed:
        goal_r = goal[::-1].copy()
        ins_r = ins[::-1].copy()
        dirs_r = dirs[n:] if both else dirs[:n]
        cost_r = fill(cur, goal_r, rem, ins_r, dirs_r, both, cost, work, choice)
        if cost_r >= 0:
            cost = cost_r
            rev = 1
            goal, ins = goal_r, ins_r
            if both:
                dirs = dirs_r  # complete: a fill that wins never stops at the bound
            elif backtrace:
                fill(cur, goal, rem, ins, dirs, True, -1, work, choice)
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


@njit(_SCREEN_SIGNATURE, cache=True, nogil=True)
def screen(data: np.ndarray, n: int, m: int, limit: int, check_slack: bool) -> int:
    """What the Python caller must handle before a plan: ``0`` (nothing), or a reason.

    :data:`UNKNOWN_VERTEX` when an entry of ``data[: n + m]`` (current, then goal) is at or above
    ``limit``; else :data:`HAS_SLACK` when ``check_slack`` and either sequence has a repeat or
    an ``x y x`` window (what :func:`polyroute.sequences.reduce_slack` would change).
    """
    for k in range(n + m):
        if data[k] >= limit:
            return UNKNOWN_VERTEX
    if check_slack:
        for start, stop in ((0, n), (n, n + m)):
            for k in range(start + 1, stop):
                if data[k] == data[k - 1] or (k - 2 >= start and data[k] == data[k - 2]):
                    return HAS_SLACK
    return 0


@njit(_ELEMENT_COST_SIGNATURE, cache=True, nogil=True)
def element_cost(vertex: int, k: int, length: int, tunnels: np.ndarray) -> int:
    """``1 + 2 * min(k, length - 1 - k)`` for a vertex in the sorted ``tunnels``, else 1."""
    t = np.searchsorted(tunnels, vertex)
    if t < tunnels.shape[0] and tunnels[t] == vertex:
        return 1 + 2 * min(k, length - 1 - k)
    return 1


#: Up to this many DP cells the tunnel-cost plan keeps the choices of both orientations (two
#: bytes a cell), so a reversed goal that wins is not filled again; above, one byte a cell.
BOTH_ORIENTATIONS_MAX_CELLS = 1 << 18


def tunnel_choice_rows(n: int, m: int, backtrace: bool) -> int:
    """Rows of ``m`` backtrace choices :func:`solve_tunnels` keeps: ``2 n``, ``n`` or none."""
    if not backtrace:
        return 0
    return 2 * n if n * m <= BOTH_ORIENTATIONS_MAX_CELLS else n


@njit(_TUNNELS_SIGNATURE, cache=True, nogil=True)
def solve_tunnels(
    data: np.ndarray,
    n: int,
    m: int,
    directed: bool,
    backtrace: bool,
    scratch: np.ndarray,
    rows: int,
    out: np.ndarray,
    limit: int,
    check_slack: bool,
) -> tuple[int, int, int]:
    """:func:`solve` with the element costs computed here from the tunnel vertices.

    ``data`` is ``current (n), goal (m), tunnel vertices (sorted)``; the costs are those of
    :func:`polyroute.routing.cost.element_costs`. The backtrace choices are kept in the first
    ``rows * m`` bytes of ``scratch``, ``rows`` from :func:`tunnel_choice_rows`. The sequences
    are first checked by :func:`screen` with ``limit`` and ``check_slack``; when it finds
    something the result is ``(-reason, 0, n + m)`` and nothing is solved.
    """
    reason = screen(data, n, m, limit, check_slack)
    if reason:
        return -reason, 0, n + m
    dirs = scratch[: rows * m].reshape((rows, m))
    tunnels = data[n + m :]
    full = np.empty(2 * (n + m), dtype=np.int64)
    full[: n + m] = data[: n + m]
    for k in range(n):
        full[n + m + k] = element_cost(data[k], k, n, tunnels)
    for k in range(m):
        full[2 * n + m + k] = element_cost(data[n + k], k, m, tunnels)
    return solve(full, n, m, directed, backtrace, dirs, out)


@njit("int64(uint64)", cache=True, nogil=True)
def popcount(x: int) -> int:
    """Number of set bits of a 64-bit word (the SWAR sum; LLVM emits ``popcnt`` for it)."""
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return np.int64((x * np.uint64(0x0101010101010101)) >> np.uint64(56))


@njit(_MASKS_SIGNATURE, cache=True, nogil=True)
def match_masks(cur: np.ndarray, goal: np.ndarray, masks: np.ndarray) -> None:
    """Set in ``masks[j]`` (64-bit words) the bit of each ``i`` that matches ``goal[j]``.

    Up to 64 current elements (one word) by comparing every pair, else through a sort of
    ``cur`` (``O((n + m) log n)`` instead of ``O(n m)``).
    """
    if 0 < cur.shape[0] <= 64:
        for j in range(goal.shape[0]):
            g = goal[j]
            word = np.uint64(0)
            for i in range(cur.shape[0]):
                if cur[i] == g and (g != OUTSIDE or outside_match(cur, i, goal, j)):
                    word |= np.uint64(1) << np.uint64(i)
            masks[j, 0] = word
        return
    order = np.argsort(cur, kind="mergesort")
    ordered = cur[order]
    masks[:] = 0
    for j in range(goal.shape[0]):
        g = goal[j]
        for k in range(np.searchsorted(ordered, g), np.searchsorted(ordered, g, side="right")):
            i = order[k]
            if g != OUTSIDE or outside_match(cur, i, goal, j):
                masks[j, i >> 6] |= np.uint64(1) << np.uint64(i & 63)


@njit(_BITS_SIGNATURE, cache=True, nogil=True)
def bits_fill(
    masks: np.ndarray, n: int, reverse: bool, vps: np.ndarray, vns: np.ndarray, store: bool
) -> int:
    """Hyyrö's bit-parallel unit-cost DP on 64-bit words; return ``D[n][m]``.

    The word-by-word form of :func:`polyroute.routing.dp.bitparallel`: the addition and the two
    left shifts carry from word to word, and the bits above ``n`` in the last word are cleared
    after each column (they never reach lower bits).

    Args:
        masks: :func:`match_masks` of the goal as given.
        n: length of the current sequence.
        reverse: read ``masks`` back to front (the reversed goal).
        vps: ``(m + 1, words)``; with ``store``, ``vps[j]`` receives the positive vertical deltas
            of column ``j`` of ``D`` (bit ``i - 1``: ``D[i][j] - D[i - 1][j] == 1``).
        vns: the same for the negative deltas.
        store: write ``vps`` and ``vns``.
    """
    m, words = masks.shape
    one = np.uint64(1)
    top = np.uint64(63)
    vp = np.empty(words, dtype=np.uint64)
    vn = np.zeros(words, dtype=np.uint64)
    vp[:] = ~np.uint64(0)
    last = ~np.uint64(0)
    if n & 63:
        last = (one << np.uint64(n & 63)) - one
    if words:
        vp[words - 1] = last
    if store:
        vps[0] = vp
        vns[0] = vn
    for j in range(m):
        column = m - 1 - j if reverse else j
        carry = np.uint64(0)
        hp_in = one
        hn_in = np.uint64(0)
        for w in range(words):
            x = masks[column, w] | vn[w]
            v = vp[w]
            t = x & v
            s = t + v
            s2 = s + carry
            carry = one if (s < t or s2 < s) else np.uint64(0)
            d0 = (s2 ^ v) | x
            hn = d0 & v
            hp = vn[w] | ~(d0 | v)
            hp2 = (hp << one) | hp_in
            hp_in = hp >> top
            hn2 = (hn << one) | hn_in
            hn_in = hn >> top
            vp[w] = hn2 | ~(d0 | hp2)
            vn[w] = hp2 & d0
        if words:
            vp[words - 1] &= last
            vn[words - 1] &= last
        if store:
            vps[j + 1] = vp
            vns[j + 1] = vn
    cost = m
    for w in range(words):
        cost += popcount(vp[w]) - popcount(vn[w])
    return cost


@njit(_PREFIX_SIGNATURE, cache=True, nogil=True)
def prefix_count(words: np.ndarray, k: int) -> int:
    """Number of set bits below bit ``k`` of the multi-word ``words``."""
    full = k >> 6
    total = 0
    for w in range(full):
        total += popcount(words[w])
    if k & 63:
        total += popcount(words[full] & ((np.uint64(1) << np.uint64(k & 63)) - np.uint64(1)))
    return total


def unit_scratch_bytes(n: int, m: int, backtrace: bool) -> int:
    """Bytes of ``scratch`` :func:`solve_unit` needs: the masks and the column deltas."""
    rows = 3 * m + 2 if backtrace else m
    return 8 * rows * ((n + 63) // 64)


@njit(_UNIT_SIGNATURE, cache=True, nogil=True)
def solve_unit(
    data: np.ndarray,
    n: int,
    m: int,
    directed: bool,
    backtrace: bool,
    scratch: np.ndarray,
    out: np.ndarray,
    limit: int,
    check_slack: bool,
) -> tuple[int, int, int]:
    """:func:`solve` for unit costs, by :func:`bits_fill` (``2 n m`` bits kept, not ``8 n m``).

    The sequences are first checked as in :func:`solve_tunnels`.

    Args:
        data: ``current (n), goal (m)`` in one array.
        n: length of the current sequence.
        m: length of the goal sequence.
        directed: see :func:`solve`.
        backtrace: see :func:`solve`.
        scratch: at least :func:`unit_scratch_bytes` bytes, 8-byte aligned: the
            ``(m, ceil(n / 64))`` words of :func:`match_masks`, then (with the backtrace) the
            two ``(m + 1, ceil(n / 64))`` column deltas of :func:`bits_fill`.
        out: see :func:`solve`.
        limit: see :func:`screen`.
        check_slack: see :func:`screen`.

    Returns:
        See :func:`solve` and :func:`solve_tunnels`.
    """
    reason = screen(data, n, m, limit, check_slack)
    if reason:
        return -reason, 0, n + m
    words = (n + 63) // 64
    rows = m + 1 if backtrace else 0
    carved = scratch[: 8 * words * (m + 2 * rows)].view(np.uint64)
    masks = carved[: m * words].reshape((m, words))
    vps = carved[m * words : (m + rows) * words].reshape((rows, words))
    vns = carved[(m + rows) * words : (m + 2 * rows) * words].reshape((rows, words))
    cur = data[:n]
    goal = data[n : n + m]
    match_masks(cur, goal, masks)
    cost = bits_fill(masks, n, False, vps, vns, backtrace)
    rev = 0
    if not directed:
        # The match predicate is symmetric: the reversed goal's masks are the masks reversed.
        cost_r = bits_fill(masks, n, True, vps, vns, False)
        if cost_r < cost:
            cost = cost_r
            rev = 1
            if backtrace:
                bits_fill(masks, n, True, vps, vns, True)
    k = n + m
    if not backtrace:
        return cost, rev, k
    one = np.uint64(1)
    i = n
    j = m
    d = cost
    while i > 0 and j > 0:
        row = i - 1
        bit = one << np.uint64(row & 63)
        column = m - j if rev else j - 1
        k -= 1
        if masks[column, row >> 6] & bit:
            i -= 1
            j -= 1
            out[k, 0] = KEEP
            out[k, 1] = i
            out[k, 2] = j
            out[k, 3] = 0
            continue
        diag = j - 1 + prefix_count(vps[j - 1], row) - prefix_count(vns[j - 1], row)
        if diag + 1 == d:
            i -= 1
            j -= 1
            out[k, 0] = REPLACE
            out[k, 1] = i
            out[k, 2] = j
            out[k, 3] = 1
            d = diag
            continue
        up = d
        if vps[j, row >> 6] & bit:
            up -= 1
        if vns[j, row >> 6] & bit:
            up += 1
        if up + 1 == d:
            i -= 1
            out[k, 0] = REMOVE
            out[k, 1] = i
            out[k, 2] = -1
            d = up
        else:
            j -= 1
            out[k, 0] = INSERT
            out[k, 1] = -1
            out[k, 2] = j
            d -= 1
        out[k, 3] = 1
    while i > 0:
        i -= 1
        k -= 1
        out[k, 0] = REMOVE
        out[k, 1] = i
        out[k, 2] = -1
        out[k, 3] = 1
    while j > 0:
        j -= 1
        k -= 1
        out[k, 0] = INSERT
        out[k, 1] = -1
        out[k, 2] = j
        out[k, 3] = 1
    return cost, rev, k
