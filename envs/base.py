"""The vo-gym environment skeleton shared by every scenario.

A scenario subclasses :class:`VoGymEnv` and implements :meth:`VoGymEnv._generate`,
which draws a :class:`Layout` (start, goal, arena, obstacle motions and radii) from
the episode's random generator. Everything else — physics, sensing, rewards, episode
end, rendering — is run from here, in a fixed ``step()`` skeleton:
apply action → move → route → observe → reward terms → terminated → info.
The episode's state is one :class:`~envs.episode.EpisodeState`; sensing is
:mod:`envs.sensing`, the reward terms :mod:`envs.rewards`.
"""

from __future__ import annotations

import logging
import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs import checks
from envs.config import EnvConfig
from envs.episode import EpisodeState
from envs.layout import Layout
from envs.motion import compose
from envs.rewards import command_change, reward_terms, weighted_sum, zero_terms
from envs.sensing import Sensor, robot_row
from envs.world import World
from vo_gym.gbm import GBMState, WheelController
from vo_gym.interface import ACTION_SIZES, ROBOT_FIELDS, ControlSpec, unit_to_velocity

__all__ = ["STEP_PIECES", "Layout", "VoGymEnv"]

logger = logging.getLogger(__name__)

STEP_PIECES = (
    "step",
    "_apply_action",
    "_move",
    "_update_route",
    "_observe",
    "_reward_terms",
    "_is_terminated",
    "_info",
    "_clearance",
)
"""The methods of :class:`VoGymEnv`'s step: what the native vector env repeats in batch
(a subclass that overrides one has no native vector env) and what the mutation study
mutates in this module."""

# Bound on every coordinate in the observation space [m, m/s, rad, rad/s]. A layout
# (arena, start, goal, waypoints, static shapes) must lie within it; what moves (the
# obstacles, the robot's velocities) is clipped to it in the observation.
_OBS_BOUND = 1.0e4


class VoGymEnv(gym.Env):
    """A GBM robot must reach a goal among moving obstacles of unknown intentions.

    ## Description
    The robot is a Generalized Bicycle Model: two independently steered and driven
    wheels on its axis, so it can translate in any direction without turning, within
    its steering-rate, wheel-speed and wheel-acceleration limits. Obstacles are discs
    moved by motion models the robot does not know. The world is simulated by pymunk.

    ## Action Space
    ``Box(-1, 1, (2,), float32)`` by default: the world-frame velocity command
    (vx, vy) divided by the robot's top speed (a command longer than top speed is
    shortened to it; the heading is held). ``action_mode="twist"`` adds a yaw-rate
    command scaled by ``max_yaw_rate`` (3,); ``action_mode="wheels"`` gives (4,):
    steering targets front/rear scaled by π/2 [rad] and wheel-speed targets scaled by
    ``max_wheel_speed``. Out-of-range actions are clipped; non-finite or non-numeric
    ones (strings, bools) raise ``ValueError``.

    ## Observation Space
    A ``Dict`` (see :mod:`vo_gym.interface`):

    | key | shape | content |
    |---|---|---|
    | robot | (10,) | x, y [m]; vx, vy [m/s]; heading [rad]; yaw rate [rad/s]; |
    |       |       | steer front, rear [rad]; wheel speed front, rear [m/s] |
    | goal | (2,) | goal or current waypoint [m] |
    | obstacles | (5K,) | per slot i, at [5i, 5i+5): x, y [m], vx, vy [m/s], radius [m] |
    | obstacle_mask | (K,) | 1 where a slot is filled |
    | obstacle_id | (K,) | the slot's obstacle id, -1 if empty |
    | bounds | (4,) | xmin, ymin, xmax, ymax of the walled arena [m] |
    | static_circles | (3S,) | per static slot j, at [3j, 3j+3): x, y, radius [m] |
    | static_mask | (S,) | 1 where a static slot is filled |

    Obstacles farther than ``sensor_range`` are not seen; measurements carry
    Gaussian noise if configured. The map (walls, static circles) is always seen,
    exactly. Nothing about the future is observed. Every
    coordinate lies within ±1e4: a layout (arena, start, goal, waypoints, static
    shapes) beyond it is refused; a moving value beyond it (an obstacle that drove off,
    a very fast robot's velocity) is clipped to it.

    ## Rewards
    ``info["rewards"]`` holds the named terms (progress [m], goal, collision, time [s],
    smoothness [m/s]); the reward is their sum weighted by ``reward_weights``.

    ## Starting State
    Drawn by the scenario from the seed; the robot starts at rest.

    ## Episode End
    Terminated on reaching the goal (within ``goal_tolerance``) or at any contact with
    an obstacle, a static shape or a wall. Truncated by ``max_episode_steps``
    (``TimeLimit``). The last ``info`` holds ``outcome`` and ``collision_with``.

    ## Arguments
    ``gymnasium.make(id, render_mode=None, **overrides)`` with any field of the
    scenario's config (see :class:`envs.config.EnvConfig`), e.g. ``dt=0.25``,
    ``robot_radius=0.3``, ``max_speed=1.0``, ``sensor_range=5.0``.
    ``reset(options=...)`` accepts the same overrides for that episode only (a plain
    ``reset()`` returns to the config given at make), except those that change the
    spaces or the :class:`~vo_gym.interface.ControlSpec` a planner is built from
    (``max_obstacles``, ``max_static_circles``, ``action_mode``, ``dt``,
    ``max_yaw_rate``, the robot's geometry and limits), plus scenario options. Every
    value is validated, naming the field; a config whose physics would need more than
    ``MAX_SUBSTEPS`` substeps per step is refused.

    ## Version History
    * v1: the map is observed (``bounds``, ``static_circles``, ``static_mask``); the
      robot never exceeds top speed with unequal wheel offsets; substeps sized against
      walls too; per-episode reset options; stricter validation (see CHANGELOG.md).
      Default episodes are otherwise unchanged.
    * v0: initial release.
    """

    # the class default; an instance's render_fps is 1/dt (a video plays in simulated time)
    metadata: dict[str, Any] = {  # noqa: RUF012  (gymnasium reads env.metadata)
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
    }
    config_class: ClassVar[type[EnvConfig]] = EnvConfig
    scenario_options: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self, render_mode: str | None = None, config: EnvConfig | None = None, **overrides: Any
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        base = config if config is not None else self.config_class()
        if not isinstance(base, self.config_class):
            raise ValueError(
                f"config must be a {self.config_class.__name__}, got {type(base).__name__}"
            )
        self.config = base.replace(**overrides) if overrides else base
        # the config given at make; reset options apply on top of it for one episode
        self._make_config = self.config
        self._check_substep_cap(self.config)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.config.dt}
        k = self.config.max_obstacles
        s = self.config.max_static_circles
        self.observation_space = spaces.Dict(
            {
                "robot": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (len(ROBOT_FIELDS),), np.float32),
                "goal": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (2,), np.float32),
                "obstacles": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (5 * k,), np.float32),
                "obstacle_mask": spaces.MultiBinary(k),
                "obstacle_id": spaces.Box(-1, np.iinfo(np.int32).max, (k,), np.int32),
                "bounds": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (4,), np.float32),
                "static_circles": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (3 * s,), np.float32),
                "static_mask": spaces.MultiBinary(s),
            }
        )
        n_act = ACTION_SIZES[self.config.action_mode]
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self._renderer: Any = None
        self._episode: EpisodeState | None = None

    # ------------------------------------------------------------------ properties

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.config.dt

    @property
    def control_spec(self) -> ControlSpec:
        """What a policy may know: robot model, kinematics and limits, control period,
        action mode, K and the declared sensor noise."""
        cfg = self.config
        return ControlSpec(
            cfg.robot,
            cfg.dt,
            cfg.action_mode,
            cfg.max_yaw_rate,
            obstacle_slots=cfg.max_obstacles,
            position_noise=cfg.position_noise,
            velocity_noise=cfg.velocity_noise,
            kinematics=self._kinematics(),
        )

    def _kinematics(self) -> str:
        """How the robot realises a command (:data:`vo_gym.interface.KINEMATICS`): the
        GBM's wheels; a scenario with another robot model overrides this."""
        return "gbm"

    @property
    def physics_substeps(self) -> int:
        """Physics substeps per control period in the current episode."""
        return self._require_episode("physics_substeps").substeps

    @property
    def safe_physics_substeps(self) -> int:
        """The substeps per control period that keep every contact in the current episode
        (no disc crosses another, nor the robot a wall, within one substep); the
        automatic choice when ``physics_substeps`` is None."""
        return self._require_episode("safe_physics_substeps").safe_substeps

    @property
    def last_contacts(self) -> tuple[str, ...]:
        """Everything the robot touched during the last step, in order (e.g. ``"wall"``,
        ``"obstacle:3"``); ``info["collision_with"]`` is the first."""
        return tuple(self._require_episode("last_contacts").world.contacts)

    # ------------------------------------------------------------------ scenario hook

    def _generate(self, rng: np.random.Generator, options: dict[str, Any]) -> Layout:
        """Draw one episode's :class:`Layout` from ``rng`` (scenarios override this)."""
        raise NotImplementedError(f"{type(self).__name__} must implement _generate()")

    # ------------------------------------------------------------------ gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode. ``options`` may hold config overrides and scenario options."""
        super().reset(seed=seed)
        self._episode = None  # a refused reset leaves no episode to step
        try:
            scenario_options = self._apply_reset_options(dict(options or {}))
            episode = self._new_episode(scenario_options)
            touching = episode.world.overlapping()
            if touching:
                raise ValueError(
                    f"{type(self).__name__}: the robot's start overlaps "
                    f"{sorted(set(touching))} with robot_radius = "
                    f"{self.config.robot.radius:g} m; {self._placement_hint(touching)}"
                )
        except Exception:
            self.config = self._make_config
            raise
        self._episode = episode
        obs = self._observe()
        info = {
            "is_success": False,
            "clearance": self._clearance(),
            "time": 0.0,
            "rewards": zero_terms(self.config.reward_weights),
        }
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one control period ``dt``."""
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        velocity_cmd = self._apply_action(action)
        contacts = self._move()
        reached = self._update_route()
        obs = self._observe()
        terms = self._reward_terms(velocity_cmd, reached, bool(contacts))
        reward = weighted_sum(terms, self.config.reward_weights)
        terminated = self._is_terminated(reached, contacts)
        info = self._info(terms, reached, contacts, terminated)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info  # truncation is TimeLimit's

    # ------------------------------------------------------------------ pieces of reset

    def _apply_reset_options(self, options: dict[str, Any]) -> dict[str, Any]:
        """Set this episode's config: the config given at make with the overrides among
        ``options`` (for this episode only); return the scenario's options.

        Raises:
            ValueError: an override of the spaces or of the :class:`ControlSpec` (robot,
                ``dt``, ``max_yaw_rate``), an unknown option, or a bad value.
        """
        base = self._make_config
        overrides = checks.pop_overrides(base, options, self.scenario_options, type(self).__name__)
        config = base.replace(**overrides) if overrides else base
        if config is not base:
            self._check_substep_cap(config)
        self.config = config
        return options

    @staticmethod
    def _flag(options: dict[str, Any], name: str) -> bool:
        """The boolean scenario option ``name`` (False when absent); only a real bool."""
        return checks.flag(options, name)

    # ------------------------------------------------------------------ physics limits

    def _obstacle_bounds(self, config: EnvConfig) -> tuple[float, float, str]:
        """(top obstacle speed [m/s], smallest obstacle radius [m], the config field that
        sets the speed) that ``config`` allows, for the substep cap checked at make.

        Scenarios override it; the default (no moving obstacles known) is (0, inf, "").
        """
        return 0.0, math.inf, ""

    def _check_substep_cap(self, config: EnvConfig) -> None:
        """Refuse a config whose obstacles need more than ``MAX_SUBSTEPS`` per step."""
        checks.check_substep_cap(config, *self._obstacle_bounds(config))

    def _placement_hint(self, touching: list[str]) -> str:
        """What to change when the robot's start overlaps ``touching`` (scenarios refine)."""
        return "lower robot_radius"

    def _speed_field(self) -> str:
        """The config field (or data) that sets the obstacles' speeds, for error messages."""
        return self._obstacle_bounds(self.config)[2] or "the obstacles' motion"

    def _new_episode(self, options: dict[str, Any]) -> EpisodeState:
        """Draw the layout, start the motion models and build the world."""
        cfg = self.config
        layout_rng, motion_rng, noise_rng = self.np_random.spawn(3)
        layout = self._generate(layout_rng, options)
        checks.check_layout(layout, _OBS_BOUND)
        motion = layout.motions[0] if len(layout.motions) == 1 else compose(layout.motions)
        motion.reset(motion_rng)
        radii = np.asarray(layout.radii, dtype=np.float64)
        positions = motion.positions
        world = World(cfg.robot.radius, radii, layout.bounds, layout.static_circles)
        world.place_robot(layout.start, layout.start_heading)
        world.place_obstacles(positions)
        robot = GBMState(
            x=float(layout.start[0]), y=float(layout.start[1]), heading=layout.start_heading
        )
        min_radius = float(radii.min()) if radii.size else math.inf
        if layout.static_circles.size:
            min_radius = min(min_radius, float(layout.static_circles[:, 2].min()))
        safe = checks.safe_substeps(
            cfg, motion.max_speed if motion.n else 0.0, min_radius, self._speed_field
        )
        substeps = cfg.physics_substeps or safe
        if substeps < safe:
            logger.warning(
                "physics_substeps = %d is below the %d substeps per step that keep every "
                "contact (the robot may pass through an obstacle or a wall)",
                substeps,
                safe,
            )
        waypoints = (
            np.asarray(layout.waypoints, float).reshape(-1, 2)
            if layout.waypoints is not None
            else layout.goal.reshape(1, 2).astype(float)
        )
        return EpisodeState(
            layout=layout,
            motion=motion,
            world=world,
            robot=robot,
            controller=WheelController(cfg.robot),
            sensor=Sensor(cfg, radii, noise_rng, layout.bounds, layout.static_circles, _OBS_BOUND),
            spec=self.control_spec,
            radii=radii,
            obstacle_positions=positions,
            substeps=substeps,
            safe_substeps=safe,
            waypoints=waypoints,
        )

    # ------------------------------------------------------------------ pieces of step

    def _require_episode(self, what: str) -> EpisodeState:
        if self._episode is None:
            raise RuntimeError(f"call reset() before {what}()")
        return self._episode

    def _apply_action(self, action: np.ndarray) -> tuple[float, float]:
        """Validate and clip ``action``, drive the wheel controller; return the world
        velocity command [m/s] (for the smoothness term)."""
        a = checks.action_floats(action, self.action_space.shape)
        cfg = self.config
        ep = self._episode
        mode = cfg.action_mode
        if mode == "wheels":
            a = [-1.0 if x < -1.0 else (1.0 if x > 1.0 else x) for x in a]
            half_pi = 0.5 * math.pi
            ep.controller.step_wheels(
                ep.robot,
                a[0] * half_pi,
                a[1] * half_pi,
                a[2] * cfg.robot.max_wheel_speed,
                a[3] * cfg.robot.max_wheel_speed,
                cfg.dt,
            )
            return ep.robot.world_velocity(cfg.robot)
        vx, vy = unit_to_velocity(a[0], a[1], ep.spec.max_speed)  # clips a[0], a[1] to [-1, 1]
        yaw_rate = min(max(a[2], -1.0), 1.0) * cfg.max_yaw_rate if mode == "twist" else 0.0
        ep.controller.step_world(ep.robot, (vx, vy), yaw_rate, cfg.dt)
        return (vx, vy)

    def _move(self) -> list[str]:
        """Drive the robot with its wheel twist and the obstacles by their models for
        ``dt``; return what the robot touched (e.g. ``"obstacle:3"``, ``"wall"``)."""
        cfg = self.config
        dt = cfg.dt
        ep = self._episode
        robot, world, motion = ep.robot, ep.world, ep.motion
        robot.heading = world.robot_angle
        vx, vy, w = robot.world_twist(cfg.robot)
        before = ep.obstacle_positions
        motion.step(dt)
        after = motion.positions
        contacts = world.step(dt, ep.substeps, (vx, vy), w, before, after)
        ep.obstacle_positions = after
        ep.time += dt
        ep.steps += 1
        robot.x, robot.y, robot.heading = world.robot_pose
        ep.robot_velocity = (vx, vy)
        ep.yaw_rate = w
        if self.render_mode is not None:  # the trail is drawn, and only drawn
            ep.trail.append((robot.x, robot.y))
        return contacts

    def _update_route(self) -> bool:
        """Whether the goal is reached; then move on past the waypoints within reach."""
        cfg = self.config
        ep = self._episode
        if ep.at_final_waypoint():  # nothing to move past (advance_waypoint's no-op)
            ep.waypoint_switched = False
            return ep.goal_distance() <= cfg.goal_tolerance
        ep.advance_waypoint(max(cfg.goal_tolerance, cfg.robot.radius))
        return False  # the goal is the last waypoint

    def _observe(self) -> dict[str, np.ndarray]:
        ep = self._episode
        robot = robot_row(ep.robot, ep.robot_velocity, ep.yaw_rate)
        # the robot's entries and the obstacles' rows come clipped to ±_OBS_BOUND (e.g.
        # an obstacle that drove 10 km away)
        return ep.sensor.observe(robot, ep.waypoint, ep.obstacle_positions, ep.motion.velocities)

    def _reward_terms(
        self, velocity_cmd: tuple[float, float], reached: bool, collided: bool
    ) -> dict[str, float]:
        """The named terms of this step (and remember the distance and command)."""
        ep = self._episode
        goal_distance = ep.goal_distance()
        progress = ep.prev_goal_distance - goal_distance if not ep.waypoint_switched else 0.0
        ep.prev_goal_distance = goal_distance
        smoothness = command_change(velocity_cmd, ep.last_velocity_cmd)
        ep.last_velocity_cmd = velocity_cmd
        return reward_terms(progress, reached, collided, self.config.dt, smoothness)

    def _is_terminated(self, reached: bool, contacts: list[str]) -> bool:
        """The episode ends at the goal or at any contact."""
        return bool(contacts) or reached

    def _info(
        self, terms: dict[str, float], reached: bool, contacts: list[str], terminated: bool
    ) -> dict[str, Any]:
        """The step ``info`` of :mod:`vo_gym.interface`; at the end, outcome and what was hit."""
        collided = bool(contacts)
        info: dict[str, Any] = {
            "rewards": terms,
            "is_success": reached and not collided,
            "clearance": self._clearance(),
            "time": self._episode.clock(self.config.dt),
        }
        if terminated:  # a timeout (TimeLimit's truncation) names no outcome: EpisodeOutcome
            info["outcome"] = "collision" if collided else "success"
            info["collision_with"] = contacts[0] if collided else ""
        return info

    def _clearance(self) -> float:
        """True surface distance from the robot to the nearest obstacle or wall [m]."""
        ep = self._episode
        return ep.sensor.clearance(ep.robot.x, ep.robot.y, ep.obstacle_positions)

    # ------------------------------------------------------------------ ground truth

    def world_state(self) -> dict[str, Any]:
        """Ground truth for logging and drawing (never for policies), in SI units."""
        ep = self._require_episode("world_state")
        st = ep.robot
        return {
            "time": ep.clock(self.config.dt),
            "robot_position": np.array((st.x, st.y)),
            "robot_velocity": np.array(ep.robot_velocity),
            "robot_heading": float(math.remainder(st.heading, math.tau)),
            "robot_radius": self.config.robot.radius,
            "steer": np.array((st.steer_front, st.steer_rear)),
            "wheel_speed": np.array((st.speed_front, st.speed_rear)),
            "obstacle_positions": ep.obstacle_positions.copy(),
            "obstacle_velocities": ep.motion.velocities.copy(),
            "obstacle_radii": ep.radii.copy(),
            "obstacle_ids": np.arange(ep.radii.size),
            "static_circles": ep.layout.static_circles.copy(),
            "goal": np.asarray(ep.layout.goal, float).copy(),
            "waypoint": ep.waypoints[ep.waypoint_index].copy(),
            "start": np.asarray(ep.layout.start, float).copy(),
            "walls": ep.world.walls(),
            "bounds": ep.layout.bounds,
        }

    # ------------------------------------------------------------------ rendering

    def render(self) -> np.ndarray | None:
        """Draw the scene: ``rgb_array`` returns an (H, W, 3) uint8 image."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make")
            return None
        ep = self._require_episode("render")
        from envs.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.config, self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self.world_state(), self.config.robot, ep.trail)

    def close(self) -> None:
        """Release the display."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
