from __future__ import annotations

import numpy as np
import pytest

from polyroute.decomposition import LayeredOptions, decompose
from polyroute.decomposition import cache as cache_mod
from polyroute.errors import DecompositionError
from polyroute.graph import build_graph
from polyroute.scene import load_scene, scene_from_dict

from conftest import rigid_transforms


def post_scene(x_m: float = 0.0) -> object:
    return scene_from_dict(
        {
            "board": {"size_m": [0.1, 0.1]},
            "work_volume": {"height_m": 0.04},
            "fixtures": [
                {
                    "type": "post",
                    "name": "p",
                    "position_m": [x_m, 0.0, 0.0],
                    "diameter_m": 0.01,
                    "height_m": 0.04,
                },
                {
                    "type": "bridge",
                    "name": "b",
                    "position_m": [0.0, 0.03, 0.0],
                    "span_m": 0.03,
                    "height_m": 0.015,
                    "depth_m": 0.015,
                },
            ],
        }
    )


@pytest.mark.parametrize("backend", ["corners", "layered"])
def test_decomposition_is_deterministic_and_cached(tmp_path, backend):
    scene = post_scene()
    first = decompose(scene, backend=backend, cache_dir=tmp_path)
    assert not first.from_cache
    second = decompose(scene, backend=backend, cache_dir=tmp_path)
    assert second.from_cache
    uncached = decompose(scene, backend=backend, cache=False)
    for a, b, c in zip(first.cells, second.cells, uncached.cells, strict=True):
        assert np.array_equal(a.vertices_m, b.vertices_m)
        assert np.array_equal(a.vertices_m, c.vertices_m)
        assert a.is_tunnel == b.is_tunnel


def test_other_options_make_another_cache_entry(tmp_path):
    scene = post_scene()
    first = decompose(scene, backend="layered", cache_dir=tmp_path)
    other = decompose(
        scene, backend="layered", cache_dir=tmp_path, options=LayeredOptions(merge_convex=False)
    )
    assert not other.from_cache and len(other.cells) > len(first.cells)


def test_corrupt_cache_entry_is_recomputed(tmp_path):
    scene = post_scene()
    first = decompose(scene, cache_dir=tmp_path)
    (entry,) = tmp_path.glob("*.npz")
    data = entry.read_bytes()
    entry.write_bytes(data[: len(data) // 2])  # truncated
    again = decompose(scene, cache_dir=tmp_path)
    assert not again.from_cache and len(again.cells) == len(first.cells)
    assert cache_mod.load(entry) is not None  # rewritten whole
    # flip bytes in the middle of a valid file: checksum or zip check catches it
    data = bytearray(entry.read_bytes())
    data[len(data) // 2] ^= 0xFF
    entry.write_bytes(bytes(data))
    assert decompose(scene, cache_dir=tmp_path).from_cache is False
    assert not list(tmp_path.glob("*.tmp"))


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("POLYROUTE_CACHE_DIR", str(tmp_path / "envcache"))
    decompose(post_scene())
    assert list((tmp_path / "envcache").glob("corners-*.npz"))


def test_unknown_backend_and_wrong_options():
    with pytest.raises(DecompositionError, match="valid backends"):
        decompose(post_scene(), backend="voronoi", cache=False)
    with pytest.raises(DecompositionError, match="CornersOptions"):
        decompose(post_scene(), options=object(), cache=False)
    with pytest.raises(DecompositionError, match="LayeredOptions"):
        decompose(post_scene(), backend="layered", options=object(), cache=False)


@pytest.mark.parametrize("backend", ["corners", "layered"])
def test_tunnel_cells_lie_under_the_bridge_deck(backend):
    scene = post_scene()
    d = decompose(scene, backend=backend, cache=False)
    tunnels = [c for c in d.cells if c.is_tunnel]
    assert tunnels
    for cell in tunnels:
        lo, hi = cell.bounds_m
        assert hi[2] <= 0.015 + 1e-9  # below the deck
        assert abs(cell.centroid_m[1] - 0.03) < 0.0075 + 1e-9  # within the bridge depth
    # cells above the deck are not tunnels: a gripper reaches them from above
    above = [c for c in d.cells if c.bounds_m[0][2] > 0.015]
    assert above and not any(c.is_tunnel for c in above)


@pytest.mark.parametrize("backend", ["corners", "layered"])
def test_stacked_free_space_is_one_column(backend):
    # no fixture: the whole work volume is one convex cell
    scene = scene_from_dict({"board": {"size_m": [0.1, 0.2]}, "work_volume": {"height_m": 0.03}})
    d = decompose(scene, backend=backend, cache=False)
    assert len(d.cells) == 1
    assert d.cells[0].volume_m3 == pytest.approx(0.1 * 0.2 * 0.03)


@pytest.mark.parametrize("T", rigid_transforms())
def test_decomposition_and_graph_follow_a_rigid_motion(nist, T):
    moved = nist.scene.moved(T)
    d = decompose(moved, cache=False)
    assert len(d.cells) == len(nist.decomposition.cells)
    for a, b in zip(nist.decomposition.cells, d.cells, strict=True):
        assert np.allclose(T[:3, :3] @ a.centroid_m + T[:3, 3], b.centroid_m, atol=1e-9)
        assert a.is_tunnel == b.is_tunnel
    g = build_graph(d, moved)
    assert set(g.graph.edges) == set(nist.graph.graph.edges)


def test_mesh_fixture_is_split_by_coacd(loaded_scenes):
    loaded = loaded_scenes["two_level"]
    pieces = [name for name, _ in loaded.decomposition.fixture_pieces if name == "l_tunnel"]
    assert len(pieces) >= 3  # an L-shaped channel is not one convex piece
    tunnel_cells = [k for k in loaded.graph.tunnel_vertices]
    inside_l = [
        k
        for k in tunnel_cells
        if loaded.scene.fixture("l_tunnel").mesh_board.bounds[0][0] - 1e-3
        <= loaded.graph.cells[k].centroid_m[0]
        <= loaded.scene.fixture("l_tunnel").mesh_board.bounds[1][0] + 1e-3
    ]
    assert inside_l, "the channel under the L-shaped roof is made of tunnel cells"


def test_bundled_board_sizes():
    scene = load_scene("nist_board")
    d = decompose(scene, backend="layered", cache=False)
    assert 50 <= len(d.cells) <= 600
    assert d.report["prism_approximation_m3"] < 1e-9  # all primitives: exact
    coarse = decompose(scene, cache=False)  # corners, the paper's scale
    assert 15 <= len(coarse.cells) <= 30
    assert coarse.report["obstacles_at_corners"] == 14  # 8 posts, 6 clip walls
