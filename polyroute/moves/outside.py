"""Places and carried paths out of a robot base's disk (:class:`KeepOut`).

Places in a cell move within it (:func:`kept_out_cell_place`), a carried path goes round the
disk (:func:`round_disk`).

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
from polyroute.moves.points import GRIPPER_ROOM_M, PlacePoint, fixture_clearance_m
from polyroute.sequences import OUTSIDE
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
    out = keep_out.outside(candidates)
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


def place_out_of_disk(
    graph: SpatialGraph, place: PlacePoint, keep_out: KeepOut, *, retry: bool, clear_m: float
) -> PlacePoint:
    """``place`` moved out of ``keep_out`` if it lies in the disk; else, or when it cannot, as is.

    An outside place slides along its wall beside the same cell (:func:`kept_out_place`), but
    not on a ``retry`` after a missed move: a slide can need more cable than the move has to
    spare and pull the rest of it along, so the place the plan meant is kept. A place in a cell
    moves to the nearest point of that cell out of the disk with room for the fingers
    (:func:`kept_out_cell_place`, at least ``clear_m`` to the fixtures). A place that cannot be
    moved stays: the robot stage says why it cannot reach it.
    """
    p_board = transform_points(inverse(graph.T_world_board), place.position_m[None])[0]
    if keep_out.outside(p_board[None])[0]:
        return place
    if place.vertex != OUTSIDE:
        point = kept_out_cell_place(
            graph, place.position_m, place.vertex, keep_out, clear_m=clear_m,
            room_m=GRIPPER_ROOM_M,
        )  # fmt: skip
    elif retry:
        point = None
    else:
        point = kept_out_place(graph, place.position_m, keep_out)
    return place if point is None else PlacePoint(point, place.tangent, place.vertex,
                                                   place.source)  # fmt: skip


#: Candidate places in a cell lie on a grid of this step over the cell's bounding box [m].
GRID_STEP_M = 0.005


def kept_out_cell_place(
    graph: SpatialGraph,
    position_m: np.ndarray,
    vertex: int,
    keep_out: KeepOut,
    *,
    clear_m: float,
    room_m: float,
) -> np.ndarray | None:
    """A place in cell ``vertex`` out of ``keep_out``, near ``position_m`` (world frame).

    Candidates lie on a :data:`GRID_STEP_M` grid over the cell's bounding box in the board
    frame (from its low corner) at ``position_m``'s height above the board; those in the cell
    and out of the disk with at least ``clear_m`` to every fixture piece
    (:func:`fixture_clearance_m`) count, those with ``room_m`` first, nearest ``position_m``
    first. ``position_m`` itself when it is out of the disk; ``None`` when no candidate counts.
    """
    T_board_world = inverse(graph.T_world_board)
    p = transform_points(T_board_world, np.asarray(position_m, dtype=float)[None])[0]
    if keep_out.outside(p[None])[0]:
        return np.asarray(position_m, dtype=float)
    cell = graph.cells[vertex]
    corners = transform_points(T_board_world, cell.vertices_m)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    xs, ys = (np.arange(lo[k], hi[k] + GRID_STEP_M / 2, GRID_STEP_M) for k in (0, 1))
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    board = np.column_stack([grid, np.full(len(grid), p[2])])
    board = board[keep_out.outside(board)]
    world = transform_points(graph.T_world_board, board) if len(board) else board
    world = world[cell.contains(world)] if len(world) else world
    if not len(world):
        return None
    clearance = fixture_clearance_m(graph, world)
    order = np.argsort(np.linalg.norm(world - position_m, axis=1), kind="stable")
    for enough in (room_m, clear_m):
        fit = order[clearance[order] >= enough]
        if len(fit):
            return world[fit[0]]
    return None


#: Via points are kept this far beyond the disk's rim [m].
RIM_MARGIN_M = 0.005
#: A path led round the disk has a point on its rim every this many degrees.
ARC_STEP_DEG = 10.0


def round_disk(
    graph: SpatialGraph,
    start_m: np.ndarray,
    via_m: tuple[np.ndarray, ...],
    end_m: np.ndarray,
    keep_out: KeepOut,
) -> tuple[np.ndarray, ...]:
    """``via_m`` with the path from ``start_m`` to ``end_m`` kept out of ``keep_out``.

    The carried point of a move goes through its via points (world frame); over the robot's
    base the arm would fold on itself. Via points in the disk move out radially to
    :data:`RIM_MARGIN_M` beyond the rim, and a leg whose straight line crosses the disk goes
    round it along the rim (the shorter way). The ends stay as they are.
    """
    T_board_world = inverse(graph.T_world_board)
    path = transform_points(T_board_world, np.array([start_m, *via_m, end_m], dtype=float))
    c = np.asarray(keep_out.centre_board_m, dtype=float)
    rim = keep_out.radius_m + RIM_MARGIN_M
    inner = path[1:-1]
    offset = inner[:, :2] - c
    r = np.linalg.norm(offset, axis=1)
    inside = r < keep_out.radius_m
    if inside.any():
        direction = np.where(r[:, None] > 1e-9, offset / np.maximum(r, 1e-9)[:, None], [1.0, 0.0])
        inner[inside, :2] = c + rim * direction[inside]
    out: list[np.ndarray] = []
    for k in range(len(path) - 1):
        if k > 0:
            out.append(path[k])  # a via point
        out.extend(_arc_between(path[k], path[k + 1], c, rim, keep_out.radius_m))
    return tuple(transform_points(graph.T_world_board, np.array(out))) if out else ()


def _arc_between(
    a: np.ndarray, b: np.ndarray, centre: np.ndarray, rim_m: float, radius_m: float
) -> list[np.ndarray]:
    """Points on the circle of ``rim_m`` leading from ``a`` to ``b`` round the disk (board frame).

    None when the straight leg keeps out of the disk of ``radius_m``. Heights are interpolated.
    """
    ab = b[:2] - a[:2]
    t = float(np.clip((centre - a[:2]) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0))
    if np.linalg.norm(a[:2] + t * ab - centre) >= radius_m:
        return []
    ta = np.arctan2(*(a[:2] - centre)[::-1])
    tb = np.arctan2(*(b[:2] - centre)[::-1])
    sweep = (tb - ta + np.pi) % (2 * np.pi) - np.pi  # the shorter way round
    n = int(np.ceil(abs(np.degrees(sweep)) / ARC_STEP_DEG))
    out = []
    for k in range(1, n):
        theta = ta + sweep * k / n
        z = a[2] + (b[2] - a[2]) * k / n
        out.append(np.array([centre[0] + rim_m * np.cos(theta),
                             centre[1] + rim_m * np.sin(theta), z]))  # fmt: skip
    return out
