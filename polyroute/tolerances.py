"""Numerical tolerances, kept in one place (like trimesh's ``tol``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Geometric tolerances used across the pipeline.

    Attributes:
        merge_m: points closer than this are the same point [m].
        plane_m: distance within which a point lies on a plane [m].
        contact_area_m2: smallest shared face area that makes two cells adjacent [m^2].
        gap_m: cells this far apart meet at a junction point that keeps this far (and a hair)
            from every fixture [m].
        portal_gap_m: nearly opposite faces of two cells at most this far apart (or into each
            other), with no fixture between them, share a portal: a mesh backend leaves gaps
            up to this wide where it cut away a sliver thinner than its 1 mm minimum cell
            width, and no cell fits in one [m].
        fixture_overlap_m3: largest volume a cell may share with a fixture [m^3].
        penetration_m: how deep a cable sample may sit inside a fixture before the cable is
            said to pass through it (perception noise) [m].
        volume_rel: relative tolerance on summed cell volumes against the free volume.
    """

    merge_m: float = 1e-7
    plane_m: float = 1e-6
    contact_area_m2: float = 1e-8
    gap_m: float = 1e-4
    portal_gap_m: float = 1e-3
    fixture_overlap_m3: float = 1e-9
    penetration_m: float = 2e-3
    volume_rel: float = 1e-6


TOL = Tolerances()
