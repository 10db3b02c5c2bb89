"""Options and trace of the kinematic cable engine (:mod:`polyroute.sim.kinematic`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KinematicOptions:
    """Resolution and tolerances of the kinematic engine.

    Attributes:
        segment_m: rest length aimed at between two nodes [m]; a cable of length ``L`` gets
            ``round(L / segment_m)`` segments (at least 2).
        step_m: longest gripper move between two drags of the cable [m].
        tall_m: a piece standing on the board and taller than this is tall: a cable dropped
            on it slides off [m].
        standing_m: a piece whose bottom is within this of the board stands on it [m].
        lay_nodes: nodes laid along the place tangent after the grasp.
        settle_rounds: drops of one settle, each followed by a relaxation.
        relax_iterations: most relaxation sweeps after a drop.
        length_tol_m: a relaxation stops once every segment is this close to rest [m].
        max_node_depth_m: the most a node centre or a segment may go into an inflated fixture
            piece (the cable's surface into the fixture) [m]: a gripper path going deeper is
            refused, the drag and the settle keep the cable within it, and a settled cable
            beyond it is an error.
        max_strain: the most a segment may be longer than its rest length, as a fraction: a
            settled cable beyond it is an error.
        taut_strain: the most the rope between the grasp and a held node may stretch while it
            is pulled taut, as a fraction: beyond, the gripper stops there.
        grid_cell_m: cell size of the grid that finds the fixtures near a point [m].
        trace: record the invariants of every drag step and settle of each call in
            :attr:`KinematicCableSimulator.trace` (a :class:`KinematicTrace`); off, the kernels
            skip the measuring.
    """

    segment_m: float = 0.0045
    step_m: float = 0.001
    tall_m: float = 0.01
    standing_m: float = 0.001
    lay_nodes: int = 3
    settle_rounds: int = 1
    relax_iterations: int = 15
    length_tol_m: float = 1e-4
    max_node_depth_m: float = 5e-4
    max_strain: float = 0.02
    taut_strain: float = 0.01
    grid_cell_m: float = 0.01
    trace: bool = False


@dataclass(frozen=True, eq=False)
class KinematicTrace:
    """The cable's invariants after every drag step, lay and settle of one simulator call.

    One row per event, in order: each gripper step of the drag (``"drag"``), the lay along the
    place tangent (``"lay"``), each settle (``"settle"``).

    Attributes:
        phase: (S,) what each row follows: ``"drag"``, ``"push"``, ``"lay"`` or ``"settle"``.
        grasp_offset_m: (S,) distance from the grasped node to the gripper's point [m] (0 after
            a reset or a plain settle).
        strain: (S,) largest segment length over the rest length, less 1.
        node_depth_m: (S,) deepest node centre in an inflated fixture piece [m].
        segment_depth_m: (S,) deepest point of a segment (its nodes included) in an inflated
            fixture piece [m].
        fixture: (S,) the fixture of that deepest point (``""``: none).
    """

    phase: tuple[str, ...]
    grasp_offset_m: np.ndarray
    strain: np.ndarray
    node_depth_m: np.ndarray
    segment_depth_m: np.ndarray
    fixture: tuple[str, ...]

    @classmethod
    def from_rows(
        cls, phase: Sequence[str], rows: np.ndarray, names: Sequence[str]
    ) -> KinematicTrace:
        """A trace from the kernels' ``(S, TRACE_COLUMNS)`` rows (see ``measure``).

        ``names``: the fixture of each piece.
        """
        rows = np.asarray(rows, dtype=float).reshape(-1, 7)
        columns = (rows[:, c].copy() for c in (0, 1, 3, 4))
        fixture = tuple(names[int(k)] if k >= 0 else "" for k in rows[:, 6])
        return cls(tuple(phase), *columns, fixture)

    def worst(self) -> dict[str, float]:
        """The largest grasp offset [m], strain and node and segment depths [m] over all rows."""
        if not self.phase:
            return dict.fromkeys(
                ("grasp_offset_m", "strain", "node_depth_m", "segment_depth_m"), 0.0
            )
        return {
            "grasp_offset_m": float(self.grasp_offset_m.max()),
            "strain": float(self.strain.max()),
            "node_depth_m": float(self.node_depth_m.max()),
            "segment_depth_m": float(self.segment_depth_m.max()),
        }
