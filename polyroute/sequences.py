"""Plain operations on vertex sequences shared by encoding and routing.

A sequence is a tuple of ints: cell numbers ``0..n-1`` and ``-1`` for the outside.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from typing import Protocol

from polyroute.errors import EncodingError, RoutingError

OUTSIDE = -1


def as_vertex_sequence(values: Iterable[object], *, name: str = "sequence") -> tuple[int, ...]:
    """Validate and convert ``values`` to a tuple of ints (``-1`` or a cell number).

    Raises:
        RoutingError: an entry is not an integer (floats must be integral), is NaN, or is < -1.
    """
    if isinstance(values, str | bytes):
        raise RoutingError(f"{name} must be a sequence of integers, got the string {values!r}")
    out: list[int] = []
    for k, value in enumerate(values):
        if isinstance(value, bool):
            raise RoutingError(f"{name}[{k}] is the boolean {value!r}; entries must be integers")
        if isinstance(value, Integral):
            vertex = int(value)
        elif isinstance(value, float) and math.isfinite(value) and value.is_integer():
            vertex = int(value)
        else:
            try:
                as_float = float(value)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                as_float = math.nan
            if math.isfinite(as_float) and as_float.is_integer():
                vertex = int(as_float)
            else:
                raise RoutingError(
                    f"{name}[{k}] = {value!r} is not an integer vertex; valid entries are "
                    f"-1 (outside) and cell numbers 0, 1, 2, ..."
                )
        if vertex < OUTSIDE:
            raise RoutingError(
                f"{name}[{k}] = {vertex} is below -1; valid entries are -1 (outside) and cell "
                f"numbers 0, 1, 2, ..."
            )
        out.append(vertex)
    return tuple(out)


def configuration_from_string(text: str, *, name: str = "configuration") -> tuple[int, ...]:
    """Parse ``"-1 4 7 -1"`` or ``"-1,4,7,-1"`` into a vertex tuple.

    Raises:
        EncodingError: the text is empty or a token is not an integer vertex (the message
            names the token and its position).
    """
    if not isinstance(text, str):  # argparse hands a list for ``--current=--`` and the like
        raise EncodingError(f"{name}: expected vertices such as '-1 4 7 -1', got {text!r}")
    parts = text.replace(",", " ").split()
    if not parts:
        raise EncodingError(f"{name} {text!r} is empty; give vertices such as '-1 4 7 -1'")
    values: list[int] = []
    for k, token in enumerate(parts):
        try:
            as_float = float(token)
        except ValueError:
            as_float = math.nan
        if not (math.isfinite(as_float) and as_float.is_integer() and as_float >= OUTSIDE):
            raise EncodingError(
                f"{name} {text!r}: token {k + 1} ({token!r}) is not a vertex; vertices are "
                f"integers: -1 (outside) and cell numbers 0, 1, 2, ..., e.g. '-1 4 7 -1'"
            )
        values.append(int(as_float))
    return tuple(values)


class WalkGraph(Protocol):
    """What :func:`check_walk` needs of a graph (a :class:`~polyroute.graph.SpatialGraph`)."""

    def has_vertex(self, vertex: int) -> bool:
        """``vertex`` is ``-1`` or a cell number of the graph."""
        ...

    def has_edge(self, u: int, v: int) -> bool:
        """``u`` and ``v`` share a face."""
        ...


def first_break(sequence: Sequence[int], graph: WalkGraph) -> str | None:
    """Why ``sequence`` is not a walk of ``graph`` (its first fault), or ``None`` when it is."""
    for k, vertex in enumerate(sequence):
        if not graph.has_vertex(vertex):
            n = getattr(graph, "n_cells", None)
            valid = f" (valid: -1 and 0..{n - 1})" if isinstance(n, int) and n > 0 else ""
            return f"vertex {vertex} (position {k + 1}) is not in the graph{valid}"
    for k, (a, b) in enumerate(zip(sequence, sequence[1:], strict=False)):
        if not graph.has_edge(a, b):
            if a == b:
                return f"vertex {a} repeats at positions {k + 1} and {k + 2}"
            return f"{a} and {b} (positions {k + 1} and {k + 2}) are not adjacent"
    return None


def check_walk(
    sequence: Sequence[int], graph: WalkGraph, *, name: str = "configuration"
) -> tuple[int, ...]:
    """``sequence`` as a tuple, if it is a walk of ``graph``: consecutive vertices adjacent.

    Raises:
        RoutingError: a vertex is not in the graph, or two consecutive vertices do not share
            a face; the message names the first such vertex or pair.
    """
    vertices = tuple(int(v) for v in sequence)
    fault = first_break(vertices, graph)
    if fault is not None:
        shown = " ".join(map(str, vertices))
        if len(shown) > 120:
            shown = shown[:117] + "..."
        raise RoutingError(
            f"{name} {shown} is not a walk in the graph: {fault}; every two consecutive "
            f"vertices must be cells sharing a face (or a cell and -1, the outside); "
            f"`polyroute decompose SCENE --json` lists the edges"
        )
    return vertices


def collapse_repeats(sequence: Sequence[int]) -> tuple[int, ...]:
    """Merge runs of equal consecutive vertices: ``a a b b a -> a b a``."""
    out: list[int] = []
    for vertex in sequence:
        if not out or out[-1] != vertex:
            out.append(vertex)
    return tuple(out)


class Rooms(Protocol):
    """What slack reduction needs of the ground rooms (:mod:`polyroute.ground_rooms`)."""

    def __bool__(self) -> bool:
        """There is at least one room."""
        ...

    def canonical(self, sequence: Sequence[int], origin: Sequence[int]) -> tuple[list, list]:
        """``sequence`` with every stretch through a room rewritten, and the new origins."""
        ...


@dataclass(frozen=True, eq=False)
class JunctionTable:
    """The junctions of a spatial graph, for slack reduction.

    A junction is a set of three or more cells whose closures share a point of free space
    (found by :func:`polyroute.junctions.junction_table`). Two cells always form one (their
    shared face), so a table with no junctions reduces palindromes only.

    Attributes:
        junctions: the cells of each junction, sorted (maximal sets only).
        points_m: a common free point of each junction, world frame [m].
        edges: the graph edges between two cells of a common junction, ``(min, max)``.
        rooms: the ground rooms, whose stretches become one walk per homotopy class
            (:class:`polyroute.ground_rooms.GroundRooms`); ``None``: no rooms.

    Derived: ``masks`` (the junctions of each cell, as bits), ``near`` (each junction cell with
    the cells it shares a face and a junction with), ``widest`` (the largest junction) and
    ``known`` (reductions made, remembered).
    """

    junctions: tuple[tuple[int, ...], ...] = ()
    points_m: tuple[tuple[float, float, float], ...] = ()
    edges: frozenset[tuple[int, int]] = frozenset()
    rooms: Rooms | None = None
    masks: dict[int, int] = field(init=False, repr=False)
    near: dict[int, frozenset[int]] = field(init=False, repr=False)
    widest: int = field(init=False, repr=False)
    known: dict[tuple[int, ...], tuple[tuple[int, ...], tuple[int, ...]]] = field(
        init=False, repr=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        masks: dict[int, int] = {}
        for k, cells in enumerate(self.junctions):
            for cell in cells:
                masks[cell] = masks.get(cell, 0) | (1 << k)
        near: dict[int, set[int]] = {cell: {cell} for cell in masks}
        for u, v in self.edges:
            near[u].add(v)
            near[v].add(u)
        object.__setattr__(self, "masks", masks)
        object.__setattr__(self, "near", {c: frozenset(n) for c, n in near.items()})
        object.__setattr__(self, "widest", max(map(len, self.junctions), default=2))

    def __bool__(self) -> bool:
        return bool(self.junctions)

    def adjacent(self, u: int, v: int) -> bool:
        """``u`` and ``v`` share a face and a junction."""
        return (min(u, v), max(u, v)) in self.edges


NO_JUNCTIONS = JunctionTable()
_NONE: frozenset[int] = frozenset()
#: Reductions a table remembers (a closed loop reduces the same goal and moves again and again).
_KNOWN_MAX = 4096


def reduce_slack_with_origin(
    sequence: Sequence[int], junctions: JunctionTable | None = None, *, reduced_prefix: int = 0
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Reduce slack until none is left; see docs/encoding.md for the rule.

    Repeats are collapsed first. A *stretch* is a run of consecutive elements; it is *within a
    junction* when its cells are at most two or all lie in one junction of ``junctions``.
    Two passes, left to right, each with a stack (so linear time):

    1. *loops*: a stretch within a junction that ends where it starts (``x ... x``, the
       palindrome ``x y x`` among them) becomes its first element;
    2. *detours* (only with junctions): a stretch within a junction whose ends share a face
       (``x ... y``) becomes those two ends; loops are still removed.

    When an element arrives, the longest such stretch ending at it is replaced. Only elements
    are dropped, so the result is a walk when the input is one, and it has no such stretch
    left. Without junctions this is exactly ``x y x -> x``, whose result is unique.

    With ``junctions.rooms`` (:mod:`polyroute.ground_rooms`), after the two passes every
    stretch through a ground room becomes the shortest walk of its homotopy class there; the
    rounds repeat until one changes nothing (each shortens the walk or is the last).

    ``reduced_prefix`` elements at the start are known to be reduced already (no repeat, no
    stretch to reduce among them: a stretch of a configuration): they are taken as they are,
    which gives the same result faster.

    Returns:
        ``(reduced, first_index)`` where ``first_index[k]`` is the index in the collapsed input of
        the first element merged into ``reduced[k]``; element ``k`` spans collapsed indices
        ``first_index[k] .. first_index[k + 1] - 1``.
    """
    if not junctions:
        return _palindromes(sequence)
    key = tuple(sequence)
    known = junctions.known.get(key)
    if known is None:
        reduced: list[int] = list(collapse_repeats(key))
        origin = list(range(len(reduced)))
        kept = min(max(reduced_prefix, 0), len(reduced))
        rooms = junctions.rooms
        while True:  # a round never lengthens the walk, and shortens it or ends the loop
            before = reduced
            reduced, origin, kept = _reduce_pass(reduced, origin, junctions, False, kept)
            reduced, origin, untouched = _reduce_pass(reduced, origin, junctions, True, kept)
            kept = min(kept, untouched)
            if rooms:
                passed = reduced
                reduced, origin = rooms.canonical(reduced, origin)
                kept = min(kept, _same_start(reduced, passed))
            if not rooms or reduced == before:
                break
        if len(junctions.known) >= _KNOWN_MAX:
            junctions.known.clear()
        known = junctions.known[key] = (tuple(reduced), tuple(origin))
    return known


def _same_start(a: Sequence[int], b: Sequence[int]) -> int:
    """How many first elements ``a`` and ``b`` share."""
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return n


def reduce_slack(
    sequence: Sequence[int], junctions: JunctionTable | None = None, *, reduced_prefix: int = 0
) -> tuple[int, ...]:
    """``sequence`` with repeats collapsed and slack reduced (palindromes without junctions).

    See :func:`reduce_slack_with_origin`.
    """
    return reduce_slack_with_origin(sequence, junctions, reduced_prefix=reduced_prefix)[0]


def _palindromes(sequence: Sequence[int]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The loop pass where the only junctions are the pairs of cells: ``x y x -> x``.

    :func:`_reduce_pass` without junctions, spelled out (moves reduce many sequences).
    """
    stack: list[int] = []
    first: list[int] = []
    for index, vertex in enumerate(collapse_repeats(sequence)):
        if len(stack) >= 2 and stack[-2] == vertex:
            stack.pop()  # the excursion goes, the vertex merges with the element before it
            first.pop()
        elif not stack or stack[-1] != vertex:
            stack.append(vertex)
            first.append(index)
    return tuple(stack), tuple(first)


def _reduce_pass(
    sequence: Sequence[int],
    origin: Sequence[int],
    table: JunctionTable,
    detours: bool,
    reduced_prefix: int,
) -> tuple[list[int], list[int], int]:
    """One stack pass of :func:`reduce_slack_with_origin` (loops, or loops and detours).

    ``sequence`` has no repeats. Returns the stack, its origins, and how many of its first
    elements are those of the input, untouched (the known reduced prefix at most).
    """
    near, reach = table.near, table.widest
    kept = min(max(reduced_prefix, 0), len(sequence))
    stack, first = list(sequence[:kept]), list(origin[:kept])
    for vertex, index in zip(sequence[kept:], origin[kept:], strict=True):
        # the common case, first: a reducible stretch ending here starts, within the widest
        # junction's reach (the stack repeats no cell within a junction), at the vertex again
        # or (a detour) at a cell it shares a face and a junction with; the input has no repeats
        ends = near.get(vertex, _NONE) if detours else _NONE
        recent = stack[-reach:-1]
        if vertex not in recent and ends.isdisjoint(recent):
            stack.append(vertex)
            first.append(index)
        else:
            kept = min(kept, _arrive(stack, first, vertex, index, table, detours))
    return stack, first, kept


def _arrive(
    stack: list[int],
    first: list[int],
    vertex: int,
    index: int,
    table: JunctionTable,
    detours: bool,
) -> int:
    """Push ``vertex``, reducing what it closes; returns how much of the stack stayed."""
    stayed = len(stack)
    while True:
        start = _reducible_start(stack, vertex, table, detours) if len(stack) >= 2 else -1
        if start < 0:
            stack.append(vertex)
            first.append(index)
            return stayed
        del stack[start + 1 :], first[start + 1 :]
        stayed = min(stayed, start + 1)
        if stack[start] == vertex:
            return stayed  # a loop: the vertex merges with the stretch's first element
        # a detour: its ends stay; the vertex arrives again after the first end


def _reducible_start(stack: list[int], vertex: int, table: JunctionTable, detours: bool) -> int:
    """Start of the longest reducible stretch ``stack[start:] + [vertex]``, or -1.

    The stack is reduced: its cells are distinct along any stretch within a junction, so a
    stretch of three or more elements has three or more cells but for ``x y x``.
    """
    get, edges = table.masks.get, table.edges if detours else ()
    top = len(stack) - 1
    mask = get(vertex, 0) & get(stack[top], 0)
    best = -1
    for start in range(top - 1, -1, -1):
        cell = stack[start]
        if cell == vertex and start == top - 1:
            best = start  # x y x: two cells, always within a junction
            continue
        mask &= get(cell, 0)
        if not mask:
            break
        if cell == vertex or ((cell, vertex) if cell < vertex else (vertex, cell)) in edges:
            best = start
    return best


def unpack_walk_summary(
    summary: Sequence[int], junctions: JunctionTable | None = None
) -> tuple[tuple[int, ...], tuple[int, ...], list[int]]:
    """``(reduced, collapsed, span_starts)`` of a packed walk summary.

    ``summary`` is :func:`polyroute.halfspace_kernels.summarize_walk`'s, as a list. With
    ``junctions`` it must have been made without reduction (its starts are then those of every
    run), and the reduction happens here.
    """
    n_collapsed, n_reduced, *packed = summary
    collapsed = tuple(packed[:n_collapsed])
    reduced = tuple(packed[n_collapsed : n_collapsed + n_reduced])
    starts = packed[n_collapsed + n_reduced :]
    if junctions:
        reduced, first = reduce_slack_with_origin(collapsed, junctions)
        starts = [starts[k] for k in first] + starts[-1:]
    return reduced, collapsed, starts
