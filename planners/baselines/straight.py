"""``"straight"``: drive at the goal at top speed, blind to everything (CrowdNav's Linear)."""

from __future__ import annotations

import numpy as np

from planners.base import Planner
from vo_gym.interface import Observation

__all__ = ["StraightPlanner"]


class StraightPlanner(Planner):
    """Heads straight for the goal at ``spec.max_speed`` [m/s], never slowing.

    The velocity is (cos θ, sin θ)·v_max with θ = atan2 of the goal direction, as
    CrowdNav's linear robot computes it (so the same steps give the same bits).
    """

    name = "straight"

    def _plan(self, obs: Observation) -> np.ndarray:
        theta = np.arctan2(obs.goal[1] - obs.position[1], obs.goal[0] - obs.position[0])
        speed = self.spec.max_speed
        velocity = np.array((np.cos(theta) * speed, np.sin(theta) * speed))
        self.debug.ideal_velocity = velocity
        return velocity
