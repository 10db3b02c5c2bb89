"""Free space thinner than the minimum cell width: thin faces join a neighbour, thin arms move or
are cut, fixtures that almost touch make no sliver cells (issue 13, item 1, prism backends)."""

from __future__ import annotations

import audit
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scenes3d import NEAR_MISS_GAP_M, write_near_misses
from shapely.geometry import Polygon, box

from polyroute.decomposition import decompose
from polyroute.decomposition.partition import snap_to_grid
from polyroute.decomposition.thin_parts import merge_thin_faces, opening, trim_thin_arms
from polyroute.encoding import encode
from polyroute.graph import build_graph
from polyroute.scene import load_scene
from polyroute.transforms import transform_points

WIDTH_M = 1e-3
FULL = ((0.0, 0.04, False, False),)
ABOVE_STEP = ((0.005, 0.04, False, False),)


@pytest.fixture(scope="module")
def near_misses(tmp_path_factory):
    return load_scene(write_near_misses(tmp_path_factory.mktemp("near") / "near_misses"))


@pytest.fixture(scope="module", params=["layered", "corners"])
def near_decomposition(request, near_misses):
    return near_misses, decompose(near_misses, backend=request.param, cache=False)


def test_fixtures_that_almost_touch_make_no_sliver_cells(near_decomposition):
    scene, d = near_decomposition
    widths = audit.min_widths_m(d)
    assert widths.min() >= WIDTH_M, [(k, w) for k, w in enumerate(widths) if w < WIDTH_M]


def test_free_space_a_cable_fits_in_stays_covered(near_decomposition):
    """Only free space within the minimum width of a fixture may be left out."""
    scene, d = near_decomposition
    free_world = audit.free_samples(scene, 20000, seed=3)
    free_board = transform_points(np.linalg.inv(scene.T_world_board), free_world)
    clearance = np.min(
        [audit.distance_to_surface_m(f.mesh_board, free_board) for f in scene.fixtures], axis=0
    )
    roomy = free_world[clearance > WIDTH_M]
    assert len(roomy) > 10000
    assert audit.uncovered_fraction(d, roomy) == 0.0


def test_layered_reports_the_slots_it_cut_away(near_misses):
    d = decompose(near_misses, backend="layered", cache=False)
    slot_m3 = NEAR_MISS_GAP_M * 0.04 * 0.03  # between slot_a and slot_b
    assert slot_m3 <= d.report["dropped_thin_gaps_m3"] <= 4 * slot_m3


def test_a_cable_from_over_the_wall_to_over_the_roof_encodes(near_decomposition):
    """The strip between the wall and the roof's edge is too thin to be a cell, but the cells on
    either side of it stay adjacent: a cable lying across it is a walk, not a gap."""
    scene, d = near_decomposition
    graph = build_graph(d, scene)
    y = np.linspace(0.0, 0.028, 141)
    cable = np.column_stack([np.full_like(y, 0.035), y, np.full_like(y, 0.03)])
    world = transform_points(scene.T_world_board, cable)
    assert len(encode(world, graph).vertices) >= 2


def test_a_slot_arm_is_cut_and_a_side_strip_moves_to_the_region_it_widens():
    room = box(0.0, 0.0, 0.02, 0.02)
    slot = box(0.008, 0.02, 0.0083, 0.03)  # 0.3 mm wide, 1 cm deep, nobody beside it
    strip = box(0.02, 0.019, 0.03, 0.0193)  # sticks out of the room, under the step's side
    step = box(0.02, 0.0193, 0.03, 0.03)
    regions = [(shapely.union_all([room, slot, strip]), FULL), (step, ABOVE_STEP)]
    arms = trim_thin_arms(regions, WIDTH_M)
    assert (arms.moved, arms.cut) == (1, 1)
    by_intervals = {intervals: polygon for polygon, intervals in arms.regions}
    assert by_intervals[FULL].symmetric_difference(room).area < 1e-12
    assert abs(by_intervals[ABOVE_STEP].area - step.area - strip.area) < 1e-12
    dropped = slot.area * 0.04 + strip.area * 0.005
    assert abs(arms.dropped_m3 - dropped) < 1e-12


def test_a_thin_face_joins_the_neighbour_whose_free_space_it_holds():
    """Never one with free space the sliver lacks (that would take fixture material in)."""
    wall_top = box(0.0, 0.0, 0.02, 0.004)
    sliver = box(0.0, 0.004, 0.02, 0.0043)
    roof = box(0.0, 0.0043, 0.02, 0.02)
    over_wall = ((0.015, 0.04, False, False),)
    beside = ((0.0, 0.015, True, True), (0.019, 0.04, False, False))
    lower = ((0.0, 0.01, False, False),)
    alone = merge_thin_faces([wall_top, sliver], [over_wall, lower], WIDTH_M)
    assert alone.merged == 0 and alone.intervals[1] == ()
    assert abs(alone.dropped_m3 - sliver.area * 0.01) < 1e-15
    joined = merge_thin_faces([wall_top, sliver, roof], [over_wall, FULL, beside], WIDTH_M)
    assert joined.merged == 1
    assert joined.intervals[1] in (over_wall, beside)
    kept = 0.025 if joined.intervals[1] == over_wall else 0.036
    assert abs(joined.dropped_m3 - sliver.area * (0.04 - kept)) < 1e-12


@settings(max_examples=60, deadline=None)
@given(
    width=st.floats(0.002, 0.05),
    height=st.floats(0.002, 0.05),
    arm_width=st.floats(1e-5, 9e-4),
    arm_length=st.floats(0.001, 0.03),
    at=st.floats(0.0, 1.0),
)
def test_opening_keeps_wide_rectangles_and_drops_thin_arms(
    width, height, arm_width, arm_length, at
):
    """Against the plain definition: a rectangle at least the minimum width wide is its own
    opening; an arm thinner than that is not part of it; nothing is added."""
    rect = box(0.0, 0.0, width, height)
    x0 = at * (width - arm_width)
    arm = box(x0, height, x0 + arm_width, height + arm_length)
    polygon = rect.union(arm)
    opened = opening(polygon, WIDTH_M)
    assert opened.difference(polygon).area < 1e-12
    if min(width, height) >= WIDTH_M * 1.001:
        assert rect.difference(opened).area < 1e-9 * rect.area + 1e-15
        assert opened.intersection(box(x0, height + 1e-7, x0 + arm_width, 1.0)).area < 1e-12


def test_snapping_drops_the_grid_from_later_operations():
    square = snap_to_grid(box(0.08, -0.12, 0.12, -0.08), 2e-4)
    assert shapely.get_precision(square) == 0.0
    grown = square.buffer(5e-4, join_style="mitre")
    assert np.allclose(grown.bounds, (0.0795, -0.1205, 0.1205, -0.0795))
    assert isinstance(grown, Polygon)
