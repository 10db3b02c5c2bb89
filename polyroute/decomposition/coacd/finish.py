"""From refined pieces to checked cells: records, tunnel flags, and the enforced tolerances.

Every final cell is measured against the free space with a manifold intersection. A cell that
overlaps fixture material by more than ``overlap_tol_m3`` is refined again from its own
half-spaces; if it still does, :class:`~polyroute.errors.DecompositionError` names the fixture,
the cell and the overlap. The same holds for the volume balance.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from polyroute.decomposition import polytopes, tunnels
from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.coacd import pieces as _pieces
from polyroute.decomposition.coacd.slivers import Record
from polyroute.errors import DecompositionError


def records(refined: list[tuple[_pieces.Piece, Any]]) -> tuple[list[Record], float]:
    """``(hull corners, free volume, False)`` per refined piece, and the flat remnants' volume."""
    out: list[Record] = []
    flat_m3 = 0.0
    for _, solid in refined:
        vertices = _pieces.corners(solid)
        if _pieces.hull_planes(vertices) is None:  # a flat remnant: no cell, volume reported
            flat_m3 += max(solid.volume(), 0.0)
            continue
        out.append((vertices, solid.volume(), False))
    return out, flat_m3


def flag_tunnels(
    cells: list[Record], shadows: list[tunnels.Overhang], *, tol_m3: float, cut: bool
) -> tuple[list[Record], dict[str, int]]:
    """Cut records at the tunnel boundary (:func:`~polyroute.decomposition.tunnels.split_points`).

    A part's free volume is its share of its cell's, in proportion to hull volume.
    """
    parts, report = tunnels.split_points(
        [points for points, _, _ in cells], shadows, tol_m3=tol_m3, cut=cut
    )
    hull_m3 = [polytopes.volume_m3(points) for points, _, _ in cells]
    out: list[Record] = []
    for points, is_tunnel, index in parts:
        ratio = cells[index][1] / hull_m3[index] if hull_m3[index] > 0 else 1.0
        out.append((points, polytopes.volume_m3(points) * ratio, is_tunnel))
    return out, report


def fixture_overlaps_m3(m3: Any, free: Any, cells: list[ConvexCell]) -> np.ndarray:
    """Volume of each cell outside the free space (inside fixture material) [m^3]."""
    return np.array(
        [
            max(c.volume_m3 - (m3.Manifold.hull_points(c.vertices_m) ^ free).volume(), 0.0)
            for c in cells
        ]
    )


def enforce_overlap(
    m3: Any,
    free: Any,
    cells: list[ConvexCell],
    *,
    tol_m3: float,
    repair: Callable[[ConvexCell], list[ConvexCell]],
    fixtures: list[tuple[str, Any]],
) -> tuple[list[ConvexCell], np.ndarray, int]:
    """Cells none of which overlaps fixture material beyond ``tol_m3``.

    Args:
        m3: the manifold3d module.
        free: the free space as a manifold.
        cells: the cells (board frame).
        tol_m3: ``overlap_tol_m3``.
        repair: cuts one offending cell into cells inside the free space.
        fixtures: ``(name, trimesh)`` of every fixture, for the error message.

    Returns:
        ``(cells, overlaps, repaired)``: the cells, each one's measured overlap, and how many
        offending cells were refined again.

    Raises:
        DecompositionError: a cell still overlaps a fixture beyond ``tol_m3`` after repair.
    """
    overlaps = fixture_overlaps_m3(m3, free, cells)
    bad = np.flatnonzero(overlaps > tol_m3)
    if not len(bad):
        return cells, overlaps, 0
    out: list[ConvexCell] = []
    for k, cell in enumerate(cells):
        out.extend(repair(cell) if k in set(bad.tolist()) else [cell])
    overlaps = fixture_overlaps_m3(m3, free, out)
    still = np.flatnonzero(overlaps > tol_m3)
    if len(still):
        k = int(still[np.argmax(overlaps[still])])
        name, shared = _worst_fixture(m3, out[k], fixtures)
        raise DecompositionError(
            f"coacd cell at {np.round(out[k].centroid_m, 4).tolist()} m (z "
            f"{out[k].bounds_m[0, 2]:.4f}..{out[k].bounds_m[1, 2]:.4f} m) overlaps fixture "
            f"{name!r} by {shared:.3e} m^3 (overlap_tol_m3 {tol_m3:.1e}) even after it was "
            f"refined again; {len(still)} cell(s) do. Lower `threshold` or raise "
            f"`max_refine_rounds` / `max_candidate_planes` in CoacdOptions (or raise "
            f"`overlap_tol_m3` to accept the overlap)"
        )
    return out, overlaps, len(bad)


def _worst_fixture(m3: Any, cell: ConvexCell, fixtures: list[tuple[str, Any]]) -> tuple[str, float]:
    """The fixture sharing most volume with ``cell`` and that volume [m^3]."""
    solid = m3.Manifold.hull_points(cell.vertices_m)
    best = ("?", 0.0)
    for name, mesh in fixtures:
        other = m3.Manifold(
            m3.Mesh(
                vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
            )
        )
        shared = (solid ^ other).volume()
        if shared > best[1]:
            best = (name, float(shared))
    return best


def check_volume(error_m3: float, tol_m3: float, parts: dict[str, float]) -> None:
    """Raise unless ``|error_m3| <= tol_m3``; ``parts`` say what the tolerance is made of."""
    if abs(error_m3) <= tol_m3:
        return
    made_of = ", ".join(f"{k} {v:.2e}" for k, v in parts.items())
    raise DecompositionError(
        f"the coacd cells' volumes differ from the free volume by {error_m3:.3e} m^3, more "
        f"than volume_tol_m3 {tol_m3:.3e} ({made_of}): cells overlap one another or leave free "
        f"space uncovered. Lower `threshold`, raise `max_refine_rounds`, or lower "
        f"`min_cell_width_m` in CoacdOptions"
    )
