"""Robot stage: a grasp the gripper cannot reach is moved along the cable, on the same element."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from robot_stubs import Plan, Scene, Step  # noqa: E402
from robot_stubs import Point as Place  # noqa: E402

from polyroute.decomposition.base import ConvexCell  # noqa: E402
from polyroute.moves.points import CablePoint  # noqa: E402
from polyroute.robot import UR3, MotionOptions, MotionPlanningError, plan_motions  # noqa: E402


@dataclass(frozen=True)
class Cable:
    """The parts of a Configuration that CablePoint.nearby reads."""

    samples_m: np.ndarray
    sample_vertices: np.ndarray

    @property
    def arc_length_m(self) -> np.ndarray:
        steps = np.linalg.norm(np.diff(self.samples_m, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def tangent_at(self, sample: int) -> np.ndarray:
        return np.array([1.0, 0.0, 0.0])


def deck() -> ConvexCell:
    lo, hi = (0.05, -0.05, 0.0), (0.10, 0.05, 0.02)
    pts = [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    return ConvexCell.from_points(np.array(pts, dtype=float))


def cable_point(x_pick: float, cells: np.ndarray | None = None) -> CablePoint:
    """A cable along +x at y = 0 on the board, sampled every 2 mm up to x_pick (the pick)."""
    xs = np.arange(-0.06, x_pick, 0.002)
    xs = np.append(xs, x_pick)
    samples = np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, 0.003)])
    cells = np.zeros(len(xs), dtype=int) if cells is None else cells
    k = len(xs) - 1
    cable = Cable(samples, cells)
    return CablePoint(samples[k], float(cable.arc_length_m[k]), np.array([1.0, 0.0, 0.0]), k,
                      int(cells[k]), cable)  # fmt: skip


def test_nearby_stays_on_the_element_nearest_first() -> None:
    cells = np.zeros(56, dtype=int)
    cells[:50] = 3  # samples 50.. are in the pick's cell (0); the element starts there
    point = cable_point(0.0498, cells)
    near = point.nearby(0.03)
    shifts = [s for _, _, s in near]
    assert shifts == sorted(shifts, key=abs) and all(-0.03 <= s < 0 for s in shifts)
    assert len(near) == len(cells) - 50 - 1  # every earlier sample of cell 0, none of cell 3
    assert CablePoint(point.position_m, 0.0, point.tangent, 0, 0).nearby(0.03) == ()


@pytest.fixture(scope="module")
def plan_args() -> tuple:
    pick = cable_point(0.0498)  # 0.2 mm beside the deck edge: the 10 mm finger cannot fit
    place = Place(np.array([-0.05, -0.10, 0.003]))
    return UR3(), Plan((Step("s", pick, place),)), Scene(), (("deck", deck()),)


def test_unreachable_pick_is_shifted_along_the_cable(plan_args: tuple) -> None:
    robot, plan, scene, pieces = plan_args
    with pytest.raises(MotionPlanningError) as info:
        plan_motions(robot, plan, scene, fixture_pieces=pieces,
                     options=MotionOptions(max_grasp_shifts=0))  # fmt: skip
    assert info.value.waypoint == "grasp" and "shifted" not in str(info.value)
    result = plan_motions(robot, plan, scene, fixture_pieces=pieces)
    shift = result.steps[0].grasp_shift_m
    assert -0.03 <= shift < -0.004  # back along the cable, away from the deck
    grasp = next(w for w in result.steps[0].waypoints if w.name == "grasp")
    assert grasp.T_world_tcp[0, 3] == pytest.approx(0.0498 + shift, abs=1e-4)


def test_all_shifts_failing_says_what_was_tried(plan_args: tuple) -> None:
    robot, plan, scene, pieces = plan_args
    options = MotionOptions(grasp_shift_m=0.003)  # one sample back: still under the finger
    with pytest.raises(MotionPlanningError) as info:
        plan_motions(robot, plan, scene, fixture_pieces=pieces, options=options)
    message = str(info.value)
    assert "also tried 1 grasp point(s) shifted along the cable" in message
    assert "1.8 to 1.8 mm from the pick" in message and "+30" in message
