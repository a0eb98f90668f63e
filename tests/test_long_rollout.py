"""A long random rollout: no drift, no leak, physically sane."""

from __future__ import annotations

import gc
import math

import gymnasium as gym
import numpy as np
import pytest

import vo_gym  # noqa: F401  (registers the ids: this file may run alone)

psutil = pytest.importorskip("psutil")


@pytest.mark.slow
def test_100k_random_steps_no_leak_no_drift() -> None:
    env = gym.make("vo_gym/Irregular-v1")
    env.reset(seed=0)
    env.action_space.seed(0)
    spec = env.unwrapped.control_spec
    proc = psutil.Process()
    rss = []
    episodes = 0
    max_speed = 0.0
    for step in range(100_000):
        obs, reward, term, trunc, _info = env.step(env.action_space.sample())
        robot = obs["robot"]
        speed = math.hypot(robot[2], robot[3])
        max_speed = max(max_speed, speed)
        assert np.all(np.isfinite(robot)) and math.isfinite(reward)
        # wheels within their limits
        assert abs(robot[8]) <= spec.robot.max_wheel_speed + 1e-6
        assert abs(robot[9]) <= spec.robot.max_wheel_speed + 1e-6
        if term or trunc:
            episodes += 1
            env.reset()
        if step % 10_000 == 9_999:
            gc.collect()
            rss.append(proc.memory_info().rss)
    # "energy": the robot never moves faster than its top speed
    assert max_speed <= spec.max_speed + 1e-5
    # the obstacles' speeds stay within their model's bound (OU with speed limit)
    ws = env.unwrapped.world_state()
    assert np.all(np.linalg.norm(ws["obstacle_velocities"], axis=1) <= 1.2 + 1e-9)
    assert episodes > 100
    # memory: after warm-up, growth below 20 MB over 80k steps
    assert rss[-1] - rss[1] < 20 * 2**20, [r / 2**20 for r in rss]
