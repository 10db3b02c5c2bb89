"""Shared fixtures: bundled scenes with their decompositions and graphs, a private cache."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from polyroute.decomposition import Decomposition, auto_backend, decompose
from polyroute.errors import DecompositionError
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


class Corpus(dict):
    """Bundled scenes by name, decomposed by one backend; ``refused``: the scenes it refuses."""

    def __init__(self, backend: str) -> None:
        super().__init__()
        self.backend = backend
        self.refused: dict[str, str] = {}


def _load_all(cache_dir, backend: str) -> Corpus:
    """Every bundled scene the backend takes; ``corners`` and ``layered`` refuse leaning
    fixtures (their refusal is kept in ``refused``), ``auto`` picks per scene."""
    out = Corpus(backend)
    for name in available_scenes():
        scene = load_scene(name)
        if backend in ("corners", "layered") and auto_backend(scene) == "coacd":
            with pytest.raises(DecompositionError) as info:
                decompose(scene, backend=backend, cache_dir=cache_dir)
            out.refused[name] = str(info.value)
            continue
        d = decompose(scene, backend=backend, cache_dir=cache_dir)
        out[name] = Loaded(scene, d, build_graph(d, scene))
    return out


def taken(corpus: Corpus, name: str) -> Loaded | None:
    """``corpus[name]``, or ``None`` after checking that the backend refused the scene for its
    leaning fixtures with a message that points to ``coacd``."""
    if name in corpus:
        return corpus[name]
    message = corpus.refused[name]
    assert "lean or overhang" in message and "coacd" in message, message
    return None


@pytest.fixture(scope="session")
def loaded_scenes(cache_dir) -> dict[str, Loaded]:
    """Every bundled scene with the default (``auto``) decomposition."""
    return _load_all(cache_dir, "auto")


@pytest.fixture(scope="session")
def loaded_corners(cache_dir) -> dict[str, Loaded]:
    return _load_all(cache_dir, "corners")


@pytest.fixture(scope="session")
def loaded_layered(cache_dir) -> dict[str, Loaded]:
    return _load_all(cache_dir, "layered")


@pytest.fixture(scope="session")
def loaded_coacd(cache_dir) -> dict[str, Loaded]:
    return _load_all(cache_dir, "coacd")


@pytest.fixture(scope="session", params=["corners", "layered", "coacd"])
def corpus(request, loaded_corners, loaded_layered, loaded_coacd) -> dict[str, Loaded]:
    """Every bundled scene each backend takes, decomposed by each backend in turn."""
    return {"corners": loaded_corners, "layered": loaded_layered, "coacd": loaded_coacd}[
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
