"""Colours and sizes of every layer, in one frozen dataclass.

Colours are ``0xRRGGBB`` integers (what three.js and meshcat take). The plan colours follow
Figure 6 of the paper in spirit: an end move green, a stretch re-lay cyan, freeing an end from
a tunnel red (it takes cable out), threading amber, laying back light green; held points white.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

#: The golden-ratio hue step: consecutive cells get hues far apart.
_GOLDEN = 0.618033988749895


@dataclass(frozen=True)
class Palette:
    """Colours, opacities and sizes of the layers.

    Attributes:
        board: board plate colour.
        fixture: colour of a fixture the gripper can reach around.
        tunnel_fixture: tint of a fixture marked as a tunnel.
        cell_opacity: opacity of a free-space cell (0 invisible .. 1 opaque).
        tunnel_cell_opacity: opacity of a tunnel cell (drawn darker and outlined).
        tunnel_outline: colour of the outline of a tunnel cell.
        graph_vertex: colour of a cell vertex of the spatial graph.
        tunnel_vertex: colour of a tunnel vertex.
        outside_vertex: colour of the outside vertex ``-1``.
        graph_edge: colour of the graph edges.
        vertex_radius_m: radius of a graph vertex sphere [m].
        cable_current: colour of the current cable.
        cable_goal: colour of the goal cable.
        goal_opacity: opacity of the goal cable (so the current one shows through).
        end_step: colour of an end move's path (``end`` steps).
        stretch_step: colour of a stretch re-lay's path.
        free_end_step: colour of a step freeing an end by a tunnel.
        thread_step: colour of a step threading an end through a tunnel.
        restore_step: colour of a step laying an end back.
        fixed_point: colour of a point a helper gripper holds.
        fixed_point_radius_m: radius of a held-point sphere [m].
        arrow_radius_m: shaft radius of a plan path [m].
        robot: colour of the arm links.
        gripper: colour of the gripper.
        background_top: top of the background gradient (RGB in 0..1).
        background_bottom: bottom of the background gradient (RGB in 0..1).
    """

    board: int = 0x4A5568
    fixture: int = 0xC9CDD2
    tunnel_fixture: int = 0xD9A441
    cell_opacity: float = 0.16
    tunnel_cell_opacity: float = 0.45
    tunnel_outline: int = 0x5B2C06
    graph_vertex: int = 0x1F2937
    tunnel_vertex: int = 0xB45309
    outside_vertex: int = 0x7C3AED
    graph_edge: int = 0x374151
    vertex_radius_m: float = 0.0025
    cable_current: int = 0xF97316
    cable_goal: int = 0x2563EB
    goal_opacity: float = 0.7
    end_step: int = 0x22C55E
    stretch_step: int = 0x06B6D4
    free_end_step: int = 0xE11D2E
    thread_step: int = 0xF59E0B
    restore_step: int = 0x86EFAC
    fixed_point: int = 0xFFFFFF
    fixed_point_radius_m: float = 0.005
    arrow_radius_m: float = 0.0018
    robot: int = 0xB8C4CE
    gripper: int = 0x2F3440
    background_top: tuple[float, float, float] = (0.96, 0.97, 0.98)
    background_bottom: tuple[float, float, float] = (0.70, 0.74, 0.80)

    def step_color(self, phase: str) -> int:
        """Colour of a plan step's path by its phase (``end``, ``stretch``, ``free_end`` ...)."""
        return getattr(self, f"{phase}_step", self.graph_edge)


def cell_color(index: int, *, tunnel: bool = False) -> int:
    """A distinct colour for cell ``index``; tunnel cells get a darker shade of theirs."""
    hue = (index * _GOLDEN) % 1.0
    value = 0.55 if tunnel else 0.92
    r, g, b = colorsys.hsv_to_rgb(hue, 0.65, value)
    return rgb_int(r, g, b)


def rgb_int(r: float, g: float, b: float) -> int:
    """``0xRRGGBB`` from RGB in 0..1."""
    return (round(r * 255) << 16) | (round(g * 255) << 8) | round(b * 255)


DEFAULT_PALETTE = Palette()
