"""Typed, validated configuration of the vo-gym environments.

Every field states its unit. A config is a frozen dataclass: build a variant with
``gymnasium.make(id, **overrides)`` or :meth:`EnvConfig.replace`; a bad value
raises ``ValueError`` naming the field and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

from envs.world import MAX_SUBSTEPS, wall_substeps
from vo_gym.gbm import GBMSpec
from vo_gym.interface import ACTION_MODES
from vo_gym.validation import check_choice, check_int, check_real

__all__ = ["MAX_REWARD_WEIGHT", "ROBOT_ALIASES", "EnvConfig", "RewardWeights"]


C = TypeVar("C", bound="EnvConfig")

MAX_NOISE = 1.0e4
"""Largest measurement-noise std [m, m/s]: the observation's coordinate bound."""

MAX_REWARD_WEIGHT = 1.0e6
"""Largest |weight| of a reward term: every term is bounded by the arena (≤ 1e4 m, m/s),
so a weight up to this keeps every reward finite (1e308 made them inf and NaN)."""

ROBOT_ALIASES: dict[str, str] = {
    "robot_radius": "radius",
    "max_speed": "max_wheel_speed",
    "max_accel": "max_wheel_accel",
    "max_steer_rate": "max_steer_rate",
    "front_offset": "front_offset",
    "rear_offset": "rear_offset",
}
"""Flat ``make`` keywords that override a field of the robot's :class:`GBMSpec`."""


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms; reward = Σ weight · term.

    Terms (``info["rewards"]``): progress [m] toward the goal this step, goal (1 on
    arrival), collision (1 on contact), time [s] elapsed, smoothness [m/s] change of
    the commanded velocity. Each weight lies in [-MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT]
    (1e6).
    """

    progress: float = 1.0
    goal: float = 10.0
    collision: float = -10.0
    time: float = -0.1
    smoothness: float = -0.05

    def __post_init__(self) -> None:
        put = _setter(self)
        for f in fields(self):
            name = f"reward_weights.{f.name}"
            put(
                f.name,
                check_real(name, getattr(self, f.name), -MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT),
            )


@dataclass(frozen=True)
class EnvConfig:
    """Settings shared by every vo-gym scenario.

    Attributes:
        robot: the GBM robot's geometry and limits.
        dt: control period, time between two actions [s].
        physics_substeps: pymunk steps per control step; ``None`` picks enough that no
            obstacle can cross more than half the smallest combined radius per substep.
        max_obstacles: K, the number of obstacle slots in the observation.
        max_static_circles: S, the number of static-circle slots in the observation; a
            layout with more static circles is refused.
        sensor_range: obstacles whose centre is farther than this are not observed [m].
        position_noise: std of the Gaussian noise on measured obstacle positions [m],
            at most ``MAX_NOISE``.
        velocity_noise: std of the Gaussian noise on measured obstacle velocities [m/s],
            at most ``MAX_NOISE``.
        goal_tolerance: the goal is reached within this distance of its centre [m].
        action_mode: "velocity" (world vx, vy), "twist" (vx, vy, yaw rate) or "wheels".
        max_yaw_rate: yaw-rate scale of the "twist" action [rad/s].
        reward_weights: weights of the named reward terms.
        render_size: side of the rendered square image [px].
        render_scale: pixels per metre; ``None`` fits the arena.
    """

    robot: GBMSpec = field(default_factory=GBMSpec)
    dt: float = 0.1
    physics_substeps: int | None = None
    max_obstacles: int = 10
    max_static_circles: int = 8
    sensor_range: float = math.inf
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    goal_tolerance: float = 0.3
    action_mode: str = "velocity"
    max_yaw_rate: float = 1.0
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    render_size: int = 600
    render_scale: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.robot, GBMSpec):
            raise ValueError(f"robot must be a GBMSpec, got {type(self.robot).__name__}")
        if not isinstance(self.reward_weights, RewardWeights):
            raise ValueError(
                f"reward_weights must be a RewardWeights, got {type(self.reward_weights).__name__}"
            )
        put = _setter(self)
        put("dt", check_real("dt", self.dt, 0.0, 10.0, low_open=True))
        if self.physics_substeps is not None:
            put(
                "physics_substeps",
                check_int("physics_substeps", self.physics_substeps, 1, MAX_SUBSTEPS),
            )
        put("max_obstacles", check_int("max_obstacles", self.max_obstacles, 1, 1000))
        put(
            "max_static_circles",
            check_int("max_static_circles", self.max_static_circles, 1, 1000),
        )
        put(
            "sensor_range",
            check_real("sensor_range", self.sensor_range, 0.0, math.inf, low_open=True),
        )
        put(
            "position_noise",
            check_real("position_noise", self.position_noise, 0.0, MAX_NOISE),
        )
        put(
            "velocity_noise",
            check_real("velocity_noise", self.velocity_noise, 0.0, MAX_NOISE),
        )
        put(
            "goal_tolerance",
            check_real(
                "goal_tolerance", self.goal_tolerance, 0.0, math.inf, low_open=True, high_open=True
            ),
        )
        if not isinstance(self.action_mode, str):
            raise ValueError(
                f"action_mode must be one of {sorted(ACTION_MODES)}, got {self.action_mode!r}"
            )
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        put(
            "max_yaw_rate",
            check_real(
                "max_yaw_rate", self.max_yaw_rate, 0.0, math.inf, low_open=True, high_open=True
            ),
        )
        put("render_size", check_int("render_size", self.render_size, 16, 4096))
        if self.render_scale is not None:
            put(
                "render_scale",
                check_real(
                    "render_scale", self.render_scale, 0.0, math.inf, low_open=True, high_open=True
                ),
            )
        wall = wall_substeps(self.dt, self.robot.max_speed, self.robot.radius)
        if wall > MAX_SUBSTEPS:
            raise ValueError(
                f"max_speed = {self.robot.max_speed:g} m/s with dt = {self.dt:g} s and "
                f"robot_radius = {self.robot.radius:g} m needs {wall:.3g} physics substeps per "
                f"step to keep the robot from passing through a wall (at most {MAX_SUBSTEPS}); "
                "lower max_speed or dt, or raise robot_radius"
            )

    @classmethod
    def field_names(cls) -> list[str]:
        """Every accepted override: the fields plus :data:`ROBOT_ALIASES`."""
        return [f.name for f in fields(cls)] + list(ROBOT_ALIASES)

    def replace(self: C, **overrides: Any) -> C:
        """A copy with ``overrides`` applied and validated.

        Accepts the config's fields, the flat robot aliases (``robot_radius``,
        ``max_speed``, ``max_accel``, ``max_steer_rate``, ...), ``robot`` as a dict of
        :class:`GBMSpec` fields and ``reward_weights`` as a dict.

        Raises:
            ValueError: an unknown name (the message lists the accepted ones) or a bad value.
        """
        known = {f.name for f in fields(self)}
        robot_updates: dict[str, Any] = {}
        plain: dict[str, Any] = {}
        for key, value in overrides.items():
            if key in ROBOT_ALIASES:
                robot_updates[ROBOT_ALIASES[key]] = value
            elif key in known:
                plain[key] = value
            else:
                raise ValueError(
                    f"unknown option {key!r} for {type(self).__name__}; accepted: "
                    f"{sorted(self.field_names())}"
                )
        robot = plain.pop("robot", self.robot)
        if isinstance(robot, dict):
            robot = _replace_checked(self.robot, robot, "robot")
        if robot_updates:
            try:
                robot = _replace_checked(robot, robot_updates, "robot")
            except ValueError as exc:  # name the flat keyword the user gave
                raise ValueError(_alias_message(str(exc), overrides)) from None
        plain["robot"] = robot
        weights = plain.get("reward_weights")
        if isinstance(weights, dict):
            plain["reward_weights"] = _replace_checked(
                self.reward_weights, weights, "reward_weights"
            )
        return dataclasses.replace(self, **plain)


def _alias_message(message: str, overrides: dict[str, Any]) -> str:
    """``message`` of a :class:`GBMSpec` field with the :data:`ROBOT_ALIASES` keyword
    that set it first: "max_speed (GBMSpec.max_wheel_speed) must be in ..."."""
    for key in overrides:
        field_name = ROBOT_ALIASES.get(key)
        if field_name is not None and message.startswith(f"GBMSpec.{field_name} "):
            return f"{key} (GBMSpec.{field_name}){message[len('GBMSpec.' + field_name) :]}"
    return message


def _setter(obj: Any) -> Any:
    """A function storing a (validated, converted) field value on the frozen ``obj``."""

    def put(name: str, value: Any) -> None:
        object.__setattr__(obj, name, value)

    return put


def _replace_checked(obj: Any, updates: dict[str, Any], what: str) -> Any:
    names = {f.name for f in fields(obj)}
    unknown = sorted(set(updates) - names)
    if unknown:
        raise ValueError(f"unknown {what} field(s) {unknown}; accepted: {sorted(names)}")
    return dataclasses.replace(obj, **updates)
