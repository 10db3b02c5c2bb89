"""Settling under gravity: drop every node to its support, respace, relax, respace again.

A node falls vertically to the highest support under it: the board (``z = radius``), the top
of a low piece, the top of a deck it is above the middle of; a run of nodes over a tall piece
slides off it sideways first, all to the side the cable passes. Then the segments are set back
to the rest length outward from the anchor (the grasp), relaxed under gravity (each sweep: the
unsupported peaks fall a rest length, not below their support; Gauss-Seidel length
constraints; nodes pushed out of the pieces), and respaced once more, every node placed. Piece
kinds in ``info[k] = (kind, top, mid, cx, cy)``: :data:`LOW`, :data:`DECK`, :data:`TALL`. Board
frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.sim.kinematic_kernels.contact import SKIN_M, push_all, push_out
from polyroute.sim.kinematic_kernels.depth import distance, grid_cell, inside
from polyroute.sim.kinematic_kernels.follow import CHECK, GOLDEN_RAD, RESPACE, between, sweep
from polyroute.sim.kinematic_kernels.jit import B1, F2, F3, GEOMETRY, kernel

#: Piece kinds: standing on the board and low (a cable rests on it); free space under it (a
#: cable rests on it from above, passes under it from below); standing and tall (slides off).
LOW, DECK, TALL = 0, 1, 2
#: A segment midpoint deeper in an inflated piece than this fraction of the radius is pushed out.
_MIDPOINT_DEPTH = 0.5
_SETTLE_SIGNATURE = (
    f"int64({F2}, {B1}, int64, float64, {GEOMETRY}, {F3}, {F2}, float64, int64, int64, "
    "float64, float64, float64)"
)


@njit(nogil=True, inline="always")
def _foot_value(foot: np.ndarray, k: int, x: float, y: float) -> float:
    best = -np.inf
    for h in range(foot.shape[1]):
        best = max(best, foot[k, h, 0] * x + foot[k, h, 1] * y + foot[k, h, 2])
    return best


@njit(nogil=True)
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
    c = grid_cell(grid, x, y)
    if c < 0:
        return -1
    for q in range(index[c], index[c + 1]):
        k = index[q]
        if info[k, 0] == TALL and z > info[k, 1] and _foot_value(foot, k, x, y) <= radius:
            return k
    return -1


@njit(nogil=True)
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
    c = grid_cell(grid, x, y)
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


@njit(nogil=True)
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


@njit(nogil=True)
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


@njit(nogil=True)
def _fall(
    nodes: np.ndarray,
    pinned: np.ndarray,
    planes: np.ndarray,
    index: np.ndarray,
    grid: np.ndarray,
    foot: np.ndarray,
    info: np.ndarray,
    radius: float,
    step: float,
) -> None:
    """Unsupported peaks of the rope fall by ``step`` [m], not below their support.

    Gravity in the relaxation, for the nodes nothing holds up: a free node above its support
    and not below a neighbour (a peak, or an end no lower than the node it hangs from). The
    length sweep after it pulls the rope back to rest, so a strand stood up in a clip's slot
    comes down a step per sweep and spreads along the slot, and a free end hanging beside a deck
    swings down; a strand hanging from a support (a deck's edge) is held by it and stays.
    """
    n = len(nodes)
    for i in range(n):
        if pinned[i]:
            continue
        x, y, z = nodes[i, 0], nodes[i, 1], nodes[i, 2]
        below = (i > 0 and nodes[i - 1, 2] > z) or (i < n - 1 and nodes[i + 1, 2] > z)
        if below:
            continue
        support = _support(planes, index, grid, foot, info, x, y, z, radius)
        if z > support:
            nodes[i, 2] = max(z - step, support)


@njit(nogil=True)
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
        length = distance(nodes, i + 1, i)
        if length < 1e-7:  # coincident (a dropped heap): part them, each pair its own way
            angle = GOLDEN_RAD * i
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


@njit(nogil=True)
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
        v, k, h = inside(planes, boxes, index, grid, x, y, z, _MIDPOINT_DEPTH * radius)
        if k < 0:
            continue
        pushed += 1
        for j in (i, i + 1):
            if not pinned[j]:
                for c in range(3):
                    nodes[j, c] += (SKIN_M - v) * planes[k, h, c]
                push_out(nodes, j, planes, boxes, index, grid, radius)
    return pushed


@njit(nogil=True)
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
    placed there (:func:`place`). The rope between the anchor and a pin, or between two pins,
    stays as the relaxation left it where that is valid; a node of it that is not (too far from
    its neighbour, in a piece, its segment through one) is placed, and the stretch fitted
    between its held ends (:func:`between`).
    """
    n, geometry = len(nodes), (planes, boxes, index, grid)
    for step in (1, -1):
        start = anchor
        i = anchor + step
        while 0 <= i < n:
            if pinned[i]:
                sweep(nodes, start, step, i, pinned, rest, CHECK, *geometry, radius, tol)
                between(nodes, start, i, step, pinned, rest, *geometry, radius, tol, strain)
                start = i
            i += step
        sweep(nodes, start, step, -1, pinned, rest, RESPACE, *geometry, radius, tol)


@kernel(_SETTLE_SIGNATURE)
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
    ``anchor`` outward, so a dropped strand hangs from an edge again. A relaxation is a fall of
    every unsupported peak by ``rest`` (not below its support, :func:`_fall`), a sweep pulling every
    segment back to ``rest`` (alternating directions), then every node and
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
            _fall(nodes, pinned, planes, index, grid, foot, info, radius, rest)
            worst = _lengths(nodes, pinned, rest, it % 2 == 0)
            push_all(nodes, pinned, planes, boxes, index, grid, radius)
            pushed = _segments_out(nodes, pinned, planes, boxes, index, grid, radius)
            done += 1
            if worst < tol_m and pushed == 0:
                break
    _respace(nodes, pinned, anchor, rest, planes, boxes, index, grid, radius, tol, strain)
    return done
