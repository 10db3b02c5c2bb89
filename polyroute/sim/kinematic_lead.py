"""The kinematic engine's model of a pushed lead: a short stiff end guided ahead of the grasp.

A :class:`~polyroute.motion.carry.GripperMotion` with ``lead_m > 0`` pushes the cable ahead of
the grasp, toward the cable end ``lead_m`` from it (the *lead*). The lead path is the stub
exactly as it lies (grasp to end), then the end's way on (the motion's ``ahead_m``: through a
tunnel, say); lead node ``j`` lies on it at arc ``sigma_j``, and when the grasp has walked
``s`` along its own path (the modelled gripper's, or an arm's) it is at arc ``sigma_j + s``.
So the lead slides along itself and then along the way: no node jumps (each moves as far as
the gripper, at most ``step_m`` a step), no segment stretches (a chord of a path is never
longer than the arc), and the whole sweep is checked against the inflated fixtures before
anything moves. The rope behind the grasp is dragged as in any motion, the lead held meanwhile.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from polyroute.sim.base import SimulationError


def lead_nodes(count: int, grasp: int, lead_m: float, rest_m: float) -> np.ndarray:
    """Indices of the lead, from the node next to ``grasp`` out to the cable's end that far.

    The lead runs toward the end whose rope length from the grasp is nearer ``lead_m``.

    Raises:
        SimulationError: neither end is ``lead_m`` from the grasp within two segments.
    """
    head_side = np.arange(grasp - 1, -1, -1)
    tail_side = np.arange(grasp + 1, count)
    gaps = [abs(len(side) * rest_m - lead_m) for side in (head_side, tail_side)]
    nodes = head_side if gaps[0] <= gaps[1] else tail_side
    stub_m = len(nodes) * rest_m
    if abs(stub_m - lead_m) > 2 * rest_m + 1e-9:
        raise SimulationError(
            f"a lead of {lead_m * 1e3:.1f} mm is pushed, but the cable from the grasp to its "
            f"end is {stub_m * 1e3:.1f} mm long: the grasp must be the lead's length "
            f"behind the end, within two segments ({2 * rest_m * 1e3:.1f} mm)"
        )
    return nodes


def along(path: np.ndarray, s_m: np.ndarray) -> np.ndarray:
    """(K, 3) points of the polyline ``path`` at arc lengths ``s_m`` (clipped to its ends)."""
    legs = np.diff(path, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    keep = lengths > 1e-12
    if not keep.any():
        return np.repeat(path[:1], len(np.atleast_1d(s_m)), axis=0)
    path = np.vstack([path[:1], path[1:][keep]])
    legs, lengths = legs[keep], lengths[keep]
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.clip(np.asarray(s_m, dtype=float), 0.0, arc[-1])
    k = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(legs) - 1)
    t = (s - arc[k]) / lengths[k]
    return path[k] + t[:, None] * legs[k]


def push(
    kernels: Any,
    nodes: np.ndarray,
    grasp: int,
    carry: np.ndarray,
    ahead: np.ndarray,
    lead_m: float,
    rest_m: float,
    pinned: np.ndarray,
    fixtures: tuple,
    step_m: float,
    check_path: Any,
    record: Any,
) -> tuple[float, int, int, int]:
    """Walk the grasp along ``carry`` (board frame), the lead sliding ahead (see above).

    ``fixtures``: the drag kernel's fixture arguments; ``check_path(points)`` raises when a
    polyline carries the cable into a fixture; ``record(grasp, point)`` measures the cable
    after each step (the trace). Returns the drag's ``(walked, outcome, node,
    piece)``; the nodes are moved in place.

    Raises:
        SimulationError: the grasp is not ``lead_m`` behind an end, or the lead's sweep enters a
            fixture.
    """
    lead = lead_nodes(len(nodes), grasp, lead_m, rest_m)
    # the lead path: the stub exactly as it lies, then the end's way on
    full = np.vstack([nodes[grasp], nodes[lead], ahead])
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(full, axis=0), axis=1))])
    sigma = knots[1 : len(lead) + 1]
    length = float(np.linalg.norm(np.diff(carry, axis=0), axis=1).sum())
    start = float(sigma.min()) if len(sigma) else 0.0
    sweep = along(
        full, np.linspace(start, knots[-1], max(int((knots[-1] - start) / step_m), 1) + 1)
    )
    check_path(np.ascontiguousarray(sweep))
    held = pinned.copy()
    held[lead] = True
    steps = max(int(np.ceil(length / step_m)), 1)
    s_values = np.linspace(0.0, length, steps + 1)
    grasp_at = along(carry, s_values)
    empty = np.full((0, kernels.TRACE_COLUMNS), np.nan)
    walked = 0.0
    for a, b, s in zip(grasp_at[:-1], grasp_at[1:], s_values[1:], strict=True):
        leg = np.ascontiguousarray(np.vstack([a, b]))
        done, outcome, node, piece = kernels.drag(
            nodes, grasp, leg, step_m, held, rest_m, *fixtures, empty
        )
        walked += done
        if outcome != kernels.DONE:
            return walked, outcome, node, piece
        nodes[lead] = along(full, sigma + s)  # the lead slides on as far as the grasp went
        record(grasp, b)
    return walked, kernels.DONE, -1, -1
