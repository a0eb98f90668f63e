"""The classic Velocity Obstacle planner (Fiorini & Shiller, IJRR 1998).

- :mod:`planners.vo.planner`: the method's step (reachable velocities, their velocity
  obstacles, the choice) and :class:`VOPlanner`;
- :mod:`planners.vo.heuristics`: the paper's heuristics that pick one velocity from
  the reachable avoidance velocities, and the least-penetrating fallback.
"""

from planners.vo.heuristics import HEURISTICS, PENETRATION_TOL, SCORE_TOL
from planners.vo.planner import (
    FALLBACK_EMPTY_RAV,
    FALLBACK_EMPTY_RAV_BRAKE,
    VOConfig,
    VOPlanner,
    VOSelection,
    check_robot_model,
    in_any_vo,
    reachable_velocities,
    select_velocity,
    vo_penetration,
)

__all__ = [
    "FALLBACK_EMPTY_RAV",
    "FALLBACK_EMPTY_RAV_BRAKE",
    "HEURISTICS",
    "PENETRATION_TOL",
    "SCORE_TOL",
    "VOConfig",
    "VOPlanner",
    "VOSelection",
    "check_robot_model",
    "in_any_vo",
    "reachable_velocities",
    "select_velocity",
    "vo_penetration",
]
