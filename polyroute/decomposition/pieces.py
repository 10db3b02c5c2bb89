"""Convex pieces of the fixtures: exact parts for primitives, CoACD for mesh fixtures."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from polyroute.backends import import_coacd
from polyroute.decomposition.base import ConvexCell
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback, no_progress
from polyroute.scene import WorkCell


@dataclass(frozen=True)
class PieceOptions:
    """How mesh fixtures are split into convex pieces.

    Attributes:
        threshold: CoACD concavity threshold (smaller is finer and slower).
        seed: CoACD random seed (results are deterministic for a seed).
    """

    threshold: float = 0.02
    seed: int = 0


def run_coacd(mesh: trimesh.Trimesh, *, threshold: float, seed: int, **kwargs: object) -> list:
    """Run CoACD with its log silenced; returns ``[(vertices, faces), ...]``.

    Raises:
        DecompositionError: CoACD failed on the mesh.
    """
    coacd = import_coacd()
    coacd.set_log_level("error")
    try:
        mesh_in = coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32))
        return list(coacd.run_coacd(mesh_in, threshold=threshold, seed=seed, **kwargs))
    except Exception as exc:  # CoACD raises bare RuntimeErrors from C++
        raise DecompositionError(f"CoACD failed on a {len(mesh.faces)}-face mesh: {exc}") from exc


def fixture_pieces(
    scene: WorkCell,
    *,
    options: PieceOptions = PieceOptions(),
    progress: ProgressCallback = no_progress,
) -> tuple[tuple[str, ConvexCell], ...]:
    """Convex pieces of every fixture, in the board frame, in fixture order."""
    pieces: list[tuple[str, ConvexCell]] = []
    for index, fixture in enumerate(scene.fixtures):
        progress(f"fixture pieces: {fixture.name}", index / max(len(scene.fixtures), 1))
        if fixture.parts_board:
            hulls = [np.asarray(part.vertices) for part in fixture.parts_board]
        else:
            hulls = [
                np.asarray(vertices)
                for vertices, _ in run_coacd(
                    fixture.mesh_board, threshold=options.threshold, seed=options.seed
                )
            ]
        for k, vertices in enumerate(hulls):
            pieces.append(
                (
                    fixture.name,
                    ConvexCell.from_points(
                        vertices, is_tunnel=fixture.tunnel, label=f"{fixture.name} piece {k}"
                    ),
                )
            )
    progress("fixture pieces", 1.0)
    return tuple(pieces)
