"""Kernels of the kinematic cable engine, compiled with numba: drag, lay, drop, relax, checks.

Everything is in the board frame (the board top is ``z = 0``). The cable is the rows of an
``(N, 3)`` node array with one rest length between neighbours; ``pinned[i]`` nodes never move.
Fixture piece ``k`` is

- ``planes[k]``: rows ``[a, b, c, d, outer]``, ``a x + b y + c z + d <= 0`` inside, unit
  normals, *inflated* by the cable radius (a node centre outside keeps the cable surface outside
  the piece), padded with ``[0, 0, 0, -1, 0]``; the bottom plane of a piece standing on the board
  is left out (the board is there). ``outer`` is 1 for a face on the fixture's surface, 0 for one
  its neighbouring piece covers: a point is pushed out through outer faces only, never into the
  next piece of the same fixture;
- ``boxes[k]``: its inflated bounds ``(xmin, ymin, zmin, xmax, ymax, zmax)``;
- ``foot[k]``: rows ``[a, b, c]`` of its footprint seen from above, ``a x + b y + c <= 0``
  inside (not inflated), padded with ``[0, 0, -1]``;
- ``info[k] = (kind, top, mid, cx, cy)``: its kind, :data:`LOW` (standing on the board, low: a
  cable rests on it), :data:`DECK` (free space under it: a cable rests on it from above, passes
  under it from below) or :data:`TALL` (standing on the board and tall: a cable over it slides
  off), its top and mid height and its footprint centre [m];

and ``grid = (x0, y0, 1 / cell, nx, ny)`` with ``index[index[c]:index[c + 1]]`` the pieces whose
inflated bounds overlap grid cell ``c`` (row-major; points off the grid meet no piece). The
geometry arguments ``planes, boxes, index, grid`` come in this order everywhere.

The *depth* of a point in a piece is minus its largest plane value (the distance to the
nearest face plane inside, negative outside); the depth of a segment is that of its deepest
point, and ``tol`` the most a node or a segment may go into an inflated piece [m]. A node is
*placed* (:func:`_place`) at the point nearest its target within the rest length of its
neighbour, outside the inflated pieces, above the board and with the segment to that
neighbour no deeper than ``tol``; the drag, the lay and the respacing place every node they
move, so a cable they return satisfies the invariants node by node.

This module imports numba, so :mod:`polyroute.sim.kinematic` imports it on first use. The entry
points have explicit signatures and ``cache=True`` (compiled once per machine); the kernels stay
in one module because numba's cache does not notice a change to a kernel imported from another
file.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.progress import announce_kernel_compile

announce_kernel_compile(__file__, "kinematic cable")

#: Piece kinds (see the module docstring).
LOW, DECK, TALL = 0, 1, 2
#: Outcomes of a drag: the gripper walked the whole path; it stopped where the rope to a held
#: node went taut; it stopped where a node behind it could not follow.
DONE, HALTED, CAUGHT = 0, 1, 2
#: Columns of a trace row (:func:`measure`): grasp offset [m], largest strain, its segment,
#: deepest node [m], deepest segment point [m], its segment and its piece (-1: none).
TRACE_COLUMNS = 7

_F1, _F2, _F3 = "float64[::1]", "float64[:, ::1]", "float64[:, :, ::1]"
_I1, _B1 = "int64[::1]", "boolean[::1]"
_GEOMETRY = f"{_F3}, {_F2}, {_I1}, {_F1}"  # planes, boxes, index, grid
_DRAG_SIGNATURE = (
    f"Tuple((float64, int64, int64, int64))({_F2}, int64, {_F2}, float64, {_B1}, float64, "
    f"{_GEOMETRY}, float64, float64, float64, {_F2})"
)
_LAY_SIGNATURE = (
    f"int64({_F2}, int64, {_F1}, int64, {_B1}, float64, {_GEOMETRY}, float64, float64, float64)"
)
_SETTLE_SIGNATURE = (
    f"int64({_F2}, {_B1}, int64, float64, {_GEOMETRY}, {_F3}, {_F2}, float64, int64, int64, "
    "float64, float64, float64)"
)
_PUSH_SIGNATURE = f"void({_F2}, {_B1}, {_GEOMETRY}, float64)"
_DEEPEST_SIGNATURE = f"Tuple((float64, int64, int64))({_F2}, {_GEOMETRY})"
_MEASURE_SIGNATURE = f"void({_F2}, float64, {_GEOMETRY}, {_F1})"
_ENTRY_SIGNATURE = f"Tuple((int64, float64, int64, float64))({_F2}, float64, {_GEOMETRY})"

#: A node pushed out of a piece ends this far outside it [m].
_SKIN_M = 1e-6
#: Rounds of pushes per node (a push out of one piece can end in a neighbouring one).
_PUSH_ROUNDS = 4
#: What a node breaks (:func:`_broken`): nothing, the rope's reach, the board, a piece it is
#: in, a piece its segment cuts.
_CLEAR, _FAR, _BELOW, _IN, _CUT = 0, 1, 2, 3, 4
#: Rounds of projections that place a node (:func:`_place`).
_PLACE_ROUNDS = 8
#: Rounds of pulls from both ends of a stretch of rope held at both (:func:`_between`).
_TAUT_ROUNDS = 3
#: Bisection steps along a segment (its deepest point to 2**-30 of its length).
_BISECTIONS = 30
#: A segment midpoint deeper in an inflated piece than this fraction of the radius is pushed out.
_MIDPOINT_DEPTH = 0.5
#: Coincident nodes are parted in directions this far apart, pair after pair [rad].
_GOLDEN_RAD = np.pi * (3.0 - np.sqrt(5.0))


# -- where the fixtures are ----------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _cell(grid: np.ndarray, x: float, y: float) -> int:
    """Grid cell of (x, y), or -1 off the grid."""
    gx = (x - grid[0]) * grid[2]
    gy = (y - grid[1]) * grid[2]
    if gx < 0.0 or gy < 0.0 or gx >= grid[3] or gy >= grid[4]:
        return -1
    return int(gy) * int(grid[3]) + int(gx)


@njit(cache=True, nogil=True, inline="always")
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


@njit(cache=True, nogil=True)
def _inside(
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
    c = _cell(grid, x, y)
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


@njit(cache=True, nogil=True)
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
    c = _cell(grid, x, y)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def _cut(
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


@njit(cache=True, nogil=True, inline="always")
def _distance(nodes: np.ndarray, i: int, j: int) -> float:
    dx = nodes[i, 0] - nodes[j, 0]
    dy = nodes[i, 1] - nodes[j, 1]
    dz = nodes[i, 2] - nodes[j, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(_ENTRY_SIGNATURE, cache=True, nogil=True)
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


@njit(_MEASURE_SIGNATURE, cache=True, nogil=True)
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
            s = _distance(nodes, i, i + 1) / rest - 1.0
            if s > strain:
                strain, strained = s, i
            d, k, _, _ = _segment_depth(
                planes, boxes, index, grid, nodes[i], nodes[i + 1], np.inf, False
            )
            if d > segment_depth:
                segment_depth, deepest_at, piece = d, i, k
    out[1], out[2], out[3] = strain, strained, node_depth
    out[4], out[5], out[6] = segment_depth, deepest_at, piece


# -- placing a node ------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _push_out(
    nodes: np.ndarray,
    i: int,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
) -> None:
    """Move node ``i`` out of every inflated piece (least penetration) and onto the board."""
    for _ in range(_PUSH_ROUNDS):
        if nodes[i, 2] < radius:
            nodes[i, 2] = radius
        v, k, h = _inside(planes, boxes, index, grid, nodes[i, 0], nodes[i, 1], nodes[i, 2], 0.0)
        if k < 0:
            return
        step = _SKIN_M - v
        nodes[i, 0] += step * planes[k, h, 0]
        nodes[i, 1] += step * planes[k, h, 1]
        nodes[i, 2] += step * planes[k, h, 2]
    if nodes[i, 2] < radius:
        nodes[i, 2] = radius


@njit(cache=True, nogil=True, inline="always")
def _pull(nodes: np.ndarray, i: int, j: int, rest: float) -> bool:
    """Pull node ``i`` along the line toward node ``j`` to ``rest`` when farther."""
    d = _distance(nodes, i, j)
    if d <= rest:
        return False
    f = rest / d
    for c in range(3):
        nodes[i, c] = nodes[j, c] + f * (nodes[i, c] - nodes[j, c])
    return True


@njit(cache=True, nogil=True)
def _onto(
    p: tuple[float, float, float],
    c: tuple[float, float, float],
    rest: float,
    exact: bool,
    face: tuple[float, float, float, float],
    floor: float,
) -> tuple[bool, float, float, float]:
    """The point nearest ``p`` outside ``face``, above ``floor``, within ``rest`` of ``c``.

    Returns (found, x, y, z). Outside ``face = (a, b, c, d)`` is ``a x + b y + c z + d >= skin``
    (a unit normal), above ``floor`` is ``z >= floor`` (the board: a node pushed out of a
    leaning face does not go under it); ``exact``: on the sphere of radius ``rest`` round ``c``
    rather than in its ball. The point is ``p`` pushed onto the face plane (and up it to the
    floor), or else the nearest point of the sphere, or else the nearest point of the circle
    where the plane cuts the sphere (and along it to the floor); none when ``c`` is farther
    than ``rest`` inside the face or the circle lies under the floor.
    """
    n0, n1, n2, d = face
    v = n0 * p[0] + n1 * p[1] + n2 * p[2] + d
    push = max(_SKIN_M - v, 0.0)
    x, y, z = p[0] + push * n0, p[1] + push * n1, p[2] + push * n2
    up = 1.0 - n2 * n2  # the height gained along the plane's steepest way up, per unit
    if z < floor:
        if up < 1e-9:
            return False, x, y, z
        t = (floor - z) / up
        x, y, z = x - t * n2 * n0, y - t * n2 * n1, z + t * up
    dx, dy, dz = x - c[0], y - c[1], z - c[2]
    r = np.sqrt(dx * dx + dy * dy + dz * dz)
    if r <= rest and (not exact or r >= rest * (1.0 - 1e-12)):
        return True, x, y, z
    if r > 1e-12:  # the nearest point of the sphere, if it is outside the face
        sx, sy, sz = c[0] + rest / r * dx, c[1] + rest / r * dy, c[2] + rest / r * dz
        if n0 * sx + n1 * sy + n2 * sz + d >= _SKIN_M and sz >= floor:
            return True, sx, sy, sz
    above = n0 * c[0] + n1 * c[1] + n2 * c[2] + d - _SKIN_M
    if abs(above) > rest:  # the plane misses the sphere: all of it inside, or all outside
        return above > 0.0 and not exact, x, y, z
    # the circle: its centre (c onto the plane), its radius, the way to (x, y, z) from its centre
    ox, oy, oz = c[0] - above * n0, c[1] - above * n1, c[2] - above * n2
    rho = np.sqrt(rest * rest - above * above)
    ux, uy, uz = x - ox, y - oy, z - oz
    norm = np.sqrt(ux * ux + uy * uy + uz * uz)
    if norm < 1e-12:  # straight over the centre: any way along the plane
        ux, uy, uz = (-n1, n0, 0.0) if abs(n2) < 0.9 else (1.0, 0.0, 0.0)
        norm = np.sqrt(ux * ux + uy * uy + uz * uz)
    wx, wy, wz = ox + rho * ux / norm, oy + rho * uy / norm, oz + rho * uz / norm
    if wz >= floor:
        return True, wx, wy, wz
    # where the circle meets the floor: its way up e1 and level way e2 in the plane
    if up < 1e-9:
        return False, wx, wy, wz
    s = np.sqrt(up)
    e1 = (-n2 * n0 / s, -n2 * n1 / s, up / s)
    e2 = (n1 * e1[2] - n2 * e1[1], n2 * e1[0] - n0 * e1[2], n0 * e1[1] - n1 * e1[0])
    cos = (floor - oz) / (rho * e1[2])
    if cos > 1.0:
        return False, wx, wy, wz
    cos = max(cos, -1.0)
    sin = np.sqrt(1.0 - cos * cos)
    best, bx, by, bz = np.inf, wx, wy, wz
    for sign in (1.0, -1.0):
        qx = ox + rho * (cos * e1[0] + sign * sin * e2[0])
        qy = oy + rho * (cos * e1[1] + sign * sin * e2[1])
        qz = max(oz + rho * (cos * e1[2] + sign * sin * e2[2]), floor)
        moved = (qx - x) ** 2 + (qy - y) ** 2 + (qz - z) ** 2
        if moved < best:
            best, bx, by, bz = moved, qx, qy, qz
    return True, bx, by, bz


@njit(cache=True, nogil=True)
def _out_of(
    nodes: np.ndarray,
    i: int,
    j: int,
    rest: float,
    exact: bool,
    planes: np.ndarray,
    k: int,
    outer: bool,
    reach: float,
    floor: float,
) -> bool:
    """Move node ``i`` to the nearest point outside piece ``k`` within ``rest`` of node ``j``.

    The nearest over the faces of the piece (:func:`_onto` each, above ``floor``), on the
    fixture's surface only when ``outer``, and only faces node ``j`` is at most ``reach``
    inside (``inf``: any).
    False, the node unmoved, when no face has such a point.
    """
    p = (nodes[i, 0], nodes[i, 1], nodes[i, 2])
    c = (nodes[j, 0], nodes[j, 1], nodes[j, 2])
    best, bx, by, bz = np.inf, 0.0, 0.0, 0.0
    for h in range(planes.shape[1]):
        n = planes[k, h]
        if (outer and n[4] < 0.5) or n[0] == n[1] == n[2] == 0.0:
            continue
        if n[0] * c[0] + n[1] * c[1] + n[2] * c[2] + n[3] < -reach:
            continue
        found, x, y, z = _onto(p, c, rest, exact, (n[0], n[1], n[2], n[3]), floor)
        moved = (x - p[0]) ** 2 + (y - p[1]) ** 2 + (z - p[2]) ** 2
        if found and moved < best:
            best, bx, by, bz = moved, x, y, z
    if best == np.inf:
        return False
    nodes[i, 0], nodes[i, 1], nodes[i, 2] = bx, by, bz
    return True


@njit(cache=True, nogil=True)
def _broken(
    nodes: np.ndarray,
    i: int,
    j: int,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
) -> tuple[int, int]:
    """The first constraint node ``i`` breaks by node ``j`` and its piece (see :func:`_place`).

    :data:`_CLEAR`, :data:`_FAR` (farther than ``rest`` from node ``j``), :data:`_BELOW` (the
    board), :data:`_IN` (in a piece) or :data:`_CUT` (the segment to node ``j`` more than
    ``tol`` into a piece).
    """
    x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
    if _distance(nodes, i, j) > rest * (1.0 + 1e-9):
        return _FAR, -1
    if z < radius:
        return _BELOW, -1
    k = _inside(planes, boxes, index, grid, x, y, z, 0.0)[1]
    if k >= 0:
        return _IN, k
    k = _cut(planes, boxes, index, grid, nodes[j], nodes[i], tol)
    if k >= 0:
        return _CUT, k
    return _CLEAR, -1


@njit(cache=True, nogil=True)
def _nearest_on_a_face(
    nodes: np.ndarray,
    i: int,
    j: int,
    target: tuple[float, float, float],
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
) -> bool:
    """Node ``i`` to the valid point nearest ``target`` just outside one face (or the board).

    The candidates are ``target`` taken onto each face of every piece within ``rest`` of node
    ``j`` (:func:`_onto`, in the ball); between several pieces (a clip's slot), the nearest
    constraint of one piece can lead into the next, where one face of the right piece is the
    way out. False, the node left where it was, when no candidate is valid.
    """
    c = (nodes[j, 0], nodes[j, 1], nodes[j, 2])
    x0, y0, z0 = nodes[i, 0], nodes[i, 1], nodes[i, 2]
    best, bx, by, bz = np.inf, x0, y0, z0
    _, x, y, z = _onto(target, c, rest, False, (0.0, 0.0, 1.0, -radius), -np.inf)
    nodes[i, 0], nodes[i, 1], nodes[i, 2] = x, y, z
    if _broken(nodes, i, j, rest, planes, boxes, index, grid, radius, tol)[0] == _CLEAR:
        best, bx, by, bz = (
            (x - target[0]) ** 2 + (y - target[1]) ** 2 + (z - target[2]) ** 2,
            x,
            y,
            z,
        )
    nx, ny = int(grid[3]), int(grid[4])
    i0 = max(int(np.floor((c[0] - rest - grid[0]) * grid[2])), 0)
    i1 = min(int(np.floor((c[0] + rest - grid[0]) * grid[2])), nx - 1)
    j0 = max(int(np.floor((c[1] - rest - grid[1]) * grid[2])), 0)
    j1 = min(int(np.floor((c[1] + rest - grid[1]) * grid[2])), ny - 1)
    for gj in range(j0, j1 + 1):
        for gi in range(i0, i1 + 1):
            cell = gj * nx + gi
            for q in range(index[cell], index[cell + 1]):
                k = index[q]
                for h in range(planes.shape[1]):
                    n = planes[k, h]
                    if n[0] == n[1] == n[2] == 0.0:
                        continue
                    found, x, y, z = _onto(target, c, rest, False, (n[0], n[1], n[2], n[3]), radius)
                    moved = (x - target[0]) ** 2 + (y - target[1]) ** 2 + (z - target[2]) ** 2
                    if not found or moved >= best:
                        continue
                    nodes[i, 0], nodes[i, 1], nodes[i, 2] = x, y, z
                    if (
                        _broken(nodes, i, j, rest, planes, boxes, index, grid, radius, tol)[0]
                        == _CLEAR
                    ):
                        best, bx, by, bz = moved, x, y, z
    nodes[i, 0], nodes[i, 1], nodes[i, 2] = bx, by, bz
    return best < np.inf


@njit(cache=True, nogil=True)
def _place(
    nodes: np.ndarray,
    i: int,
    j: int,
    rest: float,
    exact: bool,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
) -> int:
    """Place node ``i`` by node ``j``: near where it is, valid; -1, else the piece in the way.

    Valid: within ``rest`` of node ``j`` (at ``rest`` when ``exact``, where the fixtures
    allow), above the board, outside every inflated piece and with the segment to node ``j`` at
    most ``tol`` into one. Each round moves the node to the nearest point of the rope's reach
    outside the first constraint it breaks (:func:`_broken`, :func:`_onto`): the board; the
    piece it is in, through the fixture's surface; the piece the segment cuts, through a face
    node ``j`` lies outside of (the segment then runs outside it too). A node that is not valid
    after :data:`_PLACE_ROUNDS` rounds on the sphere is placed again in the ball.
    """
    blocked = -1
    target = (nodes[i, 0], nodes[i, 1], nodes[i, 2])
    for attempt in range(2 if exact else 1):
        sphere = exact and attempt == 0
        for _ in range(_PLACE_ROUNDS):
            broken, k = _broken(nodes, i, j, rest, planes, boxes, index, grid, radius, tol)
            if broken == _CLEAR:
                return -1
            blocked = max(k, blocked)
            if broken == _FAR:
                _pull(nodes, i, j, rest)
            elif broken == _BELOW:
                p = (nodes[i, 0], nodes[i, 1], nodes[i, 2])
                c = (nodes[j, 0], nodes[j, 1], nodes[j, 2])
                _, x, y, z = _onto(p, c, rest, sphere, (0.0, 0.0, 1.0, -radius), -np.inf)
                nodes[i, 0], nodes[i, 1], nodes[i, 2] = x, y, z
            elif broken == _IN:
                if not _out_of(nodes, i, j, rest, sphere, planes, k, True, np.inf, radius):
                    _out_of(nodes, i, j, rest, sphere, planes, k, False, np.inf, radius)
            else:
                _out_of(nodes, i, j, rest, sphere, planes, k, False, tol, radius)
    if _broken(nodes, i, j, rest, planes, boxes, index, grid, radius, tol)[0] == _CLEAR:
        return -1
    if _nearest_on_a_face(nodes, i, j, target, rest, planes, boxes, index, grid, radius, tol):
        return -1
    return blocked


@njit(cache=True, nogil=True)
def _fits(
    nodes: np.ndarray,
    i: int,
    j: int,
    rest: float,
    strain: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    tol: float,
) -> bool:
    """Segment ``i j`` is at most ``strain`` over ``rest`` and at most ``tol`` into a piece."""
    if _distance(nodes, i, j) > rest * (1.0 + strain):
        return False
    return _cut(planes, boxes, index, grid, nodes[i], nodes[j], tol) < 0


# -- dragging the cable --------------------------------------------------------------------------

#: How :func:`_sweep` moves a node: toward its neighbour when farther than the rest length,
#: hanging (the drag) or straight (a pull from a held end); every node checked (the settle's
#: held stretches); every node to the rest length exactly (the respacing).
_HANG, _PULL, _CHECK, _RESPACE = 0, 1, 2, 3


@njit(cache=True, nogil=True, inline="always")
def _hang(nodes: np.ndarray, i: int, j: int, rest: float, radius: float) -> bool:
    """Pull node ``i`` to ``rest`` from node ``j`` when farther, hanging: slack never pushes.

    The node goes to ``rest`` from ``j`` on the line toward the spot ``rest`` below it (not
    below the board): a node on the board slides along it, a lifted one hangs under its
    neighbour instead of rising with it.
    """
    dx = nodes[i, 0] - nodes[j, 0]
    dy = nodes[i, 1] - nodes[j, 1]
    dz = nodes[i, 2] - nodes[j, 2]
    if dx * dx + dy * dy + dz * dz <= rest * rest:
        return False
    dz = max(radius, nodes[i, 2] - rest) - nodes[j, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    if d < 1e-12:
        return _pull(nodes, i, j, rest)
    f = rest / d
    nodes[i, 0] = nodes[j, 0] + f * dx
    nodes[i, 1] = nodes[j, 1] + f * dy
    nodes[i, 2] = nodes[j, 2] + f * dz
    return True


@njit(cache=True, nogil=True, inline="always")
def _to_rest(nodes: np.ndarray, i: int, j: int, rest: float) -> None:
    """Node ``i`` to ``rest`` from node ``j`` on the line toward where it is.

    Coincident nodes (a dropped heap) are parted, each pair its own way.
    """
    d = _distance(nodes, i, j)
    if d < 1e-9:
        angle = _GOLDEN_RAD * i
        nodes[i, 0] = nodes[j, 0] + rest * np.cos(angle)
        nodes[i, 1] = nodes[j, 1] + rest * np.sin(angle)
        nodes[i, 2] = nodes[j, 2]
        return
    f = rest / d
    for c in range(3):
        nodes[i, c] = nodes[j, c] + f * (nodes[i, c] - nodes[j, c])


@njit(cache=True, nogil=True)
def _sweep(
    nodes: np.ndarray,
    start: int,
    step: int,
    stop: int,
    pinned: np.ndarray,
    rest: float,
    mode: int,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
) -> tuple[int, int, int]:
    """Follow the leader from node ``start`` in direction ``step``, up to ``stop`` or a pin.

    Each node is placed (:func:`_place`) by its inner neighbour: pulled to the rest length
    first when farther (``mode``: :data:`_HANG`, :data:`_PULL`, :data:`_CHECK`), always
    (:data:`_RESPACE`), on the sphere when pulled. :data:`_HANG` and :data:`_PULL` stop at the
    first node within the rest length whose segment is clear: nothing beyond it moved.
    Returns ``(pinned node met, node that could not be placed, piece in its way)``, -1 each
    for none.
    """
    i = start + step
    while 0 <= i < len(nodes) and i != stop:
        if pinned[i]:
            return i, -1, -1
        j = i - step
        if mode == _RESPACE:
            _to_rest(nodes, i, j, rest)
            taut = True
        elif mode == _HANG:
            taut = _hang(nodes, i, j, rest, radius)
        else:
            taut = _pull(nodes, i, j, rest)
        if not taut and mode != _CHECK:
            if _cut(planes, boxes, index, grid, nodes[j], nodes[i], tol) < 0:
                return -1, -1, -1
        blocked = _place(nodes, i, j, rest, taut, planes, boxes, index, grid, radius, tol)
        if blocked >= 0:
            return -1, i, blocked
        i += step
    return -1, -1, -1


@njit(cache=True, nogil=True)
def _straight(
    nodes: np.ndarray,
    a: int,
    b: int,
    step: int,
    rest: float,
    strain: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    tol: float,
) -> bool:
    """Lay the rope between held nodes ``a`` and ``b`` straight, evenly, when it reaches.

    A taut rope is straight: when the line from ``a`` to ``b`` is at most ``tol`` into a piece
    and at most ``strain`` longer than the rope between them, the nodes between go evenly
    along it. False, nothing moved, otherwise.
    """
    m = (b - a) * step
    if _distance(nodes, a, b) > m * rest * (1.0 + strain):
        return False
    if _cut(planes, boxes, index, grid, nodes[a], nodes[b], tol) >= 0:
        return False
    for q in range(1, m):
        for c in range(3):
            nodes[a + q * step, c] = nodes[a, c] + q / m * (nodes[b, c] - nodes[a, c])
    return True


@njit(cache=True, nogil=True)
def _between(
    nodes: np.ndarray,
    a: int,
    b: int,
    step: int,
    pinned: np.ndarray,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
    strain: float,
) -> tuple[int, int, int]:
    """Fit the rope between nodes ``a`` and ``b = a + m step``, both held still.

    The rope was swept from ``a``; while the segment at ``b`` does not fit (:func:`_fits`), it
    is pulled from ``b`` back toward ``a``, then from ``a`` toward ``b`` again; at last laid
    straight (:func:`_straight`). Returns
    ``(DONE, -1, -1)``, ``(HALTED, b, -1)`` when the rope between them is too short, or
    ``(CAUGHT, node, piece)`` for a node that could not be placed.
    """
    for _ in range(_TAUT_ROUNDS):
        if _fits(nodes, b - step, b, rest, strain, planes, boxes, index, grid, tol):
            return DONE, -1, -1
        _, stuck, piece = _sweep(
            nodes, b, -step, a, pinned, rest, _PULL, planes, boxes, index, grid, radius, tol
        )
        if stuck >= 0:
            return CAUGHT, stuck, piece
        if _fits(nodes, a, a + step, rest, strain, planes, boxes, index, grid, tol):
            return DONE, -1, -1
        _, stuck, piece = _sweep(
            nodes, a, step, b, pinned, rest, _PULL, planes, boxes, index, grid, radius, tol
        )
        if stuck >= 0:
            return CAUGHT, stuck, piece
    if _fits(nodes, b - step, b, rest, strain, planes, boxes, index, grid, tol):
        return DONE, -1, -1
    if _straight(nodes, a, b, step, rest, strain, planes, boxes, index, grid, tol):
        return DONE, -1, -1
    return HALTED, b, -1


@njit(cache=True, nogil=True)
def _follow(
    nodes: np.ndarray,
    grasp: int,
    pinned: np.ndarray,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
    strain: float,
) -> tuple[int, int, int]:
    """Drag the rest of the cable after the grasped node moved: ``(outcome, node, piece)``.

    Each side follows the grasp (:func:`_sweep`, hanging); a held node it reaches holds the
    rope between them (:func:`_between`). The outcome is :data:`DONE`, :data:`HALTED` (the rope
    to held node ``node`` is too short) or :data:`CAUGHT` (node ``node`` could not be placed
    clear of ``piece``).
    """
    geometry = (planes, boxes, index, grid)
    for step in (1, -1):
        pin, stuck, piece = _sweep(
            nodes, grasp, step, -1, pinned, rest, _HANG, *geometry, radius, tol
        )
        if stuck >= 0:
            return CAUGHT, stuck, piece
        if pin >= 0:
            outcome, node, piece = _between(
                nodes, grasp, pin, step, pinned, rest, *geometry, radius, tol, strain
            )
            if outcome != DONE:
                return outcome, node, piece
    return DONE, -1, -1


@njit(_DRAG_SIGNATURE, cache=True, nogil=True)
def drag(
    nodes: np.ndarray,
    grasp: int,
    path: np.ndarray,
    step_m: float,
    pinned: np.ndarray,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
    strain: float,
    trace: np.ndarray,
) -> tuple[float, int, int, int]:
    """Carry node ``grasp`` along the polyline ``path`` in steps of at most ``step_m``.

    At each step the grasped node is at the gripper's point, exactly, and the rest of the
    cable follows (:func:`_follow`): pinned nodes never move; the rope between a pin and the
    grasp may stretch by ``strain`` at most. When it cannot follow, the cable is left as it
    was at the step before and the drag stops there. With rows in ``trace`` (one per step),
    each step's :func:`measure` and grasp offset are recorded in its row.

    Returns ``(length walked [m], outcome, node, piece)`` (see :func:`_follow`).
    """
    before = nodes.copy()
    walked, row = 0.0, 0
    for leg in range(len(path) - 1):
        a, b = path[leg], path[leg + 1]
        length = np.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
        steps = max(int(np.ceil(length / step_m)), 1)
        for s in range(1, steps + 1):
            before[:] = nodes
            f = s / steps
            for c in range(3):
                nodes[grasp, c] = a[c] + f * (b[c] - a[c])
            outcome, node, piece = _follow(
                nodes, grasp, pinned, rest, planes, boxes, index, grid, radius, tol, strain
            )
            if outcome != DONE:
                nodes[:] = before
                return walked, outcome, node, piece
            walked += length / steps
            if row < len(trace):
                measure(nodes, rest, planes, boxes, index, grid, trace[row])
                trace[row, 0] = np.sqrt(
                    (nodes[grasp, 0] - a[0] - f * (b[0] - a[0])) ** 2
                    + (nodes[grasp, 1] - a[1] - f * (b[1] - a[1])) ** 2
                    + (nodes[grasp, 2] - a[2] - f * (b[2] - a[2])) ** 2
                )
                row += 1
    return walked, DONE, -1, -1


@njit(_LAY_SIGNATURE, cache=True, nogil=True)
def lay(
    nodes: np.ndarray,
    grasp: int,
    tangent: np.ndarray,
    count: int,
    pinned: np.ndarray,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
    strain: float,
) -> int:
    """Lay up to ``count`` nodes after the grasp along ``tangent`` where free; returns how many.

    The nodes toward the cable's last end go along ``+tangent`` (toward its first end along
    ``-tangent`` when the grasp is the last node); a node is laid only where it is outside
    every inflated piece and the segment to it at most ``tol`` into one. The cable beyond
    follows; when it cannot (a held node too far), nothing is laid.
    """
    before = nodes.copy()
    n = len(nodes)
    step = 1 if grasp < n - 1 else -1
    laid = 0
    z = nodes[grasp, 2]
    for j in range(1, count + 1):
        i = grasp + step * j
        if i < 0 or i >= n or pinned[i]:
            break
        x = nodes[grasp, 0] + step * tangent[0] * rest * j
        y = nodes[grasp, 1] + step * tangent[1] * rest * j
        if _inside(planes, boxes, index, grid, x, y, z, 0.0)[1] >= 0:
            break
        nodes[i, 0], nodes[i, 1], nodes[i, 2] = x, y, z
        if _cut(planes, boxes, index, grid, nodes[i - step], nodes[i], tol) >= 0:
            nodes[i] = before[i]
            break
        laid = j
    if laid:
        last = grasp + step * laid
        geometry = (planes, boxes, index, grid)
        pin, stuck, _ = _sweep(nodes, last, step, -1, pinned, rest, _HANG, *geometry, radius, tol)
        outcome = CAUGHT if stuck >= 0 else DONE
        if outcome == DONE and pin >= 0:
            outcome = _between(
                nodes, last, pin, step, pinned, rest, *geometry, radius, tol, strain
            )[0]
        if outcome != DONE:  # the cable beyond cannot follow: lay nothing
            nodes[:] = before
            return 0
    return laid


# -- settling ------------------------------------------------------------------------------------


@njit(cache=True, nogil=True, inline="always")
def _foot_value(foot: np.ndarray, k: int, x: float, y: float) -> float:
    best = -np.inf
    for h in range(foot.shape[1]):
        best = max(best, foot[k, h, 0] * x + foot[k, h, 1] * y + foot[k, h, 2])
    return best


@njit(cache=True, nogil=True)
def _tall_below(
    index: np.ndarray,
    grid: np.ndarray,
    foot: np.ndarray,
    info: np.ndarray,
    x: float,
    y: float,
    z: float,
    radius: float,
) -> int:
    """The tall piece whose inflated footprint holds (x, y) with its top below z, else -1."""
    c = _cell(grid, x, y)
    if c < 0:
        return -1
    for q in range(index[c], index[c + 1]):
        k = index[q]
        if info[k, 0] == TALL and z > info[k, 1] and _foot_value(foot, k, x, y) <= radius:
            return k
    return -1


@njit(cache=True, nogil=True)
def _support(
    planes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    foot: np.ndarray,
    info: np.ndarray,
    x: float,
    y: float,
    z: float,
    radius: float,
) -> float:
    """Rest height of a node falling at (x, y) from z: the board, a low piece or a deck."""
    best = radius
    c = _cell(grid, x, y)
    if c < 0:
        return best
    for q in range(index[c], index[c + 1]):
        k = index[q]
        if info[k, 0] == TALL or (info[k, 0] == DECK and z < info[k, 2]):
            continue
        if _foot_value(foot, k, x, y) > 0.0:
            continue
        top = np.inf
        for h in range(planes.shape[1]):
            if planes[k, h, 2] > 0.05:
                top = min(
                    top,
                    -(planes[k, h, 3] + planes[k, h, 0] * x + planes[k, h, 1] * y)
                    / planes[k, h, 2],
                )
        if top < np.inf and top > best:
            best = top
    return best


@njit(cache=True, nogil=True)
def _slide_off(
    nodes: np.ndarray,
    first: int,
    last: int,
    k: int,
    foot: np.ndarray,
    info: np.ndarray,
    radius: float,
) -> None:
    """Slide the run ``first..last`` of nodes over tall piece ``k`` off it, all to one side.

    The side is the one the cable's line through the run (from the node before it to the node
    after it) passes on; at an end of the cable, away from the piece's centre.
    """
    n = len(nodes)
    cx, cy = info[k, 3], info[k, 4]
    dx, dy = 0.0, 0.0
    if first > 0 and last < n - 1:
        ux = nodes[last + 1, 0] - nodes[first - 1, 0]
        uy = nodes[last + 1, 1] - nodes[first - 1, 1]
        norm = np.sqrt(ux * ux + uy * uy)
        if norm > 1e-9:
            wx, wy = -uy / norm, ux / norm
            side = wx * (cx - nodes[first - 1, 0]) + wy * (cy - nodes[first - 1, 1])
            dx, dy = (-wx, -wy) if side > 0.0 else (wx, wy)
    if dx == 0.0 and dy == 0.0:
        mx, my = 0.0, 0.0
        for i in range(first, last + 1):
            mx += nodes[i, 0] / (last - first + 1)
            my += nodes[i, 1] / (last - first + 1)
        norm = np.sqrt((mx - cx) ** 2 + (my - cy) ** 2)
        dx, dy = ((mx - cx) / norm, (my - cy) / norm) if norm > 1e-9 else (1.0, 0.0)
    for i in range(first, last + 1):
        t = np.inf  # where the ray leaves the inflated footprint
        for h in range(foot.shape[1]):
            a, b = foot[k, h, 0], foot[k, h, 1]
            along = a * dx + b * dy
            if along > 1e-12:
                t = min(t, (radius - (a * nodes[i, 0] + b * nodes[i, 1] + foot[k, h, 2])) / along)
        if t < np.inf:
            nodes[i, 0] += (max(t, 0.0) + 1e-4) * dx
            nodes[i, 1] += (max(t, 0.0) + 1e-4) * dy


@njit(cache=True, nogil=True)
def _drop(
    nodes: np.ndarray,
    pinned: np.ndarray,
    planes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    foot: np.ndarray,
    info: np.ndarray,
    radius: float,
) -> None:
    """Every free node falls to its support; runs over tall pieces slide off them first."""
    n = len(nodes)
    over = np.empty(n, dtype=np.int64)
    for _ in range(4):
        for i in range(n):
            over[i] = -1
            if not pinned[i]:
                x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
                over[i] = _tall_below(index, grid, foot, info, x, y, z, radius)
        found = False
        i = 0
        while i < n:
            k = over[i]
            if k < 0:
                i += 1
                continue
            j = i
            while j + 1 < n and over[j + 1] == k:
                j += 1
            _slide_off(nodes, i, j, k, foot, info, radius)
            found = True
            i = j + 1
        if not found:
            break
    for i in range(n):
        if not pinned[i]:
            x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
            nodes[i, 2] = _support(planes, index, grid, foot, info, x, y, z, radius)


@njit(cache=True, nogil=True)
def _lengths(nodes: np.ndarray, pinned: np.ndarray, rest: float, forward: bool) -> float:
    """One Gauss-Seidel sweep pulling every segment to ``rest``; returns the worst error."""
    n = len(nodes)
    worst = 0.0
    for s in range(n - 1):
        i = s if forward else n - 2 - s
        wa = 0.0 if pinned[i] else 1.0
        wb = 0.0 if pinned[i + 1] else 1.0
        if wa + wb == 0.0:
            continue
        length = _distance(nodes, i + 1, i)
        if length < 1e-7:  # coincident (a dropped heap): part them, each pair its own way
            angle = _GOLDEN_RAD * i
            nodes[i + 1, 0] = nodes[i, 0] + 1e-7 * np.cos(angle)
            nodes[i + 1, 1] = nodes[i, 1] + 1e-7 * np.sin(angle)
            nodes[i + 1, 2] = nodes[i, 2]
            length = 1e-7
        diff = length - rest
        worst = max(worst, abs(diff))
        f = diff / length / (wa + wb)
        for c in range(3):
            corr = f * (nodes[i + 1, c] - nodes[i, c])
            nodes[i, c] += wa * corr
            nodes[i + 1, c] -= wb * corr
    return worst


@njit(cache=True, nogil=True)
def _segments_out(
    nodes: np.ndarray,
    pinned: np.ndarray,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
) -> int:
    """Push out the ends of a segment whose midpoint is deep in an inflated piece; count them.

    Deep: more than :data:`_MIDPOINT_DEPTH` of the radius (a chord around a post dips into the
    inflated post a little; that is no contact with the post itself).
    """
    pushed = 0
    for i in range(len(nodes) - 1):
        x = 0.5 * (nodes[i, 0] + nodes[i + 1, 0])
        y = 0.5 * (nodes[i, 1] + nodes[i + 1, 1])
        z = 0.5 * (nodes[i, 2] + nodes[i + 1, 2])
        v, k, h = _inside(planes, boxes, index, grid, x, y, z, _MIDPOINT_DEPTH * radius)
        if k < 0:
            continue
        pushed += 1
        for j in (i, i + 1):
            if not pinned[j]:
                for c in range(3):
                    nodes[j, c] += (_SKIN_M - v) * planes[k, h, c]
                _push_out(nodes, j, planes, boxes, index, grid, radius)
    return pushed


@njit(cache=True, nogil=True)
def _respace(
    nodes: np.ndarray,
    pinned: np.ndarray,
    anchor: int,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
    tol: float,
    strain: float,
) -> None:
    """Set the segments to ``rest``, outward from ``anchor`` or the outermost pin.

    Beyond the outermost pin of a side (the anchor when there is none), each node goes to
    ``rest`` from its (already placed) inner neighbour, on the line toward where it was, and is
    placed there (:func:`_place`). The rope between the anchor and a pin, or between two pins,
    stays as the relaxation left it where that is valid; a node of it that is not (too far from
    its neighbour, in a piece, its segment through one) is placed, and the stretch fitted
    between its held ends (:func:`_between`).
    """
    n, geometry = len(nodes), (planes, boxes, index, grid)
    for step in (1, -1):
        start = anchor
        i = anchor + step
        while 0 <= i < n:
            if pinned[i]:
                _sweep(nodes, start, step, i, pinned, rest, _CHECK, *geometry, radius, tol)
                _between(nodes, start, i, step, pinned, rest, *geometry, radius, tol, strain)
                start = i
            i += step
        _sweep(nodes, start, step, -1, pinned, rest, _RESPACE, *geometry, radius, tol)


@njit(_PUSH_SIGNATURE, cache=True, nogil=True)
def push_all(
    nodes: np.ndarray,
    pinned: np.ndarray,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    radius: float,
) -> None:
    """Push every free node out of the inflated pieces and onto the board."""
    for i in range(len(nodes)):
        if not pinned[i]:
            _push_out(nodes, i, planes, boxes, index, grid, radius)


@njit(_SETTLE_SIGNATURE, cache=True, nogil=True)
def settle(
    nodes: np.ndarray,
    pinned: np.ndarray,
    anchor: int,
    rest: float,
    planes: np.ndarray,
    boxes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    foot: np.ndarray,
    info: np.ndarray,
    radius: float,
    rounds: int,
    iterations: int,
    tol_m: float,
    tol: float,
    strain: float,
) -> int:
    """``rounds`` times: drop every free node, respace, then relax up to ``iterations`` times.

    Respacing (:func:`_respace`) sets the segments back to ``rest`` along the cable's way from
    ``anchor`` outward, so a dropped strand hangs from an edge again. A relaxation is a sweep
    pulling every segment back to ``rest`` (alternating directions), then every node and
    segment midpoint pushed out of the inflated pieces; it stops once every segment was within
    ``tol_m`` of ``rest`` and no midpoint needed a push. A last respacing makes the lengths
    exact and places every node: no node in an inflated piece, no segment more than ``tol``
    into one, none longer than ``rest`` (a held stretch at most ``strain`` over it). Returns
    the relaxations done.
    """
    done = 0
    for _ in range(rounds):
        _drop(nodes, pinned, planes, index, grid, foot, info, radius)
        _respace(nodes, pinned, anchor, rest, planes, boxes, index, grid, radius, tol, strain)
        for it in range(iterations):
            worst = _lengths(nodes, pinned, rest, it % 2 == 0)
            push_all(nodes, pinned, planes, boxes, index, grid, radius)
            pushed = _segments_out(nodes, pinned, planes, boxes, index, grid, radius)
            done += 1
            if worst < tol_m and pushed == 0:
                break
    _respace(nodes, pinned, anchor, rest, planes, boxes, index, grid, radius, tol, strain)
    return done


@njit(_DEEPEST_SIGNATURE, cache=True, nogil=True)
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
