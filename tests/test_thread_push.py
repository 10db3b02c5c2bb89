"""Threading a tunnel with fingers: the end pushed under the deck ahead of them, then pulled on."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from polyroute.encoding import encode
from polyroute.errors import MotionError
from polyroute.motion.carry import CarryOptions
from polyroute.motion.footprints import Footprints
from polyroute.moves.push import DECK_BOTTOM_M
from polyroute.sim import make_simulator
from polyroute.sim.kinematic import KinematicCableSimulator, KinematicOptions
from polyroute.transforms import inverse, transform_points

#: bridge_1 of nist_board: the deck spans y in [-0.062, -0.038] (its mouths), x in [-0.1, -0.04].
SOUTH_MOUTH_Y, NORTH_MOUTH_Y, CENTRE_X = -0.062, -0.038, -0.07


@pytest.fixture(scope="module")
def sim(nist):
    return KinematicCableSimulator(
        nist.scene, nist.graph.fixture_pieces, kinematic=KinematicOptions(trace=True)
    )


def _decks(graph) -> tuple[Footprints, np.ndarray]:
    footprints = Footprints(graph.fixture_pieces, inverse(graph.T_world_board), 0.003)
    return footprints, np.flatnonzero(footprints.heights_m[:, 0] > DECK_BOTTOM_M)


def _deck_distance_m(graph, points_world: np.ndarray, step_m: float = 0.001) -> float:
    """Smallest horizontal distance (lower bound) of a densified path to any deck footprint."""
    footprints, decks = _decks(graph)
    board = transform_points(inverse(graph.T_world_board), np.asarray(points_world))
    dense = [board[:1]]
    for a, b in zip(board[:-1], board[1:], strict=True):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step_m)), 1)
        dense.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    xy = np.vstack(dense)[:, :2]
    return float(footprints.bounds(xy)[decks].min())


def _cable(start_y: float, x: float) -> np.ndarray:
    """A cable lying south of bridge_1 along its axis, its head at ``start_y``, then east."""
    south = np.column_stack([np.full(30, x), np.linspace(start_y, -0.18, 30), np.full(30, 0.003)])
    east = np.column_stack([np.linspace(x, 0.0, 20)[1:], np.full(19, -0.18), np.full(19, 0.003)])
    return np.vstack([south, east])


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(start_mm=st.floats(26, 40), offset_mm=st.floats(-3, 3))
def test_a_push_threads_bridge_1_with_the_fingers_off_the_deck(nist, sim, start_mm, offset_mm):
    g = nist.graph
    x = CENTRE_X + offset_mm / 1000
    sim.reset(_cable(SOUTH_MOUTH_Y - start_mm / 1000, x))
    way = [np.array([x, y, 0.003]) for y in (SOUTH_MOUTH_Y, -0.05, NORTH_MOUTH_Y)]
    target = np.array([x, NORTH_MOUTH_Y + 0.03, 0.003])
    motion = sim.push_motion("head", target, via_m=way)
    reach = CarryOptions().finger_reach_m
    assert motion.lead_m > 0
    assert _deck_distance_m(g, motion.carry_m) > reach  # the fingers never come within reach
    sim.execute(motion)
    trace = sim.trace  # every step of the push keeps the engine's invariants
    pushed = np.array([phase == "push" for phase in trace.phase])
    assert pushed.any()
    assert trace.grasp_offset_m[pushed].max() < 1e-9
    assert trace.strain[pushed].max() <= 0.02 + 1e-9
    assert max(trace.node_depth_m.max(), trace.segment_depth_m.max()) <= 5e-4
    head = sim.cable_points()[0]
    assert head[1] > NORTH_MOUTH_Y  # out of the far mouth
    assert np.linalg.norm(head[:2] - target[:2]) < 0.005
    config = encode(sim.cable_points(), g)
    assert 8 in config.vertices  # the cable now passes bridge_1's tunnel cell


def test_a_push_along_a_way_through_a_fixture_is_refused(nist, sim):
    sim.reset(_cable(SOUTH_MOUTH_Y - 0.03, CENTRE_X))
    leg = np.array([-0.095, -0.05, 0.003])  # inside bridge_1's west leg
    with pytest.raises(MotionError, match="no gripper can push"):
        sim.push_motion("head", np.array([CENTRE_X, -0.01, 0.003]), via_m=[leg])


def _end_step(pick_m, via_m, place_m):
    from polyroute.moves.points import CablePoint, PlacePoint
    from polyroute.moves.steps import MoveStep

    pick = CablePoint(np.asarray(pick_m), 0.0, np.array([0.0, 1.0, 0.0]), 0, 12)
    place = PlacePoint(np.asarray(place_m), None, 12, "goal cable")
    return MoveStep("thread", pick, "head", place, tuple(map(np.asarray, via_m)), (), (12,), 0,
                    True)  # fmt: skip


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(start_mm=st.floats(10, 80), offset_mm=st.floats(-4, 4), stub_mm=st.floats(20, 150))
def test_a_way_under_a_deck_is_staged_pushed_and_pulled(nist, start_mm, offset_mm, stub_mm):
    from polyroute.moves.points import GRIPPER_ROOM_M
    from polyroute.moves.push import pushed_steps

    g = nist.graph
    x = CENTRE_X + offset_mm / 1000
    y0 = SOUTH_MOUTH_Y - start_mm / 1000
    pick, place = [x, y0, 0.003], [x, 0.005, 0.003]
    via = [[x, -0.05, 0.003]]
    behind = np.column_stack([np.full(40, x), np.linspace(y0, y0 - stub_mm / 1000, 40),
                              np.full(40, 0.003)])  # fmt: skip
    step = _end_step(pick, via, place)
    T_board_world = inverse(g.T_world_board)
    footprints, decks = _decks(g)
    reach = CarryOptions().finger_reach_m
    parts = pushed_steps(step, footprints, T_board_world, reach_m=reach, behind_m=behind)
    phases = [p.phase for p in parts]
    if len(parts) == 1:  # no stub that long with room: the step is left as it was
        assert parts[0] is step
        return
    assert phases[-2:] == ["push", "pull"] and phases[:-2] in ([], ["stage"])
    if phases[0] == "stage":  # the end is brought to the mouth, the fingers' room to the deck
        assert _deck_distance_m(g, [parts[0].place.position_m]) >= reach
    push, pull = parts[-2:]
    tip = push.place.position_m
    assert tip[1] > NORTH_MOUTH_Y  # beyond the far mouth, with room for open fingers
    assert _deck_distance_m(g, [tip]) >= GRIPPER_ROOM_M
    assert np.allclose(pull.place.position_m, place) and np.allclose(pull.pick.position_m, tip)
    assert pushed_steps(pull, footprints, T_board_world, reach_m=reach) == (pull,)


def test_the_demo_thread_is_a_push_and_a_pull_with_fingers(nist):
    """The bundled demo with the modelled gripper: its thread move leads the head out of
    bridge_1 by a push and a pull, as predicted (the head's stretch then as in the goal), and
    no push brings the fingers within their reach of a deck."""
    from test_manipulation import _demo_plan

    sim = make_simulator(nist.scene, nist.graph.fixture_pieces, engine="kinematic")
    plan = _demo_plan(nist, sim)
    reach = CarryOptions().finger_reach_m
    pushes = [s for s in plan.steps if s.phase == "push"]
    assert pushes
    for s in pushes:
        assert _deck_distance_m(nist.graph, s.motion.carry_m) > reach
    pulls = [s for s in plan.steps if s.phase == "pull" and s.kind == "thread"]
    assert pulls and 8 not in pulls[0].executed
    assert pulls[0].executed[:6] == (-1, 10, 17, 12, 9, 5) == pulls[0].predicted[:6]


def test_a_push_and_a_pull_thread_bridge_2_into_its_tunnel(nist, sim):
    """bridge_2 (deck x in [0.058, 0.082], its tunnel along x at y = -0.06): the head lies west
    of it, is pushed in and out of the east mouth, then grasped there and pulled on east. The
    cable then runs through the tunnel cell, the head beyond the far mouth, and no motion
    brought the fingers within reach of a deck."""
    g = nist.graph
    y = -0.06
    cable = np.array([[0.028, y], [-0.02, y], [-0.02, -0.1], [-0.02, -0.18]])
    sim.reset(np.column_stack([cable, np.full(len(cable), 0.003)]))
    way = [np.array([x, y, 0.003]) for x in (0.058, 0.07, 0.082)]
    push = sim.push_motion("head", np.array([0.107, y, 0.003]), via_m=way)
    sim.execute(push)
    head = sim.cable_points()[0]
    assert head[0] > 0.082 + 0.02  # out of the far mouth, with room for the fingers
    pull = sim.gripper_motion(head, np.array([0.15, y, 0.003]))
    sim.execute(pull)
    reach = CarryOptions().finger_reach_m
    assert _deck_distance_m(g, push.carry_m) > reach
    # the pull may pass a deck's reach only lifted above the deck
    footprints, decks = _decks(g)
    board = transform_points(inverse(g.T_world_board), pull.carry_m)
    near = footprints.bounds(board[:, :2])[decks].min(axis=0) <= reach
    assert (board[near, 2] > footprints.heights_m[decks, 1].max()).all()
    config = encode(sim.cable_points(), g)
    assert 6 in config.vertices and sim.cable_points()[0][0] > 0.13
