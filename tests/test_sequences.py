"""Slack reduction with junctions (docs/encoding.md): rule, its properties, the junctions."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from polyroute.cables import cable_through_walk, cell_point, random_walk
from polyroute.encoding import EncodeOptions, encode
from polyroute.errors import EncodingError
from polyroute.ground_rooms import NO_ROOMS
from polyroute.junctions import FREE_MARGIN_M, OVERLAP_DEPTH_M
from polyroute.moves import candidate_moves
from polyroute.routing import plan_route
from polyroute.scene import available_scenes
from polyroute.sequences import (
    JunctionTable,
    collapse_repeats,
    reduce_slack,
    reduce_slack_with_origin,
)
from polyroute.tolerances import TOL

from conftest import taken

SCENES = available_scenes()
SETTINGS = settings(
    max_examples=80,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


def table(junctions, edges) -> JunctionTable:
    return JunctionTable(
        tuple(tuple(sorted(j)) for j in junctions),
        edges=frozenset((min(e), max(e)) for e in edges),
    )


#: three cells round an edge (each pair shares a face), and four round an edge (a ring)
TRIANGLE = table([(24, 28, 32)], [(24, 28), (24, 32), (28, 32)])
RING = table([(1, 2, 3, 4)], [(1, 2), (2, 4), (4, 3), (3, 1)])
FAR = table([(100, 101, 102)], [(100, 101)])


# --- an independent reference: the rule applied literally to the whole word -------------------


def reference(sequence, junctions: list[frozenset[int]], has_edge, rooms=None) -> tuple[int, ...]:
    """Quadratic search of the stretch that ends first (then starts first), per pass; with
    ``rooms``, their rewrite after the passes (tested against a brute force in
    tests/test_ground_rooms.py), in rounds until one changes nothing."""
    word = list(collapse_repeats(sequence))
    while True:
        before = word
        for detours in (False, True) if junctions else (False,):
            while (found := _first_reducible(word, junctions, has_edge, detours)) is not None:
                start, end, loop = found
                word = word[: start + 1] + (word[end + 1 :] if loop else word[end:])
        if rooms:
            word = rooms.canonical(word, list(range(len(word))))[0]
        if not rooms or word == before:
            return tuple(word)


def _first_reducible(word, junctions, has_edge, detours):
    for end in range(2, len(word)):
        for start in range(end - 1):
            cells = set(word[start : end + 1])
            if len(cells) > 2 and not any(cells <= j for j in junctions):
                continue
            if word[start] == word[end]:
                return start, end, True
            if detours and has_edge(word[start], word[end]):
                return start, end, False
    return None


def palindromes_only(sequence) -> tuple[int, ...]:
    """``x y x -> x`` by a stack (the rule before junctions)."""
    stack: list[int] = []
    for v in collapse_repeats(sequence):
        if len(stack) >= 2 and stack[-2] == v:
            stack.pop()
        elif not stack or stack[-1] != v:
            stack.append(v)
    return tuple(stack)


# --- the rule on small examples -----------------------------------------------------------------


def test_the_issues_u_turn_round_an_edge_of_three_cells_is_slack():
    assert reduce_slack([5, 24, 32, 28, 24, 6], TRIANGLE) == (5, 24, 6)
    assert reduce_slack([5, 24, 32, 28, 24, 6]) == (5, 24, 32, 28, 24, 6)  # no junctions


def test_a_loop_is_removed_whichever_way_round_the_cable_enters_it():
    # the cable comes from 28, then loops round the edge back into 24, either way round
    assert reduce_slack([28, 24, 32, 28, 24, 6], TRIANGLE) == (28, 24, 6)
    assert reduce_slack([28, 24, 28, 32, 24, 6], TRIANGLE) == (28, 24, 6)  # needs the detour
    assert reduce_slack([28, 32, 24], TRIANGLE) == (28, 24)  # the detour alone


def test_loops_only_are_order_dependent_which_detours_settle():
    # x m y x y: removing the loop x m y x gives x y, removing y x y gives x m y; both are
    # the loop rule's normal forms, the detour rule makes them one
    assert reduce_slack([24, 32, 28, 24, 28], TRIANGLE) == (24, 28)
    assert reduce_slack([24, 32, 28], TRIANGLE) == (24, 28)


def test_round_a_ring_of_four_a_full_loop_goes_and_either_half_stays():
    assert reduce_slack([1, 2, 4, 3, 1], RING) == (1,)
    assert reduce_slack([1, 2, 4, 3], RING) == (1, 3)  # 1 and 3 share a face
    assert reduce_slack([1, 2, 4], RING) == (1, 2, 4)
    assert reduce_slack([1, 3, 4], RING) == (1, 3, 4)
    # the documented limit: a loop added where the cable is half round can switch halves
    assert reduce_slack([1, 2, 4, 2, 1, 3, 4, 9], RING) == (1, 3, 4, 9)


def test_cells_of_two_junctions_do_not_make_one():
    edges = [(1, 2), (2, 3), (1, 3), (3, 4), (4, 5), (3, 5), (4, 1)]
    two = table([(1, 2, 3), (3, 4, 5)], edges)
    assert reduce_slack([1, 3, 4, 1], two) == (1, 3, 4, 1)  # may enclose what lies between
    assert reduce_slack([1, 2, 3, 4, 5, 3, 1], two) == (1,)  # a loop in each, one in the other


def test_origins_follow_the_kept_elements():
    reduced, first = reduce_slack_with_origin([28, 28, 24, 28, 32, 24, 6], TRIANGLE)
    assert reduced == (28, 24, 6)
    assert first == (0, 4, 5)  # 28 keeps the loop, 24 starts where the detour met it


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.lists(st.integers(-1, 5), max_size=16))
def test_without_junctions_the_rule_is_x_y_x_to_x(sequence):
    expected = palindromes_only(sequence)
    assert reduce_slack(sequence) == expected
    assert reduce_slack(sequence, JunctionTable()) == expected
    assert reduce_slack(sequence, FAR) == expected  # the general pass, no junction in reach
    assert reduce_slack(sequence, RING) == reference(sequence, [frozenset({1, 2, 3, 4})], _ring)


def _ring(u: int, v: int) -> bool:
    return RING.adjacent(u, v)


# --- properties on random walks of every bundled graph ------------------------------------------


def _graph(corpus, name):
    """The scene's graph, or ``None`` once the backend's refusal of it is checked."""
    loaded = taken(corpus, name)
    return None if loaded is None else loaded.graph


def _sets(graph) -> list[frozenset[int]]:
    return [frozenset(j) for j in graph.junctions.junctions]


def _reduced_walk(graph, rng, steps) -> tuple[int, ...]:
    start = int(rng.integers(-1, graph.n_cells))
    return reduce_slack(random_walk(graph, steps=steps, rng=rng, start=start), graph.junctions)


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(seed=st.integers(0, 100_000), steps=st.integers(0, 40))
def test_the_reduction_is_the_rule(corpus, name, seed, steps):
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(seed)
    walk = random_walk(g, steps=steps, rng=rng, start=int(rng.integers(-1, g.n_cells)))
    loops = _with_loops(g, walk, rng)
    for sequence in (walk, loops):
        reduced, first = reduce_slack_with_origin(sequence, g.junctions)
        collapsed = collapse_repeats(sequence)
        assert reduced == reference(sequence, _sets(g), g.has_edge, g.junctions.rooms)
        assert g.is_walk(reduced) and reduced[0] == collapsed[0] and reduced[-1] == collapsed[-1]
        assert first[0] == 0 and all(a < b for a, b in zip(first, first[1:], strict=False))
        rooms = g.junctions.rooms or NO_ROOMS  # a rewritten stretch takes the run's origins
        kept = [(k, v) for k, v in zip(first, reduced, strict=True) if v not in rooms.room_of]
        assert all(collapsed[k] == v for k, v in kept)
        assert _first_reducible(list(reduced), _sets(g), g.has_edge, True) is None
        assert reduce_slack(reduced, g.junctions) == reduced


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(seed=st.integers(0, 100_000), steps=st.integers(0, 25))
def test_a_prefix_known_reduced_gives_the_same_result(corpus, name, seed, steps):
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(seed)
    prefix = _reduced_walk(g, rng, steps)
    rest = random_walk(g, steps=int(rng.integers(0, 25)), rng=rng, start=prefix[-1])[1:]
    sequence = [*prefix, *rest]
    expected = reduce_slack(sequence, g.junctions)
    assert reduce_slack(sequence, g.junctions, reduced_prefix=len(prefix)) == expected


def _with_loops(graph, walk, rng) -> list[int]:
    """``walk`` with a closed walk inside a junction added after some of its elements."""
    out: list[int] = []
    for v in walk:
        out.append(v)
        around = [j for j in graph.junctions.junctions if v in j]
        if around and rng.random() < 0.3:
            j = around[int(rng.integers(len(around)))]
            out.extend(_closed_walk(graph, set(j), v, rng)[1:])
    return out


def _closed_walk(graph, cells: set[int], start: int, rng, steps: int = 6) -> list[int]:
    """A random walk inside ``cells`` from ``start`` and the shortest way back to it."""
    sub = graph.graph.subgraph(cells)
    walk = [start]
    for _ in range(int(rng.integers(1, steps + 1))):
        options = sorted(sub.neighbors(walk[-1]))
        if not options:
            break
        walk.append(int(rng.choice(options)))
    return walk + nx.shortest_path(sub, walk[-1], start)[1:]


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(seed=st.integers(0, 100_000), steps=st.integers(0, 30))
def test_an_added_loop_inside_a_junction_is_removed(corpus, name, seed, steps):
    # a reduced configuration with a loop added at element k, inside one junction and through
    # no cell of elements 0..k-1, reduces to itself (docs/encoding.md proves it)
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(seed)
    walk = _reduced_walk(g, rng, steps)
    k = int(rng.integers(len(walk)))
    around = [j for j in g.junctions.junctions if walk[k] in j]
    if not around:
        return
    cells = set(around[int(rng.integers(len(around)))]) - set(walk[:k]) | {walk[k]}
    loop = _closed_walk(g, cells, walk[k], rng)
    assert reduce_slack([*walk[: k + 1], *loop[1:], *walk[k + 1 :]], g.junctions) == walk


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(seed=st.integers(0, 100_000), steps=st.integers(1, 30))
def test_an_added_detour_inside_a_junction_is_removed(corpus, name, seed, steps):
    # a step x -> y of a reduced configuration, made a detour x ... y inside a junction of both
    # through cells the configuration does not pass and that share no junction with the
    # element before x, reduces back
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(seed)
    walk = _reduced_walk(g, rng, steps)
    if len(walk) < 2:
        return
    k = int(rng.integers(len(walk) - 1))
    x, y = walk[k], walk[k + 1]
    around = [j for j in g.junctions.junctions if x in j and y in j]
    if not around:
        return
    before = {c for j in g.junctions.junctions if k and walk[k - 1] in j for c in j}
    cells = set(around[int(rng.integers(len(around)))]) - set(walk) - before
    sub = g.graph.subgraph(cells | {x, y})
    middle = [c for c in cells if sub.has_edge(x, c)]
    if not middle:
        return
    first = middle[int(rng.integers(len(middle)))]
    inner = g.graph.subgraph(cells | {y})
    if not nx.has_path(inner, first, y):
        return
    detour = nx.shortest_path(inner, first, y)[:-1]
    assert reduce_slack([*walk[: k + 1], *detour, *walk[k + 1 :]], g.junctions) == walk


# --- the junctions -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENES)
def test_junction_points_are_free_and_shared_by_fixture_free_cells(corpus, name):
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    table = g.junctions
    assert len(table.junctions) == len(table.points_m)
    sets = _sets(g)
    rng = np.random.default_rng(0)
    for cells, point in zip(table.junctions, table.points_m, strict=True):
        p = np.array(point)[None]
        assert len(cells) >= 3 and -1 not in cells and list(cells) == sorted(cells)
        assert g.fixture_distance_m(p)[0] > FREE_MARGIN_M
        reach_m = max(g.cells[c].signed_distance_bound(p)[0] for c in cells)
        assert reach_m <= 1e-6 or (  # or the cells meet across a thin gap, far from fixtures
            reach_m <= TOL.gap_m and g.fixture_distance_m(p)[0] > TOL.gap_m + FREE_MARGIN_M
        )
        assert not any(frozenset(cells) < other for other in sets)
        for c in cells:  # no fixture inside the cell (sampled)
            cell = g.cells[c]
            w = rng.dirichlet(np.ones(len(cell.vertices_m)), size=200)
            inside = w @ cell.vertices_m
            for _, piece in g.fixture_pieces:
                # (mesh backends overlap slanted fixture faces by microns: not fixture material)
                assert (piece.signed_distance_bound(inside) > -OVERLAP_DEPTH_M).all()
    assert table.edges == {
        (u, v) for j in table.junctions for u in j for v in j if u < v and g.has_edge(u, v)
    }


def test_cells_holding_fixture_wedges_join_no_junction(loaded_scenes):
    # corners cells meet at their corners, on the fixtures; above a fixture lower than the work
    # volume those corners are free, but a loop there round the cells may enclose the fixture
    g = loaded_scenes["nist_board"].graph
    assert g.cells_hold_fixtures and not g.junctions


# --- cables ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENES)
def test_a_cable_encodes_as_its_walk_reduced(corpus, name):
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(5)
    for _ in range(10):
        walk = random_walk(g, steps=int(rng.integers(1, 25)), rng=rng, start=-1)
        cable = cable_through_walk(g, walk)
        config = encode(cable, g)
        # (a straight piece of the cable may cut across a corner of another cell)
        assert config.vertices == reduce_slack(config.unreduced, g.junctions)
        assert g.is_walk(config.vertices)
        assert encode(cable, g, options=_NO_SLACK).vertices == config.unreduced
        if config.unreduced == collapse_repeats(walk):
            assert config.vertices == reduce_slack(walk, g.junctions)


_NO_SLACK = EncodeOptions(reduce_slack=False)


def _loop_round(graph, point_m, start_m, rng, radius_m):
    """A closed polyline from ``start_m`` once round a circle about ``point_m`` and back."""
    u = (start_m - point_m) / np.linalg.norm(start_m - point_m)
    v = np.cross(u, rng.normal(size=3))
    v /= np.linalg.norm(v)
    t = np.linspace(0.0, 2 * np.pi, 65)
    circle = point_m + radius_m * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
    return np.vstack([start_m, circle, start_m])


def _room_m(graph, cells, point_m) -> float:
    """How far ``point_m`` is from the fixtures and from every cell not in ``cells``."""
    others = [c for k, c in enumerate(graph.cells) if k not in cells]
    cell_gap = min(float(c.signed_distance_bound(point_m[None])[0]) for c in others)
    return min(float(graph.fixture_distance_m(point_m[None])[0]), cell_gap)


@pytest.mark.parametrize("name", SCENES)
def test_a_cable_with_a_small_loop_round_a_free_junction_point_encodes_the_same(corpus, name):
    # a reduced random configuration as a cable; at its element k, a loop round the point of a
    # junction of that cell, small enough to stay in the junction's cells and out of the
    # fixtures, through none of the cells before element k
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    table = g.junctions
    if not table:  # only where every cell near a free point holds fixture material
        assert g.cells_hold_fixtures
        return
    checked = 0
    for seed in range(150):
        if checked == 10:
            break
        rng = np.random.default_rng(seed)
        walk = _reduced_walk(g, rng, int(rng.integers(2, 20)))
        k = int(rng.integers(len(walk)))
        around = [i for i, j in enumerate(table.junctions) if walk[k] in j]
        if walk[k] < 0 or not around:
            continue
        i = around[int(rng.integers(len(around)))]
        cells, point = set(table.junctions[i]), np.array(table.points_m[i])
        if (cells - {walk[k]}) & set(walk[:k]):
            continue
        start = cell_point(g, walk[k], height_m=0.003)
        radius = min(0.5 * _room_m(g, cells, point), 0.004, 0.5 * np.linalg.norm(start - point))
        if radius < 0.001:
            continue
        loop = _loop_round(g, point, start, rng, radius)
        options = EncodeOptions(spacing_m=radius / 6)
        try:
            alone = encode(loop, g, options=options)
        except EncodingError:
            continue  # the circle leaves the work volume or dips into the board
        if not set(alone.unreduced) <= cells or alone.unreduced[0] != walk[k]:
            continue
        head = cable_through_walk(g, walk[: k + 1]) if k else start[None]
        tail = cable_through_walk(g, walk[k:])[1:]
        try:
            plain = encode(np.vstack([head, tail]), g, options=options).vertices
        except EncodingError:
            continue  # laid at one height, the cable cuts through a leaning loop
        if plain != walk:
            continue  # a straight piece of the cable cut across another cell
        looped = encode(np.vstack([head, loop[1:], tail]), g, options=options)
        assert looped.vertices == walk
        checked += len(alone.unreduced) > 1
    assert checked >= 3


@pytest.mark.parametrize("name", SCENES)
def test_the_two_sides_of_every_post_differ_and_a_loop_round_it_stays(corpus, name):
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    for fixture, piece in g.fixture_pieces:
        if not fixture.startswith("post"):
            continue
        lo, hi = piece.bounds_m
        centre, half = (lo + hi) / 2, (hi - lo)[0] / 2 + 0.012
        h = 0.003
        pass_left = np.array([[centre[0], centre[1] - 0.03, h], [centre[0] - half, centre[1], h]])
        pass_right = pass_left * [[1, 1, 1], [-1, 1, 1]] + [[0, 0, 0], [2 * centre[0], 0, 0]]
        end = np.array([[centre[0], centre[1] + 0.03, h]])
        left = encode(np.vstack([pass_left, end]), g)
        right = encode(np.vstack([pass_right, end]), g)
        assert left.vertices[0] == right.vertices[0] and left.vertices[-1] == right.vertices[-1]
        assert left.vertices != right.vertices, fixture
        t = np.linspace(-np.pi / 2, 1.5 * np.pi, 97)
        ring = centre[:2] + half * np.column_stack([np.cos(t), np.sin(t)])
        start = pass_left[:1]
        round_post = np.vstack([start, np.column_stack([ring, np.full(len(t), h)]), start])
        assert len(encode(round_post, g).vertices) > 1, fixture


@pytest.mark.parametrize("name", SCENES)
def test_plans_and_moves_reduce_with_the_junctions(corpus, name):
    g = _graph(corpus, name)
    if g is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(2)
    for _ in range(6):
        walks = [random_walk(g, steps=int(rng.integers(3, 20)), rng=rng, start=-1) for _ in "ab"]
        plan = plan_route(*walks, graph=g)
        assert plan.current == reduce_slack(walks[0], g.junctions)
        assert plan.goal in {reduce_slack(walks[1], g.junctions)[::s] for s in (1, -1)}
        for move in candidate_moves(plan, g)[:8]:
            for step in move.steps:
                assert g.is_walk(step.result)
                assert reduce_slack(step.result, g.junctions) == step.result
                if -1 not in step.result[1:-1]:  # laid along the prediction, it encodes so
                    try:
                        laid = encode(cable_through_walk(g, step.result), g)
                    except EncodingError as exc:
                        # the drawing lays the cable at a fixed height over each cell's floor,
                        # which can cut a leaning fixture (the rack's loops): its limit, not
                        # the step's
                        assert "passes through fixture" in str(exc) and name == "rack", exc
                        continue
                    if laid.unreduced == step.result:  # (unless it cuts across another cell)
                        assert laid.vertices == step.result
