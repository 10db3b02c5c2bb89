"""The coacd backend: CoACD hulls refined into an exact convex partition of free space.

Most tests share one run on a small synthetic board (two posts and a bridge, ~10 s); one slow
test runs on the bundled ``two_level`` scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import trimesh

from polyroute.decomposition import LayeredOptions, decompose, free_space_mesh
from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.checks import cell_mesh, fixture_overlap_volumes, is_convex
from polyroute.decomposition.coacd_backend import CoacdOptions, decompose_coacd
from polyroute.decomposition.pieces import fixture_pieces
from polyroute.errors import DecompositionError
from polyroute.scene import WorkCell, load_scene, scene_from_dict
from polyroute.tolerances import TOL
from polyroute.transforms import pose_matrix

POST_A_XY, POST_A_RADIUS = (-0.02, 0.03), 0.004
SMALL = {
    "name": "coacd_small",
    "board": {"size_m": [0.12, 0.12]},
    "work_volume": {"height_m": 0.04},
    "fixtures": [
        {
            "name": "post_a",
            "type": "post",
            "position_m": [POST_A_XY[0], POST_A_XY[1], 0.0],
            "diameter_m": 2 * POST_A_RADIUS,
            "height_m": 0.04,
        },
        {
            "name": "post_b",
            "type": "post",
            "position_m": [0.03, -0.03, 0.0],
            "diameter_m": 0.006,
            "height_m": 0.03,
            "sections": 8,
        },
        {
            "name": "bridge",
            "type": "bridge",
            "position_m": [-0.02, -0.03, 0.0],
            "span_m": 0.03,
            "height_m": 0.015,
            "depth_m": 0.015,
            "leg_m": 0.006,
            "deck_m": 0.004,
        },
    ],
}


@dataclass(frozen=True, eq=False)
class Run:
    scene: WorkCell
    cells: list[ConvexCell]
    report: dict[str, object]


def _run(scene: WorkCell, options: CoacdOptions | None = None) -> Run:
    cells, report = decompose_coacd(scene, fixture_pieces(scene), options=options or CoacdOptions())
    return Run(scene, cells, report)


@pytest.fixture(scope="module")
def small() -> Run:
    return _run(scene_from_dict(SMALL))


def _cells_holding(cells: list[ConvexCell], point: np.ndarray) -> list[int]:
    return [k for k, c in enumerate(cells) if c.contains(point, tol_m=1e-9)[0]]


def _check_partition(run: Run) -> None:
    """Convex, watertight cells that tile the free space without entering the fixtures."""
    tol = run.report["overlap_tol_m3"]
    for cell in run.cells:
        assert is_convex(cell), cell.label
        assert cell_mesh(cell).is_watertight, cell.label
    free_volume = free_space_mesh(run.scene).volume
    total = sum(c.volume_m3 for c in run.cells)
    assert abs(total - free_volume) <= run.report["volume_tol_m3"]
    # slivers no neighbour could take are cut away: thin gaps, accounted for, under 0.1 %
    gaps = run.report["dropped_thin_gaps_m3"]
    assert gaps <= 1e-3 * free_volume
    assert abs(total + gaps - free_volume) <= 1e-5 * free_volume
    overlaps = fixture_overlap_volumes(run.cells, [f.mesh_board for f in run.scene.fixtures])
    assert overlaps.max() <= tol
    assert run.report["max_fixture_overlap_m3"] <= tol


def test_partition_invariants(small: Run) -> None:
    _check_partition(small)
    assert small.report["dropped_volume_m3"] <= 1e-9
    assert small.report["cells"] == len(small.cells)


def test_cells_do_not_overlap_each_other(small: Run) -> None:
    tol = small.report["overlap_tol_m3"]
    meshes = [cell_mesh(c) for c in small.cells]
    bounds = np.array([c.bounds_m for c in small.cells])
    total = 0.0
    for i in range(len(meshes)):
        near = np.nonzero(
            np.all(bounds[:, 0] < bounds[i, 1] - 1e-9, axis=1)
            & np.all(bounds[i, 0] < bounds[:, 1] - 1e-9, axis=1)
        )[0]
        for j in near[near > i]:
            shared = trimesh.boolean.intersection([meshes[i], meshes[j]], engine="manifold")
            with np.errstate(all="ignore"):  # trimesh divides by a zero volume
                volume = float(shared.volume) if len(shared.faces) else 0.0
            assert volume <= tol, (small.cells[i].label, small.cells[j].label, volume)
            total += volume
    assert total <= small.report["volume_tol_m3"]


def test_thin_post_is_respected_after_refinement(small: Run) -> None:
    # the raw CoACD hulls swallow fixtures at the default threshold ...
    assert small.report["hulls_overlapping_fixtures"] > 0
    assert small.report["max_hull_fixture_overlap_m3"] > 100 * TOL.fixture_overlap_m3
    # ... so refinement had to cut, and afterwards the cells on either side of post_a differ
    assert small.report["pieces_refined"] > 0
    assert small.report["refine_cuts"] > 0
    step = POST_A_RADIUS + 1e-3
    for z in (0.005, 0.02, 0.035):
        left = _cells_holding(small.cells, np.array([POST_A_XY[0] - step, POST_A_XY[1], z]))
        right = _cells_holding(small.cells, np.array([POST_A_XY[0] + step, POST_A_XY[1], z]))
        front = _cells_holding(small.cells, np.array([POST_A_XY[0], POST_A_XY[1] - step, z]))
        inside = _cells_holding(small.cells, np.array([POST_A_XY[0], POST_A_XY[1], z]))
        assert len(left) == len(right) == len(front) == 1
        assert left != right
        assert inside == []


def test_every_free_point_lies_in_one_cell(small: Run) -> None:
    rng = np.random.default_rng(0)
    lo, hi = small.scene.work_bounds_board
    points = rng.uniform(lo, hi, size=(400, 3))
    inside_fixture = np.zeros(len(points), dtype=bool)
    for _, piece in fixture_pieces(small.scene):
        inside_fixture |= piece.contains(points, tol_m=1e-7)  # fixtures and their surface
    counts = np.zeros(len(points), dtype=int)
    for cell in small.cells:
        counts += cell.contains(points, tol_m=-1e-7)  # strictly inside: shared faces excluded
    assert np.all(counts[~inside_fixture] <= 1)
    loose = np.zeros(len(points), dtype=int)
    for cell in small.cells:
        loose += cell.contains(points, tol_m=1e-7)
    assert np.all(loose[~inside_fixture] >= 1)
    deep = np.zeros(len(points), dtype=bool)
    for _, piece in fixture_pieces(small.scene):
        deep |= piece.contains(points, tol_m=-1e-4)  # 0.1 mm inside a fixture
    assert np.all(counts[deep] == 0)


def test_tunnel_flags(small: Run) -> None:
    under_deck = _cells_holding(small.cells, np.array([-0.02, -0.03, 0.005]))
    assert len(under_deck) == 1 and small.cells[under_deck[0]].is_tunnel
    open_floor = _cells_holding(small.cells, np.array([0.04, 0.04, 0.005]))
    assert len(open_floor) == 1 and not small.cells[open_floor[0]].is_tunnel
    above_deck = _cells_holding(small.cells, np.array([-0.02, -0.03, 0.03]))
    assert len(above_deck) == 1 and not small.cells[above_deck[0]].is_tunnel
    assert small.report["tunnel_cells"] == sum(c.is_tunnel for c in small.cells) >= 1


def test_order_and_labels_are_stable(small: Run) -> None:
    keys = [
        (
            round(float(c.vertices_m[:, 2].min()), 6),
            round(float(c.centroid_m[1]), 6),
            round(float(c.centroid_m[0]), 6),
        )
        for c in small.cells
    ]
    assert keys == sorted(keys)
    assert [c.label.split(":")[0] for c in small.cells] == [
        f"coacd cell {k}" for k in range(len(small.cells))
    ]


def test_deterministic(small: Run) -> None:
    again = _run(small.scene)
    assert len(again.cells) == len(small.cells)
    for a, b in zip(small.cells, again.cells, strict=True):
        assert a.label == b.label and a.is_tunnel == b.is_tunnel
        np.testing.assert_array_equal(a.vertices_m, b.vertices_m)
        np.testing.assert_array_equal(a.faces, b.faces)


def test_report_is_json_able(small: Run) -> None:
    import json

    decoded = json.loads(json.dumps(small.report))
    for key in ("refine_rounds", "refine_cuts", "pieces_refined", "cells", "time_s"):
        assert key in decoded


def test_decompose_dispatch_cache_and_rigid_motion(tmp_path) -> None:
    scene = scene_from_dict(SMALL)
    first = decompose(scene, backend="coacd", cache_dir=tmp_path)
    assert first.backend == "coacd" and not first.from_cache
    T = pose_matrix((0.3, -0.1, 0.02), (0.0, 0.0, 0.7))
    moved = decompose(scene.moved(T), backend="coacd", cache_dir=tmp_path)
    assert moved.from_cache
    assert len(moved.cells) == len(first.cells)
    for a, b in zip(first.cells, moved.cells, strict=True):
        np.testing.assert_allclose(a.vertices_m @ T[:3, :3].T + T[:3, 3], b.vertices_m, atol=1e-12)
        assert a.is_tunnel == b.is_tunnel


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("threshold", 0.0),
        ("threshold", 1.5),
        ("max_convex_hull", 0),
        ("preprocess_mode", "maybe"),
        ("overlap_tol_m3", -1.0),
        ("max_refine_rounds", 0),
    ],
)
def test_invalid_options_raise(field: str, value: object) -> None:
    with pytest.raises(DecompositionError, match=field):
        CoacdOptions(**{field: value})


def test_wrong_options_type_raises() -> None:
    with pytest.raises(DecompositionError, match="CoacdOptions"):
        decompose(scene_from_dict(SMALL), backend="coacd", options=LayeredOptions(), cache=False)


def test_refinement_round_limit_raises() -> None:
    with pytest.raises(DecompositionError, match="max_refine_rounds"):
        _run(scene_from_dict(SMALL), CoacdOptions(max_refine_rounds=1))


@pytest.mark.slow
def test_bundled_two_level_scene() -> None:
    run = _run(load_scene("two_level"))
    _check_partition(run)
    assert run.report["pieces_refined"] > 0
    # under the low bridge deck and inside the L-shaped tunnel mesh: tunnel cells
    for point in ([0.07, 0.08, 0.005], [0.02, -0.08, 0.01]):
        holding = _cells_holding(run.cells, np.array(point))
        assert len(holding) == 1 and run.cells[holding[0]].is_tunnel, point
