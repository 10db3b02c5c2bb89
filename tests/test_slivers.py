"""Slivers of the coacd backend: thin cells merged into neighbours, joined, or cut away."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from polyroute.decomposition import polytopes
from polyroute.decomposition.coacd.slivers import absorb_slivers


def _slab(x0: float, x1: float, *, y1: float = 0.02, tunnel: bool = False):
    """A record: an axis-aligned box x0..x1 by 0..y1 by 0..0.02 m, all of it free."""
    points = np.array([[x, y, z] for x in (x0, x1) for y in (0.0, y1) for z in (0.0, 0.02)])
    return points, (x1 - x0) * y1 * 0.02, tunnel


@settings(max_examples=30, deadline=None)
@given(widths_mm=st.lists(st.floats(0.2, 0.95), min_size=1, max_size=5))
def test_thin_slabs_side_by_side_join_into_a_cell_once_wide_enough(widths_mm):
    """Against the plain rule: slabs flush side by side make one convex cell; it is kept when it
    is at least the minimum width, else the whole of it is cut away and counted."""
    edges = np.concatenate([[0.0], np.cumsum(widths_mm) * 1e-3])
    records = [_slab(a, b) for a, b in zip(edges, edges[1:], strict=False)]
    kept, report = absorb_slivers(records, min_width_m=1e-3, tol_m3=1e-12)
    total_m3 = sum(r[1] for r in records)
    if edges[-1] >= 1e-3 + 1e-9:
        assert len(kept) == 1 and report["dropped_thin_gaps_m3"] == pytest.approx(0.0, abs=1e-15)
        assert polytopes.width_m(kept[0][0]) == pytest.approx(edges[-1], rel=1e-9)
        assert kept[0][1] == pytest.approx(total_m3, rel=1e-9)
    elif edges[-1] < 1e-3 - 1e-9:
        assert kept == [] and report["dropped_thin_gaps_m3"] == pytest.approx(total_m3, rel=1e-9)


def test_slivers_apart_or_of_other_tunnel_flags_do_not_join():
    apart = [_slab(0.0, 6e-4), _slab(2e-3, 2.6e-3)]
    kept, report = absorb_slivers(apart, min_width_m=1e-3, tol_m3=1e-12)
    assert kept == [] and report["slivers_joined"] == 0
    flags = [_slab(0.0, 6e-4), _slab(6e-4, 1.2e-3, tunnel=True)]
    kept, report = absorb_slivers(flags, min_width_m=1e-3, tol_m3=1e-12)
    assert kept == [] and report["slivers_joined"] == 0
    skewed = [_slab(0.0, 6e-4), _slab(6e-4, 1.2e-3, y1=0.01)]  # hull is not the union
    kept, _ = absorb_slivers(skewed, min_width_m=1e-3, tol_m3=1e-12)
    assert kept == []
