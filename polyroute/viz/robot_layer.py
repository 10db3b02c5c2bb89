"""Layer ``robot``: the arm's meshes and the gripper boxes at a joint configuration.

``meshes="collision"`` (the default of static pages) draws the collision meshes (binary STL,
about 1.9 MB for the UR3) instead of the visual ones (COLLADA, about 6.9 MB), which keeps a
static page near 4 MB instead of 13 MB.

Placements come from pinocchio forward kinematics (``forwardKinematics`` then
``updateGeometryPlacements`` on the robot's visual ``GeometryModel``), composed with the base
pose: ``T_world_geom = T_world_base @ oMg``. Each geometry object is one node
``robot/<geometry name>`` whose transform is that placement, so an animation only moves nodes.
Meshes are sent as files (``.dae``, ``.stl``, ``.obj``) and parsed by the viewer's loaders.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from polyroute.backends import import_pinocchio
from polyroute.viz.colors import DEFAULT_PALETTE, Palette
from polyroute.viz.errors import ViewerError

if TYPE_CHECKING:
    from polyroute.robot.model import RobotModel
    from polyroute.viz.viewer import SceneViewer

_MESH_FORMATS = {".dae": "dae", ".obj": "obj", ".stl": "stl"}


Meshes = Literal["visual", "collision"]


class LinkPlacer:
    """Forward kinematics of every drawn geometry of ``robot``, with its own pinocchio data."""

    def __init__(self, robot: RobotModel, *, meshes: Meshes = "visual") -> None:
        if meshes not in ("visual", "collision"):
            raise ViewerError(f"meshes must be 'visual' or 'collision', got {meshes!r}")
        self._pin = import_pinocchio()
        self.robot = robot
        self.geometry_model = robot.visual_model if meshes == "visual" else robot.collision_model
        self._data = robot.model.createData()
        self._geometry_data = self._pin.GeometryData(self.geometry_model)
        self.names = tuple(_node_name(o.name) for o in self.geometry_model.geometryObjects)

    def placements(self, q: np.ndarray) -> list[np.ndarray]:
        """World pose (4x4) of each drawn geometry at ``q``, in ``names`` order."""
        pin, robot = self._pin, self.robot
        pin.forwardKinematics(robot.model, self._data, robot.check_q(q))
        pin.updateGeometryPlacements(
            robot.model, self._data, self.geometry_model, self._geometry_data
        )
        return [robot.T_world_base @ oMg.homogeneous for oMg in self._geometry_data.oMg]


def add_robot(
    viewer: SceneViewer,
    robot: RobotModel,
    q: np.ndarray | None = None,
    *,
    palette: Palette = DEFAULT_PALETTE,
    layer: str = "robot",
    meshes: Meshes = "visual",
) -> LinkPlacer:
    """Layer ``robot``: every visual geometry of ``robot`` at ``q`` (``robot.q_home`` if None).

    Returns:
        The :class:`LinkPlacer` used, for animating the same nodes.

    Raises:
        ViewerError: a mesh file is missing or of a type the viewer cannot load.
    """
    viewer.register_layer(layer)
    placer = LinkPlacer(robot, meshes=meshes)
    g = viewer.meshcat.geometry
    for obj, name in zip(placer.geometry_model.geometryObjects, placer.names, strict=True):
        is_gripper = name.startswith("gripper")
        color = palette.gripper if is_gripper else palette.robot
        material = g.MeshPhongMaterial(color=color, reflectivity=0.3)
        path = f"{layer}/{name}"
        viewer.set_object(path, _geometry(g, obj), material)
        scale = np.asarray(obj.meshScale, dtype=float)
        if obj.meshPath and not np.allclose(scale, 1.0):
            viewer.set_property(f"{path}/<object>", "scale", scale.tolist())
    set_robot_pose(viewer, placer, robot.q_home if q is None else q, layer=layer)
    return placer


def set_robot_pose(
    viewer: SceneViewer, placer: LinkPlacer, q: np.ndarray, *, layer: str = "robot"
) -> None:
    """Move the ``robot`` layer's nodes to configuration ``q``."""
    for name, T in zip(placer.names, placer.placements(q), strict=True):
        viewer.set_transform(f"{layer}/{name}", T)


def _geometry(g: Any, obj: Any) -> Any:
    shape = obj.geometry
    if type(shape).__name__ == "Box":
        return g.Box((2.0 * np.asarray(shape.halfSide, dtype=float)).tolist())
    path = Path(obj.meshPath) if obj.meshPath else None
    if path is None:
        raise ViewerError(
            f"visual geometry {obj.name!r} is a {type(shape).__name__} without a mesh file; "
            f"the viewer draws mesh files and boxes"
        )
    fmt = _MESH_FORMATS.get(path.suffix.lower())
    if fmt is None or not path.is_file():
        problem = "does not exist" if not path.is_file() else "has an unsupported type"
        raise ViewerError(
            f"mesh {str(path)!r} of {obj.name!r} {problem}; valid types: {', '.join(_MESH_FORMATS)}"
        )
    if fmt == "stl":
        import umsgpack

        contents: Any = umsgpack.Ext(0x12, path.read_bytes())
    else:
        contents = path.read_text(encoding="utf-8", errors="replace")
    return _MeshFile(g, contents, fmt)


def _MeshFile(g: Any, contents: Any, fmt: str) -> Any:  # noqa: N802 - builds a meshcat geometry
    """A meshcat mesh-file geometry tagged ``_meshfile_geometry``.

    meshcat 0.3.2 still writes the deprecated ``_meshfile``, which makes the viewer log a
    warning per mesh.
    """

    class MeshFileGeometry(g.MeshGeometry):
        def lower(self, object_data: Any) -> dict[str, Any]:
            data = super().lower(object_data)
            data["type"] = "_meshfile_geometry"
            return data

    return MeshFileGeometry(contents, fmt)


def _node_name(name: str) -> str:
    return name.replace("/", "_") or "geometry"
