"""Work-cell description: board, work volume, fixtures and robot base, read from TOML.

Geometry is held in the *board frame* (board top at ``z = 0``, board centred on the origin,
+Z up, metres); ``T_world_board`` places it in the world. See ``docs/scene.md`` for the format.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from polyroute import primitives
from polyroute.errors import SceneError, SceneNotFoundError
from polyroute.transforms import pose_matrix

#: Environment variable naming extra folders of bundled-style scenes (``os.pathsep``-separated).
SCENES_ENV = "POLYROUTE_SCENES"
MESH_SUFFIXES = (".stl", ".obj", ".glb", ".gltf", ".ply", ".off")

_TOP_KEYS = {"name", "description", "board", "work_volume", "robot", "cable", "fixtures"}
_BOARD_KEYS = {"size_m", "thickness_m", "position_m", "rpy_rad"}
_VOLUME_KEYS = {"height_m"}
_ROBOT_KEYS = {"base_position_m", "base_rpy_rad"}
_CABLE_KEYS = {"radius_m", "length_m"}
_FIXTURE_COMMON = {"name", "type", "position_m", "rpy_rad", "tunnel"}


@dataclass(frozen=True, eq=False)
class Fixture:
    """One fixture of the work cell.

    Attributes:
        name: unique name in the scene.
        kind: ``post``, ``box``, ``clip``, ``bridge`` or ``mesh``.
        mesh_board: watertight mesh in the board frame [m].
        parts_board: exact convex parts in the board frame for primitives; empty for mesh
            fixtures, which the decomposition stage splits with CoACD.
        tunnel: the cable can pass under it and a gripper cannot reach it there.
        params: the fixture's parameters as given in the file.
    """

    name: str
    kind: str
    mesh_board: trimesh.Trimesh
    parts_board: tuple[trimesh.Trimesh, ...] = ()
    tunnel: bool = False
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class WorkCell:
    """A work cell: the board, the work volume above it, the fixtures and the robot base.

    Attributes:
        name: scene name.
        board_size_m: (x, y) size of the board top [m].
        board_thickness_m: board thickness below ``z = 0`` [m].
        work_height_m: height of the work volume above the board top [m].
        fixtures: the fixtures, in file order.
        T_world_board: 4x4 pose of the board frame in the world.
        T_world_base: 4x4 pose of the robot base in the world.
        cable_radius_m: radius of the cable used by the demo, simulator and viewer [m].
        cable_length_m: nominal cable length for random cables [m].
        source: the TOML file the scene came from, if any.
        description: free text.
    """

    name: str
    board_size_m: tuple[float, float]
    board_thickness_m: float
    work_height_m: float
    fixtures: tuple[Fixture, ...]
    T_world_board: np.ndarray = field(default_factory=lambda: np.eye(4))
    T_world_base: np.ndarray = field(default_factory=lambda: pose_matrix((0.0, -0.30, 0.0)))
    cable_radius_m: float = 0.003
    cable_length_m: float = 0.4
    source: Path | None = None
    description: str = ""

    @property
    def work_bounds_board(self) -> np.ndarray:
        """(2, 3) bounds of the work volume in the board frame [m]."""
        half = np.asarray(self.board_size_m) / 2.0
        return np.array([[-half[0], -half[1], 0.0], [half[0], half[1], self.work_height_m]])

    @property
    def tunnel_fixtures(self) -> tuple[str, ...]:
        """Names of the fixtures marked as tunnels."""
        return tuple(f.name for f in self.fixtures if f.tunnel)

    @property
    def folder(self) -> Path | None:
        """Folder of the scene file (for its cables and meshes)."""
        return self.source.parent if self.source else None

    def fixture(self, name: str) -> Fixture:
        """The fixture called ``name``."""
        for fixture in self.fixtures:
            if fixture.name == name:
                return fixture
        raise SceneNotFoundError("fixture", name, [f.name for f in self.fixtures])

    def work_box_board(self) -> trimesh.Trimesh:
        """The work volume as a box mesh in the board frame."""
        lo, hi = self.work_bounds_board
        return trimesh.creation.box(extents=hi - lo, transform=pose_matrix((lo + hi) / 2.0))

    def fixture_meshes_world(self) -> list[trimesh.Trimesh]:
        """Every fixture mesh in the world frame."""
        return [f.mesh_board.copy().apply_transform(self.T_world_board) for f in self.fixtures]

    def moved(self, T_new_world: np.ndarray) -> WorkCell:
        """The same scene with board and robot moved rigidly by ``T_new_world``."""
        return replace(
            self,
            T_world_board=T_new_world @ self.T_world_board,
            T_world_base=T_new_world @ self.T_world_base,
        )

    def geometry_digest(self) -> str:
        """SHA-256 of the board-frame geometry (sizes, fixture meshes, tunnel flags)."""
        digest = hashlib.sha256()
        digest.update(np.asarray(self.work_bounds_board, dtype="<f8").tobytes())
        for fixture in self.fixtures:
            digest.update(fixture.name.encode())
            digest.update(b"T" if fixture.tunnel else b"F")
            digest.update(np.ascontiguousarray(fixture.mesh_board.vertices, dtype="<f8").tobytes())
            digest.update(np.ascontiguousarray(fixture.mesh_board.faces, dtype="<i8").tobytes())
        return digest.hexdigest()


def bundled_scenes_dirs() -> list[Path]:
    """Folders searched for scenes given by name: ``$POLYROUTE_SCENES`` then ``meshes/``."""
    dirs = [Path(p) for p in os.environ.get(SCENES_ENV, "").split(os.pathsep) if p]
    dirs.append(Path(__file__).resolve().parent.parent / "meshes")
    return dirs


def available_scenes() -> list[str]:
    """Names of the scenes found in :func:`bundled_scenes_dirs`."""
    names = {
        path.parent.name
        for folder in bundled_scenes_dirs()
        if folder.is_dir()
        for path in folder.glob("*/scene.toml")
    }
    return sorted(names)


def resolve_scene_path(path_or_name: str | os.PathLike[str]) -> Path:
    """The TOML file for a path (file or folder) or a bundled scene name."""
    candidate = Path(path_or_name)
    if candidate.is_file():
        return candidate
    if candidate.is_dir() and (candidate / "scene.toml").is_file():
        return candidate / "scene.toml"
    for folder in bundled_scenes_dirs():
        toml_path = folder / str(path_or_name) / "scene.toml"
        if toml_path.is_file():
            return toml_path
    raise SceneNotFoundError("scene", str(path_or_name), available_scenes())


def load_scene(path_or_name: str | os.PathLike[str]) -> WorkCell:
    """Read a work cell from a TOML file, a folder holding ``scene.toml``, or a bundled name.

    Raises:
        SceneError: the file is malformed, has unknown keys, names missing or broken meshes, or
            places fixtures outside the work volume or inside each other.
    """
    path = resolve_scene_path(path_or_name)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from exc
    return scene_from_dict(data, source=path)


def scene_from_dict(data: dict[str, Any], *, source: Path | None = None) -> WorkCell:
    """Build a :class:`WorkCell` from the parsed TOML mapping (see ``docs/scene.md``)."""
    where = str(source) if source else "scene"
    _check_keys(data, _TOP_KEYS, where)
    board = _table(data, "board", where, required=True)
    _check_keys(board, _BOARD_KEYS, f"{where} [board]")
    size = _vector(board, "size_m", 2, f"{where} [board]", required=True, positive=True)
    thickness = _number(board, "thickness_m", f"{where} [board]", default=0.01, positive=True)
    T_world_board = pose_matrix(
        _vector(board, "position_m", 3, f"{where} [board]", default=(0.0, 0.0, 0.0)),
        _vector(board, "rpy_rad", 3, f"{where} [board]", default=(0.0, 0.0, 0.0)),
    )
    volume = _table(data, "work_volume", where)
    _check_keys(volume, _VOLUME_KEYS, f"{where} [work_volume]")
    height = _number(volume, "height_m", f"{where} [work_volume]", default=0.1, positive=True)
    robot = _table(data, "robot", where)
    _check_keys(robot, _ROBOT_KEYS, f"{where} [robot]")
    base_default = (0.0, -0.30, 0.0)
    T_board_base = pose_matrix(
        _vector(robot, "base_position_m", 3, f"{where} [robot]", default=base_default),
        _vector(robot, "base_rpy_rad", 3, f"{where} [robot]", default=(0.0, 0.0, 0.0)),
    )
    cable = _table(data, "cable", where)
    _check_keys(cable, _CABLE_KEYS, f"{where} [cable]")
    radius = _number(cable, "radius_m", f"{where} [cable]", default=0.003, positive=True)
    length = _number(cable, "length_m", f"{where} [cable]", default=0.4, positive=True)

    raw_fixtures = data.get("fixtures", [])
    if not isinstance(raw_fixtures, list):
        raise SceneError(f"{where}: 'fixtures' must be an array of tables ([[fixtures]])")
    folder = source.parent if source else Path.cwd()
    fixtures = tuple(
        _fixture(raw, index, folder, f"{where} fixture #{index + 1}")
        for index, raw in enumerate(raw_fixtures)
    )
    names = [f.name for f in fixtures]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise SceneError(
            f"{where}: fixture names must be unique; repeated: {', '.join(duplicates)}"
        )
    scene = WorkCell(
        name=str(data.get("name", source.parent.name if source else "scene")),
        board_size_m=(float(size[0]), float(size[1])),
        board_thickness_m=thickness,
        work_height_m=height,
        fixtures=fixtures,
        T_world_board=T_world_board,
        T_world_base=T_world_board @ T_board_base,
        cable_radius_m=radius,
        cable_length_m=length,
        source=source,
        description=str(data.get("description", "")),
    )
    validate_scene(scene)
    return scene


def validate_scene(scene: WorkCell, *, overlap_tol_m3: float = 1e-9) -> None:
    """Check that fixtures lie in the work volume and do not overlap one another.

    Raises:
        SceneError: naming the offending fixtures and the valid region.
    """
    lo, hi = scene.work_bounds_board
    slack = 1e-6
    for fixture in scene.fixtures:
        f_lo, f_hi = fixture.mesh_board.bounds
        if np.any(f_lo < lo - slack) or np.any(f_hi > hi + slack):
            raise SceneError(
                f"fixture {fixture.name!r} spans {np.round(f_lo, 4).tolist()} .. "
                f"{np.round(f_hi, 4).tolist()} m, outside the work volume "
                f"{np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()} m (board frame); "
                f"move it onto the board or raise [work_volume] height_m"
            )
    meshes = [f.mesh_board for f in scene.fixtures]
    for a in range(len(meshes)):
        for b in range(a + 1, len(meshes)):
            if not _bounds_overlap(meshes[a].bounds, meshes[b].bounds):
                continue
            shared = primitives.intersection_volume(meshes[a], meshes[b])
            if shared > overlap_tol_m3:
                raise SceneError(
                    f"fixtures {scene.fixtures[a].name!r} and {scene.fixtures[b].name!r} overlap "
                    f"by {shared * 1e6:.3f} cm^3; fixtures may touch but not interpenetrate "
                    f"(merge them into one mesh fixture if they are one part)"
                )


def _bounds_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a[0] < b[1]) and np.all(b[0] < a[1]))


def _fixture(raw: Any, index: int, folder: Path, where: str) -> Fixture:
    if not isinstance(raw, dict):
        raise SceneError(f"{where}: each [[fixtures]] entry must be a table")
    kind = raw.get("type")
    if kind not in primitives.FIXTURE_TYPES:
        raise SceneError(
            f"{where}: type {kind!r} is not a fixture type; valid types: "
            f"{', '.join(primitives.FIXTURE_TYPES)}"
        )
    where = f"{where} ({raw.get('name', kind)})"
    allowed = _FIXTURE_COMMON | set(primitives.FIXTURE_TYPES[kind])
    _check_keys(raw, allowed, where)
    name = str(raw.get("name", f"{kind}_{index + 1}"))
    params = {
        key: _param(raw, key, where, default)
        for key, default in primitives.FIXTURE_TYPES[kind].items()
    }
    parts_local: list[trimesh.Trimesh] = []
    if kind == "mesh":
        mesh_local = _read_mesh(folder / str(params["file"]), where, scale=float(params["scale"]))
    else:
        try:
            parts_local = primitives.build_parts(kind, params)
        except ValueError as exc:
            raise SceneError(f"{where}: {exc}") from exc
        mesh_local = parts_local[0] if len(parts_local) == 1 else primitives.union(parts_local)
    T_board_fixture = pose_matrix(
        _vector(raw, "position_m", 3, where, required=True),
        _vector(raw, "rpy_rad", 3, where, default=(0.0, 0.0, 0.0)),
    )
    mesh_board = mesh_local.copy().apply_transform(T_board_fixture)
    parts_board = tuple(part.copy().apply_transform(T_board_fixture) for part in parts_local)
    tunnel_default = kind == "bridge"
    tunnel = raw.get("tunnel", tunnel_default)
    if not isinstance(tunnel, bool):
        raise SceneError(f"{where}: 'tunnel' must be true or false, got {tunnel!r}")
    return Fixture(
        name=name,
        kind=kind,
        mesh_board=mesh_board,
        parts_board=parts_board,
        tunnel=tunnel,
        params=params,
    )


def _read_mesh(path: Path, where: str, *, scale: float) -> trimesh.Trimesh:
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SceneError(
            f"{where}: mesh file {path.name!r} has an unsupported type; valid: "
            f"{', '.join(MESH_SUFFIXES)}"
        )
    if not path.is_file():
        raise SceneError(f"{where}: mesh file {str(path)!r} does not exist")
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types on malformed files
        raise SceneError(f"{where}: cannot read mesh {str(path)!r}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise SceneError(f"{where}: {str(path)!r} holds no triangle mesh")
    if not np.all(np.isfinite(loaded.vertices)):
        raise SceneError(f"{where}: {str(path)!r} has NaN or infinite vertex coordinates")
    if not loaded.is_watertight:
        raise SceneError(
            f"{where}: mesh {str(path)!r} is not watertight ({len(loaded.faces)} faces, "
            f"open edges present); fixtures must be closed solids"
        )
    if loaded.volume < 0:
        loaded.invert()
    loaded.apply_scale(scale)
    return loaded


def _check_keys(table: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SceneError(
            f"{where}: unknown key(s) {', '.join(unknown)}; "
            f"valid keys: {', '.join(sorted(allowed))}"
        )


def _table(data: dict[str, Any], key: str, where: str, *, required: bool = False) -> dict[str, Any]:
    value = data.get(key)
    if value is None:
        if required:
            raise SceneError(f"{where}: missing required table [{key}]")
        return {}
    if not isinstance(value, dict):
        raise SceneError(f"{where}: [{key}] must be a table")
    return value


def _number(
    table: dict[str, Any],
    key: str,
    where: str,
    *,
    default: float | None = None,
    positive: bool = False,
) -> float:
    value = table.get(key, default)
    if value is None:
        raise SceneError(f"{where}: missing required key {key!r}")
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise SceneError(f"{where}: {key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise SceneError(f"{where}: {key} must be > 0, got {value!r}")
    return float(value)


def _vector(
    table: dict[str, Any],
    key: str,
    n: int,
    where: str,
    *,
    default: Any = None,
    required: bool = False,
    positive: bool = False,
) -> np.ndarray:
    value = table.get(key, None if required else default)
    if value is None:
        raise SceneError(f"{where}: missing required key {key!r} (a list of {n} numbers)")
    ok = (
        isinstance(value, list | tuple)
        and len(value) == n
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in value
        )
    )
    if not ok:
        raise SceneError(f"{where}: {key} must be a list of {n} finite numbers, got {value!r}")
    vector = np.asarray(value, dtype=float)
    if positive and np.any(vector <= 0):
        raise SceneError(f"{where}: every entry of {key} must be > 0, got {value!r}")
    return vector


def _param(raw: dict[str, Any], key: str, where: str, default: Any) -> Any:
    if key not in raw:
        if default is primitives.REQUIRED:
            raise SceneError(f"{where}: missing required key {key!r}")
        return default
    value = raw[key]
    if isinstance(default, str) or default is primitives.REQUIRED and key == "file":
        if not isinstance(value, str):
            raise SceneError(f"{where}: {key} must be a string, got {value!r}")
        return value
    if isinstance(default, int) and not isinstance(default, bool) and key == "sections":
        if isinstance(value, bool) or not isinstance(value, int) or value < 3:
            raise SceneError(f"{where}: {key} must be an integer >= 3, got {value!r}")
        return value
    if isinstance(value, list):
        return _vector(raw, key, len(value), where, positive=True)
    return _number(raw, key, where, positive=True)
