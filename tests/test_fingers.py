"""Room for the fingers: the held point rises over every piece within the fingers' reach."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from robot_stubs import box
from shapely.geometry import MultiPoint, Point

from polyroute.errors import MotionError
from polyroute.motion import Footprints
from polyroute.motion.fingers import lift_for_fingers

R = 0.003
REACH, CLEAR = 0.016, 0.003
PIECES = [
    ("post", box((0.0, 0.0, 0.0), (0.01, 0.01, 0.03))),
    ("clip_base", box((0.05, -0.01, 0.0), (0.07, 0.01, 0.004))),
    ("deck", box((-0.06, -0.02, 0.02), (-0.03, 0.02, 0.025))),
]
FEET = Footprints(PIECES, np.eye(4), R)
OUTLINES = [MultiPoint(p.vertices_m[:, :2]).convex_hull for _, p in PIECES]
TOPS = [float(p.vertices_m[:, 2].max()) for _, p in PIECES]


def _dense(points: np.ndarray, step: float = 5e-4) -> np.ndarray:
    rows = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        rows.append(a + np.arange(1, n + 1)[:, None] / n * (b - a))
    return np.vstack(rows)


def _fingers_clear(point: np.ndarray) -> bool:
    """Independent check: every piece within reach lies under the fingertips (shapely)."""
    xy = Point(point[0], point[1])
    return all(
        o.distance(xy) > REACH - 1e-9 or point[2] - R >= top + CLEAR - 2e-3
        for o, top in zip(OUTLINES, TOPS, strict=True)
    )


def test_a_path_far_from_every_piece_is_unchanged():
    path = np.array([[0.0, -0.1, R], [0.0, -0.1, 0.02], [0.1, -0.1, 0.02], [0.1, -0.1, R]])
    np.testing.assert_array_equal(
        lift_for_fingers(path, FEET, reach_m=REACH, clearance_m=CLEAR), path
    )
    assert lift_for_fingers(path, FEET, reach_m=0.0, clearance_m=CLEAR) is path  # point gripper


def test_passing_a_post_lifts_the_fingers_over_it_and_the_grasp_stays():
    path = np.array([[0.005, -0.06, R], [0.005, -0.03, R], [0.025, 0.005, R], [0.005, 0.06, R]])
    out = lift_for_fingers(path, FEET, reach_m=REACH, clearance_m=CLEAR)
    np.testing.assert_array_equal(out[0], path[0])
    assert out[:, 2].max() >= TOPS[0] + CLEAR + R - 1e-9
    assert all(_fingers_clear(p) for p in _dense(out)[1:])
    assert len(out) < 40  # only the knots the profile needs


def test_the_fingers_never_go_under_a_deck():
    path = np.array([[-0.045, -0.06, R], [-0.045, 0.06, R]])  # the cable would pass under it
    out = lift_for_fingers(path, FEET, reach_m=REACH, clearance_m=CLEAR)
    under = _dense(out)
    beneath = np.abs(under[:, 1]) < 0.02
    assert (under[beneath, 2] - R >= TOPS[2] + CLEAR - 1e-9).all()  # over the deck instead


def test_a_grasp_with_a_piece_over_the_fingertips_is_refused():
    for grasp in ([0.015, 0.005, R], [-0.045, 0.0, R]):  # beside the post, under the deck
        path = np.array([grasp, [0.2, 0.2, 0.05]])
        with pytest.raises(MotionError, match="no gripper can grasp"):
            lift_for_fingers(path, FEET, reach_m=REACH, clearance_m=CLEAR)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 100_000))
def test_random_paths_are_never_lowered_and_leave_the_fingers_room(seed):
    rng = np.random.default_rng(seed)
    start = np.array([rng.uniform(-0.1, 0.1), -0.12, R])  # a free grasp
    middle = np.column_stack([rng.uniform(-0.1, 0.1, (3, 2)), rng.uniform(R, 0.04, 3)])
    path = np.vstack([start, middle])
    out = lift_for_fingers(path, FEET, reach_m=REACH, clearance_m=CLEAR)
    np.testing.assert_array_equal(out[0], start)
    np.testing.assert_allclose(out[-1, :2], path[-1, :2], atol=1e-9)
    dense_in, dense_out = _dense(path), _dense(out)
    assert all(_fingers_clear(p) for p in dense_out[1:])
    # never lower: each input sample has an output point above it within the tolerance
    for p in dense_in[1:]:
        near = dense_out[np.linalg.norm(dense_out[:, :2] - p[:2], axis=1) < 2e-3]
        assert len(near) and near[:, 2].max() >= p[2] - 6e-4


def test_a_cable_lying_on_a_platform_can_be_grasped_and_is_lifted_off_it():
    # the cable rests on a 4 cm platform: the platform is below the fingertips at the grasp
    # (they close at the cable's bottom, on its top), while a post beside the cable is not
    platform = box((0.1, 0.1, 0.0), (0.2, 0.2, 0.04))
    post = box((0.17, 0.17, 0.04), (0.18, 0.18, 0.07))
    feet = Footprints([("platform", platform), ("post", post)], np.eye(4), R)
    on_top = 0.04 + R
    assert feet.support_top(np.array([0.12, 0.12, on_top])) == pytest.approx(0.04)
    assert feet.support_top(np.array([0.12, 0.12, on_top - 0.005])) == 0.0  # sunk into it: none
    assert feet.support_top(np.array([0.3, 0.3, R])) == 0.0  # the board
    path = np.array([[0.12, 0.12, on_top], [0.12, 0.12, 0.06], [0.3, 0.12, 0.06], [0.3, 0.12, R]])
    out = lift_for_fingers(path, feet, reach_m=REACH, clearance_m=CLEAR)
    np.testing.assert_array_equal(out[0], path[0])
    # once it leaves the grasp's vertical, the held point keeps the fingertips CLEAR above the
    # platform wherever it is within the fingers' reach (independent shapely check)
    outline = MultiPoint(platform.vertices_m[:, :2]).convex_hull
    moved = [p for p in _dense(out) if np.hypot(*(p[:2] - path[0, :2])) > 1e-3]
    assert moved
    for p in moved:
        if outline.distance(Point(p[0], p[1])) <= REACH - 1e-9:
            assert p[2] - R >= 0.04 + CLEAR - 2e-3
    with pytest.raises(MotionError, match="'post'"):  # hard by the post on the platform
        lift_for_fingers(np.array([[0.165, 0.175, on_top], [0.12, 0.12, 0.08]]), feet,
                         reach_m=REACH, clearance_m=CLEAR)  # fmt: skip
