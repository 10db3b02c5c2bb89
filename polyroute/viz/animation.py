"""Animation of the robot executing a plan, with meshcat's animation API.

The joint path is ``q_start`` then every waypoint of every step, in order; each segment is a
straight line in joint space (as the planner checked it) lasting ``max |dq| / joint_speed``
(at least ``min_segment_s``). Keyframes every ``key_step_s`` hold the pose of each robot node
(``robot/<geometry>``); the viewer interpolates between them. When cable states are given
(``cable_states[k]`` is the cable after step ``k``), each is a tube ``animation/cable/<k>``
shown from the end of step ``k`` until the end of step ``k + 1``, and ``cables/current`` is
hidden from the end of step 0. The animation is loaded paused at time 0; the viewer's
*Animations* controls play, pause and scrub it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from polyroute.viz.colors import DEFAULT_PALETTE, Palette
from polyroute.viz.errors import ViewerError
from polyroute.viz.layers import add_cable
from polyroute.viz.robot_layer import LinkPlacer

if TYPE_CHECKING:
    from polyroute.robot.motions import RobotPlan
    from polyroute.viz.viewer import SceneViewer


@dataclass(frozen=True)
class AnimationOptions:
    """Timing of the plan animation.

    Attributes:
        fps: frame rate meshcat counts keyframe times in [1/s].
        joint_speed_rad_s: speed of the fastest joint on a segment [rad/s].
        min_segment_s: shortest segment (gripper open/close waypoints do not move) [s].
        key_step_s: time between keyframes [s].
        play: start playing as soon as the page loads.
        repetitions: how often the animation plays.
    """

    fps: int = 30
    joint_speed_rad_s: float = 1.2
    min_segment_s: float = 0.25
    key_step_s: float = 0.1
    play: bool = False
    repetitions: int = 1

    def __post_init__(self) -> None:
        if self.fps <= 0 or self.joint_speed_rad_s <= 0 or self.key_step_s <= 0:
            raise ViewerError(f"fps, joint_speed_rad_s and key_step_s must be positive: {self}")
        if self.min_segment_s < 0 or self.repetitions < 1:
            raise ViewerError(f"min_segment_s must be >= 0 and repetitions >= 1: {self}")


def joint_timeline(
    plan: RobotPlan, *, options: AnimationOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times [s] and configurations of the keyframes, and the time each step ends [s].

    Returns:
        ``(times (K,), qs (K, nq), step_end_s (len(plan.steps),))``.
    """
    knots = [np.asarray(plan.q_start, dtype=float)]
    step_of_knot = [-1]
    for k, motion in enumerate(plan.steps):
        for waypoint in motion.waypoints:
            knots.append(np.asarray(waypoint.q, dtype=float))
            step_of_knot.append(k)
    times, qs = [0.0], [knots[0]]
    step_end = np.zeros(len(plan.steps))
    t = 0.0
    for i in range(1, len(knots)):
        dq = knots[i] - knots[i - 1]
        duration = max(float(np.abs(dq).max()) / options.joint_speed_rad_s, options.min_segment_s)
        n = max(1, int(np.ceil(duration / options.key_step_s)))
        for s in range(1, n + 1):
            times.append(t + duration * s / n)
            qs.append(knots[i - 1] + dq * s / n)
        t += duration
        step_end[step_of_knot[i]] = t
    return np.array(times), np.array(qs), step_end


def add_plan_animation(
    viewer: SceneViewer,
    placer: LinkPlacer,
    plan: RobotPlan,
    *,
    cable_states: Sequence[np.ndarray] | None = None,
    cable_radius_m: float = 0.003,
    options: AnimationOptions | None = None,
    palette: Palette = DEFAULT_PALETTE,
    robot_layer: str = "robot",
) -> float:
    """Animate the ``robot`` layer (added with ``placer``) along ``plan``.

    Returns:
        The duration of the animation [s].

    Raises:
        ViewerError: ``cable_states`` does not have one entry per step.
    """
    options = options or AnimationOptions()
    mc = viewer.meshcat
    if cable_states is not None and len(cable_states) != len(plan.steps):
        raise ViewerError(
            f"cable_states needs one cable (N, 3) per robot step: got {len(cable_states)} for "
            f"{len(plan.steps)} steps"
        )
    times, qs, step_end = joint_timeline(plan, options=options)
    animation = mc.animation.Animation(default_framerate=options.fps)
    nodes = [
        _frame_visualizer(mc, animation, viewer.path(f"{robot_layer}/{n}")) for n in placer.names
    ]
    for t, q in zip(times, qs, strict=True):
        frame = float(t * options.fps)
        for node, T in zip(nodes, placer.placements(q), strict=True):
            node.current_frame = frame
            node.set_transform(T)
    if cable_states is not None:
        _animate_cables(viewer, animation, cable_states, step_end, cable_radius_m, options, palette)
    viewer.set_animation(animation, play=options.play, repetitions=options.repetitions)
    return float(times[-1])


def _animate_cables(
    viewer: SceneViewer,
    animation: Any,
    cable_states: Sequence[np.ndarray],
    step_end: np.ndarray,
    radius_m: float,
    options: AnimationOptions,
    palette: Palette,
) -> None:
    mc = viewer.meshcat
    fps = options.fps
    for k, points in enumerate(cable_states):
        name = f"{k:03d}"
        add_cable(
            viewer,
            name,
            points,
            radius_m=radius_m,
            color=palette.cable_current,
            layer="animation/cable",
        )
        node = _frame_visualizer(mc, animation, viewer.path(f"animation/cable/{name}"))
        keys = [(0.0, False), (step_end[k], True)]
        if k + 1 < len(step_end):
            keys.append((step_end[k + 1], False))
        for t, visible in keys:
            node.current_frame = float(t * fps)
            node.set_property("visible", "boolean", visible)
        viewer.set_visible(f"animation/cable/{name}", False)
    if "cables/current" in viewer.layers:
        node = _frame_visualizer(mc, animation, viewer.path("cables/current"))
        for t, visible in ((0.0, True), (step_end[0], False)):
            node.current_frame = float(t * fps)
            node.set_property("visible", "boolean", visible)


def _frame_visualizer(mc: Any, animation: Any, path: str) -> Any:
    entries = tuple(p for p in path.split("/") if p)
    return mc.animation.AnimationFrameVisualizer(animation, mc.path.Path(entries), 0)
