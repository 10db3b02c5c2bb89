"""Refinement: pieces are cut until each is convex within a tolerance; the raw hulls' report."""

from __future__ import annotations

from typing import Any

import numpy as np

from polyroute.decomposition.coacd import pieces as _pieces
from polyroute.errors import DecompositionError
from polyroute.progress import ProgressCallback


def refine(
    space: _pieces.Space,
    pieces: list[_pieces.Piece],
    options: Any,
    free_volume_m3: float,
    progress: ProgressCallback,
) -> tuple[list[tuple[_pieces.Piece, Any]], dict[str, object]]:
    """Cut pieces along concave-face planes until each is convex within ``overlap_tol_m3``."""
    accepted: list[tuple[_pieces.Piece, Any]] = []
    pending = [(piece, space.solid(piece)) for piece in pieces]
    rounds = cuts = fallback = slivers = 0
    dropped = max_concavity = done = 0.0
    refined: set[int] = set()
    while pending:
        if rounds >= options.max_refine_rounds:
            raise DecompositionError(
                f"refinement did not converge in {options.max_refine_rounds} rounds "
                f"({len(pending)} pieces still not convex); raise max_refine_rounds or lower "
                f"threshold (now {options.threshold})"
            )
        next_pending = []
        for piece, solid in pending:
            volume = solid.volume()
            if volume < options.min_piece_volume_m3:
                slivers += volume > _pieces.NOISE_VOLUME_M3
                dropped, done = dropped + max(volume, 0.0), done + max(volume, 0.0)
                continue
            concavity, equations = _pieces.concavity(solid)
            if concavity <= options.overlap_tol_m3:
                accepted.append((piece, solid))
                max_concavity, done = max(max_concavity, concavity), done + volume
                continue
            normal, offset, by_face = _pieces.best_cut(
                solid,
                equations,
                max_planes=options.max_candidate_planes,
                tol_m3=options.overlap_tol_m3,
            )
            cuts, fallback = cuts + 1, fallback + (not by_face)
            refined.add(piece.source)
            next_pending.extend((child, space.solid(child)) for child in piece.cut(normal, offset))
        progress("coacd: refining", min(done / free_volume_m3, 1.0))
        pending = next_pending
        rounds += bool(pending)
    report = {
        "pieces_initial": len(pieces),
        "pieces_refined": len(refined),
        "refine_rounds": rounds,
        "refine_cuts": cuts,
        "refine_fallback_cuts": fallback,
        "slivers_dropped": slivers,
        "dropped_volume_m3": dropped,
        "max_piece_concavity_m3": max_concavity,
    }
    return accepted, report


def hull_report(m3: Any, free: Any, hulls: list[np.ndarray], tol_m3: float) -> dict[str, object]:
    """How far the raw CoACD hulls are from a partition: fixture overlap, mutual overlap, gaps."""
    solids = [m3.Manifold.hull_points(h) for h in hulls]
    outside = [s.volume() - (s ^ free).volume() for s in solids]
    union = m3.Manifold.batch_boolean(solids, m3.OpType.Add) if solids else m3.Manifold()
    covered = (union ^ free).volume()
    return {
        "hulls_overlapping_fixtures": int(sum(v > tol_m3 for v in outside)),
        "max_hull_fixture_overlap_m3": float(max(outside, default=0.0)),
        "hull_mutual_overlap_m3": float(
            max(sum((s ^ free).volume() for s in solids) - covered, 0.0)
        ),
        "hull_uncovered_m3": float(max(free.volume() - covered, 0.0)),
    }
