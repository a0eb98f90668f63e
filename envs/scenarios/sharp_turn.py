"""``vo_gym/SharpTurn-v0``: a wall closing in, seen late, with a way round to one side.

The robot drives from (0, 0) to (d, 0), d in ``distance_range``, along a side wall of
the arena: the wall on one side (random) is ``side_room`` (in ``side_room_range``) from
its line y = 0, the other ``open_width`` away. A straight wall of ``n`` touching
obstacles (one radius r in ``radius_range``, centres at most 1.5·r apart) stands across
its path at x₀ in ``wall_distance_range`` and moves towards it along −x at a speed in
``wall_speed_range``. It reaches from the near side wall to a free end ``overhang`` (in
``overhang_range``) past the robot's line, so the only way on is round that end: the
robot's centre must move sideways by overhang + r + robot radius (1.3–2.1 m at the
defaults) before the wall reaches it.

Obstacles are observed within ``sensor_range`` (4 m by default) of their centre. The
robot reaches full speed (1.5 m/s, in 1 s) long before the wall comes into range; once
it does, its nearest disc is 4 − r − robot radius ≈ 3.1 m away at a closing speed of
1.8–2.2 m/s, so about 1.5 s remain: as long as the point-mass model's 90° turn at speed
(1.41 s), more than twice the GBM's (0.6 s). A fifth of a second later the whole wall is
in range (both ends within 1.7 m of the line), the blocked side ending at the known side
wall, so which way to go is plain. The right move is a sharp sideways change of direction
at speed; braking and backing away from the wall (the robot outruns it) is always
possible too, but costs time. Every draw is from the episode's generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import ConstantVelocity
from envs.scenarios._common import check_robot_room, put
from vo_gym.validation import check_real, check_span

__all__ = ["SharpTurnConfig", "SharpTurnEnv", "wall_count"]

SPACING = 1.5
"""Largest distance between neighbouring wall centres, in wall radii (< 2: they touch)."""


def wall_count(length: float, radius: float) -> int:
    """Discs of ``radius`` [m] needed to cover a wall of ``length`` [m] at ≤ SPACING·radius."""
    return math.ceil(length / (SPACING * radius) - 1e-9) + 1


@dataclass(frozen=True)
class SharpTurnConfig(EnvConfig):
    """SharpTurn settings on top of :class:`EnvConfig` (``sensor_range`` defaults to 4 m).

    Attributes:
        distance_range: start-goal distance [m].
        wall_distance_range: the wall's initial x, ahead of the robot's start [m].
        wall_speed_range: the wall's speed towards the robot (along −x) [m/s].
        overhang_range: how far the wall's free end (its last centre) reaches past the
            robot's line y = 0 [m].
        radius_range: the wall's disc radius, one per episode [m].
        side_room_range: distance from the robot's line to the side wall on the wall's
            blocked side, where its other end is [m].
        open_width: distance from the robot's line to the side wall on the open side [m].
    """

    sensor_range: float = 4.0
    distance_range: tuple[float, float] = (14.0, 18.0)
    wall_distance_range: tuple[float, float] = (8.0, 10.0)
    wall_speed_range: tuple[float, float] = (0.3, 0.7)
    overhang_range: tuple[float, float] = (0.5, 1.2)
    radius_range: tuple[float, float] = (0.4, 0.5)
    side_room_range: tuple[float, float] = (1.2, 1.6)
    open_width: float = 4.0

    def __post_init__(self) -> None:
        super().__post_init__()
        put(self, "distance_range", check_span("distance_range", self.distance_range, 2.0, 1000.0))
        put(
            self,
            "wall_distance_range",
            check_span("wall_distance_range", self.wall_distance_range, 1.0, 1000.0),
        )
        put(
            self,
            "wall_speed_range",
            check_span("wall_speed_range", self.wall_speed_range, 0.0, 100.0),
        )
        put(self, "radius_range", check_span("radius_range", self.radius_range, 0.05, 10.0))
        put(
            self,
            "side_room_range",
            check_span("side_room_range", self.side_room_range, 0.1, 1000.0),
        )
        put(self, "open_width", check_real("open_width", self.open_width, 0.1, 1000.0))
        put(
            self,
            "overhang_range",
            check_span("overhang_range", self.overhang_range, 0.0, 1000.0),
        )
        if self.overhang_range[1] > self.open_width:
            raise ValueError(
                f"overhang_range = {self.overhang_range!r} must end within open_width = "
                f"{self.open_width:g} m: the wall's free end stays inside the arena; lower "
                "overhang_range or raise open_width"
            )
        if self.wall_distance_range[1] >= self.distance_range[0]:
            raise ValueError(
                f"wall_distance_range = {self.wall_distance_range!r} must end before "
                f"distance_range = {self.distance_range!r} starts: the wall stands between "
                "the start and the goal"
            )
        if self.wall_distance_range[0] - self.radius_range[1] <= self.robot.radius:
            raise ValueError(
                f"wall_distance_range = {self.wall_distance_range!r} starts too close: the "
                f"wall's discs (radius_range = {self.radius_range!r}) would touch the robot "
                f"(robot_radius = {self.robot.radius:g} m) at its start; wall_distance_range "
                f"must start above {self.radius_range[1] + self.robot.radius:g} m"
            )
        room = min(self.side_room_range[0], self.open_width, 3.0)
        check_robot_room(
            self, room, "SharpTurn", "the least of side_room_range's start, open_width and 3 m"
        )
        most = wall_count(self.side_room_range[1] + self.overhang_range[1], self.radius_range[0])
        if most > self.max_obstacles:
            raise ValueError(
                f"the wall needs up to {most} obstacles (side_room_range = "
                f"{self.side_room_range!r}, overhang_range = {self.overhang_range!r}, "
                f"radius_range = {self.radius_range!r}) but max_obstacles = "
                f"{self.max_obstacles}; raise max_obstacles to at least {most}, or raise "
                "radius_range"
            )


class SharpTurnEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = SharpTurnConfig
    config: SharpTurnConfig

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        d = rng.uniform(*cfg.distance_range)
        x0 = rng.uniform(*cfg.wall_distance_range)
        speed = rng.uniform(*cfg.wall_speed_range)
        overhang = rng.uniform(*cfg.overhang_range)
        radius = rng.uniform(*cfg.radius_range)
        room = rng.uniform(*cfg.side_room_range)
        side = float(rng.choice([-1.0, 1.0]))  # the side of the free end
        n = wall_count(room + overhang, radius)
        y = side * np.linspace(overhang, -room, n)
        starts = np.column_stack((np.full(n, x0), y))
        velocity = np.tile((-speed, 0.0), (n, 1))
        return Layout(
            start=np.zeros(2),
            goal=np.array([d, 0.0]),
            bounds=(
                (-3.0, min(side * cfg.open_width, -side * room)),
                (d + 3.0, max(side * cfg.open_width, -side * room)),
            ),
            motions=[ConstantVelocity(starts, velocity)],
            radii=np.full(n, radius),
        )

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        cfg: SharpTurnConfig = config  # type: ignore[assignment]
        return cfg.wall_speed_range[1], cfg.radius_range[0], "wall_speed_range"
