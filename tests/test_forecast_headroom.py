"""docs/diagnostics/forecast_headroom.py: the recorded futures are the people's real ones."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _scripts import load_diagnostic

import planners
import vo_gym  # noqa: F401  (registers the ids)

pytest.importorskip("pyrvo")


@pytest.fixture(scope="module")
def headroom():
    return load_diagnostic("forecast_headroom")


def test_recorded_futures_are_where_the_people_go_whatever_the_robot_does(headroom) -> None:
    env = gym.make("vo_gym/Crowd-v1")
    obs, _ = env.reset(seed=3)
    futures = headroom.record_futures(env, seconds=5.0)
    policy = planners.make("vo", env)
    policy.reset(seed=3)
    dt = env.unwrapped.config.dt
    ids = np.arange(len(env.unwrapped.world_state()["obstacle_ids"]))
    for k in range(1, 12):
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        ws = env.unwrapped.world_state()
        pos, _ = futures.at(np.array([k * dt]), ids)
        _, vel = futures.at(np.array([(k - 1) * dt]), ids)  # the velocity from k-1 to k
        assert np.array_equal(pos[:, 0], ws["obstacle_positions"])
        assert np.array_equal(vel[:, 0], ws["obstacle_velocities"])
        if terminated or truncated:
            break
    # between two steps a person is on the segment joining them
    mid, _ = futures.at(np.array([2.5 * dt]), ids)
    assert np.allclose(mid[:, 0], 0.5 * (futures.positions[2] + futures.positions[3]))
    with pytest.raises(ValueError, match="robot_visible"):
        seen = gym.make("vo_gym/Crowd-v1", robot_visible=True)
        seen.reset(seed=3)
        headroom.record_futures(seen)


def test_true_forecast_keeps_or_drops_the_uncertainty(headroom) -> None:
    env = gym.make("vo_gym/Crowd-v1")
    obs, _ = env.reset(seed=4)
    policy = planners.make("vo-mpc", env)
    policy.reset(seed=4)
    futures = headroom.record_futures(env, seconds=10.0)
    for _ in range(4):
        obs, *_ = env.step(policy.act(obs))
    own = policy.tracker.forecast(8, dt=0.25)
    now = env.unwrapped._episode.time
    kept = headroom.true_forecast(own, now, futures, certain=False)
    sure = headroom.true_forecast(own, now, futures, certain=True)
    truth, _ = futures.at(now + 0.25 * np.arange(9), own.ids)
    assert np.array_equal(kept.positions, truth) and np.array_equal(sure.positions, truth)
    assert np.array_equal(kept.sigma, own.sigma) and np.array_equal(
        kept.inflated_radii, own.inflated_radii
    )
    assert not sure.sigma.any() and np.array_equal(sure.inflated_radii[:, -1], own.radii)
