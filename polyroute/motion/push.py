"""Pushing a cable end ahead of the fingers: how an end goes where the fingers cannot.

The fingers of a parallel gripper never go under a bridge deck
(:func:`~polyroute.motion.fingers.lift_for_fingers`), so an end carried under a deck is lifted
over it instead. A real hand threads a tunnel otherwise: it holds the cable a stub behind the
end and pushes, the short stiff stub ahead of the fingers guided along the way into the tunnel,
and lets go before the fingers reach the deck; the end, out on the far side, is grasped there
next (an end grasp of the cable as it lies) and pulled on.

:func:`plan_push` makes that motion from the cable as it lies. The end's way is ``E``: the end,
the via points, the tip's target (beyond the deck). The lead path is the cable's own polyline
from the grasp to the end, then ``E``. The grasp is ``g`` behind the end along the cable and
walks the first ``len(E)`` of the lead path, so the end, ``g`` ahead of it along the same
path, arrives at the target when the gripper lets go. ``g`` (the motion's ``lead_m``) is the
shortest stub for which every point the held point passes keeps ``finger_reach_m`` plus
``margin_m`` from every fixture piece seen from above (the fingers room on the board, the deck
never within reach). The end's way must keep the cable ``material_clearance_m`` from the
fixtures (:func:`~polyroute.motion.free_path.free_path` leaves it as it is; the stub behind the
end slides along itself, where the cable lies clear already): the pushed stub is never guided
through material. Otherwise :class:`~polyroute.errors.MotionError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from polyroute.errors import MotionError
from polyroute.motion.carry import CarryOptions, GripperMotion
from polyroute.motion.fingers import lift_for_fingers
from polyroute.motion.footprints import Footprints
from polyroute.motion.free_path import free_path
from polyroute.transforms import inverse, transform_points

#: Extra horizontal room kept between the fingers' reach and any piece while pushing [m].
PUSH_MARGIN_M = 0.002
#: Cable kept behind the grasp of a push, at least [m].
MIN_BEHIND_M = 0.02
#: Resolution of the stub search and the clearance samples [m].
PUSH_STEP_M = 0.001


def plan_push(
    cable_m: np.ndarray,
    end: Literal["head", "tail"],
    via_m: Sequence[np.ndarray],
    place_m: np.ndarray,
    footprints: Footprints,
    T_world_board: np.ndarray,
    *,
    options: CarryOptions | None = None,
    margin_m: float = PUSH_MARGIN_M,
) -> GripperMotion:
    """The push that carries the cable's ``end`` along ``via_m`` to ``place_m``.

    Args:
        cable_m: (N, 3) the cable as it lies, head first [m, world].
        end: the end pushed ahead (``head``: ``cable_m[0]``).
        via_m: world points the end passes in turn (e.g. under a bridge deck) [m].
        place_m: (3,) where the end lies when the gripper lets go [m, world].
        footprints: the fixtures seen from above, in the board frame of ``T_world_board``.
        T_world_board: 4x4 board pose.
        options: the fingers' reach and the material clearance.
        margin_m: room kept beyond the fingers' reach [m].

    Returns:
        The gripper motion: the held point's path on the cable's height, ``lead_m`` the stub
        pushed ahead, ``ahead_m`` the end's way on from where it lies (the via points and the
        tip's target).

    Raises:
        MotionError: no stub keeps the fingers clear, the cable is too short, or the end's way
            cuts a fixture.
    """
    o = options or CarryOptions()
    T_board_world = inverse(np.asarray(T_world_board, dtype=float))
    cable = transform_points(T_board_world, np.asarray(cable_m, dtype=float))
    if end == "tail":
        cable = cable[::-1]
    r = footprints.radius_m
    way = [cable[0], *transform_points(T_board_world, np.array(list(via_m)).reshape(-1, 3))]
    target = transform_points(T_board_world, np.asarray(place_m, dtype=float)[None])[0]
    target[2] = max(target[2], r)
    way = np.array([*way, target])
    way[:, 2] = np.maximum(way[:, 2], r)
    way_arc = _arc(way)
    cable_arc = _arc(cable)
    reach = o.finger_reach_m + margin_m
    way_samples, way_s = _dense(way, way_arc)
    blocked = ~_clear(way_samples, footprints, reach)
    s_stop = float(way_s[np.argmax(blocked)]) - PUSH_STEP_M if blocked.any() else way_arc[-1]
    cable_samples, cable_s = _dense(cable, cable_arc)
    free_cable = _clear(cable_samples, footprints, reach)
    length_way = float(way_arc[-1])
    least = max(length_way - s_stop, 0.0)
    stub = _shortest_stub(cable_s, free_cable, length_way, least, cable_arc)
    if stub is None:
        raise MotionError(
            f"no gripper can push the cable's {end} along its {length_way * 1e3:.0f} mm "
            f"way: every grasp that long behind the end brings the fingers within "
            f"{reach * 1e3:.0f} mm of a fixture piece (or leaves less than "
            f"{MIN_BEHIND_M * 1e3:.0f} mm of cable behind the grasp)"
        )
    grasp = _at(cable, cable_arc, stub)
    behind = cable_arc < stub
    lead_path = np.vstack([grasp, cable[behind][::-1], way[1:]])
    _check_free(way, footprints, r + o.material_clearance_m)  # the stub lies clear already
    lead_arc = _arc(lead_path)
    inside = lead_arc < length_way
    stop = _at(lead_path, lead_arc, length_way)
    carry = np.vstack([lead_path[inside], stop])
    if len(carry) < 2:
        carry = np.vstack([grasp, grasp])
    lifted = lift_for_fingers(
        carry, footprints, reach_m=o.finger_reach_m, clearance_m=o.finger_clearance_m
    )
    if lifted.shape != carry.shape or not np.allclose(lifted, carry):
        raise MotionError("no gripper can push the end so: the fingers would meet a piece")
    T = np.asarray(T_world_board, dtype=float)
    return GripperMotion(
        transform_points(T, carry),
        lead_m=stub,
        ahead_m=transform_points(T, way[1:]),  # the end's way on from where it lies
    )


def _shortest_stub(
    arc: np.ndarray, free: np.ndarray, length_way_m: float, least_m: float, nodes_arc: np.ndarray
) -> float | None:
    """The shortest stub ``g >= least_m`` whose grasp walks only free cable samples.

    The grasp ``g`` behind the end walks the cable from arc ``g`` down to
    ``max(g - length_way_m, 0)`` (then the end's way, clear up to ``least_m`` short of its end).
    ``g`` is a node's arc (``nodes_arc``): the grasp holds a node where it lies, so the stub
    ahead of it is not stretched by moving a node onto the grasp.
    """
    cable_m = float(nodes_arc[-1])
    for g in nodes_arc[(nodes_arc >= least_m - 1e-9) & (nodes_arc <= cable_m - MIN_BEHIND_M)]:
        window = (arc >= max(g - length_way_m, 0.0) - 1e-9) & (arc <= g + 1e-9)
        if free[window].all():
            return float(g)
    return None


def _clear(points: np.ndarray, footprints: Footprints, reach_m: float) -> np.ndarray:
    """(N,) the points keep ``reach_m`` from every footprint (a lower bound of the distance)."""
    if not footprints.items:
        return np.ones(len(points), dtype=bool)
    return footprints.bounds(points[:, :2]).min(axis=0) > reach_m


def _check_free(path: np.ndarray, footprints: Footprints, clearance_m: float) -> None:
    """Raise unless the lead path keeps the cable ``clearance_m`` from every piece."""
    freed = free_path(path, footprints, clearance_m=clearance_m)
    if freed.shape != path.shape or not np.allclose(freed, path):
        raise MotionError(
            "no gripper can push the end along that way: it cuts a fixture piece, and a stub "
            "pushed ahead of the fingers cannot be guided through material (clearance "
            f"{clearance_m * 1e3:.1f} mm)"
        )


def _arc(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _at(points: np.ndarray, arc: np.ndarray, s: float) -> np.ndarray:
    """The polyline point at arc length ``s`` (straight on past its end)."""
    if s >= arc[-1]:
        d = points[-1] - points[-2]
        return points[-1] + d / max(float(np.linalg.norm(d)), 1e-12) * (s - arc[-1])
    k = int(np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(points) - 2))
    t = (s - arc[k]) / max(arc[k + 1] - arc[k], 1e-12)
    return points[k] + t * (points[k + 1] - points[k])


def _dense(points: np.ndarray, arc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the polyline every :data:`PUSH_STEP_M` and their arc lengths."""
    s = np.append(np.arange(0.0, arc[-1], PUSH_STEP_M), arc[-1])
    return np.array([_at(points, arc, v) for v in s]).reshape(-1, 3), s
