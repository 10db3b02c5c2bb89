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

from polyroute.decomposition import polytopes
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
from polyroute.sequences import OUTSIDE, JunctionTable
from polyroute.tolerances import TOL, Tolerances
from polyroute.transforms import inverse, transform_points

#: Room to the fixtures a representative point should have [m].
_ROOM_M = 0.005


@dataclass(frozen=True)
class KeepOut:
    """A disk of the board plane (a vertical cylinder) where no outside place may be put.

    Made from a robot's base (:meth:`around`): a top-down release too close to the base axis
    folds the arm, and a straight transfer line towards it leaves the IK branch (see
    ``docs/robot.md``). The manipulation stage knows no robot; this is what it is told.

    Attributes:
        centre_board_m: centre (x, y) in the board frame [m].
        radius_m: radius [m].
    """

    centre_board_m: tuple[float, float]
    radius_m: float

    @classmethod
    def around(cls, p_world_m: np.ndarray, radius_m: float, T_world_board: np.ndarray) -> KeepOut:
        """The disk of ``radius_m`` about the vertical line through ``p_world_m``."""
        p = transform_points(inverse(T_world_board), np.asarray(p_world_m, dtype=float)[None])[0]
        return cls((float(p[0]), float(p[1])), float(radius_m))

    def distance_m(self, p_board_m: np.ndarray) -> float:
        """Horizontal distance of a board-frame point from the centre [m]."""
        return float(np.hypot(p_board_m[0] - self.centre_board_m[0],
                              p_board_m[1] - self.centre_board_m[1]))  # fmt: skip

    def outside(self, points_board_m: np.ndarray) -> np.ndarray:
        """Whether each board-frame point of ``(N, 2+)`` lies on or out of the disk's rim."""
        p = np.asarray(points_board_m, dtype=float).reshape(-1, np.shape(points_board_m)[-1])
        c = np.asarray(self.centre_board_m)
        return np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) >= self.radius_m

    def free_along(
        self, p_board_m: np.ndarray, along: int, bounds: tuple[float, float]
    ) -> list[float]:
        """Values of coordinate ``along`` within ``bounds`` that put ``p_board_m`` outside the disk.

        ``p_board_m`` itself if it is outside, else the two points where the line through it
        along ``along`` leaves the disk, the one on ``p``'s side of the centre first; only those
        within ``bounds``. Empty: that stretch of the line lies in the disk.
        """
        if self.distance_m(p_board_m) >= self.radius_m:
            return [float(p_board_m[along])]
        c_along, c_across = self.centre_board_m[along], self.centre_board_m[1 - along]
        half = float(np.sqrt(max(self.radius_m**2 - (p_board_m[1 - along] - c_across) ** 2, 0.0)))
        side = 1.0 if p_board_m[along] >= c_along else -1.0
        ts = [c_along + side * half, c_along - side * half]
        return [t for t in ts if bounds[0] <= t <= bounds[1]]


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

    def outside_point(
        self, near_m: np.ndarray | None = None, *, keep_out: KeepOut | None = None
    ) -> np.ndarray:
        """A world point just outside the side wall of the work volume (nearest ``near_m``).

        The point is ``near_m`` projected onto the line 2% of the volume's size beyond its nearest
        side wall. With ``keep_out`` (a robot base's disk, see :class:`KeepOut`), a point inside
        the disk slides along that wall line out of it, away from the disk's centre (towards it
        only when the wall ends first); when the wall has no room outside the disk, the next
        nearest wall is tried; when none has, the wall line end farthest from the centre is
        taken. Without ``keep_out`` nothing moves.
        """
        lo, hi = self.work_bounds_board
        centre = (lo + hi) / 2
        p = centre if near_m is None else transform_points(inverse(self.T_world_board), near_m)
        p = np.array(p, dtype=float).reshape(3)
        p[2] = min(max(p[2], lo[2]), hi[2])
        gaps = np.array([p[0] - lo[0], hi[0] - p[0], p[1] - lo[1], hi[1] - p[1]])
        margin = 0.02 * float(max(hi[0] - lo[0], hi[1] - lo[1]))
        walls = [(0, lo[0] - margin), (0, hi[0] + margin), (1, lo[1] - margin), (1, hi[1] + margin)]
        order = np.argsort(gaps, kind="stable") if keep_out is not None else [np.argmin(gaps)]
        ends = []
        for side in order:
            axis, value = walls[side]
            q = _with(p, axis, value)
            if keep_out is None:
                return transform_points(self.T_world_board, q[None])[0]
            along = 1 - axis
            free = keep_out.free_along(q, along, (lo[along], hi[along]))
            if free:
                return transform_points(self.T_world_board, _with(q, along, free[0])[None])[0]
            ends += [_with(q, along, lo[along]), _with(q, along, hi[along])]
        far = max(ends, key=keep_out.distance_m)  # type: ignore[union-attr]  # keep_out is set
        return transform_points(self.T_world_board, far[None])[0]

    def representative_point(self, vertex: int, *, height_m: float = 0.0) -> np.ndarray:
        """A world point to place a cable in ``vertex``.

        A point of the cell's free part, ``height_m`` above the floor under it (at most half
        the free height there), near the cell's centre; a point beside the board for ``-1``.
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
        """A point of the cell's free part at ``height_m`` above the floor under it.

        On a vertical line through the cell, the free part is the cell's extent on the line
        minus the fixture pieces' extents; the point lies ``height_m`` (at most half the gap)
        above the bottom of the lowest free gap. The line through the centroid is taken when
        the point there has ``_ROOM_M`` to the fixtures; else, of lines through the cell's
        footprint (seeded per cell), the one whose point has the most room up to ``_ROOM_M``,
        then the nearest to the centroid. Any convex cell: sloped floors and ceilings,
        fixture material inside (``corners``) or under it (a slab top).
        """
        cell = self.cells[vertex]
        in_board = cell.transformed(inverse(self.T_world_board))
        centre = in_board.centroid_m[:2]
        first = self._column_points(in_board.equations, centre[None], height_m)
        if np.isfinite(first[0, 2]):
            world = transform_points(self.T_world_board, first)
            if self.fixture_distance_m(world)[0] >= _ROOM_M:
                return world[0]
        lo, hi = in_board.bounds_m
        rng = np.random.default_rng(vertex + 1)  # deterministic per cell
        xy = np.vstack([centre, rng.uniform(lo[:2], hi[:2], size=(255, 2))])
        points = self._column_points(in_board.equations, xy, height_m)
        points = points[np.isfinite(points[:, 2])]
        if not len(points):
            return cell.centroid_m.copy()
        world = transform_points(self.T_world_board, points)
        room = np.minimum(self.fixture_distance_m(world), _ROOM_M)
        offset = np.linalg.norm(points[:, :2] - centre, axis=1)
        return world[int(np.lexsort((offset, -room))[0])]

    def _column_points(self, equations: np.ndarray, xy: np.ndarray, height_m: float) -> np.ndarray:
        """(M, 3) board points ``height_m`` above the lowest free gap on each line (z NaN: none).

        ``equations`` are the cell's half-spaces in the board frame.
        """
        z_lo, z_hi = polytopes.vertical_extent(equations, xy)
        planes, _ = self.piece_planes
        if len(planes):
            R, t = self.T_world_board[:3, :3], self.T_world_board[:3, 3]
            board = np.concatenate([planes[:, :, :3] @ R, planes[:, :, :3] @ t[:, None]], axis=2)
            board[:, :, 3] += planes[:, :, 3]
            p_lo, p_hi = polytopes.vertical_extent(board, xy)
        else:
            p_lo = p_hi = np.zeros((0, len(xy)))
        out = np.column_stack([xy, np.full(len(xy), np.nan)])
        meets = (p_lo <= p_hi) & (p_hi > z_lo) & (p_lo < z_hi)  # (P, M) pieces on each line
        for m in np.flatnonzero(z_hi - z_lo > 1e-7):
            gap_lo, gap_hi = z_lo[m], z_hi[m]
            on_line = np.flatnonzero(meets[:, m])
            for a, b in sorted(zip(p_lo[on_line, m], p_hi[on_line, m], strict=True)):
                if b <= gap_lo or a > b:
                    continue
                if a - gap_lo > 1e-7:
                    gap_hi = min(gap_hi, a)
                    break
                gap_lo = max(gap_lo, b)
            if gap_hi - gap_lo > 1e-7:
                out[m, 2] = gap_lo + (min(height_m, (gap_hi - gap_lo) / 2) if height_m > 0 else 0)
        return out

    @property
    def junctions(self) -> JunctionTable:
        """Sets of three or more free cells round a common free point (found once).

        Slack reduction removes loops and detours within one junction; see
        :func:`polyroute.junctions.junction_table`.
        """
        if "junctions" not in self.derived:
            from polyroute.junctions import junction_table

            self.derived["junctions"] = junction_table(self)
        return self.derived["junctions"]  # type: ignore[return-value]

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
    every_piece = blockers([piece for _, piece in pieces])
    cut_by = every_piece if hold_fixtures else []
    graph = nx.Graph()
    graph.add_nodes_from([OUTSIDE, *range(len(cells))])
    portals: dict[tuple[int, int], Portal] = {}
    for a, b in candidate_pairs(cells, max(tol.plane_m, tol.portal_gap_m)):
        portal = shared_face(a, b, faces[a], faces[b], tol, cut_by, every_piece)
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


def _with(p: np.ndarray, axis: int, value: float) -> np.ndarray:
    q = p.copy()
    q[axis] = value
    return q
