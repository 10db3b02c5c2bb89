"""Shared fixtures: bundled scenes with their decompositions and graphs, a private cache."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from polyroute.decomposition import Decomposition, decompose
from polyroute.graph import SpatialGraph, build_graph
from polyroute.scene import WorkCell, available_scenes, load_scene


@dataclass(frozen=True, eq=False)
class Loaded:
    scene: WorkCell
    decomposition: Decomposition
    graph: SpatialGraph


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("polyroute-cache")


def _load_all(cache_dir, backend: str) -> dict[str, Loaded]:
    out = {}
    for name in available_scenes():
        scene = load_scene(name)
        d = decompose(scene, backend=backend, cache_dir=cache_dir)
        out[name] = Loaded(scene, d, build_graph(d, scene))
    return out


@pytest.fixture(scope="session")
def loaded_scenes(cache_dir) -> dict[str, Loaded]:
    """Every bundled scene with the default (``corners``) decomposition."""
    return _load_all(cache_dir, "corners")


@pytest.fixture(scope="session")
def loaded_layered(cache_dir) -> dict[str, Loaded]:
    return _load_all(cache_dir, "layered")


@pytest.fixture(scope="session")
def loaded_coacd(cache_dir) -> dict[str, Loaded]:
    return _load_all(cache_dir, "coacd")


@pytest.fixture(scope="session", params=["corners", "layered", "coacd"])
def corpus(request, loaded_scenes, loaded_layered, loaded_coacd) -> dict[str, Loaded]:
    """Every bundled scene, decomposed by each backend in turn (``corners`` is the default)."""
    return {"corners": loaded_scenes, "layered": loaded_layered, "coacd": loaded_coacd}[
        request.param
    ]


@pytest.fixture(scope="session")
def nist(loaded_scenes) -> Loaded:
    return loaded_scenes["nist_board"]


@pytest.fixture(scope="session")
def nist_layered(loaded_layered) -> Loaded:
    """The bundled board cut by the exact ``layered`` backend (cells hold no fixture)."""
    return loaded_layered["nist_board"]


#: Rigid transforms of the whole scene used by invariance tests (trimesh's g.transforms idea).
def rigid_transforms() -> list[np.ndarray]:
    from polyroute.transforms import pose_matrix

    return [
        pose_matrix((0.3, -0.2, 0.05), (0.0, 0.0, 0.7)),
        pose_matrix((-1.0, 2.0, 0.5), (0.0, 0.0, -2.5)),
        pose_matrix((0.1, 0.1, 0.8), (0.05, -0.03, 1.2)),
    ]
