"""One episode: run a policy on an env and measure it (:func:`run_episode`), or re-run a
trace's recorded actions (:func:`replay`).

Positions and velocities come from the env's ground truth (``env.unwrapped.world_state()``,
see :mod:`vo_gym.interface`), never from what the policy observed.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from vo_gym.evaluation.metrics import (
    jerk_rms,
    latency_stats,
    path_length,
    path_ratio,
    velocity_change_sum,
)
from vo_gym.evaluation.records import OUTCOMES, EpisodeRecord, EpisodeTrace, ReplayError
from vo_gym.geometry import time_to_collision
from vo_gym.validation import check_int, check_real

__all__ = [
    "CLOSING_HORIZON",
    "STANDSTILL_SPEED",
    "closing_in",
    "replay",
    "run_batch",
    "run_episode",
]

STANDSTILL_SPEED = 0.05
"""Below this robot speed [m/s] a brake has brought the robot to a standstill."""
CLOSING_HORIZON = 3.0
"""An obstacle closes in when, at constant velocities, it would touch the robot within
this time [s]."""
BRAKE = "brake"
"""Fallback kinds whose name holds this word decelerate toward zero speed (VO-MPC's
``"brake"``, VO's ``"empty_rav_brake"``)."""

logger = logging.getLogger(__name__)


def _unwrapped(env: Any) -> Any:
    return getattr(env, "unwrapped", env)


def _world_state(env: Any) -> dict[str, Any]:
    getter = getattr(_unwrapped(env), "world_state", None)
    if getter is None:
        raise TypeError(
            f"{type(_unwrapped(env)).__name__} has no world_state(): evaluation needs a vo_gym "
            "env (see vo_gym.interface)"
        )
    return getter()


def _control_limits(env: Any) -> tuple[float, float, float]:
    spec = getattr(_unwrapped(env), "control_spec", None)
    if spec is None:
        return math.nan, math.nan, math.nan
    return float(spec.radius), float(spec.max_speed), float(spec.max_accel)


def _walls_array(walls: Any) -> np.ndarray:
    if walls is None:
        return np.zeros((0, 2, 2))
    try:
        arr = np.asarray(walls, dtype=np.float64)
    except (TypeError, ValueError):
        logger.debug("walls not convertible to (W, 2, 2) segments; not recorded")
        return np.zeros((0, 2, 2))
    if arr.size == 0:
        return np.zeros((0, 2, 2))
    if arr.ndim == 2 and arr.shape[1] == 4:
        arr = arr.reshape(-1, 2, 2)
    if arr.ndim != 3 or arr.shape[1:] != (2, 2):
        logger.debug("walls of shape %s are not (W, 2, 2) segments; not recorded", arr.shape)
        return np.zeros((0, 2, 2))
    return arr


_ForecastArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _forecast_arrays(forecast: Any) -> _ForecastArrays | None:
    """(ids (M,), positions (M, K, 2), covariances (M, K, 2, 2), radii (M, K)) of a
    ``vo_gym.prediction.Forecast``-like object, or None."""
    if forecast is None:
        return None
    positions = getattr(forecast, "positions", None)
    if positions is None:
        return None
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[-1] != 2:
        return None
    cov = getattr(forecast, "position_cov", None)
    cov_arr = (
        np.asarray(cov, dtype=np.float64)
        if cov is not None
        else np.full((*pos.shape[:2], 2, 2), math.nan)
    )
    ids = getattr(forecast, "ids", None)
    if ids is None:
        ids = getattr(forecast, "obstacle_ids", None)
    id_arr = np.asarray(ids, dtype=np.int64) if ids is not None else np.arange(pos.shape[0])
    radii = getattr(forecast, "inflated_radii", None)
    if radii is None:
        radii = getattr(forecast, "radii", None)
    rad_arr = np.full(pos.shape[:2], math.nan)
    if radii is not None and pos.shape[0] > 0:  # an empty forecast has no radii to shape
        rad_arr = np.broadcast_to(
            np.asarray(radii, dtype=np.float64).reshape(pos.shape[0], -1), pos.shape[:2]
        ).copy()
    return id_arr, pos, cov_arr, rad_arr


class _Recorder:
    """Collects one episode's states (always the robot's; the rest with ``full=True``)."""

    def __init__(self, env: Any, full: bool) -> None:
        self.env = env
        self.full = full
        self.time: list[float] = []
        self.position: list[np.ndarray] = []
        self.velocity: list[np.ndarray] = []
        self.heading: list[float] = []
        self.steer: list[np.ndarray] = []
        self.obstacles: list[dict[int, tuple[np.ndarray, np.ndarray, float]]] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.clearance: list[float] = []
        self.chosen: list[np.ndarray] = []
        self.planned: list[np.ndarray | None] = []
        self.forecasts: list[_ForecastArrays | None] = []
        self.start = np.full(2, math.nan)
        self.goal = np.full(2, math.nan)
        self.walls = np.zeros((0, 2, 2))
        self.static_circles = np.zeros((0, 3))

    def observe(self, sim_time: float) -> None:
        world = _world_state(self.env)
        self.time.append(float(sim_time))
        self.position.append(np.asarray(world["robot_position"], dtype=np.float64).reshape(2))
        self.velocity.append(np.asarray(world["robot_velocity"], dtype=np.float64).reshape(2))
        if len(self.time) == 1:
            self.start = np.asarray(world.get("start", self.position[0]), dtype=np.float64)
            self.goal = np.asarray(world["goal"], dtype=np.float64).reshape(2)
            if self.full:
                self.walls = _walls_array(world.get("walls"))
                circles = world.get("static_circles")
                if circles is not None and np.size(circles):
                    self.static_circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        if not self.full:
            return
        self.heading.append(float(world.get("robot_heading", math.nan)))
        self.steer.append(
            np.asarray(world.get("steer", (math.nan, math.nan)), dtype=np.float64).reshape(2)
        )
        ids = np.asarray(world.get("obstacle_ids", ()), dtype=np.int64).reshape(-1)
        pos = np.asarray(world.get("obstacle_positions", ()), dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(world.get("obstacle_velocities", ()), dtype=np.float64).reshape(-1, 2)
        rad = np.asarray(world.get("obstacle_radii", ()), dtype=np.float64).reshape(-1)
        self.obstacles.append(
            {int(i): (pos[j].copy(), vel[j].copy(), float(rad[j])) for j, i in enumerate(ids)}
        )

    def act(self, action: Any, reward: float, info: dict[str, Any], policy: Any) -> None:
        self.rewards.append(float(reward))
        self.clearance.append(float(info.get("clearance", math.nan)))
        if not self.full:
            return
        self.actions.append(np.array(action, copy=True))
        debug = getattr(policy, "debug", None) if policy is not None else None
        chosen = getattr(debug, "chosen_velocity", None)
        self.chosen.append(
            np.asarray(chosen, dtype=np.float64).reshape(2)
            if chosen is not None
            else np.full(2, math.nan)
        )
        planned = getattr(debug, "planned_positions", None)
        self.planned.append(
            None if planned is None else np.asarray(planned, dtype=np.float64).reshape(-1, 2)
        )
        self.forecasts.append(_forecast_arrays(getattr(debug, "forecast", None)))

    def trace(
        self, seed: int, env_id: str, reset_options: dict[str, Any], outcome: str, hit: str
    ) -> EpisodeTrace:
        n_steps = len(self.actions)
        n_states = len(self.position)
        ids = sorted({i for frame in self.obstacles for i in frame})
        column = {i: j for j, i in enumerate(ids)}
        obs_pos = np.full((n_states, len(ids), 2), math.nan)
        obs_vel = np.full((n_states, len(ids), 2), math.nan)
        radii = np.full(len(ids), math.nan)
        for t, frame in enumerate(self.obstacles):
            for i, (p, v, r) in frame.items():
                obs_pos[t, column[i]] = p
                obs_vel[t, column[i]] = v
                radii[column[i]] = r
        horizon = max((len(p) for p in self.planned if p is not None), default=0)
        planned = np.full((n_steps, horizon, 2), math.nan)
        for t, p in enumerate(self.planned):
            if p is not None:
                planned[t, : len(p)] = p
        present = [f for f in self.forecasts if f is not None]
        m_max = max((len(f[0]) for f in present), default=0)
        k_max = max((f[1].shape[1] for f in present), default=0)
        f_ids = np.full((n_steps, m_max), -1, dtype=np.int64)
        f_pos = np.full((n_steps, m_max, k_max, 2), math.nan)
        f_cov = np.full((n_steps, m_max, k_max, 2, 2), math.nan)
        f_rad = np.full((n_steps, m_max, k_max), math.nan)
        for t, f in enumerate(self.forecasts):
            if f is None:
                continue
            fid, fpos, fcov, frad = f
            m, k = fpos.shape[:2]
            f_ids[t, :m] = fid
            f_pos[t, :m, :k] = fpos
            f_rad[t, :m, :k] = frad
            if fcov.shape == (m, k, 2, 2):
                f_cov[t, :m, :k] = fcov
        radius, max_speed, max_accel = _control_limits(self.env)
        action_shape = self.actions[0].shape if self.actions else (0,)
        return EpisodeTrace(
            seed=int(seed),
            env_id=env_id,
            reset_options=dict(reset_options),
            dt=float(_unwrapped(self.env).dt),
            robot_radius=radius,
            max_speed=max_speed,
            max_accel=max_accel,
            time=np.asarray(self.time),
            robot_position=np.asarray(self.position),
            robot_velocity=np.asarray(self.velocity),
            robot_heading=np.asarray(self.heading),
            steer=np.asarray(self.steer).reshape(n_states, 2),
            obstacle_ids=np.asarray(ids, dtype=np.int64),
            obstacle_radii=radii,
            obstacle_positions=obs_pos,
            obstacle_velocities=obs_vel,
            goal=self.goal,
            start=self.start,
            walls=self.walls,
            static_circles=self.static_circles,
            actions=np.asarray(self.actions).reshape(n_steps, *action_shape),
            rewards=np.asarray(self.rewards),
            clearance=np.asarray(self.clearance),
            chosen_velocity=np.asarray(self.chosen).reshape(n_steps, 2),
            planned_positions=planned,
            forecast_ids=f_ids,
            forecast_positions=f_pos,
            forecast_cov=f_cov,
            forecast_radii=f_rad,
            outcome=outcome,
            collision_with=hit,
        )


def _outcome_of(info: dict[str, Any], terminated: bool, truncated: bool) -> str:
    outcome = info.get("outcome")
    if outcome is None:
        if info.get("is_success", False):
            outcome = "success"
        elif truncated and not terminated:
            outcome = "timeout"
        else:
            outcome = "collision"
    if outcome not in OUTCOMES:
        raise ValueError(f"info['outcome'] must be one of {list(OUTCOMES)}, got {outcome!r}")
    return str(outcome)


def _env_id_of(env: Any) -> str:
    spec = getattr(env, "spec", None)
    return str(getattr(spec, "id", None) or type(_unwrapped(env)).__qualname__)


def closing_in(world: Mapping[str, Any], horizon: float = CLOSING_HORIZON) -> bool:
    """Whether some obstacle would touch the robot within ``horizon`` [s] at the current
    ground-truth velocities (both keep theirs), from ``env.unwrapped.world_state()``.

    Contact is at the sum of the radii; an obstacle already touching counts.
    """
    pos = np.asarray(world.get("obstacle_positions", ()), dtype=np.float64).reshape(-1, 2)
    if not len(pos):
        return False
    vel = np.asarray(world.get("obstacle_velocities", ()), dtype=np.float64).reshape(-1, 2)
    rad = np.asarray(world.get("obstacle_radii", ()), dtype=np.float64).reshape(-1)
    p_r = np.asarray(world["robot_position"], dtype=np.float64).reshape(2)
    v_r = np.asarray(world["robot_velocity"], dtype=np.float64).reshape(2)
    radius = float(world.get("robot_radius", 0.0))
    ttc = time_to_collision(v_r, p_r, pos, vel, rad + radius)
    return bool(np.any(ttc <= horizon))


def _brakes(policy: Any) -> int:
    counts = getattr(policy, "fallbacks", None)
    if not isinstance(counts, Mapping):
        return 0
    return int(sum(n for kind, n in counts.items() if BRAKE in str(kind)))


def _standstill(env: Any) -> bool:
    """The robot is below :data:`STANDSTILL_SPEED` and an obstacle closes in."""
    world = _world_state(env)
    speed = float(np.hypot(*np.asarray(world["robot_velocity"], dtype=np.float64).reshape(2)))
    return speed < STANDSTILL_SPEED and closing_in(world)


def _fallback_kinds(policy: Any) -> str:
    """``"brake=1;vo=3"`` from the policy's ``fallbacks`` mapping (kind -> count), else ""."""
    counts = getattr(policy, "fallbacks", None)
    if not isinstance(counts, Mapping):
        return ""
    return ";".join(f"{kind}={int(n)}" for kind, n in sorted(counts.items()) if n)


def run_episode(
    env: Any,
    policy: Any,
    seed: int,
    reset_options: dict[str, Any] | None = None,
    record: bool = False,
    max_steps: int | None = None,
) -> tuple[EpisodeRecord, EpisodeTrace | None]:
    """Run one episode of ``policy`` on ``env`` from ``seed`` and measure it.

    ``env.reset(seed=seed, options=reset_options)`` and ``policy.reset(seed=seed)`` start
    the episode; it ends when the env terminates or truncates, or after ``max_steps``
    steps (then counted as a timeout). Positions and velocities come from the env's
    ground truth (``env.unwrapped.world_state()``), times from ``info["time"]``.

    Returns:
        The episode's record, and its trace when ``record`` is true (else None).
    """
    seed = check_int("seed", seed, 0)
    if max_steps is not None:
        max_steps = check_int("max_steps", max_steps, 1)
    options = dict(reset_options or {})
    obs, info = env.reset(seed=seed, options=options or None)
    run = _EpisodeRun(env, policy, seed, options, record, max_steps, info)
    while not run.ended:
        action = run.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        run.stepped(action, reward, terminated, truncated, info)
    return run.finish()


def run_batch(
    venv: Any,
    policies: Sequence[Any],
    seeds: Sequence[int],
    reset_options: dict[str, Any] | None = None,
    record: bool = False,
    max_steps: int | None = None,
) -> list[tuple[EpisodeRecord, EpisodeTrace | None]]:
    """Run the episodes of ``seeds`` on the copies of a native vector env, one policy per
    copy: what :func:`run_episode` gives for each seed, bit for bit (the wall-clock
    latency fields aside, :data:`~vo_gym.evaluation.records.TIMING_FIELDS`).

    Copy j runs ``policies[j]``; a copy takes the next seed when its episode ends, so
    the copies step together in one batched step. Copies left without a seed are reset
    (to their last seed) and stepped idle.

    Args:
        venv: an :class:`envs.vector.VoGymVectorEnv` made with ``autoreset_mode=
            "disabled"`` (this function resets the copies itself), with ``copy_view``.
        policies: ``venv.num_envs`` policies (``reset(seed)`` and ``act(obs)``), e.g.
            ``[planners.make("vo", venv.copy_view(j)) for j in range(n)]``.
        seeds: the episodes' seeds (≥ 0), each its env's and its policy's.
        reset_options: ``options`` of every episode's reset.
        record: keep each episode's :class:`EpisodeTrace`.
        max_steps: stop an episode after this many steps as a timeout.

    Returns:
        (record, trace or None) per seed, in the order of ``seeds``.

    Raises:
        ValueError: a bad argument (named in the message).
    """
    n = int(venv.num_envs)
    if len(policies) != n:
        raise ValueError(f"policies must hold num_envs = {n} policies, got {len(policies)}")
    mode = getattr(venv.autoreset_mode, "value", venv.autoreset_mode)
    if mode != "Disabled":
        raise ValueError(
            f"run_batch resets the copies itself: make the vector env with "
            f"autoreset_mode='disabled', got {mode!r}"
        )
    seeds = [check_int("seed", s, 0) for s in seeds]
    if max_steps is not None:
        max_steps = check_int("max_steps", max_steps, 1)
    options = dict(reset_options or {})
    views = [venv.copy_view(j) for j in range(n)]
    results: list[tuple[EpisodeRecord, EpisodeTrace | None] | None] = [None] * len(seeds)
    runs: list[_EpisodeRun | None] = [None] * n
    order: list[int] = [-1] * n  # the position in seeds of each copy's episode
    last: list[int] = [0] * n
    queue = list(range(len(seeds)))
    pending = list(range(n))  # copies to reset before the next step
    obs: dict[str, np.ndarray] = {}
    act_shape = venv.single_action_space.shape
    while True:
        if pending:
            mask = np.zeros(n, dtype=bool)
            mask[pending] = True
            batch_seeds: list[int | None] = [None] * n
            for j in pending:
                if queue:
                    order[j] = queue.pop(0)
                    last[j] = seeds[order[j]]
                else:
                    order[j] = -1  # idle: its last seed again, never measured
                batch_seeds[j] = last[j]
            obs, infos = venv.reset(seed=batch_seeds, options={**options, "reset_mask": mask})
            for j in pending:
                if order[j] >= 0:
                    info = _info_row(infos, j)
                    s = seeds[order[j]]
                    runs[j] = _EpisodeRun(
                        views[j], policies[j], s, options, record, max_steps, info
                    )
                else:
                    runs[j] = None
            pending = []
        if all(run is None for run in runs):
            break
        actions = np.zeros((n, *act_shape), dtype=venv.single_action_space.dtype)
        for j, run in enumerate(runs):
            if run is not None:
                actions[j] = run.act({key: value[j] for key, value in obs.items()})
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        for j, run in enumerate(runs):
            ended = bool(terminated[j] or truncated[j])
            if run is None:
                if ended:
                    pending.append(j)
                continue
            info = _info_row(infos, j)
            run.stepped(
                actions[j], float(rewards[j]), bool(terminated[j]), bool(truncated[j]), info
            )
            if run.ended:
                results[order[j]] = run.finish()
                runs[j] = None
                pending.append(j)
            elif ended:  # pragma: no cover (the env ended what the run did not)
                raise RuntimeError(f"copy {j} ended but its episode did not")
        if not queue and all(run is None for run in runs):
            break
    return [r for r in results if r is not None]


def _info_row(infos: Mapping[str, Any], j: int) -> dict[str, Any]:
    """Copy ``j``'s info from a batched info (the keys its ``_`` mask holds), as the
    single env's: numpy scalars for numbers, nested dicts for nested infos."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        if not infos[f"_{key}"][j]:
            continue
        out[key] = _info_row(value, j) if isinstance(value, Mapping) else value[j]
    return out


class _EpisodeRun:
    """One episode being measured, a step at a time (:func:`run_episode`'s loop body).

    Built right after the env's reset (``info`` its info): resets the policy and starts
    the record.
    """

    def __init__(
        self,
        env: Any,
        policy: Any,
        seed: int,
        options: dict[str, Any],
        record: bool,
        max_steps: int | None,
        info: Mapping[str, Any],
    ) -> None:
        self.env, self.policy, self.seed = env, policy, seed
        self.options, self.record, self.max_steps = options, record, max_steps
        policy.reset(seed=seed)
        self.recorder = _Recorder(env, full=record)
        self.recorder.observe(float(info.get("time", 0.0)))
        self.dt = float(_unwrapped(env).dt)
        self.clearances = [float(info["clearance"])] if "clearance" in info else []
        self.latencies: list[float] = []
        self.steps = self.standstill_brakes = 0
        self.brakes = _brakes(policy)
        self.terminated = self.truncated = False
        self.info: Mapping[str, Any] = info

    @property
    def ended(self) -> bool:
        """Whether the episode is over."""
        return self.terminated or self.truncated

    def act(self, obs: Any) -> Any:
        """The policy's action for ``obs``, timed."""
        t0 = time.perf_counter()
        action = self.policy.act(obs)
        self.latencies.append(time.perf_counter() - t0)
        return action

    def stepped(
        self,
        action: Any,
        reward: float,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any],
    ) -> None:
        """Take in what the env's step of ``action`` returned."""
        policy, env = self.policy, self.env
        self.steps += 1
        now = _brakes(policy)
        if now > self.brakes and _standstill(env):
            self.standstill_brakes += 1
        self.brakes = now
        self.recorder.observe(float(info.get("time", self.steps * self.dt)))
        self.recorder.act(action, float(reward), info, policy)
        if "clearance" in info:
            self.clearances.append(float(info["clearance"]))
        max_steps = self.max_steps
        if max_steps is not None and self.steps >= max_steps and not (terminated or truncated):
            truncated = True
            info = {**info, "outcome": "timeout", "collision_with": ""}
        self.terminated, self.truncated, self.info = terminated, truncated, info

    def finish(self) -> tuple[EpisodeRecord, EpisodeTrace | None]:
        """The episode's record (and trace)."""
        seed, policy, recorder = self.seed, self.policy, self.recorder
        if self.standstill_brakes:
            logger.warning(
                "seed %d: %d brakes left the robot standing while an obstacle closed in",
                seed,
                self.standstill_brakes,
            )
        info = self.info
        outcome = _outcome_of(info, self.terminated, self.truncated)
        hit = str(info.get("collision_with", "")) if outcome == "collision" else ""
        positions = np.asarray(recorder.position)
        velocities = np.asarray(recorder.velocity)
        duration = recorder.time[-1]
        clearances = self.clearances
        lat_mean, lat_p95, lat_max = latency_stats(self.latencies)
        record_ = EpisodeRecord(
            seed=seed,
            outcome=outcome,
            collision_with=hit,
            steps=self.steps,
            duration=duration,
            time_to_goal=duration if outcome == "success" else math.nan,
            path_length=path_length(positions),
            path_ratio=path_ratio(positions, recorder.start, recorder.goal),
            min_clearance=float(np.min(clearances)) if clearances else math.nan,
            velocity_change=velocity_change_sum(velocities),
            jerk_rms=jerk_rms(velocities, self.dt),
            latency_mean_ms=lat_mean,
            latency_p95_ms=lat_p95,
            latency_max_ms=lat_max,
            fallbacks=int(getattr(policy, "total_fallbacks", 0) or 0),
            episode_return=float(np.sum(recorder.rewards)),
            fallback_kinds=_fallback_kinds(policy),
            soft_steps=int(getattr(policy, "soft_steps", 0) or 0),
            standstill_brakes=self.standstill_brakes,
        )
        trace = None
        if self.record:
            trace = recorder.trace(seed, _env_id_of(self.env), self.options, outcome, hit)
        return record_, trace


def replay(trace: EpisodeTrace, env: Any, check: bool = True, atol: float = 1e-9) -> EpisodeTrace:
    """Re-run ``trace``'s recorded actions on ``env`` from the recorded seed and options.

    The env is reset with ``trace.seed`` and ``trace.reset_options`` and stepped with the
    recorded actions (no policy is involved). Planner fields of the returned trace are NaN.

    Args:
        check: compare the re-simulated robot and obstacle positions with the recorded ones.
        atol: absolute tolerance of that comparison [m].

    Returns:
        The re-simulated trace.

    Raises:
        ReplayError: ``check`` and a position differs by more than ``atol`` (the message
            names the first step), or the episode ends earlier or later than recorded.
    """
    atol = check_real("atol", atol, 0.0)
    _, info = env.reset(seed=trace.seed, options=dict(trace.reset_options) or None)
    recorder = _Recorder(env, full=True)
    recorder.observe(float(info.get("time", 0.0)))
    dt = float(_unwrapped(env).dt)
    terminated = truncated = False
    for k, action in enumerate(trace.actions):
        if terminated or truncated:
            raise ReplayError(f"replay ended at step {k}, before the recorded {trace.steps} steps")
        _, reward, terminated, truncated, info = env.step(action)
        recorder.observe(float(info.get("time", (k + 1) * dt)))
        recorder.act(action, float(reward), info, None)
    ended = terminated or truncated
    outcome = _outcome_of(info, terminated, truncated) if ended else "timeout"
    hit = str(info.get("collision_with", "")) if outcome == "collision" else ""
    result = recorder.trace(trace.seed, trace.env_id, trace.reset_options, outcome, hit)
    if check:
        _check_same(trace, result, atol)
    return result


def _check_same(expected: EpisodeTrace, got: EpisodeTrace, atol: float) -> None:
    diff = np.max(np.abs(got.robot_position - expected.robot_position), axis=1)
    bad = np.flatnonzero(~(diff <= atol))
    if bad.size:
        k = int(bad[0])
        raise ReplayError(
            f"replay diverged at step {k}: robot at {got.robot_position[k]}, recorded "
            f"{expected.robot_position[k]} (|Δ| = {diff[k]:.3g} m > atol = {atol:g})"
        )
    if got.obstacle_positions.shape != expected.obstacle_positions.shape or not np.allclose(
        got.obstacle_positions, expected.obstacle_positions, rtol=0.0, atol=atol, equal_nan=True
    ):
        raise ReplayError("replay diverged: obstacle positions differ from the recorded ones")
    if got.outcome != expected.outcome:
        raise ReplayError(f"replay ended in {got.outcome!r}, recorded {expected.outcome!r}")
