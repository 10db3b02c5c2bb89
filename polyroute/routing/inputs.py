"""The inputs of a plan: current and goal as sequences of known vertices, the tunnel set.

Plain ``int`` tuples and lists (none below ``-1``) pass at the cost of one type test; anything
else goes through :func:`polyroute.sequences.as_vertex_sequence`, and a vertex the graph does not
know is a :class:`~polyroute.errors.RoutingError` that names it and the valid ones.
"""

from __future__ import annotations

from collections.abc import Iterable
from operator import ne
from typing import Any, Protocol

import numpy as np

from polyroute.errors import RoutingError
from polyroute.routing import dp
from polyroute.sequences import OUTSIDE, as_vertex_sequence, reduce_slack


class GraphLike(Protocol):
    """What routing needs from a spatial graph."""

    tunnel_vertices: frozenset[int]

    @property
    def vertices(self) -> Iterable[int]:
        """Every vertex of the graph, ``-1`` included."""
        ...

    def has_vertex(self, vertex: int) -> bool:
        """Whether ``vertex`` is a vertex of the graph."""
        ...


_INT_ONLY = {int}
_NO_TUNNELS: frozenset[int] = frozenset()


def _plain_ints(values: tuple | list | frozenset | set) -> bool:
    """Whether every entry is a plain ``int`` (not a bool) and none is below -1."""
    return not values or (set(map(type, values)) == _INT_ONLY and min(values) >= OUTSIDE)


def _sequence(value: Any, name: str) -> tuple[int, ...]:
    kind = type(value)
    if kind is tuple or kind is list:
        # The common case, first: plain ints (not bools), none below -1. An exact list or
        # tuple has no .vertices, so the attribute lookup is skipped too.
        if not value or (set(map(type, value)) == _INT_ONLY and min(value) >= OUTSIDE):
            return value if kind is tuple else tuple(value)
        vertices = value
    else:
        vertices = getattr(value, "vertices", value)
    if vertices is None:
        raise RoutingError(f"{name} is None; expected a sequence of integer vertices")
    if isinstance(vertices, np.ndarray) and vertices.dtype.kind in "iu":
        vertices = vertices.tolist()
    if isinstance(vertices, tuple | list | frozenset | set):
        # Fast path, same result as as_vertex_sequence: plain ints (not bools), none below -1.
        if _plain_ints(vertices):
            return (
                tuple(sorted(vertices))
                if isinstance(vertices, set | frozenset)
                else tuple(vertices)
            )
    try:
        iter(vertices)
    except TypeError:
        raise RoutingError(
            f"{name} must be a sequence of integer vertices (or have a .vertices tuple), "
            f"got {type(value).__name__}"
        ) from None
    return as_vertex_sequence(vertices, name=name)


def _sequences(current: Any, goal: Any) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """``_sequence`` of both, with one pass over both for the common case (lists or tuples)."""
    kind_c, kind_g = type(current), type(goal)
    if (kind_c is tuple or kind_c is list) and (kind_g is tuple or kind_g is list):
        both = [*current, *goal]
        if not both or (set(map(type, both)) == _INT_ONLY and min(both) >= OUTSIDE):
            return (
                current if kind_c is tuple else tuple(current),
                goal if kind_g is tuple else tuple(goal),
            )
    return _sequence(current, "current"), _sequence(goal, "goal")


#: The last tunnel frozenset found to hold plain ints (a loop plans with one set).
_PLAIN_TUNNELS: list[frozenset[int] | None] = [None]


def _plain_tunnels(tunnels: frozenset[int]) -> bool:
    """:func:`_plain_ints` of a frozenset, remembered for the last one (it cannot change)."""
    if tunnels is _PLAIN_TUNNELS[0]:
        return True
    if _plain_ints(tunnels):
        _PLAIN_TUNNELS[0] = tunnels
        return True
    return False


def _reduced(sequence: tuple[int, ...]) -> tuple[int, ...]:
    """``reduce_slack(sequence)``, skipping the work when there is no repeat and no ``x y x``."""
    if all(map(ne, sequence, sequence[1:])) and all(map(ne, sequence, sequence[2:])):
        return sequence
    return reduce_slack(sequence)


def prepare_inputs(
    current: Any,
    goal: Any,
    tunnels: Iterable[int],
    slack: bool,
    graph: GraphLike | None,
) -> tuple[tuple[int, ...], tuple[int, ...], frozenset[int]]:
    """Validated, slack-reduced current and goal, and the tunnel set."""
    cur, gol, tunnel_set, limit = validate_inputs(current, goal, tunnels, graph)
    cur, gol = check_inputs(graph, cur, gol, slack, limit)
    return cur, gol, tunnel_set


def validate_inputs(
    current: Any, goal: Any, tunnels: Iterable[int], graph: GraphLike | None
) -> tuple[tuple[int, ...], tuple[int, ...], frozenset[int], int]:
    """Sequences of plain ints, the tunnel set, and the vertex limit left to check.

    The limit is the spatial graph's cell count (every vertex below it is known; the caller
    checks it, by :func:`check_inputs` or a compiled kernel's screen), else no limit: the vertices
    of another graph are checked here.
    """
    cur, gol = _sequences(current, goal)
    if isinstance(tunnels, int):
        tunnels = (tunnels,)
    if type(tunnels) is frozenset and _plain_tunnels(tunnels):
        tunnel_set = tunnels
    elif tunnels == ():
        tunnel_set = _NO_TUNNELS
    else:
        tunnel_set = frozenset(_sequence(tunnels, "tunnels"))
    limit = dp.NO_LIMIT
    if graph is not None:
        if tunnel_set:
            _check_known(graph, tuple(sorted(tunnel_set)), "tunnels")
        n_cells = getattr(graph, "n_cells", None)
        if type(n_cells) is int:
            limit = n_cells  # a spatial graph's vertices are -1..n_cells-1
        else:
            _check_known(graph, cur, "current")
            _check_known(graph, gol, "goal")
        graph_tunnels = graph.tunnel_vertices
        if graph_tunnels:
            if not tunnel_set and type(graph_tunnels) is frozenset:
                tunnel_set = graph_tunnels  # the same set each call (kernels keep its sort)
            else:
                tunnel_set = tunnel_set | frozenset(graph_tunnels)
    return cur, gol, tunnel_set, limit


def check_inputs(
    graph: GraphLike | None, cur: tuple[int, ...], gol: tuple[int, ...], slack: bool, limit: int
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The checks :func:`validate_inputs` left to its caller, and the slack reduction."""
    if graph is not None and limit != dp.NO_LIMIT:
        _check_known(graph, cur, "current")
        _check_known(graph, gol, "goal")
    if slack:
        cur = _reduced(cur)
        gol = _reduced(gol)
    return cur, gol


def _check_known(graph: GraphLike, sequence: tuple[int, ...], name: str) -> None:
    """Raise a :class:`RoutingError` naming the first entry of ``sequence`` not in ``graph``."""
    n_cells = getattr(graph, "n_cells", None)
    if type(n_cells) is int and (not sequence or max(sequence) < n_cells):
        return  # a spatial graph's vertices are -1..n_cells-1; entries are >= -1 already
    for k, vertex in enumerate(sequence):
        if not graph.has_vertex(vertex):
            known = sorted(int(v) for v in graph.vertices)
            cells = [v for v in known if v != OUTSIDE]
            if cells and cells == list(range(cells[0], cells[-1] + 1)):
                valid = f"-1 (outside) and {cells[0]}..{cells[-1]}"
            else:
                valid = ", ".join(map(str, known)) or "(none)"
            raise RoutingError(
                f"{name}[{k}] = {vertex} is not a vertex of the graph; valid vertices: {valid}"
            )
