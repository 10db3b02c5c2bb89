"""Genuinely 3-D work cells: leaning loops, a stacked fixture, a roofed channel (tests/scenes3d.py).

The checks are independent of polyroute's own: a point is inside a fixture when an upward ray
from it crosses the fixture's mesh an odd number of times, it has material straight above when
the ray crosses any fixture mesh, and cells are sampled by their own vertices' hull. (trimesh's
``contains`` and ray intersector need ``rtree``, which is not a dependency, so the ray test is
spelt out with numpy.) Each scene is decomposed once per module with the coacd backend (a few
seconds each); the tunnel rule is also checked on the other backends.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenes3d import SLAB_TOP_M, write_leaning_loops, write_stacked_and_covered

from polyroute.decomposition import Decomposition, decompose, polytopes, tunnels
from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.coacd import finish
from polyroute.encoding import encode
from polyroute.errors import DecompositionError
from polyroute.graph import build_graph
from polyroute.scene import WorkCell, load_scene, scene_from_dict

MIN_WIDTH_M = 1e-3


def _upward_crossings(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(points, triangles) mask: the upward vertical ray from the point crosses the triangle."""
    a, b, c = (mesh.triangles[:, k] for k in range(3))
    e1, e2 = (b - a)[:, :2], (c - a)[:, :2]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    keep = np.abs(det) > 1e-15
    a, b, c, e1, e2, det = a[keep], b[keep], c[keep], e1[keep], e2[keep], det[keep]
    d = points[:, None, :2] - a[None, :, :2]
    u = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
    w = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
    z = a[:, 2] + u * (b[:, 2] - a[:, 2]) + w * (c[:, 2] - a[:, 2])
    return (u >= 0) & (w >= 0) & (u + w <= 1) & (z > points[:, None, 2])


def _truth(scene: WorkCell, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(inside a fixture, fixture material straight above)`` per board point."""
    inside = np.zeros(len(points), dtype=bool)
    above = np.zeros(len(points), dtype=bool)
    for fixture in scene.fixtures:
        crossings = _upward_crossings(fixture.mesh_board, points)
        inside |= crossings.sum(axis=1) % 2 == 1
        above |= crossings.any(axis=1)
    return inside, above


def _sample_in(cell: ConvexCell, count: int, rng: np.random.Generator) -> np.ndarray:
    """Points strictly inside the hull of the cell's vertices, 20 um from its faces."""
    built = polytopes.hull(cell.vertices_m)
    assert built is not None
    _, planes, _ = built
    lo, hi = cell.bounds_m
    points = rng.uniform(lo, hi, size=(count * 40, 3))
    keep = (points @ planes[:, :3].T + planes[:, 3]).max(axis=1) < -2e-5
    return points[keep][:count]


@pytest.fixture(scope="module")
def loops(tmp_path_factory: pytest.TempPathFactory) -> tuple[WorkCell, Decomposition]:
    scene = load_scene(write_leaning_loops(tmp_path_factory.mktemp("loops") / "leaning_loops"))
    return scene, decompose(scene, backend="coacd", cache=False)


@pytest.fixture(scope="module")
def stacked(tmp_path_factory: pytest.TempPathFactory) -> tuple[WorkCell, Decomposition]:
    scene = load_scene(write_stacked_and_covered(tmp_path_factory.mktemp("stacked") / "sc"))
    return scene, decompose(scene, backend="coacd", cache=False)


@pytest.fixture(params=[pytest.param("loops", marks=pytest.mark.slow), "stacked"])
def coacd_run(request: pytest.FixtureRequest) -> tuple[WorkCell, Decomposition]:
    return request.getfixturevalue(request.param)


def test_no_coacd_cell_holds_fixture_material(coacd_run) -> None:
    scene, d = coacd_run
    rng = np.random.default_rng(0)
    tol = d.report["overlap_tol_m3"]
    for cell in d.cells:
        points = _sample_in(cell, 200, rng)
        inside, _ = _truth(scene, points)
        # samples 20 um inside the cell: one in a fixture means the cell reaches into it
        assert not inside.any(), cell.label
    assert d.report["max_fixture_overlap_m3"] <= tol
    assert abs(d.report["volume_error_m3"]) <= d.report["volume_tol_m3"]


def test_tunnel_cells_are_the_free_space_under_fixtures(coacd_run) -> None:
    """Under each leaning loop, roof and plate: tunnel cells; in the open: not."""
    scene, d = coacd_run
    lo, hi = scene.work_bounds_board
    points = np.random.default_rng(1).uniform(lo, hi, size=(5000, 3))
    inside, above = _truth(scene, points)
    free = ~inside
    wrong = checked = 0
    for cell in d.cells:
        held = (cell.signed_distance_bound(points) < -1e-4) & free
        checked += int(held.sum())
        wrong += int(np.count_nonzero(held & (above != cell.is_tunnel)))
    assert wrong == 0
    assert checked > 0.9 * free.sum()
    assert (above & free).sum() > 200  # the scene has plenty of covered free space


def test_no_cell_thinner_than_the_minimum(coacd_run) -> None:
    _, d = coacd_run
    widths = [polytopes.width_m(c.vertices_m, c.equations) for c in d.cells]
    assert min(widths) >= MIN_WIDTH_M - 1e-9
    assert d.report["min_cell_width_m"] >= MIN_WIDTH_M - 1e-9
    # cut-away slivers are accounted for, and leave under 0.1 % of the free space uncovered
    assert d.report["dropped_thin_gaps_m3"] <= 1e-3 * d.free_volume_m3


@pytest.mark.parametrize("backend", ["layered", "corners"])
def test_other_backends_flag_by_the_same_rule(stacked, backend: str) -> None:
    scene, _ = stacked
    d = decompose(scene, backend=backend, cache=False)
    lo, hi = scene.work_bounds_board
    points = np.random.default_rng(2).uniform(lo, hi, size=(4000, 3))
    inside, above = _truth(scene, points)
    for cell in d.cells:
        held = (cell.signed_distance_bound(points) < -1e-4) & ~inside
        assert np.count_nonzero(held & (above != cell.is_tunnel)) == 0, cell.label
    assert d.report["tunnel_flags_changed"] == 0  # primitives: footprints were already exact


def test_cable_lying_into_the_slab_top_encodes(stacked) -> None:
    """A cable 1 mm into the slab (inside the 2 mm perception tolerance) is the same as on it."""
    scene, d = stacked
    graph = build_graph(d, scene)
    x = np.linspace(-0.06, 0.0, 121)
    on_top = np.column_stack([x, np.full_like(x, 0.018), np.full_like(x, SLAB_TOP_M + 0.003)])
    sunk = on_top.copy()
    over = (x > -0.05) & (x < -0.01)
    sunk[over, 2] = SLAB_TOP_M - 0.001
    assert encode(sunk, graph).vertices == encode(on_top, graph).vertices


def test_overhangs_of_a_leaning_box() -> None:
    """A box tilted 0.5 rad overhangs the board: under it lies a slanted prism, not a column."""
    box = trimesh.creation.box(extents=(0.02, 0.01, 0.04))
    box.apply_transform(trimesh.transformations.rotation_matrix(0.5, [1.0, 0.0, 0.0]))
    box.apply_translation([0.0, 0.0, 0.01 - box.bounds[0, 2]])
    piece = ConvexCell.from_points(box.vertices, label="leaning")
    shadows = tunnels.overhangs([("leaning", piece)], floor_z_m=0.0)
    assert len(shadows) >= 1
    # a cell straight under the box's centre lies under it; one beside it does not
    centre = box.vertices.mean(axis=0)
    under = _cube(centre[0], centre[1], 0.002, 0.001)
    beside = _cube(0.03, centre[1], 0.002, 0.001)
    assert tunnels.tunnel_verdict(under.vertices_m, shadows).is_tunnel
    assert not tunnels.tunnel_verdict(beside.vertices_m, shadows).is_tunnel
    # a slab under the whole box and beyond is cut at the boundary of what lies under it
    slab = ConvexCell.from_points(
        np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.04, 0.04) for z in (0.0, 0.005)])
    )
    parts, report = tunnels.split_cells([slab], shadows)
    assert report["tunnel_boundary_cuts"] >= 1 and report["tunnel_mixed_cells"] == 0
    assert abs(sum(p.volume_m3 for p in parts) - slab.volume_m3) <= 1e-12
    flagged = sum(p.volume_m3 for p in parts if p.is_tunnel)
    expected = tunnels.tunnel_verdict(slab.vertices_m, shadows).under_m3
    assert flagged == pytest.approx(expected, rel=1e-6)
    for p in parts:  # each part is wholly under the box or wholly not
        verdict = tunnels.tunnel_verdict(p.vertices_m, shadows)
        assert verdict.cut is None and verdict.is_tunnel == p.is_tunnel


def _cube(x: float, y: float, z: float, half: float) -> ConvexCell:
    corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * half
    return ConvexCell.from_points(corners + [x, y, z])


def test_enforced_overlap_names_fixture_cell_and_option() -> None:
    import manifold3d as m3

    fixture = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    free = m3.Manifold.cube((0.1, 0.1, 0.1), center=True) - m3.Manifold.cube(
        (0.02, 0.02, 0.02), center=True
    )
    straddling = ConvexCell.from_points(box.vertices * 0.5)  # holds the whole fixture
    with pytest.raises(DecompositionError, match=r"'block' by 8\.000e-06 m\^3.*threshold"):
        finish.enforce_overlap(
            m3,
            free,
            [straddling],
            tol_m3=1e-9,
            repair=lambda cell: [cell],
            fixtures=[("block", fixture)],
        )
    with pytest.raises(DecompositionError, match="volume_tol_m3"):
        finish.check_volume(1e-6, 1e-8, {"cells_times_overlap_tol_m3": 1e-8})


def test_thin_slanted_cell_gets_a_point_inside() -> None:
    """A 5 um slab sloping 0.5 rad: the point lies inside, on its floor (the centre's column)."""
    scene = scene_from_dict({"board": {"size_m": [0.1, 0.1]}, "work_volume": {"height_m": 0.05}})
    points = [
        [x, y, 0.005 + (x + 0.04) * np.tan(0.5) + dz]
        for x in (-0.04, 0.04)
        for y in (-0.04, 0.04)
        for dz in (0.0, 5e-6)
    ]
    graph = build_graph([ConvexCell.from_points(np.array(points))], scene)
    p = graph.representative_point(0, height_m=0.003)
    assert graph.cells[0].contains(p[None])[0]


@pytest.mark.parametrize("height_m", [0.0, 0.003])
def test_representative_points_of_every_cell(corpus, height_m: float) -> None:
    """Every cell of every bundled scene and backend: the point is in it and in no fixture."""
    for loaded in corpus.values():
        g = loaded.graph
        for v in range(g.n_cells):
            p = g.representative_point(v, height_m=height_m)
            assert g.cells[v].contains(p[None])[0], g.cells[v].label
            assert g.fixture_distance_m(p[None])[0] >= -1e-9, g.cells[v].label


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(where=st.floats(0.0, 1.0, exclude_max=True), height_m=st.floats(0.0, 0.02))
def test_representative_point_property(loaded_coacd, where: float, height_m: float) -> None:
    """Any cell of the coacd graphs, any cable height: in its cell and outside every piece."""
    for loaded in loaded_coacd.values():
        g = loaded.graph
        v = int(where * g.n_cells)
        p = g.representative_point(v, height_m=height_m)
        assert g.cells[v].contains(p[None])[0]
        assert g.fixture_distance_m(p[None])[0] >= -1e-9
