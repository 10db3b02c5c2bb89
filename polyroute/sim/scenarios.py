"""Seeded random cables and hand-made goals for a work cell.

A random cable of a given length is a random walk through the board-level cells of the spatial
graph (never back into the outside once on the board), realised as the polyline through cell
points and portal centres of :func:`polyroute.cables.cable_through_walk`, smoothed, cut to the
length, then dropped in the simulator and left to settle. A draw whose settled cable does not
encode (the physics pushed it through a fixture) is thrown away and the next one taken, so
every cable returned is physically plausible and encodes. The same generator state gives the
same cable.

Hand-made goals are cable point files in the scene folder's ``goals/`` (``*.csv``, one
``x,y,z`` per line, world frame, metres; see ``meshes/nist_board/goals/README.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from polyroute.cables import cable_through_walk
from polyroute.encoding import Configuration, encode, read_cable, resample
from polyroute.errors import EncodingError, GraphError
from polyroute.graph import SpatialGraph
from polyroute.scene import WorkCell
from polyroute.sequences import OUTSIDE
from polyroute.sim.base import CableSimulator, SimulationError
from polyroute.transforms import inverse, transform_points

#: Spacing of the smoothed polyline [m].
SPACING_M = 0.002


@dataclass(frozen=True)
class CableDraw:
    """Options of :func:`random_cable`.

    Attributes:
        start_outside_probability: chance that the cable starts beside the board (its walk
            starts at ``-1``); otherwise both ends lie on the board.
        max_floor_m: cells whose floor is higher than this above the board (tops of posts,
            clips and bridges) are not walked through [m].
        smoothing_m: width of the moving average that smooths the walk's polyline [m].
        drop_m: height above its resting height the cable is dropped from [m].
        max_attempts: draws tried before giving up.
    """

    start_outside_probability: float = 0.3
    max_floor_m: float = 0.01
    smoothing_m: float = 0.03
    drop_m: float = 0.001
    max_attempts: int = 25


@dataclass(frozen=True, eq=False)
class Cable:
    """A settled cable.

    Attributes:
        points_m: (N, 3) world points of the settled cable [m].
        configuration: its encoding.
        length_m: its length [m].
        walk: the graph walk it was drawn from (empty for a file).
        attempts: draws it took.
        name: file stem for a hand-made cable, ``"random"`` otherwise.
    """

    points_m: np.ndarray
    configuration: Configuration
    length_m: float
    walk: tuple[int, ...] = ()
    attempts: int = 1
    name: str = "random"


def board_level_cells(graph: SpatialGraph, *, max_floor_m: float = 0.01) -> frozenset[int]:
    """Cells whose floor lies within ``max_floor_m`` of the board top (tunnels included)."""
    T_board_world = inverse(graph.T_world_board)
    out = set()
    for k, cell in enumerate(graph.cells):
        floor = transform_points(T_board_world, cell.vertices_m)[:, 2].min()
        if floor - graph.work_bounds_board[0, 2] <= max_floor_m:
            out.add(k)
    return frozenset(out)


def walk_points(
    graph: SpatialGraph,
    *,
    length_m: float,
    rng: np.random.Generator,
    height_m: float,
    draw: CableDraw | None = None,
) -> tuple[np.ndarray, tuple[int, ...]]:
    """A smoothed polyline of ``length_m`` along a random board-level walk, and the walk.

    Raises:
        GraphError: the graph has no board-level cell to walk through.
    """
    draw = draw or CableDraw()
    allowed = board_level_cells(graph, max_floor_m=draw.max_floor_m)
    starts = sorted(allowed - graph.tunnel_vertices)
    if not starts:
        raise GraphError("the graph has no board-level cell for a random cable to lie in")
    edge = [v for v in graph.neighbors(OUTSIDE) if v in allowed]
    if edge and rng.random() < draw.start_outside_probability:
        walk = [OUTSIDE, int(rng.choice(edge))]
    else:
        walk = [int(rng.choice(starts))]
    visited = set(walk)
    points = _smoothed(cable_through_walk(graph, walk, height_m=height_m), draw.smoothing_m)
    while _length(points) < length_m:
        options = [v for v in graph.neighbors(walk[-1]) if v in allowed and v not in visited]
        if not options:
            options = [
                v
                for v in graph.neighbors(walk[-1])
                if v in allowed and (len(walk) < 2 or v != walk[-2])
            ]
        if not options:
            break
        walk.append(int(rng.choice(options)))
        visited.add(walk[-1])
        points = _smoothed(cable_through_walk(graph, walk, height_m=height_m), draw.smoothing_m)
    return _cut(points, length_m), tuple(walk)


def random_cable(
    graph: SpatialGraph,
    simulator: CableSimulator,
    *,
    length_m: float,
    rng: np.random.Generator,
    draw: CableDraw | None = None,
) -> Cable:
    """A random cable of ``length_m`` dropped and settled in ``simulator`` (left there).

    Raises:
        SimulationError: no draw in ``draw.max_attempts`` settled into a cable that encodes.
    """
    draw = draw or CableDraw()
    height = float(simulator.cable.radius_m) + draw.drop_m
    last = ""
    for attempt in range(1, draw.max_attempts + 1):
        points, walk = walk_points(graph, length_m=length_m, rng=rng, height_m=height, draw=draw)
        if _length(points) < 0.95 * length_m:
            last = f"the walk ended after {_length(points):.3f} m"
            continue
        try:
            simulator.reset(points)
            settled = simulator.cable_points()
            config = encode(settled, graph)
        except (EncodingError, SimulationError) as exc:
            last = str(exc)
            continue
        return Cable(settled, config, simulator.length_m, walk, attempt)
    raise SimulationError(
        f"no random {length_m:.3f} m cable settled into an encodable cable in "
        f"{draw.max_attempts} draws; last reason: {last}"
    )


def settle_cable(
    points_m: np.ndarray, graph: SpatialGraph, simulator: CableSimulator, *, name: str = "file"
) -> Cable:
    """Drop the cable ``points_m`` in ``simulator``, settle it and encode it.

    Raises:
        EncodingError: the settled cable passes through a fixture.
    """
    simulator.reset(points_m)
    settled = simulator.cable_points()
    return Cable(settled, encode(settled, graph), simulator.length_m, name=name)


def goals_dir(scene: WorkCell) -> Path | None:
    """The scene's ``goals/`` folder, if it has one."""
    folder = scene.folder
    return folder / "goals" if folder is not None and (folder / "goals").is_dir() else None


def hand_made_goals(scene: WorkCell) -> tuple[tuple[str, np.ndarray], ...]:
    """``(name, points)`` of every ``goals/*.csv`` of the scene, sorted by name."""
    folder = goals_dir(scene)
    if folder is None:
        return ()
    return tuple((path.stem, read_cable(path)) for path in sorted(folder.glob("*.csv")))


def _length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _smoothed(points: np.ndarray, width_m: float) -> np.ndarray:
    """Resample at ``SPACING_M`` and smooth with a moving average (ends kept)."""
    if _length(points) <= SPACING_M:
        return points
    samples, _ = resample(points, SPACING_M)
    half = max(int(width_m / SPACING_M / 2), 0)
    if half == 0 or len(samples) < 3:
        return samples
    padded = np.vstack([np.repeat(samples[:1], half, 0), samples, np.repeat(samples[-1:], half, 0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    smooth = np.column_stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)])
    smooth[0], smooth[-1] = samples[0], samples[-1]
    return smooth


def _cut(points: np.ndarray, length_m: float) -> np.ndarray:
    """The first ``length_m`` of the polyline (all of it when shorter)."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= length_m:
        return points
    k = int(np.searchsorted(arc, length_m))
    f = (length_m - arc[k - 1]) / max(steps[k - 1], 1e-12)
    end = points[k - 1] + f * (points[k] - points[k - 1])
    return np.vstack([points[:k], end])
