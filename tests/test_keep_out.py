"""Outside places and a robot base's keep-out disk (``SpatialGraph.outside_point(keep_out=)``)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from polyroute.graph import KeepOut, SpatialGraph
from polyroute.manipulation import manipulation_plan
from polyroute.routing import plan_route
from polyroute.sequences import OUTSIDE
from polyroute.sim import make_simulator
from polyroute.sim.scenarios import random_cable
from polyroute.transforms import inverse, pose_matrix, transform_points


def _box_graph(lo: np.ndarray, hi: np.ndarray, T_world_board: np.ndarray) -> SpatialGraph:
    """A graph with no cells: only its work volume and board pose matter to ``outside_point``."""
    graph = nx.Graph()
    graph.add_node(OUTSIDE)
    return SpatialGraph(
        cells=(),
        graph=graph,
        portals={},
        tunnel_vertices=frozenset(),
        T_world_board=T_world_board,
        work_bounds_board=np.array([lo, hi], dtype=float),
    )


def _on_a_wall_line(p_board: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """``p_board`` lies on one of the four lines 2% of the volume beyond a side wall, beside it."""
    margin = 0.02 * float(max(hi[0] - lo[0], hi[1] - lo[1]))
    for axis, value in ((0, lo[0] - margin), (0, hi[0] + margin), (1, lo[1] - margin),
                        (1, hi[1] + margin)):  # fmt: skip
        along = 1 - axis
        if (
            abs(p_board[axis] - value) < 1e-9
            and lo[along] - 1e-9 <= p_board[along] <= hi[along] + 1e-9
        ):
            return True
    return False


_size = st.floats(0.1, 0.6)
_unit = st.floats(0.0, 1.0)


@settings(max_examples=300, deadline=None)
@given(
    size=st.tuples(_size, _size, st.floats(0.02, 0.2)),
    board=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-np.pi, np.pi)),
    base=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)),
    radius_m=st.floats(0.02, 0.4),
    near=st.tuples(_unit, _unit, _unit),
)
def test_outside_point_respects_the_keep_out(size, board, base, radius_m, near) -> None:
    """Random work volumes, board poses and base positions: the place is beside a wall, out of
    the disk whenever some point beside a wall is, and where it was when it already was out."""
    hi = np.array(size) / np.array([2.0, 2.0, 1.0])
    lo = np.array([-hi[0], -hi[1], 0.0])
    T_world_board = pose_matrix((board[0], board[1], 0.0), (0.0, 0.0, board[2]))
    graph = _box_graph(lo, hi, T_world_board)
    near_board = lo + np.array(near) * (hi - lo)
    near_world = transform_points(T_world_board, near_board[None])[0]
    keep_out = KeepOut.around(np.array([base[0], base[1], 0.3]), radius_m, T_world_board)

    plain = graph.outside_point(near_world)
    placed = graph.outside_point(near_world, keep_out=keep_out)
    to_board = inverse(T_world_board)
    plain_b = transform_points(to_board, plain[None])[0]
    placed_b = transform_points(to_board, placed[None])[0]

    assert _on_a_wall_line(placed_b, lo, hi)
    assert abs(placed_b[2] - near_board[2]) < 1e-9
    if keep_out.distance_m(plain_b) >= radius_m:
        np.testing.assert_allclose(placed, plain, atol=1e-12)
    margin = 0.02 * float(max(hi[0] - lo[0], hi[1] - lo[1]))
    # the ends of the four wall lines (each runs along its wall, from one side wall to the other)
    corners = [(x, y) for x in (lo[0] - margin, hi[0] + margin) for y in (lo[1], hi[1])]
    corners += [(x, y) for x in (lo[0], hi[0]) for y in (lo[1] - margin, hi[1] + margin)]
    farthest = max(keep_out.distance_m(np.array(c)) for c in corners)
    if farthest > radius_m + 1e-6:  # some place beside the walls is out of the disk
        assert keep_out.distance_m(placed_b) >= radius_m - 1e-9


def test_keep_out_none_is_the_plain_outside_point() -> None:
    """No keep-out, no change: the nearest wall, ``near_m`` projected onto the line beyond it."""
    graph = _box_graph(np.array([-0.19, -0.19, 0.0]), np.array([0.19, 0.19, 0.07]), np.eye(4))
    p = graph.outside_point(np.array([0.0, -0.15, 0.003]))
    np.testing.assert_allclose(p, [0.0, -0.19 - 0.0076, 0.003], atol=1e-12)
    assert np.array_equal(p, graph.outside_point(np.array([0.0, -0.15, 0.003]), keep_out=None))


def test_a_front_place_slides_along_the_wall_away_from_the_base() -> None:
    """The bundled layout: base 0.30 m in front of the board centre, 0.15 m keep-out."""
    graph = _box_graph(np.array([-0.19, -0.19, 0.0]), np.array([0.19, 0.19, 0.07]), np.eye(4))
    keep_out = KeepOut.around(np.array([0.0, -0.30, 0.0]), 0.15, np.eye(4))
    for x, side in ((0.02, 1.0), (-0.05, -1.0)):
        p = graph.outside_point(np.array([x, -0.17, 0.003]), keep_out=keep_out)
        assert p[1] == -0.19 - 0.0076  # the same wall
        assert np.isclose(np.hypot(p[0], p[1] + 0.30), 0.15)  # just out of the disk
        assert np.sign(p[0]) == side  # away from the base axis, on the near point's side


def test_manipulation_outside_places_avoid_the_base(nist) -> None:
    """Kinematic plans of random pairs on nist_board: outside places in the base's disk are moved
    onto its edge (some were); a retry after a missed move keeps the plan's place."""
    scene, graph = nist.scene, nist.graph
    keep_out = KeepOut.around(scene.T_world_base[:3, 3], 0.15, scene.T_world_board)
    base = scene.T_world_base[:3, 3]
    rng = np.random.default_rng(16)
    slid = 0
    for _ in range(40):
        sim = make_simulator(scene, graph.fixture_pieces, engine="kinematic")
        a = random_cable(graph, sim, length_m=scene.cable_length_m, rng=rng)
        b = random_cable(graph, sim, length_m=scene.cable_length_m, rng=rng)
        edit = plan_route(a.configuration, b.configuration, graph=graph)
        plan = manipulation_plan(edit, graph, current_points=a.points_m, goal_points=b.points_m,
                                 simulator=sim, keep_out=keep_out)  # fmt: skip
        for step in plan.steps:
            if step.place.vertex == OUTSIDE:
                r = float(np.hypot(*(step.place.position_m[:2] - base[:2])))
                slid += bool(abs(r - 0.15) < 1e-9)
        if slid >= 2:
            break
    assert slid >= 2


@pytest.mark.slow  # about 6 s: the refused plan tries every grasp branch
def test_the_ur3_releases_a_front_place_once_it_is_kept_out(nist) -> None:
    """A place beside the front wall, straight in front of the base, is refused (the holding
    transfer leaves its IK branch); moved out of the UR3's keep-out disk it is planned."""
    pytest.importorskip("pinocchio")
    from robot_stubs import Plan, Point, Step

    from polyroute.robot import UR3, MotionPlanningError, plan_motions

    scene, dec = nist.scene, nist.decomposition
    robot = UR3(T_world_base=scene.T_world_base)
    keep_out = robot.keep_out(scene.T_world_board)
    near = transform_points(scene.T_world_board, np.array([[0.0, -0.17, 0.003]]))[0]
    pick = Point(np.array([-0.06, -0.10, 0.003]), np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0))
    plain = nist.graph.outside_point(near)
    kept = nist.graph.outside_point(near, keep_out=keep_out)
    base = scene.T_world_base[:3, 3]
    assert np.hypot(*(plain[:2] - base[:2])) < 0.11
    assert np.hypot(*(kept[:2] - base[:2])) >= 0.19 - 1e-9

    with pytest.raises(MotionPlanningError) as refused:
        plan_motions(robot, Plan((Step("s", pick, Point(plain)),)), scene,
                     fixture_pieces=dec.fixture_pieces)  # fmt: skip
    assert refused.value.waypoint == "carry"
    plan = plan_motions(robot, Plan((Step("s", pick, Point(kept)),)), scene,
                        fixture_pieces=dec.fixture_pieces)  # fmt: skip
    (motion,) = plan.steps
    np.testing.assert_allclose(motion.waypoints[-3].T_world_tcp[:2, 3], kept[:2], atol=1e-4)


@settings(max_examples=60, deadline=None)
@given(
    cell_index=st.integers(0, 10_000),
    offset=st.tuples(st.floats(-0.08, 0.08), st.floats(-0.08, 0.08)),
    radius_m=st.floats(0.02, 0.25),
)
def test_a_kept_out_place_keeps_the_cell_behind_it(nist, cell_index, offset, radius_m) -> None:
    """Against the definition: the place found is out of the disk with the same cell just inside
    the wall; ``None`` only when no point of the wall line (2 mm apart) out of the disk has it."""
    from polyroute.locate import locator_for
    from polyroute.moves.outside import INSIDE_M, WALL_STEP_M, kept_out_place

    graph = nist.graph
    border = sorted(v for v in graph.neighbors(OUTSIDE))
    cell = border[cell_index % len(border)]
    place = graph.outside_point(graph.portal(OUTSIDE, cell).centre_m)
    to_board = inverse(graph.T_world_board)
    p = transform_points(to_board, place[None])[0]
    keep_out = KeepOut((float(p[0] + offset[0]), float(p[1] + offset[1])), radius_m)
    lo, hi = graph.work_bounds_board

    def behind(points_board: np.ndarray) -> np.ndarray:
        inside = points_board.copy()
        inside[:, :2] = np.clip(inside[:, :2], lo[:2] + INSIDE_M, hi[:2] - INSIDE_M)
        return locator_for(graph).locate(transform_points(graph.T_world_board, inside))

    found = kept_out_place(graph, place, keep_out)
    wanted = behind(p[None])[0]
    if found is not None:
        q = transform_points(to_board, found[None])[0]
        assert keep_out.distance_m(q) >= keep_out.radius_m - 1e-12
        assert behind(q[None])[0] == wanted
        return
    axis = 0 if (p[0] < lo[0] or p[0] > hi[0]) else 1
    along = 1 - axis
    line = np.repeat(p[None], 1 + int((hi[along] - lo[along]) / WALL_STEP_M), axis=0)
    line[:, along] = lo[along] + WALL_STEP_M * np.arange(len(line))
    out = np.array([keep_out.distance_m(q) >= keep_out.radius_m for q in line])
    assert not np.any(out & (behind(line) == wanted))


def test_plans_kept_out_of_the_base_reach_the_goal_as_often(nist) -> None:
    """Outcome, not geometry: on random pairs, the kinematic plans with the UR3's keep-out disk
    reach the goal whenever the plans without it do (a slide along the wall that needs more
    cable than the move has to spare is not taken)."""
    scene, graph = nist.scene, nist.graph
    keep_out = KeepOut.around(scene.T_world_base[:3, 3], 0.19, scene.T_world_board)
    rng = np.random.default_rng(3)
    for _ in range(15):
        sim = make_simulator(scene, graph.fixture_pieces, engine="kinematic")
        a = random_cable(graph, sim, length_m=scene.cable_length_m, rng=rng)
        b = random_cable(graph, sim, length_m=scene.cable_length_m, rng=rng)
        reached = []
        for disk in (None, keep_out):
            sim = make_simulator(scene, graph.fixture_pieces, engine="kinematic")
            sim.reset(a.points_m)
            edit = plan_route(a.configuration, b.configuration, graph=graph)
            plan = manipulation_plan(edit, graph, current_points=a.points_m, goal_points=b.points_m,
                                     simulator=sim, keep_out=disk)  # fmt: skip
            reached.append(plan.reached_goal)
        assert reached[1] or not reached[0]
