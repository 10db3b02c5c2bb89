"""Kernels of the kinematic cable engine, compiled with numba: drag, drop, relax, checks.

Everything is in the board frame (the board top is ``z = 0``). The cable is the rows of an
``(N, 3)`` node array with one rest length between neighbours; ``pinned[i]`` nodes never move.
Fixture piece ``k`` is given as

- ``planes[k, :counts[k]]``: rows ``[a, b, c, d]``, ``a x + b y + c z + d <= 0`` inside, unit
  normals, *inflated* by the cable radius (a node centre outside keeps the cable surface outside
  the piece); the bottom plane of a piece standing on the board is left out (the board is there);
- ``boxes[k]``: its inflated bounds ``(xmin, ymin, zmin, xmax, ymax, zmax)``;
- ``foot[k, :fcounts[k]]``: rows ``[a, b, c]`` of its footprint seen from above,
  ``a x + b y + c <= 0`` inside (not inflated);
- ``kinds[k]``: :data:`LOW` (standing on the board, low: a cable rests on it), :data:`DECK` (free
  space under it: a cable rests on it from above, passes under it from below) or :data:`TALL`
  (standing on the board and tall: a cable over it slides off); ``tops[k]`` its top,
  ``mids[k]`` its mid height, ``centres[k]`` its footprint centre (x, y) [m].

This module imports numba, so :mod:`polyroute.sim.kinematic` imports it on first use. The entry
points have explicit signatures and ``cache=True`` (compiled once per machine).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.progress import announce_kernel_compile

announce_kernel_compile(__file__, "kinematic cable")

#: Piece kinds (see the module docstring).
LOW, DECK, TALL = 0, 1, 2

_F1 = "float64[::1]"
_F2 = "float64[:, ::1]"
_F3 = "float64[:, :, ::1]"
_I1 = "int64[::1]"
_B1 = "boolean[::1]"
_PIECES = f"{_F3}, {_I1}, {_F2}"
_SHAPES = f"{_F3}, {_I1}, {_I1}, {_F1}, {_F1}, {_F2}"
_DRAG_SIGNATURE = f"float64({_F2}, int64, {_F2}, float64, {_B1}, float64, {_PIECES}, float64)"
_LAY_SIGNATURE = f"int64({_F2}, int64, {_F1}, int64, {_B1}, float64, {_PIECES}, float64)"
_SETTLE_SIGNATURE = (
    f"void({_F2}, {_B1}, float64, {_PIECES}, {_SHAPES}, float64, int64, int64, float64)"
)
_PUSH_SIGNATURE = f"void({_F2}, {_B1}, {_PIECES}, float64)"
_DEEPEST_SIGNATURE = f"Tuple((float64, int64, int64))({_F2}, {_PIECES})"

#: A node pushed out of a piece ends this far outside it [m].
_SKIN_M = 1e-6
#: Rounds of pushes per node (a push out of one piece can end in a neighbouring one).
_PUSH_ROUNDS = 4


@njit(cache=True, nogil=True, inline="always")
def _value(planes, counts, k, x, y, z):
    """Largest plane value of piece ``k`` at (x, y, z) and its row (stops once outside)."""
    best, row = -np.inf, 0
    for h in range(counts[k]):
        v = planes[k, h, 0] * x + planes[k, h, 1] * y + planes[k, h, 2] * z + planes[k, h, 3]
        if v > best:
            best, row = v, h
            if v >= 0.0:
                break
    return best, row


@njit(cache=True, nogil=True, inline="always")
def _in_box(boxes, k, x, y, z):
    b = boxes[k]
    return b[0] <= x <= b[3] and b[1] <= y <= b[4] and b[2] <= z <= b[5]


@njit(cache=True, nogil=True)
def _push_out(nodes, i, planes, counts, boxes, radius):
    """Move node ``i`` out of every inflated piece (least penetration) and onto the board."""
    for _ in range(_PUSH_ROUNDS):
        moved = False
        if nodes[i, 2] < radius:
            nodes[i, 2] = radius
        for k in range(len(counts)):
            x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
            if not _in_box(boxes, k, x, y, z):
                continue
            v, h = _value(planes, counts, k, x, y, z)
            if v < 0.0:
                step = _SKIN_M - v
                nodes[i, 0] = x + step * planes[k, h, 0]
                nodes[i, 1] = y + step * planes[k, h, 1]
                nodes[i, 2] = z + step * planes[k, h, 2]
                moved = True
        if not moved and nodes[i, 2] >= radius:
            return


@njit(cache=True, nogil=True, inline="always")
def _pull(nodes, i, j, rest):
    """Pull node ``i`` toward node ``j`` to ``rest`` when farther (slack never pushes)."""
    dx = nodes[i, 0] - nodes[j, 0]
    dy = nodes[i, 1] - nodes[j, 1]
    dz = nodes[i, 2] - nodes[j, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    if d <= rest:
        return False
    f = rest / d
    nodes[i, 0] = nodes[j, 0] + f * dx
    nodes[i, 1] = nodes[j, 1] + f * dy
    nodes[i, 2] = nodes[j, 2] + f * dz
    return True


@njit(cache=True, nogil=True)
def _sweep(nodes, start, step, pinned, rest, planes, counts, boxes, radius):
    """Follow the leader outward from ``start``; returns the pinned node met, else -1."""
    i = start + step
    while 0 <= i < len(nodes):
        if pinned[i]:
            return i
        if not _pull(nodes, i, i - step, rest):
            return -1
        _push_out(nodes, i, planes, counts, boxes, radius)
        i += step
    return -1


@njit(cache=True, nogil=True)
def _taut(nodes, pin, grasp, pinned, rest, planes, counts, boxes, radius):
    """Pull the nodes from a pin back to the grasp when the rope between is too short."""
    step = 1 if grasp > pin else -1
    i = pin + step
    while True:
        if not pinned[i]:
            _pull(nodes, i, i - step, rest)
            _push_out(nodes, i, planes, counts, boxes, radius)
        if i == grasp:
            return
        i += step


@njit(cache=True, nogil=True)
def _follow(nodes, grasp, pinned, rest, planes, counts, boxes, radius):
    """Drag the rest of the cable after the grasped node moved; pins hold it back."""
    for _ in range(3):
        stretched = False
        for step in (1, -1):
            pin = _sweep(nodes, grasp, step, pinned, rest, planes, counts, boxes, radius)
            if pin < 0:
                continue
            d = nodes[pin] - nodes[pin - step]
            if np.sqrt(d @ d) > rest * (1.0 + 1e-9):
                _taut(nodes, pin, grasp, pinned, rest, planes, counts, boxes, radius)
                stretched = True
        if not stretched:
            return


@njit(_DRAG_SIGNATURE, cache=True, nogil=True)
def drag(nodes, grasp, path, step_m, pinned, rest, planes, counts, boxes, radius):
    """Carry node ``grasp`` along the polyline ``path`` in steps of at most ``step_m``.

    After each step the rest of the cable follows (:func:`_follow`): a node farther than
    ``rest`` from its inner neighbour is pulled along the line to ``rest``, then pushed out of
    the pieces; pinned nodes never move, and the rope between a pin and the grasp, once taut,
    holds the grasp back. Returns the length of the path [m].
    """
    walked = 0.0
    for leg in range(len(path) - 1):
        a, b = path[leg], path[leg + 1]
        d = b - a
        length = np.sqrt(d @ d)
        walked += length
        steps = max(int(np.ceil(length / step_m)), 1)
        for s in range(1, steps + 1):
            f = s / steps
            nodes[grasp] = a + f * d
            _push_out(nodes, grasp, planes, counts, boxes, radius)
            _follow(nodes, grasp, pinned, rest, planes, counts, boxes, radius)
    return walked


@njit(_LAY_SIGNATURE, cache=True, nogil=True)
def lay(nodes, grasp, tangent, count, pinned, rest, planes, counts, boxes, radius):
    """Lay up to ``count`` nodes after the grasp along ``tangent`` where free; returns how many.

    The nodes toward the cable's last end go along ``+tangent`` (toward its first end along
    ``-tangent`` when the grasp is the last node); a node is laid only if its spot and the
    segment to it are outside every inflated piece. The cable beyond follows.
    """
    n = len(nodes)
    step = 1 if grasp < n - 1 else -1
    sign = float(step)
    laid = 0
    for j in range(1, count + 1):
        i = grasp + step * j
        if i < 0 or i >= n or pinned[i]:
            break
        x = nodes[grasp, 0] + sign * tangent[0] * rest * j
        y = nodes[grasp, 1] + sign * tangent[1] * rest * j
        z = nodes[grasp, 2]
        mx = 0.5 * (x + nodes[i - step, 0])
        my = 0.5 * (y + nodes[i - step, 1])
        free = True
        for k in range(len(counts)):
            for px, py in ((x, y), (mx, my)):
                if _in_box(boxes, k, px, py, z) and _value(planes, counts, k, px, py, z)[0] < 0:
                    free = False
        if not free:
            break
        nodes[i, 0], nodes[i, 1], nodes[i, 2] = x, y, z
        laid = j
    if laid:
        _sweep(nodes, grasp + step * laid, step, pinned, rest, planes, counts, boxes, radius)
    return laid


@njit(cache=True, nogil=True, inline="always")
def _foot_value(foot, fcounts, k, x, y):
    best = -np.inf
    for h in range(fcounts[k]):
        v = foot[k, h, 0] * x + foot[k, h, 1] * y + foot[k, h, 2]
        if v > best:
            best = v
    return best


@njit(cache=True, nogil=True)
def _tall_below(x, y, z, foot, fcounts, kinds, tops, radius):
    """The tall piece whose inflated footprint holds (x, y) with its top below z, else -1."""
    for k in range(len(kinds)):
        if kinds[k] == TALL and z > tops[k] and _foot_value(foot, fcounts, k, x, y) <= radius:
            return k
    return -1


@njit(cache=True, nogil=True)
def _support(x, y, z, planes, counts, foot, fcounts, kinds, mids, radius):
    """Rest height of a node falling at (x, y) from z: the board, a low piece or a deck."""
    best = radius
    for k in range(len(kinds)):
        if kinds[k] == TALL or (kinds[k] == DECK and z < mids[k]):
            continue
        if _foot_value(foot, fcounts, k, x, y) > 0.0:
            continue
        top = np.inf
        for h in range(counts[k]):
            c = planes[k, h, 2]
            if c > 0.05:
                top = min(top, -(planes[k, h, 3] + planes[k, h, 0] * x + planes[k, h, 1] * y) / c)
        if np.isfinite(top) and top > best:
            best = top
    return best


@njit(cache=True, nogil=True)
def _slide_off(nodes, first, last, k, foot, fcounts, centres, radius):
    """Slide the run ``first..last`` of nodes over tall piece ``k`` off it, all to one side.

    The side is the one the cable's line through the run (from the node before it to the node
    after it) passes on; at an end of the cable, away from the piece's centre.
    """
    n = len(nodes)
    cx, cy = centres[k, 0], centres[k, 1]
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
        t = np.inf  # exit of the inflated footprint along (dx, dy)
        for h in range(fcounts[k]):
            a, b = foot[k, h, 0], foot[k, h, 1]
            along = a * dx + b * dy
            if along > 1e-12:
                t = min(t, (radius - (a * nodes[i, 0] + b * nodes[i, 1] + foot[k, h, 2])) / along)
        if np.isfinite(t):
            nodes[i, 0] += (max(t, 0.0) + 1e-4) * dx
            nodes[i, 1] += (max(t, 0.0) + 1e-4) * dy


@njit(cache=True, nogil=True)
def _drop(nodes, pinned, planes, counts, foot, fcounts, kinds, tops, mids, centres, radius):
    """Every free node falls to its support; runs over tall pieces slide off them first."""
    n = len(nodes)
    over = np.empty(n, dtype=np.int64)
    for _ in range(4):
        for i in range(n):
            over[i] = -1
            if not pinned[i]:
                over[i] = _tall_below(
                    nodes[i, 0], nodes[i, 1], nodes[i, 2], foot, fcounts, kinds, tops, radius
                )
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
            _slide_off(nodes, i, j, k, foot, fcounts, centres, radius)
            found = True
            i = j + 1
        if not found:
            break
    for i in range(n):
        if not pinned[i]:
            x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
            nodes[i, 2] = _support(x, y, z, planes, counts, foot, fcounts, kinds, mids, radius)


@njit(cache=True, nogil=True)
def _lengths(nodes, pinned, rest, forward):
    """One Gauss-Seidel sweep pulling every segment to its rest length (pins weigh nothing)."""
    n = len(nodes)
    for s in range(n - 1):
        i = s if forward else n - 2 - s
        wa = 0.0 if pinned[i] else 1.0
        wb = 0.0 if pinned[i + 1] else 1.0
        if wa + wb == 0.0:
            continue
        d = nodes[i + 1] - nodes[i]
        length = np.sqrt(d @ d)
        if length < 1e-9:  # coincident: part them along the cable's way through them
            d = nodes[min(i + 2, n - 1)] - nodes[max(i - 1, 0)]
            length = np.sqrt(d @ d)
            if length < 1e-9:
                d[:] = 0.0
                d[0] = 1.0
                length = 1.0
            nodes[i + 1] = nodes[i] + d * (1e-9 / length)
            length = 1e-9
        diff = length - rest
        if abs(diff) < 1e-9:
            continue
        corr = d * (diff / length / (wa + wb))
        nodes[i] += wa * corr
        nodes[i + 1] -= wb * corr


@njit(cache=True, nogil=True)
def _segments_out(nodes, pinned, planes, counts, boxes, radius):
    """Push the end nodes of a segment whose midpoint is inside an inflated piece out with it."""
    for i in range(len(nodes) - 1):
        x = 0.5 * (nodes[i, 0] + nodes[i + 1, 0])
        y = 0.5 * (nodes[i, 1] + nodes[i + 1, 1])
        z = 0.5 * (nodes[i, 2] + nodes[i + 1, 2])
        for k in range(len(counts)):
            if not _in_box(boxes, k, x, y, z):
                continue
            v, h = _value(planes, counts, k, x, y, z)
            if v < 0.0:
                for j in (i, i + 1):
                    if not pinned[j]:
                        nodes[j] -= (v - _SKIN_M) * planes[k, h, :3]
                        _push_out(nodes, j, planes, counts, boxes, radius)


@njit(_PUSH_SIGNATURE, cache=True, nogil=True)
def push_all(nodes, pinned, planes, counts, boxes, radius):
    """Push every free node out of the inflated pieces and onto the board."""
    for i in range(len(nodes)):
        if not pinned[i]:
            _push_out(nodes, i, planes, counts, boxes, radius)


@njit(_SETTLE_SIGNATURE, cache=True, nogil=True)
def settle(
    nodes,
    pinned,
    rest,
    planes,
    counts,
    boxes,
    foot,
    fcounts,
    kinds,
    tops,
    mids,
    centres,
    radius,
    rounds,
    iterations,
    tol_m,
):
    """``rounds`` times: drop every free node, then relax ``iterations`` times.

    A relaxation is a sweep pulling every segment back to ``rest`` (alternating directions),
    then every node and segment midpoint pushed out of the inflated pieces. It stops early once
    every segment is within ``tol_m`` of ``rest`` and no push was needed.
    """
    n = len(nodes)
    for _ in range(rounds):
        _drop(nodes, pinned, planes, counts, foot, fcounts, kinds, tops, mids, centres, radius)
        for it in range(iterations):
            _lengths(nodes, pinned, rest, it % 2 == 0)
            push_all(nodes, pinned, planes, counts, boxes, radius)
            _segments_out(nodes, pinned, planes, counts, boxes, radius)
            worst = 0.0
            for i in range(n - 1):
                d = nodes[i + 1] - nodes[i]
                worst = max(worst, abs(np.sqrt(d @ d) - rest))
            if worst < tol_m:
                break


@njit(_DEEPEST_SIGNATURE, cache=True, nogil=True)
def deepest(points, planes, counts, boxes):
    """Deepest penetration of ``points`` into an inflated piece: (depth, point, piece).

    The depth is ``-value`` of the largest plane value (0 and -1, -1 when every point is out).
    """
    depth, which, piece = 0.0, -1, -1
    for i in range(len(points)):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        for k in range(len(counts)):
            if not _in_box(boxes, k, x, y, z):
                continue
            v = _value(planes, counts, k, x, y, z)[0]
            if -v > depth:
                depth, which, piece = -v, i, k
    return depth, which, piece
