"""The routing cost model of DESIGN.md, made exact.

For the element at 0-based index ``k`` of a sequence of length ``L``::

    extra(k) = 2 * min(k, L - 1 - k)   if the element is a tunnel vertex, else 0

* remove current element ``i``: ``1 + extra_current(i)``
* insert goal element ``j``: ``1 + extra_goal(j)``
* replace current ``i`` by goal ``j``: ``1 + extra_current(i) + extra_goal(j)``, or ``0`` when
  they match
* ``s_i`` and ``g_j`` match when they are the same vertex; two ``-1`` (outside) match only when the
  neighbours of ``s_i`` and of ``g_j`` in their own sequences share a vertex. One completion of
  the rule: two lone ``(-1,)`` sequences (the whole cable outside, no neighbours at all) match, so
  that the distance of every configuration to itself is 0.

Everything here is plain Python on tuples; the dynamic programmes live in
:mod:`polyroute.routing.dp`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from polyroute.sequences import OUTSIDE


def tunnel_extra(k: int, length: int) -> int:
    """Extra cost ``2 * min(k, length - 1 - k)`` of acting on a tunnel element at index ``k``."""
    return 2 * min(k, length - 1 - k)


def element_costs(sequence: Sequence[int], tunnels: frozenset[int] | set[int]) -> list[int]:
    """Cost ``1 + extra(k)`` of removing (or inserting) each element of ``sequence``."""
    if not tunnels or tunnels.isdisjoint(sequence):
        return [1] * len(sequence)
    last = len(sequence) - 1
    return [
        1 + 2 * min(k, last - k) if vertex in tunnels else 1 for k, vertex in enumerate(sequence)
    ]


def neighbours(sequence: Sequence[int], k: int) -> frozenset[int]:
    """The vertices next to index ``k`` in ``sequence`` (one or two of them, none if alone)."""
    out = []
    if k > 0:
        out.append(sequence[k - 1])
    if k + 1 < len(sequence):
        out.append(sequence[k + 1])
    return frozenset(out)


def elements_match(current: Sequence[int], i: int, goal: Sequence[int], j: int) -> bool:
    """Whether ``current[i]`` and ``goal[j]`` match (the outside rule included)."""
    if current[i] != goal[j]:
        return False
    if current[i] != OUTSIDE:
        return True
    return _outside_pair(neighbours(current, i), neighbours(goal, j))


def _outside_pair(near_i: frozenset[int], near_j: frozenset[int]) -> bool:
    """Whether two ``-1`` with these neighbours match.

    They match when the neighbours share a vertex, or when both have none (each sequence is the
    lone ``(-1,)``: the whole cable outside).
    """
    return not near_i.isdisjoint(near_j) or not (near_i or near_j)


def outside_matches(current: Sequence[int], goal: Sequence[int]) -> dict[int, frozenset[int]]:
    """Map each goal ``-1`` index to the indices of the current ``-1`` it matches.

    The rule of :func:`elements_match`, with the neighbours as pairs: a missing neighbour is
    ``-2`` on the current side and ``-3`` on the goal side (no vertex is below ``-1``), so two
    missing neighbours never meet, and the lone ``(-1,)`` pair is the one special case.
    """
    goal_out = _positions(goal, OUTSIDE)
    if not goal_out:
        return {}
    cur_out = _positions(current, OUTSIDE)
    n, m = len(current), len(goal)
    if n == 1 and m == 1:
        return {0: frozenset(cur_out)}
    last_n, last_m = n - 1, m - 1
    near = [(i, current[i - 1] if i else -2, current[i + 1] if i < last_n else -2) for i in cur_out]
    out: dict[int, frozenset[int]] = {}
    for j in goal_out:
        b1 = goal[j - 1] if j else -3
        b2 = goal[j + 1] if j < last_m else -3
        out[j] = frozenset(
            [i for i, a1, a2 in near if a1 == b1 or a1 == b2 or a2 == b1 or a2 == b2]
        )
    return out


def _positions(sequence: Sequence[int], vertex: int) -> list[int]:
    """Indices of ``vertex`` in ``sequence`` (C-speed scan with ``.count`` and ``.index``)."""
    out: list[int] = []
    k = -1
    for _ in range(sequence.count(vertex)):
        k = sequence.index(vertex, k + 1)
        out.append(k)
    return out


@dataclass(frozen=True, slots=True)
class Problem:
    """One routing instance in one orientation, with its costs precomputed.

    Attributes:
        current: the current sequence.
        goal: the goal sequence, in the orientation this problem uses.
        remove: ``remove[i]`` is the cost of removing ``current[i]``.
        insert: ``insert[j]`` is the cost of inserting ``goal[j]``.
        outside: for each ``j`` with ``goal[j] == -1`` the matching ``i`` (see
            :func:`outside_matches`).
    """

    current: tuple[int, ...]
    goal: tuple[int, ...]
    remove: list[int]
    insert: list[int]
    outside: dict[int, frozenset[int]]

    @classmethod
    def build(
        cls, current: tuple[int, ...], goal: tuple[int, ...], tunnels: frozenset[int] | set[int]
    ) -> Problem:
        """Precompute the costs and the outside matches of ``current -> goal``."""
        return cls(
            current,
            goal,
            element_costs(current, tunnels),
            element_costs(goal, tunnels),
            outside_matches(current, goal),
        )

    def reversed_goal(self) -> Problem:
        """The same problem with the goal read back to front (costs are symmetric in ``k``)."""
        m = len(self.goal)
        return Problem(
            self.current,
            self.goal[::-1],
            self.remove,
            self.insert[::-1],
            {m - 1 - j: rows for j, rows in self.outside.items()},
        )

    @property
    def is_unit_cost(self) -> bool:
        """Whether every action costs 1 (no tunnel element away from the two ends)."""
        return all(c == 1 for c in self.remove) and all(c == 1 for c in self.insert)

    def matches(self, i: int, j: int) -> bool:
        """Whether ``current[i]`` matches ``goal[j]``."""
        vertex = self.goal[j]
        if vertex == OUTSIDE:
            return i in self.outside[j]
        return self.current[i] == vertex

    def replace_cost(self, i: int, j: int) -> int:
        """Cost of replacing ``current[i]`` by ``goal[j]`` (0 on a match)."""
        if self.matches(i, j):
            return 0
        return self.remove[i] + self.insert[j] - 1
