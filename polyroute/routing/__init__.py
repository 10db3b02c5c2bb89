"""Routing: the tunnel-aware edit distance between two configurations and its edit plan.

>>> plan = plan_route([-1, 1, 2, 3, -1], [-1, 1, 4, 3, -1])
>>> plan.cost, [(a.op, a.vertex_from, a.vertex_to) for a in plan.edits]
(1, [('replace', 2, 4)])

See ``docs/routing.md`` for the cost model and the choice of kernels.
"""

from polyroute.routing.cost import element_costs, elements_match, tunnel_extra
from polyroute.routing.plan import (
    OPS,
    EditAction,
    EditPlan,
    GraphLike,
    edit_distance,
    is_unit_cost,
    plan_route,
)

__all__ = [
    "OPS",
    "EditAction",
    "EditPlan",
    "GraphLike",
    "edit_distance",
    "element_costs",
    "elements_match",
    "is_unit_cost",
    "plan_route",
    "tunnel_extra",
]
