"""Outside places out of a robot base's disk, beside the cell the cable comes in by.

An end placed beside the board makes the cable enter the work volume through the cell behind
the place (the goal's neighbour of ``-1``). Slid along its wall out of a :class:`KeepOut` disk
(:meth:`SpatialGraph.outside_point`), a place can end up behind another cell, and the move then
gives another configuration than the one it was planned for (a random work cell's demo went to
its move limit that way). :func:`kept_out_place` keeps the slide beside the same cell, or says
there is no such place.
"""

from __future__ import annotations

import numpy as np

from polyroute.errors import EncodingError
from polyroute.graph import KeepOut, SpatialGraph
from polyroute.locate import locator_for
from polyroute.transforms import inverse, transform_points

#: Candidate places along the wall line are this far apart [m].
WALL_STEP_M = 0.002
#: The cell behind a place is the one holding the point this far inside the wall [m].
INSIDE_M = 0.001


def kept_out_place(
    graph: SpatialGraph, position_m: np.ndarray, keep_out: KeepOut
) -> np.ndarray | None:
    """An outside place out of ``keep_out`` with the same cell behind it as ``position_m``.

    ``position_m`` (world frame) lies on a wall line (:meth:`SpatialGraph.outside_point`). The
    wall's own slide is tried first, then points of the same wall line nearest first. ``None``
    when no point of the line out of the disk has that cell behind it.
    """
    lo, hi = graph.work_bounds_board
    p = transform_points(inverse(graph.T_world_board), np.asarray(position_m, dtype=float)[None])[0]
    beyond = (p[:2] < lo[:2]) | (p[:2] > hi[:2])
    axis = int(np.argmax(beyond)) if beyond.any() else 0
    along = 1 - axis
    steps = np.arange(lo[along], hi[along] + WALL_STEP_M / 2, WALL_STEP_M)
    steps = steps[np.argsort(np.abs(steps - p[along]), kind="stable")]
    line = np.repeat(p[None], len(steps), axis=0)
    line[:, along] = steps
    slid = transform_points(
        inverse(graph.T_world_board), graph.outside_point(position_m, keep_out=keep_out)[None]
    )
    candidates = np.vstack([slid, line])
    out = np.array([keep_out.distance_m(c) >= keep_out.radius_m for c in candidates])
    cells = _cells_behind(graph, np.vstack([p[None], candidates]))
    if cells is None:
        return None
    match = np.flatnonzero(out & (cells[1:] == cells[0]))
    if not len(match):
        return None
    return transform_points(graph.T_world_board, candidates[match[0]][None])[0]


def _cells_behind(graph: SpatialGraph, points_board: np.ndarray) -> np.ndarray | None:
    """The cell holding each board-frame point moved just inside the side walls (``-1``: none)."""
    lo, hi = graph.work_bounds_board
    inside = points_board.copy()
    inside[:, :2] = np.clip(inside[:, :2], lo[:2] + INSIDE_M, hi[:2] - INSIDE_M)
    world = transform_points(graph.T_world_board, inside)
    try:
        return locator_for(graph).locate(world)
    except EncodingError:
        return None  # a point inside a fixture deeper than the perception tolerance
