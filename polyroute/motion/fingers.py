"""Room for the fingers: the carried point is raised wherever the fingers would meet a fixture.

A parallel gripper holds the cable between two fingers that reach ``reach_m`` from the held
point horizontally (half the diagonal of the finger pair seen from above) and run up from the
fingertips, the cable's bottom, to the palm. So at every point of a carried path, every fixture
piece whose footprint lies within ``reach_m`` must be below the fingertips: the held point is
raised to the piece's top plus ``clearance_m`` plus the cable radius (a deck above the path
included: the fingers never go under a deck). The path is sampled every ``step_m``, each sample
takes the highest need of its neighbours too (the fingers sweep between samples), and the
result keeps only the knots the profile needs. The first knot (the grasp, where the fingers
come down vertically) stays; a grasp with a piece in reach above the fingertips (under a deck,
hard by a post) is refused, while what the grasped cable rests on (a platform's top) lies below
the fingertips and does not count there; the path rises straight above the grasp first when it
must.
"""

from __future__ import annotations

import numpy as np

from polyroute.errors import MotionError
from polyroute.motion.footprints import Footprints
from polyroute.motion.polyline import simplify_polyline

#: A piece whose top is within this above a grasped cable's bottom is what the cable rests on [m].
SUPPORT_TOL_M = 1e-3


def lift_for_fingers(
    points_board: np.ndarray,
    footprints: Footprints,
    *,
    reach_m: float,
    clearance_m: float,
    step_m: float = 0.003,
    tol_m: float = 5e-4,
) -> np.ndarray:
    """The path through ``points_board`` raised so the fingers clear every fixture piece.

    Args:
        points_board: (N >= 2, 3) knots of the carried point's path [m, board frame].
        footprints: the fixture pieces seen from above (their ``radius_m`` is the cable's).
        reach_m: horizontal reach of the fingers from the held point [m]; 0: a point gripper
            (the path is returned as it is).
        clearance_m: height kept between the fingertips and a piece's top [m].
        step_m: sampling step along the path [m].
        tol_m: the raised path keeps within this of the raised samples [m].

    Returns:
        (M, 3) knots [m, board frame], first knot kept; never lower than the input.

    Raises:
        MotionError: a piece within reach of the grasp stands above the fingertips there.
    """
    points = np.asarray(points_board, dtype=float)
    if reach_m <= 0 or not footprints.items or len(points) < 2:
        return points
    samples, knots = _densified(points, step_m)
    # at the grasp the fingertips close at the cable's bottom: what it rests on is below them
    supports = np.full(len(samples), -np.inf)
    supports[0] = samples[0, 2] - footprints.radius_m + SUPPORT_TOL_M
    above_top = clearance_m + footprints.radius_m
    need, highest = _needed_height(samples, footprints, reach_m, above_top, supports)
    if need[0] > samples[0, 2] + tol_m:
        piece_index = int(highest[0])
        piece = footprints.names[piece_index] if footprints.names else f"#{piece_index}"
        raise MotionError(
            f"no gripper can grasp the cable at {np.round(samples[0], 4).tolist()} m (board "
            f"frame): fixture piece {piece!r} lies within the fingers' reach {reach_m * 1e3:.0f} "
            f"mm and above their tips (the held point would have to be "
            f"{(need[0] - samples[0, 2]) * 1e3:.1f} mm higher); valid grasps have the "
            f"fingers' room clear down to the cable"
        )
    need[0] = min(need[0], samples[0, 2])  # the grasp itself is fine (checked above)
    need[1:] = np.maximum(need[1:], np.maximum(need[:-1], np.r_[need[2:], need[-1]]))
    if not (need[1:] > samples[1:, 2]).any():
        return points  # the fingers clear everything: the knots as they are
    raised = samples.copy()
    raised[1:, 2] = np.maximum(samples[1:, 2], need[1:])
    # samples lie evenly on straight legs: the profile needs the legs' ends and the samples
    # where its height changes slope
    bend = np.zeros(len(raised), dtype=bool)
    bend[1:-1] = np.abs(raised[:-2, 2] - 2 * raised[1:-1, 2] + raised[2:, 2]) > 1e-9
    bend[knots] = True
    out = raised[bend]
    if out[1, 2] > out[0, 2] + tol_m:  # straight up from the grasp first
        above = out[0].copy()
        above[2] = out[1, 2]
        out = np.vstack([out[:1], above, out[1:]])
    return out[simplify_polyline(out, tol_m)]


def _densified(points: np.ndarray, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples at most ``step_m`` apart on every leg of the polyline, and the knots' indices."""
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    counts = np.maximum(np.ceil(lengths / step_m).astype(int), 1)
    leg = np.repeat(np.arange(len(lengths)), counts)
    fraction = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    fraction = fraction / np.repeat(counts, counts)
    along = points[leg] + fraction[:, None] * (points[leg + 1] - points[leg])
    return np.vstack([points[:1], along]), np.r_[0, np.cumsum(counts)]


def _needed_height(
    samples: np.ndarray,
    footprints: Footprints,
    reach_m: float,
    above_top_m: float,
    supports_below_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Lowest held-point height where the fingers clear every piece in reach, per sample.

    At sample ``n``, pieces whose top is at or below ``supports_below_m[n]`` do not count (what
    a grasped cable rests on; ``-inf``: every piece counts). Returns the (N,) heights and the
    (N,) pieces that set them.
    """
    grown = footprints.grown(reach_m)
    lo, hi = samples[:, :2].min(axis=0), samples[:, :2].max(axis=0)
    box = grown.extent_m  # (pieces, 2, 2): only pieces whose grown box meets the path's
    near = np.flatnonzero(((box[:, 0] <= hi) & (box[:, 1] >= lo)).all(axis=1))
    need = np.full(len(samples), -np.inf)
    piece = np.zeros(len(samples), dtype=int)
    if len(near):
        planes = grown.planes[near]  # (near, rows, 3)
        values = np.einsum("phd,nd->pnh", planes[:, :, :2], samples[:, :2])
        within = (values + planes[:, None, :, 2]).max(axis=2) <= 0.0  # (near, N)
        within &= footprints.heights_m[near, 1][:, None] > supports_below_m[None, :]
        tops = footprints.heights_m[near, 1][:, None] + above_top_m
        heights = np.where(within, tops, -np.inf)
        need, piece = heights.max(axis=0), near[heights.argmax(axis=0)]
    return need, piece
