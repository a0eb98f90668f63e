"""``vo_gym/SCurve-v1``: the seed experiment — obstacles crossing on S-shaped paths.

The robot drives from A = (0, 0) to B = (d, y_B), d in ``distance_range`` (10–15 m).
Between 1 and 3 obstacles cross the straight line A→B, each travelling roughly
perpendicular to it while swaying sinusoidally along it (an S-shaped path), timed to
reach the line about when a robot at full speed would.

With the default ranges an obstacle's peak speed, sqrt(speed² + (2πA/T)²), stays
below 1.4 m/s, under the default robot's 1.5 m/s: a lone obstacle can always be
escaped, so a collision is the planner's doing.

Canonical instance (``reset(options={"canonical": True})``), for figures: d = 12 m,
goal (12, 0); two obstacles of radius 0.5 m, speed 0.8 m/s, sway amplitude 1.0 m,
period 6 s: #0 starts at (4, -2.6) heading +y (phase 0), #1 at (8, 4.6) heading -y
(phase π).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import SCurve
from envs.scenarios._common import check_count_span, check_robot_room, clear_of, put, start_clear
from vo_gym.validation import check_span

__all__ = ["SCurveConfig", "SCurveEnv"]


@dataclass(frozen=True)
class SCurveConfig(EnvConfig):
    """SCurve settings on top of :class:`EnvConfig`.

    Attributes:
        distance_range: start-goal distance [m].
        n_obstacles_range: number of crossing obstacles (inclusive).
        obstacle_speed_range: travel speed [m/s].
        amplitude_range: sway amplitude [m].
        period_range: sway period [s].
        radius_range: obstacle radius [m].
    """

    distance_range: tuple[float, float] = (10.0, 15.0)
    n_obstacles_range: tuple[int, int] = (1, 3)
    obstacle_speed_range: tuple[float, float] = (0.4, 0.9)
    amplitude_range: tuple[float, float] = (0.3, 1.0)
    period_range: tuple[float, float] = (6.0, 10.0)
    radius_range: tuple[float, float] = (0.3, 0.6)

    def __post_init__(self) -> None:
        super().__post_init__()
        put(self, "distance_range", check_span("distance_range", self.distance_range, 1.0, 1000.0))
        check_count_span(self)
        put(
            self,
            "obstacle_speed_range",
            check_span("obstacle_speed_range", self.obstacle_speed_range, 0.0, 100.0),
        )
        put(
            self, "amplitude_range", check_span("amplitude_range", self.amplitude_range, 0.0, 100.0)
        )
        put(self, "period_range", check_span("period_range", self.period_range, 0.1, 1000.0))
        put(self, "radius_range", check_span("radius_range", self.radius_range, 0.01, 100.0))
        check_robot_room(self, 3.0, "SCurve")


class SCurveEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = SCurveConfig
    scenario_options: ClassVar[tuple[str, ...]] = ("canonical",)
    config: SCurveConfig

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        if self._flag(options, "canonical"):
            return self._canonical()
        cfg = self.config
        d = rng.uniform(*cfg.distance_range)
        goal = np.array([d, rng.uniform(-1.0, 1.0)])
        start = np.zeros(2)
        bounds = ((-3.0, -8.0), (d + 3.0, 8.0))
        lo, hi = cfg.n_obstacles_range
        n = int(rng.integers(lo, hi + 1))
        for _ in range(100):  # the last draw is kept if none is clear
            radii = rng.uniform(*cfg.radius_range, n)
            speed = rng.uniform(*cfg.obstacle_speed_range, n)
            amplitude = rng.uniform(*cfg.amplitude_range, n)
            period = rng.uniform(*cfg.period_range, n)
            phase = rng.uniform(-math.pi, math.pi, n)
            side = rng.choice([-1.0, 1.0], n)
            # crossing points spread along A→B, crossing times near a full-speed robot's
            x_cross = d * (np.arange(1, n + 1) / (n + 1)) + rng.uniform(-1.0, 1.0, n)
            t_cross = x_cross / cfg.robot.max_speed * rng.uniform(0.8, 1.3, n) + 0.5
            heading = np.where(side > 0, -0.5 * math.pi, 0.5 * math.pi) + rng.uniform(
                -0.35, 0.35, n
            )
            u = np.column_stack((np.cos(heading), np.sin(heading)))
            cross = np.column_stack((x_cross, x_cross / d * goal[1]))
            starts = (
                cross - u * (speed * np.minimum(t_cross, 7.0 / np.maximum(speed, 1e-9)))[:, None]
            )
            if clear_of(starts, radii, np.array([start, goal]), cfg.robot.radius + 1.0):
                break
        else:  # no draw was clear: drop the obstacles the robot would start inside
            keep = start_clear(starts, radii, start, cfg.robot.radius)
            starts, heading, radii = starts[keep], heading[keep], radii[keep]
            speed, amplitude, period, phase = (
                speed[keep],
                amplitude[keep],
                period[keep],
                phase[keep],
            )
        if not len(starts):
            return Layout(start=start, goal=goal, bounds=bounds)
        motion = SCurve(starts, heading, speed, amplitude, period, phase)
        return Layout(start=start, goal=goal, bounds=bounds, motions=[motion], radii=radii)

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        cfg: SCurveConfig = config  # type: ignore[assignment]
        travel = cfg.obstacle_speed_range[1]
        sway = 2.0 * math.pi * cfg.amplitude_range[1] / cfg.period_range[0]
        name = "obstacle_speed_range" if travel >= sway else "amplitude_range"
        return math.hypot(travel, sway), cfg.radius_range[0], name

    def _canonical(self) -> Layout:
        motion = SCurve(
            start=np.array([[4.0, -2.6], [8.0, 4.6]]),
            heading=np.array([0.5 * math.pi, -0.5 * math.pi]),
            speed=np.array([0.8, 0.8]),
            amplitude=np.array([1.0, 1.0]),
            period=np.array([6.0, 6.0]),
            phase=np.array([0.0, math.pi]),
        )
        return Layout(
            start=np.zeros(2),
            goal=np.array([12.0, 0.0]),
            bounds=((-3.0, -8.0), (15.0, 8.0)),
            motions=[motion],
            radii=np.array([0.5, 0.5]),
        )
