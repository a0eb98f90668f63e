"""The :class:`VoGymVectorEnv` class: construction, the gymnasium API (reset, step,
autoreset), one copy's reset into the batch's arrays, and :class:`CopyView`.

The batched step itself is :class:`envs.vector.stepping.BatchStep`'s; see
:mod:`envs.vector` for what the env is and how to make one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.base import STEP_PIECES, VoGymEnv
from envs.episode import step_time
from envs.motion.kinematic import ConstantVelocity
from envs.motion.scurve import SCurve
from envs.vector.control import MathCache
from envs.vector.stepping import _SPEED_SQ_SLACK, _TERMS, BatchStep
from envs.world import WorldBatch
from vo_gym.gbm_batch import BatchWheelController, ViewsOf, count_nonzero
from vo_gym.interface import ACTION_SIZES

__all__ = ["CopyView", "VoGymVectorEnv"]


_AUTORESET_MODES = {
    **{mode.value: mode for mode in AutoresetMode},
    "next-step": AutoresetMode.NEXT_STEP,
    "same-step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}


def _has_base_step(cls: type[VoGymEnv]) -> bool:
    """Whether ``cls`` runs :class:`VoGymEnv`'s own step pieces (what the batch repeats)."""
    return all(getattr(cls, name) is getattr(VoGymEnv, name) for name in STEP_PIECES)


class VoGymVectorEnv(BatchStep, VectorEnv):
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
        refusal = self._refusal(env_class)
        if refusal:
            raise ValueError(refusal)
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
        self._limit_0: np.ndarray | None = None  # max_episode_steps as a 0-d operand (the step's)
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
        # 0-d operands (numpy takes them faster than Python floats): the top speed
        # [m/s], the control period [s] and the robot's radius [m]
        self._max_speed_0 = np.array(self._max_speed)
        self._dt_0 = np.array(cfg.dt)
        self._radius_0 = np.array(cfg.robot.radius)
        self._controller = BatchWheelController(cfg.robot)
        self._k = cfg.max_obstacles
        self._obs_keys = tuple(self.single_observation_space.spaces)
        self._obs = {
            key: np.zeros((n, *space.shape), dtype=space.dtype)
            for key, space in self.single_observation_space.spaces.items()
        }
        # per copy: the episode's state, in arrays
        self._pose = np.zeros((3, n))  # the robots' x, y [m] and heading [rad], as rows
        self._x, self._y, self._heading = self._pose  # views, written in place
        self._wheels = np.zeros((4, n))  # steer front, speed front, steer rear, speed rear
        # obs["robot"]'s columns before their float32 rounding (envs.sensing.robot_row's
        # rows), the velocity [m/s] and yaw rate [rad/s] among them (rows 2-3 and 5)
        self._robot_columns = np.zeros((10, n))
        self._velocity = self._robot_columns[2:4]  # views, written in place
        self._yaw_rate = self._robot_columns[5]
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
        self._start2 = np.zeros((n, 0, 2))  # constant velocity: start [m], velocity [m/s]
        self._drift2 = np.zeros((n, 0, 2))
        self._start4 = np.zeros((n, 0, 4))  # s-curves: the closed form's tables
        self._drift4 = np.zeros((n, 0, 4))
        self._omega4 = np.zeros((n, 0, 4))
        self._shift4 = np.zeros((n, 0, 4))
        self._gain4 = np.zeros((n, 0, 4))
        self._terminations = np.zeros(n, dtype=bool)
        self._truncations = np.zeros(n, dtype=bool)
        self._autoreset_envs = np.zeros(n, dtype=bool)
        self._started = False
        self._all_active = np.ones(n, dtype=bool)  # the step's mask when no copy resets
        self._all_active.flags.writeable = False
        self._no_contacts = np.zeros(n, dtype=bool)  # a step's collided when none touched
        self._no_contacts.flags.writeable = False
        # the reward terms' rows (envs.vector.stepping._TERMS), rewritten every step but
        # row 3, the time term: dt [s]
        self._terms = np.zeros((len(_TERMS), n))
        self._terms[_TERMS.index("time")] = cfg.dt
        self._term_rows = tuple(self._terms)  # its rows as views, made once
        self._fast = np.zeros(n, dtype=bool)  # the sensor packs every obstacle, noise-free
        self._constant_velocities = False  # every copy's obstacles: constant velocities
        self._uniform: tuple[bool, bool] | None = None  # BatchStep._uniform_copies (None: find)
        self._padding = np.zeros((n, 0))  # +inf on the obstacle rows past a copy's own
        # BatchStep._write_observation's views of the obstacle positions (made again as
        # the rows grow)
        self._obs_views = ViewsOf(self._observation_rows)
        self._clearance_offsets: np.ndarray | None = None  # and its (cap, N) offsets (None: make)
        self._worlds = WorldBatch(n)  # the copies' pymunk worlds, one space each
        self._every = np.arange(n)
        # math functions of what changes seldom (the heading, the steering angles),
        # recomputed where it changed; the heading's cos and sin at a step's start are
        # those of the last step's end, where its remainder is taken (one cache for all three)
        self._heading_math = MathCache(math.cos, math.sin, (math.remainder, math.tau))
        self._goal_distance = MathCache(math.hypot)  # of the robot's offsets from its waypoint
        robot = cfg.robot
        self._offsets = np.array([[robot.rear_offset], [robot.front_offset]])
        # BatchStep._twist's constants as 0-d arrays: 0.5, the wheelbase a + b [m] and
        # the squared top speed with vo_gym.gbm's slack [m^2/s^2]
        top = robot.max_wheel_speed
        self._twist_constants = tuple(
            np.array(c)
            for c in (0.5, robot.front_offset + robot.rear_offset, top * top * _SPEED_SQ_SLACK)
        )
        self._steer_trig = MathCache(math.sin, math.cos)
        # the step's views of its persistent arrays, made once (numpy's slicing costs about
        # as much as a small copy): BatchStep._write_observation's robot columns and their
        # sources, the observation's robot and goal tables, the velocity's rows, the
        # waypoint offset's scratch rows, and the wheels' steering and speed rows
        columns = self._robot_columns
        self._observation_views = (
            columns[0:2],
            self._pose[0:2],
            columns[4],
            columns[6:8],
            columns[8:10],
            columns.T,
            self._obs["robot"],
            self._obs["goal"],
            self._waypoint.T,
        )
        self._velocity_rows = (self._velocity[0], self._velocity[1])
        self._offset = np.zeros((2, n))  # the robots' x - wx, y - wy [m]
        self._offset_rows = (self._offset[0], self._offset[1])
        self._wheel_rows = (self._wheels[0::2], self._wheels[1::2])
        self._velocity_cmd = np.zeros((2, n))  # BatchStep._velocity_command's rows vx, vy
        self._before = np.zeros((n, 0, 2))  # the obstacles' positions before a step [m]
        # BatchStep._twist's (2, N) work arrays (across, along, lever) and their rows
        work = [np.zeros((2, n)) for _ in range(3)]
        self._twist_work = (*work, *(row for array in work for row in array))
        self._clearance_views = ViewsOf(self._clearance_rows)  # BatchStep._clearance's

    @classmethod
    def _refusal(cls, env_class: type[VoGymEnv]) -> str:
        """Why this vector env cannot repeat ``env_class``'s step ("" if it can): it
        repeats :class:`VoGymEnv`'s own step pieces only."""
        if _has_base_step(env_class):
            return ""
        return (
            f"{env_class.__name__} changes VoGymEnv's step; the native vector env "
            "repeats the base step only (use gymnasium.vector.SyncVectorEnv)"
        )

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
        self._terminations = self._terminations & ~mask  # new arrays: the step's were handed out
        self._truncations = self._truncations & ~mask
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
        return self._step(actions, copy_obs=True)

    def _step(
        self, actions: np.ndarray, copy_obs: bool
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """:meth:`step`; with ``copy_obs`` False the observation is the batch's own
        arrays (valid until the next step; read only), not a copy."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        mode = self.autoreset_mode
        # (a step replaces the flags' array rather than writing to it: no copy needed)
        resetting = self._autoreset_envs if mode == AutoresetMode.NEXT_STEP else None
        if mode == AutoresetMode.DISABLED and count_nonzero(self._autoreset_envs):
            i = int(np.flatnonzero(self._autoreset_envs)[0])
            raise RuntimeError(
                f"copy {i} has ended; with autoreset_mode 'disabled' reset it with "
                "reset(options={'reset_mask': mask}) before stepping"
            )
        some = resetting is not None and count_nonzero(resetting) > 0  # copies to reset
        if some and resetting is not None:
            active = (~resetting).nonzero()[0]
        else:
            active = self._every  # np.arange(n)
        a = self._actions(actions, active)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        if active.size:
            self._step_active(active, a, rewards, terminated, truncated, infos)
        if some and resetting is not None:
            for i in resetting.nonzero()[0].tolist():
                self._add_info(infos, self._reset_copy(i, None, None), i)
        done = terminated | truncated
        obs = self._observation() if copy_obs else self._obs
        if mode == AutoresetMode.SAME_STEP and count_nonzero(done):
            ended = done.nonzero()[0]
            if ended.size:
                if not copy_obs:  # the final observations: copies, made before the resets
                    obs = self._observation()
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
                infos["_final_obs"] = _mask(ended, n)
                infos["final_info"] = final_info
                infos["_final_info"] = infos["_final_obs"].copy()
                obs = self._observation() if copy_obs else self._obs
        self._terminations = terminated  # the step's own arrays, handed out (never read here)
        self._truncations = truncated
        self._autoreset_envs = done
        return obs, rewards, terminated, truncated, infos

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
        self._clearance_offsets = None  # made again from the radii and padding
        self._worlds.bind(i, ep.world, ep.substeps)
        self._uniform = None  # the copies' motions and sensors: found again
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
        self._start2, self._drift2 = grown(self._start2), grown(self._drift2)
        self._start4, self._drift4 = grown(self._start4), grown(self._drift4)
        self._omega4, self._shift4 = grown(self._omega4), grown(self._shift4)
        self._gain4 = grown(self._gain4)
        self._cap = h

    def _load_motion(self, i: int, motion: object, h: int) -> None:
        """Copy ``i``'s closed-form motion tables into the batch (else step its model)."""
        tables = (self._start2, self._drift2, self._start4, self._drift4)
        for table in (*tables, self._omega4, self._shift4, self._gain4):
            table[i] = 0.0
        if type(motion) is ConstantVelocity:
            # its velocities (self._vel[i], loaded by the reset) stay motion._v
            self._kind[i] = 1
            self._start2[i, :h] = motion._start
            self._drift2[i, :h] = motion._v
        elif type(motion) is SCurve:
            self._kind[i] = 2
            self._start4[i, :h] = motion._base4
            self._drift4[i, :h] = motion._drift4
            self._omega4[i, :h] = motion._omega4
            self._shift4[i, :h] = motion._shift4
            self._gain4[i, :h] = motion._gain4
        else:
            self._kind[i] = 0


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


def _mask(rows: np.ndarray, n: int) -> np.ndarray:
    """The (n,) bool mask of the copies ``rows`` (np.isin(np.arange(n), rows), without
    its sorting: some 20 us at n = 16)."""
    mask = np.zeros(n, dtype=bool)
    mask[rows] = True
    return mask


def _take(infos: dict[str, Any], rows: np.ndarray, n: int) -> dict[str, Any]:
    """The batched info of the copies ``rows`` only (the others masked out)."""
    keep = _mask(rows, n)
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
