"""``vo_gym/HighwayRamp-v1``: after Fiorini & Shiller's (1998) highway scenario.

Geometry (at the robot's scale; all in metres, seconds):

* a highway along +x with ``n_lanes`` lanes of width ``lane_width`` (default 3 lanes
  of 1.2 m, occupying 0 ≤ y ≤ 3.6);
* lane i (i = 0 nearest the ramp) carries vehicles — discs of radius
  ``vehicle_radius`` (0.4 m) — at the constant speed ``lane_speeds[i]``
  (1.0, 1.4, 1.8 m/s), spaced by gaps drawn from ``gap_range`` (2.5–5 m) with a
  random offset per lane;
* the robot starts on the on-ramp at (0, -0.8), below the slow lane, and must cut
  across all lanes to the exit at (3.0, 4.4), above the fast lane: a straight
  6.0 m, 4.0 s at 1.5 m/s.

The canonical instance (``reset(options={"canonical": True})``) fixes the offsets
so that each lane has a vehicle approaching the robot's crossing point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import ConstantVelocity
from envs.scenarios._common import check_fits_lane, clear_of, put
from vo_gym.validation import check_finite_array, check_real, check_span

__all__ = ["HighwayRampConfig", "HighwayRampEnv"]

# the road stretch on which vehicles are placed: x from -X_BACK to +X_FRONT [m]
X_BACK = 30.0
X_FRONT = 12.0
# distance from the start (below the road) and the exit (above it) to the walls [m]
WALL_MARGIN = 1.5
MAX_LANES = 100
# start and exit within ±_Y_LIMIT/2 keep the arena within the observation bound [m]
_Y_LIMIT = 1.0e4


@dataclass(frozen=True)
class HighwayRampConfig(EnvConfig):
    """HighwayRamp settings on top of :class:`EnvConfig`.

    Attributes:
        lane_width: [m]. lane_speeds: one per lane [m/s] (their count is the lane count).
        vehicle_radius: [m]. gap_range: gap between consecutive vehicles' centres [m].
        start: robot start [m]. exit: goal [m].
    """

    lane_width: float = 1.2
    lane_speeds: tuple[float, ...] = (1.0, 1.4, 1.8)
    vehicle_radius: float = 0.4
    gap_range: tuple[float, float] = (2.5, 5.0)
    start: tuple[float, float] = (0.0, -0.8)
    exit: tuple[float, float] = (3.0, 4.4)

    def __post_init__(self) -> None:
        super().__post_init__()
        put(
            self, "lane_width", check_real("lane_width", self.lane_width, 0.0, 100.0, low_open=True)
        )
        try:
            speeds = tuple(self.lane_speeds)
        except TypeError:
            raise ValueError(
                f"lane_speeds must be a sequence of speeds [m/s], got {self.lane_speeds!r}"
            ) from None
        if len(speeds) < 1 or len(speeds) > MAX_LANES:
            raise ValueError(
                f"lane_speeds must hold 1 to {MAX_LANES} lane speeds, got {len(speeds)}"
            )
        put(
            self,
            "lane_speeds",
            tuple(check_real(f"lane_speeds[{i}]", s, 0.0, 100.0) for i, s in enumerate(speeds)),
        )
        put(self, "vehicle_radius", check_fits_lane(self.vehicle_radius, self.lane_width))
        put(
            self,
            "gap_range",
            check_span("gap_range", self.gap_range, 2.0 * self.vehicle_radius + 0.01, 1000.0),
        )
        top = len(self.lane_speeds) * self.lane_width
        for name in ("start", "exit"):
            point = check_finite_array(name, getattr(self, name), (2,))
            x, y = point.tolist()
            r = self.robot.radius
            if not (-X_BACK + r < x < X_FRONT - r and abs(y) < 0.5 * _Y_LIMIT):
                raise ValueError(
                    f"{name} = {getattr(self, name)!r} must lie on the road stretch, "
                    f"x in ({-X_BACK:g} + robot_radius, {X_FRONT:g} - robot_radius) m, "
                    f"|y| < {0.5 * _Y_LIMIT:g} m"
                )
            band = (0.5 * self.lane_width - self.vehicle_radius, top - 0.5 * self.lane_width)
            off_road = y + r <= band[0] or y - r >= band[1] + self.vehicle_radius
            if not off_road:
                raise ValueError(
                    f"{name} = ({x:g}, {y:g}) with robot_radius = {r:g} m touches the "
                    f"lanes' vehicles ({len(self.lane_speeds)} lanes (lane_speeds) of "
                    f"lane_width = {self.lane_width:g} m, vehicle_radius = "
                    f"{self.vehicle_radius:g} m: y from {band[0]:g} to "
                    f"{band[1] + self.vehicle_radius:g} m); the robot starts and exits off "
                    f"the road: move {name}, or lower robot_radius, lane_width or "
                    "vehicle_radius, or give fewer lanes"
                )
            put(self, name, (x, y))
        bottom = min(self.start[1], 0.0) - WALL_MARGIN
        ceiling = max(self.exit[1], top) + WALL_MARGIN
        for name, (_, y) in (("start", self.start), ("exit", self.exit)):
            if min(y - bottom, ceiling - y) <= self.robot.radius:
                raise ValueError(
                    f"robot_radius = {self.robot.radius:g} m does not fit between {name} "
                    f"and the wall {min(y - bottom, ceiling - y):g} m away; lower robot_radius"
                )


class HighwayRampEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = HighwayRampConfig
    scenario_options: ClassVar[tuple[str, ...]] = ("canonical",)
    config: HighwayRampConfig

    X_BACK = X_BACK
    X_FRONT = X_FRONT

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        start, goal = np.array(cfg.start, float), np.array(cfg.exit, float)
        canonical = self._flag(options, "canonical")
        for _ in range(100):
            positions, velocities = [], []
            for lane, speed in enumerate(cfg.lane_speeds):
                y = (lane + 0.5) * cfg.lane_width
                if canonical:
                    # a vehicle reaches x = start_x + 1 m when a full-speed robot is at y
                    t_here = (y - start[1]) / cfg.robot.max_speed
                    x = start[0] + 1.0 - speed * t_here
                    gaps = np.full(20, 0.5 * sum(cfg.gap_range))
                else:
                    x = -self.X_BACK + rng.uniform(0.0, cfg.gap_range[1])
                    gaps = rng.uniform(*cfg.gap_range, 64)
                xs = [x]
                for g in gaps:
                    if xs[-1] + g > self.X_FRONT:
                        break
                    xs.append(xs[-1] + g)
                if canonical:
                    back = [x - g for g in np.cumsum(gaps) if x - g > -self.X_BACK]
                    xs = sorted(back) + xs
                for xv in xs:
                    positions.append((xv, y))
                    velocities.append((speed, 0.0))
            pos = np.array(positions, float).reshape(-1, 2)
            radii = np.full(len(pos), cfg.vehicle_radius)
            if clear_of(pos, radii, np.array([start, goal]), cfg.robot.radius + 0.2) or canonical:
                break
        top = len(cfg.lane_speeds) * cfg.lane_width
        bounds = (
            (-self.X_BACK, min(start[1], 0.0) - WALL_MARGIN),
            (self.X_FRONT, max(goal[1], top) + WALL_MARGIN),
        )
        return Layout(
            start=start,
            goal=goal,
            bounds=bounds,
            start_heading=np.pi / 2,
            motions=[ConstantVelocity(pos, np.array(velocities, float))],
            radii=radii,
        )

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        return max(config.lane_speeds), config.vehicle_radius, "lane_speeds"
