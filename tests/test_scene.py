from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from polyroute.errors import PolyrouteError, SceneError, SceneNotFoundError
from polyroute.scene import SceneLimits, available_scenes, load_scene, scene_from_dict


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
        ({"board": {"size_m": [0.2, -0.2]}}, "from 0.001 to 10 m"),
        (minimal(type="post", position_m=[0, 0, 0], diameter_m=0.01), "missing required key"),
        (minimal(type="spring", position_m=[0, 0, 0]), "valid types"),
        (minimal(type="post", position_m=[0, 0, 0], diameter_m=0.01, height_m=0.2), "outside"),
        (minimal(type="post", position_m=[0.5, 0, 0], diameter_m=0.01, height_m=0.02), "outside"),
        (minimal(type="box", position_m=[0, 0, 0], size_m=[0.1, 0.1]), "list of 3 finite lengths"),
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


POST = {"type": "post", "position_m": [0, 0, 0], "diameter_m": 0.01, "height_m": 0.02}


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"type": ["a", "b"]}, r"type list \['a', 'b'\] is not a fixture type; valid types: post"),
        ({"height_m": [0.1, 0.1]}, r"height_m must be a finite length from 0.001 to 10 m"),
        ({"diameter_m": [1]}, r"diameter_m must be .* got list \[1\]"),
        ({"diameter_m": "0.01"}, r"diameter_m must be .* got string '0.01'"),
        ({"diameter_m": True}, r"diameter_m must be .* got boolean True"),
        ({"diameter_m": float("inf")}, r"diameter_m must be a finite length"),
        ({"diameter_m": 1e-308}, r"diameter_m must be a finite length from 0.001 to 10 m"),
        ({"diameter_m": 2**63}, r"diameter_m must be .* got integer 9223372036854775808"),
        ({"sections": 10**9}, r"sections must be an integer from 3 to 256.*SceneLimits"),
        ({"sections": 16.0}, r"sections must be an integer"),
        ({"sections": False}, r"sections must be an integer .* got boolean False"),
        (
            {"sections": 200, "diameter_m": 0.003},
            r"200 sections make sides shorter than 0.05 mm .* at most 188 sections",
        ),
        ({"position_m": {"x": 0.0}}, r"position_m must be a list of 3 finite coordinates"),
        ({"position_m": [1e300, 0, 0]}, r"each from -10 to 10 m"),
        ({"rpy_rad": [0, float("nan"), 0]}, r"rpy_rad must be a list of 3 finite angles"),
        ({"name": ["p"]}, r"name must be a string of 1 to 100 characters"),
        ({"name": "a\x00b"}, r"control characters"),
        ({"tunnel": "yes"}, r"tunnel must be true or false, got string 'yes'"),
    ],
)
def test_every_fixture_key_is_checked_before_use(changes, message):
    with pytest.raises(SceneError, match=message) as info:
        scene_from_dict(minimal(**{**POST, **changes}), source=Path("/cells/a/scene.toml"))
    assert str(info.value).startswith("/cells/a/scene.toml fixture #1")  # names the file


@pytest.mark.parametrize(
    ("table", "changes", "message"),
    [
        ("board", {"size_m": "0.38"}, r"\[board\]: size_m must be a list of 2 finite lengths"),
        ("board", {"size_m": {"x": 1}}, r"size_m must be .* got table"),
        ("board", {"thickness_m": 1e-308}, r"thickness_m must be a finite length from 0.001"),
        ("work_volume", {"height_m": False}, r"\[work_volume\]: height_m .* boolean False"),
        ("work_volume", {"height_m": 1e308}, r"height_m must be a finite length from 0.001 to 10"),
        ("cable", {"radius_m": [0.003]}, r"\[cable\]: radius_m must be a finite length"),
        ("robot", {"base_rpy_rad": [0, 0, 7]}, r"base_rpy_rad .* each from -6.28319 to 6.28319"),
    ],
)
def test_every_table_key_is_checked(table, changes, message):
    data = minimal()
    data.setdefault(table, {}).update(changes)
    with pytest.raises(SceneError, match=message):
        scene_from_dict(data)


def test_clip_walls_and_budgets():
    clip = {"type": "clip", "position_m": [0, 0, 0], "width_m": 0.03, "gap_m": 0.03 - 1e-12}
    with pytest.raises(SceneError, match=r"leaves walls of 5e-13 m .* gap_m <= width_m - 0.002"):
        scene_from_dict(minimal(**clip))
    clip = {**clip, "gap_m": 0.008, "base_m": 0.025 - 1e-12}
    with pytest.raises(SceneError, match="at least 0.001 m below height_m"):
        scene_from_dict(minimal(**clip))
    data = minimal(**POST)
    data["fixtures"] = [{**POST, "name": f"p{k}"} for k in range(201)]
    with pytest.raises(SceneError, match=r"201 fixtures exceed .* SceneLimits.max_fixtures = 200"):
        scene_from_dict(data)
    # a budget can be raised: a finer post with a smaller minimum size
    fine = {**POST, "diameter_m": 0.0008, "height_m": 0.0008, "sections": 8}
    with pytest.raises(SceneError, match="diameter_m must be a finite length from 0.001"):
        scene_from_dict(minimal(**fine))
    scene = scene_from_dict(minimal(**fine), limits=SceneLimits(min_size_m=5e-4))
    assert scene.fixtures[0].mesh_board.is_watertight


def test_scene_files_the_os_refuses(tmp_path):
    with pytest.raises(SceneError, match="name is too long"):
        load_scene(tmp_path / ("x" * 300))
    with pytest.raises(SceneNotFoundError):  # a NUL byte: no such path (nor a bundled name)
        load_scene(str(tmp_path / "a\x00b"))
    (tmp_path / "scene.toml").write_bytes(b"x = " + b"[" * 100_000)
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(tmp_path)
    (tmp_path / "scene.toml").write_bytes(b'name = "\xff"')
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(tmp_path)
    (tmp_path / "scene.toml").write_bytes(b"# " + b"x" * 2**20)
    with pytest.raises(SceneError, match="max_scene_file_bytes"):
        load_scene(tmp_path)


def _mesh_scene(folder: Path, file: str, scale: float = 1.0) -> Path:
    (folder / "scene.toml").write_text(
        "[board]\nsize_m = [0.2, 0.2]\n[work_volume]\nheight_m = 0.05\n"
        f'[[fixtures]]\ntype = "mesh"\nfile = "{file}"\nscale = {scale}\n'
        "position_m = [0.05, 0.0, 0.0]\n"
    )
    return folder


def test_mesh_files_within_budget(tmp_path):
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    box.apply_translation((0, 0, 0.01))
    box.export(tmp_path / "block.stl")
    data = (tmp_path / "block.stl").read_bytes()
    (tmp_path / "lie.stl").write_bytes(data[:80] + (10**9).to_bytes(4, "little") + data[84:])
    with pytest.raises(SceneError, match=r"declares 1,000,000,000 triangles.*max_mesh_faces"):
        load_scene(_mesh_scene(tmp_path, "lie.stl"))
    with pytest.raises(SceneError, match=r"scaled by 1e-05 spans .* min_size_m = 0.001 m"):
        load_scene(_mesh_scene(tmp_path, "block.stl", scale=1e-5))
    with pytest.raises(SceneError, match=r"max_mesh_file_bytes"):
        load_scene(_mesh_scene(tmp_path, "block.stl"), limits=SceneLimits(max_mesh_file_bytes=100))
    with pytest.raises(SceneError, match=r"declares 12 triangles, over the budget"):
        load_scene(_mesh_scene(tmp_path, "block.stl"), limits=SceneLimits(max_mesh_faces=11))
    (tmp_path / "folder.stl").mkdir()
    with pytest.raises(SceneError, match="is a directory"):
        load_scene(_mesh_scene(tmp_path, "folder.stl"))
    with pytest.raises(SceneError, match="name is too long"):
        load_scene(_mesh_scene(tmp_path, "y" * 300 + ".stl"))
    nan = bytearray(data)
    nan[84 + 12 : 84 + 16] = b"\x00\x00\xc0\x7f"  # a NaN float
    (tmp_path / "nan.stl").write_bytes(bytes(nan))
    with pytest.raises(SceneError):
        load_scene(_mesh_scene(tmp_path, "nan.stl"))
    assert len(load_scene(_mesh_scene(tmp_path, "block.stl")).fixtures) == 1
