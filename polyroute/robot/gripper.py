"""A simple parallel gripper: a palm box and two finger boxes on the tool flange.

All sizes are in the tool frame (``tool0`` for the UR3): +z leaves the flange, the fingers close
along +-y, x is the finger width. The palm spans ``z = 0 .. palm_depth_m``; the fingers run from
the palm to the tool-centre point (TCP) at ``z = tcp_offset_m``, so the fingertips end exactly in
the TCP plane. The fingers are modelled at their open position ``opening_m`` (the widest the
gripper gets, so collision checks are conservative for the open and the closed gripper).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from polyroute.errors import RobotError

#: Default distance from the UR3 flange (``tool0``) to the fingertips along tool z [m].
DEFAULT_TCP_OFFSET_M = 0.12

GRIPPER_GEOMETRY_NAMES = ("gripper_palm", "gripper_finger_left", "gripper_finger_right")


@dataclass(frozen=True)
class GripperSpec:
    """Sizes of the parallel gripper [m].

    Attributes:
        tcp_offset_m: flange-to-fingertip distance along tool z; the TCP sits there, centred
            between the fingers.
        palm_size_m: (x, y, z) size of the palm box; it starts on the flange.
        finger_width_m: finger size along tool x.
        finger_thickness_m: finger size along the closing axis (tool y).
        opening_m: gap between the inner finger faces when open.
    """

    tcp_offset_m: float = DEFAULT_TCP_OFFSET_M
    palm_size_m: tuple[float, float, float] = (0.03, 0.05, 0.04)
    finger_width_m: float = 0.01
    finger_thickness_m: float = 0.006
    opening_m: float = 0.016

    def __post_init__(self) -> None:
        sizes = (*self.palm_size_m, self.finger_width_m, self.finger_thickness_m, self.opening_m)
        if min(sizes) <= 0:
            raise RobotError(f"gripper sizes must be positive, got {self}")
        if self.finger_length_m <= 0:
            raise RobotError(
                f"tcp_offset_m={self.tcp_offset_m} must exceed the palm depth "
                f"{self.palm_size_m[2]} m (the fingers run from the palm to the TCP)"
            )

    @property
    def finger_length_m(self) -> float:
        """Length of each finger along tool z [m]."""
        return self.tcp_offset_m - self.palm_size_m[2]

    def boxes_tool(self) -> tuple[tuple[str, np.ndarray, np.ndarray], ...]:
        """``(name, size_m (3,), centre_tool_m (3,))`` of the palm and the two fingers."""
        palm = np.asarray(self.palm_size_m, dtype=float)
        finger = np.array([self.finger_width_m, self.finger_thickness_m, self.finger_length_m])
        z_finger = palm[2] + self.finger_length_m / 2.0
        y_finger = (self.opening_m + self.finger_thickness_m) / 2.0
        return (
            (GRIPPER_GEOMETRY_NAMES[0], palm, np.array([0.0, 0.0, palm[2] / 2.0])),
            (GRIPPER_GEOMETRY_NAMES[1], finger, np.array([0.0, y_finger, z_finger])),
            (GRIPPER_GEOMETRY_NAMES[2], finger, np.array([0.0, -y_finger, z_finger])),
        )


def attach_gripper(
    pin: Any,
    coal: Any,
    model: Any,
    geometry_models: tuple[Any, ...],
    tool_frame_id: int,
    spec: GripperSpec,
) -> int:
    """Add the gripper boxes to each geometry model and a ``tcp`` frame to ``model``.

    The boxes and the frame hang on the joint that carries ``tool_frame_id`` (``wrist_3_joint``
    for the UR3), placed through the tool frame's placement.

    Returns:
        The frame id of the new ``tcp`` frame.
    """
    tool = model.frames[tool_frame_id]
    T_joint_tool = tool.placement
    for name, size, centre in spec.boxes_tool():
        placement = T_joint_tool * pin.SE3(np.eye(3), centre)
        for geometry_model in geometry_models:
            obj = pin.GeometryObject(
                name, tool.parentJoint, tool_frame_id, placement, coal.Box(*size.tolist())
            )
            obj.meshColor = np.array([0.2, 0.2, 0.25, 1.0])
            geometry_model.addGeometryObject(obj)
    T_joint_tcp = T_joint_tool * pin.SE3(np.eye(3), np.array([0.0, 0.0, spec.tcp_offset_m]))
    frame = pin.Frame("tcp", tool.parentJoint, tool_frame_id, T_joint_tcp, pin.FrameType.OP_FRAME)
    return int(model.addFrame(frame, False))
