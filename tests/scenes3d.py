"""Small genuinely 3-D scenes written by tests: leaning loops, a stacked fixture, a roofed channel.

Each builder writes a scene folder (``scene.toml`` plus STL meshes) and returns its path, so a
test loads it as a user would. The scenes are small so that the coacd backend stays quick.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from polyroute.primitives import box_between, union

#: How far the loops lean from the vertical [rad].
LEAN_RAD = 0.5


def leaning_loop_mesh(
    *,
    span_m: float = 0.03,
    height_m: float = 0.03,
    leg_m: float = 0.006,
    bar_m: float = 0.006,
    depth_m: float = 0.006,
    lean_rad: float = LEAN_RAD,
) -> trimesh.Trimesh:
    """A C-shaped loop (two legs and a bar) leaning ``lean_rad`` towards +y, cut at ``z = 0``.

    The legs stand at ``x = +-(span_m + leg_m) / 2``; with the board the loop closes a ring.
    """
    half, y = span_m / 2, depth_m / 2
    sink = depth_m  # legs reach below the board before the tilt, then are cut flat
    parts = [
        box_between([-half - leg_m, -y, -sink], [-half, y, height_m]),
        box_between([half, -y, -sink], [half + leg_m, y, height_m]),
        box_between([-half - leg_m, -y, height_m - bar_m], [half + leg_m, y, height_m]),
    ]
    loop = union(parts)
    loop.apply_transform(trimesh.transformations.rotation_matrix(-lean_rad, [1.0, 0.0, 0.0]))
    keep = box_between([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0])
    return trimesh.boolean.intersection([loop, keep], engine="manifold")


def _box(name: str, lo: list[float], hi: list[float], *, tunnel: bool = False) -> str:
    lo_a, hi_a = np.asarray(lo), np.asarray(hi)
    centre = (lo_a + hi_a) / 2
    size = hi_a - lo_a
    return (
        f'[[fixtures]]\nname = "{name}"\ntype = "box"\n'
        f"position_m = [{centre[0]:.6f}, {centre[1]:.6f}, {lo_a[2]:.6f}]\n"
        f"size_m = [{size[0]:.6f}, {size[1]:.6f}, {size[2]:.6f}]\n"
        + ("tunnel = true\n" if tunnel else "")
    )


def _header(name: str, size_m: tuple[float, float], height_m: float) -> str:
    return (
        f'name = "{name}"\n\n[board]\nsize_m = [{size_m[0]}, {size_m[1]}]\nthickness_m = 0.01\n\n'
        f"[work_volume]\nheight_m = {height_m}\n\n"
    )


def write_leaning_loops(folder: Path) -> Path:
    """Two leaning loops: one leaning towards +y, one turned a quarter and leaning towards -x.

    Returns the folder. Loop ``loop_y`` stands at (-0.025, -0.01), ``loop_x`` at (0.03, 0.0).
    """
    folder.mkdir(parents=True, exist_ok=True)
    leaning_loop_mesh().export(folder / "loop.stl")
    text = _header("leaning_loops", (0.11, 0.08), 0.04)
    for name, xy, yaw in (("loop_y", (-0.025, -0.01), 0.0), ("loop_x", (0.03, 0.0), np.pi / 2)):
        text += (
            f'[[fixtures]]\nname = "{name}"\ntype = "mesh"\nfile = "loop.stl"\n'
            f"position_m = [{xy[0]}, {xy[1]}, 0.0]\nrpy_rad = [0.0, 0.0, {yaw:.12f}]\n\n"
        )
    (folder / "scene.toml").write_text(text)
    return folder


#: Top of the slab of the stacked fixture [m].
SLAB_TOP_M = 0.008


def write_stacked_and_covered(folder: Path) -> Path:
    """A slab with a block on it and a plate on the block (overhanging the slab), and a channel
    of two walls covered by a roof plate resting on them. Primitives only.
    """
    folder.mkdir(parents=True, exist_ok=True)
    s = SLAB_TOP_M
    text = _header("stacked_covered", (0.11, 0.07), 0.04)
    fixtures = [
        _box("slab", [-0.05, -0.025, 0.0], [-0.01, 0.025, s]),
        _box("block", [-0.036, -0.006, s], [-0.024, 0.006, s + 0.012]),
        _box("plate", [-0.045, -0.015, s + 0.012], [-0.015, 0.015, s + 0.016]),
        _box("wall_s", [0.01, -0.016, 0.0], [0.05, -0.012, 0.012]),
        _box("wall_n", [0.01, 0.012, 0.0], [0.05, 0.016, 0.012]),
        _box("roof", [0.01, -0.016, 0.012], [0.05, 0.016, 0.016]),
    ]
    (folder / "scene.toml").write_text(text + "\n".join(fixtures))
    return folder


#: Width of the gaps between the near-miss fixtures: far too narrow for a cable [m].
NEAR_MISS_GAP_M = 3e-4


def write_near_misses(folder: Path) -> Path:
    """Fixtures that almost touch: two posts-as-boxes a slot of 0.3 mm apart, a tall block 0.3 mm
    from a low step, and a roof plate whose edge stops 0.3 mm short of a wall's. Primitives only:
    the gaps are real geometry that no cable fits into, so no cell may be that thin.
    """
    folder.mkdir(parents=True, exist_ok=True)
    g = NEAR_MISS_GAP_M
    text = _header("near_misses", (0.11, 0.07), 0.04)
    fixtures = [
        _box("slot_a", [-0.045, -0.02, 0.0], [-0.035, 0.02, 0.03]),
        _box("slot_b", [-0.035 + g, -0.02, 0.0], [-0.025, 0.02, 0.03]),
        _box("tall", [-0.005, -0.02, 0.0], [0.005, 0.0, 0.03]),
        _box("step", [0.005 + g, -0.02, 0.0], [0.02, 0.0, 0.005]),
        _box("wall", [0.025, 0.005, 0.0], [0.045, 0.009, 0.015]),
        _box("roof", [0.025, 0.009 + g, 0.015], [0.045, 0.03, 0.019]),
        _box("wall_far", [0.025, 0.026, 0.0], [0.045, 0.03, 0.015]),
    ]
    (folder / "scene.toml").write_text(text + "\n".join(fixtures))
    return folder


#: The short post under the shelf of :func:`write_shelf_over_a_post`: centre and height [m].
SHORT_POST_XY_M, SHORT_POST_HEIGHT_M = (0.0, 0.0), 0.02


def write_shelf_over_a_post(folder: Path) -> Path:
    """A tunnel shelf 40 mm up on four corner posts, with a short post under its middle: a cable
    under the shelf passes the short post on one side or the other (or over its top)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = _header("shelf_over_a_post", (0.16, 0.12), 0.07)
    fixtures = [_box("shelf", [-0.05, -0.035, 0.04], [0.05, 0.035, 0.046], tunnel=True)]
    for name, x, y in (("sw", -0.045, -0.03), ("se", 0.045, -0.03), ("nw", -0.045, 0.03)):
        fixtures.append(
            _box(f"post_{name}", [x - 0.004, y - 0.004, 0.0], [x + 0.004, y + 0.004, 0.04])
        )
    fixtures.append(_box("post_ne", [0.041, 0.026, 0.0], [0.049, 0.034, 0.04]))
    x, y = SHORT_POST_XY_M
    h = SHORT_POST_HEIGHT_M
    fixtures.append(_box("short_post", [x - 0.006, y - 0.006, 0.0], [x + 0.006, y + 0.006, h]))
    (folder / "scene.toml").write_text(text + "\n".join(fixtures))
    return folder
