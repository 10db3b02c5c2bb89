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
from polyroute.routing import plan_route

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


@SETTINGS
@given(seed=st.integers(0, 5000), with_goal_points=st.booleans())
def test_steps_realise_the_edit_plan(nist, seed, with_goal_points):
    g = nist.graph
    current, goal = random_pair(g, seed)
    edit = plan_route(current, goal, graph=g)
    plan = manipulation_plan(
        edit, g, current_points=current, goal_points=goal if with_goal_points else None
    )
    # one elementary pick-and-place per unit of cost (1 + extra of every action)
    assert plan.n_steps == edit.cost == sum(a.cost for a in edit.actions)
    names = [s.name for s in plan.steps]
    assert len(set(names)) == len(names)
    locate = locator_for(g).locate
    for step in plan.steps:
        # no pick in a tunnel cell, nor off the board
        assert step.pick.vertex >= 0 and not g.is_tunnel(step.pick.vertex)
        assert locate(step.pick.position_m[None])[0] == step.pick.vertex
        assert np.isclose(np.linalg.norm(step.pick.tangent), 1.0)
        if step.phase in ("move", "free_end"):  # picked where the cable lies
            assert np.allclose(step.pick.position_m, current.samples_m[step.pick.sample])
        if step.phase == "free_end":  # the freed end is laid on the board, within reach
            assert step.place.vertex >= 0 and not g.is_tunnel(step.place.vertex)
        action = edit.actions[step.action_index]
        assert step.kind == action.op != "keep"
        if step.phase in ("move", "tunnel_move") and action.op in ("replace", "insert"):
            if step.place.source == "goal cable":
                assert (
                    np.any(np.all(np.isclose(goal.samples_m, step.place.position_m), axis=1))
                    or edit.reversed
                )
            if step.place.source in ("cell", "goal cable") and step.place.vertex >= 0:
                assert locate(step.place.position_m[None])[0] == action.vertex_to
        for fixed in (step.fixed_before, step.fixed_after):
            if fixed is not None:
                assert not g.is_tunnel(fixed.vertex)
    # tunnel actions are expanded symmetrically: k frees, one move, k restores
    for index, action in enumerate(edit.actions):
        phases = [s.phase for s in plan.steps if s.action_index == index]
        if action.cost > 1:
            k = (action.cost - 1) // 2
            assert phases == ["free_end"] * k + ["tunnel_move"] + ["restore"] * k


@SETTINGS
@given(seed=st.integers(0, 5000), limit=st.integers(0, 4))
def test_max_steps_gives_the_first_steps_of_the_full_plan(nist, seed, limit):
    g = nist.graph
    current, goal = random_pair(g, seed)
    edit = plan_route(current, goal, graph=g)
    full = manipulation_plan(edit, g, current_points=current, goal_points=goal)
    first = manipulation_plan(edit, g, current_points=current, goal_points=goal, max_steps=limit)
    assert len(first.steps) == min(limit, len(full.steps))
    for a, b in zip(first.steps, full.steps, strict=False):
        assert (a.name, a.phase, a.pick.sample, a.place.vertex) == (
            b.name,
            b.phase,
            b.pick.sample,
            b.place.vertex,
        )
        assert np.allclose(a.place.position_m, b.place.position_m)


def test_bundled_demo_plan(nist):
    g = nist.graph
    folder = nist.scene.folder / "cables"
    current = encode(read_cable(folder / "current.csv"), g)
    goal = encode(read_cable(folder / "goal.csv"), g)
    edit = plan_route(current, goal, graph=g)
    plan = manipulation_plan(edit, g, current_points=current, goal_points=goal)
    assert plan.n_steps == edit.cost
    assert any(s.phase == "tunnel_move" for s in plan.steps)  # it leaves bridge_1
    kinds = {s.kind for s in plan.steps}
    assert kinds <= {"replace", "remove", "insert"}
    # fixed points bracket the pick along the cable for single moves
    for s in plan.steps:
        if s.phase == "move" and s.fixed_before is not None and s.fixed_after is not None:
            assert s.fixed_before.arc_length_m < s.fixed_after.arc_length_m


def test_plan_for_another_cable_is_refused(nist):
    g = nist.graph
    current, goal = random_pair(g, 1)
    other, _ = random_pair(g, 2)
    edit = plan_route(current, goal, graph=g)
    if other.vertices != current.vertices:
        with pytest.raises(ManipulationError, match="was made for"):
            manipulation_plan(edit, g, current_points=other)


def test_next_action(nist):
    g = nist.graph
    current, goal = random_pair(g, 7)
    result = next_action(current.samples_m, goal, g)
    full = manipulation_plan(
        result.edit_plan, g, current_points=result.plan.current, goal_points=goal
    )
    assert result.edit_plan.cost == plan_route(current, goal, graph=g).cost
    if full.steps:
        assert result.step.name == full.steps[0].name
        assert np.allclose(result.step.pick.position_m, full.steps[0].pick.position_m)
        assert np.allclose(result.step.place.position_m, full.steps[0].place.position_m)
    assert result.time_s > 0
    # matched already: no step
    done = next_action(current.samples_m, current.vertices, g)
    assert done.step is None and done.edit_plan.cost == 0


def _clearance_by_numpy(graph, points):
    # every fixture piece whose top reaches the point counts; its value is the largest plane value
    values = []
    for _, piece in graph.fixture_pieces:
        v = (points @ piece.equations[:, :3].T + piece.equations[:, 3]).max(axis=1)
        top = piece.vertices_m[:, 2].max()
        values.append(np.where(top > points[:, 2] - 1e-4, v, np.inf))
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
    from polyroute.manipulation import _RoomySearch, fixture_clearance_m

    g = nist.graph
    config, _ = random_pair(g, seed)
    ok = g.graspable_mask
    search = _RoomySearch(g, config.samples_m, config.sample_vertices, ok)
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
    from polyroute.manipulation import _RoomySearch, fixture_clearance_m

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
                    search = _RoomySearch(g, config.samples_m, config.sample_vertices, None)
                    assert search.nearest(0, len(c), t, enough) == (t - 1, True)
                    found += 1
    assert found >= 3
