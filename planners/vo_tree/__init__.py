"""The global search of Fiorini & Shiller (IJRR 1998): a tree of avoidance manoeuvres.

- :mod:`planners.vo_tree.planner`: :class:`VOTreePlanner`, which replans the search
  every Δ on constant-velocity forecasts of the observation (or, for offline analysis,
  on an :class:`ObstacleFuture`, the obstacles' true future);
- :mod:`planners.vo_tree.search`: the search itself, a pure function of one
  :class:`~planners.vo_tree.search.TreeProblem`.
"""

from planners.vo_tree.planner import (
    COSTS,
    FALLBACK_NO_MARGIN,
    FALLBACK_TREE_EMPTY,
    ObstacleFuture,
    VOTreeConfig,
    VOTreePlanner,
)

__all__ = [
    "COSTS",
    "FALLBACK_NO_MARGIN",
    "FALLBACK_TREE_EMPTY",
    "ObstacleFuture",
    "VOTreeConfig",
    "VOTreePlanner",
]
