"""Point location: which cell of a spatial graph holds each point.

Two interchangeable methods give identical answers; ``benchmarks/bench_encoding.py`` times them:

- ``grid``: a uniform voxel grid over the cells' bounding boxes lists candidate cells, then
  exact half-space containment decides (padded plane arrays, vectorised, in chunks);
- ``fcl``: python-fcl's dynamic AABB tree broad phase yields the candidates, then the same exact
  containment decides.

Where hulls overlap within tolerance the deepest cell wins. Points beyond the side walls of the
work volume are ``-1``; points above it count as in the cell beneath; points inside a fixture
deeper than ``penetration_m`` raise :class:`~polyroute.errors.EncodingError`.
"""

from __future__ import annotations

import itertools
from typing import Literal, Protocol

import numpy as np

from polyroute.decomposition.base import stack_halfspaces
from polyroute.errors import EncodingError
from polyroute.graph import SpatialGraph
from polyroute.tolerances import TOL, Tolerances
from polyroute.transforms import inverse, transform_points

_CHUNK = 8192
_LIFT_M = 1e-9


class CellLocator(Protocol):
    """Locates points in the cells of one graph."""

    def locate(self, points_m: np.ndarray, *, tol: Tolerances = TOL) -> np.ndarray:
        """Vertex (cell number or ``-1``) of each (N, 3) world point."""
        ...

    def cells_near(self, point_m: np.ndarray, *, radius_m: float) -> list[int]:
        """Cells whose half-space distance bound to ``point_m`` is at most ``radius_m``."""
        ...

    def fixture_near(self, point_m: np.ndarray, *, radius_m: float) -> str | None:
        """The fixture within ``radius_m`` of ``point_m`` (deepest first), if any."""
        ...

    def penetration(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Depth of each point inside its deepest fixture piece [m] and that piece's index."""
        ...


class _Base:
    def __init__(self, graph: SpatialGraph) -> None:
        from polyroute import halfspace_kernels

        self.kernels = halfspace_kernels
        #: per-caller constant arguments of the kernels, built once (see ``encoding``)
        self.derived: dict[object, object] = {}
        self.graph = graph
        self.lift_m = _LIFT_M
        self.planes, self.plane_counts = stack_halfspaces([c.equations for c in graph.cells])
        bounds = np.array([c.bounds_m for c in graph.cells])
        self.lo, self.hi = bounds[:, 0], bounds[:, 1]
        self.T_world_board = np.ascontiguousarray(graph.T_world_board, dtype=float)
        self.T_board_world = np.ascontiguousarray(inverse(graph.T_world_board))
        work = np.asarray(graph.work_bounds_board, dtype=float)
        self.work_lo, self.work_hi = work[0].copy(), work[1].copy()
        self.pieces = graph.fixture_pieces
        self.piece_lo = np.array([p.bounds_m[0] for _, p in self.pieces]).reshape(-1, 3)
        self.piece_hi = np.array([p.bounds_m[1] for _, p in self.pieces]).reshape(-1, 3)
        self.piece_planes, self.piece_counts = graph.piece_planes

    # candidates: (point index, cell index) pairs, implemented by each method
    def _candidates(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _deepest(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        """Best cell and its half-space value per point (``-1`` and inf where no candidate).

        The best cell has the smallest value; a tie goes to the smaller cell index.
        """
        points = np.ascontiguousarray(points, dtype=float)
        best = np.full(len(points), -1, dtype=np.int64)
        best_val = np.full(len(points), np.inf)
        p_idx, c_idx = self._candidates(points, pad)
        if len(p_idx):
            self.kernels.deepest_of_pairs(
                points,
                np.ascontiguousarray(p_idx, dtype=np.int64),
                np.ascontiguousarray(c_idx, dtype=np.int64),
                self.planes,
                self.plane_counts,
                best,
                best_val,
            )
        return best, best_val

    def _deepest_in_volume(
        self, points: np.ndarray, code: np.ndarray, pad: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_deepest` of the points whose ``code`` is ``IN_VOLUME`` (others: -1, inf)."""
        best = np.full(len(points), -1, dtype=np.int64)
        best_val = np.full(len(points), np.inf)
        inside = np.flatnonzero(code == self.kernels.IN_VOLUME)
        if len(inside):
            best[inside], best_val[inside] = self._deepest(points[inside], pad)
        return best, best_val

    def locate(self, points_m: np.ndarray, *, tol: Tolerances = TOL) -> np.ndarray:
        points = np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 3))
        out = np.empty(len(points), dtype=np.int64)
        for start in range(0, len(points), _CHUNK):
            out[start : start + _CHUNK] = self._locate_chunk(points[start : start + _CHUNK], tol)
        return out

    def _locate_chunk(self, points_world: np.ndarray, tol: Tolerances) -> np.ndarray:
        kernels = self.kernels
        n = len(points_world)
        pts = np.empty((n, 3))
        code = np.empty(n, dtype=np.int8)
        first_below = kernels.prepare_points(
            points_world,
            self.T_board_world,
            self.T_world_board,
            self.work_lo,
            self.work_hi,
            _LIFT_M,
            float(tol.penetration_m),
            pts,
            code,
        )
        if first_below >= 0:
            k = first_below
            depth_m = self.work_lo[2] - transform_points(self.T_board_world, points_world[k])[2]
            raise EncodingError(
                f"cable sample {k} at {np.round(points_world[k], 5).tolist()} m is "
                f"{depth_m * 1000:.1f} mm below the board top; a cable lies on or "
                f"above the board (tolerance {tol.penetration_m * 1000:.1f} mm)"
            )
        result, best_val = self._deepest_in_volume(pts, code, pad=tol.plane_m)
        missing = np.flatnonzero((code == kernels.IN_VOLUME) & ~(best_val <= tol.plane_m))
        if len(missing):
            result[missing] = self._resolve_missing(pts[missing], missing, points_world, tol)
        return result

    def _resolve_missing(
        self, pts: np.ndarray, index: np.ndarray, points_world: np.ndarray, tol: Tolerances
    ) -> np.ndarray:
        """Points in no cell: inside a fixture (error beyond tolerance) or in a sliver gap."""
        depth, fixture = self._penetration(pts)
        deep = depth > tol.penetration_m
        if np.any(deep):
            k = int(np.argmax(deep))
            raise EncodingError(
                f"the cable passes through fixture {fixture[k]!r}: sample {int(index[k])} at "
                f"{np.round(points_world[index[k]], 5).tolist()} m is {depth[k] * 1000:.1f} mm "
                f"inside it (perception tolerance {tol.penetration_m * 1000:.1f} mm)"
            )
        nearest, _ = self._deepest(pts, pad=float(tol.penetration_m) + 1e-6)
        no_cell = nearest < 0
        if np.any(no_cell):
            nearest[no_cell] = [self._nearest_any(p) for p in pts[no_cell]]
        return nearest

    def _penetration(self, pts: np.ndarray) -> tuple[np.ndarray, list[str]]:
        depth, piece = self.penetration(pts)
        names = [self.pieces[k][0] if k >= 0 else "" for k in piece.tolist()]
        return depth, names

    def penetration(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """How deep each (N, 3) world point lies inside a fixture piece [m], and which piece.

        Depth is the half-space distance to the piece's nearest face (0 outside every piece);
        the piece index is ``-1`` outside. Pieces are screened by their bounding boxes first.
        """
        pts = np.ascontiguousarray(np.asarray(points_m, dtype=float).reshape(-1, 3))
        depth = np.zeros(len(pts))
        piece = np.full(len(pts), -1, dtype=np.int64)
        if not len(self.pieces) or not len(pts):
            return depth, piece
        x, y = pts[:, 0:1], pts[:, 1:2]
        lo, hi = self.piece_lo, self.piece_hi
        in_box = (x >= lo[:, 0]) & (x <= hi[:, 0]) & (y >= lo[:, 1]) & (y <= hi[:, 1])
        p_idx, k_idx = np.nonzero(in_box)
        if not len(p_idx):
            return depth, piece
        best_value = np.full(len(pts), np.inf)
        self.kernels.deepest_of_pairs(
            pts,
            np.ascontiguousarray(p_idx),
            np.ascontiguousarray(k_idx),
            self.piece_planes,
            self.piece_counts,
            piece,
            best_value,
        )
        inside = best_value < 0
        depth[inside] = -best_value[inside]
        piece[~inside] = -1
        return depth, piece

    def _nearest_any(self, point: np.ndarray) -> int:
        vals = (np.einsum("chk,k->ch", self.planes[:, :, :3], point) + self.planes[:, :, 3]).max(1)
        return int(np.argmin(vals))

    def fixture_near(self, point_m: np.ndarray, *, radius_m: float) -> str | None:
        """Name of the fixture whose piece is deepest around ``point_m`` within ``radius_m``."""
        point = np.asarray(point_m, dtype=float).reshape(1, 3)
        best, best_val = None, radius_m
        for name, piece in self.pieces:
            value = float(piece.signed_distance_bound(point)[0])
            if value <= best_val:
                best, best_val = name, value
        return best

    def cells_near(self, point_m: np.ndarray, *, radius_m: float) -> list[int]:
        point = np.asarray(point_m, dtype=float).reshape(3)
        vals = (np.einsum("chk,k->ch", self.planes[:, :, :3], point) + self.planes[:, :, 3]).max(1)
        return [int(k) for k in np.flatnonzero(vals <= radius_m)]


class GridLocator(_Base):
    """A uniform voxel grid over the cells' bounds lists the candidate cells (``int32``).

    Exact containment then decides, vectorised over (point, candidate) pairs and planes.
    """

    def __init__(self, graph: SpatialGraph, *, voxels_per_cell: float = 32.0) -> None:
        super().__init__(graph)
        pad = self.table_pad_m = TOL.penetration_m + 1e-6
        self.grid_lo = self.lo.min(axis=0) - pad
        extent = self.hi.max(axis=0) + pad - self.grid_lo
        target = max(voxels_per_cell * len(self.lo), 1.0)
        size = float(np.cbrt(np.prod(extent) / target))
        self.dims = np.maximum(np.ceil(extent / size).astype(np.int64), 1)
        self.voxel_m = extent / self.dims
        buckets: list[list[int]] = [[] for _ in range(int(np.prod(self.dims)))]
        first = np.clip(((self.lo - pad - self.grid_lo) // self.voxel_m).astype(int), 0, None)
        last = np.minimum(
            ((self.hi + pad - self.grid_lo) // self.voxel_m).astype(int), self.dims - 1
        )
        for k in range(len(self.lo)):
            ix, iy, iz = (np.arange(first[k, a], last[k, a] + 1) for a in range(3))
            flat = (ix[:, None, None] * self.dims[1] + iy[None, :, None]) * self.dims[2] + iz[
                None, None, :
            ]
            for f in flat.ravel():
                buckets[int(f)].append(k)
        width = max(max((len(b) for b in buckets), default=1), 1)
        table = np.full((len(buckets), width), -1, dtype=np.int64)
        for f, bucket in enumerate(buckets):
            table[f, : len(bucket)] = bucket
        self.table = self._pruned(table)

    def _pruned(self, table: np.ndarray) -> np.ndarray:
        """``table`` without the candidates that cannot be the deepest anywhere in their voxel.

        Located points lie in the work volume, so each voxel box is clipped to the volume's
        world bounding box (the outer voxels extend to it: points beyond the grid fall into
        them). On a box a polytope's half-space value is at most its largest value at the
        corners (it is convex) and at least the largest over its planes of the plane's smallest
        corner value. A candidate whose lower bound exceeds another's upper bound (by more than
        rounding) is never the answer there; dropping it changes no result and spares most
        points all but one containment test.
        """
        per_axis = np.stack([self.work_lo, self.work_hi], axis=1)  # (3, 2): lo and hi per axis
        corners_board = np.array(list(itertools.product(*per_axis)))
        world = transform_points(self.T_world_board, corners_board)
        clip_lo, clip_hi = world.min(axis=0) - 1e-6, world.max(axis=0) + 1e-6
        index = np.indices(tuple(self.dims)).reshape(3, -1).T  # voxel order of the table
        box_lo = np.where(index == 0, -np.inf, self.grid_lo + index * self.voxel_m)
        box_hi = np.where(index == self.dims - 1, np.inf, self.grid_lo + (index + 1) * self.voxel_m)
        box_lo = np.clip(box_lo - 1e-9, clip_lo, clip_hi)
        box_hi = np.clip(box_hi + 1e-9, clip_lo, clip_hi)
        bits = np.array([[(c >> a) & 1 for a in range(3)] for c in range(8)], dtype=bool)
        corners = np.where(bits[None], box_hi[:, None], box_lo[:, None])  # (V, 8, 3)
        voxel, slot = np.nonzero(table >= 0)  # pairs, grouped by voxel
        cell = table[voxel, slot]
        upper = np.empty(len(cell))
        lower = np.empty(len(cell))
        for start in range(0, len(cell), 4096):
            part = slice(start, start + 4096)
            planes = self.planes[cell[part]]  # (P, H, 4)
            values = np.matmul(planes[..., :3], corners[voxel[part]].transpose(0, 2, 1))
            values += planes[..., 3:]  # (P, H, 8)
            upper[part] = values.max(axis=(1, 2))
            lower[part] = values.min(axis=2).max(axis=1)
        starts = np.flatnonzero(np.r_[True, voxel[1:] != voxel[:-1]]) if len(voxel) else voxel
        best_upper = np.repeat(
            np.minimum.reduceat(upper, starts) if len(starts) else upper,
            np.diff(np.r_[starts, len(voxel)]),
        )
        keep = lower <= best_upper + 1e-9
        voxel, cell = voxel[keep], cell[keep]
        rank = np.arange(len(voxel)) - np.searchsorted(voxel, voxel)  # position within the row
        pruned = np.full((len(table), int(rank.max(initial=0)) + 1), -1, dtype=np.int32)
        pruned[voxel, rank] = cell
        return pruned

    def _deepest_in_volume(
        self, points: np.ndarray, code: np.ndarray, pad: float
    ) -> tuple[np.ndarray, np.ndarray]:
        if pad > self.table_pad_m:
            return super()._deepest_in_volume(points, code, pad)
        best = np.empty(len(points), dtype=np.int64)
        best_val = np.empty(len(points))
        self.kernels.deepest_in_grid(
            points,
            code,
            self.grid_lo,
            self.voxel_m,
            self.dims,
            self.table,
            self.planes,
            self.plane_counts,
            best,
            best_val,
        )
        return best, best_val

    def _deepest(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        if pad > self.table_pad_m:  # wider than the table was built for: bounding boxes
            return super()._deepest(points, pad)
        points = np.ascontiguousarray(points, dtype=float)
        code = np.full(len(points), self.kernels.IN_VOLUME, dtype=np.int8)
        return self._deepest_in_volume(points, code, pad)

    def _candidates(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        hit = np.all(points[:, None, :] >= self.lo[None] - pad, axis=2) & np.all(
            points[:, None, :] <= self.hi[None] + pad, axis=2
        )
        return np.nonzero(hit)


class FclLocator(_Base):
    """python-fcl dynamic AABB tree broad phase, then exact containment."""

    def __init__(self, graph: SpatialGraph) -> None:
        super().__init__(graph)
        from polyroute.backends import import_fcl

        self._fcl = import_fcl()
        self._manager = self._fcl.DynamicAABBTreeCollisionManager()
        self._objects = []
        for lo, hi in zip(self.lo, self.hi, strict=True):
            box = self._fcl.Box(*np.maximum(hi - lo, 1e-9))
            self._objects.append(self._fcl.CollisionObject(box, self._fcl.Transform((lo + hi) / 2)))
        self._ids = {id(o): k for k, o in enumerate(self._objects)}
        self._manager.registerObjects(self._objects)
        self._manager.setup()

    def _candidates(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        fcl = self._fcl
        probe = fcl.CollisionObject(fcl.Sphere(max(pad, 1e-9)), fcl.Transform())
        cells_of_probe: list[int] = []

        def record(o1, o2, _data):  # noqa: ANN001, ANN202 - fcl callback signature
            k = self._ids.get(id(o1), self._ids.get(id(o2)))
            if k is not None:
                cells_of_probe.append(k)
            return False

        p_idx: list[int] = []
        c_idx: list[int] = []
        for i, point in enumerate(points):
            probe.setTranslation(point)
            cells_of_probe.clear()
            self._manager.collide(probe, None, record)
            p_idx.extend([i] * len(cells_of_probe))
            c_idx.extend(cells_of_probe)
        return np.array(p_idx, dtype=np.int64), np.array(c_idx, dtype=np.int64)


def locator_for(graph: SpatialGraph, method: Literal["grid", "fcl"] = "grid") -> CellLocator:
    """The locator of ``graph`` for ``method``, built once and kept on the graph."""
    key = f"locator:{method}"
    if key not in graph.derived:
        if method == "grid":
            graph.derived[key] = GridLocator(graph)
        elif method == "fcl":
            graph.derived[key] = FclLocator(graph)
        else:
            raise EncodingError(f"unknown location method {method!r}; valid: grid, fcl")
    return graph.derived[key]
