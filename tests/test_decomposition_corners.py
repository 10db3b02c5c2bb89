"""The corners backend is faithful: a configuration changes when, and only when, a cable passes
another side of a fixture.

Crafted cable pairs on every bundled scene and on scenes with stacked, covered and leaning
fixtures. Ground truth comes from the geometry alone (which fixtures a closed loop of two cables
encloses), independent of the cells.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from polyroute.decomposition import decompose
from polyroute.decomposition.corners import CornersOptions
from polyroute.encoding import encode
from polyroute.errors import EncodingError
from polyroute.graph import build_graph
from polyroute.routing import edit_distance
from polyroute.scene import load_scene, scene_from_dict

RADIUS_M = 0.003


def _graph(scene):
    # the custom scene's leaning post loses 0.15% of the work volume as a prism: accepted here
    options = CornersOptions(max_prism_loss_fraction=0.01)
    d = decompose(scene, backend="corners", options=options, cache=False)
    return d, build_graph(d, scene)


def _cable(xy_waypoints, z_m: float = RADIUS_M) -> np.ndarray:
    xy = np.asarray(xy_waypoints, dtype=float)
    return np.column_stack([xy, np.full(len(xy), z_m)])


def _tall_footprints(scene, min_height_m: float = 0.01) -> list[Polygon]:
    """Footprints of the fixture parts standing on the board and at least 1 cm tall."""
    parts = []
    for fixture in scene.fixtures:
        meshes = fixture.parts_board or (fixture.mesh_board,)
        for mesh in meshes:
            lo, hi = mesh.bounds
            if lo[2] <= 1e-6 and hi[2] - lo[2] >= min_height_m:
                parts.append(Polygon(mesh.vertices[:, :2]).convex_hull)
    return parts


def _free(scene, line: LineString, footprints) -> bool:
    blocked = unary_union(footprints).buffer(RADIUS_M + 1e-3)
    half_x, half_y = scene.board_size_m[0] / 2, scene.board_size_m[1] / 2
    inside = Polygon([(-half_x, -half_y), (half_x, -half_y), (half_x, half_y), (-half_x, half_y)])
    return not line.intersects(blocked) and inside.buffer(-1e-3).contains(line)


@pytest.mark.parametrize("name", ["nist_board", "two_level"])
def test_detours_change_the_configuration_iff_they_enclose_a_fixture(name):
    """Straight cable A-B against the detour A-W-B, for random free A, B, W.

    The triangle A-W-B encloses no tall fixture: same configuration, up to direction. It
    encloses one (wholly): the configurations differ.
    """
    scene = load_scene(name)
    _, graph = _graph(scene)
    footprints = _tall_footprints(scene)
    covered = unary_union(
        [
            Polygon(m.vertices[:, :2]).convex_hull
            for f in scene.fixtures
            for m in (f.parts_board or (f.mesh_board,))
            if m.bounds[0][2] > 1e-6 or f.kind == "mesh"
        ]
    )
    rng = np.random.default_rng(7)
    half = np.array(scene.board_size_m) / 2 - 0.01
    same = differ = 0
    for _ in range(4000):
        a, b, w = rng.uniform(-half, half, size=(3, 2))
        straight, detour = LineString([a, b]), LineString([a, w, b])
        if not (_free(scene, straight, footprints) and _free(scene, detour, footprints)):
            continue
        triangle = Polygon([a, w, b])
        if triangle.intersects(covered.buffer(0.005)) or straight.intersects(covered.buffer(0.005)):
            continue  # tunnels and overhangs are tested below
        enclosed = [f for f in footprints if triangle.contains(f)]
        touched = [f for f in footprints if triangle.intersects(f.buffer(0.002))]
        if len(enclosed) != len(touched):
            continue  # a fixture half inside the triangle: no clean ground truth
        c1 = encode(_cable([a, b]), graph).vertices
        c2 = encode(_cable([a, w, b]), graph).vertices
        if enclosed:
            assert c1 != c2, f"detour round a fixture not seen: {a} {w} {b}"
            differ += 1
        else:
            assert c1 == c2, f"detour through free space changed {c1} -> {c2}: {a} {w} {b}"
            same += 1
        if same >= 40 and differ >= 15:
            break
    assert same >= 20 and differ >= 5


def test_sides_of_every_post_differ_and_wiggles_do_not():
    scene = load_scene("nist_board")
    _, graph = _graph(scene)
    for fixture in scene.fixtures:
        if fixture.kind != "post":
            continue
        x, y = fixture.mesh_board.bounds.mean(axis=0)[:2]
        r = fixture.params["diameter_m"] / 2 + RADIUS_M + 0.004
        left = encode(_cable([(x - 0.03, y - 0.04), (x - r, y), (x - 0.03, y + 0.04)]), graph)
        right = encode(_cable([(x - 0.03, y - 0.04), (x + r, y), (x - 0.03, y + 0.04)]), graph)
        wiggle = encode(
            _cable(
                [(x - 0.03, y - 0.04), (x - r - 0.004, y - 0.01), (x - r, y), (x - 0.03, y + 0.04)]
            ),
            graph,
        )
        assert left.vertices != right.vertices, fixture.name
        assert edit_distance(left.vertices, right.vertices) >= 1
        assert left.vertices == wiggle.vertices, fixture.name


def test_under_and_over_a_bridge_differ_and_through_and_around_a_clip_differ():
    scene = load_scene("nist_board")
    _, graph = _graph(scene)
    x, y = -0.07, -0.05  # bridge_1: span along x, tunnel along y, deck 0.025..0.031 m
    under = encode(_cable([(x, y - 0.05), (x, y + 0.05)]), graph)
    over_points = np.array(
        [
            [x, y - 0.05, RADIUS_M],
            [x, y - 0.02, 0.034],
            [x, y + 0.02, 0.034],
            [x, y + 0.05, RADIUS_M],
        ]
    )
    over = encode(over_points, graph)
    assert any(graph.is_tunnel(v) for v in under.vertices)
    assert not any(graph.is_tunnel(v) for v in over.vertices)
    assert under.vertices != over.vertices
    # clip_1 at (-0.05, 0.07): walls along y, slot between them over a 4 mm base
    cx, cy = -0.05, 0.07
    through = encode(_cable([(cx, cy - 0.05), (cx, cy + 0.05)], z_m=0.004 + RADIUS_M), graph)
    around = encode(_cable([(cx, cy - 0.05), (cx - 0.03, cy), (cx, cy + 0.05)]), graph)
    assert through.vertices != around.vertices
    with pytest.raises(EncodingError, match="clip_1"):
        encode(_cable([(cx - 0.01, cy - 0.05), (cx - 0.01, cy + 0.05)]), graph)  # through a wall


def _custom_scene(tmp_path) -> object:
    """A platform with an off-centre post on it, a table (deck on four legs), a leaning post."""
    leaning = trimesh.creation.box(extents=(0.012, 0.012, 0.05))
    shear = np.eye(4)
    shear[0, 2] = 0.3  # x grows with height: the post leans 0.29 rad
    leaning.apply_transform(shear)
    leaning.apply_translation((0.0, 0.0, -leaning.bounds[0][2]))
    leaning.export(tmp_path / "leaning.stl")
    return scene_from_dict(
        {
            "board": {"size_m": [0.3, 0.3]},
            "work_volume": {"height_m": 0.07},
            "fixtures": [
                {
                    "type": "box",
                    "name": "platform",
                    "position_m": [-0.07, 0.07, 0.0],
                    "size_m": [0.08, 0.06, 0.02],
                },
                {
                    "type": "post",
                    "name": "on_platform",
                    "position_m": [-0.09, 0.07, 0.02],
                    "diameter_m": 0.012,
                    "height_m": 0.04,
                },
                *[
                    {
                        "type": "post",
                        "name": f"leg_{k}",
                        "position_m": [x, y, 0.0],
                        "diameter_m": 0.008,
                        "height_m": 0.03,
                    }
                    for k, (x, y) in enumerate([(0.04, 0.04), (0.1, 0.04), (0.04, 0.1), (0.1, 0.1)])
                ],
                {
                    "type": "box",
                    "name": "table_top",
                    "position_m": [0.07, 0.07, 0.03],
                    "size_m": [0.07, 0.07, 0.005],
                    "tunnel": True,
                },
                {
                    "type": "mesh",
                    "name": "leaning",
                    "file": str(tmp_path / "leaning.stl"),
                    "position_m": [0.0, -0.08, 0.0],
                },
            ],
        },
        source=tmp_path / "scene.toml",
    )


def test_stacked_covered_and_leaning_fixtures(tmp_path):
    scene = _custom_scene(tmp_path)
    d, graph = _graph(scene)
    assert len(d.cells) <= 60
    # on the platform (z 0.02 m): either side of the post standing on it
    z = 0.02 + RADIUS_M
    px, py = -0.09, 0.07
    west = encode(_cable([(px, py - 0.025), (px - 0.015, py), (px, py + 0.025)], z_m=z), graph)
    east = encode(_cable([(px, py - 0.025), (px + 0.015, py), (px, py + 0.025)], z_m=z), graph)
    assert west.vertices != east.vertices
    # under the table top (a tunnel) and over it differ
    under = encode(_cable([(0.07, 0.0), (0.07, 0.14)]), graph)
    over = encode(
        np.array(
            [
                [0.07, 0.0, RADIUS_M],
                [0.07, 0.035, 0.04],
                [0.07, 0.105, 0.04],
                [0.07, 0.14, RADIUS_M],
            ]
        ),
        graph,
    )
    assert any(graph.is_tunnel(v) for v in under.vertices)
    assert under.vertices != over.vertices
    # either side of the leaning post's foot
    lx, ly = 0.0, -0.08
    left = encode(_cable([(lx - 0.03, ly - 0.04), (lx - 0.02, ly), (lx - 0.03, ly + 0.04)]), graph)
    right = encode(_cable([(lx - 0.03, ly - 0.04), (lx + 0.03, ly), (lx - 0.03, ly + 0.04)]), graph)
    assert left.vertices != right.vertices


def test_a_long_full_height_wall_is_a_segment_and_no_portal_runs_through_it():
    scene = scene_from_dict(
        {
            "board": {"size_m": [0.2, 0.2]},
            "work_volume": {"height_m": 0.04},
            "fixtures": [
                {
                    "type": "box",
                    "name": "wall",
                    "position_m": [0.0, 0.0, 0.0],
                    "size_m": [0.1, 0.01, 0.04],
                },
                {
                    "type": "post",
                    "name": "post",
                    "position_m": [0.0, 0.06, 0.0],
                    "diameter_m": 0.01,
                    "height_m": 0.04,
                },
            ],
        }
    )
    d, graph = _graph(scene)
    assert d.report["obstacles_at_corners"] == 2
    for portal in graph.portals.values():
        _, wall = d.fixture_pieces[0]
        assert wall.signed_distance_bound(portal.centre_m[None])[0] >= -1e-9
    north = encode(_cable([(-0.08, 0.03), (0.08, 0.03)]), graph)
    south = encode(_cable([(-0.08, -0.03), (0.08, -0.03)]), graph)
    around_west = encode(_cable([(0.0, 0.03), (-0.07, 0.0), (0.0, -0.03)]), graph)
    around_east = encode(_cable([(0.0, 0.03), (0.07, 0.0), (0.0, -0.03)]), graph)
    assert north.vertices != south.vertices
    assert around_west.vertices != around_east.vertices
