"""Every work cell in meshes/, with both backends: invariants of its decomposition and graph."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from polyroute.decomposition.checks import cell_mesh, fixture_overlap_volumes, is_convex
from polyroute.scene import available_scenes
from polyroute.tolerances import TOL

SCENES = available_scenes()


@pytest.mark.parametrize("name", SCENES)
def test_cells_are_convex_watertight_and_positive(corpus, name):
    cells = corpus[name].decomposition.cells
    assert len(cells) > 10
    for cell in cells:
        assert is_convex(cell)
        assert cell_mesh(cell).is_watertight
        assert cell.volume_m3 > 0
        assert np.all(cell.contains(cell.centroid_m[None]))


@pytest.mark.parametrize("name", SCENES)
def test_cell_volumes_add_up_to_free_volume(corpus, name):
    d = corpus[name].decomposition
    total = sum(c.volume_m3 for c in d.cells)
    # exact prisms for primitives; the layered approximation of CoACD pieces is reported
    allowance = d.report.get("prism_approximation_m3", 0.0) + d.report.get(
        "dropped_thin_gaps_m3", 0.0
    )
    assert total <= d.free_volume_m3 * (1 + 1e-6)
    assert d.free_volume_m3 - total <= allowance + 1e-6 * d.free_volume_m3


@pytest.mark.parametrize("name", SCENES)
def test_no_cell_straddles_a_fixture(corpus, name):
    loaded = corpus[name]
    overlaps = fixture_overlap_volumes(loaded.decomposition.cells, loaded.scene.fixture_meshes_world())
    assert overlaps.max() <= TOL.fixture_overlap_m3


@pytest.mark.parametrize("name", SCENES)
def test_cells_do_not_overlap_each_other(corpus, name):
    loaded = corpus[name]
    rng = np.random.default_rng(1)
    lo, hi = loaded.scene.work_bounds_board
    points = rng.uniform(lo, hi, size=(4000, 3))
    inside = np.array([c.signed_distance_bound(points) < -1e-7 for c in loaded.decomposition.cells])
    assert inside.sum(axis=0).max() <= 1


@pytest.mark.parametrize("name", SCENES)
def test_graph_is_connected_and_reaches_the_outside(corpus, name):
    g = corpus[name].graph
    assert nx.is_connected(g.graph)
    assert len(g.neighbors(-1)) >= 4  # at least one cell on each side wall
    for (u, v), portal in g.portals.items():
        assert u < v and portal.area_m2 > 0
        if u >= 0:  # the portal centre lies on both cells
            for w in (u, v):
                assert g.cells[w].signed_distance_bound(portal.centre_m[None])[0] <= TOL.plane_m
