"""The vo-gym environment skeleton shared by every scenario.

A scenario subclasses :class:`VoGymEnv` and implements :meth:`VoGymEnv._generate`,
which draws a :class:`Layout` (start, goal, arena, obstacle motions and radii) from
the episode's random generator. Everything else — physics, sensing, rewards, episode
end, rendering — lives here, in a fixed ``step()`` skeleton:
act → move → observe → reward → terminated → info.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.config import EnvConfig
from envs.motion import MotionModel, compose
from envs.world import World, substeps_for
from vo_gym.gbm import GBMState, WheelController
from vo_gym.interface import ACTION_SIZES, ROBOT_FIELDS, ControlSpec

__all__ = ["Layout", "VoGymEnv"]

# Options of reset() that would change the spaces, so they are refused there.
_SPACE_FIELDS = ("max_obstacles", "action_mode")
# Bound on every coordinate in the observation space [m, m/s, rad, rad/s].
_OBS_BOUND = 1.0e4


@dataclass
class Layout:
    """One episode's scene, drawn by a scenario.

    Attributes:
        start: robot start position (2,) [m]. start_heading: [rad].
        goal: goal position (2,) [m].
        bounds: walled arena ((xmin, ymin), (xmax, ymax)) [m].
        motions: motion models of the moving obstacles (together H obstacles).
        radii: (H,) obstacle radii [m].
        static_circles: (S, 3) rows of x, y, radius of fixed round obstacles [m].
        waypoints: optional global path (W, 2) [m] ending at the goal; the observed
            goal is then the first waypoint not yet reached.
    """

    start: np.ndarray
    goal: np.ndarray
    bounds: tuple[tuple[float, float], tuple[float, float]]
    motions: list[MotionModel] = field(default_factory=list)
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_heading: float = 0.0
    static_circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    waypoints: np.ndarray | None = None

    @property
    def n_obstacles(self) -> int:
        """H, the number of moving obstacles."""
        return int(sum(m.n for m in self.motions))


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
    ``max_wheel_speed``. Out-of-range actions are clipped; non-finite ones raise.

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

    Obstacles farther than ``sensor_range`` are not seen; measurements carry
    Gaussian noise if configured. Nothing about the future is observed.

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
    ``reset(options=...)`` accepts the same overrides (except ``max_obstacles`` and
    ``action_mode``) plus scenario options.

    ## Version History
    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 10}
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
        self.render_mode = render_mode
        cfg = self.config
        k = cfg.max_obstacles
        self.observation_space = spaces.Dict(
            {
                "robot": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (len(ROBOT_FIELDS),), np.float32),
                "goal": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (2,), np.float32),
                "obstacles": spaces.Box(-_OBS_BOUND, _OBS_BOUND, (5 * k,), np.float32),
                "obstacle_mask": spaces.MultiBinary(k),
                "obstacle_id": spaces.Box(-1, np.iinfo(np.int32).max, (k,), np.int32),
            }
        )
        n_act = ACTION_SIZES[cfg.action_mode]
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self._renderer: Any = None
        self._layout: Layout | None = None
        self._world: World | None = None
        self._trail: list[tuple[float, float]] = []

    # ------------------------------------------------------------------ properties

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.config.dt

    @property
    def control_spec(self) -> ControlSpec:
        """What a policy may know: robot model and limits, control period, action mode, K."""
        cfg = self.config
        return ControlSpec(
            cfg.robot, cfg.dt, cfg.action_mode, cfg.max_yaw_rate, obstacle_slots=cfg.max_obstacles
        )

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
        options = dict(options or {})
        overrides = {k: options.pop(k) for k in list(options) if k in self.config.field_names()}
        for name in _SPACE_FIELDS:
            if name in overrides:
                raise ValueError(
                    f"{name} changes the spaces and can only be set at gymnasium.make, "
                    "not in reset(options=...)"
                )
        unknown = sorted(set(options) - set(self.scenario_options))
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {unknown} for {type(self).__name__}; accepted: "
                f"{sorted(self.scenario_options)} and config fields {self.config.field_names()}"
            )
        if overrides:
            self.config = self.config.replace(**overrides)
        cfg = self.config

        layout_rng, motion_rng, noise_rng = self.np_random.spawn(3)
        layout = self._generate(layout_rng, options)
        self._check_layout(layout)
        motion = layout.motions[0] if len(layout.motions) == 1 else compose(layout.motions)
        motion.reset(motion_rng)
        self._motion = motion
        self._layout = layout
        self._noise_rng = noise_rng
        self._radii = np.asarray(layout.radii, dtype=np.float64)
        self._obstacle_pos = motion.positions
        self._world = World(cfg.robot.radius, self._radii, layout.bounds, layout.static_circles)
        self._world.place_robot(layout.start, layout.start_heading)
        self._world.place_obstacles(self._obstacle_pos)
        self._state = GBMState(
            x=float(layout.start[0]), y=float(layout.start[1]), heading=layout.start_heading
        )
        self._controller = WheelController(cfg.robot)
        max_obstacle_speed = motion.max_speed if motion.n else 0.0
        min_radius = float(self._radii.min()) if self._radii.size else math.inf
        if layout.static_circles.size:
            min_radius = min(min_radius, float(layout.static_circles[:, 2].min()))
        self._substeps = cfg.physics_substeps or substeps_for(
            cfg.dt,
            cfg.robot.max_speed + max_obstacle_speed,
            cfg.robot.radius + (min_radius if math.isfinite(min_radius) else cfg.robot.radius),
        )
        self._waypoints = (
            np.asarray(layout.waypoints, float).reshape(-1, 2)
            if layout.waypoints is not None
            else layout.goal.reshape(1, 2).astype(float)
        )
        self._waypoint_index = 0
        self._waypoint = tuple(self._waypoints[0].tolist())
        self._all_ids = np.arange(self._radii.size)
        self._time = 0.0
        self._steps = 0
        self._slot_of: dict[int, int] = {}
        self._last_velocity_cmd = (0.0, 0.0)
        self._prev_goal_dist = self._goal_distance()
        self._trail = [(float(layout.start[0]), float(layout.start[1]))]
        self._robot_velocity = (0.0, 0.0)  # world frame [m/s], as of the last step
        self._yaw_rate = 0.0  # [rad/s]
        self._waypoint_switched = False
        if self._world.overlapping():
            raise RuntimeError(
                f"{type(self).__name__} generated a start overlapping {self._world.overlapping()}"
            )
        obs = self._observe()
        info = {
            "is_success": False,
            "clearance": self._clearance(),
            "time": 0.0,
            "rewards": dict.fromkeys(self.config.reward_weights.__dataclass_fields__, 0.0),
        }
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one control period ``dt``."""
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        cfg = self.config
        # --- act
        velocity_cmd = self._apply_action(action)
        # --- move
        world = self._world
        heading = world.robot.angle
        state = self._state
        state.heading = heading
        vx_b, vy_b, w = state.twist(cfg.robot)
        c, s = math.cos(heading), math.sin(heading)
        robot_velocity = (c * vx_b - s * vy_b, s * vx_b + c * vy_b)
        before = self._obstacle_pos
        self._motion.step(cfg.dt)
        after = self._motion.positions
        contacts = world.step(cfg.dt, self._substeps, robot_velocity, w, before, after)
        self._obstacle_pos = after
        self._time += cfg.dt
        self._steps += 1
        x, y, heading = world.robot_pose
        state.x, state.y, state.heading = x, y, heading
        self._robot_velocity = robot_velocity
        self._yaw_rate = w
        self._trail.append((x, y))
        # --- observe
        reached = self._goal_distance() <= cfg.goal_tolerance and self._at_final_waypoint()
        self._advance_waypoint()
        obs = self._observe()
        # --- reward
        goal_dist = self._goal_distance()
        progress = self._prev_goal_dist - goal_dist if not self._waypoint_switched else 0.0
        self._prev_goal_dist = goal_dist
        collided = bool(contacts)
        last = self._last_velocity_cmd
        smooth = math.hypot(velocity_cmd[0] - last[0], velocity_cmd[1] - last[1])
        self._last_velocity_cmd = velocity_cmd
        terms = {
            "progress": float(progress),
            "goal": float(reached and not collided),
            "collision": float(collided),
            "time": cfg.dt,
            "smoothness": smooth,
        }
        weights = cfg.reward_weights
        reward = sum(getattr(weights, name) * value for name, value in terms.items())
        # --- terminated
        terminated = collided or reached
        # --- info
        success = reached and not collided
        info: dict[str, Any] = {
            "rewards": terms,
            "is_success": success,
            "clearance": self._clearance(),
            "time": self._time,
        }
        if terminated:  # a timeout is named by the EpisodeOutcome wrapper, after TimeLimit
            info["outcome"] = "collision" if collided else "success"
            info["collision_with"] = contacts[0] if collided else ""
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), False, info

    # ------------------------------------------------------------------ pieces of step

    def _apply_action(self, action: np.ndarray) -> np.ndarray:
        """Validate and clip ``action``, drive the wheel controller; return the world
        velocity command [m/s] (for the smoothness term)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        a = a.tolist()
        if not all(map(math.isfinite, a)):
            raise ValueError(f"action must be finite (no NaN or inf), got {a}")
        a = [-1.0 if x < -1.0 else (1.0 if x > 1.0 else x) for x in a]
        cfg = self.config
        vmax = cfg.robot.max_speed
        state = self._state
        if cfg.action_mode == "wheels":
            half_pi = 0.5 * math.pi
            self._controller.step_wheels(
                state,
                a[0] * half_pi,
                a[1] * half_pi,
                a[2] * cfg.robot.max_wheel_speed,
                a[3] * cfg.robot.max_wheel_speed,
                cfg.dt,
            )
            return state.world_velocity(cfg.robot)
        vx, vy = a[0] * vmax, a[1] * vmax
        speed = math.hypot(vx, vy)
        if speed > vmax:
            vx, vy = vx * vmax / speed, vy * vmax / speed
        yaw_rate = a[2] * cfg.max_yaw_rate if cfg.action_mode == "twist" else 0.0
        self._controller.step_world(state, (vx, vy), yaw_rate, cfg.dt)
        return (vx, vy)

    def _goal_distance(self) -> float:
        wx, wy = self._waypoint
        return math.hypot(self._state.x - wx, self._state.y - wy)

    def _at_final_waypoint(self) -> bool:
        return self._waypoint_index == len(self._waypoints) - 1

    def _advance_waypoint(self) -> None:
        self._waypoint_switched = False
        while not self._at_final_waypoint() and self._goal_distance() <= max(
            self.config.goal_tolerance, self.config.robot.radius
        ):
            self._waypoint_index += 1
            self._waypoint = tuple(self._waypoints[self._waypoint_index].tolist())
            self._waypoint_switched = True

    def _observe(self) -> dict[str, np.ndarray]:
        cfg = self.config
        k = cfg.max_obstacles
        st = self._state
        v = self._robot_velocity
        robot = np.array(
            (
                st.x,
                st.y,
                v[0],
                v[1],
                math.remainder(st.heading, math.tau),
                self._yaw_rate,
                st.steer_front,
                st.steer_rear,
                st.speed_front,
                st.speed_rear,
            ),
            dtype=np.float32,
        )
        table = np.zeros((k, 5), dtype=np.float32)
        mask = np.zeros(k, dtype=np.int8)
        ids = np.full(k, -1, dtype=np.int32)
        h = self._radii.size
        if h:
            pos = self._obstacle_pos
            vel = self._motion.velocities
            if cfg.position_noise > 0.0:
                pos = pos + self._noise_rng.normal(0.0, cfg.position_noise, pos.shape)
            if cfg.velocity_noise > 0.0:
                vel = vel + self._noise_rng.normal(0.0, cfg.velocity_noise, vel.shape)
            if h <= k and math.isinf(cfg.sensor_range):
                # every obstacle always seen: obstacle i sits in slot i
                table[:h, 0:2] = pos
                table[:h, 2:4] = vel
                table[:h, 4] = self._radii
                mask[:h] = 1
                ids[:h] = self._all_ids
            else:
                visible, slots = self._assign_slots()
                table[slots, 0:2] = pos[visible]
                table[slots, 2:4] = vel[visible]
                table[slots, 4] = self._radii[visible]
                mask[slots] = 1
                ids[slots] = visible
        return {
            "robot": robot,
            "goal": np.array(self._waypoint, dtype=np.float32),
            "obstacles": table.reshape(-1),
            "obstacle_mask": mask,
            "obstacle_id": ids,
        }

    def _assign_slots(self) -> tuple[np.ndarray, np.ndarray]:
        """Which obstacles are seen (ids = layout indices) and the slot of each.

        An obstacle keeps its slot while it stays among the K nearest in range; a newly
        seen one takes the lowest free slot, nearest first.
        """
        cfg = self.config
        k = cfg.max_obstacles
        d = np.hypot(
            self._obstacle_pos[:, 0] - self._state.x, self._obstacle_pos[:, 1] - self._state.y
        )
        in_range = np.flatnonzero(d <= cfg.sensor_range)
        seen = in_range[np.argsort(d[in_range], kind="stable")][:k]
        seen_set = set(seen.tolist())
        slot_of = {i: s for i, s in self._slot_of.items() if i in seen_set}
        free = sorted(set(range(k)) - set(slot_of.values()))
        for i in seen.tolist():
            if i not in slot_of:
                slot_of[i] = free.pop(0)
        self._slot_of = slot_of
        visible = np.array(sorted(slot_of), dtype=np.int64)
        slots = np.array([slot_of[i] for i in visible.tolist()], dtype=np.int64)
        return visible, slots

    def _clearance(self) -> float:
        """True surface distance from the robot to the nearest obstacle or wall [m]."""
        st = self._state
        r = self.config.robot.radius
        (x0, y0), (x1, y1) = self._layout.bounds
        best = min(st.x - x0, x1 - st.x, st.y - y0, y1 - st.y) - r
        if self._radii.size:
            rel = self._obstacle_pos - (st.x, st.y)
            d = np.sqrt(np.einsum("ij,ij->i", rel, rel)) - self._radii
            best = min(best, float(d.min()) - r)
        sc = self._layout.static_circles
        if sc.size:
            d = np.hypot(sc[:, 0] - st.x, sc[:, 1] - st.y) - sc[:, 2]
            best = min(best, float(d.min()) - r)
        return float(best)

    def _check_layout(self, layout: Layout) -> None:
        radii = np.asarray(layout.radii, dtype=np.float64)
        if radii.shape != (layout.n_obstacles,):
            raise ValueError(
                f"layout radii must have shape ({layout.n_obstacles},) (one per obstacle), "
                f"got {radii.shape}"
            )
        if radii.size and not np.all(radii > 0.0):
            raise ValueError(f"obstacle radii must be in (0, inf), got {radii.tolist()}")

    # ------------------------------------------------------------------ ground truth

    def world_state(self) -> dict[str, Any]:
        """Ground truth for logging and drawing (never for policies), in SI units."""
        if self._layout is None:
            raise RuntimeError("call reset() before world_state()")
        st = self._state
        return {
            "time": self._time,
            "robot_position": np.array((st.x, st.y)),
            "robot_velocity": np.array(self._robot_velocity),
            "robot_heading": float(math.remainder(st.heading, math.tau)),
            "robot_radius": self.config.robot.radius,
            "steer": np.array((st.steer_front, st.steer_rear)),
            "wheel_speed": np.array((st.speed_front, st.speed_rear)),
            "obstacle_positions": self._obstacle_pos.copy(),
            "obstacle_velocities": self._motion.velocities.copy(),
            "obstacle_radii": self._radii.copy(),
            "obstacle_ids": np.arange(self._radii.size),
            "static_circles": self._layout.static_circles.copy(),
            "goal": np.asarray(self._layout.goal, float).copy(),
            "waypoint": self._waypoints[self._waypoint_index].copy(),
            "start": np.asarray(self._layout.start, float).copy(),
            "walls": self._world.walls(),
            "bounds": self._layout.bounds,
        }

    # ------------------------------------------------------------------ rendering

    def render(self) -> np.ndarray | None:
        """Draw the scene: ``rgb_array`` returns an (H, W, 3) uint8 image."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make")
            return None
        if self._layout is None:
            raise RuntimeError("call reset() before render()")
        from envs.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.config, self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self.world_state(), self.config.robot, self._trail)

    def close(self) -> None:
        """Release the display."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
