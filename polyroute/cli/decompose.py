"""``polyroute decompose SCENE``: cut a work cell into convex cells and show its graph."""

from __future__ import annotations

import argparse

import numpy as np

from polyroute.cli.common import add_scene_arguments, load, print_json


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
    held = (
        "; the cells hold the fixture material around their corners (the corners backend)"
        if d.report.get("cells_hold_fixtures")
        else ""
    )
    print(
        f"free volume     {d.free_volume_m3 * 1e6:.3f} cm^3; cells sum to "
        f"{volumes.sum() * 1e6:.3f} cm^3{held}"
    )
    print(f"smallest cell   {volumes.min() * 1e6:.4f} cm^3, largest {volumes.max() * 1e6:.3f} cm^3")
    if "decompose_time_s" in d.report:
        print(f"decompose time  {d.report['decompose_time_s']:.3f} s (when computed)")
    return 0
