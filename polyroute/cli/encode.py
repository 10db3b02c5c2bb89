"""``polyroute encode SCENE CABLE``: the configuration of a cable in a work cell."""

from __future__ import annotations

import argparse

from polyroute.cli.common import add_scene_arguments, load, print_json
from polyroute.encoding import EncodeOptions, encode, read_cable


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``encode`` subcommand."""
    parser = subparsers.add_parser(
        "encode",
        help="encode a cable as its configuration",
        description="Encode the cable in CABLE (.npy, .csv or .json points, metres, world "
        "frame) as the sequence of cells it passes through.",
    )
    add_scene_arguments(parser)
    parser.add_argument("cable", metavar="CABLE", help="cable points file")
    parser.add_argument(
        "--spacing",
        type=float,
        default=EncodeOptions.spacing_m,
        help="resampling step along the cable [m] (default: %(default)s)",
    )
    parser.add_argument("--keep-slack", action="store_true", help="do not reduce slack")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``polyroute encode``."""
    loaded = load(args)
    points = read_cable(args.cable)
    options = EncodeOptions(spacing_m=args.spacing, reduce_slack=not args.keep_slack)
    config = encode(points, loaded.graph, options=options)
    tunnels = [v for v in config.vertices if loaded.graph.is_tunnel(v)]
    if args.json:
        print_json(
            {
                "scene": loaded.scene.name,
                "configuration": list(config.vertices),
                "unreduced": list(config.unreduced),
                "tunnel_vertices": tunnels,
                "length_m": config.length_m,
                "samples": len(config.samples_m),
                "spans": [list(s) for s in config.spans],
            }
        )
        return 0
    print(f"configuration   {' '.join(map(str, config.vertices))}")
    if config.unreduced != config.vertices:
        print(f"before slack    {' '.join(map(str, config.unreduced))}")
    print(f"tunnel cells    {' '.join(map(str, tunnels)) or 'none'}")
    print(f"cable           {config.length_m:.3f} m, {len(config.samples_m)} samples")
    return 0
