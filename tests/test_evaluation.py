"""Evaluation runner: metrics on hand-made trajectories, intervals, parallel, resume, replay."""

from __future__ import annotations

import functools
import itertools
import json
import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

import planners
from vo_gym.evaluation import (
    TIMING_FIELDS,
    EpisodeRecord,
    EpisodeTrace,
    ReplayError,
    evaluate,
    jerk_rms,
    latency_stats,
    load_results,
    mean_interval,
    paired_difference,
    path_length,
    path_ratio,
    replay,
    run_episode,
    summarize,
    t_quantile,
    velocity_change_sum,
    wilson_interval,
)
from vo_gym.evaluation.stats import Interval, Rate
from vo_gym.gbm import GBMSpec
from vo_gym.interface import ControlSpec, action_to_velocity, velocity_to_action

# --------------------------------------------------------------------------- a fake env


class FakeEnv(gym.Env):
    """A point robot with bounded acceleration among two constant-velocity discs.

    Follows the vo_gym contract (observation layout, step info, world_state, control_spec,
    dt) so the evaluator can be tested without the real envs.
    """

    metadata = {"render_modes": []}  # noqa: RUF012
    K = 4

    def __init__(self, max_steps: int = 120) -> None:
        self.control_spec = ControlSpec(GBMSpec(), dt=0.1)
        self.dt = 0.1
        self.max_steps = max_steps
        self.observation_space = gym.spaces.Dict(
            {
                "robot": gym.spaces.Box(-np.inf, np.inf, (10,), np.float32),
                "goal": gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
                "obstacles": gym.spaces.Box(-np.inf, np.inf, (self.K, 5), np.float32),
                "obstacle_mask": gym.spaces.MultiBinary(self.K),
                "obstacle_id": gym.spaces.Box(-1, 1000, (self.K,), np.int32),
            }
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        canonical = bool((options or {}).get("canonical", False))
        self.start = np.array([0.0, 0.0])
        self.goal = np.array([8.0, 0.0 if canonical else rng.uniform(-1.0, 1.0)])
        self.p = self.start.copy()
        self.v = np.zeros(2)
        if canonical:
            self.obs_p = np.array([[4.0, 3.0], [6.0, -3.0]])
            self.obs_v = np.array([[0.0, -0.6], [0.0, 0.6]])
        else:
            self.obs_p = np.column_stack([rng.uniform(2.0, 7.0, 2), [3.0, -3.0]])
            self.obs_v = np.column_stack([np.zeros(2), rng.uniform(0.3, 1.0, 2) * [-1.0, 1.0]])
        self.obs_r = np.array([0.5, 0.4])
        self.t = 0.0
        self.k = 0
        return self._obs(), {"time": 0.0, "clearance": self._clearance()[0]}

    def _clearance(self) -> tuple[float, str]:
        r = self.control_spec.radius
        d = np.linalg.norm(self.obs_p - self.p, axis=1) - self.obs_r - r
        wall = 5.0 - abs(self.p[1]) - r
        j = int(np.argmin(d))
        if wall < d[j]:
            return float(wall), "wall"
        return float(d[j]), f"obstacle:{j}"

    def _obs(self) -> dict[str, np.ndarray]:
        robot = np.zeros(10, np.float32)
        robot[0:2], robot[2:4] = self.p, self.v
        table = np.zeros((self.K, 5), np.float32)
        table[:2, 0:2], table[:2, 2:4], table[:2, 4] = self.obs_p, self.obs_v, self.obs_r
        mask = np.array([1, 1, 0, 0], np.int8)
        ids = np.array([0, 1, -1, -1], np.int32)
        return {
            "robot": robot,
            "goal": self.goal.astype(np.float32),
            "obstacles": table,
            "obstacle_mask": mask,
            "obstacle_id": ids,
        }

    def step(self, action):
        cmd = action_to_velocity(action, self.control_spec)
        dv = cmd - self.v
        limit = self.control_spec.max_accel * self.dt
        n = np.linalg.norm(dv)
        if n > limit:
            dv *= limit / n
        before = np.linalg.norm(self.goal - self.p)
        self.v = self.v + dv
        self.p = self.p + self.v * self.dt
        self.obs_p = self.obs_p + self.obs_v * self.dt
        self.t = (self.k + 1) * self.dt
        self.k += 1
        clearance, nearest = self._clearance()
        success = bool(np.linalg.norm(self.goal - self.p) < 0.3)
        collision = clearance <= 0.0
        terminated = success or collision
        truncated = not terminated and self.k >= self.max_steps
        rewards = {
            "progress": float(before - np.linalg.norm(self.goal - self.p)),
            "collision": -1.0 if collision else 0.0,
        }
        info: dict[str, Any] = {
            "rewards": rewards,
            "is_success": success,
            "clearance": clearance,
            "time": self.t,
        }
        if terminated or truncated:
            info["outcome"] = "success" if success else ("collision" if collision else "timeout")
            info["collision_with"] = nearest if collision else ""
        return self._obs(), sum(rewards.values()), terminated, truncated, info

    def world_state(self) -> dict[str, Any]:
        return {
            "robot_position": self.p.copy(),
            "robot_velocity": self.v.copy(),
            "robot_heading": 0.0,
            "steer": np.zeros(2),
            "obstacle_positions": self.obs_p.copy(),
            "obstacle_velocities": self.obs_v.copy(),
            "obstacle_radii": self.obs_r.copy(),
            "obstacle_ids": np.array([0, 1]),
            "goal": self.goal.copy(),
            "start": self.start.copy(),
            "walls": np.array([[[-1.0, 5.0], [9.0, 5.0]], [[-1.0, -5.0], [9.0, -5.0]]]),
        }


class FakeDebug:
    def __init__(self) -> None:
        self.chosen_velocity = np.zeros(2)
        self.planned_positions: np.ndarray | None = None
        self.forecast = None


class FakePolicy:
    """Goal seeker with seeded heading noise; exposes debug and fallbacks like a planner."""

    name = "fake"

    def __init__(self, env: Any, speed: float = 1.0, fail_seed: int | None = None) -> None:
        self.spec = env.unwrapped.control_spec
        self.speed = speed
        self.fail_seed = fail_seed
        self.debug = FakeDebug()
        self.total_fallbacks = 0

    def reset(self, seed: int | None = None) -> None:
        if self.fail_seed is not None and seed == self.fail_seed:
            raise RuntimeError(f"planned failure at seed {seed}")
        self.rng = np.random.default_rng(seed)
        self.total_fallbacks = 0

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        p = obs["robot"][0:2].astype(np.float64)
        to_goal = obs["goal"] - p
        angle = math.atan2(to_goal[1], to_goal[0]) + self.rng.normal(0.0, 0.3)
        v = self.speed * self.spec.max_speed * np.array([math.cos(angle), math.sin(angle)])
        v *= min(1.0, float(np.linalg.norm(to_goal)))
        if abs(angle) > 0.6:
            self.total_fallbacks += 1
        self.debug.chosen_velocity = v
        self.debug.planned_positions = p + np.outer(np.arange(6) * 0.1, v)
        return velocity_to_action(v, self.spec)


def make_env() -> FakeEnv:
    """Picklable env factory."""
    return FakeEnv()


def make_policy(env: Any) -> FakePolicy:
    """Picklable policy factory."""
    return FakePolicy(env)


class FailingFactory:
    """Picklable factory of policies whose reset() raises at ``fail_seed``.

    Its ``describe()`` is the same whatever ``fail_seed``, so a run interrupted by it
    can be resumed with ``FailingFactory(None)``.
    """

    def __init__(self, fail_seed: int | None) -> None:
        self.fail_seed = fail_seed

    def __call__(self, env: Any) -> FakePolicy:
        return FakePolicy(env, fail_seed=self.fail_seed)

    def describe(self) -> str:
        return "fake-policy"


# --------------------------------------------------------------------------- metrics


def test_path_length_and_ratio_known_values() -> None:
    assert path_length([[0, 0], [3, 4], [3, 0]]) == pytest.approx(9.0)
    assert path_length([[1, 1]]) == 0.0
    line = np.column_stack([np.linspace(0, 10, 11), np.zeros(11)])
    assert path_ratio(line, [0, 0], [10, 0]) == pytest.approx(1.0)
    # A semicircle of radius 1 from (-1,0) to (1,0): π / 2.
    theta = np.linspace(math.pi, 0.0, 2001)
    arc = np.column_stack([np.cos(theta), np.sin(theta)])
    assert path_ratio(arc, [-1, 0], [1, 0]) == pytest.approx(math.pi / 2, rel=1e-6)
    assert math.isnan(path_ratio(line, [1, 1], [1, 1]))
    with pytest.raises(ValueError, match="positions"):
        path_length(np.zeros((3, 3)))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=2, max_size=30))
def test_path_length_matches_loop_and_triangle_inequality(points) -> None:
    brute = sum(math.dist(a, b) for a, b in itertools.pairwise(points))
    assert path_length(points) == pytest.approx(brute, rel=1e-12, abs=1e-9)
    assert path_length(points) >= math.dist(points[0], points[-1]) - 1e-9


def test_velocity_change_sum_known_values() -> None:
    assert velocity_change_sum([[0, 0], [1, 0], [1, 1]]) == pytest.approx(2.0)
    assert velocity_change_sum([[1, 2], [1, 2], [1, 2]]) == 0.0
    # Reversal: (1,0) -> (-1,0) is a change of 2 m/s.
    assert velocity_change_sum([[1, 0], [-1, 0]]) == pytest.approx(2.0)


def test_jerk_rms_known_values() -> None:
    dt = 0.1
    t = np.arange(0.0, 3.0, dt)
    # Constant acceleration: no jerk.
    accel = np.column_stack([1.5 * t, -0.5 * t])
    assert jerk_rms(accel, dt) == pytest.approx(0.0, abs=1e-9)
    # Constant jerk j along x: v = j t^2 / 2, whose second difference is exactly j dt^2.
    const_jerk = np.column_stack([0.5 * 2.0 * t**2, np.zeros_like(t)])
    assert jerk_rms(const_jerk, dt) == pytest.approx(2.0, rel=1e-9)
    # Uniform circular motion of radius R at rate w: |jerk| = R w^3.
    radius, w, fine = 2.0, 1.5, 1e-3
    tt = np.arange(0.0, 2.0, fine)
    circle = radius * w * np.column_stack([-np.sin(w * tt), np.cos(w * tt)])
    assert jerk_rms(circle, fine) == pytest.approx(radius * w**3, rel=1e-3)
    assert math.isnan(jerk_rms([[0, 0], [1, 0]], dt))
    with pytest.raises(ValueError, match="dt"):
        jerk_rms(accel, 0.0)


def test_latency_stats_in_milliseconds() -> None:
    mean, p95, worst = latency_stats(np.arange(1, 101) * 1e-3)  # 1..100 ms
    assert mean == pytest.approx(50.5)
    assert p95 == pytest.approx(95.05)
    assert worst == pytest.approx(100.0)
    assert all(math.isnan(x) for x in latency_stats([]))


# --------------------------------------------------------------------------- statistics


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (5, 10, 0.2366, 0.7634),
        (1, 20, 0.0089, 0.2361),
        (49, 50, 0.8950, 0.9965),
        (50, 100, 0.4038, 0.5962),
    ],
)
def test_wilson_interval_known_values(k: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4)
    assert hi == pytest.approx(high, abs=1e-4)


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 400).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_inverts_the_score_test(kn) -> None:
    """Bounds are where |k/n - p| / sqrt(p(1-p)/n) = z, found here by bisection."""
    k, n = kn
    z = 1.96
    phat = k / n

    def score(p: float) -> float:
        return abs(phat - p) / math.sqrt(p * (1 - p) / n) - z

    def root(a: float, b: float) -> float:  # score(a) and score(b) differ in sign
        for _ in range(200):
            m = 0.5 * (a + b)
            if (score(m) > 0) == (score(a) > 0):
                a = m
            else:
                b = m
        return 0.5 * (a + b)

    lo, hi = wilson_interval(k, n, z)
    inner = min(max(phat, 1e-15), 1 - 1e-15)
    assert lo == pytest.approx(0.0 if k == 0 else root(1e-15, inner), abs=1e-9)
    assert hi == pytest.approx(1.0 if k == n else root(inner, 1 - 1e-15), abs=1e-9)


def test_wilson_interval_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="n must"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="k must"):
        wilson_interval(11, 10)


def test_t_quantile_against_scipy() -> None:
    for conf in (0.80, 0.90, 0.95, 0.99):
        for df in [*range(1, 31), 35, 45, 55, 75, 99, 150, 300, 700, 5000, 10**6]:
            exact = stats.t.ppf((1 + conf) / 2, df)
            assert t_quantile(df, conf) == pytest.approx(exact, rel=1e-12), (conf, df)
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="confidence"):
            t_quantile(10, bad)


def test_wilson_interval_matches_scipy() -> None:
    """The closed form (z given) equals scipy's Wilson interval at the same confidence."""
    z = float(stats.norm.ppf(0.975))
    for n in (1, 2, 7, 20, 50, 333):
        for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
            ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
            assert wilson_interval(k, n, z) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_mean_interval_known_values() -> None:
    iv = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    # s = sqrt(2.5), t_{0.975,4} = 2.7764
    half = 2.7764 * math.sqrt(2.5) / math.sqrt(5)
    assert (iv.mean, iv.n) == (3.0, 5)
    assert iv.low == pytest.approx(3.0 - half, abs=1e-4)
    assert iv.high == pytest.approx(3.0 + half, abs=1e-4)
    nan_skipped = mean_interval([1.0, math.nan, 3.0])
    assert (nan_skipped.mean, nan_skipped.n) == (2.0, 2)
    single = mean_interval([7.0])
    assert single.mean == 7.0 and math.isnan(single.low) and single.n == 1
    assert mean_interval([]).n == 0 and math.isnan(mean_interval([]).mean)


def test_paired_difference_uses_pairs_both_finite() -> None:
    a = [10.0, 12.0, math.nan, 11.0]
    b = [9.0, 10.0, 8.0, math.nan]
    diff = paired_difference(a, b)
    assert (diff.mean, diff.n) == (1.5, 2)
    with pytest.raises(ValueError, match="same length"):
        paired_difference([1.0], [1.0, 2.0])


def _record(seed: int, outcome: str, **kw: Any) -> EpisodeRecord:
    base = dict(
        seed=seed,
        outcome=outcome,
        collision_with="obstacle:1" if outcome == "collision" else "",
        steps=10,
        duration=1.0,
        time_to_goal=1.0 if outcome == "success" else math.nan,
        path_length=2.0,
        path_ratio=1.1,
        min_clearance=0.5,
        velocity_change=0.3,
        jerk_rms=0.1,
        latency_mean_ms=1.0,
        latency_p95_ms=2.0,
        latency_max_ms=3.0,
        fallbacks=1,
        episode_return=1.0,
    )
    base.update(kw)
    return EpisodeRecord(**base)


def test_summarize_rates_and_success_only_means() -> None:
    records = [
        _record(0, "success", time_to_goal=4.0, path_length=10.0),
        _record(1, "success", time_to_goal=6.0, path_length=12.0),
        _record(2, "collision", path_length=1.0, latency_max_ms=9.0),
        _record(3, "timeout", path_length=3.0),
    ]
    s = summarize(records)
    assert (s.success.k, s.collision.k, s.timeout.k, s.episodes) == (2, 1, 1, 4)
    assert (s.success.low, s.success.high) == pytest.approx(wilson_interval(2, 4))
    assert s.time_to_goal.mean == 5.0 and s.time_to_goal.n == 2
    assert s.path_length.mean == 11.0  # successes only
    assert s.min_clearance.n == 4
    assert s.collisions_with == {"obstacle": 1}
    assert s.latency_max_ms == 9.0
    assert s.fallback_rate == pytest.approx(4 / 40)
    assert "success" in s.format()
    with pytest.raises(ValueError, match="records"):
        summarize([])


def test_summary_str_is_a_readable_report() -> None:
    records = [
        _record(0, "success", time_to_goal=4.0),
        _record(1, "success", time_to_goal=6.0),
        _record(2, "collision"),
        _record(3, "timeout"),
    ]
    s = summarize(records)
    text = str(s)
    assert text == s.format() and len(text.splitlines()) >= 10
    lines = {line.split("  ")[1].strip(): line for line in text.splitlines()[1:-1]}
    assert text.splitlines()[0] == "4 episodes (40 steps)"
    assert s.success.format() in lines["success"] and "Wilson 95%" in lines["success"]
    assert lines["collision"].endswith("(obstacle 1)")
    assert s.timeout.format() in lines["timeout"]
    assert f"{s.time_to_goal.format()} s" in lines["time to goal"] and "n=2" in text
    assert lines["path ratio"].endswith(s.path_ratio.format(3))
    assert f"{s.min_clearance.format(3)} m" in lines["min clearance"]
    assert "ms" in lines["act() latency"] and "max 3.00" in lines["act() latency"]
    assert lines["fallbacks"].endswith("4 (10.00% of steps)")


def test_record_round_trips_through_json() -> None:
    rec = _record(3, "collision")
    back = EpisodeRecord.from_dict(json.loads(json.dumps({**rec.to_dict(), "time_to_goal": None})))
    assert back.comparable() == pytest.approx(rec.comparable(), nan_ok=True)


# --------------------------------------------------------------------------- running


def _comparable(result) -> list[dict[str, Any]]:
    return [r.comparable() for r in result.records]


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for key in x:
            if isinstance(x[key], float) and math.isnan(x[key]):
                assert math.isnan(y[key]), key
            else:
                assert x[key] == y[key], (key, x, y)


def test_run_episode_measures_the_episode() -> None:
    env = FakeEnv()
    rec, trace = run_episode(env, FakePolicy(env), seed=4, record=True)
    # seed 4 runs into an obstacle: the record names it, and the trace shows the contact
    assert rec.outcome == trace.outcome == "collision"
    assert trace.clearance[-1] <= 0.0 < np.min(trace.clearance[:-1])
    assert rec.steps == trace.steps == len(trace.rewards)
    assert rec.path_length == pytest.approx(path_length(trace.robot_position))
    assert rec.velocity_change == pytest.approx(velocity_change_sum(trace.robot_velocity))
    assert rec.min_clearance == pytest.approx(min(np.min(trace.clearance), rec.min_clearance))
    assert rec.duration == pytest.approx(rec.steps * env.dt)
    assert rec.episode_return == pytest.approx(float(np.sum(trace.rewards)))
    assert set(TIMING_FIELDS) <= set(rec.to_dict())
    assert trace.obstacle_positions.shape == (rec.steps + 1, 2, 2)
    assert trace.planned_positions.shape == (rec.steps, 6, 2)
    assert trace.walls.shape == (2, 2, 2)
    assert trace.robot_radius == pytest.approx(0.4)


def test_outcomes_are_recognised() -> None:
    env = FakeEnv(max_steps=5)
    rec, _ = run_episode(env, FakePolicy(env), seed=0)
    assert rec.outcome == "timeout" and math.isnan(rec.time_to_goal)
    env = FakeEnv()
    rec, _ = run_episode(env, FakePolicy(env), seed=0, reset_options={"canonical": True})
    assert rec.outcome == "collision" and math.isnan(rec.time_to_goal)
    rec, _ = run_episode(env, FakePolicy(env, speed=0.5), seed=1)
    assert rec.outcome == "success"
    assert rec.time_to_goal == pytest.approx(rec.duration) == pytest.approx(rec.steps * env.dt)
    # max_steps cuts an episode short as a timeout
    rec, _ = run_episode(env, FakePolicy(env), seed=0, max_steps=3)
    assert (rec.outcome, rec.steps) == ("timeout", 3)


def test_same_seed_same_record_and_seed_plus_i() -> None:
    result = evaluate(make_policy, make_env, episodes=4, seed=10, progress=False)
    assert [r.seed for r in result.records] == [10, 11, 12, 13]
    again = evaluate(make_policy, make_env, episodes=2, seed=12, progress=False)
    _same(_comparable(again), _comparable(result)[2:])


def test_parallel_equals_serial() -> None:
    serial = evaluate(make_policy, make_env, episodes=6, seed=3, n_jobs=1, progress=False)
    parallel = evaluate(make_policy, make_env, episodes=6, seed=3, n_jobs=2, progress=False)
    _same(_comparable(parallel), _comparable(serial))
    # the episodes differ from each other, so the comparison pins each one to its seed
    assert len({(r.steps, r.fallbacks) for r in serial.records}) == 6


def test_parallel_needs_recipes_not_instances() -> None:
    env = FakeEnv()
    with pytest.raises(ValueError, match="picklable policy"):
        evaluate(FakePolicy(env), make_env, episodes=2, n_jobs=2, progress=False)
    with pytest.raises(ValueError, match="picklable env"):
        evaluate(make_policy, env, episodes=2, n_jobs=2, progress=False)


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="episodes"):
        evaluate(make_policy, make_env, episodes=0, progress=False)
    with pytest.raises(ValueError, match="n_jobs"):
        evaluate(make_policy, make_env, episodes=1, n_jobs=0, progress=False)
    with pytest.raises(ValueError, match="out_dir"):
        evaluate(make_policy, make_env, episodes=1, resume=True, progress=False)
    with pytest.raises(TypeError, match="policy_or_factory"):
        evaluate(3, make_env, episodes=1, progress=False)


def test_a_dying_worker_says_to_use_a_main_guard() -> None:
    """A worker that dies (as under a script without a __main__ guard) gives a clear error."""
    dies = functools.partial(os._exit, 3)  # the env factory kills the worker process
    with pytest.raises(RuntimeError, match=r"under `if __name__ == \"__main__\":`") as caught:
        evaluate(make_policy, dies, episodes=2, n_jobs=2, progress=False)
    assert "n_jobs=1" in str(caught.value)


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_resume_after_interruption_loses_nothing(tmp_path, n_jobs: int) -> None:
    full = evaluate(make_policy, make_env, episodes=6, seed=0, progress=False)
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="planned failure"):
        evaluate(FailingFactory(3), make_env, episodes=6, seed=0, n_jobs=n_jobs, out_dir=out,
                 progress=False)  # fmt: skip
    lines = (out / "episodes.jsonl").read_text().splitlines()
    kept = {json.loads(line)["seed"] for line in lines}
    assert 3 not in kept
    if n_jobs == 1:
        assert kept == {0, 1, 2}
    resumed = evaluate(FailingFactory(None), make_env, episodes=6, seed=0, n_jobs=n_jobs,
                       out_dir=out, resume=True, progress=False)  # fmt: skip
    _same(_comparable(resumed), _comparable(full))
    seeds = [json.loads(line)["seed"] for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert sorted(seeds) == list(range(6)), "each seed exactly once"
    # The kept episodes were not re-run: their latency figures are the first run's.
    first = {json.loads(line)["seed"]: json.loads(line) for line in lines}
    for rec in resumed.records:
        if rec.seed in first:
            assert rec.latency_mean_ms == first[rec.seed]["latency_mean_ms"]
    # csv + summary written
    csv_lines = (out / "episodes.csv").read_text().splitlines()
    assert len(csv_lines) == 7 and csv_lines[0].startswith("seed,outcome")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["summary"]["episodes"] == 6
    assert load_results(out).by_seed().keys() == set(range(6))


def test_resume_ignores_a_torn_last_line_and_rejects_another_run(tmp_path) -> None:
    out = tmp_path / "run"
    evaluate(make_policy, make_env, episodes=3, out_dir=out, progress=False)
    with (out / "episodes.jsonl").open("a") as fh:
        fh.write('{"seed": 3, "outco')  # interrupted mid-write
    again = evaluate(make_policy, make_env, episodes=5, out_dir=out, resume=True, progress=False)
    assert [r.seed for r in again.records] == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="different run"):
        evaluate(make_policy, make_env, episodes=5, out_dir=out, resume=True,
                 reset_options={"canonical": True}, progress=False)  # fmt: skip


def test_record_save_load_and_replay(tmp_path) -> None:
    result = evaluate(make_policy, make_env, episodes=2, seed=5, record=True, out_dir=tmp_path,
                      progress=False)  # fmt: skip
    trace = result.traces[5]
    path = tmp_path / "traces" / "seed_5.npz"
    assert path.exists()
    loaded = EpisodeTrace.load(path)
    for name in ("robot_position", "obstacle_positions", "actions", "planned_positions"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(trace, name))
    assert (loaded.seed, loaded.outcome, loaded.dt) == (5, trace.outcome, trace.dt)
    again = replay(loaded, FakeEnv())
    np.testing.assert_array_equal(again.robot_position, trace.robot_position)
    assert again.outcome == trace.outcome
    # Tampering with an action makes the replay diverge.
    loaded.actions[0] = -loaded.actions[0]
    with pytest.raises(ReplayError, match="diverged"):
        replay(loaded, FakeEnv())
    # A resumed recorded run reloads the traces.
    resumed = evaluate(make_policy, make_env, episodes=2, seed=5, record=True,
                       out_dir=tmp_path, resume=True, progress=False)  # fmt: skip
    np.testing.assert_array_equal(resumed.traces[6].actions, result.traces[6].actions)


def test_trace_save_requires_npz(tmp_path) -> None:
    env = FakeEnv()
    _, trace = run_episode(env, FakePolicy(env), seed=1, record=True)
    with pytest.raises(ValueError, match="npz"):
        trace.save(tmp_path / "x.txt")


# --------------------------------------------------------------------------- real env


def test_real_env_parallel_equals_serial_and_replays() -> None:
    kwargs = dict(episodes=3, seed=20, progress=False, record=True)
    serial = evaluate("vo", "vo_gym/SCurve-v1", n_jobs=1, **kwargs)
    parallel = evaluate("vo", "vo_gym/SCurve-v1", n_jobs=2, **kwargs)
    _same(_comparable(parallel), _comparable(serial))
    for s in (20, 21, 22):
        np.testing.assert_array_equal(parallel.traces[s].actions, serial.traces[s].actions)
    env = gym.make("vo_gym/SCurve-v1")
    again = replay(serial.traces[21], env)
    np.testing.assert_array_equal(again.robot_position, serial.traces[21].robot_position)
    rec = serial.records[1]
    assert rec.fallbacks == parallel.records[1].fallbacks <= rec.steps and rec.path_ratio > 0.5
    assert rec.min_clearance == pytest.approx(float(np.min(serial.traces[21].clearance)))


def test_recording_vo_mpc_with_nothing_in_sight() -> None:
    """A VO-MPC forecast of no obstacles (all out of sensor range) records as empty."""
    env = gym.make("vo_gym/Crossing-v1", sensor_range=1.0, max_episode_steps=30)
    rec, trace = run_episode(env, planners.make("vo-mpc", env), seed=2, record=True)
    assert rec.steps == len(trace.actions) > 0
    assert trace.forecast_positions is not None and trace.forecast_positions.shape[-1] == 2


def test_claim_1_takes_the_wilson_lower_bound_not_the_point_estimate() -> None:
    from vo_gym.evaluation.stats import Rate
    from vo_gym.experiments.seed import SUCCESS_TARGET, claim1_holds

    assert SUCCESS_TARGET == 0.98
    assert not claim1_holds(Rate.of(50, 50), True)  # 100% but the bound is 92.9%
    assert claim1_holds(Rate.of(200, 200), True)  # bound 98.1%
    assert not claim1_holds(Rate.of(199, 200), True)  # bound 97.2%
    assert not claim1_holds(Rate.of(200, 200), False)  # canonical instance not solved


# --------------------------------------------------------------------------- stats edges
# (pinned by mutation testing: tests/studies/mutation.py vo_gym/evaluation/stats.py)


def test_interval_format_digits_and_undefined_cases() -> None:
    iv = Interval(1.23456, 1.0, 1.5, 3)
    assert iv.format() == "1.23 ± 0.25" and iv.format(3) == "1.235 ± 0.250"
    assert Interval(2.0, math.nan, math.nan, 1).format() == "2.00"  # no spread with n = 1
    assert Interval(math.nan, math.nan, math.nan, 0).format() == "–"
    assert Interval(0.0, math.nan, math.nan, 0).format() == "–"  # n = 0 wins over the mean
    assert Interval(math.inf, 0.0, 1.0, 2).format() == "–"  # a non-finite mean too


def test_rate_format_in_percent_with_its_wilson_bounds() -> None:
    assert Rate.of(48, 50).format() == "96.0% [86.5, 98.9]"
    assert Rate.of(0, 10).format() == "0.0% [0.0, 27.8]"
    assert Rate.of(10, 10).format() == "100.0% [72.2, 100.0]"


def test_paired_difference_flattens_drops_missing_pairs_and_takes_the_confidence() -> None:
    # None (a missing time, as loaded from JSON) is NaN: that pair is left out
    d = paired_difference([1.0, None, 3.0, 2.0], [0.5, 1.0, 1.0, 1.0])
    assert (d.n, d.mean) == (3, pytest.approx(7 / 6))
    assert d.low == pytest.approx(-0.7306248501317132) and d.high == pytest.approx(3.06395818346)
    assert paired_difference([[1.0, 3.0], [2.0, 4.0]], [0.0, 1.0, 1.0, 2.0]).n == 4
    assert paired_difference([0.0, 1.0, 1.0, 2.0], [[1.0, 3.0], [2.0, 4.0]]).n == 4
    assert paired_difference([0.5, 1.0, 1.0, 1.0], [1.0, None, 3.0, 2.0]).mean == -d.mean
    narrow = paired_difference([1.0, 3.0, 2.0], [0.5, 1.0, 1.0], 0.5)
    assert (narrow.low, narrow.high) == pytest.approx((0.8066255167551188, 1.5267078165782146))
    with pytest.raises(ValueError, match="same length"):
        paired_difference([1.0, 2.0], [1.0])
