"""Describe a work cell in code, decompose it and see two cables on either side of a post.

Builds a small board with one post and one bridge (a tunnel) from a dictionary in the TOML
format, then encodes a cable crossing the board left of the post, one crossing right of it, and
one under the bridge: ``python examples/custom_work_cell.py``.
"""

from __future__ import annotations

import numpy as np

import polyroute
from polyroute.scene import scene_from_dict

SCENE = {
    "name": "one_post",
    "board": {"size_m": [0.2, 0.2]},
    "work_volume": {"height_m": 0.05},
    "fixtures": [
        {
            "type": "post",
            "name": "post",
            "position_m": [0.0, 0.0, 0.0],
            "diameter_m": 0.012,
            "height_m": 0.05,
        },
        {
            "type": "bridge",
            "name": "arch",
            "position_m": [0.05, 0.06, 0.0],
            "span_m": 0.03,
            "height_m": 0.02,
        },
    ],
}


def main() -> None:
    """Run the example."""
    scene = scene_from_dict(SCENE)
    cells = polyroute.decompose(scene, cache=False)
    graph = polyroute.build_graph(cells, scene)
    print(f"{len(cells.cells)} cells, tunnel cells {sorted(graph.tunnel_vertices)}")
    r = scene.cable_radius_m
    cables = {
        "left of the post": [[0.0, -0.12, r], [-0.03, 0.0, r], [0.0, 0.12, r]],
        "right of the post": [[0.0, -0.12, r], [0.03, 0.0, r], [0.0, 0.12, r]],
        "under the arch": [[0.05, -0.12, r], [0.05, 0.12, r]],
    }
    for name, points in cables.items():
        config = polyroute.encode(np.array(points), graph)
        tunnels = [v for v in config.vertices if graph.is_tunnel(v)]
        print(f"{name:<18} {list(config.vertices)}  tunnels: {tunnels}")
    left, right = (polyroute.encode(np.array(cables[k]), graph) for k in list(cables)[:2])
    print(f"moving the cable from left to right costs {polyroute.plan_route(left, right).cost}")


if __name__ == "__main__":
    main()
