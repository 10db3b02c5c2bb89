"""The spatial graph: cells as vertices, ``-1`` for the outside, edges where cells share a face.

Adjacency is read from the geometry alone, so it serves every decomposition backend: two cells
are joined when they have opposite, coincident facet planes whose face polygons overlap with
positive area (the portal). A cell with a face on a side wall of the work volume is joined to
``-1``. The top of the work volume is not the outside: a lifted cable counts as in the cell
beneath it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from polyroute.decomposition.base import ConvexCell, Decomposition, stack_halfspaces
from polyroute.errors import GraphError
from polyroute.portals import (
    Portal,
    blockers,
    candidate_pairs,
    cell_faces,
    outside_portals,
    shared_face,
)
from polyroute.scene import WorkCell
from polyroute.sequences import OUTSIDE
from polyroute.tolerances import TOL, Tolerances
from polyroute.transforms import inverse, transform_points

#: Room to the fixtures a representative point should have [m].
_ROOM_M = 0.005


@dataclass(frozen=True, eq=False)
class SpatialGraph:
    """Vertices ``-1 .. n-1`` (cells in decomposition order), edges with portals.

    Attributes:
        cells: the convex cells, cell ``k`` is vertex ``k``.
        graph: networkx graph on the vertices; edge data ``area_m2`` and ``centre_m``.
        portals: the portal of every edge, keyed ``(min(u, v), max(u, v))``.
        tunnel_vertices: cells a gripper coming from above cannot reach.
        fixture_pieces: the convex fixture pieces ``(fixture name, piece)``, world frame.
        T_world_board: pose of the board frame.
        work_bounds_board: (2, 3) work volume in the board frame [m].
        cells_hold_fixtures: cells may hold fixture material (the ``corners`` backend puts
            fixtures at cell corners), so encoding checks cable samples against the fixtures
            themselves.
        derived: lazily built helpers for this graph (cell locators); not part of its value.
    """

    cells: tuple[ConvexCell, ...]
    graph: nx.Graph
    portals: dict[tuple[int, int], Portal]
    tunnel_vertices: frozenset[int]
    fixture_pieces: tuple[tuple[str, ConvexCell], ...] = ()
    T_world_board: np.ndarray = field(default_factory=lambda: np.eye(4))
    work_bounds_board: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    cells_hold_fixtures: bool = False
    derived: dict[str, object] = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_cells(self) -> int:
        """Number of cells (vertices other than ``-1``)."""
        return len(self.cells)

    @property
    def vertices(self) -> tuple[int, ...]:
        """All vertex numbers, ``-1`` first."""
        return (OUTSIDE, *range(len(self.cells)))

    def has_vertex(self, vertex: int) -> bool:
        """``vertex`` is ``-1`` or a cell number."""
        return OUTSIDE <= int(vertex) < len(self.cells)

    def check_vertex(self, vertex: int) -> None:
        """Raise :class:`GraphError` unless ``vertex`` is in the graph."""
        if not self.has_vertex(vertex):
            raise GraphError(
                f"vertex {vertex} is not in the graph; valid vertices are -1 (outside) and "
                f"0..{len(self.cells) - 1}"
            )

    def has_edge(self, u: int, v: int) -> bool:
        """``u`` and ``v`` share a face."""
        return self.graph.has_edge(u, v)

    def neighbors(self, vertex: int) -> tuple[int, ...]:
        """Sorted neighbours of ``vertex``."""
        self.check_vertex(vertex)
        return tuple(sorted(self.graph.neighbors(vertex)))

    def is_tunnel(self, vertex: int) -> bool:
        """``vertex`` is a tunnel cell."""
        return vertex in self.tunnel_vertices

    @property
    def graspable_mask(self) -> np.ndarray:
        """(n + 1,) booleans indexed by ``vertex + 1``: the cell is reachable from above."""
        if "graspable_mask" not in self.derived:
            mask = np.ones(len(self.cells) + 1, dtype=bool)
            mask[0] = False  # the outside is off the board
            for v in self.tunnel_vertices:
                mask[v + 1] = False
            self.derived["graspable_mask"] = mask
        return self.derived["graspable_mask"]  # type: ignore[return-value]

    def portal(self, u: int, v: int) -> Portal:
        """The portal between adjacent ``u`` and ``v``."""
        key = (min(u, v), max(u, v))
        if key not in self.portals:
            raise GraphError(f"vertices {u} and {v} are not adjacent; no portal between them")
        return self.portals[key]

    def is_walk(self, sequence: Sequence[int]) -> bool:
        """Every two consecutive vertices of ``sequence`` are adjacent."""
        return all(self.has_edge(a, b) for a, b in zip(sequence, sequence[1:], strict=False))

    def outside_point(self, near_m: np.ndarray | None = None) -> np.ndarray:
        """A world point just outside the side wall of the work volume (nearest ``near_m``)."""
        lo, hi = self.work_bounds_board
        centre = (lo + hi) / 2
        p = centre if near_m is None else transform_points(inverse(self.T_world_board), near_m)
        p = np.array(p, dtype=float).reshape(3)
        gaps = np.array([p[0] - lo[0], hi[0] - p[0], p[1] - lo[1], hi[1] - p[1]])
        side = int(np.argmin(gaps))
        margin = 0.02 * float(max(hi[0] - lo[0], hi[1] - lo[1]))
        axis, value = [
            (0, lo[0] - margin),
            (0, hi[0] + margin),
            (1, lo[1] - margin),
            (1, hi[1] + margin),
        ][side]
        p[axis] = value
        p[2] = min(max(p[2], lo[2]), hi[2])
        return transform_points(self.T_world_board, p[None])[0]

    def representative_point(self, vertex: int, *, height_m: float = 0.0) -> np.ndarray:
        """A world point to place a cable in ``vertex``.

        The cell's centre at ``height_m`` above its floor (at most mid-height), or a point
        beside the board for ``-1``.
        """
        self.check_vertex(vertex)
        if vertex == OUTSIDE:
            return self.outside_point()
        cache = self.derived.setdefault("representative_points", {})
        key = (int(vertex), float(height_m))
        if key not in cache:
            cache[key] = self._representative_point(int(vertex), float(height_m))
        return cache[key].copy()

    def _representative_point(self, vertex: int, height_m: float) -> np.ndarray:
        """The cell's centre over its floor, or else its free point with the most room.

        Cells of ``corners`` hold fixture wedges at their corners, and a cell with a sloped
        floor has no floor at its centre's height: there the centre may not be free.
        """
        cell = self.cells[vertex]
        T_board_world = inverse(self.T_world_board)
        board_pts = transform_points(T_board_world, cell.vertices_m)
        centre = transform_points(T_board_world, cell.centroid_m[None])[0]
        z_lo, z_hi = board_pts[:, 2].min(), board_pts[:, 2].max()
        lift = min(height_m, (z_hi - z_lo) / 2) if height_m > 0 else 0.0
        centre[2] = z_lo + lift
        point = transform_points(self.T_world_board, centre[None])[0]
        if (
            self.fixture_distance_m(point[None])[0] >= _ROOM_M
            and cell.contains(point[None], tol_m=1e-9)[0]
        ):
            return point
        rng = np.random.default_rng(vertex + 1)  # deterministic per cell
        lo, hi = board_pts.min(axis=0), board_pts.max(axis=0)
        candidates_board = rng.uniform(lo, hi, size=(2048, 3))
        candidates = transform_points(self.T_world_board, candidates_board)
        inside = cell.signed_distance_bound(candidates) <= -1e-6
        if not inside.any():
            return point
        candidates, candidates_board = candidates[inside], candidates_board[inside]
        # the lowest free points of the cell first (a cable lies on its floor), then most room
        floor = candidates_board[:, 2] - self._floor_below(candidates_board)
        room = self.fixture_distance_m(candidates)
        score = np.minimum(room, _ROOM_M) - 0.1 * np.abs(floor - lift)
        best = candidates_board[int(np.argmax(score))].copy()
        return transform_points(self.T_world_board, best[None])[0]

    @property
    def piece_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """Half-spaces of every fixture piece, padded, and their counts (built once).

        See :func:`~polyroute.decomposition.base.stack_halfspaces`.
        """
        if "piece_planes" not in self.derived:
            equations = [piece.equations for _, piece in self.fixture_pieces]
            self.derived["piece_planes"] = stack_halfspaces(equations)
        return self.derived["piece_planes"]  # type: ignore[return-value]

    def fixture_distance_m(self, points_m: np.ndarray) -> np.ndarray:
        """Lower bound of each (N, 3) world point's distance to the fixtures [m].

        The largest half-space value of the nearest piece: negative inside a piece, ``inf``
        with no pieces.
        """
        planes, _ = self.piece_planes
        points = np.asarray(points_m, dtype=float).reshape(-1, 3)
        if not len(planes):
            return np.full(len(points), np.inf)
        values = (planes[:, :, :3] @ points.T + planes[:, :, 3:]).max(axis=1)
        return values.min(axis=0)

    def _floor_below(self, points_board: np.ndarray) -> np.ndarray:
        """Height of the support below each board-frame point: the board or a fixture top [m]."""
        floor = np.zeros(len(points_board))
        T_board_world = inverse(self.T_world_board)
        for _, piece in self.fixture_pieces:
            top = transform_points(T_board_world, piece.vertices_m)
            lo, hi = top.min(axis=0), top.max(axis=0)
            over = (
                (points_board[:, 0] >= lo[0])
                & (points_board[:, 0] <= hi[0])
                & (points_board[:, 1] >= lo[1])
                & (points_board[:, 1] <= hi[1])
                & (points_board[:, 2] >= hi[2])
            )
            floor[over] = np.maximum(floor[over], hi[2])
        return floor


def build_graph(
    decomposition: Decomposition | Sequence[ConvexCell],
    scene: WorkCell,
    *,
    tol: Tolerances = TOL,
) -> SpatialGraph:
    """Build the spatial graph of a decomposition of ``scene``.

    Raises:
        GraphError: there are no cells.
    """
    if isinstance(decomposition, Decomposition):
        cells, pieces = decomposition.cells, decomposition.fixture_pieces
        hold_fixtures = bool(decomposition.report.get("cells_hold_fixtures", False))
    else:
        cells, pieces, hold_fixtures = tuple(decomposition), (), False
    if not cells:
        raise GraphError("cannot build a spatial graph from zero cells")
    faces = [cell_faces(cell, tol.plane_m) for cell in cells]
    # where cells hold fixture material, portals are cut to free space
    cut_by = blockers([piece for _, piece in pieces]) if hold_fixtures else []
    graph = nx.Graph()
    graph.add_nodes_from([OUTSIDE, *range(len(cells))])
    portals: dict[tuple[int, int], Portal] = {}
    for a, b in candidate_pairs(cells, tol.plane_m):
        portal = shared_face(a, b, faces[a], faces[b], tol, cut_by)
        if portal is not None:
            portals[(a, b)] = portal
    for k, portal in outside_portals(faces, scene, tol, cut_by).items():
        portals[(OUTSIDE, k)] = portal
    for (u, v), portal in sorted(portals.items()):
        graph.add_edge(u, v, area_m2=portal.area_m2, centre_m=portal.centre_m)
    tunnels = frozenset(k for k, cell in enumerate(cells) if cell.is_tunnel)
    return SpatialGraph(
        cells=tuple(cells),
        graph=graph,
        portals=portals,
        tunnel_vertices=tunnels,
        fixture_pieces=tuple(pieces),
        T_world_board=np.array(scene.T_world_board, dtype=float),
        work_bounds_board=scene.work_bounds_board,
        cells_hold_fixtures=hold_fixtures,
    )
