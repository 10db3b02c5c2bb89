"""Regenerate the rack's mesh files, cables and goals.

Three leaning C-shaped loops (``loop_a.stl``, ``loop_b.stl``, ``loop_c.stl``): two square legs and
a bar, built upright, tilted about the bar's axis and cut flat at the board (``z = 0``), so each
stands on its two feet and overhangs the board on its leaning side. The cables and goals are
polylines laid by hand, resampled every 1 cm. Run from this folder: ``python make_rack.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from polyroute.primitives import box_between, union

HERE = Path(__file__).resolve().parent
SPAN_M, LEG_M = 0.04, 0.006  # inner width between the legs, leg and bar section
CABLE_Z_M = 0.003  # a cable of radius 3 mm lying on the board
SHELF_TOP_M = 0.051  # shelf top (board + 45 mm posts + 6 mm slab)
SHELF_EDGE_Y_M = 0.03  # the shelf's south edge

#: loop file -> (lean about the bar's axis [rad], height of the bar's underside [m])
LOOPS: dict[str, tuple[float, float]] = {
    "loop_a.stl": (0.45, 0.065),
    "loop_b.stl": (0.50, 0.070),
    "loop_c.stl": (0.55, 0.078),
}


def leaning_loop(lean_rad: float, bar_height_m: float) -> trimesh.Trimesh:
    """A C-shaped loop, feet centred on the origin, leaning towards -y by ``lean_rad``.

    Built upright with legs of length ``L`` (so the bar's inner edge ends ``bar_height_m`` up after
    the tilt), rotated about x and cut at ``z = 0``; the passage through it runs along y.
    """
    h, w = SPAN_M / 2, LEG_M / 2
    length_m = bar_height_m / np.cos(lean_rad) + w * np.tan(lean_rad)
    outer = h + LEG_M
    parts = [
        box_between([-outer, -w, -LEG_M], [-h, w, length_m]),  # leg, reaching below the board
        box_between([h, -w, -LEG_M], [outer, w, length_m]),
        box_between([-outer, -w, length_m], [outer, w, length_m + LEG_M]),  # bar
    ]
    loop = union(parts)
    loop.apply_transform(trimesh.transformations.rotation_matrix(lean_rad, [1.0, 0.0, 0.0]))
    keep = box_between([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0])
    return trimesh.boolean.intersection([loop, keep], engine="manifold")


def polyline(waypoints_m: list[tuple[float, ...]], spacing_m: float = 0.01) -> np.ndarray:
    """Points about every ``spacing_m`` along the waypoints, which are kept (same length).

    Waypoints are ``(x, y)`` on the board (at cable height) or ``(x, y, z)`` [m].
    """
    pts = np.array([(*p, CABLE_Z_M) if len(p) == 2 else p for p in waypoints_m], dtype=float)
    s = arc_lengths(pts)
    even = np.linspace(0.0, s[-1], max(2, round(s[-1] / spacing_m) + 1))
    gap = np.abs(even[:, None] - s[None, :]).min(axis=1)
    t = np.sort(np.concatenate([s, even[gap > 0.2 * spacing_m]]))  # waypoints always kept
    return np.column_stack([np.interp(t, s, pts[:, k]) for k in range(3)])


def arc_lengths(points_m: np.ndarray) -> np.ndarray:
    """Arc length at each point of a polyline [m]."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points_m, axis=0), axis=1))])


def cut(points_m: np.ndarray, length_m: float) -> np.ndarray:
    """The polyline cut at ``length_m``, or its last segment extended to it."""
    s = arc_lengths(points_m)
    if length_m >= s[-1]:
        step = points_m[-1] - points_m[-2]
        end = points_m[-1] + step / np.linalg.norm(step) * (length_m - s[-1])
        return np.vstack([points_m[:-1], end])
    k = int(np.searchsorted(s, length_m))
    end = np.array([np.interp(length_m, s, points_m[:, i]) for i in range(3)])
    return np.vstack([points_m[:k], end])


#: Hand-laid cables (board = world frame here): see README.md for what each does.
CABLES: dict[str, list[tuple[float, ...]]] = {
    # round loop_a on its west side, then east along the shelf's south side on the board
    "cables/current.csv": [
        (-0.08, -0.145),
        (-0.125, -0.10),
        (-0.125, 0.0),
        (-0.03, 0.01),
        (0.04, 0.01),
    ],
    # north through loop_a (under its leaning bar), then under the shelf and out east
    "cables/goal.csv": [
        (-0.08, -0.145),
        (-0.08, -0.02),
        (-0.03, 0.01),
        (-0.03, 0.08),
        (0.04, 0.08),
    ],
    "goals/loop_b_through.csv": [
        (0.14, -0.13),
        (0.06, -0.12),
        (0.06, 0.0),
        (0.025, 0.08),
        (-0.145, 0.08),
    ],
    "goals/loop_c_through.csv": [
        (0.02, -0.14),
        (0.02, 0.08),
        (0.145, 0.08),
        (0.145, 0.13),
    ],
    # from the shelf top, round the block's west side, over the shelf's south edge (draped round
    # it at 3.5 mm), down to the board and south through loop_a
    "goals/shelf_drape.csv": [
        (-0.04, 0.11, SHELF_TOP_M + CABLE_Z_M),
        (-0.09, 0.11, SHELF_TOP_M + CABLE_Z_M),
        (-0.09, 0.05, SHELF_TOP_M + CABLE_Z_M),
        *[
            (
                -0.09,
                SHELF_EDGE_Y_M - 0.0035 * np.sin(a),
                SHELF_TOP_M + 0.0035 * np.cos(a),
            )
            for a in np.linspace(0.0, np.pi / 2, 7)
        ],
        (-0.09, SHELF_EDGE_Y_M - 0.0035, 0.02),
        (-0.09, 0.012, CABLE_Z_M),
        (-0.08, 0.0),
        (-0.08, -0.145),
    ],
}


def main() -> None:
    """Write the loops' STL files, the cables and the goals next to this file."""
    for name, (lean_rad, bar_height_m) in LOOPS.items():
        mesh = leaning_loop(lean_rad, bar_height_m)
        assert mesh.is_watertight and mesh.volume > 0, name
        mesh.export(HERE / name)
    goal = polyline(CABLES["cables/goal.csv"])
    current = polyline(cut(polyline(CABLES["cables/current.csv"]), arc_lengths(goal)[-1]))
    for name, waypoints in CABLES.items():
        points = {"cables/current.csv": current, "cables/goal.csv": goal}.get(name)
        points = polyline(waypoints) if points is None else points
        path = HERE / name
        path.parent.mkdir(exist_ok=True)
        header = f"# x_m,y_m,z_m (world frame); rack {path.stem}, made by make_rack.py\nx,y,z"
        np.savetxt(path, points, fmt="%.5f", delimiter=",", header=header, comments="")


if __name__ == "__main__":
    main()
