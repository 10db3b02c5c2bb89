"""Small rigid-transform helpers (4x4 homogeneous matrices, roll-pitch-yaw in radians)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def rpy_matrix(rpy_rad: Sequence[float]) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` for ``rpy_rad = (roll, pitch, yaw)``."""
    roll, pitch, yaw = (float(v) for v in rpy_rad)
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def pose_matrix(
    position_m: Sequence[float], rpy_rad: Sequence[float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """4x4 pose from a position [m] and roll-pitch-yaw angles [rad]."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy_rad)
    T[:3, 3] = np.asarray(position_m, dtype=float)
    return T


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Map (N, 3) points from frame b to frame a."""
    points = np.asarray(points_b, dtype=float)
    return points @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def inverse(T_a_b: np.ndarray) -> np.ndarray:
    """The inverse rigid transform ``T_b_a``."""
    T = np.eye(4)
    T[:3, :3] = T_a_b[:3, :3].T
    T[:3, 3] = -T_a_b[:3, :3].T @ T_a_b[:3, 3]
    return T
