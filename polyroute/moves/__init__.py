"""Moves: edit plans as steps a cable can do, each with its predicted configuration.

:func:`candidate_moves` ranks the realisable moves of an edit plan (:mod:`.symbolic`: blocks,
re-lays, their predicted results); :func:`realise` gives a move's steps their pick, place, via
and hold points (:mod:`.geometry`). See ``docs/manipulation.md``.
"""

from polyroute.moves.geometry import Move, MoveStep, realise
from polyroute.moves.symbolic import (
    TIER_END_INSTEAD,
    TIER_OTHER_DIRECTION,
    TIER_PLAN,
    Block,
    SymbolicMove,
    SymbolicStep,
    blocks,
    candidate_moves,
    relay,
)

__all__ = [
    "TIER_END_INSTEAD",
    "TIER_OTHER_DIRECTION",
    "TIER_PLAN",
    "Block",
    "Move",
    "MoveStep",
    "SymbolicMove",
    "SymbolicStep",
    "blocks",
    "candidate_moves",
    "realise",
    "relay",
]
