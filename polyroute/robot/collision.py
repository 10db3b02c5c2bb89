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
from polyroute.robot.link_motion import (
    centred_boxes,
    local_corners,
    motion_radii,
    placed_boxes,
    segment_samples,
)
from polyroute.robot.model import RobotModel
from polyroute.robot.path_check import PathWalk, security_data

FixturePiece = ConvexCell | tuple[str, ConvexCell]

#: Clearance levels of the path check, in multiples of ``margin_m``: a configuration clear by
#: ``k * margin_m`` lets the next check be about ``k / 2`` times further away. No 64: a 32 mm
#: security margin on the mesh-mesh self pairs costs up to 75 ms per query (folded arm).
CLEARANCE_LEVELS = (1.0, 4.0, 16.0)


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
        margin_m: clearance every path check asks for [m].
        levels: clearance levels of :meth:`first_contact_on_path` in multiples of
            ``margin_m``, increasing from 1 (``(1.0,)``: a uniform ``margin_m`` step).
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        board: BoardSpec | None = None,
        fixture_pieces: Iterable[FixturePiece] = (),
        margin_m: float = 0.001,
        levels: Sequence[float] = CLEARANCE_LEVELS,
    ) -> None:
        if not margin_m > 0:
            raise RobotError(f"margin_m must be positive, got {margin_m}")
        levels = tuple(float(f) for f in levels)
        if not levels or levels[0] != 1.0 or list(levels) != sorted(set(levels)):
            raise RobotError(f"levels must start at 1.0 and increase, got {tuple(levels)}")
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
        # contact = closer than the level; level 0 is margin_m, the others let
        # first_contact_on_path take longer steps where the clearance is larger
        self.levels_m = tuple(self.margin_m * float(f) for f in levels)
        self._gd_margin = security_data(pin, gm, self.margin_m)
        self._clearances: dict[bytes, ClearanceReport] = {}
        self._n_self = n_self
        self._radii = motion_radii(robot.model, gm, moving)
        self._names = [g.name for g in gm.geometryObjects]
        self._pairs = [(p.first, p.second) for p in gm.collisionPairs]
        self._local_corners = {g: local_corners(gm.geometryObjects[g]) for g in moving + env}
        world = self._pairs[n_self:]
        self._box_geoms = moving
        self._world_first = [a for a, _ in world]
        row = {g: i for i, g in enumerate(moving)}
        self._world_rows = np.array([row[a] for a in self._world_first], dtype=int)
        self._box_centre, self._box_half = centred_boxes(gm, moving)  # own frames
        self._self_geoms = sorted({g for pair in self._pairs[:n_self] for g in pair})
        self._self_centre, self._self_half = centred_boxes(gm, self._self_geoms)
        self._self_rows = np.array([row.get(g, -1) for g in self._self_geoms], dtype=int)
        at = {g: i for i, g in enumerate(self._self_geoms)}
        self._self_a = np.array([at[a] for a, _ in self._pairs[:n_self]], dtype=int)
        self._self_b = np.array([at[b] for _, b in self._pairs[:n_self]], dtype=int)
        env_boxes = {}
        for e in env:
            M = gm.geometryObjects[e].placement
            pts = self._local_corners[e] @ M.rotation.T + M.translation
            env_boxes[e] = (pts.min(axis=0), pts.max(axis=0))
        self._env_lo = np.array([env_boxes[b][0] for _, b in world]).reshape(-1, 3)
        self._env_hi = np.array([env_boxes[b][1] for _, b in world]).reshape(-1, 3)
        self._walk = PathWalk(
            robot, gm, levels_m=self.levels_m, radii=self._radii,
            pair_boxes=self._grown_box_distances,
        )  # fmt: skip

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
        """Distances to the work cell and the self-collision state at ``q``.

        Exact distances are computed pair by pair in the order of their bounding-box distance
        (a lower bound), stopping once that bound reaches the smallest distance found; the same
        answer as every pair's distance, from a few pairs. Answers are kept per ``q``.
        """
        pin = self._pin
        r = self.robot
        q = r.check_q(q)
        key = q.tobytes()
        known = self._clearances.get(key)
        if known is not None:
            return known
        gd = self._gd_world
        pin.computeCollisions(r.model, r.data, self._gm, self._gd, q, False)
        hits = [res.isCollision() for res in self._gd.collisionResults]
        self_hit = any(hits[: self._n_self])
        world_hit = any(hits[self._n_self :])
        best, closest = np.inf, ("", "")
        if self.n_world_pairs:
            pin.updateGeometryPlacements(r.model, r.data, self._gm, gd, q)
            lower = self._box_distances(gd)
            found: dict[int, float] = {}  # world pair -> distance
            for j in np.argsort(lower):
                if lower[j] >= min(found.values(), default=np.inf):
                    break
                found[int(j)] = self._distance(gd, self._n_self + int(j))
            for j in range(len(lower)):  # pairs in contact count whatever their box distance
                if hits[self._n_self + j] and j not in found:
                    found[j] = self._distance(gd, self._n_self + j)
            for j, d in found.items():
                k = self._n_self + j
                d = min(d, 0.0) if hits[k] else d
                if d < best:
                    a, b = self._pairs[k]
                    best, closest = d, (self._names[a], self._names[b])
        report = ClearanceReport(self_hit or world_hit, self_hit, best, closest)
        if len(self._clearances) > 100_000:
            self._clearances.clear()
        self._clearances[key] = report
        return report

    def _distance(self, gd: Any, pair: int) -> float:
        return float(self._pin.computeDistance(self._gm, gd, pair).min_distance)

    def _box_distances(self, gd: Any, grow_m: np.ndarray | float = 0.0) -> np.ndarray:
        """Distance between the world-aligned boxes of each work-cell pair (a lower bound) [m].

        ``grow_m``: per moving geometry (in ``moving`` order), how much its box is grown first.
        """
        centre, half = placed_boxes(gd, self._box_geoms, self._box_centre, self._box_half)
        half = half + np.reshape(grow_m, (-1, 1))
        lo_pair = (centre - half)[self._world_rows]
        hi_pair = (centre + half)[self._world_rows]
        gap = np.maximum(0.0, np.maximum(self._env_lo - hi_pair, lo_pair - self._env_hi))
        return np.linalg.norm(gap, axis=1)

    def _self_box_distances(self, gd: Any, grow_m: np.ndarray) -> np.ndarray:
        """The same bound for the self pairs, moving geometries grown by ``grow_m`` [m]."""
        if not self._n_self:
            return np.zeros(0)
        centre, half = placed_boxes(gd, self._self_geoms, self._self_centre, self._self_half)
        grow = np.where(self._self_rows >= 0, np.asarray(grow_m)[self._self_rows], 0.0)
        lo, hi = centre - half - grow[:, None], centre + half + grow[:, None]
        a, b = self._self_a, self._self_b
        gap = np.maximum(0.0, np.maximum(lo[a] - hi[b], lo[b] - hi[a]))
        return np.linalg.norm(gap, axis=1)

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
        return self._walk.motion_bound_m(dq)

    def path_samples(self, q_path: np.ndarray) -> int:
        """Number of configurations :meth:`first_contact_on_path` checks along ``q_path``."""
        return self._walk.walk(q_path)[1]

    def first_contact_on_path(self, q_path: np.ndarray) -> np.ndarray | None:
        """The first configuration of a piecewise-linear joint path closer than ``margin_m``.

        Each checked configuration gets the largest clearance level ``c`` of
        :attr:`levels_m` it passes (one collision query with security margin ``c`` per level
        tried; ``margin_m`` is the smallest). The next check is where no robot point has moved
        more than ``c / 2 + margin_m / 2`` (:meth:`motion_bound_m`). Any configuration between
        two passed checks (levels ``c_a``, ``c_b``) is within ``c_a / 2`` of the first or
        ``c_b / 2`` of the second, so the work cell is at least ``margin_m / 2`` away and no two
        links touch (each moved at most half the clearance they had): a ``None`` answer is a
        proof of no contact, not a sample. With one level this is a uniform ``margin_m`` step.
        Work-cell pairs the piece cannot bring that close are not asked
        (:class:`~polyroute.robot.path_check.PathWalk`).
        """
        return self._walk.walk(q_path)[0]

    def _grown_box_distances(self, q: np.ndarray, grow_m: np.ndarray) -> np.ndarray:
        """Box distance of every pair (self pairs first) at ``q``, moving boxes grown [m]."""
        r, gd = self.robot, self._gd_world
        self._pin.updateGeometryPlacements(r.model, r.data, self._gm, gd, q)
        return np.concatenate([self._self_box_distances(gd, grow_m),
                               self._box_distances(gd, grow_m)])  # fmt: skip

    def colliding_pairs(
        self, q: np.ndarray, *, within_margin: bool = False
    ) -> list[tuple[str, str]]:
        """Names of the pairs in contact at ``q`` (or closer than ``margin_m``), self first."""
        pin = self._pin
        r = self.robot
        gd = self._gd_margin if within_margin else self._gd
        pin.computeCollisions(r.model, r.data, self._gm, gd, r.check_q(q), False)
        return [
            (self._names[a], self._names[b])
            for (a, b), res in zip(self._pairs, gd.collisionResults, strict=True)
            if res.isCollision()
        ]

    def is_self_pair(self, names: tuple[str, str]) -> bool:
        """Whether a pair of geometry names is a self-collision pair (both on the robot)."""
        k = self._pairs.index((self._names.index(names[0]), self._names.index(names[1])))
        return k < self._n_self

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
