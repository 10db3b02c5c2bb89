"""Visualisation: one meshcat wrapper, the layers of a pipeline result, static HTML export.

``import polyroute.viz`` is light: meshcat (and pinocchio for the robot layer) load when a
:class:`SceneViewer` is built. See ``docs/viz.md``.

>>> from polyroute.viz import write_scene_html
>>> write_scene_html("scene.html", scene=scene, decomposition=d, graph=g)  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import Any

from polyroute.viz.errors import BrowserNotFoundError, ViewerError

_EXPORTS = {
    "SceneViewer": "polyroute.viz.viewer",
    "write_atomic": "polyroute.atomic_write",
    "add_scene": "polyroute.viz.export",
    "write_scene_html": "polyroute.viz.export",
    "SceneOptions": "polyroute.viz.export",
    "add_board": "polyroute.viz.layers",
    "add_cells": "polyroute.viz.layers",
    "add_graph": "polyroute.viz.layers",
    "add_cable": "polyroute.viz.layers",
    "add_plan": "polyroute.viz.layers",
    "add_robot": "polyroute.viz.robot_layer",
    "add_plan_animation": "polyroute.viz.animation",
    "AnimationOptions": "polyroute.viz.animation",
    "CameraOptions": "polyroute.viz.camera",
    "set_start_view": "polyroute.viz.camera",
    "Palette": "polyroute.viz.colors",
    "screenshot": "polyroute.viz.browser",
}

__all__ = ["BrowserNotFoundError", "ViewerError", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    """Load the public names lazily (meshcat is imported only when a viewer is built)."""
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'polyroute.viz' has no attribute {name!r}")
