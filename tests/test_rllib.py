"""The RLlib example trains PPO on vo_gym/Crossing-v1 with 2 env runners and saves a checkpoint.

Runs in the RLlib venv only (``make rllib-smoke``: ``ray[rllib]`` pins
``gymnasium==1.2.2``, the main venv runs 1.4). Elsewhere ``ray.rllib`` does not import
and the module skips, saying where it runs (not through ``pytest.importorskip``, whose
skip ``tests/conftest.py`` turns into a failure in CI).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

try:
    from ray.rllib.algorithms.ppo import PPOConfig  # noqa: F401 - the skip's condition
except ImportError as error:  # the main venv: ray without rllib's dependencies
    pytest.skip(
        f"ray[rllib] is not installed here ({error}); `make rllib-smoke` runs this file "
        "in its own venv",
        allow_module_level=True,
    )

from vo_gym.rl.rllib_example import RLlibSettings, build_config, make_rllib_env, train_rllib

pytestmark = [pytest.mark.rllib, pytest.mark.slow]

SMOKE = RLlibSettings(
    env_kwargs={"max_episode_steps": 100},  # episodes end within an iteration
    num_env_runners=2,
    num_envs_per_env_runner=4,
    train_batch_size=1000,
    minibatch_size=250,
    num_epochs=2,
    iterations=2,
)
"""Two iterations of 1000 env steps: 2 runners x 4 copies x 125 steps each."""


def test_the_env_creator_gives_the_encoded_native_vector_env() -> None:
    from envs.vector import CrossingVectorEnv

    venv = make_rllib_env({"env_id": "vo_gym/Crossing-v1", "num_envs": 3})
    single = make_rllib_env({"env_id": "vo_gym/Crossing-v1"})
    try:
        assert isinstance(venv.unwrapped, CrossingVectorEnv) and venv.num_envs == 3
        assert venv.single_observation_space == single.observation_space
        obs, _ = venv.reset(seed=0)
        assert obs.shape == (3, *single.observation_space.shape)
    finally:
        venv.close()
        single.close()


def test_the_config_has_two_env_runners_on_the_native_vector_env() -> None:
    config = build_config(SMOKE)
    assert config.num_env_runners == 2
    assert config.enable_env_runner_and_connector_v2 and config.enable_rl_module_and_learner
    assert str(getattr(config.gym_env_vectorize_mode, "value", "")) == "vector_entry_point"
    with pytest.raises(ValueError, match="vectorize_mode"):
        build_config(RLlibSettings(vectorize_mode="threads"))


def test_ppo_trains_a_few_thousand_steps_and_writes_a_checkpoint(tmp_path: Path) -> None:
    run = train_rllib(SMOKE, tmp_path / "run")
    assert run.checkpoint.is_dir() and (run.checkpoint / "rllib_checkpoint.json").is_file()
    assert run.runner_envs == [("CrossingVectorEnv", 4)] * 2  # the native vector env
    assert [r.iteration for r in run.iterations] == [1, 2]
    steps = [r.env_steps for r in run.iterations]
    assert 0 < steps[0] < steps[1] and steps[1] >= SMOKE.train_batch_size * 2
    last = run.iterations[-1]
    assert last.episodes > 0
    assert math.isfinite(last.episode_return_mean) and math.isfinite(last.episode_len_mean)
    assert 0 < last.episode_len_mean <= 100


def test_the_command_line_runs(tmp_path: Path) -> None:
    """``python -m vo_gym.rl.rllib_example`` with one iteration: exit 0 and a checkpoint."""
    out = tmp_path / "cli"
    done = subprocess.run(
        [sys.executable, "-m", "vo_gym.rl.rllib_example", "--out", str(out),
         "--iterations", "1", "--train-batch", "400", "--minibatch", "200", "--epochs", "1",
         "--envs-per-runner", "2", "--max-episode-steps", "50"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert (out / "checkpoint" / "rllib_checkpoint.json").is_file()
    assert "iteration 1:" in done.stderr and "checkpoint saved to" in done.stderr
