"""The ``layered`` backend: exact convex columns for 2.5-D work cells, tunnels included.

1. Fixture pieces cast footprints, noded into a planar arrangement whose faces each have one list
   of free height intervals (:mod:`polyroute.decomposition.arrangement`); slivers thinner than
   the minimum cell width join a neighbour, and adjacent faces with the same free intervals are
   merged into regions.
2. Each region is cut by a constrained Delaunay triangulation whose corners lie on fixtures or
   the board edge, merged into convex polygons (:mod:`polyroute.decomposition.partition`).
3. Each convex polygon times each maximal free interval is one prism. Prisms stacked with
   nothing between them are one column by construction, so a cable that only rises keeps its
   configuration.
4. Tunnel flags come from the one geometric rule of :mod:`polyroute.decomposition.tunnels`
   (free space straight under fixture material); the prisms already end at every footprint, so
   cells are not cut again, and a cell the rule finds mixed takes its majority's flag.

The result is exact when every piece is a vertical prism (posts, boxes, clips, bridges). Other
pieces (from CoACD on mesh fixtures) are replaced by the prism of their footprint over their
height range, which only removes free space; the removed volume is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

from shapely.geometry import box

from polyroute.decomposition import tunnels
from polyroute.decomposition.arrangement import footprints as piece_footprints
from polyroute.decomposition.arrangement import regions as free_regions
from polyroute.decomposition.base import ConvexCell
from polyroute.decomposition.partition import cell_order, convex_partition, prism
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell

VERSION = "4"


@dataclass(frozen=True)
class LayeredOptions:
    """Options of the layered backend.

    Attributes:
        auto_tunnels: mark every cell with a fixture above it as a tunnel (a gripper coming
            down cannot reach it), not only cells under fixtures flagged ``tunnel = true``.
        min_interval_m: free height intervals thinner than this are dropped (their volume is
            reported); such gaps, e.g. under a CoACD piece that hovers a hair above the board,
            cannot hold a cable [m].
        min_cell_width_m: arrangement faces thinner than this (slivers between near-coincident
            piece edges) join a neighbour instead of becoming cells [m].
        merge_convex: merge triangles into convex polygons (off: one prism per triangle).
        approx_grid_m: grid to which footprints of non-prism pieces (CoACD hulls of mesh
            fixtures) are snapped outward [m].
        max_prism_loss_fraction: the free space the prisms of non-vertical pieces may drop,
            as a fraction of the work volume; beyond it the scene is refused (a leaning or
            overhanging fixture: use the ``coacd`` backend).
    """

    auto_tunnels: bool = True
    min_interval_m: float = 1e-4
    min_cell_width_m: float = 1e-3
    merge_convex: bool = True
    approx_grid_m: float = 2e-4
    max_prism_loss_fraction: float = 1e-3


def decompose_layered(
    scene: WorkCell,
    pieces: tuple[tuple[str, ConvexCell], ...],
    *,
    options: LayeredOptions = LayeredOptions(),
    progress: ProgressCallback = no_progress,
) -> tuple[list[ConvexCell], dict[str, object]]:
    """Cut the work volume of ``scene`` minus ``pieces`` (board frame) into convex prisms.

    Returns:
        ``(cells, report)``: cells in the board frame and a JSON-able report.
    """
    height = scene.work_height_m
    half_x, half_y = scene.board_size_m[0] / 2, scene.board_size_m[1] / 2
    board = box(-half_x, -half_y, half_x, half_y)
    footprints, prism_loss = piece_footprints(pieces, height, options.approx_grid_m)
    refuse_prism_loss(scene, prism_loss, options.max_prism_loss_fraction, "layered")
    progress("layered: arrangement", 0.1)
    arrangement = free_regions(
        board,
        footprints,
        height,
        min_interval_m=options.min_interval_m,
        min_width_m=options.min_cell_width_m,
    )
    regions = arrangement.regions
    progress("layered: convex partition", 0.4)
    cells: list[ConvexCell] = []
    polygons = 0
    for index, (region, intervals) in enumerate(regions):
        for convex in convex_partition(region, merge=options.merge_convex):
            polygons += 1
            for z_lo, z_hi, covered, under_tunnel in intervals:
                is_tunnel = under_tunnel or (options.auto_tunnels and covered)
                cells.append(prism(convex, z_lo, z_hi, is_tunnel))
        progress("layered: convex partition", 0.4 + 0.6 * (index + 1) / len(regions))
    shadows = tunnels.overhangs(pieces, floor_z_m=0.0, auto_tunnels=options.auto_tunnels)
    cells, flag_report = tunnels.reflag(cells, shadows)
    cells.sort(key=cell_order)
    cells = [_relabel(c, k) for k, c in enumerate(cells)]
    report = {
        "regions": len(regions),
        "polygons": polygons,
        "cells": len(cells),
        "tunnel_cells": sum(c.is_tunnel for c in cells),
        "tunnel_mixed_cells": flag_report["tunnel_mixed_cells"],
        "tunnel_flags_changed": flag_report["tunnel_flags_changed"],
        "prism_approximation_m3": float(sum(prism_loss.values())),
        "dropped_thin_gaps_m3": arrangement.dropped_m3,
        "sliver_faces_merged": arrangement.sliver_faces,
        "thin_arms_moved": arrangement.arms_moved,
        "thin_arms_cut": arrangement.arms_cut,
    }
    return cells, report


def refuse_prism_loss(
    scene: WorkCell, loss_by_fixture_m3: dict[str, float], max_fraction: float, backend: str
) -> None:
    """Refuse a scene whose non-vertical pieces would drop too much free space as prisms.

    Raises:
        DecompositionError: the loss exceeds ``max_fraction`` of the work volume; names the
            fixtures that lose most and what to do.
    """
    total_m3 = sum(loss_by_fixture_m3.values())
    work_m3 = scene.board_size_m[0] * scene.board_size_m[1] * scene.work_height_m
    if total_m3 <= max_fraction * work_m3:
        return
    worst = sorted(loss_by_fixture_m3.items(), key=lambda item: -item[1])[:3]
    worst = [(name, loss) for name, loss in worst if loss >= 0.01 * total_m3]
    names = ", ".join(f"{name!r} ({loss * 1e6:.1f} cm^3)" for name, loss in worst)
    raise DecompositionError(
        f"the {backend!r} backend cuts free space into vertical prisms, but fixtures of scene "
        f"{scene.name!r} lean or overhang: as prisms they would drop {total_m3 * 1e6:.1f} cm^3 "
        f"of free space ({100 * total_m3 / work_m3:.2f}% of the work volume, limit "
        f"{100 * max_fraction:.2f}%), most beside {names}. Use the 'coacd' backend "
        f"(--backend coacd), which decomposes the free space under them exactly, or raise "
        f"max_prism_loss_fraction in the {backend} backend's options to accept the loss"
    )


def _relabel(cell: ConvexCell, number: int) -> ConvexCell:
    z_lo, z_hi = cell.vertices_m[:, 2].min(), cell.vertices_m[:, 2].max()
    return ConvexCell(
        cell.vertices_m,
        cell.faces,
        cell.equations,
        cell.centroid_m,
        cell.volume_m3,
        cell.is_tunnel,
        f"prism {number}: z {z_lo:.4f}..{z_hi:.4f} m",
    )
