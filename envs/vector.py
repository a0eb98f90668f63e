"""The native vector env: N copies of a vo-gym scenario stepped as one batch.

:class:`VoGymVectorEnv` is a :class:`gymnasium.vector.VectorEnv` whose copies are the
episodes of N single envs of one scenario (each drawn by that env's own ``reset``, so
the layouts, motions, worlds and sensors are the single env's objects). Its step does
the per-copy Python work of :meth:`envs.base.VoGymEnv.step` once for the whole batch,
in numpy: action decoding, the wheel controller (:class:`vo_gym.gbm.BatchWheelController`),
the robot's twist, the closed-form obstacle motions (constant velocity, S-curves),
observation packing, rewards, termination, truncation and the info. What needs contacts
is pymunk's: each copy keeps its own :class:`envs.world.World` (one space per copy).

**The same episodes.** With the same seeds and actions, every copy's observations,
rewards, terminations, truncations and infos are those of ``gymnasium.make(id)`` (with
its ``TimeLimit``), bit for bit: the batch repeats the single env's IEEE operations in its
order, takes the transcendental functions from ``math`` as it does, and hands the physics
the same floats.

It is the registered vector entry point of the ids of :data:`VECTOR_IDS`::

    import gymnasium as gym
    import vo_gym

    envs = gym.make_vec("vo_gym/Crossing-v1", num_envs=64,
                        vectorization_mode="vector_entry_point")

(the other ids have none, and gymnasium says so for them). :func:`make_vector_env`
builds it by id, and :class:`VoGymVectorEnv` from a scenario class::

    from envs.vector import VoGymVectorEnv
    from envs.scenarios.crossing import CrossingEnv

    envs = VoGymVectorEnv(CrossingEnv, num_envs=64, max_episode_steps=400)

Autoreset: ``autoreset_mode`` is ``"next-step"`` (the default, as in
:class:`gymnasium.vector.SyncVectorEnv`), ``"same-step"`` (``info["final_obs"]`` and
``info["final_info"]``) or ``"disabled"`` (reset ended copies with
``reset(options={"reset_mask": mask})``). Units are the single env's (metres, seconds,
radians).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

import vo_gym
from envs.base import _OBS_BOUND, VoGymEnv
from envs.episode import step_time
from envs.motion.kinematic import ConstantVelocity
from envs.motion.scurve import SCurve
from envs.world import WorldBatch
from vo_gym.gbm import BatchWheelController, CachedMath, batch_world_twist, math_each
from vo_gym.interface import ACTION_SIZES

__all__ = [
    "VECTOR_IDS",
    "CopyView",
    "CrossingVectorEnv",
    "HighwayRampVectorEnv",
    "IrregularVectorEnv",
    "SCurveVectorEnv",
    "VoGymVectorEnv",
    "make_vector_env",
]


VECTOR_IDS: dict[str, str] = {env_id: vo_gym.ENV_IDS[env_id][0] for env_id in vo_gym.VECTOR_IDS}
"""The ids with a native vector env, and their single env's class (its entry point)."""

_AUTORESET_MODES = {
    **{mode.value: mode for mode in AutoresetMode},
    "next-step": AutoresetMode.NEXT_STEP,
    "same-step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}
_TERMS = ("progress", "goal", "collision", "time", "smoothness")
_F32_HIGH = np.float32(_OBS_BOUND)
_F32_LOW = np.float32(-_OBS_BOUND)


def _remainder(x: float, divisor: float) -> float:
    """``math.remainder(x, divisor)``."""
    return math.remainder(x, divisor)


def _has_base_step(cls: type[VoGymEnv]) -> bool:
    """Whether ``cls`` runs :class:`VoGymEnv`'s own step pieces (what the batch repeats)."""
    pieces = (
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
    return all(getattr(cls, name) is getattr(VoGymEnv, name) for name in pieces)


class VoGymVectorEnv(VectorEnv):
    """``num_envs`` copies of a vo-gym scenario, stepped as one batch.

    Args:
        env_class: the single env's class, a :class:`envs.base.VoGymEnv` subclass that
            keeps the base class's step (SCurve, Crossing, Irregular, HighwayRamp).
        num_envs: number of copies N, in [1, 100000].
        max_episode_steps: steps after which a copy's episode is truncated (the
            registered ``TimeLimit``); None for no limit.
        autoreset_mode: "next-step", "same-step" or "disabled" (or an
            :class:`gymnasium.vector.AutoresetMode`).
        render_mode: only None (the vector env does not render; render a single env).
        **overrides: fields of the scenario's config, as ``gymnasium.make`` takes them.

    Raises:
        ValueError: a bad argument, named in the message.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012  (gymnasium reads env.metadata)
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        env_class: type[VoGymEnv],
        num_envs: int,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if not (isinstance(env_class, type) and issubclass(env_class, VoGymEnv)):
            raise ValueError(f"env_class must be a VoGymEnv subclass, got {env_class!r}")
        if not _has_base_step(env_class):
            raise ValueError(
                f"{env_class.__name__} changes VoGymEnv's step; the native vector env "
                "repeats the base step only (use gymnasium.vector.SyncVectorEnv)"
            )
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs must be an int in [1, 100000], got {num_envs!r}")
        if not 1 <= int(num_envs) <= 100_000:
            raise ValueError(f"num_envs must be in [1, 100000], got {num_envs}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be None or an int >= 1, got {max_episode_steps!r}"
            )
        if isinstance(autoreset_mode, str):
            if autoreset_mode not in _AUTORESET_MODES:
                raise ValueError(
                    f"autoreset_mode must be one of {sorted(_AUTORESET_MODES)}, "
                    f"got {autoreset_mode!r}"
                )
            autoreset_mode = _AUTORESET_MODES[autoreset_mode]
        elif not isinstance(autoreset_mode, AutoresetMode):
            raise ValueError(
                f"autoreset_mode must be one of {sorted(_AUTORESET_MODES)}, got {autoreset_mode!r}"
            )
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None for the native vector env, got {render_mode!r}; "
                "render a single env (gymnasium.make) instead"
            )
        n = int(num_envs)
        self.num_envs = n
        self.render_mode = None
        self.autoreset_mode = autoreset_mode
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.envs: list[VoGymEnv] = [env_class(**overrides) for _ in range(n)]
        first = self.envs[0]
        self.config = first.config
        self.metadata = {
            **type(self).metadata,
            "autoreset_mode": autoreset_mode,
            "render_fps": first.metadata["render_fps"],
        }
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        cfg = first.config
        self._dt = cfg.dt
        self._robot = cfg.robot
        self._mode = cfg.action_mode
        self._n_act = ACTION_SIZES[cfg.action_mode]
        self._max_speed = first.control_spec.max_speed
        self._max_yaw_rate = cfg.max_yaw_rate
        self._controller = BatchWheelController(cfg.robot)
        self._k = cfg.max_obstacles
        self._obs_keys = tuple(self.single_observation_space.spaces)
        self._obs = {
            key: np.zeros((n, *space.shape), dtype=space.dtype)
            for key, space in self.single_observation_space.spaces.items()
        }
        # per copy: the episode's state, in arrays
        self._x = np.zeros(n)
        self._y = np.zeros(n)
        self._heading = np.zeros(n)
        self._wheels = np.zeros((4, n))  # steer front, speed front, steer rear, speed rear
        self._velocity = np.zeros((2, n))
        self._yaw_rate = np.zeros(n)
        self._last_cmd = np.zeros((2, n))
        self._prev_distance = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._clock = np.zeros(1)  # step_time(k, dt) for k = 0, 1, ... (grown on demand)
        self._waypoint = np.zeros((2, n))
        self._waypoints: list[np.ndarray] = [np.zeros((1, 2))] * n
        self._waypoint_index = np.zeros(n, dtype=np.int64)
        self._final = np.ones(n, dtype=bool)  # the current waypoint is the goal
        self._tolerance = np.zeros(n)
        self._weights = np.zeros((len(_TERMS), n))
        self._walls = np.zeros((4, n))  # x0, x1, y0, y1 [m]
        self._circles = np.zeros((0, 3, n))  # static circles, padded with far ones
        self._h = np.zeros(n, dtype=np.int64)  # obstacles per copy
        self._cap = 0  # obstacle rows held per copy (the largest h so far)
        self._pos = np.zeros((n, 0, 2))
        self._vel = np.zeros((n, 0, 2))
        self._radii = np.zeros((n, 0))
        self._kind = np.zeros(n, dtype=np.int8)  # 0 other motion, 1 constant v, 2 s-curve
        self._start4 = np.zeros((n, 0, 4))  # closed-form motion tables, per kind
        self._drift4 = np.zeros((n, 0, 4))
        self._omega4 = np.zeros((n, 0, 4))
        self._shift4 = np.zeros((n, 0, 4))
        self._gain4 = np.zeros((n, 0, 4))
        self._terminations = np.zeros(n, dtype=bool)
        self._truncations = np.zeros(n, dtype=bool)
        self._autoreset_envs = np.zeros(n, dtype=bool)
        self._started = False
        self._zeros = np.zeros(n)
        self._dt_column = np.full(n, cfg.dt)
        self._fast = np.zeros(n, dtype=bool)  # the sensor packs every obstacle, noise-free
        self._padding = np.zeros((n, 0))  # +inf on the obstacle rows past a copy's own
        self._worlds = WorldBatch(n)  # the copies' pymunk worlds, one space each
        self._robot_columns = np.zeros((10, n))  # obs["robot"] before its float32 rounding
        self._every = np.arange(n)
        # math functions of what changes seldom (the heading, the steering angles),
        # recomputed where it changed
        self._cos, self._sin = CachedMath(math.cos), CachedMath(math.sin)
        self._cos_steer, self._sin_steer = CachedMath(math.cos), CachedMath(math.sin)
        self._wrapped = CachedMath(functools.partial(_remainder, divisor=math.tau))

    # ------------------------------------------------------------------ gymnasium API

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every copy (or those of ``options["reset_mask"]``).

        ``seed``: None, an int (copy i gets ``seed + i``) or one seed per copy. The
        other ``options`` go to every reset copy's single-env ``reset``.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed as a list must hold num_envs = {n} seeds, got {len(seeds)}")
        options = dict(options) if options is not None else None
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(
                    f"options['reset_mask'] must be a bool numpy array of shape ({n},), "
                    f"got {mask!r:.80}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] must hold at least one True value")
        self._terminations[mask] = False
        self._truncations[mask] = False
        self._autoreset_envs[mask] = False
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            info = self._reset_copy(i, seeds[i], options)
            self._add_info(infos, info, i)
        self._started = True
        return self._observation(), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every copy by one control period ``dt`` (see the module docstring)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        mode = self.autoreset_mode
        resetting = self._autoreset_envs.copy() if mode == AutoresetMode.NEXT_STEP else None
        if mode == AutoresetMode.DISABLED and self._autoreset_envs.any():
            i = int(np.flatnonzero(self._autoreset_envs)[0])
            raise RuntimeError(
                f"copy {i} has ended; with autoreset_mode 'disabled' reset it with "
                "reset(options={'reset_mask': mask}) before stepping"
            )
        if resetting is None or not resetting.any():
            active = self._every  # np.arange(n)
        else:
            active = np.flatnonzero(~resetting)
        a = self._actions(actions, active)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        if active.size:
            self._step_active(active, a, rewards, terminated, truncated, infos)
        if resetting is not None and resetting.any():
            for i in np.flatnonzero(resetting).tolist():
                self._add_info(infos, self._reset_copy(i, None, None), i)
        obs = self._observation()
        if mode == AutoresetMode.SAME_STEP:
            ended = np.flatnonzero(terminated | truncated)
            if ended.size:
                final_obs = np.full(n, None, dtype=object)
                for i in ended.tolist():
                    final_obs[i] = {key: value[i] for key, value in obs.items()}
                final_info = _take(infos, ended, n)
                for i in ended.tolist():
                    self._add_info(infos, self._reset_copy(i, None, None), i)
                for key in ("outcome", "collision_with"):  # only the ended copies had them
                    infos.pop(key, None)
                    infos.pop(f"_{key}", None)
                infos["final_obs"] = final_obs
                infos["_final_obs"] = np.isin(np.arange(n), ended)
                infos["final_info"] = final_info
                infos["_final_info"] = infos["_final_obs"].copy()
                obs = self._observation()
        self._terminations = terminated
        self._truncations = truncated
        self._autoreset_envs = terminated | truncated
        return obs, rewards, terminated.copy(), truncated.copy(), infos

    def world_state(self, i: int) -> dict[str, Any]:
        """Copy ``i``'s ground truth, :meth:`envs.base.VoGymEnv.world_state`'s dict and
        floats (for logging and evaluation, never for policies), in SI units."""
        if not self._started:
            raise RuntimeError("call reset() before world_state()")
        i = int(i)
        ep = self.envs[i]._episode
        h = int(self._h[i])
        return {
            "time": step_time(int(self._steps[i]), self._dt),
            "robot_position": np.array((self._x[i], self._y[i])),
            "robot_velocity": self._velocity[:, i].copy(),
            "robot_heading": float(math.remainder(float(self._heading[i]), math.tau)),
            "robot_radius": self.config.robot.radius,
            "steer": self._wheels[0::2, i].copy(),
            "wheel_speed": self._wheels[1::2, i].copy(),
            "obstacle_positions": self._pos[i, :h].copy(),
            "obstacle_velocities": self._vel[i, :h].copy(),
            "obstacle_radii": ep.radii.copy(),
            "obstacle_ids": np.arange(ep.radii.size),
            "static_circles": ep.layout.static_circles.copy(),
            "goal": np.asarray(ep.layout.goal, float).copy(),
            "waypoint": self._waypoints[i][int(self._waypoint_index[i])].copy(),
            "start": np.asarray(ep.layout.start, float).copy(),
            "walls": ep.world.walls(),
            "bounds": ep.layout.bounds,
        }

    def copy_view(self, i: int) -> CopyView:
        """Copy ``i`` as the single env that evaluation code reads (``world_state``,
        ``dt``, ``control_spec``, ``spec``); it neither steps nor resets."""
        return CopyView(self, int(i))

    def close_extras(self, **kwargs: Any) -> None:
        """Close the single envs."""
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ reset of one copy

    def _reset_copy(
        self, i: int, seed: int | None, options: dict[str, Any] | None
    ) -> dict[str, Any]:
        """Reset copy ``i`` with its single env's ``reset``; load the episode's state."""
        env = self.envs[i]
        obs, info = env.reset(seed=seed, options=None if options is None else dict(options))
        ep = env._episode
        cfg = env.config
        for key in self._obs_keys:
            self._obs[key][i] = obs[key]
        robot = ep.robot
        self._x[i], self._y[i], self._heading[i] = robot.x, robot.y, robot.heading
        self._wheels[:, i] = (
            robot.steer_front,
            robot.speed_front,
            robot.steer_rear,
            robot.speed_rear,
        )
        self._velocity[:, i] = ep.robot_velocity
        self._yaw_rate[i] = ep.yaw_rate
        self._last_cmd[:, i] = ep.last_velocity_cmd
        self._prev_distance[i] = ep.prev_goal_distance
        self._steps[i] = 0
        self._waypoints[i] = ep.waypoints
        self._waypoint_index[i] = ep.waypoint_index
        self._waypoint[:, i] = ep.waypoint
        self._final[i] = ep.at_final_waypoint()
        self._tolerance[i] = cfg.goal_tolerance
        self._weights[:, i] = [getattr(cfg.reward_weights, name) for name in _TERMS]
        (x0, y0), (x1, y1) = ep.layout.bounds
        self._walls[:, i] = (x0, x1, y0, y1)
        circles = ep.layout.static_circles
        if circles.shape[0] > self._circles.shape[0]:
            grown = np.zeros((circles.shape[0], 3, self.num_envs))
            grown[:, 0, :] = math.inf  # a padded circle is infinitely far
            grown[: self._circles.shape[0]] = self._circles
            self._circles = grown
        self._circles[:, :, i] = 0.0
        self._circles[:, 0, i] = math.inf
        self._circles[: circles.shape[0], :, i] = circles
        h = ep.radii.size
        if h > self._cap:
            self._grow(h)
        self._h[i] = h
        self._radii[i] = 0.0
        self._radii[i, :h] = ep.radii
        self._pos[i] = 0.0
        self._vel[i] = 0.0
        self._pos[i, :h] = ep.obstacle_positions
        self._vel[i, :h] = ep.motion.velocities
        self._load_motion(i, ep.motion, h)
        sensor = ep.sensor
        self._fast[i] = sensor._all_seen and not sensor._noise
        self._padding[i] = math.inf
        self._padding[i, :h] = 0.0
        self._worlds.bind(i, ep.world, ep.substeps)
        return info

    def _grow(self, h: int) -> None:
        """Hold ``h`` obstacle rows per copy (padded rows are zeros, radius 0)."""
        n, old = self.num_envs, self._cap

        def grown(arr: np.ndarray) -> np.ndarray:
            out = np.zeros((n, h, *arr.shape[2:]), dtype=arr.dtype)
            out[:, :old] = arr
            return out

        self._pos, self._vel, self._radii = grown(self._pos), grown(self._vel), grown(self._radii)
        padding = np.full((n, h), math.inf)
        padding[:, :old] = self._padding
        self._padding = padding
        self._start4, self._drift4 = grown(self._start4), grown(self._drift4)
        self._omega4, self._shift4 = grown(self._omega4), grown(self._shift4)
        self._gain4 = grown(self._gain4)
        self._cap = h

    def _load_motion(self, i: int, motion: object, h: int) -> None:
        """Copy ``i``'s closed-form motion tables into the batch (else step its model)."""
        for table in (self._start4, self._drift4, self._omega4, self._shift4, self._gain4):
            table[i] = 0.0
        if type(motion) is ConstantVelocity:
            self._kind[i] = 1
            self._start4[i, :h, :2] = motion._start
            self._drift4[i, :h, :2] = motion._v
        elif type(motion) is SCurve:
            self._kind[i] = 2
            self._start4[i, :h] = motion._base4
            self._drift4[i, :h] = motion._drift4
            self._omega4[i, :h] = motion._omega4
            self._shift4[i, :h] = motion._shift4
            self._gain4[i, :h] = motion._gain4
        else:
            self._kind[i] = 0

    # ------------------------------------------------------------------ the batched step

    def _actions(self, actions: Any, active: np.ndarray) -> np.ndarray:
        """The actions as a (N, A) float64 array, finite in the active rows.

        Raises:
            ValueError: another shape, non-numeric entries, or NaN/inf in an active row.
        """
        n = self.num_envs
        if type(actions) is np.ndarray and actions.dtype.kind == "f":
            raw = actions
        else:
            try:
                raw = np.asarray(actions)
            except ValueError:  # a ragged nesting
                raw = np.asarray(None)
            if raw.dtype.kind not in "iuf":
                raise ValueError(
                    "actions must be an array of real numbers (not strings, bools, or numbers "
                    f"beyond the float range), got {raw.dtype}"
                )
        if raw.shape != (n, self._n_act):
            raise ValueError(f"actions must have shape ({n}, {self._n_act}), got {raw.shape}")
        a = raw.astype(np.float64)  # exact: every float32 is a float64
        finite = np.isfinite(a)
        if not finite.all():
            bad = ~finite[active].all(axis=1)
            if bad.any():
                i = int(active[np.flatnonzero(bad)[0]])
                raise ValueError(
                    f"actions[{i}] must be finite (no NaN or inf), got {a[i].tolist()}"
                )
        return a

    def _step_active(
        self,
        idx: np.ndarray,
        a: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: dict[str, Any],
    ) -> None:
        """One step of the copies ``idx`` (VoGymEnv.step's pieces, batched).

        The arithmetic runs on every copy's row (fewer numpy calls than picking rows);
        the rows of the other copies (about to be reset) are overwritten by their reset,
        and only the copies ``idx`` touch their physics, motion models and sensors.
        """
        n = self.num_envs
        dt = self._dt
        every = idx.size == n
        active = np.zeros(n, dtype=bool)
        active[idx] = True
        if not every:
            a = a.copy()
            a[~active] = 0.0  # the rows of the copies being reset (their actions are ignored)
        a = a.T
        a = np.minimum(np.maximum(a, -1.0), 1.0)  # unit_to_velocity's clip (finite actions)
        heading = self._heading
        cos_h, sin_h = self._cos(heading), self._sin(heading)  # math's, where it changed
        wheels = self._wheels
        # --- apply action (VoGymEnv._apply_action)
        if self._mode == "wheels":
            half_pi = 0.5 * math.pi
            vmax = self._robot.max_wheel_speed
            targets = np.stack((a[0] * half_pi, a[1] * half_pi, a[2] * vmax, a[3] * vmax))
            self._controller.step_wheels(wheels, targets, dt)
        else:
            ms = self._max_speed
            vx, vy = a[0] * ms, a[1] * ms
            speed = math_each(math.hypot, vx, vy)
            over = np.flatnonzero(speed > ms)
            if over.size:
                vx[over] = vx[over] * ms / speed[over]
                vy[over] = vy[over] * ms / speed[over]
            yaw = a[2] * self._max_yaw_rate if self._mode == "twist" else self._zeros
            self._controller.step_world(cos_h, sin_h, wheels, (vx, vy), yaw, dt)
        # --- move (VoGymEnv._move)
        steer = wheels[0::2]
        trig = (self._sin_steer(steer), self._cos_steer(steer))
        wx, wy, w = batch_world_twist(self._robot, cos_h, sin_h, *wheels, steer_sin_cos=trig)
        if self._mode == "wheels":
            vx, vy = wx, wy  # the command is the velocity the wheels give
        before = self._pos.copy()
        after, velocities = self._move_obstacles(idx, dt)
        pose = (self._x, self._y, self._heading)
        contacts = self._worlds.step(idx.tolist(), dt, (wx, wy), w, before, after, pose)
        self._velocity[0] = wx
        self._velocity[1] = wy
        self._yaw_rate[...] = w
        self._steps += 1
        x, y = self._x, self._y
        # --- route (VoGymEnv._update_route)
        final = self._final.copy()
        switched = None
        if not final.all():
            switched = np.zeros(n, dtype=bool)
            for i in np.flatnonzero(~final & active).tolist():
                switched[i] = self._advance_waypoint(i)
        distance = math_each(math.hypot, x - self._waypoint[0], y - self._waypoint[1])
        reached = final & (distance <= self._tolerance)
        # --- observe (VoGymEnv._observe)
        self._write_observation(idx, active, velocities)
        # --- reward terms (VoGymEnv._reward_terms)
        progress = self._prev_distance - distance
        if switched is not None:
            progress = np.where(switched, 0.0, progress)
        self._prev_distance = distance
        last = self._last_cmd
        smoothness = math_each(math.hypot, vx - last[0], vy - last[1])
        last[0] = vx
        last[1] = vy
        collided = np.zeros(n, dtype=bool)
        for i, _ in contacts:
            collided[i] = True
        reached &= active
        goal = (reached & ~collided).astype(np.float64)
        collision = collided.astype(np.float64)
        terms = (progress, goal, collision, self._dt_column, smoothness)
        reward = self._zeros
        for weight, term in zip(self._weights, terms, strict=True):
            reward = reward + weight * term
        done = collided | reached
        if every:
            rewards[...] = reward
            terminated[...] = done
        else:
            rewards[idx] = reward[idx]
            terminated[idx] = done[idx]
        if self.max_episode_steps is not None:
            truncated[...] = active & (self._steps >= self.max_episode_steps)
        # --- info (VoGymEnv._info; a truncation names no outcome, as with gymnasium.make)
        rewards_info: dict[str, Any] = {}
        for name, term in zip(_TERMS, terms, strict=True):
            rewards_info[name] = term.copy()
            rewards_info[f"_{name}"] = active.copy()
        infos["rewards"], infos["_rewards"] = rewards_info, active.copy()
        infos["is_success"], infos["_is_success"] = reached & ~collided, active.copy()
        infos["clearance"], infos["_clearance"] = self._clearance(), active.copy()
        infos["time"], infos["_time"] = self._reported_time(), active.copy()
        ended = np.flatnonzero(terminated)
        if ended.size:
            outcome = np.full(n, None, dtype=object)
            hit = np.full(n, None, dtype=object)
            first = dict(contacts)
            for i in ended.tolist():
                outcome[i] = "collision" if collided[i] else "success"
                hit[i] = first[i][0] if collided[i] else ""
            infos["outcome"], infos["_outcome"] = outcome, terminated.copy()
            infos["collision_with"], infos["_collision_with"] = hit, terminated.copy()

    def _move_obstacles(self, idx: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance the obstacles of every copy by ``dt`` (the closed forms on all rows, the
        other motion models of the copies ``idx`` only); return the new positions and
        velocities (N, cap, 2) [m, m/s], the stored arrays."""
        pos, vel = self._pos, self._vel
        if self._cap == 0:
            return pos, vel
        kind = self._kind
        # the time after the step being taken (MotionModel._advance_clock: 0.0 + k * dt)
        t = (self._steps + 1) * dt
        cv = kind == 1
        if cv.all():  # every copy's obstacles at constant velocity: no row picking
            np.multiply(self._drift4[:, :, :2], t[:, None, None], out=pos)
            pos += self._start4[:, :, :2]
            vel[...] = self._drift4[:, :, :2]
            return pos, vel
        if cv.any():
            p = self._drift4[:, :, :2] * t[:, None, None]
            p += self._start4[:, :, :2]
            pos[cv] = p[cv]
            vel[cv] = self._drift4[cv, :, :2]
        sc = kind == 2
        if sc.any():
            tt = t[:, None, None]
            state = self._drift4 * tt
            state += self._start4
            sway = self._omega4 * tt
            sway += self._shift4
            np.sin(sway, out=sway)
            sway *= self._gain4
            state += sway
            pos[sc] = state[sc, :, :2]
            vel[sc] = state[sc, :, 2:]
        others = kind == 0
        if others.any():
            for i in np.intersect1d(np.flatnonzero(others), idx).tolist():
                h = int(self._h[i])
                if h:
                    motion = self.envs[i]._episode.motion
                    motion.step(dt)
                    pos[i, :h] = motion.positions
                    vel[i, :h] = motion.velocities
        return pos, vel

    def _advance_waypoint(self, i: int) -> bool:
        """Move copy ``i`` past its waypoints (but the goal) within reach; whether it did
        (EpisodeState.advance_waypoint, with the reach of VoGymEnv._update_route)."""
        cfg = self.envs[i].config
        reach = max(cfg.goal_tolerance, cfg.robot.radius)
        points = self._waypoints[i]
        last = len(points) - 1
        k = int(self._waypoint_index[i])
        x, y = float(self._x[i]), float(self._y[i])
        wx, wy = (float(v) for v in self._waypoint[:, i])
        switched = False
        while k != last and math.hypot(x - wx, y - wy) <= reach:
            k += 1
            wx, wy = points[k].tolist()
            switched = True
        self._waypoint_index[i] = k
        self._waypoint[:, i] = (wx, wy)
        self._final[i] = k == last
        return switched

    def _write_observation(
        self, idx: np.ndarray, active: np.ndarray, velocities: np.ndarray
    ) -> None:
        """Write the copies' observations into the batch (Sensor.observe): every row at
        once where the sensor packs every obstacle in its slot, noise-free; the others
        (of the copies ``idx``) through their own sensors."""
        obs = self._obs
        columns = self._robot_columns  # (10, N): the rows of envs.sensing.robot_row
        columns[0], columns[1] = self._x, self._y
        columns[2:4] = self._velocity
        columns[4] = self._wrapped(self._heading)  # math.remainder(heading, tau)
        columns[5] = self._yaw_rate
        columns[6:8] = self._wheels[0::2]
        columns[8:10] = self._wheels[1::2]
        robot = obs["robot"]
        robot[...] = columns.T  # float32, rounded as astype rounds
        np.minimum(robot, _F32_HIGH, out=robot)
        np.maximum(robot, _F32_LOW, out=robot)
        obs["goal"][...] = self._waypoint.T
        cap, k = self._cap, self._k
        if cap:
            m = min(cap, k)
            table = obs["obstacles"].reshape(self.num_envs, k, 5)
            fast = self._fast
            if fast.all():  # every row in place (a float32 already in range clips to itself)
                rows = table[:, :m, 0:4]
                rows[:, :, 0:2] = self._pos[:, :m]
                rows[:, :, 2:4] = velocities[:, :m]
                np.minimum(rows, _F32_HIGH, out=rows)
                np.maximum(rows, _F32_LOW, out=rows)
            else:
                rows = table[:, :m].copy()
                rows[:, :, 0:2] = self._pos[:, :m]
                rows[:, :, 2:4] = velocities[:, :m]
                np.minimum(rows, _F32_HIGH, out=rows)
                np.maximum(rows, _F32_LOW, out=rows)
                table[fast, :m] = rows[fast]
        for i in np.flatnonzero(~self._fast & active).tolist():
            ep = self.envs[i]._episode
            h = int(self._h[i])
            single = ep.sensor.observe(
                self._robot_row(i),
                tuple(self._waypoint[:, i].tolist()),
                self._pos[i, :h],
                velocities[i, :h],
            )
            for key in self._obs_keys:
                obs[key][i] = single[key]

    def _robot_row(self, i: int) -> tuple[float, ...]:
        """Copy ``i``'s ``obs["robot"]`` entries as floats (envs.sensing.robot_row)."""
        return (
            float(self._x[i]),
            float(self._y[i]),
            float(self._velocity[0, i]),
            float(self._velocity[1, i]),
            math.remainder(float(self._heading[i]), math.tau),
            float(self._yaw_rate[i]),
            float(self._wheels[0, i]),
            float(self._wheels[2, i]),
            float(self._wheels[1, i]),
            float(self._wheels[3, i]),
        )

    def _reported_time(self) -> np.ndarray:
        """Each copy's ``info["time"]`` [s]: :func:`envs.episode.step_time` of its steps,
        as the single env reports it, read from a table grown as episodes lengthen."""
        longest = int(self._steps.max(initial=0))
        if longest >= self._clock.size:
            size = max(2 * self._clock.size, longest + 1)
            self._clock = np.array([step_time(k, self._dt) for k in range(size)])
        return self._clock[self._steps]

    def _clearance(self) -> np.ndarray:
        """envs.sensing.clearance of every copy [m] (the same floats)."""
        x, y = self._x, self._y
        x0, x1, y0, y1 = self._walls
        radius = self._robot.radius
        # min() of the four wall gaps keeps the first least; with no NaN, the same value
        best = np.minimum(np.minimum(x - x0, x1 - x), np.minimum(y - y0, y1 - y)) - radius
        if self._cap:
            pos = self._pos
            dx = pos[:, :, 0] - x[:, None]
            dy = pos[:, :, 1] - y[:, None]
            d = np.sqrt(dx * dx + dy * dy) - self._radii
            d += self._padding  # +inf on the rows past a copy's obstacles, else +0.0
            near = d.min(axis=1) - radius
            best = np.where(near < best, near, best)
        if self._circles.shape[0]:
            c = self._circles
            d = np.hypot(c[:, 0] - x, c[:, 1] - y) - c[:, 2]
            near = d.min(axis=0) - radius
            best = np.where(near < best, near, best)
        return best

    def _observation(self) -> dict[str, np.ndarray]:
        """A copy of the batched observation."""
        return {key: self._obs[key].copy() for key in self._obs_keys}


class CopyView:
    """One copy of a :class:`VoGymVectorEnv`, read as its single env: what
    :func:`vo_gym.evaluation.rollout.run_batch` and planner factories read of an env.

    Args:
        venv: the vector env.
        index: the copy, in [0, venv.num_envs).
    """

    def __init__(self, venv: VoGymVectorEnv, index: int) -> None:
        if not 0 <= index < venv.num_envs:
            raise ValueError(f"index must be in [0, {venv.num_envs}), got {index}")
        self.venv = venv
        self.index = index
        single = venv.envs[index]
        self.spec = getattr(venv, "spec", None) or single.spec
        self.observation_space = single.observation_space
        self.action_space = single.action_space
        self.config = single.config

    @property
    def unwrapped(self) -> CopyView:
        """Itself (there is no wrapper)."""
        return self

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.venv.envs[self.index].dt

    @property
    def control_spec(self) -> Any:
        """The copy's :class:`vo_gym.interface.ControlSpec` (its single env's)."""
        return self.venv.envs[self.index].control_spec

    def world_state(self) -> dict[str, Any]:
        """:meth:`VoGymVectorEnv.world_state` of this copy."""
        return self.venv.world_state(self.index)


def _take(infos: dict[str, Any], rows: np.ndarray, n: int) -> dict[str, Any]:
    """The batched info of the copies ``rows`` only (the others masked out)."""
    keep = np.isin(np.arange(n), rows)
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos[f"_{key}"] & keep
        if not mask.any():
            continue
        if isinstance(value, dict):
            out[key] = _take(value, rows, n)
        else:
            part = np.zeros_like(value) if value.dtype != object else np.full(n, None, object)
            part[mask] = value[mask]
            out[key] = part
        out[f"_{key}"] = mask
    return out


def make_vector_env(
    env_id: str, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any
) -> VoGymVectorEnv:
    """The native vector env of ``env_id`` (one of :data:`VECTOR_IDS`): ``num_envs``
    copies, truncated after ``max_episode_steps`` (None: the id's registered limit);
    ``kwargs`` are :class:`VoGymVectorEnv`'s (``autoreset_mode``) and the config
    overrides. The same as ``gymnasium.make_vec(env_id, num_envs,
    vectorization_mode="vector_entry_point", **kwargs)``.

    Raises:
        ValueError: ``env_id`` has no native vector env (the message names the ids that
            have one).
    """
    if env_id not in VECTOR_IDS:
        raise ValueError(
            f"{env_id!r} has no native vector env; the ids with one are "
            f"{sorted(VECTOR_IDS)} (use vectorization_mode='sync' for the others)"
        )
    entry = _ENTRY_POINTS[env_id]
    return entry(num_envs=num_envs, max_episode_steps=max_episode_steps, **kwargs)


class _RegisteredVectorEnv(VoGymVectorEnv):
    """The native vector env of one registered id, as ``gymnasium.make_vec`` calls it.

    Args:
        num_envs: number of copies N.
        max_episode_steps: steps after which a copy is truncated (None: the id's
            registered limit, which ``make_vec`` passes).
        **kwargs: :class:`VoGymVectorEnv`'s (``autoreset_mode``) and config overrides.
    """

    env_id: ClassVar[str]

    def __init__(
        self, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any
    ) -> None:
        from gymnasium.envs.registration import load_env_creator

        if max_episode_steps is None:
            max_episode_steps = vo_gym.ENV_IDS[self.env_id][1]
        env_class = load_env_creator(VECTOR_IDS[self.env_id])
        super().__init__(env_class, num_envs, max_episode_steps, **kwargs)


class SCurveVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/SCurve-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/SCurve-v1"


class CrossingVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/Crossing-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/Crossing-v1"


class IrregularVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/Irregular-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/Irregular-v1"


class HighwayRampVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/HighwayRamp-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/HighwayRamp-v1"


_ENTRY_POINTS: dict[str, type[_RegisteredVectorEnv]] = {
    cls.env_id: cls
    for cls in (SCurveVectorEnv, CrossingVectorEnv, IrregularVectorEnv, HighwayRampVectorEnv)
}
