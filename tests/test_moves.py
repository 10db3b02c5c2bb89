"""Moves: every step a walk that lowers the edit distance; points where a gripper can act."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from polyroute.cables import cable_through_walk, random_cable_walk
from polyroute.encoding import encode
from polyroute.errors import PolyrouteError
from polyroute.locate import locator_for
from polyroute.moves import blocks, candidate_moves, realise, relay
from polyroute.moves.points import END_REACH_M, GRIPPER_ROOM_M, fixture_clearance_m
from polyroute.moves.symbolic import TIER_PLAN, _staging_path
from polyroute.routing import edit_distance, plan_route
from polyroute.scene import available_scenes
from polyroute.sequences import reduce_slack

SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
SCENES = tuple(available_scenes())  # every bundled work cell


def walk(graph, data, *, max_steps: int = 12) -> tuple[int, ...]:
    """A random walk through ``graph.graph``'s neighbours, slack reduced (still a walk)."""
    vertices = sorted(graph.graph.nodes)
    out = [data.draw(st.sampled_from(vertices))]
    for _ in range(data.draw(st.integers(0, max_steps))):
        out.append(data.draw(st.sampled_from(sorted(graph.graph.neighbors(out[-1])))))
    return reduce_slack(out)


def reference_blocks(plan):
    """Blocks from the action records (not the alignment rows): runs between keeps."""
    out, run, last_i, last_j = [], [], -1, -1
    for a in [*plan.actions, None]:
        if a is None or a.op == "keep":
            if run:
                i2 = len(plan.current) if a is None else a.i
                j2 = len(plan.goal) if a is None else a.j
                out.append((last_i + 1, i2, last_j + 1, j2, sum(x.cost for x in run)))
                run = []
            if a is not None:
                last_i, last_j = a.i, a.j
        else:
            run.append(a)
    return out


def reference_relay(current, goal, i1, i2, j1, j2):
    """Re-lay by splicing lists and removing ``x y x`` windows one at a time until none."""
    seq = list(current[:i1]) + list(goal[j1:j2]) + list(current[i2:])
    changed = True
    while changed:
        changed = False
        for k in range(len(seq) - 1):
            if seq[k] == seq[k + 1]:
                del seq[k + 1]
                changed = True
                break
        for k in range(len(seq) - 2):
            if not changed and seq[k] == seq[k + 2]:
                del seq[k + 1 : k + 3]
                changed = True
                break
    return tuple(seq)


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(data=st.data())
def test_blocks_and_relays_match_a_plain_implementation(loaded_scenes, name, data):
    g = loaded_scenes[name].graph
    current, goal = walk(g, data), walk(g, data)
    plan = plan_route(current, goal, graph=g)
    found = [(b.i1, b.i2, b.j1, b.j2, b.cost) for b in blocks(plan)]
    assert found == reference_blocks(plan)
    assert sum(b[4] for b in found) == plan.cost
    for i1, i2, j1, j2, _ in found:
        result = relay(plan.current, plan.goal, i1, i2, j1, j2)
        assert result == reference_relay(plan.current, plan.goal, i1, i2, j1, j2)
        assert g.is_walk(result)  # the anchors match: the joins are goal edges


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(data=st.data())
def test_every_step_is_a_walk_that_lowers_the_distance(loaded_scenes, name, data):
    g = loaded_scenes[name].graph
    current, goal = walk(g, data), walk(g, data)
    plan = plan_route(current, goal, graph=g)
    moves = candidate_moves(plan, g)
    assert bool(moves) == (plan.cost > 0)  # a whole re-lay from an end is always there
    for move in moves:
        d = edit_distance(current, goal, graph=g)
        assert move.start_distance == d == plan.cost
        for step in move.steps:
            assert g.is_walk(step.result) and step.result == reduce_slack(step.result)
            assert step.distance == edit_distance(step.result, goal, graph=g) <= d - 1
            d = step.distance
    if moves:  # single blocks of the plan come first, best per elementary step
        tiers = [m.tier for m in moves]
        assert tiers == sorted(tiers)
        first = [m for m in moves if m.tier == moves[0].tier]
        assert all(first[0].score >= m.score for m in first)
        # a single-block move's result is that block re-laid
        for m in moves:
            if m.tier == TIER_PLAN and m.kind == "stretch":
                args = (m.i1, m.i2, m.j1, m.j2)
                assert m.result == reference_relay(plan.current, plan.goal, *args)


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(data=st.data())
def test_replaying_the_predictions_reaches_the_goal_within_the_plan_cost(loaded_scenes, name, data):
    g = loaded_scenes[name].graph
    current, goal = walk(g, data), walk(g, data)
    budget = plan_route(current, goal, graph=g).cost
    steps = 0
    while (plan := plan_route(current, goal, graph=g)).cost:
        move = candidate_moves(plan, g)[0]
        steps += move.n_steps
        current = move.result
    assert steps <= budget
    assert edit_distance(current, goal, graph=g) == 0


@pytest.mark.parametrize("name", SCENES)
@SETTINGS
@given(data=st.data())
def test_freeing_an_end_is_one_step_that_stops_at_the_tunnel(loaded_scenes, name, data):
    # a move frees an end from a tunnel in one step: no step repeats the one before (the same
    # predicted configuration twice), and the freed end is laid by the tunnel entrance: the
    # cable from the tunnel element to the other end is left as it was
    g = loaded_scenes[name].graph
    current, goal = walk(g, data), walk(g, data)
    for move in candidate_moves(plan_route(current, goal, graph=g), g):
        results = [move.current, *(s.result for s in move.steps)]
        assert all(a != b for a, b in zip(results, results[1:], strict=False))
        phases = [s.phase for s in move.steps]
        assert phases.count("free_end") <= 1 and phases.count("thread") <= 1
        for step in move.steps:
            if step.phase != "free_end":
                continue
            assert phases.index("free_end") == 0 and phases[1] == "thread"
            i = step.through
            assert g.is_tunnel(move.current[i])
            kept = move.current[i:] if move.end == "head" else move.current[: i + 1]
            freed = move.current[:i] if move.end == "head" else move.current[i + 1 :]
            assert freed, "the tunnel element is not at the end itself"
            # the end is laid in a cell reachable from above, the cable runs from there to the
            # tunnel along a walk, and the rest is kept
            tunnel = move.current[i]
            before = move.current[i - 1] if move.end == "head" else move.current[i + 1]
            path = _staging_path(g, before, tunnel)
            assert path[0] == step.staging and path[-1] == tunnel and g.is_walk(tuple(path))
            assert g.graspable_mask[path[0] + 1] or path == [before, tunnel]
            laid = (*path[:-1], *kept) if move.end == "head" else (*kept, *path[-2::-1])
            assert step.result == reduce_slack(laid, g.junctions)


def test_unit_costs_rank_by_the_unit_distance(loaded_scenes):
    g = loaded_scenes["nist_board"].graph
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = random_cable_walk(g, rng), random_cable_walk(g, rng)
        plan = plan_route(a, b)  # no tunnels: unit costs
        for move in candidate_moves(plan, g):
            assert move.distance == edit_distance(move.result, b)
            assert move.valid


def _pair(graph, rng):
    for _ in range(50):
        try:
            return tuple(
                encode(cable_through_walk(graph, random_cable_walk(graph, rng)), graph)
                for _ in range(2)
            )
        except PolyrouteError:
            continue
    pytest.skip("no encodable random cables")


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("with_goal_points", [True, False])
def test_points_of_the_steps(loaded_scenes, name, with_goal_points):
    g = loaded_scenes[name].graph
    locate = locator_for(g).locate
    rng = np.random.default_rng(11)
    for _ in range(15):
        current, goal = _pair(g, rng)
        plan = plan_route(current, goal, graph=g)
        for move in candidate_moves(plan, g)[:6]:
            for variant in (0, 1, 2):
                realised = realise(
                    move,
                    g,
                    current=current,
                    goal=goal if with_goal_points else None,
                    variant=variant,
                )
                groups = _symbolic_groups(realised.steps)
                assert len(groups) == move.n_steps
                for k, step in ((k, s) for k, group in enumerate(groups) for s in group):
                    assert step.result == move.steps[k].result
                    assert all(p.shape == (3,) and np.isfinite(p).all() for p in step.via_m)
                    assert np.isfinite(step.place.position_m).all()
                    if step.pick_end is None and k == 0:  # a planned pick: reachable
                        assert not g.is_tunnel(step.pick.vertex) and step.pick.vertex >= 0
                    if step.place.source == "goal cable" and step.place.vertex >= 0:
                        # in the element's cell, or in a cell the goal's stretch of that element
                        # passes (a reduced element holds its slack's cells)
                        got = locate(step.place.position_m[None])[0]
                        stretch = {int(v) for e, (a, b) in enumerate(goal.spans)
                                   if goal.vertices[e] == step.place.vertex
                                   for v in goal.sample_vertices[a:b]}  # fmt: skip
                        assert got == step.place.vertex or got in stretch
                    if step.phase == "stretch":
                        assert step.pick_end is None
                first = realised.steps[0]
                if move.kind != "stretch" and first.pick_end is not None:
                    assert_end_grasp(g, current, first.pick.sample, move.end)


def _symbolic_groups(steps):
    """Realised steps grouped by the symbolic step they make: one, or the stage, push and pull
    of a step whose way passes under a deck (:mod:`polyroute.moves.push`; a pull under a
    further deck is staged, pushed and pulled in turn)."""
    groups = []
    for s in steps:
        previous = groups[-1][-1].phase if groups else None
        joins = s.phase == "pull" or (s.phase, previous) in (("push", "stage"), ("stage", "pull"))
        if joins:
            groups[-1].append(s)
        else:
            groups.append([s])
    return groups


def assert_end_grasp(g, cable, sample, end):
    """``sample`` is the reachable sample nearest ``end`` with room within reach; else the one
    nearest with room within a quarter of the cable; else a reachable one within reach."""
    arc = cable.arc_length_m
    tip = 0 if end == "head" else len(arc) - 1
    reachable = g.graspable_mask[cable.sample_vertices + 1]
    roomy = reachable & (fixture_clearance_m(g, cable.samples_m) >= GRIPPER_ROOM_M)
    from_tip = np.abs(arc - arc[tip])
    for within in (END_REACH_M, max(END_REACH_M, 0.25 * arc[-1])):
        found = np.flatnonzero(roomy & (from_tip <= within + 1e-12))
        if len(found):
            assert sample == found[np.argmin(np.abs(found - tip))]
            return
    near = np.flatnonzero(reachable & (from_tip <= END_REACH_M))
    if len(near):
        assert sample in near


def _one_element_free_end_cases(g, *, tries: int, seed: int = 0):
    """(current, moves) pairs whose free_end step leaves a one-element configuration: the head
    range runs through a tunnel and back into the staging cell, so the freed cable is
    slack-reduced to the staging cell alone. Found by a seeded search over random walks."""
    rng = np.random.default_rng(seed)
    cells = [v for v in g.vertices if v >= 0]

    def random_walk(length):
        out = [int(rng.choice(cells))]
        for _ in range(length - 1):
            out.append(int(rng.choice(g.neighbors(out[-1]))))
        return tuple(reduce_slack(out))

    for _ in range(tries):
        current = random_walk(int(rng.integers(3, 7)))
        goal = random_walk(int(rng.integers(3, 8)))
        if len(current) < 2 or not any(g.is_tunnel(v) for v in current):
            continue
        plan = plan_route(current, goal, graph=g)
        moves = [
            m
            for m in candidate_moves(plan, g)
            if any(s.phase == "free_end" and len(s.result) == 1 for s in m.steps)
        ]
        if moves:
            yield current, moves


def test_a_free_end_step_that_leaves_only_the_staging_cell_is_realised(loaded_scenes):
    g = loaded_scenes["two_level"].graph
    cases = list(itertools.islice(_one_element_free_end_cases(g, tries=3000), 3))
    assert cases, "no one-element free_end step in 3000 random pairs on two_level"
    for current, moves in cases:
        points = encode(cable_through_walk(g, list(current)), g)
        assert points.vertices == current
        for move in moves:
            realised = realise(move, g, current=points, goal=None)
            staged = realised.steps[0]
            assert staged.phase == "free_end" and staged.result == move.steps[0].result
            assert locate_one(g, staged.place.position_m) == move.steps[0].staging


def locate_one(g, point):
    return int(locator_for(g).locate(np.asarray(point)[None])[0])


def test_an_end_move_in_a_tunnel_places_the_tip_under_the_deck(loaded_scenes):
    """A goal whose tip lies in a tunnel cell: the end is put there, not beyond the tunnel."""
    g = loaded_scenes["nist_board"].graph
    locate = locator_for(g).locate
    rng = np.random.default_rng(5)
    for _ in range(500):
        w = random_cable_walk(g, rng)
        cut = [k for k, v in enumerate(w) if g.is_tunnel(v) and k >= 2]
        if cut:
            k = cut[0]
            other = [v for v in g.neighbors(w[k - 1]) if v >= 0 and v not in w[: k + 1]]
            other = [v for v in other if not g.is_tunnel(v)]
            if other:
                break
    else:
        pytest.skip("no random walk into a tunnel")
    goal = encode(cable_through_walk(g, w[: k + 1]), g)
    start = encode(cable_through_walk(g, [*w[:k], other[0]]), g)
    assert goal.vertices[-1] == w[k] and start.vertices[-1] == other[0]
    plan = plan_route(start, goal, graph=g)
    move = candidate_moves(plan, g)[0]
    assert (move.kind, move.end) == ("end", "tail")
    step = realise(move, g, current=start, goal=goal).steps[-1]
    assert locate(step.place.position_m[None])[0] == w[k]
    assert np.allclose(step.place.position_m, goal.samples_m[-1])
