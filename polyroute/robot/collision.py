"""Collision checks of the robot against itself and the work cell (coal through pinocchio).

The work cell is the board (a box whose top is ``z = 0`` of the board frame) and the fixtures as
convex pieces (:class:`~polyroute.decomposition.base.ConvexCell`, world frame) turned into
``coal.Convex``. Every moving robot geometry (links and gripper) is paired with every work-cell
object; geometry fixed to the base (``base_link``) is not: it is mounted, its contact with the
table is intended and does not change with ``q``. Self-collision pairs are the robot's
(SRDF-filtered). The cable is not an obstacle.

Everything is placed in the robot's base frame, where the pinocchio model lives.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from polyroute.backends import import_pinocchio
from polyroute.decomposition.base import ConvexCell
from polyroute.errors import RobotError
from polyroute.robot.model import RobotModel

FixturePiece = ConvexCell | tuple[str, ConvexCell]


@dataclass(frozen=True)
class BoardSpec:
    """The board as a box.

    Attributes:
        size_m: (x, y) size of the board top [m].
        thickness_m: thickness below the top [m].
        T_world_board: 4x4 board pose; the top is ``z = 0`` of this frame, centred on it.
    """

    size_m: tuple[float, float]
    thickness_m: float
    T_world_board: np.ndarray

    @classmethod
    def from_scene(cls, scene: Any) -> BoardSpec:
        """Read ``board_size_m``, ``board_thickness_m`` and ``T_world_board`` of a scene."""
        try:
            size = tuple(float(v) for v in scene.board_size_m)
            thickness = float(scene.board_thickness_m)
            T = np.asarray(scene.T_world_board, dtype=float)
        except AttributeError as exc:
            raise RobotError(
                f"the scene needs board_size_m, board_thickness_m and T_world_board: {exc}"
            ) from exc
        if len(size) != 2 or min(size) <= 0 or thickness <= 0 or T.shape != (4, 4):
            raise RobotError(
                f"invalid board: size_m={size}, thickness_m={thickness}, T shape {T.shape}"
            )
        return cls(size_m=(size[0], size[1]), thickness_m=thickness, T_world_board=T)

    @property
    def top_z_m(self) -> float:
        """World height of the board centre's top [m]."""
        return float(self.T_world_board[2, 3])


@dataclass(frozen=True)
class ClearanceReport:
    """Collision state of one configuration.

    Attributes:
        in_collision: the robot touches the work cell or itself.
        self_collision: the robot touches itself.
        min_clearance_m: smallest distance between the robot and the work cell [m]
            (``inf`` for an empty work cell, ``<= 0`` in contact).
        closest: names of the (robot, work-cell) geometries at that distance.
    """

    in_collision: bool
    self_collision: bool
    min_clearance_m: float
    closest: tuple[str, str]


class CollisionWorld:
    """The robot's collision geometry plus one work cell, ready to query.

    Args:
        robot: the robot (its base pose places the work cell in its frame).
        board: the board box, or ``None`` for none.
        fixture_pieces: convex fixture pieces in the world frame, bare or as
            ``(fixture_name, cell)`` pairs (the form of ``Decomposition.fixture_pieces``).
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        board: BoardSpec | None = None,
        fixture_pieces: Iterable[FixturePiece] = (),
        margin_m: float = 0.001,
    ) -> None:
        if not margin_m > 0:
            raise RobotError(f"margin_m must be positive, got {margin_m}")
        self._pin = pin = import_pinocchio()
        self.margin_m = float(margin_m)
        import coal

        self.robot = robot
        self.board = board
        gm = pin.GeometryModel(robot.collision_model)  # copy: the robot's stays untouched
        n_self = len(gm.collisionPairs)
        moving = [i for i, g in enumerate(gm.geometryObjects) if g.parentJoint != 0]
        T_base_world = robot.T_base_world
        env: list[int] = []
        if board is not None:
            T_world_box = board.T_world_board.copy()
            T_world_box[:3, 3] += T_world_box[:3, 2] * (-board.thickness_m / 2.0)
            shape = coal.Box(board.size_m[0], board.size_m[1], board.thickness_m)
            env.append(self._add(gm, "board", shape, pin.SE3(T_base_world @ T_world_box)))
        for k, piece in enumerate(fixture_pieces):
            name, cell = piece if isinstance(piece, tuple) else (f"fixture_{k}", piece)
            shape = _convex(
                coal,
                cell.vertices_m @ T_base_world[:3, :3].T + T_base_world[:3, 3],
                np.asarray(cell.faces),
            )
            env.append(self._add(gm, f"{name}#{k}", shape, pin.SE3.Identity()))
        for e in env:
            for m in moving:
                gm.addCollisionPair(pin.CollisionPair(m, e))
        self._gm = gm
        self._coal = coal
        self._env_shapes = [
            (gm.geometryObjects[e].geometry, gm.geometryObjects[e].placement) for e in env
        ]
        spec = robot.gripper
        T_tcp_tool = np.eye(4)
        T_tcp_tool[2, 3] = -spec.tcp_offset_m
        self._gripper_sizes = [
            (np.asarray(size, dtype=float), T_tcp_tool @ _translation(centre))
            for _, size, centre in spec.boxes_tool()
        ]
        self._gd = pin.GeometryData(gm)
        self._gd_world = pin.GeometryData(gm)  # distances to the work cell only
        for k in range(n_self):
            self._gd_world.deactivateCollisionPair(k)
        self._gd_margin = pin.GeometryData(gm)  # contact = closer than margin_m
        for request in self._gd_margin.collisionRequests:
            request.security_margin = self.margin_m
        self._n_self = n_self
        self._radii = _motion_radii(robot.model, gm, moving)
        self._names = [g.name for g in gm.geometryObjects]
        self._pairs = [(p.first, p.second) for p in gm.collisionPairs]

    @staticmethod
    def _add(gm: Any, name: str, shape: Any, placement: Any) -> int:
        pin = import_pinocchio()
        obj = pin.GeometryObject(name, 0, 0, placement, shape)
        return int(gm.addGeometryObject(obj))

    @property
    def n_self_pairs(self) -> int:
        """Number of self-collision pairs checked."""
        return self._n_self

    @property
    def n_world_pairs(self) -> int:
        """Number of robot-versus-work-cell pairs checked."""
        return len(self._pairs) - self._n_self

    def gripper_clear(self, T_world_tcp: np.ndarray, *, rise_m: float = 0.0) -> bool:
        """Whether the gripper alone, TCP at ``T_world_tcp``, touches no work-cell object.

        With ``rise_m > 0`` the whole straight sweep of the gripper from there ``rise_m`` back
        along tool z (up, for a top-down pose) is checked, as one box per gripper box, against
        a clearance of ``margin_m``. Independent of the arm: a pose that fails here fails for
        every IK solution, so callers skip it before solving.
        """
        pin, coal = self._pin, self._coal
        T_base_tcp = self.robot.T_base_world @ np.asarray(T_world_tcp, dtype=float)
        request, result = coal.CollisionRequest(), coal.CollisionResult()
        if rise_m > 0:
            request.security_margin = self.margin_m
        for size, T_tcp_box in self._gripper_sizes:
            box = coal.Box(size[0], size[1], size[2] + rise_m)
            placement = pin.SE3(T_base_tcp @ T_tcp_box @ _translation([0.0, 0.0, -rise_m / 2]))
            for shape, env_placement in self._env_shapes:
                result.clear()
                if coal.collide(box, placement, shape, env_placement, request, result):
                    return False
        return True

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether ``q`` touches the work cell or the robot itself (stops at the first hit)."""
        pin = self._pin
        r = self.robot
        return bool(pin.computeCollisions(r.model, r.data, self._gm, self._gd, q, True))

    def clearance(self, q: np.ndarray) -> ClearanceReport:
        """Distances to the work cell and the self-collision state at ``q``."""
        pin = self._pin
        r = self.robot
        q = r.check_q(q)
        pin.computeCollisions(r.model, r.data, self._gm, self._gd, q, False)
        hits = [res.isCollision() for res in self._gd.collisionResults]
        self_hit = any(hits[: self._n_self])
        world_hit = any(hits[self._n_self :])
        best, closest = np.inf, ("", "")
        if self.n_world_pairs:
            pin.computeDistances(r.model, r.data, self._gm, self._gd_world, q)
            for k in range(self._n_self, len(self._pairs)):
                d = self._gd_world.distanceResults[k].min_distance
                if hits[k]:
                    d = min(d, 0.0)
                if d < best:
                    a, b = self._pairs[k]
                    best, closest = float(d), (self._names[a], self._names[b])
        return ClearanceReport(self_hit or world_hit, self_hit, best, closest)

    def within_margin(self, q: np.ndarray) -> bool:
        """Whether any checked pair (self or work cell) is closer than ``margin_m`` at ``q``."""
        pin, r = self._pin, self.robot
        return bool(pin.computeCollisions(r.model, r.data, self._gm, self._gd_margin, q, True))

    def motion_bound_m(self, dq: np.ndarray) -> float:
        """Bound on how far any robot point moves along a straight joint move of ``dq`` [m].

        ``max over geometries of sum_i r_i |dq_i|``, ``r_i`` bounding the distance of the
        geometry from joint ``i``'s origin in every configuration (joint offsets down the chain
        plus the geometry's bounding box), so the bound holds for the whole move.
        """
        return float(np.max(self._radii @ np.abs(np.asarray(dq, dtype=float))))

    def path_samples(self, q_path: np.ndarray) -> int:
        """Number of checks :meth:`first_contact_on_path` makes along ``q_path``."""
        qs = np.asarray(q_path, dtype=float)
        return 1 + sum(self._n_sub(b - a) for a, b in zip(qs[:-1], qs[1:], strict=True))

    def _n_sub(self, dq: np.ndarray) -> int:
        return max(1, int(np.ceil(self.motion_bound_m(dq) / self.margin_m)))

    def first_contact_on_path(self, q_path: np.ndarray) -> np.ndarray | None:
        """The first configuration of a piecewise-linear joint path closer than ``margin_m``.

        Each straight piece is cut so that no robot point moves more than ``margin_m`` between
        checks (:meth:`motion_bound_m`), and each check asks for a clearance of ``margin_m``.
        Any configuration between two passed checks is within ``margin_m / 2`` of one of them,
        so the work cell is at least ``margin_m / 2`` away and no two links touch (each moved at
        most ``margin_m / 2``): a ``None`` answer is a proof of no contact, not a sample.
        """
        qs = np.asarray(q_path, dtype=float)
        if self.within_margin(qs[0]):
            return qs[0]
        for a, b in zip(qs[:-1], qs[1:], strict=True):
            n = self._n_sub(b - a)
            for k in range(1, n + 1):
                q = a + (b - a) * (k / n)
                if self.within_margin(q):
                    return q
        return None

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Names of every pair in contact at ``q``."""
        pin = self._pin
        r = self.robot
        pin.computeCollisions(r.model, r.data, self._gm, self._gd, r.check_q(q), False)
        return [
            (self._names[a], self._names[b])
            for (a, b), res in zip(self._pairs, self._gd.collisionResults, strict=True)
            if res.isCollision()
        ]

    def first_collision_on_segment(
        self, q_from: np.ndarray, q_to: np.ndarray, *, max_step_rad: float
    ) -> np.ndarray | None:
        """The first colliding sample of the straight joint-space segment, or ``None``.

        Samples are spaced at most ``max_step_rad`` apart on every joint, end points included.
        """
        for q in segment_samples(q_from, q_to, max_step_rad=max_step_rad):
            if self.in_collision(q):
                return q
        return None


def _motion_radii(model: Any, gm: Any, moving: Sequence[int]) -> np.ndarray:
    """(n_moving, nq) bounds on the distance of each moving geometry from each joint origin [m].

    Zero for joints that do not carry the geometry; serial chain of 1-dof joints assumed.
    """
    radii = np.zeros((len(moving), model.nq))
    for row, g in enumerate(moving):
        obj = gm.geometryObjects[g]
        obj.geometry.computeLocalAABB()
        box = obj.geometry.aabb_local
        lo, hi = np.asarray(box.min_), np.asarray(box.max_)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])  # fmt: skip
        placed = corners @ obj.placement.rotation.T + obj.placement.translation
        reach = float(np.max(np.linalg.norm(placed, axis=1)))  # from its joint's origin
        joint = obj.parentJoint
        while joint > 0:
            radii[row, model.joints[joint].idx_q] = reach
            reach += float(np.linalg.norm(model.jointPlacements[joint].translation))
            joint = model.parents[joint]
    return radii


def segment_samples(
    q_from: np.ndarray, q_to: np.ndarray, *, max_step_rad: float
) -> Sequence[np.ndarray]:
    """Configurations along ``q_from -> q_to``, no joint moving more than ``max_step_rad``."""
    if max_step_rad <= 0:
        raise RobotError(f"max_step_rad must be positive, got {max_step_rad}")
    a, b = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    n = max(1, int(np.ceil(float(np.max(np.abs(b - a))) / max_step_rad)))
    return [a + (b - a) * (k / n) for k in range(n + 1)]


def _convex(coal: Any, vertices_m: np.ndarray, faces: np.ndarray) -> Any:
    """A ``coal.Convex`` from hull vertices and outward triangles."""
    if len(vertices_m) < 4 or len(faces) < 4:
        raise RobotError(
            f"a fixture piece needs at least 4 vertices and 4 faces, got {len(vertices_m)} "
            f"and {len(faces)}"
        )
    points = coal.StdVec_Vec3s()
    points.extend([np.asarray(p, dtype=float) for p in vertices_m])
    triangles = coal.StdVec_Triangle()
    triangles.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in faces])
    return coal.Convex(points, triangles)


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T
