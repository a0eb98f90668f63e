"""``vo_gym/Irregular-v1``: obstacles with irregular, changing motion ("unknown intentions").

The robot drives from (0, 0) to (12, 0) in a 20 m × 12 m arena. Between
``n_obstacles_range`` obstacles wander with Ornstein–Uhlenbeck accelerations
(stationary std ``accel_std`` [m/s²], correlation time ``accel_tau`` [s]), speed
bounded by ``obstacle_max_speed``, reflecting at the arena's walls.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import Irregular
from envs.scenarios._common import check_count_span, check_robot_room, clear_of, put, start_clear
from vo_gym.validation import check_real, check_span

__all__ = ["IrregularConfig", "IrregularEnv"]


@dataclass(frozen=True)
class IrregularConfig(EnvConfig):
    """Irregular settings on top of :class:`EnvConfig`.

    Attributes:
        n_obstacles_range: number of obstacles (inclusive).
        accel_std: stationary std of the OU acceleration [m/s^2].
        accel_tau: OU correlation time [s].
        obstacle_max_speed: speed bound [m/s].
        radius_range: obstacle radius [m].
    """

    n_obstacles_range: tuple[int, int] = (4, 8)
    accel_std: float = 0.6
    accel_tau: float = 1.5
    obstacle_max_speed: float = 1.2
    radius_range: tuple[float, float] = (0.3, 0.5)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_count_span(self)
        put(self, "accel_std", check_real("accel_std", self.accel_std, 0.0, 100.0))
        put(self, "accel_tau", check_real("accel_tau", self.accel_tau, 0.0, 1000.0, low_open=True))
        put(
            self,
            "obstacle_max_speed",
            check_real("obstacle_max_speed", self.obstacle_max_speed, 0.0, 100.0, low_open=True),
        )
        put(self, "radius_range", check_span("radius_range", self.radius_range, 0.01, 100.0))
        check_robot_room(self, 4.0, "Irregular")


class IrregularEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = IrregularConfig
    config: IrregularConfig

    BOUNDS = ((-4.0, -6.0), (16.0, 6.0))

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        start, goal = np.zeros(2), np.array([12.0, 0.0])
        lo, hi = cfg.n_obstacles_range
        n = int(rng.integers(lo, hi + 1))
        (x0, y0), (x1, y1) = self.BOUNDS
        for _ in range(200):  # the last draw is kept if none is clear
            radii = rng.uniform(*cfg.radius_range, n)
            starts = np.column_stack((rng.uniform(2.0, 10.0, n), rng.uniform(y0 + 1, y1 - 1, n)))
            apart = n < 2 or np.all(
                np.linalg.norm(starts[:, None] - starts[None], axis=-1)[np.triu_indices(n, 1)]
                > 2 * cfg.radius_range[1] + 0.2
            )
            if apart and clear_of(starts, radii, np.array([start, goal]), cfg.robot.radius + 1.5):
                break
        else:  # no draw was clear: drop the obstacles the robot would start inside
            keep = start_clear(starts, radii, start, cfg.robot.radius)
            starts, radii = starts[keep], radii[keep]
            n = len(starts)
        heading = rng.uniform(-np.pi, np.pi, n)
        speed0 = rng.uniform(0.2, 0.8, n) * cfg.obstacle_max_speed
        vel = np.column_stack((np.cos(heading), np.sin(heading))) * speed0[:, None]
        if n == 0:
            return Layout(start=start, goal=goal, bounds=self.BOUNDS)
        motion = Irregular(
            starts,
            vel,
            accel_std=np.full(n, cfg.accel_std),
            tau=np.full(n, cfg.accel_tau),
            max_speed=np.full(n, cfg.obstacle_max_speed),
            bounds=((x0 + 0.5, y0 + 0.5), (x1 - 0.5, y1 - 0.5)),
        )
        return Layout(start=start, goal=goal, bounds=self.BOUNDS, motions=[motion], radii=radii)

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        return config.obstacle_max_speed, config.radius_range[0], "obstacle_max_speed"
