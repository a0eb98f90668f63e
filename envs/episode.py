"""Everything one episode of a vo-gym env holds, created by ``reset`` in one piece."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from decimal import Decimal
from typing import TYPE_CHECKING

import numpy as np

from envs.motion import MotionModel
from envs.sensing import Sensor
from envs.world import World
from vo_gym.gbm import GBMState, WheelController
from vo_gym.interface import ControlSpec

if TYPE_CHECKING:
    from envs.layout import Layout

__all__ = ["EpisodeState", "step_time"]


@functools.lru_cache(maxsize=32)
def _decimal(dt: float) -> Decimal:
    return Decimal(repr(dt))


def step_time(steps: int, dt: float) -> float:
    """The time after ``steps`` control periods of ``dt`` [s], as reported in
    ``info["time"]``: steps × dt with dt as written (its shortest repr, "0.1"), multiplied
    exactly in decimal and rounded once to the nearest float, so 96 steps of 0.1 s read
    9.6 (adding dt 96 times gives 9.599999999999982, and 96 * 0.1 gives 9.600000000000001).
    """
    return float(_decimal(dt) * steps)


@dataclass
class EpisodeState:
    """The state of the current episode (mutable; the env's step updates it in place).

    Attributes:
        layout: the scene the scenario drew.
        motion: the obstacles' motion model (the layout's, composed into one).
        world: the pymunk world (robot, obstacles, static shapes, walls).
        robot: pose and wheel state of the robot [m, rad, m/s].
        controller: the robot's wheel controller.
        sensor: the obstacle sensor (slot memory and noise generator).
        spec: what a policy knows about the robot (decodes velocity actions).
        radii: (H,) obstacle radii [m].
        obstacle_positions: (H, 2) true obstacle positions now [m].
        substeps: physics substeps per control period.
        safe_substeps: the substeps that keep every contact (the automatic choice).
        waypoints: (W, 2) the route [m]; the last one is the goal.
        waypoint_index: index of the current waypoint in ``waypoints``.
        waypoint: the current waypoint (x, y) [m].
        waypoint_switched: the current waypoint changed during the last step.
        time: simulated time since reset, dt added once per step [s]; the time limits
            of the crowd's rules compare this clock (``info["time"]`` reports
            :func:`step_time` instead, the same up to rounding).
        steps: control steps since reset.
        robot_velocity: world-frame robot velocity as of the last step (vx, vy) [m/s].
        yaw_rate: robot yaw rate as of the last step [rad/s].
        last_velocity_cmd: the last world velocity command (vx, vy) [m/s].
        prev_goal_distance: distance to the current waypoint after the last step [m].
        trail: the robot's positions so far [(x, y), ...] [m], for drawing.
    """

    layout: Layout
    motion: MotionModel
    world: World
    robot: GBMState
    controller: WheelController
    sensor: Sensor
    spec: ControlSpec
    radii: np.ndarray
    obstacle_positions: np.ndarray
    substeps: int
    waypoints: np.ndarray
    safe_substeps: int = 1
    waypoint_index: int = 0
    waypoint: tuple[float, float] = (0.0, 0.0)
    waypoint_switched: bool = False
    time: float = 0.0
    steps: int = 0
    robot_velocity: tuple[float, float] = (0.0, 0.0)
    yaw_rate: float = 0.0
    last_velocity_cmd: tuple[float, float] = (0.0, 0.0)
    prev_goal_distance: float = 0.0
    trail: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.waypoint = tuple(self.waypoints[self.waypoint_index].tolist())
        self.prev_goal_distance = self.goal_distance()
        self.trail = [(self.robot.x, self.robot.y)]

    def clock(self, dt: float) -> float:
        """The episode's time as reported [s]: :func:`step_time` of its steps."""
        return step_time(self.steps, dt)

    def goal_distance(self) -> float:
        """Distance from the robot to the current waypoint [m]."""
        wx, wy = self.waypoint
        return math.hypot(self.robot.x - wx, self.robot.y - wy)

    def at_final_waypoint(self) -> bool:
        """The current waypoint is the goal."""
        return self.waypoint_index == len(self.waypoints) - 1

    def advance_waypoint(self, reach: float) -> None:
        """Move past every waypoint (but the goal) within ``reach`` [m] of the robot."""
        self.waypoint_switched = False
        while not self.at_final_waypoint() and self.goal_distance() <= reach:
            self.waypoint_index += 1
            self.waypoint = tuple(self.waypoints[self.waypoint_index].tolist())
            self.waypoint_switched = True
