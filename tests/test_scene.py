from __future__ import annotations

import numpy as np
import pytest
import trimesh

from polyroute.errors import PolyrouteError, SceneError, SceneNotFoundError
from polyroute.scene import available_scenes, load_scene, scene_from_dict


def minimal(**fixture) -> dict:
    data = {"board": {"size_m": [0.2, 0.2]}, "work_volume": {"height_m": 0.05}, "fixtures": []}
    if fixture:
        data["fixtures"].append(fixture)
    return data


def test_bundled_scenes_load():
    names = available_scenes()
    assert {"nist_board", "two_level"} <= set(names)
    nist = load_scene("nist_board")
    kinds = [f.kind for f in nist.fixtures]
    assert kinds.count("post") == 8 and kinds.count("clip") == 3 and kinds.count("bridge") == 2
    assert nist.board_size_m == (0.38, 0.38)
    assert set(nist.tunnel_fixtures) == {"bridge_1", "bridge_2"}
    for f in nist.fixtures:
        assert f.mesh_board.is_watertight
        assert f.parts_board, "primitives carry exact convex parts"
        assert sum(p.volume for p in f.parts_board) == pytest.approx(f.mesh_board.volume, rel=1e-4)


def test_unknown_scene_lists_valid_names():
    with pytest.raises(SceneNotFoundError, match="nist_board"):
        load_scene("no_such_board")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"board": {"size_m": [0.2, 0.2]}, "colour": 1}, "unknown key"),
        ({}, "missing required table"),
        ({"board": {"size_m": [0.2]}}, "list of 2"),
        ({"board": {"size_m": [0.2, float("nan")]}}, "finite"),
        ({"board": {"size_m": [0.2, -0.2]}}, "> 0"),
        (minimal(type="post", position_m=[0, 0, 0], diameter_m=0.01), "missing required key"),
        (minimal(type="spring", position_m=[0, 0, 0]), "valid types"),
        (minimal(type="post", position_m=[0, 0, 0], diameter_m=0.01, height_m=0.2), "outside"),
        (minimal(type="post", position_m=[0.5, 0, 0], diameter_m=0.01, height_m=0.02), "outside"),
        (minimal(type="box", position_m=[0, 0, 0], size_m=[0.1, 0.1]), "3 entries"),
        (
            minimal(type="post", position_m=[0, 0, 0], diameter_m=0.01, height_m=0.02, tunnel=1),
            "true or false",
        ),
        (
            minimal(type="post", position_m=[0, 0, 0], diameter_m=0.01, height_m=0.02, hue=3),
            "unknown key",
        ),
        (minimal(type="mesh", position_m=[0, 0, 0], file="missing.stl"), "does not exist"),
        (minimal(type="mesh", position_m=[0, 0, 0], file="x.step"), "unsupported type"),
    ],
)
def test_bad_scene_raises_clear_error(data, message):
    with pytest.raises(SceneError, match=message):
        scene_from_dict(data)


def test_overlapping_fixtures_are_rejected_but_touching_ones_pass():
    data = minimal(type="box", name="a", position_m=[0, 0, 0], size_m=[0.04, 0.04, 0.02])
    data["fixtures"].append(
        {"type": "box", "name": "b", "position_m": [0.03, 0, 0], "size_m": [0.04, 0.04, 0.02]}
    )
    with pytest.raises(SceneError, match="overlap"):
        scene_from_dict(data)
    data["fixtures"][1]["position_m"] = [0.04, 0, 0]  # faces touch
    assert len(scene_from_dict(data).fixtures) == 2
    data["fixtures"][1]["name"] = "a"
    with pytest.raises(SceneError, match="unique"):
        scene_from_dict(data)


def test_mesh_fixture_files(tmp_path):
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    box.apply_translation((0, 0, 0.01))
    box.export(tmp_path / "block.stl")
    (tmp_path / "scene.toml").write_text(
        "[board]\nsize_m = [0.2, 0.2]\n[work_volume]\nheight_m = 0.05\n"
        '[[fixtures]]\ntype = "mesh"\nfile = "block.stl"\nposition_m = [0.05, 0.0, 0.0]\n'
    )
    scene = load_scene(tmp_path)
    assert scene.fixtures[0].kind == "mesh"
    assert np.allclose(scene.fixtures[0].mesh_board.bounds, [[0.04, -0.01, 0], [0.06, 0.01, 0.02]])
    # an open mesh (one face removed) is refused
    open_box = trimesh.Trimesh(box.vertices, box.faces[1:])
    open_box.export(tmp_path / "block.stl")
    with pytest.raises(SceneError, match="not watertight"):
        load_scene(tmp_path / "scene.toml")
    (tmp_path / "block.stl").write_bytes(b"solid garbage\nthis is not a mesh")
    with pytest.raises(PolyrouteError):
        load_scene(tmp_path / "scene.toml")


def test_malformed_toml(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text("[board\nsize_m = ")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(path)


def test_moved_scene_keeps_board_geometry():
    from polyroute.transforms import pose_matrix

    scene = load_scene("nist_board")
    T = pose_matrix((1, 2, 3), (0, 0, 1))
    moved = scene.moved(T)
    assert moved.geometry_digest() == scene.geometry_digest()
    assert np.allclose(moved.T_world_board, T @ scene.T_world_board)
    assert np.allclose(moved.T_world_base, T @ scene.T_world_base)
