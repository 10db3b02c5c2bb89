"""Every work cell in meshes/, with every backend: invariants of its decomposition and graph."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from polyroute.decomposition.checks import cell_mesh, fixture_overlap_volumes, is_convex
from polyroute.scene import available_scenes
from polyroute.tolerances import TOL
from polyroute.transforms import transform_points

from conftest import taken

SCENES = available_scenes()


@pytest.mark.parametrize("name", SCENES)
def test_cells_are_convex_watertight_and_positive(corpus, name):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    cells = loaded.decomposition.cells
    assert len(cells) > 10
    for cell in cells:
        assert is_convex(cell)
        assert cell_mesh(cell).is_watertight
        assert cell.volume_m3 > 0
        assert np.all(cell.contains(cell.centroid_m[None]))


@pytest.mark.parametrize("name", SCENES)
def test_cell_volumes_add_up_to_free_volume(corpus, name):
    """Cell volumes less the fixture material inside them make the free volume."""
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    d = loaded.decomposition
    material = fixture_overlap_volumes(d.cells, loaded.scene.fixture_meshes_world()).sum()
    if not d.report.get("cells_hold_fixtures"):
        assert material <= len(d.cells) * TOL.fixture_overlap_m3
    total = sum(c.volume_m3 for c in d.cells) - material
    # exact prisms for primitives; the layered approximation of CoACD pieces is reported
    allowance = d.report.get("prism_approximation_m3", 0.0) + d.report.get(
        "dropped_thin_gaps_m3", 0.0
    )
    assert total <= d.free_volume_m3 * (1 + 1e-6)
    assert d.free_volume_m3 - total <= allowance + 1e-6 * d.free_volume_m3


@pytest.mark.parametrize("name", SCENES)
def test_no_cell_straddles_a_fixture(corpus, name):
    """No cell has free space on two sides of a fixture.

    Cells of exact backends hold no fixture material; cells of ``corners`` may hold it around
    their corners, so their free part (sampled on a grid at cable height, joined 4-connected)
    must be one piece (8-connected on a 1 mm grid).
    """
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    d = loaded.decomposition
    if not d.report.get("cells_hold_fixtures"):
        overlaps = fixture_overlap_volumes(d.cells, loaded.scene.fixture_meshes_world())
        assert overlaps.max() <= TOL.fixture_overlap_m3
        return
    for cell in d.cells:
        assert _free_part_pieces(loaded, cell) <= 1, f"{cell.label} straddles a fixture"


def _free_part_pieces(loaded, cell, step_m: float = 1e-3) -> int:
    """Connected pieces of a cell's free part on a 1 mm grid 3 mm above its floor."""
    from scipy import ndimage

    lo, hi = cell.bounds_m
    xs = np.arange(lo[0] + step_m / 2, hi[0], step_m)
    ys = np.arange(lo[1] + step_m / 2, hi[1], step_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    z = min(lo[2] + 0.003, (lo[2] + hi[2]) / 2)
    points = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
    free = cell.signed_distance_bound(points) < -1e-6
    for _, piece in loaded.decomposition.fixture_pieces:
        free &= piece.signed_distance_bound(points) > 0
    labels, count = ndimage.label(free.reshape(gx.shape), structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)[1:]
    return int(np.count_nonzero(sizes >= 4))  # a few grid points in a sharp corner are noise


@pytest.mark.parametrize("name", SCENES)
def test_cells_do_not_overlap_each_other(corpus, name):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    rng = np.random.default_rng(1)
    lo, hi = loaded.scene.work_bounds_board
    points = rng.uniform(lo, hi, size=(4000, 3))
    inside = np.array([c.signed_distance_bound(points) < -1e-7 for c in loaded.decomposition.cells])
    assert inside.sum(axis=0).max() <= 1


@pytest.mark.parametrize("name", SCENES)
def test_graph_is_connected_and_reaches_the_outside(corpus, name):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    g = loaded.graph
    assert nx.is_connected(g.graph)
    assert len(g.neighbors(-1)) >= 4  # at least one cell on each side wall
    for (u, v), portal in g.portals.items():
        assert u < v and portal.area_m2 > 0
        if u >= 0:  # the portal centre lies on both cells
            # (within the plane tolerance; a portal under 1 mm^2 between CoACD hulls, whose
            # vertices are found within that tolerance of each face, within a few of it; a
            # portal across a thin gap lies in its middle, half the gap from either cell)
            bound_m = TOL.plane_m * (1 if portal.area_m2 >= 1e-6 else 5) + portal.gap_m / 2
            assert portal.gap_m <= TOL.portal_gap_m
            for w in (u, v):
                assert g.cells[w].signed_distance_bound(portal.centre_m[None])[0] <= bound_m
        if g.cells_hold_fixtures:  # portals are cut to free space: a cable can pass there
            for _, piece in g.fixture_pieces:
                assert piece.signed_distance_bound(portal.centre_m[None])[0] >= -TOL.plane_m


def _upward_crossings(mesh, points_board: np.ndarray) -> np.ndarray:
    """(points, triangles) mask: the upward vertical ray from the point crosses the triangle."""
    a, b, c = (mesh.triangles[:, k] for k in range(3))
    e1, e2 = (b - a)[:, :2], (c - a)[:, :2]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    keep = np.abs(det) > 1e-15  # triangles seen edge-on from above cross no vertical ray
    a, b, c, e1, e2, det = a[keep], b[keep], c[keep], e1[keep], e2[keep], det[keep]
    d = points_board[:, None, :2] - a[None, :, :2]
    u = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
    w = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
    z = a[:, 2] + u * (b[:, 2] - a[:, 2]) + w * (c[:, 2] - a[:, 2])
    return (u >= 0) & (w >= 0) & (u + w <= 1) & (z > points_board[:, None, 2])


@pytest.mark.parametrize("name", SCENES)
def test_tunnel_cells_are_exactly_the_space_under_tunnel_fixtures(corpus, name):
    """A free point lies in a tunnel cell iff a tunnel fixture is straight above it.

    Ground truth by ray casting against the fixture meshes themselves, independent of the
    convex pieces both backends work from; points within 0.1 mm of a cell face are left out.
    """
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    scene = loaded.scene
    lo, hi = scene.work_bounds_board
    points_board = np.random.default_rng(2).uniform(lo, hi, size=(6000, 3))
    points_world = transform_points(scene.T_world_board, points_board)
    in_fixture = np.zeros(len(points_board), dtype=bool)
    under_tunnel = np.zeros(len(points_board), dtype=bool)
    for fixture in scene.fixtures:
        crossings = _upward_crossings(fixture.mesh_board, points_board)
        in_fixture |= crossings.sum(axis=1) % 2 == 1
        if fixture.tunnel:
            under_tunnel |= crossings.any(axis=1)
    checked = 0
    for cell in loaded.decomposition.cells:
        inside = (cell.signed_distance_bound(points_world) < -1e-4) & ~in_fixture
        checked += int(inside.sum())
        wrong = np.count_nonzero(inside & (under_tunnel != cell.is_tunnel))
        assert wrong == 0, f"{cell.label}: {wrong} of {inside.sum()} points disagree"
    assert checked > 0.9 * len(points_board) * 0.5  # most of the free space was checked
    if scene.tunnel_fixtures:
        assert under_tunnel[~in_fixture].any()
