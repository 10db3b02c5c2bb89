"""Joint plot of one pick-and-place step of the bundled nist_board plan (docs/images figure).

Run: python benchmarks/plot_step_motion.py [--out docs/images/robot_step_motion.png]
Plans the first step of current.csv -> goal.csv with plan_motions and plots the six joints
against the knot index, one shaded band per segment (holding segments darker).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from polyroute.robot import UR3, plan_motions  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images/robot_step_motion.png"))
    args = parser.parse_args()
    from bench_ik import pipeline_plans

    scene, dec, plans = pipeline_plans(0)
    plan = dict(plans)["goal"]

    class First:
        steps = plan.steps[:1]

    robot = UR3(T_world_base=scene.T_world_base)
    rp = plan_motions(robot, First, scene, fixture_pieces=dec.fixture_pieces)
    fig, ax = plt.subplots(figsize=(9, 4.2))
    start = 0
    rows = []
    for name, seg in rp.steps[0].segments:
        n = len(seg.q_path)
        shade = "0.80" if seg.holding else "0.93"
        ax.axvspan(start, start + n - 1, color=shade, lw=0)
        ax.text(start + (n - 1) / 2, 3.35, f"{name}\n({seg.kind})", ha="center", fontsize=7)
        rows.append(seg.q_path if not rows else seg.q_path[1:])
        start += n - 1
    q = np.vstack(rows)
    for j, joint in enumerate(robot.joint_names):
        ax.plot(q[:, j], label=joint.replace("_joint", ""))
    ax.set_xlabel("knot (line knots <= 2 mm of TCP travel apart)")
    ax.set_ylabel("joint angle [rad]")
    ax.set_ylim(-3.5, 3.9)
    ax.set_title(f"{rp.steps[0].step_name}: one pick and place (dark: holding the cable)")
    ax.legend(fontsize=7, ncol=3, loc="lower right")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
