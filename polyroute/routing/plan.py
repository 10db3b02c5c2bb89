"""Plan the edit actions that re-route a cable from its current to its goal configuration."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import FrozenInstanceError
from typing import Any, Literal, NamedTuple

import numpy as np

from polyroute.errors import RoutingError
from polyroute.routing import dp
from polyroute.routing.cost import Problem, element_costs, outside_matches
from polyroute.routing.inputs import GraphLike, check_inputs, prepare_inputs, validate_inputs
from polyroute.sequences import reduce_slack

Op = Literal["keep", "replace", "remove", "insert"]

#: Up to this many DP cells (``(n + 1) * (m + 1)``, about 7 x 7) the pure-Python kernels are used,
#: above it the compiled ones (:mod:`polyroute.routing.compiled`, which load numba). Per call the
#: compiled kernels are faster from about 4 x 4 on, but below 64 cells the pure-Python plan takes
#: under ~60 us, and a process that only makes such plans is spared numba's one-off import and
#: cache load (about 0.6 s, see docs/routing.md).
PYTHON_MAX_CELLS = 64
#: Most alignment cells, (len(current) + 1) * (len(goal) + 1) before slack reduction, of one
#: plan: the backtrace keeps about a byte a cell (100 MB), a plan this size takes ~2 s.
MAX_CELLS = 100_000_000


class EditAction(NamedTuple):
    """One step of an edit plan: an immutable record (a named tuple, so it also unpacks).

    Attributes:
        op: ``"keep"`` (matching elements, no action), ``"replace"``, ``"remove"`` or
            ``"insert"``.
        i: index into :attr:`EditPlan.current`, ``None`` for an insertion.
        j: index into :attr:`EditPlan.goal` (the goal as used), ``None`` for a removal.
        vertex_from: ``current[i]``, ``None`` for an insertion.
        vertex_to: ``goal[j]``, ``None`` for a removal.
        cost: the action's cost (``1 + extra`` terms; 0 for a keep).
    """

    op: Op
    i: int | None
    j: int | None
    vertex_from: int | None
    vertex_to: int | None
    cost: int


#: Op code of each operation in :attr:`EditPlan.alignment` (its index in this tuple).
OPS: tuple[Op, ...] = dp.OPS  # type: ignore[assignment]
_OP_CODE = {op: code for code, op in enumerate(OPS)}


class EditPlan:
    """The cheapest alignment of a current configuration to a goal configuration (immutable).

    Attributes:
        cost: total cost, the sum of the action costs.
        reversed: whether the goal was matched back to front (undirected cables only).
        current: the current sequence as used (after slack reduction when requested).
        goal: the goal sequence as used: after slack reduction, in the orientation used.
        actions: every alignment step, keeps included, in order of increasing ``i`` and ``j``.
        alignment: the same steps as a read-only ``(K, 4)`` int64 array.
        directed: whether the cable has a fixed head and tail (the goal was not reversed).
        tunnels: the tunnel vertices the costs were computed with.

    A plan from :func:`plan_route` holds the kernel's backtrace rows and builds the
    :class:`EditAction` records on the first read of :attr:`actions` (building them is most of
    a small plan's cost, and the closed loop reads only the first edit, through
    :attr:`alignment`).
    """

    __slots__ = ("cost", "reversed", "current", "goal", "directed", "tunnels", "_actions", "_rows")
    __match_args__ = ("cost", "reversed", "current", "goal", "actions", "directed", "tunnels")

    cost: int
    reversed: bool
    current: tuple[int, ...]
    goal: tuple[int, ...]
    directed: bool
    tunnels: frozenset[int]

    def __init__(
        self,
        cost: int,
        reversed: bool,  # noqa: A002 -- the attribute's name
        current: tuple[int, ...],
        goal: tuple[int, ...],
        actions: Iterable[EditAction],
        directed: bool = False,
        tunnels: frozenset[int] = frozenset(),
    ) -> None:
        _fill(self, cost, reversed, current, goal, directed, tunnels, tuple(actions), None)

    @classmethod
    def from_alignment(
        cls,
        cost: int,
        reversed: bool,  # noqa: A002 -- the attribute's name
        current: tuple[int, ...],
        goal: tuple[int, ...],
        alignment: np.ndarray,
        directed: bool = False,
        tunnels: frozenset[int] = frozenset(),
    ) -> EditPlan:
        """A plan from a copy of its :attr:`alignment` rows (the records are built when read).

        Raises:
            RoutingError: ``alignment`` is not ``(K, 4)`` integer rows.
        """
        try:
            rows = np.array(alignment, dtype=np.int64, copy=True)
        except (TypeError, ValueError) as exc:
            raise RoutingError(f"an alignment must be (K, 4) integer rows: {exc}") from None
        if rows.ndim != 2 or rows.shape[1] != 4:
            raise RoutingError(f"an alignment must be (K, 4) integer rows, got shape {rows.shape}")
        return cls._from_rows(cost, reversed, current, goal, rows, directed, tunnels)

    @classmethod
    def _from_rows(
        cls,
        cost: int,
        rev: bool,
        current: tuple[int, ...],
        goal: tuple[int, ...],
        rows: np.ndarray,
        directed: bool,
        tunnels: frozenset[int],
    ) -> EditPlan:
        """:meth:`from_alignment` without the copy: ``rows`` (a kernel's output) is the plan's."""
        plan = object.__new__(cls)
        _fill(plan, cost, rev, current, goal, directed, tunnels, None, rows)
        return plan

    @property
    def actions(self) -> tuple[EditAction, ...]:
        """Every alignment step as an :class:`EditAction`, keeps included."""
        actions = self._actions
        if actions is None:
            actions = tuple(dp.steps_from_rows(self.current, self.goal, self._rows, EditAction))
            _SET_ACTIONS(self, actions)
        return actions  # type: ignore[return-value]

    @property
    def alignment(self) -> np.ndarray:
        """The steps as rows ``(op, i, j, cost)``: op codes index :data:`OPS`, ``-1`` = none."""
        rows = self._rows
        if rows is not None:
            if rows.flags.writeable:
                rows.flags.writeable = False  # the lazy actions are built from these rows
        else:
            rows = np.array(
                [
                    (_OP_CODE[a.op], -1 if a.i is None else a.i, -1 if a.j is None else a.j, a.cost)
                    for a in self._actions  # type: ignore[union-attr]
                ],
                dtype=np.int64,
            ).reshape(-1, 4)
            rows.flags.writeable = False
            _SET_ROWS(self, rows)
        return rows  # type: ignore[return-value]

    def action(self, index: int) -> EditAction:
        """``actions[index]``, without building the other records."""
        if self._actions is not None:
            return self._actions[index]
        row = self._rows[index].tolist()  # type: ignore[index]
        return dp.steps_from_rows(self.current, self.goal, [row], EditAction)[0]

    @property
    def edits(self) -> tuple[EditAction, ...]:
        """The actions that do something (every action but the keeps)."""
        return tuple(a for a in self.actions if a.op != "keep")

    def _key(self) -> tuple:
        return (
            self.cost,
            self.reversed,
            self.current,
            self.goal,
            self.actions,
            self.directed,
            self.tunnels,
        )

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        fields = ", ".join(
            f"{name}={value!r}"
            for name, value in zip(self.__match_args__, self._key(), strict=True)
        )
        return f"EditPlan({fields})"

    def __reduce__(self) -> tuple:
        return (EditPlan, self._key())

    def __setattr__(self, name: str, value: object) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")


def _fill(
    plan: EditPlan,
    cost: int,
    rev: bool,
    current: tuple[int, ...],
    goal: tuple[int, ...],
    directed: bool,
    tunnels: frozenset[int],
    actions: tuple[EditAction, ...] | None,
    rows: np.ndarray | None,
) -> None:
    """Set every slot of a new plan (through the slot descriptors: ``__setattr__`` refuses)."""
    set_cost, set_rev, set_cur, set_goal, set_dir, set_tun, set_actions, set_rows = _SLOT_SETTERS
    set_cost(plan, cost)
    set_rev(plan, rev)
    set_cur(plan, current)
    set_goal(plan, goal)
    set_dir(plan, directed)
    set_tun(plan, tunnels)
    set_actions(plan, actions)
    set_rows(plan, rows)


_SLOT_SETTERS = tuple(getattr(EditPlan, name).__set__ for name in EditPlan.__slots__)
_SET_ACTIONS, _SET_ROWS = _SLOT_SETTERS[-2:]


def plan_route(
    current: Any,
    goal: Any,
    *,
    tunnels: Iterable[int] = (),
    directed: bool = False,
    reduce_slack: bool = True,
    graph: GraphLike | None = None,
) -> EditPlan:
    """Find the cheapest edit actions that turn ``current`` into ``goal``.

    Args:
        current: the current configuration: a sequence of ints (``-1`` outside, cells
            ``0..n-1``) or an object with a ``.vertices`` tuple (a ``Configuration``).
        goal: the goal configuration, same forms.
        tunnels: tunnel vertex ids (added to ``graph.tunnel_vertices`` when a graph is given).
        directed: the cable has a fixed head and tail; otherwise the cheaper of the goal and the
            reversed goal is used (on a tie, the goal as given).
        reduce_slack: reduce slack (and repeats) in both sequences first, with the junctions of
            ``graph`` when it has them (:func:`polyroute.sequences.reduce_slack`).
        graph: optional spatial graph; every vertex must be one of its vertices.

    Returns:
        The plan; ``plan.actions`` replayed on ``plan.current`` give ``plan.goal``.

    Raises:
        RoutingError: an entry is not an integer, is NaN or below -1, or is unknown to ``graph``;
            or the plan exceeds :data:`MAX_CELLS` alignment cells.
    """
    cur, gol, tunnel_set, cost, rev, steps = _plan(
        current, goal, tunnels, directed, reduce_slack, graph, backtrace=True
    )
    used = gol[::-1] if rev else gol
    if isinstance(steps, np.ndarray):
        return EditPlan._from_rows(cost, rev, cur, used, steps, directed, tunnel_set)
    return EditPlan(cost, rev, cur, used, _actions(steps), directed, tunnel_set)  # type: ignore[arg-type]


def _actions(steps: list[dp.Step]) -> tuple[EditAction, ...]:
    """The steps as actions (a step has the fields of an action, in order)."""
    if steps and type(steps[0]) is EditAction:
        return tuple(steps)  # type: ignore[arg-type]
    return tuple([tuple.__new__(EditAction, step) for step in steps])


def _plan(
    current: Any,
    goal: Any,
    tunnels: Iterable[int],
    directed: bool,
    slack: bool,
    graph: GraphLike | None,
    *,
    backtrace: bool,
) -> tuple[tuple[int, ...], tuple[int, ...], frozenset[int], int, bool, Any]:
    """``(current, goal, tunnels, cost, reversed, backtrace)`` with the inputs as used.

    The backtrace is compiled rows (an array) or steps (a list). A compiled kernel screens the
    sequences itself (vertices beyond the graph, slack to reduce); only when it finds
    something do the checks and the reduction run here, and the plan is made again.
    """
    for flag, value in (("directed", directed), ("reduce_slack", slack)):
        if not isinstance(value, bool | np.bool_):
            raise RoutingError(f"{flag} must be True or False, got {value!r}")
    if graph is not None and not (
        hasattr(graph, "has_vertex") and hasattr(graph, "tunnel_vertices")
    ):
        raise RoutingError(
            f"graph must be a spatial graph (polyroute.graph.build_graph), got "
            f"{type(graph).__name__}"
        )
    cur, gol, tunnel_set, limit = validate_inputs(current, goal, tunnels, graph)
    if (len(cur) + 1) * (len(gol) + 1) > MAX_CELLS:
        raise RoutingError(
            f"a {len(cur)} x {len(gol)} plan needs {(len(cur) + 1) * (len(gol) + 1):,} alignment "
            f"cells, over the limit of {MAX_CELLS:,} (polyroute.routing.plan.MAX_CELLS, ~1 byte "
            f"and ~20 ns a cell); raise it there for longer configurations"
        )
    junctions = getattr(graph, "junctions", None) if slack else None
    if junctions:  # the kernels' screen knows palindromes only: reduce here
        cur, gol = check_inputs(graph, cur, gol, False, limit)
        cur, gol = reduce_slack(cur, junctions), reduce_slack(gol, junctions)
        slack, limit = False, dp.NO_LIMIT
    if (len(cur) + 1) * (len(gol) + 1) > PYTHON_MAX_CELLS:
        cost, rev, rows = _compiled(cur, gol, tunnel_set, directed, backtrace, limit, slack)
        if cost >= 0:
            return cur, gol, tunnel_set, cost, rev, rows
    cur, gol = check_inputs(graph, cur, gol, slack, limit)
    cost, rev, steps = _solve(cur, gol, tunnel_set, directed=directed, backtrace=backtrace)
    return cur, gol, tunnel_set, cost, rev, steps


def edit_distance(
    current: Any,
    goal: Any,
    *,
    tunnels: Iterable[int] = (),
    directed: bool = False,
    reduce_slack: bool = True,
    graph: GraphLike | None = None,
) -> int:
    """The cost :func:`plan_route` would return, without the backtrace (faster, less memory).

    Arguments and errors are those of :func:`plan_route`.
    """
    return _plan(current, goal, tunnels, directed, reduce_slack, graph, backtrace=False)[3]


def is_unit_cost(
    current: Any, goal: Any, *, tunnels: Iterable[int] = (), reduce_slack: bool = True
) -> bool:
    """Whether every action costs 1: no tunnel element away from the ends of either sequence.

    Then the cost is the plain Levenshtein distance (with the outside rule as the match).
    """
    return _unit_cost(*prepare_inputs(current, goal, tunnels, reduce_slack, None))


def _compiled(
    cur: tuple[int, ...],
    gol: tuple[int, ...],
    tunnels: frozenset[int],
    directed: bool,
    backtrace: bool,
    limit: int,
    slack: bool,
) -> tuple[int, bool, np.ndarray | None]:
    """A compiled plan with its backtrace as rows; a negative cost when the screen objected."""
    if _unit_cost(cur, gol, tunnels):
        return dp.compiled_unit_plan(
            cur,
            gol,
            directed=directed,
            backtrace=backtrace,
            record=None,
            limit=limit,
            check_slack=slack,
        )
    return dp.compiled_tunnel_plan(
        cur,
        gol,
        tunnels,
        directed=directed,
        backtrace=backtrace,
        record=None,
        limit=limit,
        check_slack=slack,
    )


def _unit_cost(cur: tuple[int, ...], gol: tuple[int, ...], tunnels: frozenset[int]) -> bool:
    """Whether no tunnel is away from the ends (the ``extra`` of an end element is 0)."""
    return not tunnels or (tunnels.isdisjoint(cur[1:-1]) and tunnels.isdisjoint(gol[1:-1]))


def _solve(
    cur: tuple[int, ...],
    gol: tuple[int, ...],
    tunnels: frozenset[int],
    *,
    directed: bool,
    backtrace: bool,
) -> tuple[int, bool, list[dp.Step] | None]:
    """Cost, orientation and (optionally) backtrace of the best orientation."""
    unit = _unit_cost(cur, gol, tunnels)
    if (len(cur) + 1) * (len(gol) + 1) > PYTHON_MAX_CELLS:
        if unit:
            return dp.compiled_unit_plan(
                cur, gol, directed=directed, backtrace=backtrace, record=EditAction
            )
        return dp.compiled_tunnel_plan(
            cur, gol, tunnels, directed=directed, backtrace=backtrace, record=EditAction
        )
    if unit:
        masks = dp.column_masks(cur, gol)
        n = len(cur)
        if directed:
            cost, state = dp.bitparallel(masks, n, store=backtrace)
            rev = False
        else:
            # Both orientations in one pass; the match predicate is symmetric, so the reversed
            # goal's masks are the masks reversed.
            cost, cost_r, packed = dp.bitparallel_pair(masks, n, store=backtrace)
            rev = cost_r < cost
            if rev:
                cost = cost_r
            state = dp.bitparallel_lane(packed, reverse=rev) if backtrace else None
        if not backtrace:
            return cost, rev, None
        return cost, rev, dp.bitparallel_backtrace(cur, gol[::-1] if rev else gol, state, cost)
    remove, insert = element_costs(cur, tunnels), element_costs(gol, tunnels)
    problem = Problem(cur, gol, remove, insert, outside_matches(cur, gol))
    cost_f, matrix = dp.python_dp(problem, store=backtrace)
    cost, rev = int(cost_f or 0), False  # never None: no bound given
    if not directed:
        # The reversed orientation is bounded by the forward cost (it stops once it cannot win).
        problem_r = problem.reversed_goal()
        cost_r, matrix_r = dp.python_dp(problem_r, store=backtrace, bound=cost_f)
        if cost_r is not None:
            problem, cost, rev, matrix = problem_r, cost_r, True, matrix_r
    steps = dp.backtrace(problem, matrix) if backtrace else None
    return cost, rev, steps
