"""The kinematic engine's invariants, checked on every gripper step and every settle.

(a) the grasped node is at the gripper's point (within 1e-6 m) at every step of a drag; (b) no
segment is longer than 1.02 rest lengths, while dragging or at rest; (c) no node centre and no
point of a segment is more than 0.5 mm into a radius-inflated fixture piece. A motion the
engine cannot carry out honestly is refused with a ``SimulationError`` naming the fixture, and
leaves the cable as it was. Every step is read from the engine's trace
(``KinematicOptions(trace=True)``), on random pick and places of every bundled scene.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from polyroute.errors import MotionError
from polyroute.motion import GripperMotion
from polyroute.sim import SimulationError, make_simulator
from polyroute.sim.kinematic import KinematicCableSimulator, KinematicTrace
from polyroute.sim.scenarios import board_level_cells, random_cable
from polyroute.transforms import transform_points

SCENES = ("nist_board", "rack", "two_level")
MAX_OFFSET_M, MAX_STRAIN, MAX_DEPTH_M = 1e-6, 0.02, 5e-4
R = 0.003  # the bundled scenes' cable radius [m]


@pytest.fixture(scope="module")
def engines(loaded_scenes) -> dict[str, tuple[object, KinematicCableSimulator]]:
    """Each bundled scene (decomposed once per session) and a kinematic engine that traces."""
    out = {}
    for name in SCENES:
        loaded = loaded_scenes[name]
        sim = make_simulator(loaded.scene, loaded.graph.fixture_pieces, engine="kinematic")
        sim.kinematic = replace(sim.kinematic, trace=True)
        out[name] = (loaded, sim)
    return out


def free_place(graph, sim: KinematicCableSimulator, rng: np.random.Generator) -> np.ndarray:
    """A random world point at the cable's resting height in a board-level cell (no tunnel),
    clear of every inflated fixture piece."""
    cells = sorted(board_level_cells(graph) - graph.tunnel_vertices)
    while True:
        cell = graph.cells[int(rng.choice(cells))]
        p = rng.dirichlet(np.ones(len(cell.vertices_m))) @ cell.vertices_m
        board = transform_points(sim._T_board_world, p[None])
        board[0, 2] = sim.cable.radius_m
        if sim._k.deepest(np.ascontiguousarray(board), *sim._geometry)[0] == 0.0:
            return transform_points(sim.T_world_board, board)[0]


def random_move(
    graph, sim: KinematicCableSimulator, rng: np.random.Generator
) -> GripperMotion | None:
    """The modelled gripper's motion from a random node of the cable to a free place, with a
    random place tangent half of the time; a draw the gripper refuses (no free way, a piece
    over the fingertips at the grasp) is drawn again, ``None`` after 20 (a cable out of reach).
    """
    for _ in range(20):
        points = sim.cable_points()
        pick = points[int(rng.integers(len(points)))]
        tangent = None if rng.random() < 0.5 else np.array([*rng.normal(size=2), 0.0])
        try:
            return sim.gripper_motion(pick, free_place(graph, sim, rng), place_tangent=tangent)
        except MotionError:
            continue
    return None


def violations(trace: KinematicTrace) -> list[str]:
    """Every row of ``trace`` that breaks an invariant, as text."""
    out = []
    for i, phase in enumerate(trace.phase):
        if phase == "drag" and trace.grasp_offset_m[i] > MAX_OFFSET_M:
            out.append(f"row {i} ({phase}): the grasp {trace.grasp_offset_m[i]:.2e} m off")
        if trace.strain[i] > MAX_STRAIN:
            out.append(f"row {i} ({phase}): a segment {trace.strain[i]:.1%} over rest")
        depth = max(trace.node_depth_m[i], trace.segment_depth_m[i])
        if depth > MAX_DEPTH_M:
            out.append(f"row {i} ({phase}): {depth * 1e3:.2f} mm into {trace.fixture[i]!r}")
    return out


def assert_refused_honestly(exc: SimulationError, sim, before: np.ndarray) -> None:
    """A refusal names a fixture and a world point, and leaves the cable as it was."""
    message = str(exc)
    assert "fixture '" in message and "(world frame)" in message, message
    assert np.array_equal(sim.cable_points(), before)


@settings(
    max_examples=24,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(scene=st.sampled_from(SCENES), seed=st.integers(0, 2**32 - 1))
def test_random_moves_keep_the_invariants_at_every_step(engines, scene, seed):
    loaded, sim = engines[scene]
    rng = np.random.default_rng(seed)
    random_cable(loaded.graph, sim, length_m=float(rng.uniform(0.3, 0.45)), rng=rng)
    assert not violations(sim.trace), violations(sim.trace)  # the reset's settle
    for _ in range(3):
        motion = random_move(loaded.graph, sim, rng)
        if motion is None:
            return
        before = sim.cable_points()
        try:
            result = sim.execute(motion)
        except SimulationError as exc:
            assert_refused_honestly(exc, sim, before)
            assert not violations(sim.trace), violations(sim.trace)  # up to the refusal
            return
        assert sim.trace.phase.count("drag") > 0 and sim.trace.phase[-1] == "settle"
        assert not violations(sim.trace), violations(sim.trace)
        assert result.place_error_m < 1e-9


def test_a_motion_through_a_post_is_refused_naming_the_post(engines):
    _, sim = engines["nist_board"]
    sim.reset(np.array([[-0.13, -0.03, R], [-0.01, -0.03, R]]))  # south of post_4 (-0.13, 0)
    before = sim.cable_points()
    through = GripperMotion(np.array([before[0], [-0.13, 0.03, R]]))  # straight across it
    with pytest.raises(
        SimulationError, match="the gripper path enters fixture 'post_4' at"
    ) as info:
        sim.execute(through)
    assert_refused_honestly(info.value, sim, before)
    assert sim.trace.phase == ()  # refused before anything moved
    entry = np.array([float(v) for v in str(info.value).split(" at [")[1].split("]")[0].split(",")])
    # on the path, where the cable's surface is 0.5 mm into the 14 mm post
    assert entry[0] == pytest.approx(-0.13, abs=1e-4) and entry[2] == pytest.approx(R, abs=1e-4)
    assert -0.007 - R < entry[1] < -0.0065 - R + 5e-4
    way = [[-0.15, -0.02, R], [-0.15, 0.02, R], [-0.13, 0.03, R]]
    sim.execute(GripperMotion(np.array([before[0], *way])))  # round the post it is carried out
    assert not violations(sim.trace), violations(sim.trace)


def test_dragging_an_end_round_a_post_slides_the_rope_round_it(engines):
    _, sim = engines["nist_board"]
    sim.reset(np.array([[-0.13, -0.025, R], [-0.01, -0.025, R]]))
    end = sim.cable_points()[0]
    way = [[-0.16, -0.025, R], [-0.16, 0.03, R], [-0.10, 0.03, R], [-0.10, -0.02, R]]
    result = sim.execute(GripperMotion(np.array([end, *way])))  # round post_4, then away
    assert not violations(sim.trace), violations(sim.trace)
    assert result.place_error_m < 1e-9


def test_a_rope_held_short_stops_the_gripper_with_the_grasp_in_its_fingers(engines):
    _, sim = engines["nist_board"]
    sim.reset(np.array([[-0.15, -0.17, 0.004], [0.1, -0.17, 0.004], [0.1, -0.09, 0.004]]))
    points = sim.cable_points()
    result = sim.pick_and_place(points[50], np.array([0.15, 0.15, R]), hold_m=[points[45]])
    after = sim.cable_points()
    assert np.array_equal(after[45], points[45])  # held still
    assert result.place_error_m > 0.2  # five segments do not reach: the gripper stopped
    assert not violations(sim.trace), violations(sim.trace)
    assert 0 < sim.trace.phase.count("drag") < 20  # within the lift
    assert np.linalg.norm(after[50] - after[45]) <= 5 * sim.segment_length_m * (1 + MAX_STRAIN)


def test_the_trace_is_kept_only_when_asked_for(engines):
    loaded, traced = engines["nist_board"]
    plain = KinematicCableSimulator(loaded.scene, loaded.graph.fixture_pieces)
    cable = np.array([[-0.1, -0.17, R], [0.1, -0.17, R]])
    plain.reset(cable)
    assert not plain.kinematic.trace and plain.trace is None
    traced.reset(cable)
    assert traced.trace.phase == ("settle",)
    assert traced.trace.worst()["strain"] < 1e-9
    assert np.array_equal(plain.cable_points(), traced.cable_points())  # tracing changes nothing


@pytest.mark.slow
def test_200_random_moves_per_scene_keep_the_invariants(engines):
    """The figures in docs/simulation.md: every step of 200 random moves per scene."""
    for name in SCENES:
        loaded, sim = engines[name]
        rng = np.random.default_rng(0)
        count, broken, fresh = Counter(), [], True
        while count["moves"] < 200:
            if fresh or count["moves"] % 10 == 0:
                random_cable(loaded.graph, sim, length_m=float(rng.uniform(0.3, 0.45)), rng=rng)
            motion = random_move(loaded.graph, sim, rng)
            fresh = motion is None  # a cable out of the gripper's reach: the next one
            if fresh:
                continue
            before = sim.cable_points()
            count["moves"] += 1
            try:
                sim.execute(motion)
            except SimulationError as exc:
                assert_refused_honestly(exc, sim, before)
                count["path" if "gripper path enters" in str(exc) else "other"] += 1
                fresh = True
            broken += violations(sim.trace)
        assert not broken, (name, broken[:5])
        assert count["other"] == 0, (name, count)
