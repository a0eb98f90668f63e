"""``"apf"``: an artificial potential field (Khatib 1986).

The goal attracts with a force proportional to the distance (capped at ``attract``·
``goal_range``); every obstacle, static circle and wall closer than ``influence`` [m]
(surface to surface) repels with the gradient of ½ k (1/d − 1/d₀)². Moving obstacles
repel from where they will be ``lookahead`` seconds ahead (constant velocity) as well
as from where they are. A part ``swirl`` of each obstacle's repulsion is turned 90°
clockwise, so that a head-on encounter, where repulsion and attraction cancel, is
passed on the right instead of ending in the field's local minimum. The force, read
as a velocity, is capped at top speed.
"""

from __future__ import annotations

import numpy as np

from planners.base import Planner, ideal_velocity
from vo_gym.interface import ControlSpec, Observation
from vo_gym.validation import check_real

__all__ = ["APFPlanner"]

_MIN_GAP = 0.02  # gaps are floored here so the repulsion stays finite [m]


def repulsion(
    position: np.ndarray,
    centres: np.ndarray,
    gaps: np.ndarray,
    gain: float,
    influence: float,
    swirl: float = 0.0,
) -> np.ndarray:
    """Σ of −∇ ½ gain (1/d − 1/d₀)² over the points ``centres`` (n, 2) [m] at surface
    gaps ``gaps`` (n,) [m]; zero beyond ``influence`` = d₀ [m], plus ``swirl`` times it
    turned clockwise. Returns (2,) [m/s]."""
    if centres.size == 0:
        return np.zeros(2)
    away = position - centres
    dist = np.hypot(away[:, 0], away[:, 1])
    unit = away / np.maximum(dist, 1e-9)[:, None]
    d = np.maximum(gaps, _MIN_GAP)
    magnitude = np.where(d < influence, gain * (1.0 / d - 1.0 / influence) / d**2, 0.0)
    push = (magnitude[:, None] * unit).sum(axis=0)
    return push + swirl * np.array((push[1], -push[0]))


class APFPlanner(Planner):
    """Artificial potential field.

    Args:
        spec: the env's control spec.
        attract: attraction gain [1/s] (velocity per metre to the goal).
        repulse: repulsion gain k [m²/s].
        influence: d₀, the range of the repulsion [m].
        lookahead: obstacles also repel from their position this far ahead [s].
        swirl: the part of the obstacles' repulsion turned clockwise [-].
    """

    name = "apf"

    def __init__(
        self,
        spec: ControlSpec,
        attract: float = 1.0,
        repulse: float = 0.3,
        influence: float = 1.5,
        lookahead: float = 1.0,
        swirl: float = 0.5,
    ) -> None:
        super().__init__(spec)
        self.attract = check_real("attract", attract, 0.0, low_open=True)
        self.repulse = check_real("repulse", repulse, 0.0)
        self.influence = check_real("influence", influence, 0.0, low_open=True)
        self.lookahead = check_real("lookahead", lookahead, 0.0)
        self.swirl = check_real("swirl", swirl, -10.0, 10.0)

    def _plan(self, obs: Observation) -> np.ndarray:
        p = obs.position
        ideal = ideal_velocity(obs, self.spec)
        force = self.attract * (obs.goal - p)
        norm = float(np.hypot(*force))
        goal_speed = float(np.hypot(*ideal))
        if norm > goal_speed:
            force = force / norm * goal_speed
        r = self.spec.radius
        centres = [
            obs.obstacle_positions,
            obs.obstacle_positions + self.lookahead * obs.obstacle_velocities,
        ]
        radii = [obs.obstacle_radii, obs.obstacle_radii]
        if obs.static_circles.size:
            centres.append(obs.static_circles[:, :2])
            radii.append(obs.static_circles[:, 2])
        pts = np.concatenate(centres).reshape(-1, 2)
        rad = np.concatenate(radii)
        gaps = np.hypot(*(p - pts).T) - rad - r if pts.size else np.zeros(0)
        force = force + repulsion(p, pts, gaps, self.repulse, self.influence, self.swirl)
        xmin, ymin, xmax, ymax = obs.bounds
        walls = np.array(((xmin, p[1]), (xmax, p[1]), (p[0], ymin), (p[0], ymax)))
        finite = np.all(np.isfinite(walls), axis=1)
        walls = walls[finite]
        wall_gaps = np.hypot(*(p - walls).T) - r if walls.size else np.zeros(0)
        force = force + repulsion(p, walls, wall_gaps, self.repulse, self.influence)
        self.debug.ideal_velocity = ideal
        speed = float(np.hypot(*force))
        if speed > self.spec.max_speed:
            force = force / speed * self.spec.max_speed
        return force
