"""Encoding: a cable polyline becomes its configuration, the walk of cells it passes through.

Steps: validate and resample the points evenly; locate each sample's cell (exact half-space
containment, the deepest cell where hulls overlap; ``-1`` beyond the side walls; above the work
volume counts as the cell beneath); collapse repeats; refine segments whose consecutive cells
are not adjacent; reduce slack (loops and detours within a junction of cells, docs/encoding.md;
``x y x -> x`` among them). A cable that passes through a fixture deeper than
the perception tolerance is an :class:`~polyroute.errors.EncodingError` naming where.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from polyroute.cable_files import MAX_POINTS, read_cable, validate_points
from polyroute.compiled_walk import MAX_SAMPLES, compiled_walk
from polyroute.errors import EncodingError
from polyroute.graph import SpatialGraph
from polyroute.locate import CellLocator, locator_for
from polyroute.sequences import (
    collapse_repeats,
    configuration_from_string,
    unpack_walk_summary,
)
from polyroute.tolerances import TOL, Tolerances
from polyroute.walk_refinement import refine


@dataclass(frozen=True, eq=False)
class Configuration:
    """A cable as the sequence of graph vertices it passes through.

    Attributes:
        vertices: the configuration: repeats collapsed, slack reduced.
        unreduced: repeats collapsed, slack kept.
        samples_m: (N, 3) evenly resampled cable points, world frame [m].
        sample_vertices: (N,) vertex of each sample.
        arc_length_m: (N,) arc length of each sample from the first [m].
        spans: for each element of ``vertices``, the ``(start, stop)`` sample range it covers
            (slack folded into it included).
        derived: lazily built helpers for this configuration (the manipulation stage keeps a
            goal's orientations and clearances here); not part of its value.
    """

    vertices: tuple[int, ...]
    unreduced: tuple[int, ...]
    samples_m: np.ndarray
    sample_vertices: np.ndarray
    arc_length_m: np.ndarray
    spans: tuple[tuple[int, int], ...]
    derived: dict[object, object] = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.vertices)

    @property
    def length_m(self) -> float:
        """Cable length [m]."""
        return float(self.arc_length_m[-1]) if len(self.arc_length_m) else 0.0

    @property
    def tangents(self) -> np.ndarray:
        """(N, 3) unit tangent of the cable at each sample (computed once, read-only)."""
        tangents = self.derived.get("tangents")
        if tangents is None:
            tangents = self.derived["tangents"] = unit_tangents(self.samples_m)
        return tangents  # type: ignore[return-value]

    def tangent_at(self, sample: int) -> np.ndarray:
        """Unit tangent of the cable at sample index ``sample`` (read-only, kept).

        A row of :attr:`tangents` once those are computed, else this one sample's tangent
        (the closed loop reads three tangents of a fresh cable: computing all of them would
        cost more).
        """
        derived = self.derived
        tangents = derived.get("tangents")
        if tangents is not None and 0 <= sample < len(tangents):
            return tangents[sample]  # type: ignore[index]
        at = derived.get("tangent at")
        if at is None:
            at = derived["tangent at"] = {}
        tangent = at.get(sample)  # type: ignore[attr-defined]
        if tangent is None:
            tangent = at[sample] = unit_tangent(self.samples_m, sample)  # type: ignore[index]
            tangent.flags.writeable = False
        return tangent  # type: ignore[return-value]


def unit_tangents(samples_m: np.ndarray) -> np.ndarray:
    """:func:`unit_tangent` at every sample of an (N, 3) polyline, as a read-only (N, 3) array."""
    from polyroute import halfspace_kernels

    tangents = halfspace_kernels.unit_tangents(np.ascontiguousarray(samples_m, dtype=float))
    tangents.flags.writeable = False
    return tangents


def unit_tangent(samples_m: np.ndarray, sample: int) -> np.ndarray:
    """Unit direction of an (N, 3) polyline at ``sample`` (central difference; x if degenerate)."""
    a, b = max(sample - 1, 0), min(sample + 1, len(samples_m) - 1)
    (xa, ya, za), (xb, yb, zb) = samples_m[a].tolist(), samples_m[b].tolist()
    dx, dy, dz = xb - xa, yb - ya, zb - za
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    return np.array([dx / norm, dy / norm, dz / norm] if norm > 0 else [1.0, 0.0, 0.0])


@dataclass(frozen=True)
class EncodeOptions:
    """Options of :func:`encode`.

    Attributes:
        spacing_m: resampling step along the cable [m].
        reduce_slack: reduce slack with the graph's junctions (the unreduced walk is kept).
        method: cell location method, ``"grid"`` (numpy voxel grid, the default, faster in
            ``benchmarks/bench_encoding.py``) or ``"fcl"`` (python-fcl broad phase).
        max_refine_depth: bisections of a segment whose end cells are not adjacent.
        tol: tolerances (``penetration_m`` is the perception-noise allowance).
        fast_path: with the grid method, resample, locate and refine in one compiled call
            (same result; the step-by-step path still runs for what the call does not handle:
            sliver gaps, crossings exactly through an edge or corner, errors).
    """

    spacing_m: float = 0.002
    reduce_slack: bool = True
    method: Literal["grid", "fcl"] = "grid"
    max_refine_depth: int = 24
    tol: Tolerances = TOL
    fast_path: bool = True

    def __post_init__(self) -> None:
        """Refuse values of the wrong type or range with an :class:`EncodingError`."""
        spacing, depth = self.spacing_m, self.max_refine_depth
        if not _real(spacing) or not (math.isfinite(spacing) and spacing > 0):
            raise EncodingError(f"spacing_m must be a positive finite number [m], got {spacing!r}")
        if (
            not isinstance(depth, numbers.Integral)
            or isinstance(depth, bool)
            or not 0 <= depth <= 64
        ):
            raise EncodingError(f"max_refine_depth must be an integer from 0 to 64, got {depth!r}")
        for name in ("reduce_slack", "fast_path"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise EncodingError(f"{name} must be True or False, got {getattr(self, name)!r}")


def _real(value: object) -> bool:
    """Whether ``value`` is a real number (not a boolean)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


_DEFAULT_OPTIONS = EncodeOptions()


def resample(points_m: np.ndarray, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Evenly spaced samples along the polyline, ends kept; returns ``(samples, arc_length)``."""
    from polyroute import halfspace_kernels

    points = np.ascontiguousarray(points_m, dtype=float)
    samples, arc, count = halfspace_kernels.resample_polyline(points, spacing_m, MAX_SAMPLES)
    if count == 0:
        raise EncodingError("the cable has zero length: all its points coincide")
    if count < 0:
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        raise EncodingError(
            f"a {length:.3f} m cable at spacing {spacing_m} m needs "
            f"{math.ceil(length / spacing_m) + 1} samples, above the limit of {MAX_SAMPLES}; "
            f"use a larger spacing_m"
        )
    return samples, arc


def encode(
    points_m: object,
    graph: SpatialGraph,
    *,
    options: EncodeOptions | None = None,
    locator: CellLocator | None = None,
) -> Configuration:
    """Encode a cable given as (N, 3) world points into its configuration on ``graph``.

    Args:
        points_m: (N, 3) points along the cable, world frame [m].
        graph: the spatial graph of the work cell.
        options: encoding options (``None``: defaults).
        locator: a prebuilt cell locator for ``graph`` (built and cached on the graph if
            ``None``).

    Raises:
        EncodingError: malformed points, or the cable passes through a fixture.
    """
    if not isinstance(graph, SpatialGraph):
        raise EncodingError(
            f"graph must be a SpatialGraph (polyroute.graph.build_graph), "
            f"got {type(graph).__name__}"
        )
    options = options or _DEFAULT_OPTIONS
    if not isinstance(options, EncodeOptions):
        raise EncodingError(f"options must be an EncodeOptions, got {type(options).__name__}")
    if not (math.isfinite(options.spacing_m) and options.spacing_m > 0):
        raise EncodingError(f"spacing_m must be a positive number, got {options.spacing_m}")
    locator = locator or locator_for(graph, options.method)
    # An array that needs no conversion skips validate_points here: the compiled walk sees a
    # NaN or infinite coordinate as a non-finite length and hands the cable to the step path,
    # whose validate_points reports it.
    points = points_m if _plain_points(points_m) else validate_points(points_m)
    junctions = graph.junctions if options.reduce_slack else None
    kernel_reduces = options.reduce_slack and not junctions  # else unpack_walk_summary does
    walk = compiled_walk(points, graph, locator, options, kernel_reduces)  # type: ignore[arg-type]
    if walk is None:
        from polyroute import halfspace_kernels

        points = validate_points(points)
        samples, arc = resample(points, options.spacing_m)
        vertices = locator.locate(samples, tol=options.tol)
        samples, arc, vertices = refine(samples, arc, vertices, graph, locator, options)
        vertices = np.ascontiguousarray(vertices, dtype=np.int64)
        summary = halfspace_kernels.summarize_walk(vertices, kernel_reduces)
    else:
        samples, arc, vertices, summary = walk
    if graph.cells_hold_fixtures:
        _check_fixtures(samples, arc, graph, locator, options.tol)
    reduced, unreduced, starts = unpack_walk_summary(summary.tolist(), junctions)
    return Configuration(
        vertices=reduced,
        unreduced=unreduced,
        samples_m=samples,
        sample_vertices=vertices,
        arc_length_m=arc,
        spans=tuple(zip(starts, starts[1:])),  # noqa: B905 -- one shorter by design
    )


_FLOAT64 = np.dtype(np.float64)


def _check_fixtures(
    samples: np.ndarray,
    arc: np.ndarray,
    graph: SpatialGraph,
    locator: CellLocator,
    tol: Tolerances,
) -> None:
    """Refuse a cable whose samples lie inside a fixture deeper than the perception tolerance.

    Needed where cells hold fixture material (fixtures at cell corners): there a sample inside
    a fixture still lies in a cell, so location alone does not notice it.
    """
    depth, piece = locator.penetration(samples)
    deep = np.flatnonzero(depth > tol.penetration_m)
    if len(deep):
        k = int(deep[np.argmax(depth[deep])])
        name = graph.fixture_pieces[int(piece[k])][0]
        raise EncodingError(
            f"the cable passes through fixture {name!r}: at arc length {arc[k]:.4f} m, "
            f"{np.round(samples[k], 5).tolist()} m is {depth[k] * 1000:.1f} mm inside it "
            f"(perception tolerance {tol.penetration_m * 1000:.1f} mm)"
        )


def _plain_points(points: object) -> bool:
    """Whether ``points`` is already what :func:`validate_points` returns, finiteness aside.

    A C-contiguous (N, 3) native float64 array (its strides are ``(24, 8)``), N within the
    limits. The dtype is compared by value: arrays made by the compiled kernels (a resampled
    cable, say) carry their own float64 dtype object, not numpy's shared one.
    """
    return (
        type(points) is np.ndarray
        and points.dtype == _FLOAT64
        and points.strides == (24, 8)
        and points.ndim == 2
        and points.shape[1] == 3
        and 2 <= points.shape[0] <= MAX_POINTS
    )


def encode_many(
    cables: Sequence[object], graph: SpatialGraph, *, options: EncodeOptions | None = None
) -> list[Configuration]:
    """Encode several cables with one shared locator."""
    options = options or EncodeOptions()
    locator = locator_for(graph, options.method)
    return [encode(c, graph, options=options, locator=locator) for c in cables]


__all__ = [
    "Configuration",
    "EncodeOptions",
    "collapse_repeats",
    "configuration_from_string",
    "encode",
    "encode_many",
    "read_cable",
    "resample",
    "validate_points",
]
