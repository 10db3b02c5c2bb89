"""Cable simulation: an engine behind :class:`CableSimulator`, and random cables.

``make_simulator(scene, fixture_pieces)`` builds the MuJoCo simulator (mujoco is imported only
then); ``engine="kinematic"`` the kinematic one (:mod:`polyroute.sim.kinematic`: a pick and
place does what it says; numba kernels, no mujoco). :mod:`polyroute.sim.scenarios` draws seeded
random cables and reads hand-made goals.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

from polyroute.decomposition.base import ConvexCell
from polyroute.scene import WorkCell
from polyroute.sim.base import CableParams, CableSimulator, SimOptions, SimResult, SimulationError

Engine = Literal["mujoco", "kinematic"]
ENGINES: tuple[str, ...] = ("mujoco", "kinematic")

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

    Args:
        scene: the work cell.
        fixture_pieces: convex fixture pieces ``(name, cell)``, world frame.
        engine: ``"mujoco"`` (physics) or ``"kinematic"`` (a pick and place does what it says).
        cable: cable model (``None``: the defaults).
        options: gripper, integration and settling options (``None``: the defaults).

    Raises:
        SimulationError: unknown engine.
        BackendMissingError: the engine's package is not installed.
    """
    if engine == "mujoco":
        from polyroute.sim.mujoco_sim import MujocoCableSimulator

        return MujocoCableSimulator(scene, fixture_pieces, cable=cable, options=options)
    if engine == "kinematic":
        from polyroute.sim.kinematic import KinematicCableSimulator

        return KinematicCableSimulator(scene, fixture_pieces, cable=cable, options=options)
    raise SimulationError(
        f"unknown simulator engine {engine!r}; valid engines: {', '.join(ENGINES)}"
    )
