"""The kinematic cable engine: invariants, moves, wraps, holds, tunnels, studies."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import polyroute
from polyroute.cli import main
from polyroute.decomposition.base import ConvexCell
from polyroute.routing import edit_distance
from polyroute.sim import ENGINES, CableSimulator, SimOptions, SimulationError, make_simulator
from polyroute.sim.kinematic import KinematicCableSimulator
from polyroute.sim.scenarios import random_cable
from polyroute.studies import StudyError, StudyOptions, read_records, run_study
from polyroute.studies.records import STUDY_FILE, TRIALS_FILE
from polyroute.studies.report import summary_markdown
from polyroute.studies.runner import worker_context

R = 0.003  # the bundled board's cable radius [m]
OPEN_CABLE = np.array([[-0.15, -0.17, 0.004], [0.1, -0.17, 0.004], [0.1, -0.09, 0.004]])
#: free spots on the board (no fixture within 2 cm)
FREE = np.array([[-0.02, -0.10, R], [0.06, -0.13, R], [-0.1, 0.1, R], [0.03, 0.1, R]])


@pytest.fixture(scope="module")
def board(cache_dir):
    scene = polyroute.load_scene("nist_board")
    graph = polyroute.build_graph(
        polyroute.decompose(scene, backend="layered", cache_dir=cache_dir), scene
    )
    return scene, graph


@pytest.fixture()
def sim(board) -> KinematicCableSimulator:
    """The engine with a point gripper: these tests are of the engine (what it does with a
    motion), not of the modelled fingers (tests/test_fingers.py, tests/test_motion.py)."""
    scene, graph = board
    return make_simulator(
        scene, graph.fixture_pieces, engine="kinematic", options=SimOptions(finger_reach_m=0.0)
    )


def _length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def assert_lies_well(sim: KinematicCableSimulator) -> None:
    """Length within 1%, no node deeper than 0.5 mm in an inflated fixture, none below rest."""
    points = sim.cable_points()
    assert points.shape == (sim.cable.segments + 1, 3)
    assert _length(points) == pytest.approx(sim.length_m, rel=0.01)
    depth, node, piece = sim._k.deepest(sim._nodes, *sim._geometry)
    assert depth <= 5e-4, (depth, node, piece)
    assert points[:, 2].min() >= R - 1e-9


def test_is_a_cable_simulator_with_segments_of_about_4_5_mm(sim):
    assert isinstance(sim, CableSimulator)
    assert sim.cable.radius_m == pytest.approx(R)
    with pytest.raises(SimulationError, match="reset"):
        sim.cable_points()
    result = sim.reset(OPEN_CABLE)
    assert result.at_rest and result.sim_time_s == 0.0
    assert 0.004 <= sim.segment_length_m <= 0.005
    assert sim.length_m == pytest.approx(_length(OPEN_CABLE))
    assert_lies_well(sim)


def test_reset_settles_random_cables_that_encode(board, sim):
    _, graph = board
    rng = np.random.default_rng(3)
    for _ in range(6):
        cable = random_cable(graph, sim, length_m=float(rng.uniform(0.3, 0.5)), rng=rng)
        assert_lies_well(sim)
        assert cable.configuration.vertices


def test_pick_and_place_puts_the_grasped_point_down_and_keeps_the_cable_sound(sim):
    rng = np.random.default_rng(0)
    sim.reset(OPEN_CABLE)
    for k in range(8):
        points = sim.cable_points()
        pick = points[int(rng.integers(len(points)))]
        place = FREE[k % len(FREE)]
        tangent = None if k % 2 else np.array([1.0, 0.0, 0.0])
        result = sim.pick_and_place(pick, place, place_tangent=tangent)
        assert result.pick_error_m < 1e-9 and result.place_error_m < 1e-9
        assert result.at_rest and result.sim_time_s > 0
        assert np.linalg.norm(sim.cable_points() - place, axis=1).min() < 0.002
        assert_lies_well(sim)


def test_the_same_calls_give_the_same_cable(board):
    scene, graph = board
    runs = []
    for _ in range(2):
        sim = make_simulator(scene, graph.fixture_pieces, engine="kinematic")
        sim.reset(OPEN_CABLE)
        for place in FREE:
            sim.pick_and_place(sim.cable_points()[20], place, place_tangent=np.array([0, 1.0, 0]))
        runs.append(sim.cable_points())
    assert np.array_equal(runs[0], runs[1])


def test_dragging_the_end_around_a_post_wraps_it_on_that_side(board, sim):
    _, graph = board
    start = np.array([[-0.13, -0.025, R], [-0.01, -0.025, R]])  # south of post_4 (-0.13, 0)
    place = np.array([-0.13, 0.03, R])  # north of it
    sides = {
        "west": [np.array([-0.16, -0.025, R]), np.array([-0.16, 0.03, R])],
        "east": [np.array([-0.10, -0.012, R]), np.array([-0.10, 0.03, R])],
    }
    references = {
        side: polyroute.encode(np.vstack([place, *via[::-1], start]), graph).vertices
        for side, via in sides.items()
    }
    for side, via in sides.items():
        sim.reset(start)
        result = sim.pick_and_place(sim.cable_points()[0], place, via_m=via)
        assert result.place_error_m < 1e-9
        assert_lies_well(sim)
        points = sim.cable_points()
        beside = points[np.abs(points[:, 1]) < 0.01]  # the nodes level with the post
        assert len(beside)
        if side == "west":
            assert beside[:, 0].max() < -0.137  # the post's west face
        else:
            assert beside[:, 0].min() > -0.123  # its east face
        config = polyroute.encode(points, graph).vertices
        other = "east" if side == "west" else "west"
        assert edit_distance(config, references[side], graph=graph) < edit_distance(
            config, references[other], graph=graph
        )


def test_holds_keep_their_nodes_still_and_the_rope_holds_the_grasp_back(sim):
    sim.reset(OPEN_CABLE)
    points = sim.cable_points()
    # node 66 is round the cable's corner (0.1, -0.17) from node 50: 16 segments of slack rope
    # for a place 4 cm from it, lifted 2 cm on the way
    result = sim.pick_and_place(points[50], FREE[1], hold_m=[points[66]])
    after = sim.cable_points()
    assert np.array_equal(after[66], points[66])
    assert result.place_error_m < 1e-9  # the rope reaches: the place is made exactly
    assert_lies_well(sim)
    sim.reset(OPEN_CABLE)
    points = sim.cable_points()
    # node 30 is 20 segments back along the straight rope: taut already, so lifting node 50
    # by the gripper's 2 cm would stretch it 2.4%; an inextensible rope stops the gripper
    result = sim.pick_and_place(points[50], FREE[1], hold_m=[points[30]])
    after = sim.cable_points()
    assert np.array_equal(after[30], points[30])
    assert result.place_error_m > 0.03  # stopped in the lift, short of the place
    assert np.linalg.norm(after[50] - after[30]) <= 20 * sim.segment_length_m * 1.01
    assert_lies_well(sim)
    sim.reset(OPEN_CABLE)
    points = sim.cable_points()
    far = np.array([0.15, 0.15, R])
    result = sim.pick_and_place(points[50], far, hold_m=[points[45]])
    after = sim.cable_points()
    assert np.array_equal(after[45], points[45])
    assert result.place_error_m > 0.2  # five segments do not reach: it stopped short
    assert np.linalg.norm(after[50] - after[45]) <= 5 * sim.segment_length_m + 1e-9
    assert_lies_well(sim)


def test_a_via_point_under_a_bridge_threads_the_tip_through_the_tunnel(board, sim):
    _, graph = board
    sim.reset(np.array([[-0.07, -0.11, R], [0.05, -0.11, R]]))  # south of bridge_1
    under = np.array([-0.07, -0.05, R])  # under its deck
    result = sim.pick_and_place(sim.cable_points()[0], under, via_m=[np.array([-0.07, -0.08, R])])
    assert result.place_error_m < 1e-9
    assert_lies_well(sim)
    config = polyroute.encode(sim.cable_points(), graph)
    assert graph.is_tunnel(config.vertices[0]), config.vertices


def test_a_cable_dropped_on_posts_slides_off_and_one_dropped_on_a_deck_rests_on_it(sim):
    across_post = np.array([[-0.16, 0.12, 0.08], [-0.08, 0.12, 0.08]])  # over post_1's top
    sim.reset(across_post)
    assert_lies_well(sim)
    assert sim.cable_points()[:, 2].max() < 0.01  # all of it on the board
    over_deck = np.array([[-0.07, -0.09, 0.05], [-0.07, -0.01, 0.05]])  # across bridge_1
    sim.reset(over_deck)
    assert_lies_well(sim)
    points = sim.cable_points()
    on_deck = np.abs(points[:, 1] + 0.05) < 0.008
    assert points[on_deck, 2] == pytest.approx(0.031 + R, abs=1e-4)


def test_a_fixture_cut_in_two_pushes_a_cable_out_through_its_surface(board):
    scene, _ = board

    def box(x0, x1):
        corners = [[x, y, z] for x in (x0, x1) for y in (-0.05, 0.05) for z in (0.0, 0.02)]
        return ConvexCell.from_points(np.array(corners))

    wall = [("wall", box(0.0, 0.01)), ("wall", box(0.01, 0.02))]  # one wall, two pieces
    sim = KinematicCableSimulator(scene, wall)
    sim.reset(np.array([[0.009, -0.1, R], [0.009, 0.1, R]]))  # through its first half
    assert_lies_well(sim)
    beside = sim.cable_points()[np.abs(sim.cable_points()[:, 1]) < 0.04]
    assert np.all(beside[:, 0] <= -R + 1e-6)  # out of the wall's face, not into its other half


def test_malformed_input_is_a_clear_error(sim):
    with pytest.raises(SimulationError, match="shape"):
        sim.reset(np.zeros((1, 3)))
    with pytest.raises(SimulationError, match="too short"):
        sim.reset(np.array([[0.0, 0.0, R], [0.01, 0.0, R]]))
    sim.reset(OPEN_CABLE)
    with pytest.raises(SimulationError, match="finite"):
        sim.pick_and_place([np.nan, 0, 0], FREE[0])
    with pytest.raises(SimulationError, match="via_m"):
        sim.pick_and_place(FREE[0], FREE[1], via_m=[[0.0, 0.0]])


def test_make_simulator_knows_both_engines(board):
    scene, graph = board
    assert ENGINES == ("mujoco", "kinematic")
    assert isinstance(
        make_simulator(scene, graph.fixture_pieces, engine="kinematic"), KinematicCableSimulator
    )
    with pytest.raises(SimulationError, match="valid engines: mujoco, kinematic"):
        make_simulator(scene, graph.fixture_pieces, engine="bullet")  # type: ignore[arg-type]


def test_the_kinematic_engine_imports_no_mujoco(cache_dir):
    code = f"""
        import sys
        import numpy as np
        import polyroute
        from polyroute.sim import make_simulator
        scene = polyroute.load_scene("nist_board")
        d = polyroute.decompose(scene, backend="layered", cache_dir={str(cache_dir)!r})
        sim = make_simulator(scene, d.fixture_pieces, engine="kinematic")
        sim.reset(np.array([[-0.1, -0.17, 0.003], [0.1, -0.17, 0.003]]))
        assert "mujoco" not in sys.modules
        print("ok")
        """
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_study_options_name_the_engine(tmp_path):
    options = StudyOptions(engine="kinematic", trials=3)
    assert StudyOptions.from_json(json.loads(json.dumps(options.to_json()))) == options
    assert StudyOptions().engine == "mujoco"
    with pytest.raises(StudyError, match="valid engines: mujoco, kinematic"):
        StudyOptions(engine="bullet")


def test_a_kinematic_study_runs_end_to_end(cache_dir, tmp_path):
    options = StudyOptions(
        trials=2,
        policies=("modified",),
        max_actions=5,
        engine="kinematic",
        backend="layered",
        cache_dir=str(cache_dir),
    )
    assert isinstance(worker_context(options).simulator, KinematicCableSimulator)
    summary = run_study(options, tmp_path / "study", workers=1, plots=False)
    assert summary["engine"] == "kinematic"
    assert summary["variants"]["modified/paper"]["engine"] == "kinematic"
    records = read_records(tmp_path / "study" / TRIALS_FILE)
    assert len(records) == 2
    assert all(r.outcome != "failed" for r in records), [r.reason for r in records]
    assert "Engine: kinematic." in summary_markdown(summary)


def test_a_study_written_before_the_engine_option_resumes_with_the_default(cache_dir, tmp_path):
    options = StudyOptions(trials=0, policies=("modified",), cache_dir=str(cache_dir))
    out = tmp_path / "old"
    out.mkdir()
    old = options.to_json()
    del old["engine"]
    (out / STUDY_FILE).write_text(json.dumps(old))
    run_study(options, out, workers=1, resume=True, plots=False)
    with pytest.raises(StudyError, match="other options"):
        run_study(
            StudyOptions(trials=0, policies=("modified",), engine="kinematic"),
            out,
            workers=1,
            resume=True,
            plots=False,
        )


def test_cli_study_takes_the_engine(cache_dir, tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["study", "nist_board", "--trials", "1", "--policy", "modified", "--max-actions", "3"]
    args += ["--engine", "kinematic", "--workers", "1", "--out", str(out), "--no-plots"]
    assert main([*args, "--cache-dir", str(cache_dir), "--quiet"]) == 0
    assert "engine kinematic" in capsys.readouterr().out
    assert json.loads((out / "study.json").read_text())["engine"] == "kinematic"


def test_cli_study_takes_the_backend(cache_dir, tmp_path, capsys):
    out = tmp_path / "layered"
    args = ["study", "nist_board", "--trials", "1", "--policy", "modified", "--max-actions", "3"]
    args += ["--engine", "kinematic", "--backend", "layered", "--workers", "1", "--out", str(out)]
    assert main([*args, "--no-plots", "--cache-dir", str(cache_dir), "--quiet"]) == 0
    assert json.loads((out / "study.json").read_text())["backend"] == "layered"
    record = json.loads((out / "trials.jsonl").read_text().splitlines()[0])
    assert max(record["start"]) > 30  # vertex numbers of the 124 layered cells
