"""Stand-ins for what the robot stage reads of a manipulation plan and a scene, for tests that
plan motions for synthetic steps."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Point:
    """A pick or place: a position and, optionally, the cable's tangent there."""

    position_m: np.ndarray
    tangent: np.ndarray | None = None


@dataclass(frozen=True)
class Step:
    name: str
    pick: object
    place: Point


@dataclass(frozen=True)
class Plan:
    steps: tuple[Step, ...]


@dataclass(frozen=True)
class Scene:
    board_size_m: tuple[float, float] = (0.38, 0.38)
    board_thickness_m: float = 0.01
    T_world_board: np.ndarray = field(default_factory=lambda: np.eye(4))
    T_world_base: np.ndarray | None = None
