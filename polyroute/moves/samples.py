"""Samples of a cable as move points: thinned via points, simplified paths, stretch lengths."""

from __future__ import annotations

import numpy as np

#: Spacing of via points taken from the goal cable [m].
VIA_SPACING_M = 0.02
#: Via points are dropped where the path without them stays this close to them [m].
VIA_TOLERANCE_M = 0.003


def simplified(
    start_m: np.ndarray, via: tuple[np.ndarray, ...], end_m: np.ndarray
) -> tuple[np.ndarray, ...]:
    """``via`` less the points the path from ``start_m`` to ``end_m`` passes within tolerance.

    Ramer-Douglas-Peucker on the whole path: every point left out lies within
    :data:`VIA_TOLERANCE_M` of the simplified path (fewer waypoints for the gripper).
    """
    if len(via) < 2:
        return via
    path = np.array([start_m, *via, end_m], dtype=float)
    keep = np.zeros(len(path), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(path) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        ab = path[b] - path[a]
        t = np.clip((path[a + 1 : b] - path[a]) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        gaps = np.linalg.norm(path[a + 1 : b] - (path[a] + t[:, None] * ab), axis=1)
        k = int(np.argmax(gaps))
        if gaps[k] > VIA_TOLERANCE_M:
            keep[a + 1 + k] = True
            stack.extend(((a, a + 1 + k), (a + 1 + k, b)))
    return tuple(via[k - 1] for k in range(1, len(path) - 1) if keep[k])


def thin(samples_m: np.ndarray, arc_m: np.ndarray, indices: range) -> tuple[np.ndarray, ...]:
    """Samples of ``indices`` about :data:`VIA_SPACING_M` apart along the arc (the first kept)."""
    out, last = [], None
    for k in indices:
        if last is None or abs(arc_m[k] - arc_m[last]) >= VIA_SPACING_M:
            out.append(np.array(samples_m[k]))
            last = k
    return tuple(out)


def stretch_m(arc_m: np.ndarray, spans: tuple | list, a: int, b: int) -> float:
    """Arc length of the cable between the anchors of elements ``[a, b)`` (or its ends)."""
    lo = 0 if a == 0 else spans[a - 1][1]
    hi = len(arc_m) - 1 if b >= len(spans) else spans[b][0]
    lo, hi = min(lo, len(arc_m) - 1), min(hi, len(arc_m) - 1)
    return float(arc_m[hi] - arc_m[lo])


def arc_middle(arc_m: np.ndarray, lo: int, hi: int) -> int:
    """The index of ``[lo, hi)`` nearest the arc-length middle of that range."""
    middle = 0.5 * (arc_m[lo] + arc_m[hi - 1])
    return lo + int(np.argmin(np.abs(arc_m[lo:hi] - middle)))


def element_of(spans: list[tuple[int, int]] | tuple, sample: int) -> int:
    """The element whose span holds ``sample``."""
    for j, (a, b) in enumerate(spans):
        if a <= sample < b:
            return j
    return len(spans) - 1 if sample >= spans[-1][0] else 0
