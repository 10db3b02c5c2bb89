"""Robot stage: model loading, FK/IK round trips, Jacobian, errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from polyroute.errors import NotFoundError, RobotError  # noqa: E402
from polyroute.robot import (  # noqa: E402
    UR3,
    FrameNotFoundError,
    IKOptions,
    NoSolutionFound,
    RobotModel,
    grasp_yaw_candidates,
    solve_ik,
)
from polyroute.robot.model import UR3_URDF, example_robot_data_dir  # noqa: E402


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return UR3()


def _pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    pos = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    cos = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
    return pos, float(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_ur3_model_has_tcp_and_gripper(robot: RobotModel) -> None:
    assert robot.nq == 6
    assert "tcp" in robot.frame_names and "tool0" in robot.frame_names
    names = [g.name for g in robot.collision_model.geometryObjects]
    assert {"gripper_palm", "gripper_finger_left", "gripper_finger_right"} <= set(names)
    q = robot.q_home
    T_tool, T_tcp = robot.fk(q, "tool0"), robot.fk(q, "tcp")
    # the TCP is tcp_offset_m along tool0's z axis
    expected = T_tool[:3, 3] + robot.gripper.tcp_offset_m * T_tool[:3, 2]
    np.testing.assert_allclose(T_tcp[:3, 3], expected, atol=1e-12)
    np.testing.assert_allclose(T_tcp[:3, :3], T_tool[:3, :3], atol=1e-12)


def test_base_pose_moves_fk(robot: RobotModel) -> None:
    T = np.eye(4)
    T[:3, 3] = [0.5, -0.2, 0.1]
    moved = robot.with_base(T @ robot.T_world_base)
    np.testing.assert_allclose(moved.fk(robot.q_home), T @ robot.fk(robot.q_home), atol=1e-12)


def test_ik_round_trip_random_fk_targets(robot: RobotModel) -> None:
    rng = np.random.default_rng(7)
    n, solved = 60, 0
    for _ in range(n):
        T = robot.fk(rng.uniform(robot.q_lower, robot.q_upper))
        res = solve_ik(robot, T)
        if res.converged:
            solved += 1
            pos, rot = _pose_error(robot.fk(res.q), T)
            assert pos < 1e-4 and rot < np.radians(0.1)
            assert robot.within_limits(res.q)
    assert solved >= 0.97 * n  # measured: 300/300 with the default options


def test_ik_top_down_board_grid(robot: RobotModel) -> None:
    # The bundled board: x, y in [-0.19, 0.19] m, base 0.30 m behind its centre. The two rows
    # nearest the base and the far corners are at the edge of the UR3's top-down reach.
    grid = np.linspace(-0.19, 0.19, 5)
    heights = (0.005, 0.04, 0.08)
    n = solved = 0
    for x, y, h in itertools.product(grid, grid, heights):
        n += 1
        for T in grasp_yaw_candidates(np.array([x, y, h]), np.array([1.0, 0.3, 0.0])):
            res = solve_ik(robot, T)
            if res.converged:
                pos, rot = _pose_error(robot.fk(res.q), T)
                assert pos < 1e-4 and rot < np.radians(0.1)
                assert robot.fk(res.q)[2, 2] < -0.9999  # tool z points down
                solved += 1
                break
    assert solved >= 0.93 * n  # measured: 72/75; (0, -0.19) is 0.11 m from the base: too close


def test_ik_seeded_from_previous_stays_close(robot: RobotModel) -> None:
    T = grasp_yaw_candidates(np.array([0.0, 0.05, 0.05]), np.array([1.0, 0.0, 0.0]))[0]
    first = solve_ik(robot, T)
    T2 = T.copy()
    T2[2, 3] += 0.03
    second = solve_ik(robot, T2, q_init=first.q)
    assert first.converged and second.converged
    assert np.max(np.abs(second.q - first.q)) < 0.3  # no branch flip for a 3 cm lift


def test_ik_is_deterministic(robot: RobotModel) -> None:
    T = robot.fk(np.array([0.3, -1.0, 1.2, -1.5, -1.2, 0.4]))
    a, b = solve_ik(robot, T), solve_ik(robot, T)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.iterations == b.iterations


def test_unreachable_target_strict_raises(robot: RobotModel) -> None:
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.0]
    res = solve_ik(robot, T, options=IKOptions(max_restarts=2))
    assert not res.converged and res.error_pos_m > 1.0
    with pytest.raises(NoSolutionFound) as info:
        solve_ik(robot, T, options=IKOptions(max_restarts=2), strict=True)
    assert len(info.value.results) == 3
    assert "no solution" in str(info.value)
    assert isinstance(info.value, RobotError)


def test_frame_jacobian_matches_finite_differences(robot: RobotModel) -> None:
    import pinocchio as pin

    rng = np.random.default_rng(3)
    for frame in ("tcp", "tool0"):
        q = rng.uniform(-2.0, 2.0, robot.nq)
        J = robot.frame_jacobian(q, frame)
        T0 = pin.SE3(robot.T_base_world @ robot.fk(q, frame))
        eps = 1e-6
        J_fd = np.zeros_like(J)
        for k in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[k] = eps
            T1 = pin.SE3(robot.T_base_world @ robot.fk(q + dq, frame))
            J_fd[:, k] = pin.log6(T0.actInv(T1)).vector / eps  # body twist, LOCAL frame
        np.testing.assert_allclose(J, J_fd, atol=1e-5)


def test_missing_urdf_is_robot_error(tmp_path) -> None:
    with pytest.raises(RobotError, match="URDF file not found"):
        RobotModel.from_urdf(tmp_path / "nope.urdf")


def test_unknown_tool_frame_lists_valid_frames() -> None:
    robots = example_robot_data_dir()
    with pytest.raises(FrameNotFoundError) as info:
        RobotModel.from_urdf(
            robots / UR3_URDF, package_dirs=(robots.parent.parent,), tool_frame="flange"
        )
    assert isinstance(info.value, NotFoundError) and isinstance(info.value, RobotError)
    assert "'flange'" in str(info.value) and "tool0" in str(info.value)


def test_unknown_fk_frame(robot: RobotModel) -> None:
    with pytest.raises(FrameNotFoundError, match="wrist_3_link"):
        robot.fk(robot.q_home, "nope")


def test_bad_target_rejected(robot: RobotModel) -> None:
    with pytest.raises(RobotError):
        solve_ik(robot, np.ones((4, 4)))
    with pytest.raises(RobotError):
        solve_ik(robot, np.eye(4), q_init=np.zeros(3))
