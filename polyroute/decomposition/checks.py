"""Geometric checks on cells: convexity, closure, and overlap with fixtures."""

from __future__ import annotations

import numpy as np
import trimesh

from polyroute.decomposition.base import ConvexCell


def cell_mesh(cell: ConvexCell) -> trimesh.Trimesh:
    """The cell as a trimesh (outward-wound, watertight)."""
    return trimesh.Trimesh(cell.vertices_m, cell.faces, process=False)


def is_convex(cell: ConvexCell, *, tol_m: float = 1e-9) -> bool:
    """Every vertex lies on the inner side of every half-space of the cell."""
    values = cell.vertices_m @ cell.equations[:, :3].T + cell.equations[:, 3]
    return bool(values.max() <= tol_m)


def fixture_overlap_volumes(
    cells: tuple[ConvexCell, ...] | list[ConvexCell], fixture_meshes: list[trimesh.Trimesh]
) -> np.ndarray:
    """Volume [m^3] each cell shares with the fixtures (manifold intersections, AABB-culled)."""
    overlaps = np.zeros(len(cells))
    if not fixture_meshes:
        return overlaps
    fixture_bounds = np.array([m.bounds for m in fixture_meshes])  # (F, 2, 3)
    for k, cell in enumerate(cells):
        lo, hi = cell.bounds_m
        candidates = np.nonzero(
            np.all(fixture_bounds[:, 0] < hi, axis=1) & np.all(lo < fixture_bounds[:, 1], axis=1)
        )[0]
        if not len(candidates):
            continue
        mesh = cell_mesh(cell)
        for f in candidates:
            shared = trimesh.boolean.intersection([mesh, fixture_meshes[f]], engine="manifold")
            if len(shared.faces):
                with np.errstate(all="ignore"):  # trimesh divides by a zero volume
                    overlaps[k] += float(shared.volume)
    return overlaps
