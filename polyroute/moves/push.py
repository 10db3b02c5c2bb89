"""An end step whose way passes under a deck, as fingers can make it: stage, push, pull.

The fingers of a parallel gripper never go under a bridge deck (the motion stage lifts them
over it: :mod:`polyroute.motion.fingers`), so an end carried along a way under a deck would go
over the bridge and leave the cable where it was. A hand threads the tunnel otherwise, and an
end step (``end``, ``thread``, ``restore``) whose way (pick, via points, place) passes under a
deck is split where it does:

1. ``stage`` (left out when the end is there already): carry the end along the way to the
   last point before the deck with the fingers' room to it (``reach_m`` from its footprint):
   the cable trails behind the end along the way, so the end points into the tunnel mouth.
2. ``push``: hold the cable a stub behind the end and push the end on along the way, under
   the deck and out of the far mouth to :data:`BEYOND_M` past the first point with room for
   open fingers (:data:`~polyroute.moves.points.GRIPPER_ROOM_M` from the deck); the fingers
   stop short of the deck (:func:`polyroute.motion.push.plan_push`); release.
3. ``pull``: grasp the protruding end as it lies (an end grasp) and carry it along the rest of
   the way; the cable behind follows it through the tunnel.

A way that ends under the deck or just beyond it is pushed to its place (no pull). Each part
keeps the whole step's predicted configuration (reached after the pull).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from polyroute.motion.carry import CarryOptions
from polyroute.motion.free_path import free_path
from polyroute.motion.push import MIN_BEHIND_M, PUSH_MARGIN_M
from polyroute.moves.points import GRIPPER_ROOM_M, PlacePoint
from polyroute.transforms import inverse, transform_points

if TYPE_CHECKING:
    from polyroute.motion.footprints import Footprints
    from polyroute.moves.steps import MoveStep

#: The phases whose way is split under a deck (a thread step, and the pull it leaves).
PUSHED_PHASES = ("thread", "pull")
#: How far past the first point with room beyond the deck the pushed end is left [m].
BEYOND_M = 0.005
#: A way whose rest beyond the push is shorter than this is pushed in one go [m].
MIN_PULL_M = 0.01
#: A piece whose bottom is higher than this above the board is a deck [m].
DECK_BOTTOM_M = 0.002
#: Sampling step along the way [m].
WAY_STEP_M = 0.001
#: The end is staged this much farther from the deck than the fingers reach [m].
STAGE_MARGIN_M = 0.003


def pushed_steps(
    step: MoveStep,
    footprints: Footprints,
    T_board_world: np.ndarray,
    *,
    reach_m: float,
    behind_m: np.ndarray | None = None,
    locate: Callable[[np.ndarray], int] | None = None,
) -> tuple[MoveStep, ...]:
    """``step`` as stage, push and pull when its way passes under a deck (else ``(step,)``).

    The step is left whole (the fingers carry the end over the deck, as they can) when the
    push is not predicted to be possible: its way cuts a fixture, or the cable trailing the end
    lacks a stub as long as the push with the fingers' room (``reach_m`` plus
    :data:`~polyroute.motion.push.PUSH_MARGIN_M`) to every piece.

    Args:
        step: an end step (others are returned as they are).
        footprints: the fixture pieces seen from above (board frame of ``T_board_world``).
        T_board_world: 4x4 inverse board pose.
        reach_m: the fingers' horizontal reach from the held point [m].
        behind_m: (K, 3) the cable trailing the end when the step starts, from the end [m,
            world]; ``None``: unknown (no prediction, the push is planned from the cable).
        locate: the cell of a world point (for the stage's and the push's places).
    """
    if step.pick_end is None or step.phase not in PUSHED_PHASES:
        return (step,)
    decks = np.flatnonzero(footprints.heights_m[:, 0] > DECK_BOTTOM_M)
    if not len(decks):
        return (step,)
    world = np.array([step.pick.position_m, *step.via_m, step.place.position_m], dtype=float)
    way = transform_points(T_board_world, world)
    knots_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(way, axis=0), axis=1))])
    s = np.append(np.arange(0.0, knots_s[-1], WAY_STEP_M), knots_s[-1])
    samples = np.column_stack([np.interp(s, knots_s, way[:, c]) for c in range(3)])
    bounds = footprints.bounds(samples[:, :2])  # (pieces, samples) distance lower bounds
    inside = bounds[decks] <= 0.0
    under = inside & (samples[:, 2][None, :] < footprints.heights_m[decks, 0][:, None])
    if not under.any():
        return (step,)
    first = int(np.argmax(under.any(axis=0)))
    deck = int(np.argmax(under[:, first]))
    # stage: the last point before the deck with the fingers' room to it
    room = np.flatnonzero(bounds[decks[deck], :first] >= reach_m + STAGE_MARGIN_M)
    s_in = float(s[room[-1]]) if len(room) else 0.0
    # push: out of the footprint, on to room for open fingers, then BEYOND_M
    out = np.flatnonzero(~inside[deck, first:]) + first
    s_tip = float(knots_s[-1])
    if len(out):
        roomy = np.flatnonzero(bounds[decks[deck], out[0] :] >= GRIPPER_ROOM_M) + out[0]
        if len(roomy):
            s_tip = min(float(s[roomy[0]]) + BEYOND_M, s_tip)
    whole = s_tip >= knots_s[-1] - MIN_PULL_M
    if behind_m is not None:
        stub = np.vstack(
            [
                samples[: int(np.searchsorted(s, s_in)) + 1][::-1],
                transform_points(T_board_world, np.asarray(behind_m, dtype=float)),
            ]
        )
        push_way = samples[int(np.searchsorted(s, s_in)) : int(np.searchsorted(s, s_tip)) + 1]
        if not _pushable(stub, push_way, footprints, reach_m + PUSH_MARGIN_M):
            return (step,)  # fmt: skip
    world_at = _along(world, knots_s)

    def cell(point: np.ndarray) -> int:
        return step.place.vertex if locate is None else int(locate(point))

    parts: list[MoveStep] = []
    pick = step.pick
    if s_in > WAY_STEP_M:
        stage_at = world_at(s_in)
        parts.append(
            replace(
                step,
                phase="stage",
                via_m=_inner(step.via_m, knots_s, 0.0, s_in),
                place=PlacePoint(stage_at, None, cell(stage_at), "stage"),
            )
        )
        pick = replace(pick, position_m=stage_at)
    if whole:
        parts.append(
            replace(
                step, phase="push", pick=pick, via_m=_inner(step.via_m, knots_s, s_in, knots_s[-1])
            )
        )
        return tuple(parts)  # fmt: skip
    tip = world_at(s_tip)
    push = replace(
        step,
        phase="push",
        pick=pick,
        via_m=_inner(step.via_m, knots_s, s_in, s_tip),
        place=PlacePoint(tip, None, cell(tip), "push"),
        tunnel=True,
    )
    pull = replace(
        step,
        phase="pull",
        pick=replace(step.pick, position_m=tip),
        via_m=_inner(step.via_m, knots_s, s_tip, knots_s[-1]),
        tunnel=True,
    )
    if behind_m is not None:  # after the push the cable trails the end along its way
        stub_world = transform_points(inverse(T_board_world), stub)  # from the push's pick
        behind_m = np.vstack([np.array([tip, *push.via_m[::-1]]).reshape(-1, 3), stub_world])
    rest = pushed_steps(
        pull, footprints, T_board_world, reach_m=reach_m, behind_m=behind_m, locate=locate
    )
    return (*parts, push, *rest)


def _pushable(stub: np.ndarray, way: np.ndarray, footprints: Footprints, room_m: float) -> bool:
    """Whether a push of the end along ``way`` (board frame) is predicted to be possible.

    The cable trailing the end (``stub``, from the end) holds a stub as long as the way plus
    :data:`~polyroute.motion.push.MIN_BEHIND_M` whose every point has ``room_m`` to every
    piece, and the way keeps the cable clear of the fixtures (it is what the push checks).
    """
    length = float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum()) if len(way) > 1 else 0.0
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(stub, axis=0), axis=1))])
    if arc[-1] < length + MIN_BEHIND_M:
        return False
    s = np.arange(0.0, length + WAY_STEP_M, WAY_STEP_M)
    xy = np.column_stack([np.interp(s, arc, stub[:, c]) for c in range(2)])
    if footprints.items and (footprints.bounds(xy).min(axis=0) <= room_m).any():
        return False
    if len(way) < 2:
        return True
    clearance = footprints.radius_m + CarryOptions().material_clearance_m
    points = way[np.unique(np.linspace(0, len(way) - 1, 20).astype(int))]
    freed = free_path(points, footprints, clearance_m=clearance)
    return bool(freed.shape == points.shape and np.allclose(freed, points))


def _inner(
    via_m: tuple[np.ndarray, ...], knots_s: np.ndarray, lo: float, hi: float
) -> tuple[np.ndarray, ...]:
    """The via points whose arc along the way lies strictly between ``lo`` and ``hi``."""
    return tuple(v for v, a in zip(via_m, knots_s[1:-1], strict=True) if lo < a < hi)


def _along(world: np.ndarray, knots_s: np.ndarray):
    """The way's world point at an arc length (straight lines between the knots)."""

    def at(s_m: float) -> np.ndarray:
        return np.array([np.interp(s_m, knots_s, world[:, c]) for c in range(3)])

    return at
