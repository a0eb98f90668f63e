"""``vo_gym/Crossing-v1``: constant-velocity traffic crossing the robot's path at angles.

The robot drives from (0, 0) to (d, 0), d in ``distance_range``. Between
``n_obstacles_range`` obstacles move at constant velocity, each crossing the line
at an angle in ``angle_range`` to it, timed to cross near when a full-speed robot
passes (within ±2 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import ConstantVelocity
from envs.scenarios._common import check_count_span, check_robot_room, clear_of, put, start_clear
from vo_gym.validation import check_span

__all__ = ["CrossingConfig", "CrossingEnv"]

# the arena's walls stay within ±ARENA_LIMIT, inside the observation bound [m]
ARENA_LIMIT = 9.0e3


@dataclass(frozen=True)
class CrossingConfig(EnvConfig):
    """Crossing settings on top of :class:`EnvConfig`.

    Attributes:
        distance_range: start-goal distance [m].
        n_obstacles_range: number of obstacles (inclusive).
        obstacle_speed_range: [m/s].
        angle_range: crossing angle to the robot's path [rad], in (0, π).
        radius_range: obstacle radius [m].
    """

    distance_range: tuple[float, float] = (10.0, 14.0)
    n_obstacles_range: tuple[int, int] = (4, 8)
    obstacle_speed_range: tuple[float, float] = (0.5, 1.5)
    angle_range: tuple[float, float] = (math.pi / 6, 5 * math.pi / 6)
    radius_range: tuple[float, float] = (0.3, 0.5)

    def __post_init__(self) -> None:
        super().__post_init__()
        put(self, "distance_range", check_span("distance_range", self.distance_range, 1.0, 1000.0))
        check_count_span(self)
        put(
            self,
            "obstacle_speed_range",
            check_span("obstacle_speed_range", self.obstacle_speed_range, 0.0, 100.0),
        )
        put(self, "angle_range", check_span("angle_range", self.angle_range, 0.0, math.pi))
        put(self, "radius_range", check_span("radius_range", self.radius_range, 0.01, 100.0))
        check_robot_room(self, 3.0, "Crossing")


class CrossingEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = CrossingConfig
    config: CrossingConfig

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        d = rng.uniform(*cfg.distance_range)
        start, goal = np.zeros(2), np.array([d, 0.0])
        lo, hi = cfg.n_obstacles_range
        n = int(rng.integers(lo, hi + 1))
        for _ in range(100):  # the last draw is kept if none is clear
            radii = rng.uniform(*cfg.radius_range, n)
            speed = rng.uniform(*cfg.obstacle_speed_range, n)
            angle = rng.uniform(*cfg.angle_range, n) * rng.choice([-1.0, 1.0], n)
            x_cross = rng.uniform(0.2 * d, 0.85 * d, n)
            t_cross = np.clip(x_cross / cfg.robot.max_speed + rng.uniform(-2.0, 2.0, n), 1.0, None)
            vel = np.column_stack((np.cos(angle), np.sin(angle))) * speed[:, None]
            starts = np.column_stack((x_cross, np.zeros(n))) - vel * t_cross[:, None]
            if clear_of(starts, radii, np.array([start, goal]), cfg.robot.radius + 1.0):
                break
        else:  # no draw was clear: drop the obstacles the robot would start inside
            keep = start_clear(starts, radii, start, cfg.robot.radius)
            starts, vel, radii = starts[keep], vel[keep], radii[keep]
        # walls far from the path: planners do not observe them
        # (within ±ARENA_LIMIT: an obstacle starting farther out enters through the wall,
        # which only the robot touches)
        span = min(max(float(np.abs(starts[:, 1]).max(initial=0.0)) + 2.0, 12.0), ARENA_LIMIT)
        bounds = (
            (max(min(-3.0, float(starts[:, 0].min(initial=0.0)) - 2.0), -ARENA_LIMIT), -span),
            (min(max(d + 3.0, float(starts[:, 0].max(initial=0.0)) + 2.0), ARENA_LIMIT), span),
        )
        return Layout(
            start=start,
            goal=goal,
            bounds=bounds,
            motions=[ConstantVelocity(starts, vel)] if len(starts) else [],
            radii=radii,
        )

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        return config.obstacle_speed_range[1], config.radius_range[0], "obstacle_speed_range"
