"""The ``modified`` policy's memory of one trial: what it tried, where, and what it missed.

The loop must not go round in circles: a decision is never repeated on an unchanged
configuration, a move undone by the next one (a 2-cycle) is not taken again, and a move whose
aim an earlier decision missed is not taken again from another configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from polyroute.moves.symbolic import TIER_END_INSTEAD, TIER_OTHER_DIRECTION, SymbolicMove

#: Place variants tried, at most, before a move is taken again as first chosen.
MAX_VARIANTS = 64


@dataclass
class MoveMemory:
    """What the ``modified`` policy tried in one trial.

    Attributes:
        tried: ``(configuration, move key, variant)`` of every decision.
        history: the configuration of every decision, in order.
        aims: what each decision aimed at: the move's kind, end, goal orientation and goal
            range, and its predicted configuration.
        missed: the aims of decisions after which the cable was not in the predicted
            configuration.
    """

    tried: set[tuple] = field(default_factory=set)
    history: list[tuple[int, ...]] = field(default_factory=list)
    aims: list[tuple] = field(default_factory=list)
    missed: set[tuple] = field(default_factory=set)

    def choose(
        self, configuration: tuple[int, ...], moves: list[SymbolicMove]
    ) -> tuple[SymbolicMove, int, str]:
        """The best move not tried on ``configuration``, its place variant, and why not the first.

        Left out, in turn: moves tried on this configuration; on a 2-cycle (``configuration``
        is the one of two decisions ago: the last move undid the one before) moves predicted to
        give the undone configuration; moves aiming at what an earlier decision aimed at and
        missed (the same goal stretch laid the same way, the same predicted configuration,
        which the cable was not in after it).
        When every move is left out, the best one not tried here with a place point elsewhere
        in the target cell (variant 1, 2, ...).
        """
        self._note_miss(configuration)
        undone = self._undone(configuration)
        first = moves[0]
        for variant in range(MAX_VARIANTS):
            for move in moves:
                if self._allowed(configuration, move, variant, undone):
                    why = _why(first, move, variant, undone, configuration, self.tried)
                    return move, variant, why
        return first, 0, "every move and place variant tried here: first choice again"

    def first_allowed(
        self, configuration: tuple[int, ...], moves: list[SymbolicMove]
    ) -> SymbolicMove | None:
        """The first of ``moves`` that :meth:`choose` would take at place variant 0, if any."""
        self._note_miss(configuration)
        undone = self._undone(configuration)
        return next((m for m in moves if self._allowed(configuration, m, 0, undone)), None)

    def _note_miss(self, configuration: tuple[int, ...]) -> None:
        if self.history and configuration != self.aims[-1][-1]:
            self.missed.add(self.aims[-1])  # the cable did not do what it predicted

    def _undone(self, configuration: tuple[int, ...]) -> bool:
        history = self.history
        return len(history) >= 2 and history[-2] == configuration != history[-1]

    def _allowed(
        self, configuration: tuple[int, ...], move: SymbolicMove, variant: int, undone: bool
    ) -> bool:
        if (configuration, move.key, variant) in self.tried:
            return False
        avoid = self.history[-1] if undone else None
        return variant > 0 or (move.result != avoid and _aim(move) not in self.missed)

    def remember(self, configuration: tuple[int, ...], move: SymbolicMove, variant: int) -> None:
        """Record a decision."""
        self.tried.add((configuration, move.key, variant))
        self.history.append(configuration)
        self.aims.append(_aim(move))


def _aim(move: SymbolicMove) -> tuple:
    return (move.kind, move.end, move.reversed, move.j1, move.j2, move.result)


def _why(
    first: SymbolicMove,
    chosen: SymbolicMove,
    variant: int,
    undone: bool,
    configuration: tuple[int, ...],
    tried: set[tuple],
) -> str:
    if chosen is first and variant == 0:
        return ""
    if undone:
        cause = "2-cycle (last move undone)"
    elif (configuration, first.key, 0) in tried:
        cause = "repeat (first choice tried here)"
    else:
        cause = "missed before (an earlier move with the first choice's aim missed it)"
    if variant:
        taken = f"place point elsewhere in the cell (variant {variant})"
    elif chosen.tier == TIER_OTHER_DIRECTION and first.tier != TIER_OTHER_DIRECTION:
        taken = "the other cable direction"
    elif chosen.tier == TIER_END_INSTEAD and first.kind == "stretch":
        taken = "an end move instead of a stretch re-lay"
    elif chosen.tier == TIER_END_INSTEAD:
        taken = "an end move over more blocks"
    else:
        taken = "another block"
    return f"{cause}: {taken}"
