"""``polyroute demo``: the whole pipeline on a bundled work cell."""

from __future__ import annotations

import argparse
import sys
import time

from polyroute.cli.common import add_scene_arguments, load
from polyroute.encoding import encode, read_cable
from polyroute.errors import SceneError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand."""
    parser = subparsers.add_parser(
        "demo",
        help="run the pipeline on a bundled work cell",
        description="Decompose a bundled work cell, encode its current and goal cables and "
        "print what the pipeline finds.",
    )
    add_scene_arguments(parser, positional=False)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``polyroute demo``."""
    start = time.perf_counter()
    loaded = load(args)
    folder = loaded.scene.folder
    if folder is None or not (folder / "cables" / "current.csv").is_file():
        raise SceneError(
            f"scene {loaded.scene.name!r} has no cables/current.csv and cables/goal.csv for the "
            f"demo"
        )
    current = encode(read_cable(folder / "cables" / "current.csv"), loaded.graph)
    goal = encode(read_cable(folder / "cables" / "goal.csv"), loaded.graph)
    g = loaded.graph
    print(
        f"work cell   {loaded.scene.name}: {len(loaded.scene.fixtures)} fixtures, "
        f"{len(g.cells)} convex cells ({len(g.tunnel_vertices)} tunnel cells), "
        f"{g.graph.number_of_edges()} graph edges"
    )
    for name, config in (("current", current), ("goal", goal)):
        tunnels = [v for v in config.vertices if g.is_tunnel(v)]
        print(f"{name:<8}    {' '.join(map(str, config.vertices))}")
        print(
            f"{'':<8}    {config.length_m:.3f} m, {len(config)} vertices, tunnels: "
            f"{' '.join(map(str, tunnels)) or 'none'}"
        )
    print(f"total       {time.perf_counter() - start:.2f} s", file=sys.stderr)
    return 0
