"""Polyline helpers against plain definitions."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from polyroute.motion.polyline import simplify_polyline


def _greedy(points: np.ndarray, tol_m: float) -> np.ndarray:
    """The definition, one candidate end at a time."""
    keep, anchor = [0], 0
    for j in range(2, len(points)):
        a, b = points[anchor], points[j]
        inner = points[anchor + 1 : j]
        ab = b - a
        t = np.clip((inner - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        if np.linalg.norm(a + t[:, None] * ab - inner, axis=1).max() > tol_m:
            anchor = j - 1
            keep.append(anchor)
    if len(points) > 1:
        keep.append(len(points) - 1)
    return np.array(keep)


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(1, 120),
    seed=st.integers(0, 10_000),
    tol_mm=st.floats(0.01, 20.0),
    wiggle_mm=st.floats(0.0, 30.0),
)
def test_simplify_polyline_keeps_the_knots_of_its_definition(n, seed, tol_mm, wiggle_mm):
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(n, 3)) * wiggle_mm / 1e3 + np.array([0.003, 0.001, 0.0])
    points = np.cumsum(steps, axis=0)
    if n > 3 and seed % 3 == 0:
        points[n // 2] = points[n // 2 - 1]  # a repeated knot
    np.testing.assert_array_equal(
        simplify_polyline(points, tol_mm / 1e3), _greedy(points, tol_mm / 1e3)
    )
