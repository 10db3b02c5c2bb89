"""The default backend: corners for vertical-sided fixtures, coacd for leaning ones."""

from __future__ import annotations

import dataclasses

import pytest
from scenes3d import write_leaning_loops, write_stacked_and_covered

from polyroute.decomposition import auto_backend, decompose
from polyroute.decomposition.corners import CornersOptions
from polyroute.decomposition.layered import LayeredOptions
from polyroute.errors import DecompositionError
from polyroute.scene import load_scene


def test_bundled_vertical_scenes_use_corners():
    for name in ("nist_board", "two_level"):
        assert auto_backend(load_scene(name)) == "corners"


def test_a_stacked_and_covered_scene_of_boxes_uses_corners(tmp_path):
    assert auto_backend(load_scene(write_stacked_and_covered(tmp_path))) == "corners"


def test_leaning_fixtures_use_coacd_and_prism_backends_refuse_them(tmp_path, cache_dir):
    scene = load_scene(write_leaning_loops(tmp_path))
    assert auto_backend(scene) == "coacd"
    leaning = {f.name for f in scene.fixtures}
    for backend, options in (("corners", CornersOptions()), ("layered", LayeredOptions())):
        with pytest.raises(DecompositionError) as info:
            decompose(scene, backend=backend, options=options, cache=False)
        message = str(info.value)
        assert "lean or overhang" in message and "--backend coacd" in message
        assert "max_prism_loss_fraction" in message
        assert any(repr(name) in message for name in leaning)
        # accepting the loss gives cells whose reported loss exceeds the default limit
        lax = dataclasses.replace(options, max_prism_loss_fraction=1.0)
        d = decompose(scene, backend=backend, options=lax, cache=False)
        work_m3 = scene.board_size_m[0] * scene.board_size_m[1] * scene.work_height_m
        assert d.report["prism_approximation_m3"] > options.max_prism_loss_fraction * work_m3
