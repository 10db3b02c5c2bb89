"""The compiled walk: resampling, location and refinement of a cable in one compiled call.

:func:`compiled_walk` hands a cable to :func:`polyroute.halfspace_kernels.encode_walk` with the
graph's and locator's constant arrays (built once and cached on the locator); a cable that needs
one of the rarer steps (a sample in no cell within the plane tolerance, a crossing through an
edge or corner, an error) comes back ``None`` and goes step by step in
:func:`polyroute.encoding.encode`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from polyroute.graph import SpatialGraph
from polyroute.locate import CellLocator, GridLocator
from polyroute.walk_refinement import REFINE_SPLIT, refine_rounds

if TYPE_CHECKING:
    from polyroute.encoding import EncodeOptions

#: Largest number of samples after resampling.
MAX_SAMPLES = 2_000_000


def _adjacency_csr(graph: SpatialGraph) -> tuple[np.ndarray, np.ndarray]:
    """Neighbours of every vertex as CSR arrays over ``vertex + 1`` (built once per graph)."""
    if "adjacency_csr" not in graph.derived:
        n = len(graph.cells) + 1
        neighbours = [[] for _ in range(n)]
        for u, v in graph.graph.edges():
            neighbours[int(u) + 1].append(int(v) + 1)
            neighbours[int(v) + 1].append(int(u) + 1)
        ptr = np.zeros(n + 1, dtype=np.int64)
        ptr[1:] = np.cumsum([len(x) for x in neighbours])
        idx = np.array([w for x in neighbours for w in sorted(x)], dtype=np.int64)
        graph.derived["adjacency_csr"] = (ptr, idx)
    return graph.derived["adjacency_csr"]  # type: ignore[return-value]


def compiled_walk(
    points: np.ndarray,
    graph: SpatialGraph,
    locator: CellLocator,
    options: EncodeOptions,
    reduce_palindromes: bool = True,
) -> tuple[np.ndarray, ...] | None:
    """Samples, arc lengths, vertices and the walk's summary in one compiled call, or ``None``.

    Only for the grid locator, and only when the cable needs none of the rarer steps (a sample
    in no cell within the plane tolerance, a crossing through an edge or corner, an error): then
    :func:`polyroute.halfspace_kernels.encode_walk` gives what resampling, location and the
    refinement rounds of :func:`polyroute.walk_refinement.refine` give, with
    :func:`polyroute.halfspace_kernels.summarize_walk` of the vertices, and ``None`` sends the
    cable step by step.
    """
    if not options.fast_path or not isinstance(locator, GridLocator) or locator.graph is not graph:
        return None
    # the arguments for these options: the last options' by identity (no hashing of the
    # tolerances in a loop), else by value
    last = locator.derived.get("walk, last options")
    if last is not None and last[0] is options:
        args = last[1]
    else:
        args = _walk_arguments(graph, locator, options)
        locator.derived["walk, last options"] = (options, args)
    kernels = locator.kernels
    *walk, status = kernels.encode_walk(points, float(options.spacing_m), *args, reduce_palindromes)
    if status != kernels.WALK_DONE:
        return None
    return walk


def _walk_arguments(graph: SpatialGraph, locator: CellLocator, options: EncodeOptions) -> tuple:
    """The constant arguments of :func:`polyroute.halfspace_kernels.encode_walk` (cached)."""
    key = ("walk", options.tol, options.max_refine_depth)
    args = locator.derived.get(key)
    if args is None:
        tol = options.tol
        ptr, idx = _adjacency_csr(graph)
        args = locator.derived[key] = (
            MAX_SAMPLES,
            locator.T_board_world,
            locator.T_world_board,
            locator.work_lo,
            locator.work_hi,
            np.array(
                [
                    locator.lift_m,
                    tol.penetration_m,
                    tol.plane_m,
                    tol.merge_m,
                    _lipschitz(locator.planes),
                ]
            ),
            np.array([refine_rounds(options), REFINE_SPLIT], dtype=np.int64),
            locator.grid_lo,
            locator.voxel_m,
            locator.dims,
            locator.table,
            locator.planes,
            locator.plane_counts,
            _flat_planes(locator),
            ptr,
            idx,
        )
    return args  # type: ignore[return-value]


def _lipschitz(planes: np.ndarray) -> float:
    """How fast a half-space value can change per metre moved: the longest normal, a hair over.

    Normals are unit up to rounding; the margin keeps the compiled walk's skipped plane tests
    (:func:`polyroute.halfspace_kernels._locate_rows`) on the safe side of the plane tolerance.
    """
    return float(np.linalg.norm(planes[:, :, :3], axis=2).max(initial=1.0)) * (1 + 1e-9)


def _flat_planes(locator: CellLocator) -> np.ndarray:
    """(C, Hmax) mask of the cell planes parallel to the board (padding rows included)."""
    from polyroute import halfspace_kernels

    R_board_world = locator.T_board_world[:3, :3]
    normals_board = locator.planes[:, :, :3] @ R_board_world.T
    along_board = np.linalg.norm(normals_board[:, :, :2], axis=2)
    return np.ascontiguousarray(along_board <= halfspace_kernels.FLAT_SLOPE)
