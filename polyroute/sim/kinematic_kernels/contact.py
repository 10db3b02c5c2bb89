"""Placing a node against the fixtures: the nearest valid point within the rope's reach.

Node ``i`` hangs on node ``j`` by a rope of rest length ``rest``. It is *valid* when it is
within ``rest`` of node ``j``, above the board (``z >= radius``), outside every inflated piece
and its segment to node ``j`` at most ``tol`` into one. :func:`place` moves it to the nearest
valid point: repeatedly onto the nearest point of the rope's sphere (or ball) outside the first
constraint it breaks (:func:`_onto`: a half-space, the sphere and their circle, above the
floor), then, if that did not converge, the nearest valid projection onto any face near it.
Board frame; lengths [m].
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.sim.kinematic_kernels.depth import cut, distance, inside
from polyroute.sim.kinematic_kernels.jit import B1, F2, GEOMETRY, kernel

#: A node pushed out of a piece ends this far outside it [m].
SKIN_M = 1e-6
#: Rounds of pushes per node (a push out of one piece can end in a neighbouring one).
_PUSH_ROUNDS = 4
#: What a node breaks (:func:`_broken`): nothing, the rope's reach, the board, a piece it is
#: in, a piece its segment cuts.
_CLEAR, _FAR, _BELOW, _IN, _CUT = 0, 1, 2, 3, 4
#: Rounds of projections that place a node (:func:`place`).
_PLACE_ROUNDS = 8
_PUSH_SIGNATURE = f"void({F2}, {B1}, {GEOMETRY}, float64)"


@njit(nogil=True)
def push_out(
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
        v, k, h = inside(planes, boxes, index, grid, nodes[i, 0], nodes[i, 1], nodes[i, 2], 0.0)
        if k < 0:
            return
        step = SKIN_M - v
        nodes[i, 0] += step * planes[k, h, 0]
        nodes[i, 1] += step * planes[k, h, 1]
        nodes[i, 2] += step * planes[k, h, 2]
    if nodes[i, 2] < radius:
        nodes[i, 2] = radius


@njit(nogil=True, inline="always")
def pull(nodes: np.ndarray, i: int, j: int, rest: float) -> bool:
    """Pull node ``i`` along the line toward node ``j`` to ``rest`` when farther."""
    d = distance(nodes, i, j)
    if d <= rest:
        return False
    f = rest / d
    for c in range(3):
        nodes[i, c] = nodes[j, c] + f * (nodes[i, c] - nodes[j, c])
    return True


@njit(nogil=True)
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
    push = max(SKIN_M - v, 0.0)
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
        if n0 * sx + n1 * sy + n2 * sz + d >= SKIN_M and sz >= floor:
            return True, sx, sy, sz
    above = n0 * c[0] + n1 * c[1] + n2 * c[2] + d - SKIN_M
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


@njit(nogil=True)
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


@njit(nogil=True)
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
    """The first constraint node ``i`` breaks by node ``j`` and its piece (see :func:`place`).

    :data:`_CLEAR`, :data:`_FAR` (farther than ``rest`` from node ``j``), :data:`_BELOW` (the
    board), :data:`_IN` (in a piece) or :data:`_CUT` (the segment to node ``j`` more than
    ``tol`` into a piece).
    """
    x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
    if distance(nodes, i, j) > rest * (1.0 + 1e-9):
        return _FAR, -1
    if z < radius:
        return _BELOW, -1
    k = inside(planes, boxes, index, grid, x, y, z, 0.0)[1]
    if k >= 0:
        return _IN, k
    k = cut(planes, boxes, index, grid, nodes[j], nodes[i], tol)
    if k >= 0:
        return _CUT, k
    return _CLEAR, -1


@njit(nogil=True)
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


@njit(nogil=True)
def place(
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
                pull(nodes, i, j, rest)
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


@njit(nogil=True)
def fits(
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
    if distance(nodes, i, j) > rest * (1.0 + strain):
        return False
    return cut(planes, boxes, index, grid, nodes[i], nodes[j], tol) < 0


@kernel(_PUSH_SIGNATURE)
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
            push_out(nodes, i, planes, boxes, index, grid, radius)
