"""Grasps, places and carried paths a gripper and an arm can make.

- A grasp needs the fingers' room seen from above: a point under a bridge deck has none.
- With a robot base's disk (:class:`KeepOut`), grasps, places and the carried path keep out of
  it (the arm folds on itself over its own base).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_manipulation import random_pair

from polyroute.graph import KeepOut
from polyroute.moves.outside import kept_out_cell_place, round_disk
from polyroute.moves.points import Graspable, end_grasp, fixture_clearance_m
from polyroute.transforms import inverse, pose_matrix, transform_points


def test_a_point_under_a_deck_has_no_room_for_the_fingers(nist) -> None:
    # every tunnel cell of the board lies under a bridge deck: the fingers coming down from
    # above meet the deck there, so the clearance a grasp needs is none
    graph = nist.graph
    tunnels = sorted(graph.tunnel_vertices)
    assert tunnels
    points = np.array([graph.representative_point(v, height_m=0.003) for v in tunnels])
    assert (fixture_clearance_m(graph, points) <= 0.0).all()


def _disk_and_graph(centre, radius_m, yaw):
    T = pose_matrix([0.1, -0.2, 0.05], [0.0, 0.0, yaw])
    return KeepOut((float(centre[0]), float(centre[1])), float(radius_m)), SimpleNamespace(
        T_world_board=T
    )


def _segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    ab = b - a
    t = np.clip((c - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return float(np.linalg.norm(a + t * ab - c))


_xy = st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4))


@settings(max_examples=300, deadline=None)
@given(
    centre=_xy,
    radius_m=st.floats(0.02, 0.3),
    yaw=st.floats(-np.pi, np.pi),
    points=st.lists(_xy, min_size=2, max_size=7),
)
def test_a_carried_path_goes_round_the_base(centre, radius_m, yaw, points) -> None:
    """Against the definition: with both ends out of the disk, every leg of the path stays out
    of it (within the rim polygon's chord sag) and no via point lies in it; a path that never
    came near it is unchanged."""
    disk, graph = _disk_and_graph(centre, radius_m, yaw)
    board = np.array([[x, y, 0.003 + 0.01 * k] for k, (x, y) in enumerate(points)])
    c = np.asarray(disk.centre_board_m)
    board = board[np.hypot(*(board[:, :2] - c).T) >= radius_m]
    if len(board) < 2:
        return
    world = transform_points(graph.T_world_board, board)
    via = round_disk(graph, world[0], tuple(world[1:-1]), world[-1], disk)
    path = transform_points(inverse(graph.T_world_board), np.array([world[0], *via, world[-1]]))
    sag = (radius_m + 0.005) * (1 - np.cos(np.deg2rad(5.0)))
    for a, b in zip(path[:-1], path[1:], strict=True):
        assert _segment_distance(a[:2], b[:2], c) >= radius_m - sag - 1e-9
    if len(path) > 2:
        assert disk.outside(path[1:-1]).all()
    clear = all(_segment_distance(a[:2], b[:2], c) >= radius_m for a, b in
                zip(board[:-1], board[1:], strict=True))  # fmt: skip
    if clear:
        np.testing.assert_allclose(np.array(via).reshape(-1, 3), world[1:-1], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    cell_index=st.integers(0, 10_000),
    offset=st.tuples(st.floats(-0.06, 0.06), st.floats(-0.06, 0.06)),
    radius_m=st.floats(0.01, 0.2),
)
def test_a_place_in_the_disk_moves_within_its_cell(nist, cell_index, offset, radius_m) -> None:
    """The place found lies in the same cell, out of the disk, clear of every fixture piece;
    ``None`` only when no point of a 5 mm grid over the cell out of the disk is clear."""
    graph = nist.graph
    vertex = cell_index % graph.n_cells
    place = graph.representative_point(vertex, height_m=0.003)
    p = transform_points(inverse(graph.T_world_board), place[None])[0]
    disk = KeepOut((float(p[0] + offset[0]), float(p[1] + offset[1])), radius_m)
    found = kept_out_cell_place(graph, place, vertex, disk, clear_m=0.005, room_m=0.02)
    if not disk.outside(p[None])[0] and found is not None:
        q = transform_points(inverse(graph.T_world_board), found[None])[0]
        assert disk.outside(q[None])[0]
        assert graph.cells[vertex].contains(found[None])[0]
        assert fixture_clearance_m(graph, found[None])[0] >= 0.005
        assert abs(q[2] - p[2]) < 1e-9
    elif disk.outside(p[None])[0]:
        np.testing.assert_allclose(found, place)
    else:
        # nothing: no point of a 5 mm grid over the cell's box (board frame) in the cell and out
        # of the disk is clear of the fixtures
        to_board = inverse(graph.T_world_board)
        corners = transform_points(to_board, graph.cells[vertex].vertices_m)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        xs, ys = (np.arange(lo[k], hi[k] + 0.0025, 0.005) for k in (0, 1))
        grid = np.array([[x, y, p[2]] for x in xs for y in ys])
        world = transform_points(graph.T_world_board, grid)
        ok = graph.cells[vertex].contains(world) & disk.outside(grid)
        assert not (fixture_clearance_m(graph, world[ok]) >= 0.005).any()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 5000), radius_m=st.floats(0.05, 0.3), side=st.sampled_from([-1, 1]))
def test_grasps_keep_out_of_the_base(nist, seed, radius_m, side) -> None:
    graph = nist.graph
    config, _ = random_pair(graph, seed)
    disk = KeepOut((0.0, side * 0.19), radius_m)
    grasp = Graspable(config, graph, disk)
    board = transform_points(inverse(graph.T_world_board), config.samples_m)
    expected = graph.graspable_mask[config.sample_vertices + 1] & (
        np.hypot(board[:, 0], board[:, 1] - side * 0.19) >= radius_m
    )
    np.testing.assert_array_equal(grasp.eligible, expected)
    if expected.any():
        for end in ("head", "tail"):
            point, _ = end_grasp(config, graph, end, keep_out=disk)
            assert expected[point.sample]


def test_an_end_under_a_deck_is_grasped_where_the_fingers_have_room(nist) -> None:
    # a cable whose head lies under a bridge deck: the grasp is the sample nearest the head
    # out of the tunnel with room for open fingers, not the first one out at the mouth
    from polyroute.encoding import encode
    from polyroute.errors import EncodingError
    from polyroute.moves.geometry import _Realiser
    from polyroute.moves.points import GRIPPER_ROOM_M

    graph = nist.graph
    tunnel = next(v for v in sorted(graph.tunnel_vertices) if not graph.graspable_mask[v + 1])
    under = graph.representative_point(tunnel, height_m=0.003)
    cable = None
    for way in ([0.0, 0.08, 0.0], [0.0, -0.08, 0.0], [0.08, 0.0, 0.0], [-0.08, 0.0, 0.0]):
        try:  # straight out of a mouth along the tunnel, across the open board
            cable = encode(np.linspace(under, under + np.array(way), 60), graph)
            break
        except EncodingError:  # through a bridge leg: the other way
            continue
    assert cable is not None
    assert graph.is_tunnel(int(cable.sample_vertices[0]))
    move = SimpleNamespace(end="head", goal=(), reversed=False, steps=())
    pick, end, arc_m = _Realiser(move, graph, cable, None, 0, 0.003)._tip_pick()
    room = fixture_clearance_m(graph, cable.samples_m)
    eligible = graph.graspable_mask[cable.sample_vertices + 1]
    roomy = np.flatnonzero(eligible & (room >= GRIPPER_ROOM_M))
    assert end is None and len(roomy)
    assert pick.sample == roomy[0]  # the nearest to the head with room
    first_out = int(np.flatnonzero(eligible)[0])
    assert room[first_out] < GRIPPER_ROOM_M <= room[pick.sample]  # the mouth has none
    assert arc_m == pytest.approx(cable.arc_length_m[pick.sample] - cable.arc_length_m[0])
