"""Route the bundled NIST-board cables: decompose, encode, plan, and print the first steps.

Shows the Python API end to end without the robot or the viewer:
``python examples/route_bundled_cables.py``.
"""

from __future__ import annotations

import polyroute


def main() -> None:
    """Run the example."""
    scene = polyroute.load_scene("nist_board")
    cells = polyroute.decompose(scene)
    graph = polyroute.build_graph(cells, scene)
    folder = scene.folder / "cables"
    current = polyroute.encode(polyroute.read_cable(folder / "current.csv"), graph)
    goal = polyroute.encode(polyroute.read_cable(folder / "goal.csv"), graph)
    plan = polyroute.plan_route(current, goal, graph=graph)
    steps = polyroute.manipulation_plan(plan, graph, current_points=current, goal_points=goal)
    print(f"{len(cells.cells)} cells; current {list(current.vertices)}")
    print(f"goal {list(goal.vertices)}")
    print(f"cost {plan.cost} (reversed: {plan.reversed}); {steps.n_steps} pick-and-place steps")
    for step in steps.steps[:5]:
        print(
            f"  {step.name:<6} {step.phase:<12} pick {step.pick.position_m.round(3)} "
            f"-> place {step.place.position_m.round(3)}  ({step.description})"
        )


if __name__ == "__main__":
    main()
