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

from typing import Literal, Protocol

import numpy as np

from polyroute.errors import EncodingError
from polyroute.graph import SpatialGraph
from polyroute.sequences import OUTSIDE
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


def _pad_planes(graph: SpatialGraph) -> np.ndarray:
    """(C, Hmax, 4) plane array; missing planes are ``0 . p - 1 <= 0`` (always satisfied)."""
    h_max = max(len(c.equations) for c in graph.cells)
    planes = np.zeros((len(graph.cells), h_max, 4))
    planes[:, :, 3] = -1.0
    for k, cell in enumerate(graph.cells):
        planes[k, : len(cell.equations)] = cell.equations
    return planes


class _Base:
    def __init__(self, graph: SpatialGraph) -> None:
        self.graph = graph
        self.planes = _pad_planes(graph)
        bounds = np.array([c.bounds_m for c in graph.cells])
        self.lo, self.hi = bounds[:, 0], bounds[:, 1]
        self.T_board_world = inverse(graph.T_world_board)
        self.pieces = graph.fixture_pieces
        self.piece_lo = np.array([p.bounds_m[0] for _, p in self.pieces]).reshape(-1, 3)
        self.piece_hi = np.array([p.bounds_m[1] for _, p in self.pieces]).reshape(-1, 3)

    # candidates: (point index, cell index) pairs, implemented by each method
    def _candidates(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _values(self, p_idx: np.ndarray, c_idx: np.ndarray, points: np.ndarray) -> np.ndarray:
        planes = self.planes[c_idx]
        vals = np.einsum("phk,pk->ph", planes[:, :, :3], points[p_idx]) + planes[:, :, 3]
        return vals.max(axis=1)

    def _deepest(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        """Best cell and its half-space value per point (inf where no candidate)."""
        best = np.full(len(points), -1, dtype=np.int64)
        best_val = np.full(len(points), np.inf)
        p_idx, c_idx = self._candidates(points, pad)
        if len(p_idx):
            vals = self._values(p_idx, c_idx, points)
            order = np.lexsort((c_idx, vals, p_idx))  # per point: smallest value, then cell
            p_sorted = p_idx[order]
            first = np.concatenate([[True], p_sorted[1:] != p_sorted[:-1]])
            chosen = order[first]
            best[p_idx[chosen]] = c_idx[chosen]
            best_val[p_idx[chosen]] = vals[chosen]
        return best, best_val

    def locate(self, points_m: np.ndarray, *, tol: Tolerances = TOL) -> np.ndarray:
        points = np.asarray(points_m, dtype=float).reshape(-1, 3)
        out = np.empty(len(points), dtype=np.int64)
        for start in range(0, len(points), _CHUNK):
            out[start : start + _CHUNK] = self._locate_chunk(points[start : start + _CHUNK], tol)
        return out

    def _locate_chunk(self, points_world: np.ndarray, tol: Tolerances) -> np.ndarray:
        lo, hi = self.graph.work_bounds_board
        board = transform_points(self.T_board_world, points_world)
        outside = (
            (board[:, 0] < lo[0])
            | (board[:, 0] > hi[0])
            | (board[:, 1] < lo[1])
            | (board[:, 1] > hi[1])
        )
        below = (~outside) & (board[:, 2] < lo[2])
        if np.any(below & (board[:, 2] < lo[2] - tol.penetration_m)):
            k = int(np.argmax(below & (board[:, 2] < lo[2] - tol.penetration_m)))
            raise EncodingError(
                f"cable sample {k} at {np.round(points_world[k], 5).tolist()} m is "
                f"{(lo[2] - board[k, 2]) * 1000:.1f} mm below the board top; a cable lies on or "
                f"above the board (tolerance {tol.penetration_m * 1000:.1f} mm)"
            )
        clamped = board.copy()
        clamped[:, 2] = np.clip(clamped[:, 2], lo[2] + _LIFT_M, hi[2] - _LIFT_M)
        inside_idx = np.flatnonzero(~outside)
        result = np.full(len(points_world), OUTSIDE, dtype=np.int64)
        if not len(inside_idx):
            return result
        pts = transform_points(self.graph.T_world_board, clamped[inside_idx])
        best, best_val = self._deepest(pts, pad=tol.plane_m)
        ok = best_val <= tol.plane_m
        result[inside_idx[ok]] = best[ok]
        missing = np.flatnonzero(~ok)
        if len(missing):
            result[inside_idx[missing]] = self._resolve_missing(
                pts[missing], inside_idx[missing], points_world, tol
            )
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
        depth = np.zeros(len(pts))
        names = [""] * len(pts)
        for k, (name, piece) in enumerate(self.pieces):
            inside = np.all((pts >= self.piece_lo[k]) & (pts <= self.piece_hi[k]), axis=1)
            if not inside.any():
                continue
            d = -piece.signed_distance_bound(pts[inside])
            idx = np.flatnonzero(inside)
            better = d > depth[idx]
            depth[idx[better]] = d[better]
            for i in idx[better]:
                names[i] = name
        return depth, names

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
    """A uniform voxel grid over the cells' bounds lists the candidate cells.

    Exact containment then decides, vectorised over (point, candidate) pairs and planes.
    """

    def __init__(self, graph: SpatialGraph, *, voxels_per_cell: float = 32.0) -> None:
        super().__init__(graph)
        pad = TOL.penetration_m + 1e-6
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
        self.table = np.full((len(buckets), width), -1, dtype=np.int64)
        for f, bucket in enumerate(buckets):
            self.table[f, : len(bucket)] = bucket

    def _deepest(self, points: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
        if pad > TOL.penetration_m + 1e-6:
            return super()._deepest(points, pad)
        cell = np.clip(((points - self.grid_lo) // self.voxel_m).astype(np.int64), 0, self.dims - 1)
        flat = (cell[:, 0] * self.dims[1] + cell[:, 1]) * self.dims[2] + cell[:, 2]
        candidates = self.table[flat]  # (N, K), -1 padded, row-major keeps points grouped
        p_idx, k_idx = np.nonzero(candidates >= 0)
        c_idx = candidates[p_idx, k_idx]
        planes = self.planes[c_idx]
        vals = (np.matmul(planes[:, :, :3], points[p_idx, :, None])[:, :, 0] + planes[:, :, 3]).max(
            axis=1
        )
        best = np.full(len(points), -1, dtype=np.int64)
        best_val = np.full(len(points), np.inf)
        if not len(p_idx):
            return best, best_val
        starts = np.flatnonzero(np.concatenate([[True], p_idx[1:] != p_idx[:-1]]))
        group_min = np.minimum.reduceat(vals, starts)
        owners = p_idx[starts]
        is_min = vals == np.repeat(group_min, np.diff(np.append(starts, len(vals))))
        hit = np.flatnonzero(is_min)
        first = hit[np.concatenate([[True], p_idx[hit][1:] != p_idx[hit][:-1]])]
        best[owners] = c_idx[first]
        best_val[owners] = group_min
        return best, best_val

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
