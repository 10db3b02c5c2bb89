"""Robot stage: collision checks, grasp poses and plan_motions on synthetic steps."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from robot_stubs import FIXTURES, Plan, Point, Scene, Step, box  # noqa: E402

from polyroute.robot import (  # noqa: E402
    UR3,
    WAYPOINT_NAMES,
    BoardSpec,
    CollisionWorld,
    MotionFollower,
    MotionOptions,
    MotionPlanningError,
    RobotModel,
    closing_axis,
    grasp_yaw_candidates,
    plan_motions,
    solve_ik,
)
from polyroute.robot.link_motion import segment_samples  # noqa: E402

BOARD = BoardSpec((0.38, 0.38), 0.01, np.eye(4))


def p(x: float, y: float, z: float = 0.003) -> np.ndarray:
    return np.array([x, y, z])


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return UR3()


def test_home_pose_not_in_self_collision(robot: RobotModel) -> None:
    world = CollisionWorld(robot)
    assert world.n_self_pairs == len(robot.self_collision_pairs()) > 0
    assert not world.in_collision(robot.q_home)
    report = world.clearance(robot.q_home)
    assert not report.in_collision and report.min_clearance_m == np.inf


def test_srdf_filters_adjacent_links(robot: RobotModel) -> None:
    pairs = {frozenset(pair) for pair in robot.self_collision_pairs()}
    assert frozenset({"upper_arm_link_0", "forearm_link_0"}) not in pairs  # SRDF-disabled
    assert frozenset({"shoulder_link_0", "upper_arm_link_0"}) not in pairs
    assert frozenset({"wrist_2_link_0", "gripper_palm"}) not in pairs  # tool0 neighbours
    assert frozenset({"forearm_link_0", "gripper_palm"}) in pairs  # kept: they can meet


def test_folded_arm_is_self_collision(robot: RobotModel) -> None:
    world = CollisionWorld(robot)
    q = robot.q_home.copy()
    q[2] = np.pi  # elbow fully folded: forearm through the upper arm / base
    report = world.clearance(q)
    assert report.in_collision and report.self_collision


def test_tool_inside_box_fixture_collides(robot: RobotModel) -> None:
    T = grasp_yaw_candidates(p(0.0, 0.05, 0.02), np.array([1.0, 0.0, 0.0]))[0]
    res = solve_ik(robot, T)
    assert res.converged
    inside = box((-0.04, 0.01, 0.0), (0.04, 0.09, 0.06))  # encloses the fingertips
    world = CollisionWorld(robot, board=BOARD, fixture_pieces=[("crate", inside)])
    report = world.clearance(res.q)
    assert report.in_collision and not report.self_collision
    assert report.min_clearance_m <= 0.0 and report.closest[1].startswith("crate")
    clear = CollisionWorld(robot, board=BOARD, fixture_pieces=FIXTURES)
    T_up = T.copy()
    T_up[:3, 3] = [0.0, 0.12, 0.15]
    up = solve_ik(robot, T_up, q_init=res.q)
    report_up = clear.clearance(up.q)
    assert up.converged and not report_up.in_collision and report_up.min_clearance_m > 0.05


def test_tool_through_board_collides(robot: RobotModel) -> None:
    T = grasp_yaw_candidates(p(0.0, 0.05, -0.02), np.array([1.0, 0.0, 0.0]))[0]
    res = solve_ik(robot, T)
    assert res.converged
    world = CollisionWorld(robot, board=BOARD)
    assert ("gripper_finger_left", "board") in world.colliding_pairs(res.q)


def test_segment_samples_respect_step() -> None:
    qs = segment_samples(np.zeros(6), np.full(6, 0.1), max_step_rad=0.02)
    assert len(qs) == 6
    assert np.max(np.abs(np.diff(np.array(qs), axis=0))) <= 0.02 + 1e-12


def test_closing_axis_is_horizontal_and_perpendicular() -> None:
    rng = np.random.default_rng(0)
    for t in rng.normal(size=(20, 3)):
        c = closing_axis(t)
        assert abs(c[2]) < 1e-12 and abs(np.linalg.norm(c) - 1.0) < 1e-12
        assert abs(c @ np.array([t[0], t[1], 0.0])) < 1e-9
    np.testing.assert_allclose(closing_axis(np.array([0.0, 0.0, 1.0])), [1.0, 0.0, 0.0])


def _steps() -> tuple[Step, ...]:
    return (
        Step("s1", Point(p(-0.10, 0.0), np.array([0.0, 1.0, 0.0])), Point(p(0.10, -0.05))),
        Step(
            "s2",
            Point(p(0.05, 0.10), np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)),
            Point(p(-0.12, 0.12), np.array([1.0, 0.0, 0.0])),
        ),
        Step(
            "s3",
            Point(p(0.0, -0.10), np.array([1.0, 0.0, 0.0])),
            Point(p(0.15, 0.0), np.array([0.0, 1.0, 0.0])),
        ),
    )


def test_plan_motions_collision_free(robot: RobotModel) -> None:
    options = MotionOptions()
    plan = plan_motions(robot, Plan(_steps()), Scene(), fixture_pieces=FIXTURES, options=options)
    assert [m.step_name for m in plan.steps] == ["s1", "s2", "s3"]
    world = CollisionWorld(robot, board=BOARD, fixture_pieces=FIXTURES)
    safe_z = 0.06 + options.clearance_m
    tip_z = options.grasp_board_clearance_m  # cable centre 3 mm, radius 3 mm: tips at 1.5 mm
    follower = MotionFollower(robot, Scene(), fixture_pieces=FIXTURES, options=options)
    for motion, step in zip(plan.steps, _steps(), strict=True):
        names = [w.name for w in motion.waypoints if w.name != "via"]
        carries = names.count("carry")
        assert carries >= 1
        assert names == ["pre_grasp", "grasp", "close", *["carry"] * carries, "open", "retreat"]
        assert set(names) == set(WAYPOINT_NAMES)
        by_name = {w.name: w for w in motion.waypoints}  # the last carry is the release
        for name, point in (("grasp", step.pick.position_m), ("carry", step.place.position_m)):
            np.testing.assert_allclose(by_name[name].T_world_tcp[:2, 3], point[:2], atol=1e-4)
            assert by_name[name].T_world_tcp[2, 3] < point[2] + 0.0011  # under the centre line
        assert abs(by_name["grasp"].T_world_tcp[2, 3] - tip_z) < 1e-4
        for name in ("pre_grasp", "retreat"):
            assert abs(by_name[name].T_world_tcp[2, 3] - safe_z) < 1e-4
        # the arm runs the modelled gripper's motion: every carry knot is a knot of it, lowered
        # by the grasp's offset from the cable centre line
        knots = follower.modelled_motion(step).carry_m
        offset = step.pick.position_m[2] - tip_z
        tcp = np.array([w.T_world_tcp[:3, 3] for w in motion.waypoints if w.name == "carry"])
        for point in tcp:
            gaps = np.linalg.norm(knots[1:] - (point + [0.0, 0.0, offset]), axis=1)
            assert gaps.min() < 1e-4
        tool_y = by_name["grasp"].T_world_tcp[:3, 1]  # fingers close across the tangent
        assert abs(tool_y @ step.pick.tangent) < 1e-3
        for w in motion.waypoints:
            assert w.T_world_tcp[2, 2] < -0.9999  # top-down
            assert w.min_clearance_m >= 0.0
            np.testing.assert_allclose(robot.fk(w.q), w.T_world_tcp, atol=1e-9)
        for name, seg in motion.segments:  # straight, continuous, tool down while holding
            if seg.kind == "line":
                assert seg.max_deviation_m <= options.line.max_deviation_m
                assert seg.max_joint_step_rad <= options.line.max_knot_joint_step_rad
            if seg.holding:
                assert seg.max_tool_tilt_rad <= options.max_tool_tilt_rad, name
            assert seg.min_clearance_m >= seg.clearance_bound_m > 0.0
    q = plan.q_path()
    assert np.max(np.abs(q)) <= 2 * np.pi
    for a, b in zip(q[:-1], q[1:], strict=True):  # an independent dense check of every knot gap
        for s in segment_samples(a, b, max_step_rad=0.005):
            assert not world.in_collision(s)
    assert 0.0 < plan.min_clearance_m <= tip_z + 1e-4


def test_plan_motions_is_deterministic(robot: RobotModel) -> None:
    a = plan_motions(robot, Plan(_steps()[:1]), Scene(), fixture_pieces=FIXTURES)
    b = plan_motions(robot, Plan(_steps()[:1]), Scene(), fixture_pieces=FIXTURES)
    for wa, wb in zip(a.steps[0].waypoints, b.steps[0].waypoints, strict=True):
        np.testing.assert_array_equal(wa.q, wb.q)


def test_unreachable_place_names_step_and_waypoint(robot: RobotModel) -> None:
    steps = (Step("too far", Point(p(0.0, 0.0), np.array([1.0, 0.0, 0.0])), Point(p(2.0, 0.0))),)
    options = MotionOptions(branch_attempts=2)
    with pytest.raises(MotionPlanningError) as info:
        plan_motions(robot, Plan(steps), Scene(), options=options)
    err = info.value
    assert err.step == "too far" and err.waypoint == "carry"
    assert "'too far'" in str(err) and "unreachable" in str(err)
    assert err.best is None or not err.best.converged


def test_a_repeated_refusal_is_the_same_error_without_planning(robot: RobotModel) -> None:
    """The follower's memory of refusals answers as planning again would, and forgets on moves."""
    step = Step("too far", Point(p(0.0, 0.0), np.array([1.0, 0.0, 0.0])), Point(p(2.0, 0.0)))
    options = MotionOptions(branch_attempts=2)
    tangent = np.array([1.0, 0.0, 0.0])

    def refusal(follower: MotionFollower) -> MotionPlanningError:
        with pytest.raises(MotionPlanningError) as info:
            follower.follow("a1", follower.modelled_motion(step), grasp_tangent=tangent)
        return info.value

    follower = MotionFollower(robot, Scene(), options=options)
    first = refusal(follower)
    solves = follower.planner.ik_solves
    again = refusal(follower)
    assert follower.planner.ik_solves == solves  # answered from memory: nothing was solved
    fresh = refusal(MotionFollower(robot, Scene(), options=options))  # no memory: planned
    for err in (again, fresh):
        assert (err.step, err.waypoint, err.reason, str(err)) == (
            first.step, first.waypoint, first.reason, str(first)
        )  # fmt: skip
    follower.reset()  # a new trial starts with no memory
    refusal(follower)
    assert follower.planner.ik_solves > solves


def test_pick_inside_fixture_is_reported(robot: RobotModel) -> None:
    steps = (Step("buried", Point(p(0.0, 0.0), np.array([1.0, 0.0, 0.0])), Point(p(0.1, 0.0))),)
    options = MotionOptions(branch_attempts=2)
    with pytest.raises(MotionPlanningError) as info:
        plan_motions(robot, Plan(steps), Scene(), fixture_pieces=FIXTURES, options=options)
    # no gripper can grasp there: the fingers' room is inside the fixture
    assert info.value.waypoint == "motion" and "no gripper can grasp" in str(info.value)


def test_scene_base_pose_is_used(robot: RobotModel) -> None:
    T_world_base = robot.T_world_base.copy()
    T_world_base[0, 3] += 0.02
    plan = plan_motions(robot, Plan(_steps()[:1]), Scene(T_world_base=T_world_base))
    np.testing.assert_allclose(plan.T_world_base, T_world_base)
    grasp = {w.name: w for w in plan.steps[0].waypoints}["grasp"]
    moved = robot.with_base(T_world_base)
    np.testing.assert_allclose(moved.fk(grasp.q)[:2, 3], _steps()[0].pick.position_m[:2], atol=1e-4)


def test_grasps_on_the_home_branch_are_tried_first(robot: RobotModel) -> None:
    # with the tool down, each arm branch reaches only an annulus about the base, and a held
    # cable cannot change branch: the grasp IK solutions on the home configuration's elbow and
    # wrist branch come before every other one, whatever the previous configuration
    from polyroute.robot.planner import same_branch

    follower = MotionFollower(robot, Scene(), fixture_pieces=FIXTURES)
    base = robot.T_world_base[:3, 3]
    flipped = robot.q_home.copy()
    flipped[3:6] = flipped[3:6] + np.array([np.pi, 0.0, np.pi])
    flipped[4] = -flipped[4]
    assert same_branch(robot.q_home, robot.q_home) and not same_branch(robot.q_home, flipped)
    seen_other = 0
    for x, y in ((0.0, 0.22), (0.08, 0.26), (-0.1, 0.3)):
        grasp = base + np.array([x, y, 0.0])
        grasp[2] = 0.0015
        picks = grasp_yaw_candidates(grasp, np.array([1.0, 0.0, 0.0]))
        keys = follower.planner.grasp_keys(picks, flipped, [])
        tiers = [next(k for k, T in enumerate(picks) if T is pick) // 2 for pick, _ in keys]
        home = [same_branch(r.q, robot.q_home) for _, r in keys]
        assert any(home)
        assert tiers == sorted(tiers)  # the grasp poses' tiers in order
        for tier in set(tiers):
            ours = [h for t, h in zip(tiers, home, strict=True) if t == tier]
            assert ours == sorted(ours, reverse=True)  # home-branch solutions first
        seen_other += not all(home)
    assert seen_other  # the other branches are found too, later
