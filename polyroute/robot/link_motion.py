"""How far robot geometry can move for a joint move: the bound that spaces the path checks.

A point turning about joint ``i`` by ``dq_i`` moves at most ``dist(point, axis_i) |dq_i|``, so
per geometry ``sum_i r_i |dq_i|`` bounds its motion along a straight joint-space move
(:func:`motion_radii`); :class:`~polyroute.robot.collision.CollisionWorld` spaces its checks by
it so that no contact can fall between two of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from polyroute.errors import RobotError


def motion_radii(model: Any, gm: Any, moving: Sequence[int]) -> np.ndarray:
    """(n_moving, nq) bounds on the distance of each moving geometry from each joint AXIS [m].

    A point turning about joint ``i`` by ``dq_i`` moves at most ``dist(point, axis_i) |dq_i|``,
    so ``sum_i r_i |dq_i|`` bounds its motion along a straight joint move. ``r_i`` must hold in
    every configuration of the joints between ``i`` and the geometry: the geometry's bounding
    box is wrapped in a cylinder about its own joint's axis (turning that joint leaves it
    invariant), then carried up the chain, each parent's cylinder about its axis containing the
    child's (exact for parallel axes, as the UR3's shoulder, elbow and wrist 1). Zero for joints
    that do not carry the geometry; serial chain of 1-dof revolute joints assumed.
    """
    radii = np.zeros((len(moving), model.nq))
    for row, g in enumerate(moving):
        obj = gm.geometryObjects[g]
        placed = local_corners(obj) @ obj.placement.rotation.T + obj.placement.translation
        joint = obj.parentJoint
        axis = joint_axis(model, joint)
        along = placed @ axis
        # the geometry, over all configurations of the joints below: within the cylinder
        # (axis, h_lo..h_hi, radius rho) and the sphere (origin, radius reach) of this joint
        h_lo, h_hi = float(along.min()), float(along.max())
        rho = float(np.max(np.linalg.norm(placed - np.outer(along, axis), axis=1)))
        reach = float(np.max(np.linalg.norm(placed, axis=1)))
        while joint > 0:
            radii[row, model.joints[joint].idx_q] = rho
            parent = model.parents[joint]
            if parent == 0:
                break
            M = model.jointPlacements[joint]
            a_child = M.rotation @ axis  # the child's cylinder axis, in the parent frame
            t = np.asarray(M.translation, dtype=float)
            axis = joint_axis(model, parent)
            c = float(np.clip(a_child @ axis, -1.0, 1.0))
            s = float(np.sqrt(max(0.0, 1.0 - c * c)))
            t_along = float(t @ axis)
            rho_p = min(
                _perp(t, axis) + reach,  # the child's sphere
                max(_perp(t + h_lo * a_child, axis), _perp(t + h_hi * a_child, axis)) + rho,
            )
            h_lo_p = max(t_along - reach, t_along + min(h_lo * c, h_hi * c) - rho * s)
            h_hi_p = min(t_along + reach, t_along + max(h_lo * c, h_hi * c) + rho * s)
            reach = min(float(np.linalg.norm(t)) + reach,
                        float(np.hypot(rho_p, max(abs(h_lo_p), abs(h_hi_p)))))  # fmt: skip
            rho, h_lo, h_hi = min(rho_p, reach), h_lo_p, h_hi_p
            joint = parent
    return radii


def local_corners(obj: Any) -> np.ndarray:
    """(8, 3) corners of a geometry's bounding box in its own frame."""
    obj.geometry.computeLocalAABB()
    box = obj.geometry.aabb_local
    lo, hi = np.asarray(box.min_), np.asarray(box.max_)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])  # fmt: skip


def centred_boxes(gm: Any, geoms: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Centres and half sizes (n, 3) of the geometries' bounding boxes in their own frames."""
    corners = np.array([local_corners(gm.geometryObjects[g]) for g in geoms]).reshape(-1, 8, 3)
    return (corners.max(axis=1) + corners.min(axis=1)) / 2.0, (
        corners.max(axis=1) - corners.min(axis=1)
    ) / 2.0


def placed_boxes(
    gd: Any, geoms: Sequence[int], centre: np.ndarray, half: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World-aligned boxes (centres, half sizes) of boxes ``centre``/``half`` placed by ``gd``."""
    placements = [gd.oMg[g] for g in geoms]
    R = np.array([M.rotation for M in placements])
    t = np.array([M.translation for M in placements])
    return np.einsum("gij,gj->gi", R, centre) + t, np.einsum("gij,gj->gi", np.abs(R), half)


def _perp(v: np.ndarray, axis: np.ndarray) -> float:
    """Distance of ``v`` from the line through the origin along the unit ``axis``."""
    return float(np.linalg.norm(v - (v @ axis) * axis))


def joint_axis(model: Any, joint: int) -> np.ndarray:
    """Unit rotation axis of a 1-dof revolute joint, in its own frame."""
    name = model.joints[joint].shortname()
    for suffix, axis in (("X", (1.0, 0.0, 0.0)), ("Y", (0.0, 1.0, 0.0)), ("Z", (0.0, 0.0, 1.0))):
        if name in (f"JointModelR{suffix}", f"JointModelRUB{suffix}"):
            return np.array(axis)
    inner = model.joints[joint].extract()
    if "Revolute" in name and hasattr(inner, "axis"):
        a = np.asarray(inner.axis, dtype=float)
        return a / np.linalg.norm(a)
    raise RobotError(
        f"the link-motion bound needs 1-dof revolute joints; joint {model.names[joint]!r} is {name}"
    )


def segment_samples(
    q_from: np.ndarray, q_to: np.ndarray, *, max_step_rad: float
) -> Sequence[np.ndarray]:
    """Configurations along ``q_from -> q_to``, no joint moving more than ``max_step_rad``."""
    if max_step_rad <= 0:
        raise RobotError(f"max_step_rad must be positive, got {max_step_rad}")
    a, b = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    n = max(1, int(np.ceil(float(np.max(np.abs(b - a))) / max_step_rad)))
    return [a + (b - a) * (k / n) for k in range(n + 1)]
