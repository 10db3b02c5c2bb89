"""The pieces of a timed path: splines between rests, their toppra parameterisation, samples.

The machinery behind :func:`polyroute.robot.timing.time_path` (see that module's docstring):
a path's knots are cut into pieces from rest to rest (:func:`rest_pieces`), each fitted with a
cubic spline in chord length (:class:`Piece`) and split where the spline strays from the
straight joint moves (:func:`split_deviating`); each piece is parameterised by toppra within
the joint limits, and the pieces are sampled at the control period into one trajectory
(:func:`assemble`), stretched in time where a sample would break a limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from polyroute.errors import RobotError
from polyroute.robot.records import TimedTrajectory

if TYPE_CHECKING:
    from polyroute.robot.timing import TimingOptions

#: Knots closer than this are one point: the arm is at rest there [rad].
_SAME_KNOT_RAD = 1e-9
#: Fewest toppra grid intervals on a piece.
_MIN_GRID_INTERVALS = 8
#: Points per knot interval at which the spline's distance from the straight move is measured.
_DEVIATION_SAMPLES = 8


@dataclass(frozen=True)
class Piece:
    """Knots ``a..b`` of the path, from rest to rest, with their spline in chord length."""

    a: int
    b: int
    s: np.ndarray  # (b - a + 1,) chord length at each knot [rad]
    path: Any  # toppra.SplineInterpolator, or None for a piece of length 0

    @classmethod
    def fit(cls, ta: ModuleType, q: np.ndarray, a: int, b: int) -> Piece:
        """Knots ``a..b`` of ``q`` and their spline (``None`` when they are one point)."""
        steps = np.linalg.norm(np.diff(q[a : b + 1], axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        if s[-1] <= _SAME_KNOT_RAD:
            return cls(a, b, s, None)
        return cls(a, b, s, ta.SplineInterpolator(s, q[a : b + 1]))

    def deviation_rad(self, q: np.ndarray) -> np.ndarray:
        """Largest distance of the spline from the straight move, per knot interval [rad]."""
        if self.path is None or self.b - self.a < 2:
            return np.zeros(max(self.b - self.a, 0))
        f = np.linspace(0.0, 1.0, _DEVIATION_SAMPLES + 2)[1:-1]
        h = np.diff(self.s)
        ss = self.s[:-1, None] + h[:, None] * f[None, :]
        curve = np.asarray(self.path(ss.ravel())).reshape(len(h), len(f), -1)
        knots = q[self.a : self.b + 1]
        line = knots[:-1, None, :] + (knots[1:] - knots[:-1])[:, None, :] * f[None, :, None]
        return np.max(np.linalg.norm(curve - line, axis=2), axis=1)


def rest_pieces(q: np.ndarray, rests: list[int]) -> list[tuple[int, int]]:
    """Knot ranges between rests: the ends, ``rests`` and repeated knots."""
    same = np.flatnonzero(np.max(np.abs(np.diff(q, axis=0)), axis=1) <= _SAME_KNOT_RAD)
    cuts = sorted({0, len(q) - 1, *rests, *same.tolist(), *(same + 1).tolist()})
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def split_deviating(
    ta: ModuleType, q: np.ndarray, parts: list[Piece], options: TimingOptions
) -> list[Piece]:
    """Split pieces at knots until every spline keeps to its straight moves."""
    done: list[Piece] = []
    todo = list(reversed(parts))
    while todo:
        piece = todo.pop()
        dev = piece.deviation_rad(q)
        if dev.size == 0 or dev.max() <= options.max_path_deviation_rad:
            done.append(piece)
            continue
        k = piece.a + int(np.argmax(dev))  # worst interval: knots k, k + 1
        inner = [i for i in (k, k + 1) if piece.a < i < piece.b]
        cut = max(inner, key=lambda i: _turn_rad(q, i))
        todo += [Piece.fit(ta, q, cut, piece.b), Piece.fit(ta, q, piece.a, cut)]
    return done


def _turn_rad(q: np.ndarray, i: int) -> float:
    """Angle between the moves into and out of knot ``i`` [rad]."""
    u, v = q[i] - q[i - 1], q[i + 1] - q[i]
    cos = float(u @ v) / max(float(np.linalg.norm(u) * np.linalg.norm(v)), 1e-300)
    return math.acos(min(1.0, max(-1.0, cos)))


@dataclass(frozen=True)
class _Timing:
    """toppra's parameterisation of one piece: gridpoints, path speed, times, path accel.

    Evaluated with constant path acceleration between gridpoints, as toppra's
    ``ParametrizeConstAccel`` does (its spline parametrizer can overshoot the limits).
    """

    ss: np.ndarray
    sd: np.ndarray
    ts: np.ndarray
    us: np.ndarray

    def evaluate(self, path: Any, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd at times ``tau`` of toppra's constant-path-acceleration profile."""
        idx = np.clip(np.searchsorted(self.ts, tau, side="right") - 1, 0, len(self.us) - 1)
        dt = tau - self.ts[idx]
        u = self.us[idx]
        s = np.clip(self.ss[idx] + self.sd[idx] * dt + 0.5 * u * dt**2, self.ss[0], self.ss[-1])
        sd = np.maximum(self.sd[idx] + u * dt, 0.0)
        d1 = np.asarray(path(s, 1))
        qd = d1 * sd[:, None]
        qdd = np.asarray(path(s, 2)) * (sd**2)[:, None] + d1 * u[:, None]
        return np.asarray(path(s)), qd, qdd


def _parameterise(
    ta: ModuleType, piece: Piece, speed: np.ndarray, accel: np.ndarray, options: TimingOptions
) -> _Timing:
    """Run TOPP-RA on one piece, from rest to rest, on a grid through its knots."""
    h = np.diff(piece.s)
    step = min(options.grid_step_rad, piece.s[-1] / _MIN_GRID_INTERVALS)
    parts = [np.linspace(s0, s0 + hk, max(1, math.ceil(hk / step)) + 1)[:-1]
             for s0, hk in zip(piece.s[:-1], h, strict=True)]  # fmt: skip
    grid = np.concatenate([*parts, piece.s[-1:]])
    constraint, algorithm = ta.constraint, ta.algorithm
    limits = [
        constraint.JointVelocityConstraint(np.column_stack([-speed, speed])),
        constraint.JointAccelerationConstraint(
            np.column_stack([-accel, accel]),
            discretization_scheme=constraint.DiscretizationType.Interpolation,
        ),
    ]
    try:
        instance = algorithm.TOPPRA(limits, piece.path, gridpoints=grid, solver_wrapper="seidel")
        _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        raise RobotError(f"toppra failed on knots {piece.a}-{piece.b}: {exc}") from exc
    if sd is None or not np.all(np.isfinite(sd)) or np.any(sd[1:-1] <= 0.0):
        raise RobotError(
            f"toppra found no parameterisation of knots {piece.a}-{piece.b} within the limits "
            f"(speed {speed.tolist()} rad/s, acceleration {accel.tolist()} rad/s^2)"
        )
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    ds = np.diff(grid)
    ts = np.concatenate([[0.0], np.cumsum(2.0 * ds / (sd[:-1] + sd[1:]))])
    us = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
    return _Timing(grid, sd, ts, us)


def assemble(
    ta: ModuleType,
    q: np.ndarray,
    pieces: list[Piece],
    speed: np.ndarray,
    accel: np.ndarray,
    options: TimingOptions,
) -> TimedTrajectory:
    """Sample every piece at the control period, end to end, and record the knot times."""
    dt = options.control_period_s
    t_rows, q_rows, qd_rows, qdd_rows = [np.zeros(1)], [q[:1]], [np.zeros_like(q[:1])], []
    knot_t = np.zeros(len(q))
    rests = [0.0]
    t0, periods = 0.0, 0  # the start of the next piece: t0 = periods * dt [s]
    for piece in sorted(pieces, key=lambda p: p.a):
        if piece.path is None:
            knot_t[piece.a : piece.b + 1] = t0
            continue
        timing = _parameterise(ta, piece, speed, accel, options)
        n, stretch, samples = _stretched_samples(piece.path, timing, speed, accel, dt)
        qs, qds, qdds = samples
        if not qdd_rows:  # the start: at rest, accelerating
            qdd_rows.append(qdds[:1])
        t_rows.append(dt * np.arange(periods + 1, periods + n + 1))
        q_rows.append(qs[1:])
        qd_rows.append(qds[1:])
        qdd_rows.append(qdds[1:])
        grid_index = np.searchsorted(timing.ss, piece.s)
        knot_t[piece.a : piece.b + 1] = t0 + stretch * timing.ts[grid_index]
        periods += n
        t0 = periods * dt
        knot_t[piece.b] = t0
        rests.append(t0)
    if not qdd_rows:  # every piece has length 0: the arm never moves
        qdd_rows.append(np.zeros_like(q[:1]))
    return TimedTrajectory(
        t_s=np.concatenate(t_rows),
        q=np.vstack(q_rows),
        qd=np.vstack(qd_rows),
        qdd=np.vstack(qdd_rows),
        duration_s=t0,
        knot_t_s=knot_t,
        rest_t_s=np.array(rests),
        control_period_s=dt,
    )


def _stretched_samples(
    path: Any, timing: _Timing, speed: np.ndarray, accel: np.ndarray, dt: float
) -> tuple[int, float, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Samples of one piece every ``dt``, slowed uniformly so that every sample keeps the limits.

    Slowing time by ``c`` keeps the path and divides the speed by ``c`` and the acceleration by
    ``c**2``; ``c >= 1`` is chosen so that the piece lasts a whole number ``n`` of periods.
    Returns ``n``, ``c`` and (q, qd, qdd) at the ``n + 1`` samples (both ends at rest).
    """
    duration = float(timing.ts[-1])
    dense = np.union1d(np.linspace(0.0, duration, max(2, math.ceil(4 * duration / dt) + 1)),
                       timing.ts)  # fmt: skip
    _, qd, qdd = timing.evaluate(path, dense)
    c = max(1.0, _ratio(qd, qdd, speed, accel))
    for _ in range(8):
        n = max(1, math.ceil(c * duration / dt - 1e-9))
        c = n * dt / duration
        tau = np.minimum(dt * np.arange(n + 1) / c, duration)
        qs, qd, qdd = timing.evaluate(path, tau)
        qd, qdd = qd / c, qdd / c**2
        qd[0] = qd[-1] = 0.0
        ratio = _ratio(qd, qdd, speed, accel)
        if ratio <= 1.0:
            return n, c, (qs, qd, qdd)
        c *= ratio * (1.0 + 1e-9)
    raise RobotError(f"could not keep the joint limits when sampling a {duration:.3f} s piece")


def _ratio(qd: np.ndarray, qdd: np.ndarray, speed: np.ndarray, accel: np.ndarray) -> float:
    """The time stretch that brings the worst sample back within the limits."""
    return max(float(np.max(np.abs(qd) / speed)), math.sqrt(float(np.max(np.abs(qdd) / accel))))
