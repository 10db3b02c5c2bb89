"""Ground rooms (polyroute.ground_rooms): a stretch on the ground becomes the first shortest walk
of its homotopy class, checked against a brute force on grids and on every bundled graph."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_sequences import _closed_walk

from polyroute.cables import random_walk
from polyroute.ground_rooms import ground_cells, rooms_of
from polyroute.locate import locator_for
from polyroute.scene import available_scenes
from polyroute.sequences import reduce_slack, reduce_slack_with_origin

from conftest import taken

SCENES = available_scenes()
SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


# --- a grid of square cells round one hole: homotopy is the winding number round it ------------


def grid(size: int, hole: tuple[int, int]) -> tuple[nx.Graph, dict[int, tuple[int, int]], list]:
    """Cells of a ``size`` x ``size`` grid but the ``hole``, sharing sides; the junctions are
    the four cells round each grid point that has all four (the hole's corners have three)."""
    where = {r * size + c: (r, c) for r in range(size) for c in range(size) if (r, c) != hole}
    cell = {rc: k for k, rc in where.items()}
    adjacency = nx.Graph()
    adjacency.add_nodes_from(where)
    for k, (r, c) in where.items():
        for rc in ((r + 1, c), (r, c + 1)):
            if rc in cell:
                adjacency.add_edge(k, cell[rc])
    junctions = []
    for r in range(size - 1):
        for c in range(size - 1):
            four = [(r, c), (r + 1, c), (r, c + 1), (r + 1, c + 1)]
            if all(rc in cell for rc in four):
                junctions.append(tuple(sorted(cell[rc] for rc in four)))
    return adjacency, where, junctions


def winding(loop: list[int], where: dict[int, tuple[int, int]], hole: tuple[int, int]) -> int:
    """Turns of the closed polyline through the cells' centres round the hole's centre."""
    angles = [math.atan2(where[k][0] - hole[0], where[k][1] - hole[1]) for k in loop]
    total = 0.0
    for a, b in zip(angles, angles[1:], strict=False):
        total += (b - a + math.pi) % (2 * math.pi) - math.pi
    return round(total / (2 * math.pi))


def brute_force(walk: list[int], adjacency: nx.Graph, where, hole) -> tuple[int, ...]:
    """Every walk with the same ends, by length, no step straight back (a shortest walk has
    none); the first of the shortest whose loop with ``walk`` winds zero times, over both
    directions."""
    a, b = walk[0], walk[-1]
    closing = walk[::-1]

    def walks(length: int):
        stack = [[a]]
        while stack:
            w = stack.pop()
            if len(w) == length + 1:
                if w[-1] == b:
                    yield w
                continue
            for v in adjacency.neighbors(w[-1]):
                if len(w) < 2 or v != w[-2]:
                    stack.append([*w, v])

    for length in range(len(walk)):
        same = [tuple(w) for w in walks(length) if winding(w + closing[1:], where, hole) == 0]
        if same:
            first = min(same + [w[::-1] for w in same])
            return first if first[0] == a else first[::-1]
    raise AssertionError("the walk itself has its class")


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    size=st.integers(3, 5),
    hole=st.tuples(st.integers(1, 3), st.integers(1, 3)),
    seed=st.integers(0, 10_000),
    steps=st.integers(1, 7),
)
def test_a_room_stretch_is_the_first_shortest_walk_winding_the_same_way(size, hole, seed, steps):
    hole = (min(hole[0], size - 2), min(hole[1], size - 2))
    adjacency, where, junctions = grid(size, hole)
    cells = set(where)
    rooms = rooms_of(adjacency, cells, junctions)
    assert rooms.free == (True,)  # one hole: the group is the integers
    rng = np.random.default_rng(seed)
    walk = [int(rng.choice(sorted(cells)))]
    for _ in range(steps):
        walk.append(int(rng.choice(sorted(adjacency.neighbors(walk[-1])))))
    rewritten, origin = rooms.canonical(walk, list(range(len(walk))))
    assert tuple(rewritten) == brute_force(walk, adjacency, where, hole)
    assert origin[0] == 0 and all(x < y for x, y in zip(origin, origin[1:], strict=False))
    backward, _ = rooms.canonical(walk[::-1], list(range(len(walk))))
    assert backward == rewritten[::-1]


def test_a_stretch_keeps_its_ends_and_its_side_of_the_hole():
    # a 4 x 4 grid round (1, 1); cells 0 and 3 are not ground (a fixture below them)
    adjacency, where, junctions = grid(4, (1, 1))
    rooms = rooms_of(adjacency, set(where) - {0, 3}, junctions)
    south = [0, 4, 8, 12, 13, 14, 10, 6, 2, 3]  # down the west side, round to the east
    assert rooms.canonical(south, list(range(10)))[0] == [0, 4, 8, 9, 10, 6, 2, 3]
    north = [0, 1, 2, 3]
    assert rooms.canonical(north, list(range(4)))[0] == north
    # a walk from 1 round the hole to 4 stays (the short way passes cell 0, outside the room);
    # one that winds back contracts to its first cell
    around = [0, 1, 2, 6, 10, 9, 8, 4, 0]
    assert rooms.canonical(around, list(range(9)))[0] == around
    there_and_back = [0, 1, 2, 6, 2, 1, 0]
    assert rooms.canonical(there_and_back, list(range(7))) == ([0, 1, 0], [0, 1, 6])
    assert reduce_slack(there_and_back) == (0,)


# --- every bundled graph ------------------------------------------------------------------------


def _graph(corpus, name):
    loaded = taken(corpus, name)
    return None if loaded is None else loaded.graph


def _contractible(graph, rooms, start: int, rng) -> list[int]:
    """A closed walk from ``start`` that contracts in its room: out along a random walk in the
    room, round one junction of room cells (or straight back), and back the same way."""
    room = rooms.room_of[start]
    cells = {c for c, r in rooms.room_of.items() if r == room}
    out = [start]
    for _ in range(int(rng.integers(0, 6))):
        options = sorted(v for v in graph.neighbors(out[-1]) if v in cells)
        if not options:
            break  # a room of one cell
        out.append(int(rng.choice(options)))
    around = [j for j in graph.junctions.junctions if out[-1] in j and set(j) <= cells]
    if around:
        junction = set(around[int(rng.integers(len(around)))])
        ring = _closed_walk(graph, junction, out[-1], rng, steps=4)
    else:
        ring = [out[-1], int(rng.choice(sorted(graph.neighbors(out[-1])))), out[-1]]
    return out + ring[1:] + out[::-1][1:]


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(seed=st.integers(0, 100_000), steps=st.integers(1, 30))
def test_a_loop_that_contracts_in_a_room_is_removed(corpus, name, seed, steps):
    g = _graph(corpus, name)
    if g is None or not g.junctions.rooms:
        return  # refused (checked by taken()), or no junctions or no room
    rooms = g.junctions.rooms
    rng = np.random.default_rng(seed)
    walk = reduce_slack(random_walk(g, steps=steps, rng=rng, start=-1), g.junctions)
    in_room = [k for k, v in enumerate(walk) if v in rooms.room_of]
    if not in_room:
        return
    k = in_room[int(rng.integers(len(in_room)))]
    loop = _contractible(g, rooms, walk[k], rng)
    near = {c for j in g.junctions.junctions if any(v in j for v in walk[:k]) for c in j}
    if (set(loop) - {walk[k]}) & (set(walk) | near):
        return  # the junction rule may reach from the loop into the walk before it
    longer = [*walk[:k], *loop, *walk[k + 1 :]]
    reduced, first = reduce_slack_with_origin(longer, g.junctions)
    assert reduced == walk
    assert first[0] == 0 and all(a < b for a, b in zip(first, first[1:], strict=False))


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(seed=st.integers(0, 100_000), steps=st.integers(0, 40))
def test_the_rewrite_is_a_walk_with_the_same_ends_and_is_kept(corpus, name, seed, steps):
    g = _graph(corpus, name)
    if g is None or not g.junctions.rooms:
        return
    rng = np.random.default_rng(seed)
    walk = random_walk(g, steps=steps, rng=rng, start=int(rng.integers(-1, g.n_cells)))
    reduced = reduce_slack(walk, g.junctions)
    assert g.is_walk(reduced) and reduced[0] == walk[0] and reduced[-1] == walk[-1]
    assert reduce_slack(reduced, g.junctions) == reduced
    again, _ = g.junctions.rooms.canonical(list(reduced), list(range(len(reduced))))
    assert tuple(again) == reduced


@pytest.mark.parametrize("name", SCENES)
def test_ground_cells_have_no_fixture_straight_below(corpus, name):
    # sampled: points of ground cells, dropped straight down, meet no fixture piece
    g = _graph(corpus, name)
    if g is None:
        return
    ground = ground_cells(g)
    up = g.T_world_board[:3, 2]
    rng = np.random.default_rng(0)
    drops = np.linspace(0.0, 0.2, 81)
    for c, cell in enumerate(g.cells):
        points = rng.dirichlet(np.ones(len(cell.vertices_m)), size=60) @ cell.vertices_m
        below = (points[:, None, :] - drops[None, 1:, None] * up).reshape(-1, 3)
        deep = max(-piece.signed_distance_bound(below).min() for _, piece in g.fixture_pieces)
        if c in ground:
            assert deep <= 1e-4 + 1e-9, f"cell {c} is ground with a fixture {deep} m below"


def test_the_space_under_the_racks_shelf_is_one_room(loaded_scenes):
    loaded = loaded_scenes["rack"]
    g = loaded.graph
    shelf = loaded.scene.fixture("shelf").mesh_board.bounds
    x = np.linspace(shelf[0, 0] + 0.015, shelf[1, 0] - 0.015, 8)
    y = np.linspace(shelf[0, 1] + 0.015, shelf[1, 1] - 0.015, 6)
    under = np.array([(a, b, 0.01) for a in x for b in y])  # the board frame is the world's
    cells = set(locator_for(g).locate(under).tolist())
    rooms = g.junctions.rooms
    assert {rooms.room_of.get(c) for c in cells} == {rooms.room_of[min(cells)]}


# --- a short post under a shelf: its sides stay apart, a swerve beside it goes -----------------


def test_under_a_shelf_the_sides_of_a_short_post_stay_apart(tmp_path, cache_dir):
    from scenes3d import SHORT_POST_HEIGHT_M, write_shelf_over_a_post

    from polyroute.decomposition import decompose
    from polyroute.encoding import encode
    from polyroute.graph import build_graph
    from polyroute.scene import load_scene

    scene = load_scene(write_shelf_over_a_post(tmp_path / "shelf"))
    g = build_graph(decompose(scene, backend="layered", cache_dir=cache_dir), scene)
    rooms = g.junctions.rooms
    assert rooms, "the space under the shelf is a room"
    z = scene.cable_radius_m

    def cable(*xy: tuple[float, float]) -> tuple[int, ...]:
        return encode(np.array([(x, y, z) for x, y in xy]), g).vertices

    west, east = (-0.075, 0.0), (0.075, 0.0)
    south = cable(west, (-0.02, -0.015), (0.02, -0.015), east)
    swerve = cable(west, (-0.03, -0.02), (-0.01, -0.012), (0.015, -0.024), (0.03, -0.01), east)
    north = cable(west, (-0.02, 0.015), (0.02, 0.015), east)
    assert south == swerve, "a swerve on the same side is the same routing"
    assert south != north, "the two sides of the short post must differ"
    # no cell over the short post is ground, so no loop contracts over its top
    over = np.array([[0.0, 0.0, SHORT_POST_HEIGHT_M + 0.005]])
    assert int(locator_for(g).locate(over)[0]) not in ground_cells(g)


def test_common_depth_is_the_largest_ball_in_both_cells():
    from itertools import product

    from polyroute.decomposition.base import ConvexCell

    def box(lo, hi):
        return ConvexCell.from_points(np.array(list(product(*zip(lo, hi, strict=True)))))

    a = box((0, 0, 0), (1, 1, 1))
    assert a.common_depth_m(box((0.8, 0, 0), (2, 1, 1))) == pytest.approx(0.1)
    assert a.common_depth_m(box((0.2, 0.3, 0.1), (0.9, 0.6, 0.9))) == pytest.approx(0.15)
    assert a.common_depth_m(box((2, 0, 0), (3, 1, 1))) < 0
