"""The core on the installed gymnasium: 1.4 in the main venv, 1.2.2 in the RLlib one.

``ray[rllib]`` 2.61 pins ``gymnasium==1.2.2``; ``make rllib-smoke`` runs this file there
too (``.venv-rllib``), so what the RLlib example relies on (registration, ``gym.make``,
the env checker, the native vector env through ``make_vec`` with its next-step and
same-step autoreset, the flat encoding, the planners) is checked on both versions. Needs
nothing beyond the core and pytest.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _same import assert_same
from gymnasium.utils.env_checker import check_env

import planners
import vo_gym
from envs.rl_wrappers import RobotCentricObservation, RobotCentricVectorObservation
from envs.vector import VECTOR_IDS, VoGymVectorEnv

MODES = {
    "next-step": gym.vector.AutoresetMode.NEXT_STEP,
    "same-step": gym.vector.AutoresetMode.SAME_STEP,
}


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split(".")[:2])


def test_the_installed_gymnasium_is_one_the_core_declares() -> None:
    assert _version(gym.__version__) >= (1, 2), gym.__version__


@pytest.mark.parametrize("env_id", ["vo_gym/SCurve-v1", "vo_gym/Crossing-v1"])
def test_gymnasium_env_checker_passes(env_id: str) -> None:
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", VECTOR_IDS)
def test_make_vec_gives_the_native_env_with_syncs_episodes(env_id: str) -> None:
    """``make_vec(..., "vector_entry_point")`` is the native env (what RLlib's env runner
    builds) and steps the same episodes as gymnasium's SyncVectorEnv, through its
    next-step autoreset (a 30-step limit, so every copy truncates and restarts)."""
    n, limit = 3, 30
    # Crowd-v1's default ORCA people need pyrvo (the [crowd] extra, not in the RLlib venv)
    kwargs = {"people": "social_force"} if env_id == "vo_gym/Crowd-v1" else {}
    native = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        max_episode_steps=limit,
        **kwargs,
    )
    sync = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="sync", max_episode_steps=limit, **kwargs
    )
    assert isinstance(native.unwrapped, VoGymVectorEnv)
    rng = np.random.default_rng(3)
    try:
        ours, theirs = native.reset(seed=7), sync.reset(seed=7)
        assert_same(ours[0], theirs[0])
        restarts = 0
        for _ in range(2 * limit + 5):
            action = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            ours, theirs = native.step(action), sync.step(action)
            for a, b in zip(ours[:4], theirs[:4], strict=True):
                assert_same(a, b)
            restarts += int(np.sum(ours[2] | ours[3]))
        assert restarts >= n
    finally:
        native.close()
        sync.close()


@pytest.mark.parametrize("mode", sorted(MODES))
def test_the_vector_encoding_is_the_single_envs(mode: str) -> None:
    """Row i of :class:`RobotCentricVectorObservation` is copy i's
    :class:`RobotCentricObservation` vector, bit for bit (final observations too)."""
    env_id, n, limit = "vo_gym/Crossing-v1", 2, 20
    native = RobotCentricVectorObservation(
        gym.make_vec(
            env_id,
            num_envs=n,
            vectorization_mode="vector_entry_point",
            max_episode_steps=limit,
            autoreset_mode=mode,
        )
    )
    single = gym.vector.SyncVectorEnv(
        [lambda: RobotCentricObservation(gym.make(env_id, max_episode_steps=limit))] * n,
        autoreset_mode=MODES[mode],
    )
    assert native.single_observation_space == single.single_observation_space
    assert native.observation_space.shape == (n, native.encoder.size)
    rng = np.random.default_rng(0)
    finals = 0
    try:
        a, b = native.reset(seed=11), single.reset(seed=11)
        assert_same(a[0], b[0])
        for _ in range(2 * limit + 2):
            action = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            a, b = native.step(action), single.step(action)
            for x, y in zip(a[:4], b[:4], strict=True):
                assert_same(x, y)
            if "final_obs" in b[4]:
                mask = b[4]["_final_obs"]
                assert_same(a[4]["_final_obs"], mask)
                for i in np.flatnonzero(mask):
                    assert_same(a[4]["final_obs"][i], b[4]["final_obs"][i])
                    finals += 1
        assert finals >= n if mode == "same-step" else finals == 0
    finally:
        native.close()
        single.close()


def test_the_vector_encoding_refuses_other_envs() -> None:
    cartpole = gym.make_vec("CartPole-v1", num_envs=1, vectorization_mode="sync")
    encoded = RobotCentricVectorObservation(
        gym.make_vec("vo_gym/Crossing-v1", num_envs=1, vectorization_mode="vector_entry_point")
    )
    for env in (cartpole, encoded):
        with pytest.raises(ValueError, match="vector env of vo_gym copies"):
            RobotCentricVectorObservation(env)
        env.close()


@pytest.mark.parametrize("name", ["vo", "vo-mpc"])
def test_a_planner_drives_an_episode(name: str) -> None:
    env = gym.make("vo_gym/Crossing-v1", max_episode_steps=15)
    policy = planners.make(name, env)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    for _ in range(15):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        assert np.isfinite(reward) and "rewards" in info
        if terminated or truncated:
            break
    assert terminated or truncated
    env.close()


def test_every_id_is_registered() -> None:
    gym.register_envs(vo_gym)
    assert set(vo_gym.ENV_IDS) <= set(gym.registry)
