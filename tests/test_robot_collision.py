"""Robot stage: the link-motion bound, pruned clearance queries and the proven path check."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from robot_stubs import FIXTURES  # noqa: E402

from polyroute.robot import UR3, BoardSpec, CollisionWorld, RobotModel, solve_ik  # noqa: E402
from polyroute.robot.link_motion import joint_axis, segment_samples  # noqa: E402
from polyroute.robot.path_check import security_data  # noqa: E402


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return UR3()


@pytest.fixture(scope="module")
def world(robot: RobotModel) -> CollisionWorld:
    return CollisionWorld(
        robot, board=BoardSpec((0.38, 0.38), 0.01, np.eye(4)), fixture_pieces=FIXTURES,
        margin_m=0.0005,
    )  # fmt: skip


def test_motion_radii_bound_axis_distances(robot: RobotModel, world: CollisionWorld) -> None:
    """Every bounding-box corner stays within r_i of joint i's axis in random configurations."""
    pin = world._pin
    model, data, gm = robot.model, robot.data, world._gm
    gd = pin.GeometryData(gm)
    moving = [i for i, g in enumerate(gm.geometryObjects) if g.parentJoint != 0]
    rng = np.random.default_rng(3)
    worst = np.zeros_like(world._radii)
    for _ in range(300):
        pin.forwardKinematics(model, data, rng.uniform(-np.pi, np.pi, model.nq))
        pin.updateGeometryPlacements(model, data, gm, gd)
        for row, g in enumerate(moving):
            M = gd.oMg[g]
            pts = world._local_corners[g] @ M.rotation.T + M.translation
            joint = gm.geometryObjects[g].parentJoint
            while joint > 0:
                a = data.oMi[joint].rotation @ joint_axis(model, joint)
                v = pts - data.oMi[joint].translation
                d = float(np.max(np.linalg.norm(v - np.outer(v @ a, a), axis=1)))
                i = model.joints[joint].idx_q
                worst[row, i] = max(worst[row, i], d)
                joint = model.parents[joint]
    assert np.all(worst <= world._radii + 1e-9)
    assert world._radii[-1, -1] < 0.05  # fingers near the wrist-3 axis: a tight bound there


def test_pruned_clearance_equals_every_pair(robot: RobotModel, world: CollisionWorld) -> None:
    pin = world._pin
    gd = pin.GeometryData(world._gm)
    rng = np.random.default_rng(4)
    for _ in range(25):
        q = robot.q_home + rng.normal(scale=0.8, size=6)
        report = world.clearance(q)
        pin.computeDistances(robot.model, robot.data, world._gm, gd, q)
        n = world.n_self_pairs
        every = min(gd.distanceResults[k].min_distance for k in range(n, len(world._pairs)))
        if report.in_collision and not report.self_collision:
            assert report.min_clearance_m <= 0.0
        else:
            assert report.min_clearance_m == pytest.approx(every, abs=1e-12)


def test_path_check_is_sound_against_dense_sampling(
    robot: RobotModel, world: CollisionWorld
) -> None:
    """A path passed by the leveled check keeps margin/2 at dense samples; a hit is found."""
    rng = np.random.default_rng(5)
    passed = found = 0
    down = np.diag([1.0, -1.0, -1.0, 1.0])  # tool z = world -z
    for _ in range(12):  # descents over and beside the block (top at 4 cm)
        x, y = rng.uniform(-0.06, 0.06, size=2)
        T_a, T_b = down.copy(), down.copy()
        T_a[:3, 3] = [x, y, 0.10]
        T_b[:3, 3] = [x + rng.normal(scale=0.01), y, rng.uniform(0.02, 0.06)]
        ik_a = solve_ik(robot, T_a)
        ik_b = solve_ik(robot, T_b, q_init=ik_a.q)
        a, b = ik_a.q, ik_b.q
        if not (ik_a.success and ik_b.success) or world.in_collision(a):
            continue
        hit = world.first_contact_on_path(np.array([a, b]))
        samples = segment_samples(a, b, max_step_rad=0.01)
        if hit is None:
            passed += 1
            for q in samples:
                report = world.clearance(q)
                assert not report.in_collision
                assert report.min_clearance_m >= world.margin_m / 2.0
        else:
            found += 1
            assert world.within_margin(hit)
        assert world.path_samples(np.array([a, b])) < world.motion_bound_m(b - a) / 0.0005 + 2
    assert passed and found


def _walk_every_pair(world: CollisionWorld, qs: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The leveled walk with every pair queried at every check (no pruning): the reference."""
    pin, r = world._pin, world.robot
    data = [security_data(pin, world._gm, level) for level in world.levels_m]

    def level_of(q: np.ndarray, start: int) -> int:
        for level in range(start, -1, -1):
            gd = data[level]
            if not pin.computeCollisions(r.model, r.data, world._gm, gd, q, True):
                return level
        return -1

    top = len(world.levels_m) - 1
    level, checks = level_of(qs[0], top), 1
    if level < 0:
        return qs[0], checks
    for a, b in zip(qs[:-1], qs[1:], strict=True):
        length, s = world.motion_bound_m(b - a), 0.0
        while s < 1.0:
            step = world.levels_m[level] / 2.0 + world.margin_m / 2.0
            s = 1.0 if length <= 0.0 else min(1.0, s + step / length)
            q = a + (b - a) * s
            level, checks = level_of(q, min(level + 1, top)), checks + 1
            if level < 0:
                return q, checks
    return None, checks


def test_path_check_prunes_far_pairs_without_changing_an_answer(
    robot: RobotModel, world: CollisionWorld
) -> None:
    """Same first contact and the same checks as querying every pair, on hits and passes."""
    rng = np.random.default_rng(6)
    down = np.diag([1.0, -1.0, -1.0, 1.0])
    outcomes = set()
    for _ in range(16):  # short descents near the block and the board, several knots each
        x, y = rng.uniform(-0.08, 0.08, size=2)
        T = down.copy()
        T[:3, 3] = [x, y, 0.10]
        ik = solve_ik(robot, T)
        if not ik.success:
            continue
        knots = [ik.q]
        for z in np.linspace(0.09, rng.uniform(0.0, 0.05), 4):
            T[:3, 3] = [x + rng.normal(scale=0.01), y, z]
            step = solve_ik(robot, T, q_init=knots[-1])
            if step.success:
                knots.append(step.q)
        qs = np.array(knots)
        hit, checks = world._walk.walk(qs)
        ref_hit, ref_checks = _walk_every_pair(world, qs)
        assert checks == ref_checks
        assert (hit is None) == (ref_hit is None)
        if hit is not None:
            np.testing.assert_array_equal(hit, ref_hit)
        outcomes.add(hit is None)
    self_hits = 0
    for _ in range(16):  # joint moves from home, some folding the arm onto itself
        qs = robot.q_home + rng.normal(scale=[0.3, 1.2, 1.8, 1.2, 1.0, 1.0], size=(2, 6))
        hit, checks = world._walk.walk(qs)
        ref_hit, ref_checks = _walk_every_pair(world, qs)
        assert checks == ref_checks and (hit is None) == (ref_hit is None)
        if hit is not None:
            np.testing.assert_array_equal(hit, ref_hit)
            self_hits += world.clearance(hit).self_collision or any(
                world.is_self_pair(pair) for pair in world.colliding_pairs(hit, within_margin=True)
            )
    assert outcomes == {True, False}  # both a pass and a hit were compared
    assert self_hits  # and a hit of the arm on itself
