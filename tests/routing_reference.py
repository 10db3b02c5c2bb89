"""A small, obviously correct implementation of the routing cost model, for the tests only.

Written from DESIGN.md without looking at the library's kernels: a full matrix filled cell by
cell with ``min()``, the documented backtrace rule, and an exhaustive search over alignments.
"""

from __future__ import annotations

import itertools


def extra(seq, k, tunnels):
    return 2 * min(k, len(seq) - 1 - k) if seq[k] in tunnels else 0


def near(seq, k):
    return {seq[x] for x in (k - 1, k + 1) if 0 <= x < len(seq)}


def match(a, i, b, j):
    if a[i] != b[j]:
        return False
    if a[i] == -1:
        # Neighbours shared, or both lone (-1,) sequences (documented completion of the rule).
        return bool(near(a, i) & near(b, j)) or (len(a) == 1 and len(b) == 1)
    return True


def remove_cost(a, i, tunnels):
    return 1 + extra(a, i, tunnels)


def insert_cost(b, j, tunnels):
    return 1 + extra(b, j, tunnels)


def replace_cost(a, i, b, j, tunnels):
    if match(a, i, b, j):
        return 0
    return 1 + extra(a, i, tunnels) + extra(b, j, tunnels)


def matrix(a, b, tunnels):
    n, m = len(a), len(b)
    d = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(1, n + 1):
        d[i][0] = d[i - 1][0] + remove_cost(a, i - 1, tunnels)
    for j in range(1, m + 1):
        d[0][j] = d[0][j - 1] + insert_cost(b, j - 1, tunnels)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d[i][j] = min(
                d[i - 1][j - 1] + replace_cost(a, i - 1, b, j - 1, tunnels),
                d[i - 1][j] + remove_cost(a, i - 1, tunnels),
                d[i][j - 1] + insert_cost(b, j - 1, tunnels),
            )
    return d


def alignment(a, b, tunnels):
    """Documented rule: from (n, m) back, prefer diagonal, then remove (up), then insert (left)."""
    d = matrix(a, b, tunnels)
    i, j = len(a), len(b)
    out = []
    while i or j:
        if i and j and d[i - 1][j - 1] + replace_cost(a, i - 1, b, j - 1, tunnels) == d[i][j]:
            op = "keep" if match(a, i - 1, b, j - 1) else "replace"
            out.append((op, i - 1, j - 1, replace_cost(a, i - 1, b, j - 1, tunnels)))
            i, j = i - 1, j - 1
        elif i and d[i - 1][j] + remove_cost(a, i - 1, tunnels) == d[i][j]:
            out.append(("remove", i - 1, None, remove_cost(a, i - 1, tunnels)))
            i -= 1
        else:
            out.append(("insert", None, j - 1, insert_cost(b, j - 1, tunnels)))
            j -= 1
    return d[-1][-1], out[::-1]


def route(a, b, tunnels, directed):
    """(cost, reversed, goal used, alignment) with the tie rule 'not reversed'."""
    a, b = tuple(a), tuple(b)
    best = (*alignment(a, b, tunnels), False, b)
    if not directed:
        rb = b[::-1]
        cost_r, al_r = alignment(a, rb, tunnels)
        if cost_r < best[0]:
            best = (cost_r, al_r, True, rb)
    cost, al, rev, goal = best
    return cost, rev, goal, al


def brute_force(a, b, tunnels):
    """Minimum cost over every alignment (every monotone path of keep/replace/remove/insert)."""
    n, m = len(a), len(b)
    best = None
    # An alignment is a set of diagonal pairs (i, j), increasing in both; the rest are indels.
    for k in range(min(n, m) + 1):
        for rows in itertools.combinations(range(n), k):
            for cols in itertools.combinations(range(m), k):
                cost = sum(
                    replace_cost(a, i, b, j, tunnels) for i, j in zip(rows, cols, strict=True)
                )
                cost += sum(remove_cost(a, i, tunnels) for i in range(n) if i not in rows)
                cost += sum(insert_cost(b, j, tunnels) for j in range(m) if j not in cols)
                best = cost if best is None else min(best, cost)
    return best


def levenshtein(a, b):
    prev = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        cur = [i]
        for j, y in enumerate(b, 1):
            cur.append(min(prev[j - 1] + (x != y), prev[j] + 1, cur[j - 1] + 1))
        prev = cur
    return prev[-1]


def replay(current, actions):
    out = []
    for a in actions:
        if a.op in ("keep", "replace", "insert"):
            out.append(a.vertex_to)
    return tuple(out)
