"""Independent checks of a decomposition against the fixture meshes (issue 13, item 6).

Plain helpers, no tests: ``tests/test_audit.py`` and ``benchmarks/audit_decompositions.py`` call
them. Ground truth comes from the scene's watertight fixture meshes alone, never from the fixture
pieces, tolerances or checks of polyroute: a point is inside a fixture when its generalised
winding number is above 1/2, "material straight above" is an upward ray crossing a fixture
triangle, a cell is the convex hull of its own vertices (its planes recomputed here). trimesh's
``contains`` and ray intersector would need ``rtree`` (or ``embreex``), which is not a
dependency of the project, so the same tests are spelt out here with numpy.

Crafted cable pairs (:func:`cable_pairs`) are ``(name, cable_a, cable_b, must_differ)``, world
frame: pairs on the two sides of a fixture (must encode differently) and pairs that differ by a
wiggle or a detour inside free space (must encode the same).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from polyroute.decomposition import Decomposition
from polyroute.errors import PolyrouteError
from polyroute.scene import WorkCell
from polyroute.transforms import transform_points

#: A cell straddles when it reaches deeper than this into a fixture [m] ...
STRADDLE_DEPTH_M = 1e-3
#: ... or when at least this fraction of it lies inside one, deeper than
#: :data:`SURFACE_NOISE_M` (material closer than that to a fixture's surface is rounding: the
#: float32 vertices of mesh pieces, a sliver lying along a face).
STRADDLE_FRACTION = 0.01
SURFACE_NOISE_M = 1e-4
#: Cells thinner than this are slivers [m] (issue 13, item 1).
THIN_CELL_M = 1e-3
#: Free points within this distance of their cell's boundary, or (across the up direction) of
#: the edge of a fixture's shadow, are not used for tunnel flags [m].
BOUNDARY_MARGIN_M = 1e-4
#: Points farther than this outside every cell are uncovered [m].
COVER_TOL_M = 1e-6
#: Target for the uncovered fraction of the free volume (issue 13, item 6).
UNCOVERED_TARGET = 1e-3

_CHUNK = 4096  # points per vectorised block against a mesh's triangles

CablePair = tuple[str, np.ndarray, np.ndarray, bool]


# --- points against meshes ---------------------------------------------------------------------


def winding_numbers(mesh: trimesh.Trimesh, points_m: np.ndarray) -> np.ndarray:
    """Generalised winding number of a closed mesh at each point (1 inside, 0 outside).

    The sum of the solid angles of the triangles seen from the point over 4 pi (the formula of
    Van Oosterom and Strackee); exact for watertight outward-wound meshes.
    """
    tri = np.asarray(mesh.triangles, dtype=float)
    out = np.zeros(len(points_m))
    for start in range(0, len(points_m), _CHUNK):
        p = points_m[start : start + _CHUNK, None, None, :]
        a, b, c = (tri[None, :, k, :] - p[:, :, 0, :] for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("ptk,ptk->pt", a, b) * lc
            + np.einsum("ptk,ptk->pt", a, c) * lb
            + np.einsum("ptk,ptk->pt", b, c) * la
        )
        out[start : start + _CHUNK] = 2.0 * np.arctan2(det, den).sum(axis=1) / (4.0 * np.pi)
    return out


def inside_mesh(mesh: trimesh.Trimesh, points_m: np.ndarray) -> np.ndarray:
    """Mask of the points inside a watertight mesh (bounding-box culled winding numbers)."""
    points_m = np.asarray(points_m, dtype=float).reshape(-1, 3)
    lo, hi = mesh.bounds
    near = np.all((points_m >= lo) & (points_m <= hi), axis=1)
    inside = np.zeros(len(points_m), dtype=bool)
    if near.any():
        inside[near] = winding_numbers(mesh, points_m[near]) > 0.5
    return inside


def inside_any(meshes: list[trimesh.Trimesh], points_m: np.ndarray) -> np.ndarray:
    """Mask of the points inside at least one of the meshes."""
    points_m = np.asarray(points_m, dtype=float).reshape(-1, 3)
    inside = np.zeros(len(points_m), dtype=bool)
    for mesh in meshes:
        todo = ~inside
        inside[todo] = inside_mesh(mesh, points_m[todo])
    return inside


def distance_to_surface_m(mesh: trimesh.Trimesh, points_m: np.ndarray) -> np.ndarray:
    """Distance from each point to the mesh surface [m] (every point against every triangle)."""
    tri = np.asarray(mesh.triangles, dtype=float)
    out = np.empty(len(points_m))
    step = max(1, _CHUNK // len(tri))
    for start in range(0, len(points_m), step):
        p = points_m[start : start + step]
        pairs = np.repeat(p, len(tri), axis=0)
        closest = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)), pairs)
        d = np.linalg.norm(closest - pairs, axis=1).reshape(len(p), len(tri))
        out[start : start + step] = d.min(axis=1)
    return out


def material_above(
    meshes: list[trimesh.Trimesh], points_m: np.ndarray, up: np.ndarray
) -> np.ndarray:
    """Mask of the points whose ray along ``up`` (unit) crosses a triangle of some mesh."""
    points_m = np.asarray(points_m, dtype=float).reshape(-1, 3)
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    hit = np.zeros(len(points_m), dtype=bool)
    for mesh in meshes:
        tri = np.asarray(mesh.triangles, dtype=float)
        for start in range(0, len(points_m), _CHUNK):
            p = points_m[start : start + _CHUNK]
            hit[start : start + _CHUNK] |= _ray_hits(tri, p, up)
    return hit


def _ray_hits(tri: np.ndarray, origins: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Moller-Trumbore: does the ray from each origin along ``direction`` cross a triangle."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pvec = np.cross(direction, e2)
    det = np.einsum("tk,tk->t", e1, pvec)
    keep = np.abs(det) > 1e-18  # triangles parallel to the ray
    e1, e2, pvec, det, a = e1[keep], e2[keep], pvec[keep], det[keep], tri[keep, 0]
    tvec = origins[:, None, :] - a[None]
    u = np.einsum("ptk,tk->pt", tvec, pvec) / det
    qvec = np.cross(tvec, e1[None])
    v = np.einsum("k,ptk->pt", direction, qvec) / det
    t = np.einsum("ptk,tk->pt", qvec, e2) / det
    return np.any((u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0), axis=1)


# --- cells, from their vertices ----------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CellHull:
    """A cell rebuilt from its vertices: outward unit planes ``n . p + d <= 0`` and tetrahedra."""

    planes: np.ndarray  # (H, 4)
    tetrahedra: np.ndarray  # (T, 4, 3), a fan from an interior point
    volume_m3: float

    def values(self, points_m: np.ndarray) -> np.ndarray:
        """Largest plane value per point: < 0 inside (minus the distance to the nearest face)."""
        return (points_m @ self.planes[:, :3].T + self.planes[:, 3]).max(axis=1)


def cell_hull(vertices_m: np.ndarray) -> CellHull | None:
    """The convex hull of a cell's vertices, or ``None`` for a flat (zero-volume) cell."""
    try:
        hull = ConvexHull(np.asarray(vertices_m, dtype=float))
    except QhullError:
        return None
    inner = hull.points[hull.vertices].mean(axis=0)
    corners = [hull.points[hull.simplices[:, k]] for k in range(3)]
    tets = np.stack([np.broadcast_to(inner, corners[0].shape), *corners], axis=1)
    return CellHull(planes=hull.equations, tetrahedra=tets, volume_m3=float(hull.volume))


def sample_in_hull(hull: CellHull, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` points drawn uniformly inside the cell (tetrahedra chosen by volume)."""
    a, b, c, d = (hull.tetrahedra[:, k] for k in range(4))
    vol = np.abs(np.einsum("tk,tk->t", b - a, np.cross(c - a, d - a)))
    pick = rng.choice(len(vol), size=count, p=vol / vol.sum())
    s, t, u = rng.random((3, count))
    # fold the unit cube onto the unit simplex (Rocchini and Cignoni)
    fold = s + t > 1
    s[fold], t[fold] = 1 - s[fold], 1 - t[fold]
    fold = t + u > 1
    t[fold], u[fold] = 1 - u[fold], 1 - s[fold] - t[fold]
    fold = s + t + u > 1
    s[fold], u[fold] = 1 - t[fold] - u[fold], s[fold] + t[fold] + u[fold] - 1
    w = 1 - s - t - u
    tet = hull.tetrahedra[pick]
    return (
        w[:, None] * tet[:, 0]
        + s[:, None] * tet[:, 1]
        + t[:, None] * tet[:, 2]
        + (u[:, None] * tet[:, 3])
    )


def hulls(decomposition: Decomposition) -> list[CellHull | None]:
    """Every cell rebuilt from its vertices (in cell order)."""
    return [cell_hull(cell.vertices_m) for cell in decomposition.cells]


def locate(
    cell_hulls: list[CellHull | None], points_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Deepest cell holding each point and its plane value (``-1`` and ``inf`` for none)."""
    best = np.full(len(points_m), np.inf)
    index = np.full(len(points_m), -1)
    for k, hull in enumerate(cell_hulls):
        if hull is None:
            continue
        values = hull.values(points_m)
        better = values < best
        best[better], index[better] = values[better], k
    return index, best


def min_width_m(vertices_m: np.ndarray) -> float:
    """Smallest distance between two parallel supporting planes, over the hull's face normals."""
    hull = cell_hull(vertices_m)
    if hull is None:
        return 0.0
    proj = vertices_m @ hull.planes[:, :3].T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


# --- the checks --------------------------------------------------------------------------------


@dataclass(frozen=True)
class CellStraddle:
    """How much of one cell lies inside the fixtures, by sampling."""

    cell: int
    label: str
    volume_m3: float
    fraction_inside: float
    max_depth_m: float
    fixture: str = ""  # the fixture holding most of the samples inside one

    @property
    def straddles(self) -> bool:
        """A substantial part of the cell is fixture material."""
        if self.max_depth_m >= STRADDLE_DEPTH_M:
            return True
        return self.fraction_inside >= STRADDLE_FRACTION and self.max_depth_m >= SURFACE_NOISE_M


def straddle(
    scene: WorkCell,
    decomposition: Decomposition,
    *,
    points_per_cell: int = 2000,
    depth_points: int = 200,
    seed: int = 0,
) -> list[CellStraddle]:
    """Per cell: the fraction of uniform samples inside a fixture mesh and the deepest of them."""
    rng = np.random.default_rng(seed)
    meshes = scene.fixture_meshes_world()
    names = [f.name for f in scene.fixtures]
    rows = []
    for k, (cell, hull) in enumerate(zip(decomposition.cells, hulls(decomposition), strict=True)):
        if hull is None:
            rows.append(CellStraddle(k, cell.label, 0.0, 0.0, 0.0))
            continue
        points = sample_in_hull(hull, points_per_cell, rng)
        inside = np.zeros(len(points), dtype=bool)
        depth, most, holder = 0.0, 0, ""
        for name, mesh in zip(names, meshes, strict=True):
            here = inside_mesh(mesh, points)
            if here.any():
                deep = points[here][:depth_points]
                depth = max(depth, float(distance_to_surface_m(mesh, deep).max()))
                if here.sum() > most:
                    most, holder = int(here.sum()), name
            inside |= here
        fraction = float(inside.mean())
        rows.append(CellStraddle(k, cell.label, hull.volume_m3, fraction, depth, holder))
    return rows


def free_part_pieces(
    scene: WorkCell, decomposition: Decomposition, cell: int, *, step_m: float = 1e-3
) -> int:
    """Connected pieces of a cell's free part on a grid 3 mm above the cell's floor.

    For backends whose cells hold fixture material at their corners (``corners``): the free
    part must be one piece. Free means outside every fixture mesh; 8-connected on the grid;
    pieces of fewer than 4 grid points (a sharp corner) are noise. Board-frame grid.
    """
    vertices = transform_points(
        np.linalg.inv(scene.T_world_board), decomposition.cells[cell].vertices_m
    )
    hull = cell_hull(vertices)
    if hull is None:
        return 0
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    xs = np.arange(lo[0] + step_m / 2, hi[0], step_m)
    ys = np.arange(lo[1] + step_m / 2, hi[1], step_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    z = min(lo[2] + 0.003, (lo[2] + hi[2]) / 2)
    points = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
    free = hull.values(points) < -1e-6
    free[free] = ~inside_any([f.mesh_board for f in scene.fixtures], points[free])
    labels, count = ndimage.label(free.reshape(gx.shape), structure=np.ones((3, 3)))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)[1:]
    return int(np.count_nonzero(sizes >= 4))


def free_samples(scene: WorkCell, count: int, seed: int = 0) -> np.ndarray:
    """Uniform samples of the work volume outside every fixture mesh, world frame."""
    lo, hi = scene.work_bounds_board
    board = np.random.default_rng(seed).uniform(lo, hi, size=(count, 3))
    board = board[~inside_any([f.mesh_board for f in scene.fixtures], board)]
    return transform_points(scene.T_world_board, board)


def uncovered_fraction(
    decomposition: Decomposition, free_points_m: np.ndarray, cell_hulls: list | None = None
) -> float:
    """Fraction of the free sample points that lie in no cell."""
    _, value = locate(cell_hulls or hulls(decomposition), free_points_m)
    return float(np.mean(value > COVER_TOL_M))


@dataclass(frozen=True)
class TunnelFlags:
    """Tunnel flags against ray casting: disagreements among the free points checked."""

    errors: int
    checked: int
    missed: int  # material above, cell not a tunnel
    spurious: int  # nothing above, cell a tunnel
    wrong_cells: tuple[int, ...]


def tunnel_flags(
    scene: WorkCell,
    decomposition: Decomposition,
    free_points_m: np.ndarray,
    cell_hulls: list | None = None,
) -> TunnelFlags:
    """Compare "fixture material straight above" (upward ray) with the flag of the point's cell.

    Points in no cell, within :data:`BOUNDARY_MARGIN_M` of their cell's boundary, or that many
    from the edge of a fixture's shadow (rays moved that far sideways disagree) are left out.
    Up is the board's normal.
    """
    index, value = locate(cell_hulls or hulls(decomposition), free_points_m)
    keep = (index >= 0) & (value < -BOUNDARY_MARGIN_M)
    points, index = free_points_m[keep], index[keep]
    up = scene.T_world_board[:3, 2]
    meshes = scene.fixture_meshes_world()
    above = material_above(meshes, points, up)
    clear = np.ones(len(points), dtype=bool)
    for side in (scene.T_world_board[:3, 0], scene.T_world_board[:3, 1]):
        for sign in (-1.0, 1.0):
            clear &= material_above(meshes, points + sign * BOUNDARY_MARGIN_M * side, up) == above
    points, index, above = points[clear], index[clear], above[clear]
    flags = np.array([decomposition.cells[k].is_tunnel for k in index], dtype=bool)
    wrong = above != flags
    return TunnelFlags(
        errors=int(wrong.sum()),
        checked=int(len(points)),
        missed=int(np.count_nonzero(above & ~flags)),
        spurious=int(np.count_nonzero(~above & flags)),
        wrong_cells=tuple(sorted({int(k) for k in index[wrong]})),
    )


def min_widths_m(decomposition: Decomposition) -> np.ndarray:
    """Minimum width of every cell [m] (face normals, an upper bound of the true width)."""
    return np.array([min_width_m(cell.vertices_m) for cell in decomposition.cells])


def thin_cells(decomposition: Decomposition, min_width: float = THIN_CELL_M) -> int:
    """Number of cells thinner than ``min_width`` [m]."""
    return int(np.count_nonzero(min_widths_m(decomposition) < min_width))


# --- crafted cable pairs -----------------------------------------------------------------------


def cable_clearance_m(scene: WorkCell, cable_m: np.ndarray, spacing_m: float = 0.002) -> float:
    """Smallest distance from the cable's centre line to a fixture surface; < 0 inside one."""
    seg = np.linalg.norm(np.diff(cable_m, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], max(2, int(s[-1] / spacing_m) + 1))
    points = np.column_stack([np.interp(t, s, cable_m[:, k]) for k in range(3)])
    clearance = np.inf
    for mesh in scene.fixture_meshes_world():
        lo, hi = mesh.bounds
        near = np.all((points > lo - 0.02) & (points < hi + 0.02), axis=1)
        if not near.any():
            continue
        d = distance_to_surface_m(mesh, points[near])
        d[inside_mesh(mesh, points[near])] *= -1
        clearance = min(clearance, float(d.min()))
    return clearance


def _world(scene: WorkCell, points_board: list[tuple[float, ...]], z_m: float) -> np.ndarray:
    """Board-frame waypoints ``(x, y)`` (at ``z_m``) or ``(x, y, z)``, in the world frame."""
    pts = np.array([(*p, z_m) if len(p) == 2 else p for p in points_board], dtype=float)
    return transform_points(scene.T_world_board, pts)


def _centre(scene: WorkCell, name: str) -> np.ndarray:
    """Board-frame centre of a fixture's bounding box."""
    return scene.fixture(name).mesh_board.bounds.mean(axis=0)


def _sides_of_post(scene: WorkCell, name: str, outward_x: float, z_m: float) -> list[CablePair]:
    """A cable past a post on its outer side, on its inner side, and with a wiggle outside."""
    bounds = scene.fixture(name).mesh_board.bounds
    x, y = bounds.mean(axis=0)[:2]
    r = (bounds[1, 0] - bounds[0, 0]) / 2 + z_m + 0.004
    ends = [(x + outward_x * 0.02, y - 0.03), (x + outward_x * 0.02, y + 0.03)]

    def past(offset_m: float, wiggle_m: float = 0.0) -> np.ndarray:
        via = [(x + offset_m + wiggle_m, y - 0.012), (x + offset_m, y + 0.012)]
        return _world(scene, [ends[0], *via, ends[1]], z_m)

    outer, inner = past(outward_x * r), past(-outward_x * r)
    wiggle = past(outward_x * r, outward_x * 0.005)
    return [
        (f"{name}: outer vs inner side", outer, inner, True),
        (f"{name}: outer side vs a wiggle there", outer, wiggle, False),
    ]


def _loop_pairs(scene: WorkCell, name: str, z_m: float) -> list[CablePair]:
    """Through a leaning loop (under its bar) against around it, and wiggles of each.

    The loop's pose comes from its mesh: the feet are its vertices on the board, it leans
    towards its top (local -y), its legs stand across the passage (local x).
    """
    vertices = scene.fixture(name).mesh_board.vertices
    foot = vertices[vertices[:, 2] < 1e-6, :2].mean(axis=0)
    lean = vertices[vertices[:, 2] > vertices[:, 2].max() - 1e-6, :2].mean(axis=0) - foot
    ey = -lean / np.linalg.norm(lean)
    rot = np.column_stack([[ey[1], -ey[0]], ey])  # local (x, y) -> board (x, y)
    local = (vertices[:, :2] - foot) @ rot
    reach, half = -local[:, 1].min(), np.abs(local[:, 0]).max()

    def world(local_xy: list[tuple[float, float]]) -> np.ndarray:
        return _world(scene, [tuple(foot + rot @ np.asarray(p)) for p in local_xy], z_m)

    start, end = (0.0, 0.03), (0.0, -reach - 0.01)
    side = -(half + 0.015)
    through = world([start, end])
    wiggled = world([start, (0.008, 0.0), (-0.008, -reach / 2), end])
    around = world([start, (side, 0.0), (side, -reach), end])
    detour = world([start, (side - 0.01, 0.005), (side, -reach / 2), (side, -reach), end])
    return [
        (f"{name}: through vs around", through, around, True),
        (f"{name}: through vs a wiggle through", through, wiggled, False),
        (f"{name}: around vs a wider detour around", around, detour, False),
    ]


def rack_cable_pairs(scene: WorkCell) -> list[CablePair]:
    """Crafted pairs for the rack: sides of each post, over/under the shelf, through/around
    each loop, sides of the block on the shelf, and wiggles and detours in free space."""
    z = scene.cable_radius_m
    pairs: list[CablePair] = []
    for name in ("post_sw", "post_nw"):
        pairs += _sides_of_post(scene, name, -1.0, z)
    for name in ("post_se", "post_ne"):
        pairs += _sides_of_post(scene, name, 1.0, z)
    shelf = scene.fixture("shelf").mesh_board.bounds
    top = shelf[1, 2] + z
    y = 0.105
    x0, x1 = shelf[0, 0] - 0.015, shelf[1, 0] + 0.02
    under = _world(scene, [(x0, y), (x1, y)], z)
    over = _world(
        scene,
        [(x0, y, z), (x0 + 0.005, y, top + 0.006), (x1 - 0.01, y, top + 0.006), (x1, y, z)],
        z,
    )
    detour = _world(scene, [(x0, y), (x0 + 0.04, 0.06), (x1 - 0.04, 0.06), (x1, y)], z)
    pairs += [
        ("shelf: under vs over", under, over, True),
        ("shelf: under vs a detour under it", under, detour, False),
    ]
    block = scene.fixture("block").mesh_board.bounds
    bx, by = block.mean(axis=0)[:2]
    half_x = (block[1, 0] - block[0, 0]) / 2
    south, north = block[0, 1] - 0.012, block[1, 1] + 0.012
    west, east = bx - half_x - 0.012, bx + half_x + 0.012
    a = _world(scene, [(west, by), (west, south), (east, south), (east, by)], top)
    b = _world(scene, [(west, by), (west, north), (east, north), (east, by)], top)
    c = _world(
        scene, [(west, by), (west, south), (bx, south - 0.006), (east, south), (east, by)], top
    )
    pairs += [
        ("block on the shelf: south vs north side", a, b, True),
        ("block on the shelf: south side vs a wiggle there", a, c, False),
    ]
    for name in ("loop_a", "loop_b", "loop_c"):
        pairs += _loop_pairs(scene, name, z)
    flat = _world(scene, [(0.0, -0.13), (0.14, -0.13)], z)
    wavy = _world(
        scene, [(0.0, -0.13), (0.03, -0.12), (0.06, -0.14), (0.09, -0.12), (0.14, -0.13)], z
    )
    lifted = _world(
        scene, [(0.0, -0.13, z), (0.05, -0.13, 0.06), (0.1, -0.13, 0.06), (0.14, -0.13, z)], z
    )
    pairs += [
        ("open board: straight vs wavy", flat, wavy, False),
        ("open board: lying vs lifted", flat, lifted, False),
    ]
    return pairs


def nist_board_cable_pairs(scene: WorkCell) -> list[CablePair]:
    """Crafted pairs for nist_board: sides of each post, under/over a bridge, through/around a
    clip, and a wiggle."""
    z = scene.cable_radius_m
    pairs: list[CablePair] = []
    for fixture in scene.fixtures:
        if fixture.kind == "post":
            x = _centre(scene, fixture.name)[0]
            pairs += _sides_of_post(scene, fixture.name, -1.0 if x < 0 else 1.0, z)
    x, y = _centre(scene, "bridge_1")[:2]
    deck = scene.fixture("bridge_1").mesh_board.bounds[1, 2]
    under = _world(scene, [(x, y - 0.05), (x, y + 0.05)], z)
    over = _world(
        scene,
        [
            (x, y - 0.05, z),
            (x, y - 0.02, deck + 0.004),
            (x, y + 0.02, deck + 0.004),
            (x, y + 0.05, z),
        ],
        z,
    )
    wiggle = _world(
        scene, [(x, y - 0.05), (x + 0.006, y - 0.005), (x - 0.006, y + 0.005), (x, y + 0.05)], z
    )
    cx, cy = _centre(scene, "clip_1")[:2]
    base = scene.fixture("clip_1").params["base_m"]
    through = _world(scene, [(cx, cy - 0.05), (cx, cy + 0.05)], base + z)
    around = _world(scene, [(cx, cy - 0.05), (cx - 0.03, cy), (cx, cy + 0.05)], z)
    return pairs + [
        ("bridge_1: under vs over", under, over, True),
        ("bridge_1: under vs a wiggle under", under, wiggle, False),
        ("clip_1: through vs around", through, around, True),
    ]


def two_level_cable_pairs(scene: WorkCell) -> list[CablePair]:
    """Crafted pairs for two_level: sides of the tall posts and of the post on the platform,
    under/over the low bridge, through/around the L-shaped tunnel, and wiggles."""
    z = scene.cable_radius_m
    pairs = _sides_of_post(scene, "post_west", -1.0, z) + _sides_of_post(scene, "post_east", 1.0, z)
    top = scene.fixture("platform").mesh_board.bounds[1, 2] + z
    px, py = _centre(scene, "platform_post")[:2]
    west = _world(scene, [(px, py - 0.025), (px - 0.015, py), (px, py + 0.025)], top)
    east = _world(scene, [(px, py - 0.025), (px + 0.015, py), (px, py + 0.025)], top)
    x, y = _centre(scene, "low_bridge")[:2]
    deck = scene.fixture("low_bridge").mesh_board.bounds[1, 2]
    under = _world(scene, [(x, y - 0.04), (x, y + 0.04)], z)
    over = _world(
        scene,
        [
            (x, y - 0.04, z),
            (x, y - 0.015, deck + 0.004),
            (x, y + 0.015, deck + 0.004),
            (x, y + 0.04, z),
        ],
        z,
    )
    # the L: a channel along +x at y = -0.08 from x = -0.01, turning to +y at x = 0.05
    through = _world(scene, [(-0.03, -0.08), (0.05, -0.08), (0.05, -0.01)], z)
    around = _world(scene, [(-0.03, -0.08), (-0.03, -0.01), (0.05, -0.01)], z)
    wiggle = _world(scene, [(-0.03, -0.08), (0.02, -0.075), (0.045, -0.085), (0.05, -0.01)], z)
    return pairs + [
        ("platform_post: west vs east on the platform", west, east, True),
        ("low_bridge: under vs over", under, over, True),
        ("l_tunnel: through vs around", through, around, True),
        ("l_tunnel: through vs a wiggle through", through, wiggle, False),
    ]


_PAIRS: dict[str, Callable[[WorkCell], list[CablePair]]] = {
    "rack": rack_cable_pairs,
    "nist_board": nist_board_cable_pairs,
    "two_level": two_level_cable_pairs,
}


def cable_pairs(scene: WorkCell) -> list[CablePair]:
    """The crafted pairs of a scene known by name (none for other scenes)."""
    make = _PAIRS.get(scene.name)
    return make(scene) if make else []


@dataclass(frozen=True)
class PairResult:
    """One crafted pair encoded: right when the encodings differ exactly when they must."""

    name: str
    must_differ: bool
    right: bool
    detail: str


def check_pairs(graph: object, pairs: list[CablePair]) -> list[PairResult]:
    """Encode both cables of every pair; an encoding error makes the pair wrong."""
    from polyroute.encoding import encode

    out = []
    for name, a, b, must_differ in pairs:
        try:
            va, vb = encode(a, graph).vertices, encode(b, graph).vertices
        except PolyrouteError as exc:
            out.append(PairResult(name, must_differ, False, f"{type(exc).__name__}: {exc}"))
            continue
        differ = tuple(va) != tuple(vb)
        out.append(PairResult(name, must_differ, differ == must_differ, f"{va} | {vb}"))
    return out


# --- everything at once ------------------------------------------------------------------------


@dataclass(frozen=True)
class Audit:
    """Every check on one decomposition of one scene."""

    cells: int
    straddling: tuple[int, ...]  # cells with a substantial part inside a fixture
    split_free_parts: tuple[int, ...]  # cells_hold_fixtures: cells whose free part is not one piece
    uncovered: float
    tunnel: TunnelFlags
    thin: int
    pairs: tuple[PairResult, ...]

    @property
    def straddle_count(self) -> int:
        """Cells that straddle a fixture by the rule that applies to the backend."""
        return len(self.split_free_parts) + len(self.straddling)


def audit(
    scene: WorkCell,
    decomposition: Decomposition,
    graph: object,
    *,
    points_per_cell: int = 2000,
    free_points: int = 20000,
    seed: int = 0,
) -> Audit:
    """Run every check. Cells that hold fixture material by design (``cells_hold_fixtures``)
    are checked for a free part in one piece instead of for material."""
    holds = bool(decomposition.report.get("cells_hold_fixtures"))
    straddling: tuple[int, ...] = ()
    split: tuple[int, ...] = ()
    if holds:
        split = tuple(
            k
            for k in range(len(decomposition.cells))
            if free_part_pieces(scene, decomposition, k) > 1
        )
    else:
        rows = straddle(scene, decomposition, points_per_cell=points_per_cell, seed=seed)
        straddling = tuple(r.cell for r in rows if r.straddles)
    cell_hulls = hulls(decomposition)
    free = free_samples(scene, free_points, seed)
    return Audit(
        cells=len(decomposition.cells),
        straddling=straddling,
        split_free_parts=split,
        uncovered=uncovered_fraction(decomposition, free, cell_hulls),
        tunnel=tunnel_flags(scene, decomposition, free, cell_hulls),
        thin=thin_cells(decomposition),
        pairs=tuple(check_pairs(graph, cable_pairs(scene))),
    )
