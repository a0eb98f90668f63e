"""``"dwa"``: the dynamic window approach (Fox, Burgard & Thrun 1997) over the GBM's
reachable velocities.

The GBM translates in any direction, so its dynamic window is the disc of velocities
within the spec's ``max_velocity_change`` (``max_accel``·dt; for a holonomic robot the
speed disc's diameter, so the whole speed disc) of the current one, inside the top-speed
disc. It is sampled
on a polar grid; each sample is held for ``horizon`` seconds against obstacles moving
at their measured velocity, and scored by progress toward the goal, the smallest
clearance and the speed (the weights of the original paper's heading, distance and
velocity terms). Samples that touch an obstacle within the horizon are dropped; when
all do, the one of largest clearance is taken (the least bad, never frozen).
"""

from __future__ import annotations

import numpy as np

from planners.base import Planner, ideal_velocity
from vo_gym.interface import ControlSpec, Observation
from vo_gym.validation import check_int, check_real

__all__ = ["DWAPlanner", "dynamic_window"]


def dynamic_window(
    velocity: np.ndarray, max_speed: float, max_change: float, rings: int, spokes: int
) -> np.ndarray:
    """Velocities (M, 2) [m/s] within ``max_change`` of ``velocity`` and ``max_speed`` of 0,
    on ``rings`` × ``spokes`` polar samples around ``velocity`` plus ``velocity`` itself
    and the stop (0, 0) if reachable."""
    radius = np.linspace(max_change / rings, max_change, rings)
    angle = np.linspace(0.0, 2 * np.pi, spokes, endpoint=False)
    grid = velocity + np.stack(
        (np.outer(radius, np.cos(angle)).ravel(), np.outer(radius, np.sin(angle)).ravel()), axis=1
    )
    grid = np.vstack((velocity, grid, np.zeros(2)))
    speed = np.hypot(grid[:, 0], grid[:, 1])
    over = speed > max_speed
    grid[over] *= (max_speed / speed[over])[:, None]  # onto the rim: still reachable
    reachable = np.hypot(*(grid - velocity).T) <= max_change + 1e-9
    return grid[reachable]


class DWAPlanner(Planner):
    """Dynamic window approach.

    Args:
        spec: the env's control spec.
        horizon: how long each velocity is held in the forecast [s].
        rings, spokes: polar samples of the window.
        w_goal: weight of the progress toward the goal [1/m].
        w_clearance: weight of the smallest clearance (capped at ``clearance_cap``) [1/m].
        w_speed: weight of the speed along the ideal direction [s/m].
        clearance_cap: clearances beyond this score no more [m].
        margin: extra clearance treated as contact [m].
    """

    name = "dwa"

    def __init__(
        self,
        spec: ControlSpec,
        horizon: float = 2.0,
        rings: int = 6,
        spokes: int = 16,
        w_goal: float = 1.0,
        w_clearance: float = 0.5,
        w_speed: float = 0.2,
        clearance_cap: float = 1.0,
        margin: float = 0.05,
    ) -> None:
        super().__init__(spec)
        self.horizon = check_real("horizon", horizon, 0.0, low_open=True)
        self.rings = check_int("rings", rings, 1)
        self.spokes = check_int("spokes", spokes, 3)
        self.w_goal = check_real("w_goal", w_goal, 0.0)
        self.w_clearance = check_real("w_clearance", w_clearance, 0.0)
        self.w_speed = check_real("w_speed", w_speed, 0.0)
        self.clearance_cap = check_real("clearance_cap", clearance_cap, 0.0, low_open=True)
        self.margin = check_real("margin", margin, 0.0)

    def _plan(self, obs: Observation) -> np.ndarray:
        spec = self.spec
        samples = dynamic_window(
            obs.velocity, spec.max_speed, spec.max_velocity_change, self.rings, self.spokes
        )
        ideal = ideal_velocity(obs, spec)
        self.debug.ideal_velocity = ideal
        clearance = self._clearance(obs, samples)
        end = obs.position + samples * self.horizon
        goal_now = float(np.hypot(*(obs.goal - obs.position)))
        progress = goal_now - np.hypot(*(obs.goal - end).T)
        direction = ideal / max(float(np.hypot(*ideal)), 1e-9)
        score = (
            self.w_goal * progress
            + self.w_clearance * np.minimum(clearance, self.clearance_cap)
            + self.w_speed * samples @ direction
        )
        safe = clearance > self.margin
        if not safe.any():
            self._count_fallback("no_safe_velocity")
            return samples[int(np.argmax(clearance))]
        score[~safe] = -np.inf
        return samples[int(np.argmax(score))]

    def _clearance(self, obs: Observation, samples: np.ndarray) -> np.ndarray:
        """Smallest surface gap over the horizon of each sample (M,) [m]."""
        steps = max(1, round(self.horizon / self.spec.dt))
        t = np.linspace(self.spec.dt, self.horizon, steps)
        robot = obs.position + samples[:, None, :] * t[None, :, None]  # (M, T, 2)
        gap = np.full(samples.shape[0], np.inf)
        if obs.obstacle_positions.size:
            future = obs.obstacle_positions[None] + obs.obstacle_velocities[None] * t[:, None, None]
            d = np.linalg.norm(robot[:, :, None, :] - future[None], axis=-1)  # (M, T, H)
            d = d - obs.obstacle_radii[None, None, :] - self.spec.radius
            gap = np.minimum(gap, d.min(axis=(1, 2)))
        if obs.static_circles.size:
            c = obs.static_circles
            d = np.linalg.norm(robot[:, :, None, :] - c[None, None, :, :2], axis=-1) - c[:, 2]
            gap = np.minimum(gap, (d - self.spec.radius).min(axis=(1, 2)))
        xmin, ymin, xmax, ymax = obs.bounds
        walls = np.stack(
            (robot[..., 0] - xmin, xmax - robot[..., 0], robot[..., 1] - ymin, ymax - robot[..., 1])
        ).min(axis=0)
        return np.minimum(gap, (walls - self.spec.radius).min(axis=1))
