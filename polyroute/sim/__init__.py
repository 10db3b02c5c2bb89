"""Cable simulation: a physics engine behind :class:`CableSimulator`, and random cables.

``make_simulator(scene, fixture_pieces)`` builds the MuJoCo simulator (mujoco is imported only
then). :mod:`polyroute.sim.scenarios` draws seeded random cables and reads hand-made goals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

from polyroute.decomposition.base import ConvexCell
from polyroute.scene import WorkCell
from polyroute.sim.base import CableParams, CableSimulator, SimOptions, SimResult, SimulationError

Engine = Literal["mujoco"]
ENGINES: tuple[str, ...] = ("mujoco",)

__all__ = [
    "ENGINES",
    "CableParams",
    "CableSimulator",
    "SimOptions",
    "SimResult",
    "SimulationError",
    "make_simulator",
]


def make_simulator(
    scene: WorkCell,
    fixture_pieces: Sequence[tuple[str, ConvexCell]],
    *,
    engine: Engine = "mujoco",
    cable: CableParams | None = None,
    options: SimOptions | None = None,
) -> CableSimulator:
    """A cable simulator of ``scene`` with the given fixture pieces (world frame).

    Raises:
        SimulationError: unknown engine.
        BackendMissingError: the engine's package is not installed.
    """
    if engine == "mujoco":
        from polyroute.sim.mujoco_sim import MujocoCableSimulator

        return MujocoCableSimulator(scene, fixture_pieces, cable=cable, options=options)
    raise SimulationError(
        f"unknown simulator engine {engine!r}; valid engines: {', '.join(ENGINES)}"
    )
