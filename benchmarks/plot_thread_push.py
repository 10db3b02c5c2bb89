"""Draw the bundled demo's thread of bridge_1 by a stage, a push and a pull (kinematic engine).

The bundled demo cable (``meshes/nist_board/cables/current.csv``) runs under bridge_1; its goal
goes round it. With the modelled gripper the plan frees the head by the north mouth, then
threads it back out: ``stage`` brings the head to the mouth with the fingers' room to the deck,
``push`` holds the cable a stub behind the head and pushes the head under the deck and out of
the far mouth (the fingers stop short of the deck), ``pull`` grasps the protruding head and
carries it on. The figure shows the three held-point paths from above and from the side (along
the tunnel), the region within the fingers' reach of the deck, and the cable before the stage,
after the push and after the pull::

    python benchmarks/plot_thread_push.py --out docs/images/thread_push.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

import polyroute  # noqa: E402
from polyroute.encoding import read_cable  # noqa: E402
from polyroute.motion.carry import CarryOptions  # noqa: E402


def main() -> None:
    """Plan the demo, replay its steps up to the pull of the thread move, draw them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images/thread_push.png"))
    args = parser.parse_args()
    scene = polyroute.load_scene("nist_board")
    graph = polyroute.build_graph(polyroute.decompose(scene), scene)
    sim = polyroute.make_simulator(scene, graph.fixture_pieces, engine="kinematic")
    folder = scene.folder / "cables"
    current = polyroute.encode(read_cable(folder / "current.csv"), graph)
    goal = polyroute.encode(read_cable(folder / "goal.csv"), graph)
    plan = polyroute.plan_route(current, goal, graph=graph)
    steps = polyroute.manipulation_plan(
        plan, graph, current_points=current, goal_points=goal, simulator=sim, max_moves=3
    ).steps
    k_push = next(k for k, s in enumerate(steps) if s.phase == "push")
    k_stage = k_push - 1 if steps[k_push - 1].phase == "stage" else k_push
    shown = steps[k_stage : k_push + 2]
    sim.reset(current.samples_m)  # replay: the cable before the stage, after the push and pull
    cables = {}
    for k, step in enumerate(steps[: k_push + 2]):
        if k == k_stage:
            cables["before the stage"] = sim.cable_points()
        sim.execute(step.motion)
        if k == k_push:
            cables["after the push"] = sim.cable_points()
    cables["after the pull"] = sim.cable_points()
    T_board_world = np.linalg.inv(graph.T_world_board)

    def board(points: np.ndarray) -> np.ndarray:
        return np.asarray(points) @ T_board_world[:3, :3].T + T_board_world[:3, 3]

    reach = CarryOptions().finger_reach_m
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5.5), width_ratios=[1.1, 1])
    for name, piece in graph.fixture_pieces:
        v = board(piece.vertices_m)
        if np.linalg.norm(v[:, :2].mean(0) - [-0.07, -0.02]) > 0.12:
            continue
        hull = v[ConvexHull(v[:, :2]).vertices, :2]
        deck = v[:, 2].min() > 0.002
        top.fill(*hull.T, color="tab:brown" if deck else "0.6", alpha=0.35 if deck else 0.6)
        if name == "bridge_1":
            y0, y1, z0, z1 = v[:, 1].min(), v[:, 1].max(), v[:, 2].min(), v[:, 2].max()
            side.fill([y0, y1, y1, y0], [z0, z0, z1, z1], color="tab:brown", alpha=0.35)
            if deck:
                x0, x1 = v[:, 0].min(), v[:, 0].max()
                box = [[x0 - reach, y0 - reach], [x1 + reach, y0 - reach],
                       [x1 + reach, y1 + reach], [x0 - reach, y1 + reach]]  # fmt: skip
                top.fill(*np.array(box).T, fill=False, hatch="//", edgecolor="tab:red", lw=0.5)
                side.fill([y0 - reach, y1 + reach, y1 + reach, y0 - reach], [0, 0, z1, z1],
                          fill=False, hatch="//", edgecolor="tab:red", lw=0.5)  # fmt: skip
    styles = {
        "before the stage": ("0.4", "--"),
        "after the push": ("tab:blue", "-"),
        "after the pull": ("k", "-"),
    }
    for label, points in cables.items():
        p = board(points)
        colour, line = styles[label]
        top.plot(p[:, 0], p[:, 1], line, color=colour, lw=1.3, label=f"cable {label}")
        side.plot(p[:, 1], p[:, 2], line, color=colour, lw=1.0)
    colours = {"stage": "tab:olive", "push": "tab:green", "pull": "tab:orange"}
    for step in shown:
        carry = board(step.motion.carry_m)
        label = f"{step.phase}: held point" + (
            f" (stub {step.motion.lead_m * 1e3:.0f} mm ahead)" if step.motion.lead_m else ""
        )
        colour = colours.get(step.phase, "tab:gray")
        top.plot(carry[:, 0], carry[:, 1], "o-", color=colour, ms=3, lw=2, label=label)
        side.plot(carry[:, 1], carry[:, 2], "o-", color=colour, ms=3, lw=2)
        if len(step.motion.ahead_m):
            ahead = board(step.motion.ahead_m)
            top.plot(*ahead[:, :2].T, ":", color="tab:purple", lw=3, zorder=5,
                     label="push: the end's way on, under the deck")  # fmt: skip
            side.plot(ahead[:, 1], ahead[:, 2], ":", color="tab:purple", lw=3, zorder=5)
    top.set(xlim=(-0.16, 0.02), ylim=(-0.12, 0.06), aspect="equal", xlabel="x [m]", ylabel="y [m]")
    top.set_title("top view: bridge_1 (deck brown, legs grey); hatched: fingers' reach of the deck")
    top.legend(loc="lower left", fontsize=7)
    side.set(xlim=(-0.12, 0.06), ylim=(0, 0.08), xlabel="y [m] (along the tunnel)", ylabel="z [m]")
    side.set_title("side view")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)


if __name__ == "__main__":
    main()
