"""Route the bundled NIST-board cables: decompose, encode, plan moves, print their steps.

Shows the Python API end to end without the robot or the viewer: each move is executed on the
kinematic engine (a pick and place does what it says) before the next is planned on the cable
it left. ``python examples/route_bundled_cables.py``.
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
    simulator = polyroute.make_simulator(scene, graph.fixture_pieces, engine="kinematic")
    steps = polyroute.manipulation_plan(
        plan, graph, current_points=current, goal_points=goal, simulator=simulator
    )
    print(f"{len(cells.cells)} cells; current {list(current.vertices)}")
    print(f"goal {list(goal.vertices)}")
    print(f"edit cost {plan.cost} (reversed: {plan.reversed})")
    print(f"{len(steps.moves)} moves, {steps.n_steps} pick-and-place steps: {steps.stopped}")
    for step in steps.steps:
        print(
            f"  {step.name:<6} {step.phase:<9} pick {step.pick.position_m.round(3)} "
            f"-> place {step.place.position_m.round(3)}, {len(step.via_m)} via points"
        )
        print(f"         {step.description}")


if __name__ == "__main__":
    main()
