"""Print how the cost of threading a tunnel grows with its position in the cable.

The paper's cost model: an element at index k of a sequence of length L that is a tunnel costs
1 + 2 min(k, L - 1 - k) to insert or remove, the number of elementary pick-and-place steps (free
the shorter end, make the move, lay the end back): ``python examples/tunnel_cost_table.py``.
"""

from __future__ import annotations

from polyroute.routing import plan_route

TUNNEL = 99


def main() -> None:
    """Run the example."""
    length = 9
    base = list(range(length))
    print("tunnel inserted at  cost  (unit cost would be 1)")
    for k in range(length + 1):
        goal = base[:k] + [TUNNEL] + base[k:]
        plan = plan_route(base, goal, tunnels={TUNNEL}, directed=True)
        print(f"index {k:<14} {plan.cost:>4}")


if __name__ == "__main__":
    main()
