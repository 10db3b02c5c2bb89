"""``polyroute decompose SCENE``: cut a work cell into convex cells and show its graph."""

from __future__ import annotations

import argparse

import numpy as np

from polyroute.cli.common import add_scene_arguments, load, print_json
from polyroute.decomposition import Decomposition, polytopes


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``decompose`` subcommand."""
    parser = subparsers.add_parser(
        "decompose",
        help="decompose a work cell into convex cells",
        description="Decompose the free space of SCENE into convex cells and build the graph.",
    )
    add_scene_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the cells and graph as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``polyroute decompose``."""
    loaded = load(args)
    d, g = loaded.decomposition, loaded.graph
    volumes = np.array([c.volume_m3 for c in d.cells])
    if args.json:
        print_json(
            {
                "scene": loaded.scene.name,
                "backend": d.backend,
                "from_cache": d.from_cache,
                "free_volume_m3": d.free_volume_m3,
                "cell_volume_sum_m3": float(volumes.sum()),
                "report": d.report,
                "cells": [
                    {
                        "id": k,
                        "label": c.label,
                        "is_tunnel": c.is_tunnel,
                        "volume_m3": c.volume_m3,
                        "centroid_m": c.centroid_m,
                        "bounds_m": c.bounds_m,
                    }
                    for k, c in enumerate(d.cells)
                ],
                "edges": [
                    {"u": u, "v": v, "area_m2": p.area_m2, "centre_m": p.centre_m}
                    for (u, v), p in sorted(g.portals.items())
                ],
            }
        )
        return 0
    print(
        f"scene           {loaded.scene.name} ({len(loaded.scene.fixtures)} fixtures, "
        f"tunnels: {', '.join(loaded.scene.tunnel_fixtures) or 'none'})"
    )
    print(f"backend         {d.backend}{' (cached)' if d.from_cache else ''}")
    print(f"cells           {len(d.cells)} ({len(g.tunnel_vertices)} tunnel cells)")
    print(
        f"graph           {g.graph.number_of_nodes()} vertices (with -1), "
        f"{g.graph.number_of_edges()} edges, {len(g.neighbors(-1))} cells on the outside"
    )
    print(f"free volume     {_volume_line(d, float(volumes.sum()))}")
    widths_mm = np.array([polytopes.width_m(c.vertices_m, c.equations) for c in d.cells]) * 1e3
    thinnest = int(np.argmin(widths_mm))
    print(
        f"cells           smallest {_cm3(volumes.min())}, largest {_cm3(volumes.max())}; "
        f"thinnest {widths_mm[thinnest]:.2f} mm across (cell {thinnest})"
    )
    if "decompose_time_s" in d.report:
        print(f"decompose time  {d.report['decompose_time_s']:.3f} s (when computed)")
    return 0


def _cm3(volume_m3: float) -> str:
    """A volume in cm^3, or in mm^3 when under a tenth of a cm^3."""
    return f"{volume_m3 * 1e6:.3f} cm^3" if volume_m3 >= 1e-7 else f"{volume_m3 * 1e9:.3f} mm^3"


def _volume_line(d: Decomposition, cells_m3: float) -> str:
    """The free volume, the cells' sum, and what makes them differ, from the backend's report."""
    line = f"{_cm3(d.free_volume_m3)}; cells sum to {_cm3(cells_m3)}"
    if d.report.get("cells_hold_fixtures"):
        return (
            f"{line}: they also hold {_cm3(cells_m3 - d.free_volume_m3)} of fixture material "
            f"around their corners (the corners backend's cells have fixtures as corners)"
        )
    parts = {
        "as prisms of leaning or mesh fixture pieces": d.report.get("prism_approximation_m3", 0.0),
        "in gaps too thin for a cable": d.report.get("dropped_thin_gaps_m3", 0.0),
        "dropped by the backend": d.report.get("dropped_volume_m3", 0.0),
    }
    missing_m3 = d.free_volume_m3 - cells_m3
    if abs(missing_m3) <= 1e-6 * d.free_volume_m3:
        return f"{line} (equal within 1e-6)"
    named = [f"{_cm3(v)} {what}" for what, v in parts.items() if v > 0]
    rest_m3 = missing_m3 - sum(parts.values())
    named.append(f"{_cm3(abs(rest_m3))} {'more' if rest_m3 < 0 else 'less'} from rounding")
    return f"{line}, {_cm3(abs(missing_m3))} {'less' if missing_m3 > 0 else 'more'}: " + ", ".join(
        named
    )
