"""Robot models: a URDF (plus SRDF self-collision filter) with a parallel gripper and a TCP frame.

Only this package imports pinocchio, always through :func:`polyroute.backends.import_pinocchio`,
and coal only after it. A :class:`RobotModel` keeps the kinematics in the robot's base frame; the
base pose ``T_world_base`` maps it into the world, so moving the base costs nothing.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from polyroute.backends import import_pinocchio
from polyroute.errors import RobotError
from polyroute.graph import KeepOut
from polyroute.robot.errors import FrameNotFoundError
from polyroute.robot.gripper import DEFAULT_TCP_OFFSET_M, GripperSpec, attach_gripper

_ERD_ROBOTS = "cmeel.prefix/share/example-robot-data/robots"
UR3_URDF = "ur_description/urdf/ur3_robot.urdf"
#: The only UR3 SRDF shipped by example-robot-data; it filters adjacent links and a tool0 gripper.
UR3_SRDF = "ur_description/srdf/ur3_gripper.srdf"

#: Default UR3 base pose on the bundled board: 0.30 m behind the board centre, facing +y.
DEFAULT_T_WORLD_BASE = np.array(
    [[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, -0.30], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)

#: Elbow-up, tool-down UR3 configuration in front of the base (base x axis) [rad].
UR3_Q_HOME = np.array([0.0, -1.2, 1.5, -1.87, -np.pi / 2, 0.0])
#: No grasp, place or carried path closer than this to the UR3's base axis [m]. With the tool
#: pointing down at the cable's height, the home configuration's arm branch reaches from
#: 0.21 m out to 0.55 m (measured along five rays over the bundled board, ``docs/robot.md``,
#: "Reach"); the wrist-flipped branch only 0.16-0.35 m, and a held cable cannot be carried
#: from one branch to the other.
UR3_KEEP_OUT_M = 0.22


def _coal() -> Any:
    import_pinocchio()  # coal only after pinocchio
    import coal

    return coal


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data package.

    Raises:
        RobotError: example-robot-data is not installed.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise RobotError(
            "example-robot-data is not installed; `pip install example-robot-data` provides the "
            "UR3 description"
        ) from exc
    return Path(str(dist.locate_file(_ERD_ROBOTS)))


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A fixed-base arm with a parallel gripper, its TCP frame and its collision geometry.

    Holds one pinocchio ``Data`` scratch space: use one instance per thread.

    Attributes:
        model: the pinocchio ``Model`` (base frame), with the added ``tcp`` frame.
        collision_model: pinocchio ``GeometryModel`` of the collision meshes plus the gripper
            boxes, with the SRDF-filtered self-collision pairs.
        visual_model: pinocchio ``GeometryModel`` of the visual meshes plus the gripper boxes.
        tool_frame: name of the flange frame the gripper is mounted on.
        gripper: the gripper sizes; ``gripper.tcp_offset_m`` places ``tcp`` on tool z [m].
        T_world_base: 4x4 base pose in the world.
        q_lower: lower joint limits used by IK and planning [rad].
        q_upper: upper joint limits used by IK and planning [rad].
        q_home: a collision-free reference configuration, the first IK seed [rad].
        urdf_path: the URDF that was loaded.
        srdf_path: the SRDF whose ``disable_collisions`` filtered the self-collision pairs.
        keep_out_m: radius about the base's z axis where no grasp, place or carried path is
            planned [m] (:meth:`keep_out`); 0: none.
    """

    model: Any
    collision_model: Any
    visual_model: Any
    tool_frame: str
    gripper: GripperSpec
    T_world_base: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    q_home: np.ndarray
    urdf_path: Path
    srdf_path: Path | None
    data: Any = field(init=False, repr=False)
    keep_out_m: float = 0.0

    def __post_init__(self) -> None:
        T = np.asarray(self.T_world_base, dtype=float)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
            raise RobotError(f"T_world_base must be a 4x4 rigid transform, got\n{T}")
        object.__setattr__(self, "T_world_base", T)
        object.__setattr__(self, "data", self.model.createData())

    # ----------------------------------------------------------------- loading
    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | Path,
        *,
        package_dirs: Sequence[str | Path] = (),
        srdf: str | Path | None = None,
        tool_frame: str = "tool0",
        tcp_offset_m: float = DEFAULT_TCP_OFFSET_M,
        gripper: GripperSpec | None = None,
        T_world_base: np.ndarray | None = None,
        joint_range_rad: float | None = None,
        q_home: np.ndarray | None = None,
        keep_out_m: float = 0.0,
    ) -> RobotModel:
        """Load a fixed-base arm from a URDF and mount the parallel gripper on ``tool_frame``.

        Args:
            urdf_path: the URDF file.
            package_dirs: folders that resolve ``package://`` mesh URIs.
            srdf: SRDF whose ``disable_collisions`` pairs are removed from all self-collision
                pairs; without one, pairs of geometries on adjacent joints are removed.
            tool_frame: flange frame to mount the gripper on.
            tcp_offset_m: flange-to-fingertip distance along tool z [m] (ignored when
                ``gripper`` is given).
            gripper: full gripper sizes.
            T_world_base: 4x4 base pose in the world (identity by default).
            joint_range_rad: when given, joint limits are narrowed to ``[-r, r]``.
            q_home: reference configuration (the middle of the limits by default).
            keep_out_m: radius about the base axis where no grasp, place or carried path is
                planned [m].

        Raises:
            RobotError: the files are missing or cannot be parsed.
            FrameNotFoundError: ``tool_frame`` is not a frame of the URDF.
        """
        pin = import_pinocchio()
        coal = _coal()
        urdf = Path(urdf_path)
        if not urdf.is_file():
            raise RobotError(f"URDF file not found: {urdf} (pass an existing .urdf path)")
        srdf_path = Path(srdf) if srdf is not None else None
        if srdf_path is not None and not srdf_path.is_file():
            raise RobotError(f"SRDF file not found: {srdf_path} (pass an existing .srdf path)")
        try:
            model, collision, visual = pin.buildModelsFromUrdf(
                str(urdf), package_dirs=[str(p) for p in package_dirs]
            )
        except (RuntimeError, ValueError) as exc:
            raise RobotError(
                f"cannot load URDF {urdf}: {exc} (are the mesh package_dirs right? given: "
                f"{[str(p) for p in package_dirs]})"
            ) from exc
        if not model.existFrame(tool_frame):
            raise FrameNotFoundError("frame", tool_frame, [f.name for f in model.frames])
        spec = gripper if gripper is not None else GripperSpec(tcp_offset_m=tcp_offset_m)
        attach_gripper(pin, coal, model, (collision, visual), model.getFrameId(tool_frame), spec)
        collision.addAllCollisionPairs()
        if srdf_path is not None:
            try:
                pin.removeCollisionPairs(model, collision, str(srdf_path))
            except (RuntimeError, ValueError) as exc:
                raise RobotError(f"cannot read SRDF {srdf_path}: {exc}") from exc
        else:
            _remove_adjacent_pairs(pin, model, collision)
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        if joint_range_rad is not None:
            lower = np.maximum(lower, -joint_range_rad)
            upper = np.minimum(upper, joint_range_rad)
        home = (lower + upper) / 2.0 if q_home is None else np.asarray(q_home, dtype=float)
        if home.shape != (model.nq,):
            raise RobotError(f"q_home must have {model.nq} entries, got shape {home.shape}")
        return cls(
            model=model,
            collision_model=collision,
            visual_model=visual,
            tool_frame=tool_frame,
            gripper=spec,
            T_world_base=np.eye(4) if T_world_base is None else T_world_base,
            q_lower=lower,
            q_upper=upper,
            q_home=np.clip(home, lower, upper),
            urdf_path=urdf,
            srdf_path=srdf_path,
            keep_out_m=float(keep_out_m),
        )

    def keep_out(self, T_world_board: np.ndarray) -> KeepOut | None:
        """The disk about the base axis that grasps, places and carried paths avoid; ``None``: none.

        Pass it to :func:`polyroute.manipulation_plan` (``keep_out=``) when this robot will
        carry out the plan.
        """
        if self.keep_out_m <= 0.0:
            return None
        return KeepOut.around(self.T_world_base[:3, 3], self.keep_out_m, T_world_board)

    def with_base(self, T_world_base: np.ndarray) -> RobotModel:
        """The same robot standing at another base pose (the pinocchio models are shared)."""
        return dataclasses.replace(self, T_world_base=np.asarray(T_world_base, dtype=float))

    # ---------------------------------------------------------------- queries
    @property
    def nq(self) -> int:
        """Number of joint coordinates."""
        return int(self.model.nq)

    @property
    def T_base_world(self) -> np.ndarray:
        """The inverse of ``T_world_base``."""
        T = np.eye(4)
        R = self.T_world_base[:3, :3]
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ self.T_world_base[:3, 3]
        return T

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame of the model."""
        return tuple(f.name for f in self.model.frames)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the actuated joints, in ``q`` order."""
        return tuple(self.model.names[1:])

    def frame_id(self, name: str) -> int:
        """Index of frame ``name``.

        Raises:
            FrameNotFoundError: no such frame; the message lists the valid names.
        """
        if not self.model.existFrame(name):
            raise FrameNotFoundError("frame", name, self.frame_names)
        return int(self.model.getFrameId(name))

    @property
    def tcp_frame_id(self) -> int:
        """Index of the ``tcp`` frame."""
        return self.frame_id("tcp")

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """``q`` as a float array of the right shape.

        Raises:
            RobotError: wrong number of joint values, or non-finite values.
        """
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.nq,) or not np.all(np.isfinite(arr)):
            raise RobotError(f"q must be {self.nq} finite joint values [rad], got {q!r}")
        return arr

    def within_limits(self, q: np.ndarray, *, tol_rad: float = 1e-9) -> bool:
        """Whether ``q`` lies inside the planning joint limits."""
        return bool(np.all(q >= self.q_lower - tol_rad) and np.all(q <= self.q_upper + tol_rad))

    def fk(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """World pose ``T_world_frame`` (4x4) of ``frame`` at configuration ``q``."""
        pin = import_pinocchio()
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.check_q(q))
        T_base_frame = pin.updateFramePlacement(self.model, self.data, fid).homogeneous
        return self.T_world_base @ T_base_frame

    def frame_jacobian(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """(6, nq) Jacobian of ``frame`` in its own (LOCAL) frame: twist = J @ dq."""
        pin = import_pinocchio()
        fid = self.frame_id(frame)
        return np.array(
            pin.computeFrameJacobian(self.model, self.data, self.check_q(q), fid, pin.LOCAL)
        )

    def self_collision_pairs(self) -> tuple[tuple[str, str], ...]:
        """Names of the geometry pairs checked for self-collision (after SRDF filtering)."""
        objs = self.collision_model.geometryObjects
        return tuple(
            (objs[p.first].name, objs[p.second].name) for p in self.collision_model.collisionPairs
        )


def _remove_adjacent_pairs(pin: Any, model: Any, collision: Any) -> None:
    """Drop collision pairs of geometries on the same or on parent/child joints."""
    objs = collision.geometryObjects
    keep = []
    for pair in collision.collisionPairs:
        a, b = objs[pair.first].parentJoint, objs[pair.second].parentJoint
        if a == b or model.parents[a] == b or model.parents[b] == a:
            continue
        keep.append(pin.CollisionPair(pair.first, pair.second))
    collision.removeAllCollisionPairs()
    for pair in keep:
        collision.addCollisionPair(pair)


def UR3(  # noqa: N802 - a constructor-like factory named after the robot
    *,
    T_world_base: np.ndarray | None = None,
    tcp_offset_m: float = DEFAULT_TCP_OFFSET_M,
    gripper: GripperSpec | None = None,
    joint_range_rad: float = np.pi,
) -> RobotModel:
    """The UR3 of example-robot-data with the parallel gripper on ``tool0``.

    Args:
        T_world_base: base pose (default :data:`DEFAULT_T_WORLD_BASE`: 0.30 m behind the centre
            of the bundled board, base x axis along world +y).
        tcp_offset_m: flange-to-fingertip distance along tool z [m].
        gripper: full gripper sizes (overrides ``tcp_offset_m``).
        joint_range_rad: joint limits narrowed to ``[-r, r]``; the URDF allows +-2 pi on five
            joints, which only adds duplicate solutions and wrist wind-up.
    """
    robots = example_robot_data_dir()
    return RobotModel.from_urdf(
        robots / UR3_URDF,
        package_dirs=(robots.parent.parent,),  # mesh URIs are package://example-robot-data/...
        srdf=robots / UR3_SRDF,
        tool_frame="tool0",
        tcp_offset_m=tcp_offset_m,
        gripper=gripper,
        T_world_base=DEFAULT_T_WORLD_BASE if T_world_base is None else T_world_base,
        joint_range_rad=joint_range_rad,
        q_home=UR3_Q_HOME,
        keep_out_m=UR3_KEEP_OUT_M,
    )
