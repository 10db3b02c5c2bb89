"""Follow the leader: the gripper carries one node, the rope behind it follows, never stretching.

After each gripper step of at most ``step_m`` the grasped node is at the gripper's point; each
side of the cable follows outward from it: a node farther than ``rest`` from its inner
neighbour is pulled to ``rest`` (toward the spot ``rest`` below it, so a lifted stretch hangs)
and placed (:func:`~polyroute.sim.kinematic_kernels.contact.place`); slack never pushes. The
rope between the grasp and a pinned node is fitted between both (pulled from each end, laid
straight when taut): when it cannot be made at most ``strain`` over its rest length, the gripper
stops there. Board frame; lengths [m].
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.sim.kinematic_kernels.contact import fits, place, pull
from polyroute.sim.kinematic_kernels.depth import cut, distance, inside, measure
from polyroute.sim.kinematic_kernels.jit import B1, F1, F2, GEOMETRY, kernel

#: Outcomes of a drag: the gripper walked the whole path; it stopped where the rope to a held
#: node went taut; it stopped where a node behind it could not follow.
DONE, HALTED, CAUGHT = 0, 1, 2
#: How :func:`sweep` moves a node: toward its neighbour when farther than the rest length,
#: hanging (the drag) or straight (a pull from a held end); every node checked (the settle's
#: held stretches); every node to the rest length exactly (the respacing).
HANG, PULL, CHECK, RESPACE = 0, 1, 2, 3
#: Coincident nodes are parted in directions this far apart, pair after pair [rad].
GOLDEN_RAD = np.pi * (3.0 - np.sqrt(5.0))
#: Rounds of pulls from both ends of a stretch of rope held at both (:func:`between`).
_TAUT_ROUNDS = 3
_DRAG_SIGNATURE = (
    f"Tuple((float64, int64, int64, int64))({F2}, int64, {F2}, float64, {B1}, float64, "
    f"{GEOMETRY}, float64, float64, float64, {F2})"
)
_LAY_SIGNATURE = (
    f"int64({F2}, int64, {F1}, int64, {B1}, float64, {GEOMETRY}, float64, float64, float64)"
)


@njit(nogil=True, inline="always")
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
        return pull(nodes, i, j, rest)
    f = rest / d
    nodes[i, 0] = nodes[j, 0] + f * dx
    nodes[i, 1] = nodes[j, 1] + f * dy
    nodes[i, 2] = nodes[j, 2] + f * dz
    return True


@njit(nogil=True, inline="always")
def _to_rest(nodes: np.ndarray, i: int, j: int, rest: float) -> None:
    """Node ``i`` to ``rest`` from node ``j`` on the line toward where it is.

    Coincident nodes (a dropped heap) are parted, each pair its own way.
    """
    d = distance(nodes, i, j)
    if d < 1e-9:
        angle = GOLDEN_RAD * i
        nodes[i, 0] = nodes[j, 0] + rest * np.cos(angle)
        nodes[i, 1] = nodes[j, 1] + rest * np.sin(angle)
        nodes[i, 2] = nodes[j, 2]
        return
    f = rest / d
    for c in range(3):
        nodes[i, c] = nodes[j, c] + f * (nodes[i, c] - nodes[j, c])


@njit(nogil=True)
def sweep(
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

    Each node is placed (:func:`place`) by its inner neighbour: pulled to the rest length
    first when farther (``mode``: :data:`HANG`, :data:`PULL`, :data:`CHECK`), always
    (:data:`RESPACE`), on the sphere when pulled. :data:`HANG` and :data:`PULL` stop at the
    first node within the rest length whose segment is clear: nothing beyond it moved.
    Returns ``(pinned node met, node that could not be placed, piece in its way)``, -1 each
    for none.
    """
    i = start + step
    while 0 <= i < len(nodes) and i != stop:
        if pinned[i]:
            return i, -1, -1
        j = i - step
        if mode == RESPACE:
            _to_rest(nodes, i, j, rest)
            taut = True
        elif mode == HANG:
            taut = _hang(nodes, i, j, rest, radius)
        else:
            taut = pull(nodes, i, j, rest)
        if not taut and mode != CHECK:
            if cut(planes, boxes, index, grid, nodes[j], nodes[i], tol) < 0:
                return -1, -1, -1
        blocked = place(nodes, i, j, rest, taut, planes, boxes, index, grid, radius, tol)
        if blocked >= 0:
            return -1, i, blocked
        i += step
    return -1, -1, -1


@njit(nogil=True)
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
    if distance(nodes, a, b) > m * rest * (1.0 + strain):
        return False
    if cut(planes, boxes, index, grid, nodes[a], nodes[b], tol) >= 0:
        return False
    for q in range(1, m):
        for c in range(3):
            nodes[a + q * step, c] = nodes[a, c] + q / m * (nodes[b, c] - nodes[a, c])
    return True


@njit(nogil=True)
def between(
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

    The rope was swept from ``a``; while the segment at ``b`` does not fit (:func:`fits`), it
    is pulled from ``b`` back toward ``a``, then from ``a`` toward ``b`` again; at last laid
    straight (:func:`_straight`). Returns
    ``(DONE, -1, -1)``, ``(HALTED, b, -1)`` when the rope between them is too short, or
    ``(CAUGHT, node, piece)`` for a node that could not be placed.
    """
    for _ in range(_TAUT_ROUNDS):
        if fits(nodes, b - step, b, rest, strain, planes, boxes, index, grid, tol):
            return DONE, -1, -1
        _, stuck, piece = sweep(
            nodes, b, -step, a, pinned, rest, PULL, planes, boxes, index, grid, radius, tol
        )
        if stuck >= 0:
            return CAUGHT, stuck, piece
        if fits(nodes, a, a + step, rest, strain, planes, boxes, index, grid, tol):
            return DONE, -1, -1
        _, stuck, piece = sweep(
            nodes, a, step, b, pinned, rest, PULL, planes, boxes, index, grid, radius, tol
        )
        if stuck >= 0:
            return CAUGHT, stuck, piece
    if fits(nodes, b - step, b, rest, strain, planes, boxes, index, grid, tol):
        return DONE, -1, -1
    if _straight(nodes, a, b, step, rest, strain, planes, boxes, index, grid, tol):
        return DONE, -1, -1
    return HALTED, b, -1


@njit(nogil=True)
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

    Each side follows the grasp (:func:`sweep`, hanging); a held node it reaches holds the
    rope between them (:func:`between`). The outcome is :data:`DONE`, :data:`HALTED` (the rope
    to held node ``node`` is too short) or :data:`CAUGHT` (node ``node`` could not be placed
    clear of ``piece``).
    """
    geometry = (planes, boxes, index, grid)
    for step in (1, -1):
        pin, stuck, piece = sweep(
            nodes, grasp, step, -1, pinned, rest, HANG, *geometry, radius, tol
        )
        if stuck >= 0:
            return CAUGHT, stuck, piece
        if pin >= 0:
            outcome, node, piece = between(
                nodes, grasp, pin, step, pinned, rest, *geometry, radius, tol, strain
            )
            if outcome != DONE:
                return outcome, node, piece
    return DONE, -1, -1


@kernel(_DRAG_SIGNATURE)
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


@kernel(_LAY_SIGNATURE)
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
        if inside(planes, boxes, index, grid, x, y, z, 0.0)[1] >= 0:
            break
        nodes[i, 0], nodes[i, 1], nodes[i, 2] = x, y, z
        if cut(planes, boxes, index, grid, nodes[i - step], nodes[i], tol) >= 0:
            nodes[i] = before[i]
            break
        laid = j
    if laid:
        last = grasp + step * laid
        geometry = (planes, boxes, index, grid)
        pin, stuck, _ = sweep(nodes, last, step, -1, pinned, rest, HANG, *geometry, radius, tol)
        outcome = CAUGHT if stuck >= 0 else DONE
        if outcome == DONE and pin >= 0:
            outcome = between(nodes, last, pin, step, pinned, rest, *geometry, radius, tol, strain)[
                0
            ]
        if outcome != DONE:  # the cable beyond cannot follow: lay nothing
            nodes[:] = before
            return 0
    return laid
