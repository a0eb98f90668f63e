"""Issue #13 D12: a planner refuses a NaN/inf robot state or goal with a ValueError
naming the observation field (VO used to raise ZeroDivisionError)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import planners
import vo_gym  # noqa: F401  (registers the ids)
from vo_gym.interface import ROBOT_FIELDS

PLANNERS = ["vo", "vo-mpc", "orca"]
BAD = [np.nan, np.inf, -np.inf]
ROBOT_SLOTS = {name: ROBOT_FIELDS.index(name) for name in ("x", "y", "vx", "vy")}


@pytest.fixture(scope="module")
def env_and_obs():
    env = gym.make("vo_gym/SCurve-v1")
    obs, _ = env.reset(seed=0)
    yield env, obs
    env.close()


def _spoiled(obs: dict[str, np.ndarray], key: str, index: int, value: float):
    bad = {k: np.array(v, copy=True) for k, v in obs.items()}
    bad[key] = bad[key].astype(np.float64)
    bad[key][index] = value
    return bad


@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("field", list(ROBOT_SLOTS))
@pytest.mark.parametrize("value", BAD)
def test_non_finite_robot_state_is_refused_naming_obs_robot(env_and_obs, name, field, value):
    env, obs = env_and_obs
    policy = planners.make(name, env)
    policy.reset(seed=0)
    with pytest.raises(ValueError, match=r"obs\['robot'\]") as caught:
        policy.act(_spoiled(obs, "robot", ROBOT_SLOTS[field], value))
    assert field in str(caught.value)


@pytest.mark.parametrize("name", PLANNERS)
@pytest.mark.parametrize("index", [0, 1])
@pytest.mark.parametrize("value", BAD)
def test_non_finite_goal_is_refused_naming_obs_goal(env_and_obs, name, index, value):
    env, obs = env_and_obs
    policy = planners.make(name, env)
    policy.reset(seed=0)
    with pytest.raises(ValueError, match=r"obs\['goal'\]"):
        policy.act(_spoiled(obs, "goal", index, value))


def test_vo_on_a_nan_position_raises_value_error_not_zero_division(env_and_obs) -> None:
    env, obs = env_and_obs
    policy = planners.make("vo", env)
    policy.reset(seed=0)
    with pytest.raises(ValueError, match=r"obs\['robot'\] must be finite"):
        policy.act(_spoiled(obs, "robot", 0, np.nan))


@pytest.mark.parametrize("name", PLANNERS)
def test_finite_observations_still_plan(env_and_obs, name) -> None:
    env, obs = env_and_obs
    policy = planners.make(name, env)
    policy.reset(seed=0)
    action = policy.act(obs)
    assert env.action_space.contains(action)
    assert policy.steps == 1


def test_a_refused_observation_takes_no_step(env_and_obs) -> None:
    env, obs = env_and_obs
    policy = planners.make("vo-mpc", env)
    policy.reset(seed=0)
    with pytest.raises(ValueError):
        policy.act(_spoiled(obs, "goal", 0, np.inf))
    assert policy.steps == 0 and policy.total_fallbacks == 0
