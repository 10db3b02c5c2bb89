"""The layers of a scene, each one node under the viewer's root, switchable in the controls.

``board`` (board plate and fixtures, tunnel fixtures tinted), ``cells`` (translucent convex
cells, tunnel cells darker and outlined), ``graph`` (vertices at cell centroids, edges through
the portal centres, ``-1`` beside the board), ``cables/<name>`` (tubes of the cable radius) and
``plan`` (pick-to-place arrows coloured by action kind, fixed points as white spheres). Every
input is in the world frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from polyroute.sequences import OUTSIDE
from polyroute.viz import meshes
from polyroute.viz.colors import DEFAULT_PALETTE, Palette, cell_color

if TYPE_CHECKING:
    from polyroute.decomposition.base import ConvexCell
    from polyroute.graph import SpatialGraph
    from polyroute.manipulation import ManipulationPlan
    from polyroute.scene import WorkCell
    from polyroute.viz.viewer import SceneViewer


def _mesh(viewer: SceneViewer, path: str, mesh: meshes.Mesh, material: Any) -> None:
    vertices, faces = mesh
    geometry = viewer.meshcat.geometry.TriangularMeshGeometry(vertices, faces)
    viewer.set_object(path, geometry, material)


def _phong(viewer: SceneViewer, color: int, *, opacity: float = 1.0, **extra: Any) -> Any:
    return viewer.meshcat.geometry.MeshPhongMaterial(
        color=color, opacity=opacity, transparent=opacity < 1.0, **extra
    )


def _segments(viewer: SceneViewer, path: str, segments: np.ndarray, color: int) -> None:
    g = viewer.meshcat.geometry
    points = np.asarray(segments, dtype=np.float32).reshape(-1, 3).T
    viewer.set_object(
        path, g.LineSegments(g.PointsGeometry(points), g.LineBasicMaterial(color=color))
    )


def add_board(viewer: SceneViewer, scene: WorkCell, *, palette: Palette = DEFAULT_PALETTE) -> None:
    """Layer ``board``: the board plate and every fixture (``board/fixtures/<name>``)."""
    viewer.register_layer("board")
    size_x, size_y = scene.board_size_m
    g = viewer.meshcat.geometry
    viewer.set_object(
        "board/plate",
        g.Box([size_x, size_y, scene.board_thickness_m]),
        _phong(viewer, palette.board),
    )
    T_plate = scene.T_world_board @ _translation((0.0, 0.0, -scene.board_thickness_m / 2.0))
    viewer.set_transform("board/plate", T_plate)
    for fixture in scene.fixtures:
        mesh = fixture.mesh_board.copy().apply_transform(scene.T_world_board)
        color = palette.tunnel_fixture if fixture.tunnel else palette.fixture
        _mesh(
            viewer,
            f"board/fixtures/{fixture.name}",
            (mesh.vertices, mesh.faces),
            _phong(viewer, color),
        )


def add_cells(
    viewer: SceneViewer, cells: Iterable[ConvexCell], *, palette: Palette = DEFAULT_PALETTE
) -> None:
    """Layer ``cells``: cell ``k`` at ``cells/<k>``, translucent, one distinct colour each.

    Tunnel cells are darker, more opaque and outlined (``cells/<k>/outline``).
    """
    viewer.register_layer("cells")
    for k, cell in enumerate(cells):
        opacity = palette.tunnel_cell_opacity if cell.is_tunnel else palette.cell_opacity
        material = _phong(
            viewer, cell_color(k, tunnel=cell.is_tunnel), opacity=opacity, depthWrite=False
        )
        _mesh(viewer, f"cells/{k}", (cell.vertices_m, cell.faces), material)
        if cell.is_tunnel:
            edges = meshes.hull_edges(cell.vertices_m, cell.faces)
            _segments(viewer, f"cells/{k}/outline", edges, palette.tunnel_outline)


def vertex_positions(graph: SpatialGraph) -> dict[int, np.ndarray]:
    """Where each graph vertex is drawn: cell centroids, and ``-1`` beside the board."""
    positions = {k: np.asarray(c.centroid_m, dtype=float) for k, c in enumerate(graph.cells)}
    lo, hi = graph.work_bounds_board
    near = graph.T_world_board @ np.array([lo[0], (lo[1] + hi[1]) / 2.0, hi[2] / 2.0, 1.0])
    positions[OUTSIDE] = np.asarray(graph.outside_point(near[:3]), dtype=float)
    return positions


def add_graph(
    viewer: SceneViewer, graph: SpatialGraph, *, palette: Palette = DEFAULT_PALETTE
) -> None:
    """Layer ``graph``: ``vertices``, ``tunnel_vertices``, ``outside`` (``-1``) and ``edges``.

    An edge ``u-v`` is drawn as two segments, centroid of ``u`` -> portal centre -> centroid of
    ``v``, so it visibly passes through the face the cells share.
    """
    viewer.register_layer("graph")
    positions = vertex_positions(graph)
    plain = [p for v, p in positions.items() if v != OUTSIDE and not graph.is_tunnel(v)]
    tunnel = [p for v, p in positions.items() if v != OUTSIDE and graph.is_tunnel(v)]
    radius = palette.vertex_radius_m
    _mesh(
        viewer,
        "graph/vertices",
        meshes.spheres(plain, radius),
        _phong(viewer, palette.graph_vertex),
    )
    if tunnel:
        _mesh(
            viewer,
            "graph/tunnel_vertices",
            meshes.spheres(tunnel, radius * 1.4),
            _phong(viewer, palette.tunnel_vertex),
        )
    _mesh(
        viewer,
        "graph/outside",
        meshes.spheres([positions[OUTSIDE]], radius * 2.5),
        _phong(viewer, palette.outside_vertex),
    )
    segments = []
    for (u, v), portal in sorted(graph.portals.items()):
        centre = np.asarray(portal.centre_m, dtype=float)
        segments.append((positions[u], centre))
        segments.append((centre, positions[v]))
    if segments:
        _segments(viewer, "graph/edges", np.array(segments), palette.graph_edge)


def add_cable(
    viewer: SceneViewer,
    name: str,
    points_m: np.ndarray,
    *,
    radius_m: float,
    color: int,
    opacity: float = 1.0,
    layer: str = "cables",
) -> None:
    """Layer ``cables/<name>``: a tube of ``radius_m`` along the cable points (N, 3)."""
    viewer.register_layer(f"{layer}/{name}")
    material = _phong(viewer, color, opacity=opacity)
    _mesh(viewer, f"{layer}/{name}", meshes.tube(points_m, radius_m), material)


def add_plan(
    viewer: SceneViewer,
    plan: ManipulationPlan,
    *,
    lift_m: float = 0.004,
    palette: Palette = DEFAULT_PALETTE,
) -> None:
    """Layer ``plan``: per step the gripper's path pick -> via points -> place.

    At ``plan/<phase>/<step name>``: a tube through the via points ending in an arrow at the
    place, lifted by ``lift_m`` so it shows above the cable; the points helper grippers may hold
    (``hold_m`` of every step) are white spheres at ``plan/held``.
    """
    viewer.register_layer("plan")
    lift = np.array([0.0, 0.0, lift_m])
    held: list[np.ndarray] = []
    radius = palette.arrow_radius_m
    for step in plan.steps:
        path = [step.pick.position_m, *step.via_m, step.place.position_m]
        path_m = _distinct(np.asarray(path, dtype=float).reshape(-1, 3) + lift)
        parts = [meshes.arrow(path_m[-2 if len(path_m) > 1 else -1], path_m[-1], radius)]
        if len(path_m) > 2:
            parts.insert(0, meshes.tube(path_m[:-1], radius))
        material = _phong(viewer, palette.step_color(step.phase))
        _mesh(viewer, f"plan/{step.phase}/{_safe(step.name)}", meshes.concatenate(parts), material)
        held.extend(np.asarray(p, dtype=float) for p in step.hold_m)
    if held:
        unique = np.unique(np.round(np.array(held), 6), axis=0)
        material = _phong(viewer, palette.fixed_point, emissive=0x444444)
        _mesh(
            viewer,
            "plan/held",
            meshes.spheres(unique + lift, palette.fixed_point_radius_m),
            material,
        )


def _distinct(points_m: np.ndarray) -> np.ndarray:
    """``points_m`` without points that repeat the one before (a via point at the pick)."""
    keep = np.ones(len(points_m), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points_m, axis=0), axis=1) > 1e-9
    return points_m[keep]


def _safe(name: str) -> str:
    return name.replace("/", "_").replace(" ", "_") or "step"


def _translation(xyz: tuple[float, float, float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T
