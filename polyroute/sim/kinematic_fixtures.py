"""The fixture pieces as the kinematic kernels take them: board-frame arrays, inflated.

See :mod:`polyroute.sim.kinematic_kernels` for the layout: ``planes`` (inflated half-spaces with
their outer-face flags, within the inflated bounds), ``boxes``, a uniform grid ``index, grid``
finding the pieces near a point, and the shapes ``foot`` (footprints) and ``info`` (kind, top,
mid height, footprint centre) the settle needs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from polyroute.decomposition.base import ConvexCell
from polyroute.sim.kinematic_records import KinematicOptions
from polyroute.transforms import transform_points


def fixture_arrays(
    pieces: Sequence[ConvexCell], T_board_world: np.ndarray, radius: float, o: KinematicOptions
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, np.ndarray]]:
    """The kernels' geometry ``(planes, boxes, index, grid)`` and shapes ``(foot, info)``.

    Board frame; see :mod:`polyroute.sim.kinematic_kernels`.
    """
    from scipy.spatial import ConvexHull

    from polyroute.sim.kinematic_kernels import DECK, LOW, TALL

    rows, feet, info, boxes = [], [], [], []
    R, t = T_board_world[:3, :3], T_board_world[:3, 3]
    corners = [transform_points(T_board_world, piece.vertices_m) for piece in pieces]
    raw = [
        np.column_stack(
            [p.equations[:, :3] @ R.T, p.equations[:, 3] - p.equations[:, :3] @ R.T @ t]
        )
        for p in pieces
    ]  # n_board = R_board_world n_world
    for i, (vertices, faces) in enumerate(zip(corners, raw, strict=True)):
        equations = _with_bounds(faces, vertices)
        normals, offsets = equations[:, :3], equations[:, 3]
        z_min, z_max = float(vertices[:, 2].min()), float(vertices[:, 2].max())
        standing = z_min <= o.standing_m
        keep = ~(standing & (normals[:, 2] < -0.99))  # the board is under a standing piece
        outer = _outer_faces(i, vertices, equations, raw)
        rows.append(np.column_stack([normals[keep], offsets[keep] - radius, outer[keep]]))
        hull = ConvexHull(vertices[:, :2])
        feet.append(hull.equations)
        kind = (TALL if z_max - z_min > o.tall_m else LOW) if standing else DECK
        cx, cy = vertices[hull.vertices, :2].mean(axis=0)
        info.append((kind, z_max, 0.5 * (z_min + z_max), cx, cy))
        boxes.append(np.concatenate([vertices.min(axis=0) - radius, vertices.max(axis=0) + radius]))
    planes = _padded(rows, [0.0, 0.0, 0.0, -1.0, 0.0])
    foot = _padded(feet, [0.0, 0.0, -1.0])
    box_array = np.array(boxes, dtype=float).reshape(-1, 6)
    index, grid = _grid(box_array, o.grid_cell_m)
    info_array = np.array(info, dtype=float).reshape(-1, 5)
    geometry = tuple(np.ascontiguousarray(a) for a in (planes, box_array, index, grid))
    return geometry, (np.ascontiguousarray(foot), np.ascontiguousarray(info_array))


def _with_bounds(equations: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The ``(H, 4)`` half-spaces of a piece and those of its bounding box it lacks.

    The piece is unchanged, but inflated by the radius the box faces cut off the far-reaching
    corners of the inflated planes (a corner of a square turned 45 degrees reaches a radius
    times 1.41 out): the inflated piece is the inflated planes within the inflated bounds
    ``boxes``, every kernel's depth agrees with the box test before it.
    """
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    bounds = np.vstack([np.column_stack([np.eye(3), -hi]), np.column_stack([-np.eye(3), lo])])
    new = [b for b in bounds if not np.any(equations[:, :3] @ b[:3] > 1.0 - 1e-9)]
    return np.vstack([equations, *new]) if new else equations


def _outer_faces(
    k: int, vertices: np.ndarray, equations: np.ndarray, pieces: list[np.ndarray]
) -> np.ndarray:
    """1.0 for each face of piece ``k`` on the fixture's surface, 0.0 for one others cover.

    A face is covered when points just outside it (its centre and its corners pulled a fifth of
    the way to the centre) all lie in other pieces: the next piece of a fixture cut in convex
    parts. Board frame; ``pieces`` are every piece's ``(H, 4)`` half-spaces.
    """
    out = np.ones(len(equations))
    others = [e for j, e in enumerate(pieces) if j != k]
    if not others:
        return out
    for h, (normal, offset) in enumerate(zip(equations[:, :3], equations[:, 3], strict=True)):
        face = vertices[np.abs(vertices @ normal + offset) < 1e-6]
        if not len(face):
            continue
        centre = face.mean(axis=0)
        probes = np.vstack([centre, face + 0.2 * (centre - face)]) + 1e-5 * normal
        covered = np.zeros(len(probes), dtype=bool)
        for e in others:
            covered |= (probes @ e[:, :3].T + e[:, 3]).max(axis=1) <= 1e-9
        out[h] = 0.0 if covered.all() else 1.0
    return out


def _padded(rows: list[np.ndarray], pad: list[float]) -> np.ndarray:
    """(count, most rows, width) array of ``rows``, short ones padded with the row ``pad``."""
    out = np.tile(
        np.array(pad, dtype=float), (len(rows), max((len(r) for r in rows), default=1), 1)
    )
    for i, row in enumerate(rows):
        out[i, : len(row)] = row
    return out


def _grid(boxes: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """``index`` (cell starts, then the pieces over each cell), ``(x0, y0, 1 / cell, nx, ny)``."""
    if not len(boxes):
        return np.array([2, 2], dtype=np.int64), np.array([0.0, 0.0, 1.0 / cell_m, 1.0, 1.0])
    lo, hi = boxes[:, :2].min(axis=0), boxes[:, 3:5].max(axis=0)
    nx, ny = (np.floor((hi - lo) / cell_m).astype(int) + 1).tolist()
    cells: list[list[int]] = [[] for _ in range(nx * ny)]
    for k, box in enumerate(boxes):
        ix0, iy0 = ((box[:2] - lo) // cell_m).astype(int)
        ix1, iy1 = ((box[3:5] - lo) // cell_m).astype(int)
        for iy in range(iy0, min(iy1, ny - 1) + 1):
            for ix in range(ix0, min(ix1, nx - 1) + 1):
                cells[iy * nx + ix].append(k)
    starts = len(cells) + 1 + np.cumsum([0] + [len(c) for c in cells])
    index = np.concatenate([starts, [k for c in cells for k in c]]).astype(np.int64)
    return index, np.array([lo[0], lo[1], 1.0 / cell_m, nx, ny], dtype=float)
