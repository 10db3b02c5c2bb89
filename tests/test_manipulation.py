"""Manipulation: an edit plan as moves a cable can do, executed on a simulator move by move."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from polyroute.cables import cable_through_walk, random_cable_walk
from polyroute.encoding import encode, read_cable
from polyroute.errors import ManipulationError
from polyroute.locate import locator_for
from polyroute.manipulation import manipulation_plan, next_action
from polyroute.moves.points import END_REACH_M
from polyroute.routing import edit_distance, plan_route
from polyroute.sim import SimOptions, make_simulator
from polyroute.sim.scenarios import random_cable

SETTINGS = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


def random_pair(graph, seed):
    rng = np.random.default_rng(seed)
    cables = [cable_through_walk(graph, random_cable_walk(graph, rng)) for _ in range(2)]
    return encode(cables[0], graph), encode(cables[1], graph)


@pytest.fixture(scope="module")
def kinematic(loaded_scenes):
    """A kinematic engine per bundled scene, with the modelled fingers."""
    return {
        name: make_simulator(loaded.scene, loaded.graph.fixture_pieces, engine="kinematic")
        for name, loaded in loaded_scenes.items()
    }


@pytest.fixture(scope="module")
def point_gripper(loaded_scenes):
    """A kinematic engine per bundled scene whose gripper is a point (no fingers)."""
    options = SimOptions(finger_reach_m=0.0)
    return {
        name: make_simulator(
            loaded.scene, loaded.graph.fixture_pieces, engine="kinematic", options=options
        )
        for name, loaded in loaded_scenes.items()
    }


def same_length_pair(loaded, sim, seed):
    """A start and a goal of one cable (the same length), settled in ``sim``."""
    rng = np.random.default_rng(seed)
    length = float(rng.uniform(0.3, 0.5))
    goal = random_cable(loaded.graph, sim, length_m=length, rng=rng)
    start = random_cable(loaded.graph, sim, length_m=length, rng=rng)
    return start.configuration, goal.configuration


@SETTINGS
@given(seed=st.integers(0, 5000), with_goal_points=st.booleans())
def test_without_a_simulator_the_first_move_only(nist, seed, with_goal_points):
    g = nist.graph
    current, goal = random_pair(g, seed)
    edit = plan_route(current, goal, graph=g)
    plan = manipulation_plan(
        edit, g, current_points=current, goal_points=goal if with_goal_points else None
    )
    assert not plan.simulated
    if edit.cost == 0:
        assert not plan.moves and not plan.steps and plan.reached_goal
        return
    assert len(plan.moves) == 1 and "first move only" in plan.stopped
    move = plan.moves[0]
    assert move.start == tuple(current.vertices) and move.distance == edit.cost
    assert len(plan.steps) == move.n_steps >= 1
    names = [s.name for s in plan.steps]
    assert names == [f"m1.{k + 1}" for k in range(len(names))]
    locate = locator_for(g).locate
    d = edit.cost
    for k, step in enumerate(plan.steps):
        # a walk that lowers the distance, as predicted; the distance is the plan's cost model
        assert g.is_walk(step.predicted)
        assert step.predicted_distance == edit_distance(step.predicted, goal.vertices, graph=g)
        if step.phase not in ("stage", "push"):  # these carry their step's prediction
            assert step.predicted_distance < d
            d = step.predicted_distance
        assert step.executed is None and step.as_predicted is None
        assert np.isclose(np.linalg.norm(step.pick.tangent), 1.0)
        if k == 0:  # picked where the cable lies, never in a tunnel cell
            assert np.allclose(step.pick.position_m, current.samples_m[step.pick.sample])
            assert step.pick.vertex == current.sample_vertices[step.pick.sample]
            assert not g.is_tunnel(step.pick.vertex)
        if step.place.vertex >= 0 and step.place.source in ("cell", "goal cable"):
            assert locate(step.place.position_m[None])[0] == step.place.vertex
    assert plan.final == move.predicted == plan.steps[-1].predicted


@pytest.mark.parametrize(
    ("name", "gripper", "at_least"),
    [
        # carried round the fixtures (never through them), by a point gripper and by the
        # modelled fingers, which cannot lead a cable under a deck yet (no threading
        # primitive: docs/motion.md): the plans that do not reach the goal stop with a reason
        ("nist_board", "point", 8),
        ("two_level", "point", 11),
        ("nist_board", "fingers", 8),
        ("two_level", "fingers", 9),
    ],
)
def test_simulated_plans_reach_the_goal_move_by_move(
    loaded_scenes, kinematic, point_gripper, name, gripper, at_least
):
    loaded = loaded_scenes[name]
    sim = (point_gripper if gripper == "point" else kinematic)[name]
    g = loaded.graph
    reached = 0
    seeds = range(12)
    for seed in seeds:
        current, goal = same_length_pair(loaded, sim, seed)
        edit = plan_route(current, goal, graph=g)
        plan = manipulation_plan(edit, g, current_points=current, goal_points=goal, simulator=sim)
        assert plan.simulated
        reached += plan.reached_goal
        assert plan.reached_goal == (edit_distance(plan.final, goal.vertices, graph=g) == 0)
        if plan.reached_goal:
            assert plan.stopped == "goal reached"
        # each move starts where the simulated cable was after the previous one
        failed = plan.stopped.startswith(("the simulator failed", "the simulated cable"))
        for index in range(len(plan.moves)):
            steps = [s for s in plan.steps if s.move_index == index]
            if failed and index == len(plan.moves) - 1:
                continue  # the move the simulator failed in: its steps up to the failure
            assert steps and all(s.executed is not None for s in steps)
            after = steps[-1].executed
            if index + 1 < len(plan.moves):
                assert plan.moves[index + 1].start == after
            for s in steps:
                assert g.is_walk(s.predicted)
                assert s.as_predicted == (s.predicted == tuple(_reduced(s.executed)))
        if plan.steps:
            assert plan.final == plan.steps[-1].executed
        if not failed:  # the simulator holds the cable the plan ends with
            assert tuple(encode(sim.cable_points(), g).vertices) == plan.final
    assert reached >= at_least


@pytest.mark.parametrize("name", ["nist_board", "two_level"])
def test_a_goal_given_as_cells_alone_is_reached(loaded_scenes, point_gripper, name):
    """No goal cable, only its configuration (``polyroute route SCENE CABLE "-1 ... -1"``): an
    end that goes outside is put beside the wall by its goal neighbour's portal, not on a fixed
    side of the board (which dragged the cable across it, 40 moves without reaching the goal)."""
    loaded, sim = loaded_scenes[name], point_gripper[name]
    g = loaded.graph
    seeds = range(8)
    reached = 0
    for seed in seeds:
        current, goal = same_length_pair(loaded, sim, seed)
        edit = plan_route(current, goal, graph=g)
        plan = manipulation_plan(edit, g, current_points=current, goal_points=None, simulator=sim)
        reached += plan.reached_goal
        for step in plan.steps:
            if step.place.vertex == -1 and len(step.predicted) > 1:
                end = step.predicted[1] if step.pick_end == "head" else step.predicted[-2]
                if g.has_edge(end, -1):  # beside the wall the end's neighbour touches
                    wall = g.outside_point(g.portal(-1, end).centre_m)
                    assert np.linalg.norm(step.place.position_m[:2] - wall[:2]) < 0.2
    # carried round the fixtures (never through them), 5 of the 8 nist_board goals are reached
    # (7 when the carried cable could cut through fixture corners), 7 of 8 on two_level
    assert reached >= {"nist_board": 5}.get(name, len(seeds) - 1), reached


def _reduced(vertices):
    from polyroute.sequences import reduce_slack

    return reduce_slack(tuple(vertices))


def test_a_simulated_end_step_grasps_the_end_as_it_lies(nist, kinematic):
    g, sim = nist.graph, kinematic["nist_board"]
    for seed in range(40):
        current, goal = same_length_pair(nist, sim, seed)
        edit = plan_route(current, goal, graph=g)
        plan = manipulation_plan(edit, g, current_points=current, goal_points=goal, simulator=sim)
        ends = [s for s in plan.steps if s.pick_end is not None]
        if len(plan.moves) >= 2 and ends:
            break
    else:
        pytest.fail("no plan of two moves with an end grasp in 40 seeds")
    # replay: before every step the pick lies on the simulated cable (the end, for end grasps)
    sim.reset(current.samples_m)
    for s in plan.steps:
        points = sim.cable_points()
        if s.pick_end is not None:  # a point of the cable within reach of that end
            a, ab = points[:-1], np.diff(points, axis=0)
            t = np.clip(np.einsum("ij,ij->i", s.pick.position_m - a, ab)
                        / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)  # fmt: skip
            gaps = np.linalg.norm(a + t[:, None] * ab - s.pick.position_m, axis=1)
            k = int(np.argmin(gaps))
            assert gaps[k] < 1e-6  # on the simulated cable
            seg = np.linalg.norm(ab, axis=1)
            arc = float(seg[:k].sum() + t[k] * seg[k])
            from_end = arc if s.pick_end == "head" else float(seg.sum()) - arc
            # within reach of the end, or within a quarter of the cable when the end has no
            # room for the fingers (end_grasp); a push holds the cable its stub behind the end
            reach = max(END_REACH_M, 0.25 * float(seg.sum()))
            if s.phase == "push":
                reach = s.motion.lead_m + 0.01
            assert from_end <= reach + 1e-9, (s.name, s.phase)
        else:
            gaps = np.linalg.norm(points - s.pick.position_m, axis=1)
            assert gaps.min() < 0.01
        sim.execute(s.motion)  # the step's one motion, as the plan executed it
        assert tuple(encode(sim.cable_points(), g).vertices) == s.executed


def _demo_plan(nist, sim):
    g = nist.graph
    folder = nist.scene.folder / "cables"
    current = encode(read_cable(folder / "current.csv"), g)
    goal = encode(read_cable(folder / "goal.csv"), g)
    edit = plan_route(current, goal, graph=g)
    return manipulation_plan(edit, g, current_points=current, goal_points=goal, simulator=sim)


def test_bundled_demo_cables_are_threaded_under_the_bridge(nist, point_gripper):
    """The moves thread the bridge: with a point gripper, which may go under the deck (fingers
    may not: they push and pull, tests/test_thread_push.py and docs/motion.md)."""
    plan = _demo_plan(nist, point_gripper["nist_board"])
    assert plan.simulated and plan.steps
    assert {s.kind for s in plan.steps} <= {"end", "stretch", "thread"}
    first = plan.steps[0]  # the current cable lies under bridge_1: its end is led out first
    assert first.tunnel and first.kind == "thread" and first.as_predicted
    assert plan.reached_goal or plan.stopped.startswith("move limit")


def test_plan_for_another_cable_or_a_bad_limit_is_refused(nist):
    g = nist.graph
    current, goal = random_pair(g, 1)
    other, _ = random_pair(g, 2)
    edit = plan_route(current, goal, graph=g)
    assert other.vertices != current.vertices
    with pytest.raises(ManipulationError, match="was made for"):
        manipulation_plan(edit, g, current_points=other)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ManipulationError, match="max_moves must be a positive integer"):
            manipulation_plan(edit, g, current_points=current, max_moves=bad)


def test_next_action(nist):
    g = nist.graph
    current, goal = random_pair(g, 7)
    result = next_action(current.samples_m, goal, g)
    first = manipulation_plan(
        result.edit_plan, g, current_points=result.plan.current, goal_points=goal, max_moves=1
    )
    assert result.edit_plan.cost == plan_route(current, goal, graph=g).cost > 0
    assert result.step.name == first.steps[0].name == "m1.1"
    assert np.allclose(result.step.pick.position_m, first.steps[0].pick.position_m)
    assert np.allclose(result.step.place.position_m, first.steps[0].place.position_m)
    assert result.time_s > 0
    # matched already: no step
    done = next_action(current.samples_m, current.vertices, g)
    assert done.step is None and done.edit_plan.cost == 0


def _clearance_by_numpy(graph, points):
    # every fixture piece whose top is less than 2 mm (the cable radius less 1 mm) below the
    # point counts, as its column seen from above (its faces that do not face down); its value
    # is the largest plane value
    values = []
    for _, piece in graph.fixture_pieces:
        up = piece.equations[piece.equations[:, 2] >= -1e-6]
        v = (points @ up[:, :3].T + up[:, 3]).max(axis=1)
        top = piece.vertices_m[:, 2].max()
        values.append(np.where(top > points[:, 2] - 0.002, v, np.inf))
    return np.min(values, axis=0)


@SETTINGS
@given(
    seed=st.integers(0, 5000),
    lo=st.integers(-5, 400),
    width=st.integers(0, 120),
    target=st.integers(-10, 420),
    enough_mm=st.floats(0, 40),
)
def test_roomy_search_matches_its_definition(nist, seed, lo, width, target, enough_mm):
    # the compiled outward search against the plain definition: among the graspable samples of
    # [lo, hi), the one nearest the target with clearance >= enough (lower index on a tie), else
    # the one with the most clearance (lowest index on a tie), else none
    from polyroute.moves.points import _RoomySearch, fixture_clearance_m

    g = nist.graph
    config, _ = random_pair(g, seed)
    ok = g.graspable_mask
    search = _RoomySearch(g, config.samples_m, ok[config.sample_vertices + 1])
    enough = enough_mm / 1000
    k, roomy = search.nearest(lo, lo + width, target, enough)
    n = len(config.samples_m)
    index = np.arange(max(lo, 0), min(lo + width, n))
    index = index[ok[config.sample_vertices[index] + 1]]
    clearance = _clearance_by_numpy(g, config.samples_m[index])
    assert np.allclose(clearance, fixture_clearance_m(g, config.samples_m[index]))
    if not len(index):
        assert (k, roomy) == (-1, False)
        return
    has_room = index[clearance >= enough]
    if len(has_room):
        assert roomy and k == has_room[np.argmin(np.abs(has_room - target))]
    else:
        assert not roomy and k == index[np.argmax(clearance)]
    # only the clearances the search needed were computed, and those are right
    done = ~np.isnan(search.known)
    assert np.allclose(search.known[done], fixture_clearance_m(g, config.samples_m[done]))


def test_roomy_search_breaks_ties_towards_the_lower_index(nist):
    # a sample whose clearance is a strict local minimum: with "enough" between its clearance
    # and its neighbours', both neighbours qualify at distance 1; the lower one wins, as in
    # the definition (argmin over increasing indices)
    from polyroute.moves.points import _RoomySearch, fixture_clearance_m

    g = nist.graph
    found = 0
    for seed in range(40):
        config, _ = random_pair(g, seed)
        c = fixture_clearance_m(g, config.samples_m)
        ok = g.graspable_mask[config.sample_vertices + 1]
        for t in range(1, len(c) - 1):
            if ok[t - 1 : t + 2].all() and np.isfinite(c[t - 1 : t + 2]).all():
                if c[t] < min(c[t - 1], c[t + 1]):
                    enough = (c[t] + min(c[t - 1], c[t + 1])) / 2
                    search = _RoomySearch(g, config.samples_m, None)
                    assert search.nearest(0, len(c), t, enough) == (t - 1, True)
                    found += 1
    assert found >= 3


def test_a_simulated_cable_left_out_of_the_grippers_reach_stops_the_plan(nist):
    # a stand-in simulator lays the cable wholly under a bridge deck after the first step: no
    # sample is reachable from above, so the plan stops there with the reason
    from test_memory import ScriptedSim

    g = nist.graph
    current = read_cable("meshes/nist_board/cables/current.csv")
    goal = read_cable("meshes/nist_board/cables/goal.csv")
    tunnel = next(v for v in range(g.n_cells) if g.is_tunnel(v) and not g.graspable_mask[v + 1])
    centre = g.representative_point(tunnel, height_m=0.003)
    under = np.array([centre - [0.002, 0, 0], centre + [0.002, 0, 0]])
    assert not g.graspable_mask[encode(under, g).sample_vertices + 1].any()
    edit = plan_route(encode(current, g), encode(goal, g), graph=g)
    sim = ScriptedSim([current, under])
    plan = manipulation_plan(edit, g, current_points=current, goal_points=goal, simulator=sim)
    assert len(plan.moves) == 1 and not plan.reached_goal
    assert plan.stopped.startswith("no move from where the simulated cable lies")
    assert "reachable from above" in plan.stopped
