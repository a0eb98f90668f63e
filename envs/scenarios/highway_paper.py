"""``vo_gym/HighwayPaper-v0``: Fiorini & Shiller's (1998) highway exit-ramp example.

The robot, coming off a ramp below a two-lane highway, cuts across both lanes to the
exit above them while one vehicle drives along each lane at constant speed. Every
number below is fixed here before any planner was run on the scene; where it comes
from is given beside it (seed report 001 is the project's summary of the paper; the
paper's figure gives no dimensions we could read, so the scale is the robot's).

Geometry and motion (metres, seconds):

* **Two lanes, one vehicle in each** (seed 001: manoeuvres are named S_ff, S_rr,
  S_fr, one letter per vehicle, so the example has two vehicles; "obstacles are
  travelling at constant speed in a direction in their lanes"). Lanes run along +x,
  ``lane_width`` = 1.2 m each (0 ≤ y ≤ 2.4), vehicles are discs of
  ``vehicle_radius`` = 0.4 m (both kept from ``HighwayRamp-v1``, the robot-scale
  highway of this project: a lane is three robot radii wide).
* **Vehicle speeds** ``vehicle_speeds`` = (1.0, 1.4) m/s, lane 0 (nearest the ramp)
  first: the two slower lanes of ``HighwayRamp-v1``; the seed gives no speeds, only
  that they are constant. Both are below the robot's top speed (1.5 m/s), as for an
  exiting car that must overtake the traffic it merges across.
* **Start and exit**: the robot starts at rest at ``start`` = (0, -0.8), 0.8 m below
  the road (``HighwayRamp-v1``'s ramp), and exits at ``exit`` = (3.0, 3.2), 0.8 m
  above it, 3 m downstream (the exit lies ahead along the traffic, as a highway exit
  does). The straight line is 5.0 m; from rest at the GBM's limits (1.5 m/s²,
  1.5 m/s) it takes 3.83 s to its end and 3.63 s to the 0.3 m goal tolerance,
  the same size as the paper's best motion time (3.5 s, seed 001).
* **Conflict timing** (the one number that decides the example): each vehicle is
  placed so that it reaches the point where the straight line crosses its lane's
  centre line ``lag`` = 0.4 s after a robot driving that straight line in minimum time
  from rest (accelerating at ``max_accel`` to ``max_speed``) would be there. That
  robot would then pass about 0.40 m (lane 0) and 0.52 m (lane 1) from the vehicles'
  centres, about half the 0.8 m combined radius: driving straight collides, and
  neither side is closed at the start (a 0 s lag would be a head-on conflict, a lag of
  1 s would leave the straight line almost clear). This fixes the flaw of
  ``HighwayRamp-v1``'s canonical instance, timed for a robot already at full speed.
  Vehicle i starts ``vehicle_speeds[i] · (T_i + lag)`` upstream of its crossing
  point, T_i the straight-line robot's minimum time to that point.
* **Robot limits**: the paper's robot has an acceleration-bounded set of reachable
  velocities over each Δ = 1 s interval, RV = v ⊕ disc(a_max Δ) ∩ disc(v_max). The
  GBM's body acceleration is bounded by its wheel acceleration ``max_wheel_accel``
  = 1.5 m/s² (the planners' ``ControlSpec.max_accel``) and its speed by
  ``max_wheel_speed`` = 1.5 m/s (``max_speed``), so over Δ = 1 s the reachable disc
  has radius 1.5 m/s, as large as the top speed. Unlike the paper's point robot the
  GBM also steers its wheels at ≤ 3 rad/s before it accelerates sideways (0.21 s to
  turn them the 37° from straight ahead to the exit's direction here). The env's
  control period stays ``dt`` = 0.1 s; classic VO uses RV over one dt, the global
  search ``vo-tree`` over Δ.

The canonical instance (``reset(options={"canonical": True})``) is exactly the scene
above. A plain reset draws a randomised variant from the seed: each vehicle's speed
and its starting offset upstream of its crossing point are scaled independently by
factors uniform in [1 − ``jitter``, 1 + ``jitter``] (``jitter`` = 0.2, issue #12's
±20%).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig
from envs.motion import ConstantVelocity
from envs.scenarios._common import check_fits_lane, put
from vo_gym.validation import check_finite_array, check_real

__all__ = ["HighwayPaperConfig", "HighwayPaperEnv", "straight_line_time"]

N_LANES = 2
WALL_MARGIN = 1.5
"""Distance from the start (below the road) and the exit (above it) to the walls [m]."""
X_ROOM = 3.0
"""Free road beyond the farthest of start, exit and vehicles' starts, both ways [m]."""
_COORD_LIMIT = 1.0e3
"""Start and exit within ±this keep the arena within the observation bound [m]."""


def straight_line_time(distance: float, max_speed: float, max_accel: float) -> float:
    """Minimum time [s] to cover ``distance`` [m] from rest on a line, accelerating at
    ``max_accel`` [m/s²] up to ``max_speed`` [m/s] and holding it."""
    ramp = max_speed * max_speed / (2.0 * max_accel)  # distance to reach top speed [m]
    if distance <= ramp:
        return math.sqrt(2.0 * distance / max_accel)
    return max_speed / max_accel + (distance - ramp) / max_speed


@dataclass(frozen=True)
class HighwayPaperConfig(EnvConfig):
    """HighwayPaper settings on top of :class:`EnvConfig` (see the module docstring).

    Attributes:
        lane_width: [m], in (0, 100].
        vehicle_speeds: one constant speed per lane, lane 0 first [m/s], each in [0, 20].
        vehicle_radius: [m], in (0, lane_width / 2).
        start: robot start, below the road [m]. exit: goal, above the road [m].
        lag: how long after the straight-line minimum-time robot each vehicle reaches
            its crossing point [s], in [-10, 10].
        jitter: half-width of the randomised variants' uniform scale factors [-], in
            [0, 0.9].
    """

    lane_width: float = 1.2
    vehicle_speeds: tuple[float, float] = (1.0, 1.4)
    vehicle_radius: float = 0.4
    start: tuple[float, float] = (0.0, -0.8)
    exit: tuple[float, float] = (3.0, 3.2)
    lag: float = 0.4
    jitter: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        put(
            self, "lane_width", check_real("lane_width", self.lane_width, 0.0, 100.0, low_open=True)
        )
        speeds = check_finite_array("vehicle_speeds", self.vehicle_speeds, (N_LANES,))
        put(
            self,
            "vehicle_speeds",
            tuple(check_real(f"vehicle_speeds[{i}]", s, 0.0, 20.0) for i, s in enumerate(speeds)),
        )
        put(self, "vehicle_radius", check_fits_lane(self.vehicle_radius, self.lane_width, True))
        put(self, "lag", check_real("lag", self.lag, -10.0, 10.0))
        put(self, "jitter", check_real("jitter", self.jitter, 0.0, 0.9))
        r = self.robot.radius
        road_low = 0.5 * self.lane_width - self.vehicle_radius  # lowest vehicle edge [m]
        road_high = (N_LANES - 0.5) * self.lane_width + self.vehicle_radius
        for name, below in (("start", True), ("exit", False)):
            point = check_finite_array(name, getattr(self, name), (2,))
            x, y = point.tolist()
            if max(abs(x), abs(y)) > _COORD_LIMIT:
                raise ValueError(f"{name} = ({x:g}, {y:g}) must lie within ±{_COORD_LIMIT:g} m")
            clear = y + r < road_low if below else y - r > road_high
            if not clear:
                side = "below" if below else "above"
                edge = road_low if below else road_high
                raise ValueError(
                    f"{name} = ({x:g}, {y:g}) with robot_radius = {r:g} m must lie {side} the "
                    f"vehicles' band ({N_LANES} lanes of lane_width = {self.lane_width:g} m, "
                    f"vehicle_radius = {self.vehicle_radius:g} m: the robot's disc clear of "
                    f"y = {edge:g} m): move {name}, or lower robot_radius, lane_width or "
                    "vehicle_radius"
                )
            put(self, name, (x, y))
        self._check_vehicle_starts()

    def _check_vehicle_starts(self) -> None:
        """Refuse a robot so slow that a vehicle would start beyond the arena's limit: each
        starts upstream of where the robot's straight line crosses its lane, by its speed
        times the robot's time to get there (plus ``lag``), jitter at its largest."""
        start, goal = np.array(self.start, float), np.array(self.exit, float)
        line = goal - start
        spec = self.robot
        grow = (1.0 + self.jitter) ** 2
        for lane, speed in enumerate(self.vehicle_speeds):
            frac = ((lane + 0.5) * self.lane_width - start[1]) / line[1]
            t_robot = straight_line_time(
                frac * float(np.hypot(*line)), spec.max_speed, spec.max_accel
            )
            offset = speed * (t_robot + self.lag) * grow
            if not offset <= _COORD_LIMIT:
                raise ValueError(
                    f"max_speed = {spec.max_speed:g} m/s and max_accel = {spec.max_accel:g} "
                    f"m/s² take the robot {t_robot:.3g} s to reach lane {lane}, so its vehicle "
                    f"would start {offset:.3g} m upstream (at most {_COORD_LIMIT:g} m): raise "
                    "max_speed or max_accel, or lower vehicle_speeds or lag"
                )


class HighwayPaperEnv(VoGymEnv):
    __doc__ = (__doc__ or "") + "\n\n" + (VoGymEnv.__doc__ or "")
    config_class: ClassVar[type[EnvConfig]] = HighwayPaperConfig
    scenario_options: ClassVar[tuple[str, ...]] = ("canonical",)
    config: HighwayPaperConfig

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        cfg = self.config
        start, goal = np.array(cfg.start, float), np.array(cfg.exit, float)
        canonical = self._flag(options, "canonical")
        line = goal - start
        positions, velocities = [], []
        for lane, speed in enumerate(cfg.vehicle_speeds):
            y = (lane + 0.5) * cfg.lane_width
            frac = (y - start[1]) / line[1]  # where the straight line crosses the lane
            crossing_x = start[0] + frac * line[0]
            t_robot = straight_line_time(
                frac * float(np.hypot(*line)), cfg.robot.max_speed, cfg.robot.max_accel
            )
            offset = speed * (t_robot + cfg.lag)  # upstream of the crossing at t = 0 [m]
            if not canonical:
                speed *= rng.uniform(1.0 - cfg.jitter, 1.0 + cfg.jitter)
                offset *= rng.uniform(1.0 - cfg.jitter, 1.0 + cfg.jitter)
            positions.append((crossing_x - offset, y))
            velocities.append((speed, 0.0))
        pos = np.array(positions, float)
        xs = [start[0], goal[0], *pos[:, 0].tolist()]
        top = N_LANES * cfg.lane_width
        bounds = (
            (min(xs) - X_ROOM, min(start[1], 0.0) - WALL_MARGIN),
            (max(xs) + X_ROOM, max(goal[1], top) + WALL_MARGIN),
        )
        return Layout(
            start=start,
            goal=goal,
            bounds=bounds,
            start_heading=np.pi / 2,
            motions=[ConstantVelocity(pos, np.array(velocities, float))],
            radii=np.full(N_LANES, cfg.vehicle_radius),
        )

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        top = max(config.vehicle_speeds) * (1.0 + config.jitter)
        return top, config.vehicle_radius, "vehicle_speeds"
