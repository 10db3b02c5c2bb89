"""How deep a point or a segment is in the radius-inflated fixture pieces; the cable's invariants.

The *depth* of a point in piece ``k`` is minus its largest plane value ``a x + b y + c z + d``
(the distance to the nearest face plane inside, negative outside) [m]. Along a segment ``a b``
the depth is concave in the parameter, so its deepest point is found by bisection on the slope
and where it first passes a tolerance ``tol`` by bisection on the value. The pieces near a
point are those the grid lists for its cell whose inflated bounds hold it. Board frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.sim.kinematic_kernels.jit import F1, F2, GEOMETRY, kernel

#: Columns of a trace row (:func:`measure`): grasp offset [m], largest strain, its segment,
#: deepest node [m], deepest segment point [m], its segment and its piece (-1: none).
TRACE_COLUMNS = 7
#: Bisection steps along a segment (its deepest point to 2**-30 of its length).
_BISECTIONS = 30
_ENTRY_SIGNATURE = f"Tuple((int64, float64, int64, float64))({F2}, float64, {GEOMETRY})"
_MEASURE_SIGNATURE = f"void({F2}, float64, {GEOMETRY}, {F1})"
_DEEPEST_SIGNATURE = f"Tuple((float64, int64, int64))({F2}, {GEOMETRY})"


@njit(nogil=True, inline="always")
def grid_cell(grid: np.ndarray, x: float, y: float) -> int:
    """Grid cell of (x, y), or -1 off the grid."""
    gx = (x - grid[0]) * grid[2]
    gy = (y - grid[1]) * grid[2]
    if gx < 0.0 or gy < 0.0 or gx >= grid[3] or gy >= grid[4]:
        return -1
    return int(gy) * int(grid[3]) + int(gx)


@njit(nogil=True, inline="always")
def _value(planes: np.ndarray, k: int, x: float, y: float, z: float) -> tuple[float, float, int]:
    """Largest plane value of piece ``k`` at (x, y, z), and that of its outer faces and its row.

    Stops once outside (the value is then >= 0); a piece with no outer face gives its largest.
    """
    best, outer, row, any_row = -np.inf, -np.inf, -1, 0
    for h in range(planes.shape[1]):
        v = planes[k, h, 0] * x + planes[k, h, 1] * y + planes[k, h, 2] * z + planes[k, h, 3]
        if v > best:
            best, any_row = v, h
            if v >= 0.0:
                break
        if planes[k, h, 4] > 0.5 and v > outer:
            outer, row = v, h
    if row < 0:
        return best, best, any_row
    return best, outer, row


@njit(nogil=True)
def inside(
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    x: float,
    y: float,
    z: float,
    depth: float,
) -> tuple[float, int, int]:
    """A piece that (x, y, z) is deeper in than ``depth``: (outer value, piece, outer row).

    ``(0, -1, 0)`` when there is none; pushing the point by minus the value along the row's
    normal takes it out of the piece through the fixture's surface.
    """
    c = grid_cell(grid, x, y)
    if c >= 0:
        for q in range(index[c], index[c + 1]):
            k = index[q]
            if (
                boxes[k, 0] <= x <= boxes[k, 3]
                and boxes[k, 1] <= y <= boxes[k, 4]
                and boxes[k, 2] <= z <= boxes[k, 5]
            ):
                v, outer, h = _value(planes, k, x, y, z)
                if v < -depth:
                    return outer, k, h
    return 0.0, -1, 0


@njit(nogil=True)
def _point_depth(
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    x: float,
    y: float,
    z: float,
) -> tuple[float, int]:
    """Depth of (x, y, z) in the inflated piece it is deepest in, and that piece (0, -1: none)."""
    depth, piece = 0.0, -1
    c = grid_cell(grid, x, y)
    if c < 0:
        return depth, piece
    for q in range(index[c], index[c + 1]):
        k = index[q]
        if (
            boxes[k, 0] <= x <= boxes[k, 3]
            and boxes[k, 1] <= y <= boxes[k, 4]
            and boxes[k, 2] <= z <= boxes[k, 5]
        ):
            v = _value(planes, k, x, y, z)[0]
            if -v > depth:
                depth, piece = -v, k
    return depth, piece


@njit(nogil=True)
def _depth_along(
    planes: np.ndarray, k: int, a: np.ndarray, b: np.ndarray, enough: float
) -> tuple[float, float]:
    """Depth of segment ``a b`` in inflated piece ``k`` and the parameter of its deepest point.

    Along the segment the depth ``d(t) = min_h -(v_h(a) + t (v_h(b) - v_h(a)))`` is concave:
    the face that sets it rises with ``t`` past the maximum and falls before it, so bisection on
    its slope finds the maximum. ``min_h max(-v_h(a), -v_h(b))`` bounds it from above: when the
    bound is at most 0 (both ends outside one face) the segment misses the piece, and when it
    is at most ``enough`` the bound is returned as it is (at the middle).
    """
    bound = np.inf
    for h in range(planes.shape[1]):
        n = planes[k, h]
        va = n[0] * a[0] + n[1] * a[1] + n[2] * a[2] + n[3]
        vb = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3]
        bound = min(bound, max(-va, -vb))
    if bound <= 0.0 or bound <= enough:
        return bound, 0.5
    lo, hi = 0.0, 1.0
    best = -np.inf
    for _ in range(_BISECTIONS):
        t = 0.5 * (lo + hi)
        best, slope = -np.inf, 0.0
        for h in range(planes.shape[1]):
            n = planes[k, h]
            va = n[0] * a[0] + n[1] * a[1] + n[2] * a[2] + n[3]
            vb = n[0] * b[0] + n[1] * b[1] + n[2] * b[2] + n[3]
            v = va + t * (vb - va)
            if v > best:
                best, slope = v, vb - va
        if slope > 0.0:
            hi = t
        else:
            lo = t
    return -best, 0.5 * (lo + hi)


@njit(nogil=True)
def _entry_along(
    planes: np.ndarray, k: int, a: np.ndarray, b: np.ndarray, t_max: float, tol: float
) -> float:
    """First parameter of segment ``a b`` deeper than ``tol`` in piece ``k`` (before ``t_max``).

    The depth is concave along the segment and deeper than ``tol`` at ``t_max``: it rises up to
    there, so bisection finds where it crosses ``tol``.
    """
    lo, hi = 0.0, t_max
    for _ in range(_BISECTIONS):
        t = 0.5 * (lo + hi)
        x = a[0] + t * (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        z = a[2] + t * (b[2] - a[2])
        if -_value(planes, k, x, y, z)[0] > tol:
            hi = t
        else:
            lo = t
    return hi


@njit(nogil=True)
def _segment_depth(
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    tol: float,
    quick: bool,
) -> tuple[float, int, float, int]:
    """The deepest point of segment ``a b`` in an inflated piece, and its first one past ``tol``.

    Returns (depth, piece, entry parameter, entry piece): ``(0, -1, 1, -1)`` when the segment
    is outside every piece; the entry is ``(1, -1)`` when it is nowhere deeper than ``tol``.
    The pieces are those listed in the grid cells under the segment's bounds whose inflated box
    the bounds overlap. ``quick``: only whether it goes deeper than ``tol`` counts, the depth
    may be an upper bound up to ``tol``, and the first piece found deeper is returned.
    """
    depth, piece, entry, entered = 0.0, -1, 1.0, -1
    x0, x1 = min(a[0], b[0]), max(a[0], b[0])
    y0, y1 = min(a[1], b[1]), max(a[1], b[1])
    z0, z1 = min(a[2], b[2]), max(a[2], b[2])
    nx, ny = int(grid[3]), int(grid[4])
    i0 = max(int(np.floor((x0 - grid[0]) * grid[2])), 0)
    i1 = min(int(np.floor((x1 - grid[0]) * grid[2])), nx - 1)
    j0 = max(int(np.floor((y0 - grid[1]) * grid[2])), 0)
    j1 = min(int(np.floor((y1 - grid[1]) * grid[2])), ny - 1)
    for gj in range(j0, j1 + 1):
        for gi in range(i0, i1 + 1):
            c = gj * nx + gi
            for q in range(index[c], index[c + 1]):
                k = index[q]
                if (
                    x0 > boxes[k, 3]
                    or y0 > boxes[k, 4]
                    or z0 > boxes[k, 5]
                    or x1 < boxes[k, 0]
                    or y1 < boxes[k, 1]
                    or z1 < boxes[k, 2]
                ):
                    continue
                d, t = _depth_along(planes, k, a, b, tol if quick else -np.inf)
                if d > depth:
                    depth, piece = d, k
                if d > tol and quick:
                    return depth, piece, t, k
                if d > tol:
                    e = _entry_along(planes, k, a, b, t, tol)
                    if e < entry:
                        entry, entered = e, k
    return depth, piece, entry, entered


@njit(nogil=True)
def cut(
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    tol: float,
) -> int:
    """A piece segment ``a b`` goes more than ``tol`` into, or -1."""
    return _segment_depth(planes, boxes, index, grid, a, b, tol, True)[3]


@njit(nogil=True, inline="always")
def distance(nodes: np.ndarray, i: int, j: int) -> float:
    """Distance between nodes ``i`` and ``j`` [m]."""
    dx = nodes[i, 0] - nodes[j, 0]
    dy = nodes[i, 1] - nodes[j, 1]
    dz = nodes[i, 2] - nodes[j, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@kernel(_ENTRY_SIGNATURE)
def path_entry(
    path: np.ndarray,
    tol: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
) -> tuple[int, float, int, float]:
    """Where the polyline ``path`` first goes deeper than ``tol`` into an inflated piece.

    Returns ``(leg, parameter along it, piece, depth of that leg [m])``, or
    ``(-1, 0, -1, 0)`` when it never does.
    """
    for leg in range(len(path) - 1):
        depth, _, entry, piece = _segment_depth(
            planes, boxes, index, grid, path[leg], path[leg + 1], tol, False
        )
        if piece >= 0:
            return leg, entry, piece, depth
    return -1, 0.0, -1, 0.0


@kernel(_MEASURE_SIGNATURE)
def measure(
    nodes: np.ndarray,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    out: np.ndarray,
) -> None:
    """The cable's invariants into ``out``, a trace row (see :data:`TRACE_COLUMNS`).

    ``out[0]``, the grasp offset, is the caller's; then the largest segment length over
    ``rest``, less 1, and its segment; the deepest node centre in an inflated piece [m]; the
    deepest point of a segment [m], its segment and its piece (-1: none).
    """
    strain, strained, node_depth, segment_depth, deepest_at, piece = -1.0, 0, 0.0, 0.0, 0, -1
    for i in range(len(nodes)):
        x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
        node_depth = max(node_depth, _point_depth(planes, boxes, index, grid, x, y, z)[0])
        if i + 1 < len(nodes):
            s = distance(nodes, i, i + 1) / rest - 1.0
            if s > strain:
                strain, strained = s, i
            d, k, _, _ = _segment_depth(
                planes, boxes, index, grid, nodes[i], nodes[i + 1], np.inf, False
            )
            if d > segment_depth:
                segment_depth, deepest_at, piece = d, i, k
    out[1], out[2], out[3] = strain, strained, node_depth
    out[4], out[5], out[6] = segment_depth, deepest_at, piece


@kernel(_DEEPEST_SIGNATURE)
def deepest(
    points: np.ndarray, planes: np.ndarray, boxes: np.ndarray, index: np.ndarray, grid: np.ndarray
) -> tuple[float, int, int]:
    """Deepest penetration of ``points`` into an inflated piece: (depth, point, piece).

    The depth is minus the largest plane value; ``(0, -1, -1)`` when every point is outside.
    """
    depth, which, piece = 0.0, -1, -1
    for i in range(len(points)):
        d, k = _point_depth(planes, boxes, index, grid, points[i, 0], points[i, 1], points[i, 2])
        if d > depth:
            depth, which, piece = d, i, k
    return depth, which, piece
