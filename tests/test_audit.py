"""The independent checks of ``tests/audit.py`` on every bundled work cell and backend.

Issue 13, item 6. What fails today is a strict xfail naming the issue 13 item that fixes it
(:data:`KNOWN`), so a fix shows up as an XPASS to remove from the table. The first tests plant
faults in a decomposition to show that each check can fail.
"""

from __future__ import annotations

import dataclasses

import audit
import numpy as np
import pytest
import trimesh

from polyroute.decomposition import ConvexCell
from polyroute.scene import available_scenes

from conftest import taken

SCENES = available_scenes()

#: (backend, scene, check) -> the issue 13 item that makes the check fail today (none now: the
#: rack's corners and layered refusals, for its leaning loops, are checked by conftest.taken).
KNOWN: dict[tuple[str, str, str], str] = {}


def _expect(request: pytest.FixtureRequest, loaded, check: str) -> None:
    """Mark the running test as a strict xfail when the check is known to fail today."""
    reason = KNOWN.get((loaded.decomposition.backend, loaded.scene.name, check))
    if reason:
        request.applymarker(pytest.mark.xfail(strict=True, reason=reason))


# --- the helpers and checks can fail ------------------------------------------------------------


def test_winding_numbers_rays_sampling_and_widths_on_a_box():
    box = trimesh.creation.box(extents=(0.02, 0.04, 0.06))
    points = np.random.default_rng(0).uniform(-0.04, 0.04, size=(4000, 3))
    exact = np.all(np.abs(points) < [0.01, 0.02, 0.03], axis=1)
    assert np.array_equal(audit.inside_mesh(box, points), exact)
    under = np.abs(points[:, 0]) < 0.01
    under &= (np.abs(points[:, 1]) < 0.02) & (points[:, 2] < 0.03)
    assert np.array_equal(audit.material_above([box], points, np.array([0, 0, 1.0])), under)
    hull = audit.cell_hull(box.vertices)
    assert hull.volume_m3 == pytest.approx(0.02 * 0.04 * 0.06)
    samples = audit.sample_in_hull(hull, 50000, np.random.default_rng(1))
    assert np.all(hull.values(samples) <= 1e-12)
    np.testing.assert_allclose(samples.var(axis=0), np.array([0.02, 0.04, 0.06]) ** 2 / 12, 0.03)
    assert audit.min_width_m(box.vertices) == pytest.approx(0.02)
    depth = audit.distance_to_surface_m(box, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]]))
    np.testing.assert_allclose(depth, [0.01, 0.02])


def test_each_check_catches_a_planted_fault(nist_layered):
    scene, d = nist_layered.scene, nist_layered.decomposition
    post = scene.fixture("post_1").mesh_board.bounds
    inside_post = ConvexCell.from_points(
        trimesh.creation.box(
            bounds=[post.mean(axis=0) - 0.003, post.mean(axis=0) + [0.003, 0.003, 0.03]]
        ).vertices
    )
    planted = dataclasses.replace(d, cells=(*d.cells, inside_post))
    rows = audit.straddle(scene, planted, points_per_cell=200)
    assert [r.cell for r in rows if r.straddles] == [len(d.cells)]
    assert rows[-1].fixture == "post_1" and rows[-1].max_depth_m > 0.002
    largest = int(np.argmax([c.volume_m3 for c in d.cells]))
    dropped = dataclasses.replace(d, cells=d.cells[:largest] + d.cells[largest + 1 :])
    free = audit.free_samples(scene, 4000)
    assert audit.uncovered_fraction(d, free) < audit.UNCOVERED_TARGET
    assert audit.uncovered_fraction(dropped, free) > 0.01
    flipped = dataclasses.replace(d, cells=tuple(c.with_tunnel(not c.is_tunnel) for c in d.cells))
    assert audit.tunnel_flags(scene, d, free).errors == 0
    wrong = audit.tunnel_flags(scene, flipped, free)
    assert wrong.errors == wrong.checked > 0.8 * len(free)
    sliver = ConvexCell.from_points(trimesh.creation.box(extents=(0.01, 0.01, 0.0005)).vertices)
    assert audit.thin_cells(dataclasses.replace(d, cells=(*d.cells, sliver))) == 1 + (
        audit.thin_cells(d)
    )


def test_the_free_part_check_finds_a_cell_across_a_post(nist):
    """A corners-style cell round a whole post has a free part in one piece; a cell cut by a
    full-height wall through it (two posts' worth of material) has two."""
    scene = nist.scene
    x, y = scene.fixture("post_4").mesh_board.bounds.mean(axis=0)[:2]
    around = ConvexCell.from_points(
        trimesh.creation.box(
            bounds=[[x - 0.02, y - 0.02, 0.0], [x + 0.02, y + 0.02, 0.07]]
        ).vertices
    )
    planted = dataclasses.replace(nist.decomposition, cells=(around,))
    assert audit.free_part_pieces(scene, planted, 0) == 1
    wall = trimesh.creation.box(bounds=[[x - 0.002, y - 0.03, 0.0], [x + 0.002, y + 0.03, 0.07]])
    walled = dataclasses.replace(
        scene, fixtures=(dataclasses.replace(scene.fixtures[0], mesh_board=wall),)
    )
    assert audit.free_part_pieces(walled, planted, 0) == 2


@pytest.mark.parametrize("name", SCENES)
def test_crafted_cables_are_free_and_both_kinds_are_there(name):
    from polyroute.scene import load_scene

    scene = load_scene(name)
    pairs = audit.cable_pairs(scene)
    assert {must_differ for *_, must_differ in pairs} == {True, False}
    for label, a, b, _ in pairs:
        for cable in (a, b):
            clearance = audit.cable_clearance_m(scene, cable)
            assert clearance >= scene.cable_radius_m - 1e-4, f"{label}: {clearance:.4f} m"


# --- every bundled scene, every backend -----------------------------------------------------------


@pytest.mark.parametrize("name", SCENES)
def test_no_cell_straddles_a_fixture(corpus, name, request):
    """No cell holds a substantial part of a fixture; cells that hold fixture material by
    design (corners) have a free part in one piece."""
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    _expect(request, loaded, "straddle")
    d = loaded.decomposition
    if d.report.get("cells_hold_fixtures"):
        split = [k for k in range(len(d.cells)) if audit.free_part_pieces(loaded.scene, d, k) > 1]
        assert not split, f"free part not in one piece: {[d.cells[k].label for k in split]}"
        return
    rows = audit.straddle(loaded.scene, d, points_per_cell=400)
    bad = [r for r in rows if r.straddles]
    assert not bad, bad[:3]


@pytest.mark.parametrize("name", SCENES)
def test_free_space_is_covered(corpus, name, request):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    _expect(request, loaded, "uncovered")
    free = audit.free_samples(loaded.scene, 8000)
    assert len(free) > 4000
    assert audit.uncovered_fraction(loaded.decomposition, free) < audit.UNCOVERED_TARGET


@pytest.mark.parametrize("name", SCENES)
def test_tunnel_flags_match_ray_casting(corpus, name, request):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    _expect(request, loaded, "tunnels")
    free = audit.free_samples(loaded.scene, 8000, seed=1)
    flags = audit.tunnel_flags(loaded.scene, loaded.decomposition, free)
    assert flags.checked > 0.8 * len(free)
    assert flags.errors == 0, flags


@pytest.mark.parametrize("name", SCENES)
def test_no_cell_is_thinner_than_1_mm(corpus, name, request):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    _expect(request, loaded, "thin")
    widths = audit.min_widths_m(loaded.decomposition)
    thin = np.nonzero(widths < audit.THIN_CELL_M)[0]
    assert not len(thin), [(int(k), f"{widths[k]:.2e} m") for k in thin[:5]]


@pytest.mark.parametrize("name", SCENES)
def test_crafted_cable_pairs_encode_as_they_must(corpus, name, request):
    loaded = taken(corpus, name)
    if loaded is None:
        return  # refused, as checked by taken()
    _expect(request, loaded, "pairs")
    results = audit.check_pairs(loaded.graph, audit.cable_pairs(loaded.scene))
    assert results
    wrong = [(r.name, r.detail) for r in results if not r.right]
    assert not wrong, wrong
