"""Portals across thin gaps: a decomposition that cut a sliver away leaves its neighbours a hair
apart (or a mesh backend leaves them overlapping by a hair), and they stay adjacent unless
fixture material fills the gap (issue 13, item 1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from polyroute.decomposition.base import ConvexCell, Decomposition
from polyroute.graph import build_graph
from polyroute.scene import scene_from_dict
from polyroute.tolerances import TOL

SCENE = scene_from_dict({"board": {"size_m": [0.1, 0.1]}, "work_volume": {"height_m": 0.05}})


def _box(lo: list[float], hi: list[float], *, tilt: float = 0.0) -> ConvexCell:
    """An axis-aligned box; ``tilt`` moves its +x face's top edge by that much along x [m]."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    points = np.array(
        [[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=float
    )
    points[(points[:, 0] == x1) & (points[:, 2] == z1), 0] += tilt
    return ConvexCell.from_points(points)


def _graph(cells: list[ConvexCell], pieces: tuple = ()) -> object:
    return build_graph(Decomposition(tuple(cells), pieces, "test", 0.0), SCENE)


@settings(max_examples=40, deadline=None)
@given(gap_m=st.floats(-3e-3, 3e-3), tilt_m=st.floats(-1e-4, 1e-4))
def test_cells_a_thin_free_gap_apart_or_overlapping_are_adjacent(gap_m: float, tilt_m: float):
    """Against the plain rule: adjacent exactly when the right cell's face lies within
    ``portal_gap_m`` of the left cell's, beyond it (a gap) or inside it (a thin overlap, as
    CoACD leaves them), the faces up to 5 mrad from opposite."""
    left = _box([-0.02, -0.01, 0.0], [0.0, 0.01, 0.02], tilt=tilt_m)
    right = _box([gap_m + max(tilt_m, 0.0), -0.01, 0.0], [0.02, 0.01, 0.02])
    nearest_m, widest_m = gap_m, gap_m + abs(tilt_m)  # of the right face from the left one
    graph = _graph([left, right])
    expected = -TOL.portal_gap_m <= nearest_m and widest_m <= TOL.portal_gap_m
    if min(abs(widest_m - TOL.portal_gap_m), abs(nearest_m + TOL.portal_gap_m)) < 1e-7:
        return  # on the boundary, rounding decides
    assert graph.has_edge(0, 1) == expected, (gap_m, tilt_m)


def test_cells_overlapping_in_a_thin_slab_share_a_portal_in_its_middle() -> None:
    """Two cells overlapping by 6.6 um along nearly opposite faces (0.16 mrad apart), as found
    on a random leaning-loop work cell: a cable crossing there used to be refused as a jump."""
    left = _box([-0.02, -0.01, 0.0], [0.0, 0.01, 0.02], tilt=3.2e-6)
    right = _box([-6.6e-6, -0.01, 0.0], [0.02, 0.01, 0.02])
    portal = _graph([left, right]).portal(0, 1)
    assert portal.gap_m == 0.0 and portal.area_m2 == pytest.approx(0.02 * 0.02, rel=1e-3)
    board = np.linalg.inv(SCENE.T_world_board) @ np.append(portal.centre_m, 1.0)
    assert -6.6e-6 < board[0] < 3.2e-6


def test_a_gap_portal_lies_in_the_middle_of_the_gap() -> None:
    graph = _graph(
        [_box([-0.02, -0.01, 0.0], [0.0, 0.01, 0.02]), _box([5e-5, -0.01, 0.0], [0.02, 0.01, 0.02])]
    )
    portal = graph.portal(0, 1)
    assert portal.gap_m == pytest.approx(5e-5, abs=1e-9)
    centre = portal.centre_m
    board = np.linalg.inv(SCENE.T_world_board) @ np.append(centre, 1.0)
    assert board[0] == pytest.approx(2.5e-5, abs=1e-9)


def test_a_thin_wall_in_the_gap_is_no_portal() -> None:
    """The same 80 um gap, filled by a fixture sheet: the cells on its two sides are apart."""
    left = _box([-0.02, -0.01, 0.0], [0.0, 0.01, 0.02])
    right = _box([8e-5, -0.01, 0.0], [0.02, 0.01, 0.02])
    sheet = _box([1e-5, -0.02, 0.0], [7e-5, 0.02, 0.03])
    assert _graph([left, right]).has_edge(0, 1)
    assert not _graph([left, right], (("sheet", sheet),)).has_edge(0, 1)


@pytest.mark.parametrize("sheet_x_m", [(2e-5, 2e-4), (6e-4, 7.9e-4), (0.0, 8e-4)])
def test_fixture_material_anywhere_between_the_faces_blocks_the_portal(sheet_x_m) -> None:
    """A 0.8 mm gap (a cut-away sliver); a sheet hugging either face, or filling the gap, parts
    the two cells, though it misses the gap's middle plane."""
    left = _box([-0.02, -0.01, 0.0], [0.0, 0.01, 0.02])
    right = _box([8e-4, -0.01, 0.0], [0.02, 0.01, 0.02])
    sheet = _box([sheet_x_m[0], -0.02, 0.0], [sheet_x_m[1], 0.02, 0.03])
    assert _graph([left, right]).portal(0, 1).gap_m == pytest.approx(8e-4)
    assert not _graph([left, right], (("sheet", sheet),)).has_edge(0, 1)


def test_a_post_in_the_gap_leaves_the_portal_round_it() -> None:
    """Fixture material in part of the gap cuts its shadow out of the portal, no more."""
    left = _box([-0.02, -0.01, 0.0], [0.0, 0.01, 0.02])
    right = _box([8e-4, -0.01, 0.0], [0.02, 0.01, 0.02])
    post = _box([1e-4, -0.002, 0.0], [3e-4, 0.002, 0.03])
    portal = _graph([left, right], (("post", post),)).portal(0, 1)
    assert portal.area_m2 == pytest.approx(0.02 * 0.02 - 0.004 * 0.02, rel=1e-6)


def test_a_cable_crossing_a_corner_gap_walks_through_a_cell_beside_it() -> None:
    """Four cells round a point, each 50 um off it (the gaps a mesh backend leaves where it cut
    slivers away): the two diagonal ones share no face, and a cable from one to the other
    crosses where no cell is. It takes a cell beside the gap instead of being refused."""
    from polyroute.encoding import encode

    g = 5e-5
    south_west = _box([-0.02, -0.02, 0.0], [0.0, 0.0, 0.02])
    north_east = _box([g, g, 0.0], [0.02, 0.02, 0.02])
    south_east = _box([g, -0.02, 0.0], [0.02, 0.0, 0.02])
    north_west = _box([-0.02, g, 0.0], [0.0, 0.02, 0.02])
    graph = _graph([south_west, north_east, south_east, north_west])
    assert not graph.has_edge(0, 1) and graph.has_edge(0, 2) and graph.has_edge(2, 1)
    lift = SCENE.T_world_board[:3, 3] + [0.0, 0.0, 0.0]
    cable = np.array([[-0.005, -0.005, 0.003], [0.005 + g, 0.005 + g, 0.003]]) + lift
    walk = encode(cable, graph).vertices
    assert walk[0] == 0 and walk[-1] == 1 and len(walk) == 3 and walk[1] in (2, 3), walk
