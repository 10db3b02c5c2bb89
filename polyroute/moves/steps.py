"""A move's steps in the work cell: what :func:`polyroute.moves.realise` returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from polyroute.errors import ManipulationError
from polyroute.moves.points import CablePoint, PlacePoint
from polyroute.moves.symbolic import End, StepPhase, SymbolicMove


@dataclass(frozen=True, eq=False)
class MoveStep:
    """One pick and place of a move, in the work cell.

    Attributes:
        phase: ``end``, ``stretch``, ``free_end``, ``thread``, ``restore``, or a part of an
            end step under a deck: ``stage``, ``push`` (the end pushed ahead of the fingers
            along ``via_m`` to ``place``), ``pull``.
        pick: where the step grasps the cable, as planned on the cable before the move.
        pick_end: ``head`` or ``tail``: grasp that end of the cable as it lies when the step
            starts (``pick`` is where it was planned), else ``None``.
        place: where the grasped point is put down.
        via_m: (3,) world points the grasped point is carried through, in order, between the
            pick and the place (may be empty).
        hold_m: world points on the anchors that the other arms may hold still (at most
            ``arms - 1``, nearest the grasp first; none with one arm).
        result: the predicted configuration after the step (a walk).
        distance: its predicted edit distance to the goal.
        tunnel: the step leads the cable through a tunnel cell or lays it into one.
    """

    phase: StepPhase
    pick: CablePoint
    pick_end: End | None
    place: PlacePoint
    via_m: tuple[np.ndarray, ...]
    hold_m: tuple[np.ndarray, ...]
    result: tuple[int, ...]
    distance: int
    tunnel: bool


@dataclass(frozen=True, eq=False)
class Move:
    """A symbolic move with the points of its steps.

    Attributes:
        symbolic: the move on sequences.
        steps: its steps, in order.
        variant: the place variant (0: the first choice).
        slack_m: the current stretch's length less the goal stretch's [m] (with goal points;
            ``None`` without): negative when laying the goal stretch takes more cable than the
            stretch has, which the rest of the cable gives.
    """

    symbolic: SymbolicMove
    steps: tuple[MoveStep, ...]
    variant: int = 0
    slack_m: float | None = None


def checked_arms(arms: object) -> int:
    """``arms`` when it is an integer of at least 1 (the arm that moves the cable).

    Raises:
        ManipulationError: it is not (a boolean, a float, zero or less).
    """
    if isinstance(arms, bool) or not isinstance(arms, int) or arms < 1:
        raise ManipulationError(
            f"arms must be an integer of at least 1 (one arm moves the cable, each other one "
            f"may hold it), got {arms!r}"
        )
    return arms
