"""RL on the native vector env: SB3's VecEnv adapter trains exactly as DummyVecEnv does."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.rl, pytest.mark.xdist_group("rl")]

CROSSING = "vo_gym/Crossing-v1"
MODELS = Path(__file__).resolve().parents[1] / "planners" / "models"
TINY_PPO = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "policy_kwargs": {"net_arch": [32]}}


def ppo_weights(venv, steps: int) -> tuple[np.ndarray, object]:
    """Train PPO (seed 3, the tiny recipe, VecNormalize) for ``steps``; its parameters."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(VecMonitor(venv, info_keywords=("is_success",)), gamma=0.99)
    model = PPO("MlpPolicy", venv, seed=3, device="cpu", verbose=0, **TINY_PPO)
    model.learn(steps)
    params = torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()
    return params.copy(), venv


def test_same_ppo_run_on_dummy_and_native_ends_with_the_same_weights() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from vo_gym.rl.environments import make_training_env
    from vo_gym.rl.native import NativeVecEnv

    kwargs = {"max_episode_steps": 40}  # many episode ends: resets and truncation bootstraps
    dummy = DummyVecEnv([lambda: make_training_env(CROSSING, kwargs)] * 4)
    a, va = ppo_weights(dummy, 1536)
    b, vb = ppo_weights(NativeVecEnv(CROSSING, 4, kwargs), 1536)
    assert np.array_equal(a, b)
    assert np.array_equal(va.obs_rms.mean, vb.obs_rms.mean)
    assert np.array_equal(va.ret_rms.var, vb.ret_rms.var)
    assert va.venv.episode_count == vb.venv.episode_count > 20


def test_native_steps_like_dummy_with_infos_and_terminal_observations() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from vo_gym.rl.environments import make_training_env
    from vo_gym.rl.native import NativeVecEnv

    kwargs = {"max_episode_steps": 15}
    dummy = DummyVecEnv([lambda: make_training_env("vo_gym/SCurve-v1", kwargs)] * 3)
    native = NativeVecEnv("vo_gym/SCurve-v1", 3, kwargs)
    for venv in (dummy, native):
        venv.seed(7)
    assert np.array_equal(dummy.reset(), native.reset())
    assert native.reset_infos == dummy.reset_infos
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(40):
        actions = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        dummy.step_async(actions)
        native.step_async(actions)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = dummy.step_wait(), native.step_wait()
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2)
        assert r1.dtype == r2.dtype and o1.dtype == o2.dtype
        for x, y in zip(i1, i2, strict=True):
            assert set(x) == set(y)
            for key in x:
                if key == "terminal_observation":
                    assert np.array_equal(x[key], y[key])
                else:
                    assert x[key] == y[key], key
        assert native.reset_infos == dummy.reset_infos
        ends += int(d1.sum())
    assert ends >= 6
    assert native.get_attr("encoder")[0].size == native.observation_space.shape[0]
    assert native.env_is_wrapped(object) == [False] * 3
    with pytest.raises(ValueError, match="bypass the batch"):
        native.env_method("step", actions[0])


def test_native_refuses_an_id_without_a_vector_env() -> None:
    pytest.importorskip("stable_baselines3")
    from vo_gym.rl.native import NativeVecEnv

    with pytest.raises(ValueError, match="has no native vector env"):
        NativeVecEnv("vo_gym/Replay-v1", 2)


def test_train_with_native_vec_env_and_eval_callback(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import json

    from vo_gym.rl import train

    path = train(
        "ppo", CROSSING, 512, n_envs=4, seed=1, out_dir=tmp_path, progress=False,
        eval_freq=256, eval_episodes=2, checkpoint_freq=0, hyperparameters=TINY_PPO,
        vec_env="native", env_kwargs={"max_episode_steps": 30}, command="pytest",
    )  # fmt: skip
    assert path.is_file()
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["vec_env"] == "NativeVecEnv"
    evaluations = np.load(tmp_path / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [256, 512]  # EvalCallback ran twice
    assert (tmp_path / "best_model.zip").is_file()


def test_shipped_model_acts_on_native_observations() -> None:
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from vo_gym.rl.environments import make_training_env
    from vo_gym.rl.native import NativeVecEnv

    zip_path = MODELS / "ppo-attention_Crossing-v1.zip"
    stats = MODELS / "ppo-attention_Crossing-v1_vecnormalize.pkl"
    if not zip_path.is_file():
        pytest.skip("no shipped Crossing model")
    model = PPO.load(zip_path, device="cpu")
    native = VecNormalize.load(str(stats), NativeVecEnv(CROSSING, 2))
    dummy = VecNormalize.load(str(stats), DummyVecEnv([lambda: make_training_env(CROSSING)] * 2))
    for venv in (native, dummy):
        venv.training = False
        venv.seed(10_000)
    o1, o2 = native.reset(), dummy.reset()
    for _ in range(30):
        a1, _ = model.predict(o1, deterministic=True)
        a2, _ = model.predict(o2, deterministic=True)
        assert np.array_equal(a1, a2)
        o1 = native.step(a1)[0]
        o2 = dummy.step(a2)[0]
        assert np.array_equal(o1, o2)
