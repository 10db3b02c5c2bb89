"""Plain operations on vertex sequences shared by encoding and routing.

A sequence is a tuple of ints: cell numbers ``0..n-1`` and ``-1`` for the outside.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from numbers import Integral

from polyroute.errors import RoutingError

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


def collapse_repeats(sequence: Sequence[int]) -> tuple[int, ...]:
    """Merge runs of equal consecutive vertices: ``a a b b a -> a b a``."""
    out: list[int] = []
    for vertex in sequence:
        if not out or out[-1] != vertex:
            out.append(vertex)
    return tuple(out)


def reduce_slack_with_origin(sequence: Sequence[int]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Reduce slack ``x y x -> x`` until none is left, in linear time.

    Repeats are collapsed first. A stack scan removes every palindromic excursion: when the
    element two below the top equals the incoming vertex, the top (the excursion) is dropped and
    the incoming vertex merges with the one below it. The result has no ``x y x`` window and no
    repeats, and it is the unique fully reduced form (the rewriting system is confluent).

    Returns:
        ``(reduced, first_index)`` where ``first_index[k]`` is the index in the collapsed input of
        the first element merged into ``reduced[k]``; element ``k`` spans collapsed indices
        ``first_index[k] .. first_index[k + 1] - 1``.
    """
    collapsed = collapse_repeats(sequence)
    stack: list[int] = []
    origin: list[int] = []
    for index, vertex in enumerate(collapsed):
        if len(stack) >= 2 and stack[-2] == vertex:
            stack.pop()
            origin.pop()
            continue
        if stack and stack[-1] == vertex:
            continue
        stack.append(vertex)
        origin.append(index)
    return tuple(stack), tuple(origin)


def reduce_slack(sequence: Sequence[int]) -> tuple[int, ...]:
    """Return ``sequence`` with repeats collapsed and slack ``x y x -> x`` reduced away."""
    return reduce_slack_with_origin(sequence)[0]
