"""The start view: board centred on the orbit target, camera above one front corner.

meshcat 0.3.2 has no call to move the camera's orbit target: the orbit controls always turn
around the world origin. So the whole scene root is shifted so that the centre of the work
volume sits at the origin (``set_transform`` of ``/<root>``), the grid is lowered to the board's
underside and the axes helper (which would mark the shifted origin) is hidden. The camera is
then placed (by default from the +x/+y corner, 45 deg up, so the arm standing at -y is
behind the board instead of in front of it) with the ``position`` property of
``/Cameras/default/rotated/<object>``; that node lives in meshcat's Y-up frame (rotated +90 deg
about x), so a world point ``(x, y, z)`` is ``(x, z, -y)`` there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from polyroute.viz.colors import DEFAULT_PALETTE, Palette

if TYPE_CHECKING:
    from polyroute.scene import WorkCell
    from polyroute.viz.viewer import SceneViewer

#: Vertical field of view of meshcat's default camera [deg].
MESHCAT_FOV_DEG = 75.0


@dataclass(frozen=True)
class CameraOptions:
    """Where the start view looks from.

    Attributes:
        azimuth_deg: direction of the camera seen from the board centre, from world +x towards
            +y [deg]; the default is the front-right corner (the robot stands at -y).
        elevation_deg: angle above the board plane [deg].
        distance_scale: camera distance as a multiple of the distance that just fits the board.
        distance_scale_robot: the same when the robot layer is shown (the arm stands behind
            the board and reaches 0.5 m above it).
    """

    azimuth_deg: float = 40.0
    elevation_deg: float = 45.0
    distance_scale: float = 1.45
    distance_scale_robot: float = 1.9


def view_centre(scene: WorkCell) -> np.ndarray:
    """World point the view turns around: the centre of the work volume."""
    lo, hi = scene.work_bounds_board
    centre = np.append((lo + hi) / 2.0, 1.0)
    return (scene.T_world_board @ centre)[:3]


def camera_position(
    scene: WorkCell, *, options: CameraOptions | None = None, robot: bool = False
) -> np.ndarray:
    """Camera position relative to the view centre, world axes [m]."""
    options = options or CameraOptions()
    half_diagonal = float(np.linalg.norm(scene.board_size_m)) / 2.0
    fit = half_diagonal / np.tan(np.radians(MESHCAT_FOV_DEG / 2.0))
    distance = fit * (options.distance_scale_robot if robot else options.distance_scale)
    az, el = np.radians(options.azimuth_deg), np.radians(options.elevation_deg)
    return distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def set_start_view(
    viewer: SceneViewer,
    scene: WorkCell,
    *,
    options: CameraOptions | None = None,
    palette: Palette = DEFAULT_PALETTE,
) -> None:
    """Centre the scene on the orbit target and place the camera (see the module docstring)."""
    centre = view_centre(scene)
    T_shift = np.eye(4)
    T_shift[:3, 3] = -centre
    viewer.set_transform(f"/{viewer.root}", T_shift)
    floor = (scene.T_world_board @ np.array([0.0, 0.0, -scene.board_thickness_m, 1.0]))[2]
    T_grid = np.eye(4)
    T_grid[2, 3] = floor - centre[2] - 1e-4
    viewer.set_transform("/Grid", T_grid)
    viewer.set_visible("/Grid", False)
    viewer.set_visible("/Axes", False)
    x, y, z = camera_position(scene, options=options, robot="robot" in viewer.layers)
    viewer.set_property("/Cameras/default/rotated/<object>", "position", [x, z, -y])
    viewer.set_property("/Background", "top_color", list(palette.background_top))
    viewer.set_property("/Background", "bottom_color", list(palette.background_bottom))
