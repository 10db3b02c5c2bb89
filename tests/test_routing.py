"""Tests of polyroute.routing against the independent reference in tests/routing_reference.py."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))

from polyroute.errors import PolyrouteError, RoutingError  # noqa: E402
from polyroute.routing import (  # noqa: E402
    EditAction,
    EditPlan,
    dp,  # noqa: E402
    edit_distance,
    is_unit_cost,
    plan_route,
    tunnel_extra,
)
from polyroute.routing.cost import Problem  # noqa: E402
from polyroute.sequences import reduce_slack  # noqa: E402

import routing_reference as ref  # noqa: E402

FIGURE5 = (-1, 1, 27, 28, 11, 4, 1, 6, 4, 15, 6, 9, -1)


def profile(max_examples: int) -> settings:
    """Reproducible, database-free hypothesis settings."""
    return settings(
        max_examples=max_examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow],
    )


vertex = st.integers(min_value=-1, max_value=4)
sequence = st.lists(vertex, max_size=12)
tiny = st.lists(vertex, max_size=5)
tunnel_set = st.frozensets(st.integers(min_value=0, max_value=4), max_size=3)


def check_plan(plan: EditPlan) -> None:
    """Invariants every plan satisfies."""
    assert plan.cost == sum(a.cost for a in plan.actions)
    assert ref.replay(plan.current, plan.actions) == plan.goal
    assert [a.i for a in plan.actions if a.i is not None] == list(range(len(plan.current)))
    assert [a.j for a in plan.actions if a.j is not None] == list(range(len(plan.goal)))
    for a in plan.actions:
        assert a.op in ("keep", "replace", "remove", "insert")
        assert (a.i is None) == (a.op == "insert") == (a.vertex_from is None)
        assert (a.j is None) == (a.op == "remove") == (a.vertex_to is None)
        if a.i is not None:
            assert a.vertex_from == plan.current[a.i]
        if a.j is not None:
            assert a.vertex_to == plan.goal[a.j]
        assert (a.cost == 0) == (a.op == "keep")


def as_ref(plan: EditPlan) -> list[tuple]:
    return [(a.op, a.i, a.j, a.cost) for a in plan.actions]


# --- against the reference --------------------------------------------------------------------


@profile(2500)
@given(sequence, sequence, tunnel_set, st.booleans())
def test_matches_reference_exactly(current, goal, tunnels, directed):
    plan = plan_route(current, goal, tunnels=tunnels, directed=directed, reduce_slack=False)
    cost, rev, used_goal, alignment = ref.route(current, goal, tunnels, directed)
    assert (plan.cost, plan.reversed, plan.goal) == (cost, rev, used_goal)
    assert as_ref(plan) == alignment  # same alignment: the tie rule is the documented one
    assert edit_distance(current, goal, tunnels=tunnels, directed=directed, reduce_slack=False) == (
        cost
    )
    check_plan(plan)


@profile(800)
@given(sequence, sequence, tunnel_set, st.booleans())
def test_with_slack_reduction(current, goal, tunnels, directed):
    from polyroute.sequences import reduce_slack

    plan = plan_route(current, goal, tunnels=tunnels, directed=directed)
    assert plan.current == reduce_slack(current)
    cost, rev, used_goal, _ = ref.route(plan.current, reduce_slack(goal), tunnels, directed)
    assert (plan.cost, plan.reversed, plan.goal) == (cost, rev, used_goal)
    check_plan(plan)


@profile(400)
@given(tiny, tiny, tunnel_set)
def test_minimal_by_brute_force(current, goal, tunnels):
    plan = plan_route(current, goal, tunnels=tunnels, directed=True, reduce_slack=False)
    assert plan.cost == ref.brute_force(tuple(current), tuple(goal), tunnels)


def python_plan(current, goal, tunnels, directed):
    """The pure-Python kernel on both orientations, at any size (the compiled kernel's oracle)."""
    problem = Problem.build(tuple(current), tuple(goal), tunnels)
    cost, rows = dp.python_dp(problem, store=True)
    rev = False
    if not directed:
        problem_r = problem.reversed_goal()
        cost_r, rows_r = dp.python_dp(problem_r, store=True)
        if cost_r < cost:
            problem, cost, rows, rev = problem_r, cost_r, rows_r, True
    return cost, rev, dp.backtrace(problem, rows)


def compiled_plan(current, goal, tunnels, directed, backtrace=True):
    problem = Problem.build(tuple(current), tuple(goal), tunnels)
    result = dp.compiled_plan(
        problem.current,
        problem.goal,
        problem.remove,
        problem.insert,
        directed=directed,
        backtrace=backtrace,
    )
    # the kernel that computes the element costs itself gives the same plan
    assert result == dp.compiled_tunnel_plan(
        problem.current, problem.goal, frozenset(tunnels), directed=directed, backtrace=backtrace
    )
    return result


@profile(60)
@given(
    st.lists(st.integers(-1, 6), min_size=45, max_size=70),
    st.lists(st.integers(-1, 6), min_size=45, max_size=70),
    st.frozensets(st.integers(0, 6), min_size=1, max_size=3),
    st.booleans(),
)
def test_compiled_kernel_matches_reference(current, goal, tunnels, directed):
    # (n + 1) * (m + 1) > PYTHON_MAX_CELLS: the compiled kernels (and the bound) are used.
    plan = plan_route(current, goal, tunnels=tunnels, directed=directed, reduce_slack=False)
    cost, rev, used_goal, alignment = ref.route(current, goal, tunnels, directed)
    assert (plan.cost, plan.reversed, plan.goal) == (cost, rev, used_goal)
    assert as_ref(plan) == alignment
    check_plan(plan)


@profile(400)
@given(sequence, sequence, tunnel_set, st.booleans())
def test_kernels_agree(current, goal, tunnels, directed):
    problem = Problem.build(tuple(current), tuple(goal), tunnels)
    c_py, rows = dp.python_dp(problem, store=True)
    expected = python_plan(current, goal, tunnels, directed)
    assert compiled_plan(current, goal, tunnels, directed) == expected
    assert compiled_plan(current, goal, tunnels, directed, backtrace=False) == (
        *expected[:2],
        None,
    )
    if problem.is_unit_cost:
        masks = dp.column_masks(problem.current, problem.goal)
        c_bp, state = dp.bitparallel(masks, len(current), store=True)
        assert c_bp == c_py
        assert dp.bitparallel_backtrace(problem.current, problem.goal, state, c_bp) == dp.backtrace(
            problem, rows
        )
        c_rev, state_rev = dp.bitparallel(masks[::-1], len(current), store=True)
        c_pair, c_pair_rev, packed = dp.bitparallel_pair(masks, len(current), store=True)
        assert (c_pair, c_pair_rev) == (c_bp, c_rev)
        assert dp.bitparallel_pair(masks, len(current), store=False)[:2] == (c_bp, c_rev)
        problem_r = problem.reversed_goal()
        for reverse, prob, cost in ((False, problem, c_bp), (True, problem_r, c_rev)):
            lane = dp.bitparallel_lane(packed, reverse=reverse)
            assert dp.bitparallel_backtrace(prob.current, prob.goal, lane, cost) == dp.backtrace(
                prob, dp.python_dp(prob, store=True)[1]
            )
    for bound in (c_py, c_py + 1):
        assert dp.python_dp(problem, store=False, bound=bound)[0] == (
            None if c_py >= bound else c_py
        )


def test_compiled_kernel_matches_python_kernel_on_random_cases():
    # Long sequences with many -1 (the outside rule) and tunnels anywhere, both orientations.
    rng = np.random.default_rng(11)
    for trial in range(120):
        n, m = rng.integers(0, 90, size=2)
        a = rng.integers(-1, 9, size=n).tolist()
        b = rng.integers(-1, 9, size=m).tolist()
        if trial % 3 == 0:
            b = a[::-1] if trial % 2 else list(a)  # the reversed goal wins, or a tie
            b[: len(b) // 4] = rng.integers(-1, 9, size=len(b) // 4).tolist()
        tunnels = frozenset(rng.choice(9, size=rng.integers(0, 4), replace=False).tolist())
        for directed in (True, False):
            expected = python_plan(a, b, tunnels, directed)
            assert compiled_plan(a, b, tunnels, directed) == expected, (a, b, tunnels)
            assert compiled_plan(a, b, tunnels, directed, backtrace=False) == (*expected[:2], None)


def test_compiled_unit_kernel_matches_python_kernel_on_random_cases():
    # Unit costs on 64-bit words: lengths up to 200 (up to four words, carries between them),
    # many -1 (the outside rule in the masks), reversed goals that win and ties.
    rng = np.random.default_rng(5)
    for trial in range(200):
        n, m = rng.integers(0, 200, size=2) if trial % 2 else rng.integers(0, 12, size=2)
        a = rng.integers(-1, 9, size=n).tolist()
        b = rng.integers(-1, 9, size=m).tolist()
        if trial % 3 == 0:
            b = a[::-1] if trial % 2 else list(a)
            b[: len(b) // 5] = rng.integers(-1, 9, size=len(b) // 5).tolist()
        for directed in (True, False):
            expected = python_plan(a, b, frozenset(), directed)
            got = dp.compiled_unit_plan(tuple(a), tuple(b), directed=directed, backtrace=True)
            assert got == expected, (a, b, directed)
            assert dp.compiled_unit_plan(
                tuple(a), tuple(b), directed=directed, backtrace=False
            ) == (*expected[:2], None)


@profile(500)
@given(st.lists(st.integers(0, 4), max_size=15), st.lists(st.integers(0, 4), max_size=15))
def test_unit_costs_are_levenshtein(current, goal):
    assert is_unit_cost(current, goal, reduce_slack=False)
    d = edit_distance(current, goal, directed=True, reduce_slack=False)
    assert d == ref.levenshtein(current, goal)
    assert plan_route(current, goal, directed=True, reduce_slack=False).cost == d


def test_unit_costs_agree_with_rapidfuzz():
    levenshtein = pytest.importorskip("rapidfuzz.distance.Levenshtein")
    rng = np.random.default_rng(7)
    for _ in range(300):
        a = rng.integers(0, 5, size=rng.integers(0, 40)).tolist()
        b = rng.integers(0, 5, size=rng.integers(0, 40)).tolist()
        assert edit_distance(a, b, directed=True, reduce_slack=False) == levenshtein.distance(a, b)


def test_large_unit_and_tunnel_inputs_against_reference():
    rng = np.random.default_rng(3)
    for tunnels in (frozenset(), frozenset({2, 5})):
        a = rng.integers(-1, 8, size=130).tolist()
        b = rng.integers(-1, 8, size=110).tolist()
        for directed in (True, False):
            plan = plan_route(a, b, tunnels=tunnels, directed=directed, reduce_slack=False)
            cost, rev, used_goal, alignment = ref.route(a, b, tunnels, directed)
            assert (plan.cost, plan.reversed, as_ref(plan)) == (cost, rev, alignment)


# --- properties -------------------------------------------------------------------------------


@profile(500)
@given(sequence, tunnel_set, st.booleans())
def test_distance_to_itself_is_zero(current, tunnels, directed):
    plan = plan_route(current, current, tunnels=tunnels, directed=directed)
    assert plan.cost == 0 and not plan.reversed
    assert all(a.op == "keep" for a in plan.actions)


@profile(500)
@given(sequence, sequence, tunnel_set)
def test_undirected_never_dearer(current, goal, tunnels):
    directed = edit_distance(current, goal, tunnels=tunnels, directed=True)
    undirected = edit_distance(current, goal, tunnels=tunnels, directed=False)
    assert undirected <= directed


@profile(500)
@given(sequence, tunnel_set)
def test_reversed_goal_costs_nothing_undirected(current, tunnels):
    plan = plan_route(current, current[::-1], tunnels=tunnels)
    assert plan.cost == 0
    reduced = plan.current
    assert plan.reversed == (reduced != reduced[::-1])


@profile(200)
@given(sequence, sequence, tunnel_set, st.booleans())
def test_deterministic(current, goal, tunnels, directed):
    kwargs = {"tunnels": tunnels, "directed": directed}
    assert plan_route(current, goal, **kwargs) == plan_route(list(current), list(goal), **kwargs)


# --- fixed cases: the documented tie rule -----------------------------------------------------


def ops(plan):
    return [(a.op, a.i, a.j) for a in plan.actions]


def test_documented_alignments():
    p = plan_route([1, 2, 3], [1, 3], directed=True, reduce_slack=False)
    assert ops(p) == [("keep", 0, 0), ("remove", 1, None), ("keep", 2, 1)]
    # Two replacements and remove+keep+insert both cost 2: the diagonal wins.
    p = plan_route([1, 2], [2, 1], directed=True)
    assert ops(p) == [("replace", 0, 0), ("replace", 1, 1)]
    # Diagonal first from the end: read forwards, removals and insertions come first.
    p = plan_route([1, 2], [3], directed=True)
    assert ops(p) == [("remove", 0, None), ("replace", 1, 0)]
    p = plan_route([3], [1, 2], directed=True)
    assert ops(p) == [("insert", None, 0), ("replace", 0, 1)]


def test_figure5_example():
    # The worked example of docs/routing.md.
    goal = (-1, 1, 27, 5, 11, 4, 6, 15, 9, -1)
    plan = plan_route(FIGURE5, goal, tunnels=[5])
    assert plan.cost == 10 and not plan.reversed
    assert [(a.op, a.i, a.j, a.vertex_from, a.vertex_to, a.cost) for a in plan.edits] == [
        ("replace", 3, 3, 28, 5, 7),
        ("remove", 6, None, 1, None, 1),
        ("remove", 8, None, 4, None, 1),
        ("remove", 10, None, 6, None, 1),
    ]
    check_plan(plan)
    # With 6 a tunnel too, removing the 6 at index 10 of 13 costs 1 + 2 * 2.
    assert plan_route(FIGURE5, goal, tunnels=[5, 6]).cost == 14


def test_tunnel_extra():
    assert [tunnel_extra(k, 5) for k in range(5)] == [0, 2, 4, 2, 0]
    p = plan_route([1, 7, 2], [1, 2], tunnels=[7], directed=True)
    assert p.cost == 3 and p.edits[0].op == "remove"
    assert not is_unit_cost([1, 7, 2], [1, 2], tunnels=[7])
    assert is_unit_cost([7, 1, 2], [1, 2, 7], tunnels=[7])  # tunnels at the ends cost 1


def test_outside_rule():
    # Both -1 are next to 1: they match. The second pair has no common neighbour.
    assert plan_route([-1, 1, 2], [-1, 1, 3], directed=True).cost == 1
    assert plan_route([-1, 1, 2], [-1, 3, 2], directed=True).cost == 2
    assert plan_route([2, -1, 3], [4, -1, 2], directed=True).cost == 2


# --- edge cases -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("current", "goal", "cost"),
    [
        ([], [], 0),
        ([], [1, 2, 3], 3),
        ([1, 2, 3], [], 3),
        ([5], [5], 0),
        ([5], [6], 1),
        ([-1], [-1], 0),  # two lone -1 match (the documented completion of the outside rule)
        ([-1], [-1, 2], 2),
        ([-1, 1, -1], [-1, 2, -1], 0),  # both reduce to (-1,): slack x y x
        ([-1, 1, -1], [-1, 1, 2, -1], 4),  # the lone -1 matches neither end of the goal
    ],
)
def test_edge_cases(current, goal, cost):
    plan = plan_route(current, goal)
    assert plan.cost == cost
    check_plan(plan)


def test_empty_with_tunnels():
    plan = plan_route([], [1, 9, 2], tunnels=[9])
    assert plan.cost == 5 and [a.op for a in plan.actions] == ["insert"] * 3


class FakeGraph:
    def __init__(self, n, tunnels=()):
        self.vertices = (-1, *range(n))
        self.tunnel_vertices = frozenset(tunnels)

    def has_vertex(self, v):
        return v in self.vertices


class FakeConfiguration:
    def __init__(self, vertices):
        self.vertices = tuple(vertices)


def test_graph_tunnels_and_configuration_objects():
    g = FakeGraph(10, tunnels=[7])
    plan = plan_route(FakeConfiguration([1, 7, 2]), FakeConfiguration([1, 2]), graph=g)
    assert plan.cost == 3 and plan.tunnels == frozenset({7})
    plan = plan_route([1, 7, 2], [1, 2], graph=g, tunnels=[1])
    assert plan.tunnels == frozenset({1, 7})


def test_unknown_vertex_lists_valid_range():
    with pytest.raises(RoutingError, match=r"goal\[1\] = 12 .*-1 \(outside\) and 0\.\.9"):
        plan_route([1, 2], [1, 12], graph=FakeGraph(10))


@pytest.mark.parametrize(
    "bad",
    [[1, math.nan], [1, 2.5], [1, "x"], [1, -2], [True, 1], "1 2", None, 3, [1, None]],
)
def test_bad_input_raises_routing_error(bad):
    with pytest.raises(RoutingError) as info:
        plan_route(bad, [1])
    assert isinstance(info.value, PolyrouteError)
    with pytest.raises(RoutingError):
        edit_distance([1], bad)


def test_integral_floats_and_numpy_are_accepted():
    assert plan_route(np.array([1, 2, 3]), [1.0, 2.0, 4.0]).cost == 1
    assert plan_route([np.int64(1), 2], [1, 2]).cost == 0


def test_values_are_frozen():
    plan = plan_route([1, 2], [1, 3])
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.cost = 0
    with pytest.raises(AttributeError):
        plan.actions[0].op = "remove"
    assert plan.actions[1] == EditAction("replace", 1, 1, 2, 3, 1)
    assert hash(plan.actions[1]) == hash(EditAction("replace", 1, 1, 2, 3, 1))


def test_routing_does_not_load_heavy_backends():
    code = textwrap.dedent(
        """
        import sys
        import polyroute.routing as r
        plan = r.plan_route([-1, 1, 27, 28, 11, -1], [-1, 1, 5, 11, -1], tunnels=[5])
        assert plan.cost > 0
        heavy = ("coacd", "fcl", "pinocchio", "meshcat", "trimesh", "mujoco")
        print(",".join(m for m in heavy if m in sys.modules))
        """
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == ""


# --- the compiled path's own screen and the lazily built records ---------------------------------


class FakeSpatialGraph(FakeGraph):
    """A graph with the spatial graph's ``n_cells``: the kernels screen the vertex range."""

    def __init__(self, n, tunnels=()):
        super().__init__(n, tunnels)
        self.n_cells = n


long_sequence = st.lists(st.integers(-1, 5), min_size=12, max_size=40)


@profile(300)
@given(long_sequence, long_sequence, tunnel_set, st.booleans())
def test_slack_found_by_the_kernel_screen_is_reduced_as_in_python(current, goal, tunnels, directed):
    # Long enough for the compiled kernels, which find slack themselves and hand it back.
    plan = plan_route(current, goal, tunnels=tunnels, directed=directed)
    cur, gol = reduce_slack(current), reduce_slack(goal)
    expected = plan_route(cur, gol, tunnels=tunnels, directed=directed, reduce_slack=False)
    assert plan == expected and plan.current == cur
    assert edit_distance(current, goal, tunnels=tunnels, directed=directed) == plan.cost
    check_plan(plan)


@pytest.mark.parametrize("where", ["current", "goal"])
@pytest.mark.parametrize("slack", [True, False])
def test_kernel_screen_reports_unknown_vertices(where, slack):
    sequences = {"current": list(range(-1, 30)), "goal": list(range(29, -2, -1))}
    sequences[where][7] = 30  # the graph has cells 0..29
    graph = FakeSpatialGraph(30)
    message = rf"{where}\[7\] = 30 is not a vertex of the graph; valid vertices: -1 \(outside\)"
    with pytest.raises(RoutingError, match=message):
        plan_route(sequences["current"], sequences["goal"], graph=graph, reduce_slack=slack)
    with pytest.raises(RoutingError, match=message):
        edit_distance(sequences["current"], sequences["goal"], graph=graph, reduce_slack=slack)
    sequences[where][7] = 29 if where == "current" else 1
    plan = plan_route(sequences["current"], sequences["goal"], graph=graph, reduce_slack=slack)
    check_plan(plan)


@profile(200)
@given(long_sequence, long_sequence, tunnel_set, st.booleans())
def test_lazy_records_equal_the_eager_plan(current, goal, tunnels, directed):
    lazy = plan_route(current, goal, tunnels=tunnels, directed=directed, reduce_slack=False)
    probe = plan_route(current, goal, tunnels=tunnels, directed=directed, reduce_slack=False)
    # one record at a time, before and after the others are built
    singles = [probe.action(k) for k in range(len(lazy.alignment))]
    rows = lazy.alignment.tolist()
    eager = EditPlan(
        lazy.cost, lazy.reversed, lazy.current, lazy.goal, lazy.actions, directed, lazy.tunnels
    )
    assert singles == list(lazy.actions) == list(eager.actions)
    assert probe.action(-1) == lazy.actions[-1]
    assert eager.alignment.tolist() == rows
    assert [(dp.OPS[op], i, j, c) for op, i, j, c in rows] == [
        (a.op, -1 if a.i is None else a.i, -1 if a.j is None else a.j, a.cost)
        for a in eager.actions
    ]
    assert lazy == eager and hash(lazy) == hash(eager) and repr(lazy) == repr(eager)
    assert pickle.loads(pickle.dumps(lazy)) == lazy and copy.copy(lazy) == lazy


def test_alignment_is_read_only_and_the_plan_frozen():
    plan = plan_route(list(range(-1, 30)), list(range(29, -2, -1)))
    with pytest.raises(ValueError):
        plan.alignment[0, 0] = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.goal = ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        del plan.cost
    with pytest.raises(IndexError):
        plan.action(len(plan.alignment))
    assert plan.reversed and plan.cost == 0 and plan.edits == ()
    rows = plan.alignment.copy()
    rebuilt = EditPlan.from_alignment(
        plan.cost, plan.reversed, plan.current, plan.goal, rows, plan.directed, plan.tunnels
    )
    rows[0, 0] = 3  # the plan took a copy
    assert rebuilt == plan
    with pytest.raises(RoutingError, match=r"\(K, 4\) integer rows"):
        EditPlan.from_alignment(0, False, (), (), np.zeros((2, 3)))
    with pytest.raises(RoutingError, match=r"\(K, 4\) integer rows"):
        EditPlan.from_alignment(0, False, (), (), [["a", 1, 2, 3]])


@pytest.mark.parametrize("keep_bytes", [dp.SCRATCH_KEEP_BYTES, 0])
def test_plans_made_in_threads_equal_plans_made_one_at_a_time(monkeypatch, keep_bytes):
    # the compiled kernels release the GIL and work in a scratch buffer that each thread keeps
    # for its next plan (or, above the size kept, one of the plan's own)
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(3)
    cases = []
    for _ in range(40):
        n, m = rng.integers(8, 160, size=2)
        tunnels = frozenset(rng.choice(9, size=rng.integers(0, 3), replace=False).tolist())
        cases.append(
            (rng.integers(-1, 9, size=n).tolist(), rng.integers(-1, 9, size=m).tolist(), tunnels)
        )

    def plan(case):
        return plan_route(case[0], case[1], tunnels=case[2], reduce_slack=False)

    expected = [python_plan(a, b, t, False) for a, b, t in cases]
    monkeypatch.setattr(dp, "SCRATCH_KEEP_BYTES", keep_bytes)
    with ThreadPoolExecutor(4) as pool:
        for _ in range(3):
            got = [(p.cost, p.reversed, list(map(tuple, p.actions))) for p in pool.map(plan, cases)]
            assert got == [(c, r, [tuple(s) for s in steps]) for c, r, steps in expected]


def test_kernel_scratch_is_aligned_for_words_and_kept_only_when_small():
    small = dp._scratch(100)
    assert small.dtype == np.uint8 and small.shape[0] >= 100 and small.ctypes.data % 8 == 0
    assert dp._scratch(50) is small  # the thread's kept buffer
    big = dp._scratch(dp.SCRATCH_KEEP_BYTES + 3)
    assert big.shape[0] == dp.SCRATCH_KEEP_BYTES + 3 and big.ctypes.data % 8 == 0
    assert dp._scratch(100) is small  # a large plan's buffer is its own
