"""Fixture primitives (post, box, clip, bridge) as watertight meshes in their own frame.

Every primitive stands on its frame's ``z = 0`` plane, centred on the frame's z axis. Parameters
are in metres; see ``docs/scene.md`` for drawings of each.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from polyroute.transforms import pose_matrix

#: Marks a parameter without a default.
REQUIRED: Any = object()

#: Parameters of each fixture type and their defaults.
FIXTURE_TYPES: dict[str, dict[str, Any]] = {
    "post": {"diameter_m": REQUIRED, "height_m": REQUIRED, "sections": 16},
    "box": {"size_m": REQUIRED},
    "clip": {
        "width_m": 0.03,
        "depth_m": 0.012,
        "height_m": 0.025,
        "gap_m": 0.008,
        "base_m": 0.004,
    },
    "bridge": {
        "span_m": REQUIRED,
        "height_m": REQUIRED,
        "depth_m": 0.02,
        "leg_m": 0.01,
        "deck_m": 0.006,
    },
    "mesh": {"file": REQUIRED, "scale": 1.0},
}


def box_between(lo: np.ndarray | list[float], hi: np.ndarray | list[float]) -> trimesh.Trimesh:
    """An axis-aligned box from corner ``lo`` to corner ``hi``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return trimesh.creation.box(extents=hi - lo, transform=pose_matrix((lo + hi) / 2.0))


def union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Manifold union of touching or overlapping solids."""
    return trimesh.boolean.union(meshes, engine="manifold")


def intersection_volume(a: trimesh.Trimesh, b: trimesh.Trimesh) -> float:
    """Volume shared by two solids [m^3]."""
    shared = trimesh.boolean.intersection([a, b], engine="manifold")
    return float(shared.volume) if len(shared.faces) else 0.0


def build(kind: str, params: dict[str, Any]) -> trimesh.Trimesh:
    """Mesh of primitive ``kind`` with ``params`` (see :data:`FIXTURE_TYPES`).

    Raises:
        ValueError: the parameters do not describe a valid solid.
    """
    parts = build_parts(kind, params)
    return parts[0].copy() if len(parts) == 1 else union(parts)


def build_parts(kind: str, params: dict[str, Any]) -> list[trimesh.Trimesh]:
    """Exact convex parts of primitive ``kind`` (their union is :func:`build`)."""
    if kind == "post":
        radius, height = float(params["diameter_m"]) / 2.0, float(params["height_m"])
        mesh = trimesh.creation.cylinder(
            radius=radius,
            height=height,
            sections=int(params["sections"]),
            transform=pose_matrix((0.0, 0.0, height / 2.0)),
        )
        return [mesh]
    if kind == "box":
        size = np.asarray(params["size_m"], dtype=float)
        if size.shape != (3,):
            raise ValueError(f"size_m must have 3 entries (x, y, z), got {size.tolist()}")
        return [box_between([-size[0] / 2, -size[1] / 2, 0.0], [size[0] / 2, size[1] / 2, size[2]])]
    if kind == "clip":
        return _clip(**{k: float(v) for k, v in params.items()})
    if kind == "bridge":
        return _bridge(**{k: float(v) for k, v in params.items()})
    raise ValueError(f"no primitive builder for {kind!r}")


def _clip(
    width_m: float, depth_m: float, height_m: float, gap_m: float, base_m: float
) -> list[trimesh.Trimesh]:
    """U-clip: two walls along y with a slot of ``gap_m`` between them over a base plate."""
    if gap_m >= width_m:
        raise ValueError(f"clip gap_m {gap_m} must be smaller than width_m {width_m}")
    if base_m >= height_m:
        raise ValueError(f"clip base_m {base_m} must be smaller than height_m {height_m}")
    half_w, half_g, half_d = width_m / 2, gap_m / 2, depth_m / 2
    parts = [
        box_between([-half_w, -half_d, 0.0], [-half_g, half_d, height_m]),
        box_between([half_g, -half_d, 0.0], [half_w, half_d, height_m]),
        box_between([-half_g, -half_d, 0.0], [half_g, half_d, base_m]),
    ]
    return parts


def _bridge(
    span_m: float, height_m: float, depth_m: float, leg_m: float, deck_m: float
) -> list[trimesh.Trimesh]:
    """Arch: two legs ``span_m`` apart (inner faces) carrying a deck at ``height_m``."""
    half_s, half_d = span_m / 2, depth_m / 2
    outer = half_s + leg_m
    parts = [
        box_between([-outer, -half_d, 0.0], [-half_s, half_d, height_m]),
        box_between([half_s, -half_d, 0.0], [outer, half_d, height_m]),
        box_between([-outer, -half_d, height_m], [outer, half_d, height_m + deck_m]),
    ]
    return parts
