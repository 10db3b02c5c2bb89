"""A whole pipeline result as one scene: :func:`add_scene` and :func:`write_scene_html`."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from polyroute.viz.animation import AnimationOptions, add_plan_animation
from polyroute.viz.camera import CameraOptions, set_start_view
from polyroute.viz.colors import DEFAULT_PALETTE, Palette
from polyroute.viz.layers import add_board, add_cable, add_cells, add_graph, add_plan
from polyroute.viz.robot_layer import add_robot
from polyroute.viz.viewer import SceneViewer

if TYPE_CHECKING:
    from polyroute.decomposition.base import Decomposition
    from polyroute.encoding import Configuration
    from polyroute.graph import SpatialGraph
    from polyroute.manipulation import ManipulationPlan
    from polyroute.robot.model import RobotModel
    from polyroute.robot.motions import RobotPlan
    from polyroute.scene import WorkCell


@dataclass(frozen=True)
class SceneOptions:
    """What :func:`add_scene` shows at start and how.

    Attributes:
        palette: colours and sizes.
        camera: the start view.
        animation: timing of the robot animation.
        hidden: layers hidden at start (still listed in the controls, tick to show).
        robot_meshes: ``"collision"`` (compact STL, the default) or ``"visual"`` (COLLADA,
            about three times larger) meshes for the arm.
    """

    palette: Palette = DEFAULT_PALETTE
    camera: CameraOptions = field(default_factory=CameraOptions)
    animation: AnimationOptions = field(default_factory=AnimationOptions)
    hidden: tuple[str, ...] = ("cells", "graph")
    robot_meshes: str = "collision"


def add_scene(
    viewer: SceneViewer,
    *,
    scene: WorkCell,
    decomposition: Decomposition | None = None,
    graph: SpatialGraph | None = None,
    current: Configuration | np.ndarray | None = None,
    goal: Configuration | np.ndarray | None = None,
    manipulation: ManipulationPlan | None = None,
    robot_plan: RobotPlan | None = None,
    robot: RobotModel | None = None,
    cable_states: Sequence[np.ndarray] | None = None,
    options: SceneOptions | None = None,
) -> SceneViewer:
    """Add every layer the inputs allow to ``viewer`` and set the start view.

    ``robot`` without ``robot_plan`` draws the arm at its home configuration; ``robot_plan``
    without ``robot`` loads the UR3 at the plan's base pose, draws it at ``q_start`` and adds the
    animation (with ``cable_states``, one cable per step, when given).
    """
    options = options or SceneOptions()
    palette = options.palette
    add_board(viewer, scene, palette=palette)
    cells = graph.cells if graph is not None else decomposition.cells if decomposition else ()
    if cells:
        add_cells(viewer, cells, palette=palette)
    if graph is not None:
        add_graph(viewer, graph, palette=palette)
    radius = scene.cable_radius_m
    if current is not None:
        add_cable(viewer, "current", _points(current), radius_m=radius, color=palette.cable_current)
    if goal is not None:
        add_cable(
            viewer,
            "goal",
            _points(goal),
            radius_m=radius,
            color=palette.cable_goal,
            opacity=palette.goal_opacity,
        )
    if manipulation is not None:
        add_plan(viewer, manipulation, palette=palette)
    if robot_plan is not None and robot is None:
        from polyroute.robot import UR3

        robot = UR3(T_world_base=robot_plan.T_world_base)
    if robot is not None:
        if robot_plan is not None:
            robot = robot.with_base(robot_plan.T_world_base)
        q0 = robot_plan.q_start if robot_plan is not None else None
        placer = add_robot(viewer, robot, q0, palette=palette, meshes=options.robot_meshes)
        if robot_plan is not None and robot_plan.steps:
            add_plan_animation(
                viewer,
                placer,
                robot_plan,
                cable_states=cable_states,
                cable_radius_m=radius,
                options=options.animation,
                palette=palette,
            )
    for layer in options.hidden:
        if layer in viewer.layers:
            viewer.set_visible(layer, False)
    set_start_view(viewer, scene, options=options.camera, palette=palette)
    return viewer


def write_scene_html(
    path: str | os.PathLike[str],
    *,
    scene: WorkCell,
    decomposition: Decomposition | None = None,
    graph: SpatialGraph | None = None,
    current: Configuration | np.ndarray | None = None,
    goal: Configuration | np.ndarray | None = None,
    manipulation: ManipulationPlan | None = None,
    robot_plan: RobotPlan | None = None,
    robot: RobotModel | None = None,
    cable_states: Sequence[np.ndarray] | None = None,
    options: SceneOptions | None = None,
    title: str | None = None,
) -> Path:
    """Write the scene as one self-contained, offline HTML file, atomically.

    Arguments as for :func:`add_scene`; the viewer is headless (no server, no output).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ViewerError: the file cannot be written (the previous file, if any, is left intact).
    """
    viewer = SceneViewer()
    add_scene(
        viewer,
        scene=scene,
        decomposition=decomposition,
        graph=graph,
        current=current,
        goal=goal,
        manipulation=manipulation,
        robot_plan=robot_plan,
        robot=robot,
        cable_states=cable_states,
        options=options,
    )
    return viewer.save_html(path, title=title or f"polyroute: {scene.name}")


def _points(cable: Any) -> np.ndarray:
    samples = getattr(cable, "samples_m", None)
    return np.asarray(samples if samples is not None else cable, dtype=float)
