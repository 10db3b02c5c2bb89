"""Half-space kernels compiled with numba: point location in convex cells, fixture clearance.

The encoding of a 500-point cable and the first manipulation step are in the closed loop of
:func:`polyroute.next_action`; in numpy both gather an (pairs, planes, 4) array per call (a few
MB for a few hundred points) and spend most of their time in per-call overhead. These loops touch
each plane once, stop a cell as soon as it cannot win, and need no temporaries.

A convex polytope is the rows ``[a, b, c, d]`` of its half-spaces ``a x + b y + c z + d <= 0``
with unit normals; the largest row value at a point is the polytope's *half-space value* there
(negative inside, a lower bound of the distance outside). Planes arrays are ``(C, Hmax, 4)`` and
``counts[k]`` says how many rows of polytope ``k`` are real (the rest are padding, never read).

This module imports numba, so :mod:`polyroute.locate` and :mod:`polyroute.manipulation` import it
only when a locator, a resampling or a clearance is first needed (so does
:func:`polyroute.encoding.resample`). Every kernel but :func:`_locate_rows` (compiled with its
caller) has one explicit signature, and all have ``cache=True``: they compile on a machine's
first import (20-30 s here, announced on the ``polyroute`` logger), later processes load the
machine code from ``__pycache__``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from polyroute.progress import announce_kernel_compile

announce_kernel_compile(__file__, "geometry")

#: :func:`prepare_points` codes: in the work volume, beside it (outside), below the board.
IN_VOLUME, BESIDE, BELOW = 0, 1, 2

_F2 = "float64[:, ::1]"
_F3 = "float64[:, :, ::1]"
_F1 = "float64[::1]"
_I1 = "int64[::1]"
_VALUE_SIGNATURE = f"float64({_F3}, {_I1}, int64, float64, float64, float64, float64)"
_TO_VOLUME_SIGNATURE = (
    f"Tuple((int64, float64, float64, float64))(float64, float64, float64, {_F2}, {_F2}, "
    f"{_F1}, {_F1}, float64, float64)"
)
_PREPARE_SIGNATURE = f"int64({_F2}, {_F2}, {_F2}, {_F1}, {_F1}, float64, float64, {_F2}, int8[::1])"
_GRID_BEST_SIGNATURE = (
    f"Tuple((int64, float64))(float64, float64, float64, {_F1}, {_F1}, {_I1}, int32[:, ::1], "
    f"{_F3}, {_I1})"
)
_GRID_SIGNATURE = (
    f"void({_F2}, int8[::1], {_F1}, {_F1}, {_I1}, int32[:, ::1], {_F3}, {_I1}, {_I1}, {_F1})"
)
_RESAMPLE_SIGNATURE = f"Tuple(({_F2}, {_F1}, int64))({_F2}, float64, int64)"
_ADJACENT_SIGNATURE = f"boolean(int64, int64, {_I1}, {_I1})"
_GRID_ARGS = f"{_F1}, {_F1}, {_I1}, int32[:, ::1], {_F3}, {_I1}"
_ENCODE_SIGNATURE = (
    f"Tuple(({_F2}, {_F1}, {_I1}, {_I1}, int64))({_F2}, float64, int64, {_F2}, "
    f"{_F2}, {_F1}, {_F1}, {_F1}, {_I1}, {_GRID_ARGS}, boolean[:, ::1], {_I1}, {_I1}, boolean)"
)
_RUNS_SIGNATURE = f"{_I1}({_I1})"
_TANGENTS_SIGNATURE = f"{_F2}({_F2})"
_SUMMARY_SIGNATURE = f"{_I1}({_I1}, boolean)"
_PAIRS_SIGNATURE = f"void({_F2}, {_I1}, {_I1}, {_F3}, {_I1}, {_I1}, {_F1})"
_CLEARANCE_ONE_SIGNATURE = f"float64(float64, float64, float64, {_F3}, {_I1}, {_F1}, float64)"
_ROOMY_SIGNATURE = (
    f"Tuple((int64, boolean))({_F2}, boolean[::1], {_F1}, int64, int64, int64, float64, "
    f"{_F3}, "
    f"{_I1}, {_F1}, float64)"
)
_CLEARANCE_SIGNATURE = f"void({_F2}, {_F3}, {_I1}, {_F1}, float64, {_F1})"


@njit(_VALUE_SIGNATURE, cache=True, nogil=True, inline="always")
def halfspace_value(
    planes: np.ndarray, counts: np.ndarray, k: int, x: float, y: float, z: float, stop: float
) -> float:
    """Half-space value of polytope ``k`` at ``(x, y, z)``; any value above ``stop`` once known."""
    value = -np.inf
    for h in range(counts[k]):
        v = planes[k, h, 0] * x + planes[k, h, 1] * y + planes[k, h, 2] * z + planes[k, h, 3]
        if v > value:
            value = v
            if value > stop:
                return value
    return value


@njit(_TO_VOLUME_SIGNATURE, cache=True, nogil=True, inline="always")
def to_volume(
    x: float,
    y: float,
    z: float,
    T_board_world: np.ndarray,
    T_world_board: np.ndarray,
    work_lo: np.ndarray,
    work_hi: np.ndarray,
    lift_m: float,
    below_tolerance_m: float,
) -> tuple[int, float, float, float]:
    """``(code, x, y, z)``: a world point against the work volume, clamped into it vertically.

    ``code`` is :data:`IN_VOLUME`, :data:`BESIDE` the side walls, or :data:`BELOW` the board top
    by more than ``below_tolerance_m``. For a point in the volume the world point returned has its
    board-frame height clamped to ``[lo + lift, hi - lift]`` (above the volume counts as the cell
    beneath); otherwise it is the point itself.
    """
    T = T_board_world
    bx = T[0, 0] * x + T[0, 1] * y + T[0, 2] * z + T[0, 3]
    by = T[1, 0] * x + T[1, 1] * y + T[1, 2] * z + T[1, 3]
    bz = T[2, 0] * x + T[2, 1] * y + T[2, 2] * z + T[2, 3]
    if bx < work_lo[0] or bx > work_hi[0] or by < work_lo[1] or by > work_hi[1]:
        return BESIDE, x, y, z
    if bz < work_lo[2] - below_tolerance_m:
        return BELOW, x, y, z
    bz = min(max(bz, work_lo[2] + lift_m), work_hi[2] - lift_m)
    W = T_world_board
    return (
        IN_VOLUME,
        W[0, 0] * bx + W[0, 1] * by + W[0, 2] * bz + W[0, 3],
        W[1, 0] * bx + W[1, 1] * by + W[1, 2] * bz + W[1, 3],
        W[2, 0] * bx + W[2, 1] * by + W[2, 2] * bz + W[2, 3],
    )


@njit(_PREPARE_SIGNATURE, cache=True, nogil=True)
def prepare_points(
    points_world: np.ndarray,
    T_board_world: np.ndarray,
    T_world_board: np.ndarray,
    work_lo: np.ndarray,
    work_hi: np.ndarray,
    lift_m: float,
    below_tolerance_m: float,
    out_world: np.ndarray,
    code: np.ndarray,
) -> int:
    """:func:`to_volume` of every point into ``code`` and ``out_world``.

    Returns the index of the first :data:`BELOW` point, or ``-1``.
    """
    first_below = -1
    for p in range(points_world.shape[0]):
        c, x, y, z = to_volume(
            points_world[p, 0],
            points_world[p, 1],
            points_world[p, 2],
            T_board_world,
            T_world_board,
            work_lo,
            work_hi,
            lift_m,
            below_tolerance_m,
        )
        code[p] = c
        out_world[p, 0], out_world[p, 1], out_world[p, 2] = x, y, z
        if c == BELOW and first_below < 0:
            first_below = p
    return first_below


@njit(_GRID_BEST_SIGNATURE, cache=True, nogil=True, inline="always")
def grid_best(
    x: float,
    y: float,
    z: float,
    grid_lo: np.ndarray,
    voxel_m: np.ndarray,
    dims: np.ndarray,
    table: np.ndarray,
    planes: np.ndarray,
    counts: np.ndarray,
) -> tuple[int, float]:
    """``(cell, value)``: the candidate of the point's voxel with the smallest value.

    ``table[voxel]`` lists the voxel's candidate cells in increasing order (``-1`` padded); a
    tie goes to the smaller cell index. ``(-1, inf)`` when the voxel has no candidate.
    """
    ix = min(max(int(np.floor((x - grid_lo[0]) / voxel_m[0])), 0), dims[0] - 1)
    iy = min(max(int(np.floor((y - grid_lo[1]) / voxel_m[1])), 0), dims[1] - 1)
    iz = min(max(int(np.floor((z - grid_lo[2]) / voxel_m[2])), 0), dims[2] - 1)
    flat = (ix * dims[1] + iy) * dims[2] + iz
    best = -1
    best_value = np.inf
    for t in range(table.shape[1]):
        k = table[flat, t]
        if k < 0:
            break
        v = halfspace_value(planes, counts, k, x, y, z, best_value)
        if v < best_value:  # candidates come in increasing order: ties keep the earlier
            best = k
            best_value = v
    return best, best_value


@njit(_GRID_SIGNATURE, cache=True, nogil=True)
def deepest_in_grid(
    points: np.ndarray,
    code: np.ndarray,
    grid_lo: np.ndarray,
    voxel_m: np.ndarray,
    dims: np.ndarray,
    table: np.ndarray,
    planes: np.ndarray,
    counts: np.ndarray,
    best: np.ndarray,
    best_value: np.ndarray,
) -> None:
    """:func:`grid_best` of every point whose ``code`` is :data:`IN_VOLUME` (others: -1, inf)."""
    for p in range(points.shape[0]):
        best[p] = -1
        best_value[p] = np.inf
        if code[p] == IN_VOLUME:
            best[p], best_value[p] = grid_best(
                points[p, 0],
                points[p, 1],
                points[p, 2],
                grid_lo,
                voxel_m,
                dims,
                table,
                planes,
                counts,
            )


@njit(_PAIRS_SIGNATURE, cache=True, nogil=True)
def deepest_of_pairs(
    points: np.ndarray,
    point_index: np.ndarray,
    cell_index: np.ndarray,
    planes: np.ndarray,
    counts: np.ndarray,
    best: np.ndarray,
    best_value: np.ndarray,
) -> None:
    """:func:`deepest_in_grid` for explicit (point, candidate cell) pairs, in any order.

    ``best`` and ``best_value`` must come in as ``-1`` and ``inf``.
    """
    for t in range(point_index.shape[0]):
        p = point_index[t]
        k = cell_index[t]
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        v = halfspace_value(planes, counts, k, x, y, z, best_value[p])
        if v < best_value[p] or (v == best_value[p] and k < best[p]):
            best[p] = k
            best_value[p] = v


@njit(_CLEARANCE_ONE_SIGNATURE, cache=True, nogil=True, inline="always")
def clearance_one(
    x: float,
    y: float,
    z: float,
    planes: np.ndarray,
    counts: np.ndarray,
    tops_m: np.ndarray,
    below_m: float,
) -> float:
    """Smallest half-space value at ``(x, y, z)`` over the polytopes that count there.

    A polytope counts when its top is above ``z - below_m``; ``inf`` when none does.
    """
    low = np.inf
    for k in range(planes.shape[0]):
        if tops_m[k] > z - below_m:
            v = halfspace_value(planes, counts, k, x, y, z, low)
            if v < low:
                low = v
    return low


@njit(_CLEARANCE_SIGNATURE, cache=True, nogil=True)
def clearance(
    points: np.ndarray,
    planes: np.ndarray,
    counts: np.ndarray,
    tops_m: np.ndarray,
    below_m: float,
    out: np.ndarray,
) -> None:
    """:func:`clearance_one` of every point into ``out``."""
    for p in range(points.shape[0]):
        out[p] = clearance_one(
            points[p, 0], points[p, 1], points[p, 2], planes, counts, tops_m, below_m
        )


@njit(_ROOMY_SIGNATURE, cache=True, nogil=True)
def nearest_roomy(
    points: np.ndarray,
    eligible: np.ndarray,
    known: np.ndarray,
    lo: int,
    hi: int,
    target: int,
    enough_m: float,
    planes: np.ndarray,
    counts: np.ndarray,
    tops_m: np.ndarray,
    below_m: float,
) -> tuple[int, bool]:
    """The eligible point of ``[lo, hi)`` nearest ``target`` whose clearance is ``>= enough_m``.

    Point ``k`` is eligible when ``eligible[k]``.

    Returns ``(index, True)``; the lower index on a tie. Without such a point, ``(index, False)``
    for the eligible point with the largest clearance (the lowest index on a tie), and
    ``(-1, False)`` when no point of the range is eligible. Clearances (:func:`clearance_one`)
    are computed only where needed, outward from ``target``, and kept in ``known`` (NaN: not yet
    computed).
    """
    lo = max(lo, 0)
    hi = min(hi, points.shape[0])
    if lo >= hi:
        return -1, False
    reach = max(abs(target - lo), abs(hi - 1 - target))
    for d in range(reach + 1):
        for side in range(2 if d > 0 else 1):
            k = target - d if side == 0 else target + d
            if k < lo or k >= hi or not eligible[k]:
                continue
            if np.isnan(known[k]):
                known[k] = clearance_one(
                    points[k, 0], points[k, 1], points[k, 2], planes, counts, tops_m, below_m
                )
            if known[k] >= enough_m:
                return k, True
    best = -1
    for k in range(lo, hi):
        if eligible[k] and (best < 0 or known[k] > known[best]):
            best = k
    return best, False


#: Largest length of a flat plane's normal component along the board (see
#: :func:`_locate_rows`); ``polyroute.encoding`` marks the planes within it.
FLAT_SLOPE = 1e-6

#: :func:`encode_walk` statuses: done, or hand the cable to the step-by-step encoder.
WALK_DONE, WALK_FALLBACK = 0, 1


@njit(_RESAMPLE_SIGNATURE, cache=True, nogil=True)
def resample_polyline(
    points: np.ndarray, spacing_m: float, max_samples: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """Evenly spaced samples along a polyline, both ends kept exactly.

    Returns ``(samples, arc_length, count)``; ``count`` is ``0`` for a polyline of zero or
    non-finite length and ``-count`` (nothing sampled) when more than ``max_samples`` samples
    would be needed.
    """
    n = points.shape[0]
    arc = np.empty(n)
    arc[0] = 0.0
    for i in range(1, n):
        dx = points[i, 0] - points[i - 1, 0]
        dy = points[i, 1] - points[i - 1, 1]
        dz = points[i, 2] - points[i - 1, 2]
        arc[i] = arc[i - 1] + np.sqrt(dx * dx + dy * dy + dz * dz)
    length = arc[n - 1]
    if not (length > 0 and length < np.inf):  # NaN or infinite coordinates make it non-finite
        return np.empty((0, 3)), np.empty(0), 0
    needed = np.ceil(length / spacing_m) + 1.0  # a float: a huge count overflows no int
    if needed > max_samples:
        return np.empty((0, 3)), np.empty(0), -int(min(needed, 9.0e18))
    count = max(int(needed), 2)
    samples = np.empty((count, 3))
    s = np.empty(count)
    step = length / (count - 1)
    j = 0
    for i in range(count):
        si = i * step if i < count - 1 else length
        s[i] = si
        # the knot segment [arc[j], arc[j + 1]] holding si, skipping zero-length segments
        while j < n - 2 and (arc[j + 1] < si or arc[j + 1] == arc[j]):
            j += 1
        span = arc[j + 1] - arc[j]
        t = (si - arc[j]) / span if span > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        for a in range(3):
            samples[i, a] = points[j, a] + (points[j + 1, a] - points[j, a]) * t
    for a in range(3):
        samples[0, a] = points[0, a]
        samples[count - 1, a] = points[n - 1, a]
    return samples, s, count


@njit(_ADJACENT_SIGNATURE, cache=True, nogil=True, inline="always")
def adjacent(u: int, v: int, adj_ptr: np.ndarray, adj_idx: np.ndarray) -> bool:
    """Whether vertices ``u`` and ``v`` (``-1`` allowed) are joined in the CSR adjacency.

    ``adj_idx[adj_ptr[u + 1] : adj_ptr[u + 2]]`` are the neighbours of ``u``, shifted by one.
    """
    for t in range(adj_ptr[u + 1], adj_ptr[u + 2]):
        if adj_idx[t] == v + 1:
            return True
    return False


@njit(cache=True, nogil=True)
def _locate_rows(
    points: np.ndarray,
    start: int,
    stop: int,
    out: np.ndarray,
    volume: tuple,
    limits: np.ndarray,
    grid: tuple,
) -> bool:
    """The vertices of ``points[start:stop]`` into ``out``; ``False`` at a point in no cell.

    A point's vertex is ``-1`` beside the work volume; otherwise, after :func:`to_volume`, the
    :func:`grid_best` cell when its value is at most ``plane_m``. A point below the board or in
    no cell stops the loop there (nothing is written for it).

    Compiled with its caller (its tuple arguments have no short signature to write).

    ``volume`` is ``(T_board_world, T_world_board, work_lo, work_hi)``, ``limits``
    ``(lift_m, below_m, plane_m, lipschitz)``, ``grid``
    ``(grid_lo, voxel_m, dims, table, planes, counts, flat)``.

    Consecutive samples mostly lie in the same cell, alone in their voxels, and slide along
    the board. A side plane's value changes by at most ``lipschitz`` (the largest normal length,
    1 up to rounding) times the distance moved, a flat plane's (``flat``, parallel to the board)
    by at most that times the height change plus :data:`FLAT_SLOPE` times the distance. So a
    point whose voxel has that one candidate and that is near enough to the last point where
    the cell's values were computed is in the cell without a plane test: the result the plane
    tests would give. In a voxel with several candidates the previous point's cell, when it is
    one of them, is tested first: the others then stop at their first plane above its value
    (the smallest value wins, the smaller cell on a tie, as in :func:`grid_best`).

    This is the encoder's hottest loop: :func:`to_volume`, the voxel index of :func:`grid_best`
    and the plane tests are spelled out here with the transforms and bounds read once (as calls,
    inlined or not, numba compiles this loop to code about twice as slow).
    """
    T_bw, T_wb, lo, hi = volume
    lift_m, below_m, plane_m, lipschitz = limits[0], limits[1], limits[2], limits[3]
    grid_lo, voxel_m, dims, table, planes, counts, flat = grid
    b00, b01, b02, b03 = T_bw[0, 0], T_bw[0, 1], T_bw[0, 2], T_bw[0, 3]
    b10, b11, b12, b13 = T_bw[1, 0], T_bw[1, 1], T_bw[1, 2], T_bw[1, 3]
    b20, b21, b22, b23 = T_bw[2, 0], T_bw[2, 1], T_bw[2, 2], T_bw[2, 3]
    w00, w01, w02, w03 = T_wb[0, 0], T_wb[0, 1], T_wb[0, 2], T_wb[0, 3]
    w10, w11, w12, w13 = T_wb[1, 0], T_wb[1, 1], T_wb[1, 2], T_wb[1, 3]
    w20, w21, w22, w23 = T_wb[2, 0], T_wb[2, 1], T_wb[2, 2], T_wb[2, 3]
    lo_x, lo_y, hi_x, hi_y = lo[0], lo[1], hi[0], hi[1]
    floor_m, z_min, z_max = lo[2] - below_m, lo[2] + lift_m, hi[2] - lift_m
    gx, gy, gz = grid_lo[0], grid_lo[1], grid_lo[2]
    vx, vy, vz = voxel_m[0], voxel_m[1], voxel_m[2]
    nx, ny, nz = dims[0], dims[1], dims[2]
    width = table.shape[1]
    ref_cell = -1
    side_reach = 0.0  # distance within which ref_cell's side planes stay below plane_m
    level_room = 0.0  # how much its flat planes may rise before plane_m
    rx, ry, rz = 0.0, 0.0, 0.0
    last = -1  # cell of the previous point located here
    for p in range(start, stop):
        # to_volume
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        bx = b00 * px + b01 * py + b02 * pz + b03
        by = b10 * px + b11 * py + b12 * pz + b13
        bz = b20 * px + b21 * py + b22 * pz + b23
        if bx < lo_x or bx > hi_x or by < lo_y or by > hi_y:
            out[p] = -1
            continue
        if bz < floor_m:
            return False
        bz = min(max(bz, z_min), z_max)
        x = w00 * bx + w01 * by + w02 * bz + w03
        y = w10 * bx + w11 * by + w12 * bz + w13
        z = w20 * bx + w21 * by + w22 * bz + w23
        # the voxel, as in grid_best
        ix = min(max(int(np.floor((x - gx) / vx)), 0), nx - 1)
        iy = min(max(int(np.floor((y - gy) / vy)), 0), ny - 1)
        iz = min(max(int(np.floor((z - gz) / vz)), 0), nz - 1)
        voxel = (ix * ny + iy) * nz + iz
        only = table[voxel, 0]
        if only >= 0 and (width == 1 or table[voxel, 1] < 0):
            if only == ref_cell and side_reach > 0:
                dx, dy, dz = x - rx, y - ry, z - rz
                rise = abs(b20 * dx + b21 * dy + b22 * dz)
                if (
                    dx * dx + dy * dy + dz * dz < side_reach * side_reach
                    and lipschitz * rise + FLAT_SLOPE * side_reach < level_room
                ):
                    out[p] = only
                    last = only
                    continue
            # halfspace_value, side planes and flat planes apart
            side = -np.inf
            level = -np.inf
            for h in range(counts[only]):
                v = (
                    planes[only, h, 0] * x
                    + planes[only, h, 1] * y
                    + planes[only, h, 2] * z
                    + planes[only, h, 3]
                )
                if flat[only, h]:
                    if v > level:
                        level = v
                elif v > side:
                    side = v
            if not max(side, level) <= plane_m:
                return False
            # a hair short of the exact bounds: a skipped value stays below plane_m after
            # rounding too
            ref_cell, rx, ry, rz = only, x, y, z
            side_reach = (plane_m - side) / lipschitz - 1e-12
            level_room = plane_m - level - 1e-12
            out[p] = only
            last = only
            continue
        # grid_best, the previous point's cell first when it is a candidate
        best = -1
        best_value = np.inf
        if last >= 0:
            for t in range(width):
                k = table[voxel, t]
                if k < 0 or k > last:
                    break
                if k == last:
                    best = last
                    best_value = halfspace_value(planes, counts, last, x, y, z, np.inf)
                    break
        for t in range(width):
            k = table[voxel, t]
            if k < 0:
                break
            if k == best:
                continue
            v = halfspace_value(planes, counts, k, x, y, z, best_value)
            if v < best_value or (v == best_value and k < best):
                best = k
                best_value = v
        if best < 0 or not best_value <= plane_m:
            return False
        out[p] = best
        last = best
    return True


@njit(_RUNS_SIGNATURE, cache=True, nogil=True, inline="always")
def run_starts(vertices: np.ndarray) -> np.ndarray:
    """Indices where a run of equal vertices begins (``0`` first)."""
    n = vertices.shape[0]
    count = 1 if n else 0
    for k in range(1, n):
        if vertices[k] != vertices[k - 1]:
            count += 1
    out = np.empty(count, dtype=np.int64)
    if n:
        out[0] = 0
    w = 1
    for k in range(1, n):
        if vertices[k] != vertices[k - 1]:
            out[w] = k
            w += 1
    return out


@njit(_TANGENTS_SIGNATURE, cache=True, nogil=True)
def unit_tangents(samples_m: np.ndarray) -> np.ndarray:
    """:func:`polyroute.encoding.unit_tangent` at every sample of an (N, 3) polyline, (N, 3)."""
    n = samples_m.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        a, b = max(k - 1, 0), min(k + 1, n - 1)
        dx = samples_m[b, 0] - samples_m[a, 0]
        dy = samples_m[b, 1] - samples_m[a, 1]
        dz = samples_m[b, 2] - samples_m[a, 2]
        norm = np.sqrt(dx * dx + dy * dy + dz * dz)
        if norm > 0:
            out[k, 0], out[k, 1], out[k, 2] = dx / norm, dy / norm, dz / norm
        else:
            out[k, 0], out[k, 1], out[k, 2] = 1.0, 0.0, 0.0
    return out


@njit(_SUMMARY_SIGNATURE, cache=True, nogil=True)
def summarize_walk(vertices: np.ndarray, reduce_slack: bool) -> np.ndarray:
    """The configuration of a walk of sample vertices, packed in one array.

    ``[c, r, collapsed (c), reduced (r), span_starts (r + 1)]``: ``collapsed`` is the walk with
    repeats merged; ``reduced`` is it with slack ``x y x -> x`` reduced (``collapsed`` again
    without ``reduce_slack``), by the stack scan of
    :func:`polyroute.sequences.reduce_slack_with_origin`; element ``k`` of ``reduced`` covers
    the samples ``span_starts[k] .. span_starts[k + 1] - 1`` (the last entry is the sample
    count). One array, not three: each array returned to Python costs a few microseconds.
    """
    n = vertices.shape[0]
    starts = run_starts(vertices)
    runs = starts.shape[0]
    collapsed = np.empty(runs, dtype=np.int64)
    for k in range(runs):
        collapsed[k] = vertices[starts[k]]
    stack = np.empty(runs, dtype=np.int64)
    origin = np.empty(runs, dtype=np.int64)
    top = 0
    for k in range(runs):
        v = collapsed[k]
        if reduce_slack and top >= 2 and stack[top - 2] == v:
            top -= 1  # the excursion is dropped; v merges with the element below it
            continue
        stack[top] = v
        origin[top] = k
        top += 1
    packed = np.empty(2 + runs + 2 * top + 1, dtype=np.int64)
    packed[0], packed[1] = runs, top
    packed[2 : 2 + runs] = collapsed
    packed[2 + runs : 2 + runs + top] = stack[:top]
    w = 2 + runs + top
    for k in range(top):
        packed[w + k] = starts[origin[k]]
    packed[w + top] = n
    return packed


@njit(_ENCODE_SIGNATURE, cache=True, nogil=True)
def encode_walk(
    points_world: np.ndarray,
    spacing_m: float,
    max_samples: int,
    T_board_world: np.ndarray,
    T_world_board: np.ndarray,
    work_lo: np.ndarray,
    work_hi: np.ndarray,
    tolerances: np.ndarray,
    refine: np.ndarray,
    grid_lo: np.ndarray,
    voxel_m: np.ndarray,
    dims: np.ndarray,
    table: np.ndarray,
    planes: np.ndarray,
    counts: np.ndarray,
    flat: np.ndarray,
    adj_ptr: np.ndarray,
    adj_idx: np.ndarray,
    reduce_slack: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Resample, locate and refine a cable in one call: the common case of the encoder.

    The steps of :func:`polyroute.encoding.encode` up to the walk of cells: resample at
    ``spacing_m``; locate every sample in the grid; then, in rounds, cut every step between
    non-adjacent cells that is at least ``merge_m`` long into ``split`` parts and locate the new
    samples. ``tolerances`` is ``(lift_m, below_tolerance_m, plane_m, merge_m, lipschitz)`` (the
    largest normal length of ``planes``, see :func:`_locate_rows`), ``refine`` is
    ``(rounds, split)``.

    Returns ``(samples, arc_length, vertices, summary, status)``, ``summary`` that of
    :func:`summarize_walk`. :data:`WALK_FALLBACK` (and nothing
    else) when the cable needs what only the step-by-step encoder does: a sample in no cell
    within ``plane_m`` (inside a fixture, or in a sliver gap), below the board, a step still
    between non-adjacent cells after the rounds, zero or non-finite length (a NaN or infinite
    coordinate), too many samples.
    """
    lift_m, below_m, plane_m, merge_m = tolerances[0], tolerances[1], tolerances[2], tolerances[3]
    lipschitz = tolerances[4]
    rounds, split = refine[0], refine[1]
    none = np.empty(0, dtype=np.int64)
    samples, arc, n = resample_polyline(points_world, spacing_m, max_samples)
    vertices = np.empty(max(n, 0), dtype=np.int64)
    if n <= 0:
        return samples, arc, vertices, none, WALK_FALLBACK
    volume = (T_board_world, T_world_board, work_lo, work_hi)
    limits = np.array([lift_m, below_m, plane_m, lipschitz])
    grid = (grid_lo, voxel_m, dims, table, planes, counts, flat)
    if not _locate_rows(samples, 0, n, vertices, volume, limits, grid):
        return samples, arc, vertices, none, WALK_FALLBACK
    for r in range(rounds + 1):  # the last pass only checks
        n = vertices.shape[0]
        n_bad = 0
        n_long = 0
        long_bad = np.zeros(n, dtype=np.bool_)
        for k in range(n - 1):
            a, b = vertices[k], vertices[k + 1]
            if a != b and not adjacent(a, b, adj_ptr, adj_idx):
                n_bad += 1
                dx = samples[k + 1, 0] - samples[k, 0]
                dy = samples[k + 1, 1] - samples[k, 1]
                dz = samples[k + 1, 2] - samples[k, 2]
                if np.sqrt(dx * dx + dy * dy + dz * dz) >= merge_m:
                    long_bad[k] = True
                    n_long += 1
        if n_bad == 0:
            return samples, arc, vertices, summarize_walk(vertices, reduce_slack), WALK_DONE
        if n_long == 0 or r == rounds:
            break
        m = n + n_long * (split - 1)
        new_samples = np.empty((m, 3))
        new_arc = np.empty(m)
        new_vertices = np.empty(m, dtype=np.int64)
        w = 0
        for k in range(n):
            new_samples[w] = samples[k]
            new_arc[w] = arc[k]
            new_vertices[w] = vertices[k]
            w += 1
            if not long_bad[k]:
                continue
            first = w
            for t in range(1, split):
                f = t / split
                for a in range(3):
                    new_samples[w, a] = samples[k, a] + (samples[k + 1, a] - samples[k, a]) * f
                new_arc[w] = arc[k] + (arc[k + 1] - arc[k]) * f
                w += 1
            if not _locate_rows(new_samples, first, w, new_vertices, volume, limits, grid):
                return samples, arc, vertices, none, WALK_FALLBACK
        samples, arc, vertices = new_samples, new_arc, new_vertices
    # steps between non-adjacent cells are left: the step-by-step path bridges or reports them
    return samples, arc, vertices, none, WALK_FALLBACK
