"""The crowd-aware features extractor (vo_gym.rl.attention) and ``--policy attention``."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vo_gym  # noqa: F401  (registers the ids)
from envs.config import RewardWeights
from vo_gym.cli import main
from vo_gym.encoding import OBSTACLE_FEATURES, ROBOT_FEATURES, encoded_size
from vo_gym.rl.hyperparameters import (
    POLICIES,
    default_hyperparameters,
    read_hyperparameters,
    reward_weights_used,
)

CROSSING = "vo_gym/Crossing-v1"
CROWD_KWARGS = {"robot_model": "holonomic", "rules": "crowdnav", "max_obstacles": 5}
TINY_PPO = {"n_steps": 128, "batch_size": 64, "n_epochs": 2}
TINY_SAC = {"buffer_size": 1000, "learning_starts": 64, "batch_size": 32}

# --------------------------------------------------------------------------- hyperparameters


def test_hyperparameters_files_hold_the_values_train_used_before() -> None:
    ppo = default_hyperparameters("ppo")
    assert ppo == {
        "n_steps": 1024, "batch_size": 256, "n_epochs": 10, "learning_rate": 3e-4,
        "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0,
        "policy_kwargs": {"net_arch": [64, 64]},
    }  # fmt: skip
    off_policy = {
        "buffer_size": 200_000, "learning_starts": 1000, "batch_size": 256,
        "learning_rate": 3e-4, "gamma": 0.99, "train_freq": 1, "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [256, 256]},
    }  # fmt: skip
    assert default_hyperparameters("sac") == off_policy
    assert default_hyperparameters("td3") == {**off_policy, "action_noise_std": 0.1}
    assert all(isinstance(v, int) for k, v in ppo.items() if k in ("n_steps", "batch_size"))
    att = default_hyperparameters("ppo", policy="attention")
    assert {k: v for k, v in att.items() if k != "policy_kwargs"} == {
        k: v for k, v in ppo.items() if k != "policy_kwargs"
    }
    assert att["policy_kwargs"] == {
        "net_arch": [64, 64],
        "features_extractor_kwargs": {
            "robot_sizes": [32], "embed_sizes": [64, 32], "attention_sizes": [32],
            "feature_sizes": [32], "pairwise": True,
        },
    }  # fmt: skip
    # a fresh copy each call: editing one does not leak into the next
    att["policy_kwargs"]["net_arch"].append(1)
    assert default_hyperparameters("ppo", policy="attention")["policy_kwargs"]["net_arch"] == [
        64,
        64,
    ]
    with pytest.raises(ValueError, match="policy"):
        default_hyperparameters("ppo", policy="transformer")


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_hyperparameters_file_documents_the_reward_weights(algo: str) -> None:
    assert reward_weights_used(algo) == asdict(RewardWeights())
    data = read_hyperparameters(algo)
    assert set(data) == {"algorithm", "policy", "reward_weights"}
    assert set(data["policy"]) == set(POLICIES)
    for env_id in (CROSSING, "vo_gym/SCurve-v1", "vo_gym/Crowd-v1"):
        env = gym.make(env_id)
        assert asdict(env.unwrapped.config.reward_weights) == reward_weights_used(algo)
        env.close()


# --------------------------------------------------------------------------- the extractor


def _space(k: int) -> gym.spaces.Box:
    return gym.spaces.Box(-10.0, 10.0, (encoded_size(k),), np.float32)


def _observations(rng: np.random.Generator, batch: int, k: int, real: np.ndarray) -> np.ndarray:
    """Random encoded observations; ``real`` (batch, k) bool says which rows are filled."""
    obs = rng.uniform(-2.0, 2.0, (batch, encoded_size(k))).astype(np.float32)
    rows = obs[:, ROBOT_FEATURES:].reshape(batch, k, OBSTACLE_FEATURES)
    # filled rows carry a positive mask entry, empty ones a non-positive one (as behind
    # VecNormalize); the values are arbitrary otherwise
    rows[..., -1] = np.where(
        real, rng.uniform(0.01, 3.0, real.shape), -rng.uniform(0, 3, real.shape)
    )
    return obs


def _extractor(k: int = 10, seed: int = 0, **kwargs):
    torch = pytest.importorskip("torch")
    from vo_gym.rl.attention import CrowdAttention

    torch.manual_seed(seed)
    return torch, CrowdAttention(_space(k), **kwargs)


def test_extractor_sizes_and_parameter_count() -> None:
    torch, net = _extractor()
    assert net.features_dim == 64 and net.slots == 10
    assert sum(p.numel() for p in net.parameters()) == 7265  # as ppo.toml states
    out = net(torch.zeros(5, 86))
    assert out.shape == (5, 64) and out.dtype == torch.float32
    _, small = _extractor(k=5, robot_sizes=[8], embed_sizes=[16], feature_sizes=[4, 6])
    assert small.features_dim == 14 and small.slots == 5
    assert small(torch.zeros(2, 51)).shape == (2, 14)
    _, alone = _extractor(pairwise=False)
    # the per-obstacle MLP then sees the 6 obstacle features only
    assert alone.embed_net[0].in_features == OBSTACLE_FEATURES - 1


def test_extractor_rejects_a_space_that_is_not_the_encoding() -> None:
    pytest.importorskip("torch")
    from vo_gym.rl.attention import CrowdAttention

    for space in (
        gym.spaces.Box(-1, 1, (20,), np.float32),
        gym.spaces.Box(-1, 1, (16,), np.float32),
        gym.spaces.Box(-1, 1, (86, 2), np.float32),
        gym.spaces.Discrete(3),
    ):
        with pytest.raises(ValueError, match="observation_space"):
            CrowdAttention(space)
    with pytest.raises(ValueError, match="embed_sizes"):
        CrowdAttention(_space(10), embed_sizes=[])


def _reference(net, obs: np.ndarray) -> np.ndarray:
    """The extractor's output by a plain loop over the real slots of each observation."""
    import torch

    out = []
    with torch.no_grad():
        for x in torch.as_tensor(obs):
            robot = x[:ROBOT_FEATURES]
            rows = x[ROBOT_FEATURES:].reshape(-1, OBSTACLE_FEATURES)
            real = [row for row in rows if row[-1] > 0]
            pooled = torch.zeros(net.feature_net[-2].out_features)
            if real:
                e = [net.embed_net(torch.cat([row[:-1], robot])) for row in real]
                mean = sum(e) / len(e)
                scores = [float(net.score_net(torch.cat([ei, mean]))) for ei in e]
                top = max(scores)
                w = [math.exp(s - top) for s in scores]
                for wi, ei in zip(w, e, strict=True):
                    pooled = pooled + wi / sum(w) * net.feature_net(ei)
            out.append(torch.cat([net.robot_net(robot), pooled]).numpy())
    return np.stack(out)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 12))
def test_extractor_matches_a_loop_over_the_real_slots(seed: int, k: int) -> None:
    torch, net = _extractor(k=k, seed=seed % 1000)
    rng = np.random.default_rng(seed)
    real = rng.random((6, k)) < rng.random()
    obs = _observations(rng, 6, k, real)
    with torch.no_grad():
        features, weights = net.attend(torch.as_tensor(obs))
    np.testing.assert_allclose(features.numpy(), _reference(net, obs), rtol=1e-5, atol=1e-5)
    w = weights.numpy()
    assert np.all(w[~real] == 0.0)
    np.testing.assert_allclose(w.sum(axis=1), real.any(axis=1).astype(float), atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_extractor_is_invariant_to_the_order_of_the_slots(seed: int) -> None:
    torch, net = _extractor(seed=seed % 1000)
    rng = np.random.default_rng(seed)
    k = 10
    real = rng.random((4, k)) < 0.6
    obs = _observations(rng, 4, k, real)
    shuffled = obs.copy()
    for b in range(4):  # any order of the rows: real ones among each other and the empties
        rows = shuffled[b, ROBOT_FEATURES:].reshape(k, OBSTACLE_FEATURES)
        rows[:] = rows[rng.permutation(k)]
    with torch.no_grad():
        a = net(torch.as_tensor(obs)).numpy()
        b = net(torch.as_tensor(shuffled)).numpy()
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_empty_slots_have_no_effect(seed: int) -> None:
    torch, net = _extractor(seed=seed % 1000)
    rng = np.random.default_rng(seed)
    k = 10
    real = rng.random((4, k)) < 0.5
    real[0] = False  # one all-empty observation
    obs = _observations(rng, 4, k, real)
    other = obs.copy()
    rows = other[:, ROBOT_FEATURES:].reshape(4, k, OBSTACLE_FEATURES)
    noise = rng.uniform(-10.0, 10.0, rows.shape).astype(np.float32)
    noise[..., -1] = -rng.uniform(0.0, 10.0, real.shape)  # still empty
    rows[~real] = noise[~real]
    with torch.no_grad():
        a = net(torch.as_tensor(obs))
        b = net(torch.as_tensor(other))
    assert torch.equal(a, b)  # bit for bit
    assert torch.isfinite(a).all()
    # with no real slot the crowd feature is zero and the robot feature is untouched
    assert torch.equal(a[0, 32:], torch.zeros(32))
    with torch.no_grad():
        robot = net.robot_net(torch.as_tensor(obs[:, :ROBOT_FEATURES]))
    assert torch.equal(a[0, :32], robot[0])


def test_gradient_reaches_every_parameter() -> None:
    torch, net = _extractor()
    rng = np.random.default_rng(1)
    real = np.zeros((8, 10), dtype=bool)
    real[:, :4] = True  # several real slots, so the scores matter
    real[0] = False
    obs = torch.as_tensor(_observations(rng, 8, 10, real))
    net(obs).square().sum().backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


def test_real_slots_survive_vecnormalize() -> None:
    """Behind VecNormalize (PPO) a filled row's mask entry stays positive and an empty
    one's non-positive, also for a column that is always filled or always empty."""
    torch = pytest.importorskip("torch")
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from vo_gym.rl import make_training_env
    from vo_gym.rl.attention import MASK_COLUMN, CrowdAttention

    venv = VecNormalize(DummyVecEnv([lambda: make_training_env(CROSSING)]), norm_reward=False)
    raw = []
    venv.reset()
    raw.append(venv.get_original_obs()[0])
    for _ in range(150):
        venv.step(np.array([venv.action_space.sample()]))
        raw.append(venv.get_original_obs()[0])
    raw = np.stack(raw)
    # make slot 0 always filled and slot 9 always empty, as on a busy or a sparse scene
    rng = np.random.default_rng(0)
    synthetic = _observations(rng, 400, 10, rng.random((400, 10)) < 0.5)
    cols = synthetic[:, ROBOT_FEATURES:].reshape(400, 10, OBSTACLE_FEATURES)
    cols[..., -1] = (rng.random((400, 10)) < 0.5).astype(np.float32)
    cols[:, 0, -1], cols[:, 9, -1] = 1.0, 0.0
    venv.obs_rms.update(synthetic.astype(np.float64))
    net = CrowdAttention(_space(10))
    for batch in (raw, synthetic):
        normed = venv.normalize_obs(batch)
        mask = batch[:, ROBOT_FEATURES:].reshape(len(batch), 10, -1)[..., MASK_COLUMN] > 0.5
        got = normed[:, ROBOT_FEATURES:].reshape(len(batch), 10, -1)[..., MASK_COLUMN] > 0.0
        assert np.array_equal(got, mask)
        with torch.no_grad():
            w = net.attend(torch.as_tensor(normed))[1].numpy()
        assert np.array_equal(w > 0, mask)
    venv.close()


# --------------------------------------------------------------------------- training


@pytest.mark.rl
def test_ppo_attention_trains_records_and_loads(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import planners
    from vo_gym.rl import train
    from vo_gym.rl.attention import CrowdAttention

    path = train(
        "ppo", CROSSING, 256, seed=1, out_dir=tmp_path, progress=False, eval_freq=128,
        eval_episodes=1, checkpoint_freq=0, hyperparameters=TINY_PPO, policy="attention",
        command="pytest",
    )  # fmt: skip
    meta = json.loads((tmp_path / "model.json").read_text())
    assert meta["policy"] == "attention" and meta["num_timesteps"] == 256
    pk = meta["hyperparameters"]["policy_kwargs"]
    assert "CrowdAttention" in pk["features_extractor_class"]
    assert pk["features_extractor_kwargs"]["embed_sizes"] == [64, 32]
    assert "policy='attention'" in meta["call"]
    env = gym.make(CROSSING)
    policy = planners.make("ppo", env, path=str(path))
    assert isinstance(policy.model.policy.features_extractor, CrowdAttention)
    obs, _ = env.reset(seed=5)
    for _ in range(20):
        action = policy.act(obs)
        assert env.action_space.contains(action)
        # the same action as the model on the normalized encoding
        x = policy._prepare(policy.encoder.encode(obs))
        expected, _ = policy.model.predict(x, deterministic=True)
        np.testing.assert_array_equal(action, np.clip(expected, -1, 1).astype(np.float32))
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    # resume continues an attention run, and only as one
    with pytest.raises(ValueError, match="policy 'attention'"):
        train("ppo", CROSSING, 384, out_dir=tmp_path, resume=True, progress=False)
    again = train(
        "ppo", CROSSING, 384, seed=1, out_dir=tmp_path, resume=True, progress=False,
        eval_freq=0, checkpoint_freq=0, hyperparameters=TINY_PPO, policy="attention",
    )  # fmt: skip
    meta = json.loads(again.with_suffix(".json").read_text())
    assert meta["num_timesteps"] == 384 and meta["policy"] == "attention"
    assert len(meta["segments"]) == 2
    # the default stays the flat MLP
    mlp = train(
        "ppo", CROSSING, 128, seed=1, out_dir=tmp_path / "mlp", progress=False, eval_freq=0,
        checkpoint_freq=0, hyperparameters=TINY_PPO,
    )  # fmt: skip
    assert json.loads(mlp.with_suffix(".json").read_text())["policy"] == "mlp"
    loaded = planners.make("ppo", env, path=str(mlp))
    assert not isinstance(loaded.model.policy.features_extractor, CrowdAttention)
    env.close()


@pytest.mark.rl
def test_sac_attention_trains_and_loads(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import planners
    from vo_gym.rl import train
    from vo_gym.rl.attention import CrowdAttention

    path = train(
        "sac", CROSSING, 128, seed=2, out_dir=tmp_path, progress=False, eval_freq=0,
        checkpoint_freq=0, hyperparameters=TINY_SAC, policy="attention",
    )  # fmt: skip
    policy = planners.make("sac", CROSSING, path=str(path))
    assert isinstance(policy.model.policy.actor.features_extractor, CrowdAttention)
    assert isinstance(policy.model.policy.critic.features_extractor, CrowdAttention)
    env = gym.make(CROSSING)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(policy.act(obs))
    env.close()


@pytest.mark.rl
def test_cli_policy_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "att"
    code = main([
        "train", "--algo", "ppo", "--env", CROSSING, "--policy", "attention",
        "--timesteps", "128", "--out", str(out), "--no-progress", "--eval-freq", "0",
        "--checkpoint-freq", "0", "--hyperparameters", json.dumps(TINY_PPO),
    ])  # fmt: skip
    assert code == 0
    assert json.loads((out / "model.json").read_text())["policy"] == "attention"
    assert f"model: {out / 'model.zip'}" in capsys.readouterr().out
    assert main(["train", "ppo", CROSSING, "--policy", "gnn", "--out", str(tmp_path / "x")]) == 2


@pytest.mark.rl
@pytest.mark.parametrize("robot_model", ["holonomic", "gbm"])
def test_crowd_attention_model_runs_heldout_and_crowdnav_cases(
    tmp_path: Path, robot_model: str
) -> None:
    """Crowd-v1 with CrowdNav's test set-up (its rules, invisible people, K = 5 slots;
    the holonomic robot, and the GBM): training, the held-out evaluation, and (for the
    holonomic robot, CrowdNav's own) CrowdNav's test cases."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("pyrvo")
    import planners
    from vo_gym.experiments.crowdnav import crowdnav_env, run_case
    from vo_gym.rl import evaluate_heldout, train

    kwargs = {**CROWD_KWARGS, "robot_model": robot_model}
    path = train(
        "ppo", "vo_gym/Crowd-v1", 128, seed=0, out_dir=tmp_path, progress=False,
        eval_freq=0, checkpoint_freq=0, hyperparameters=TINY_PPO, policy="attention",
        env_kwargs=kwargs,
    )  # fmt: skip
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["env_kwargs"] == kwargs and meta["encoder"]["max_obstacles"] == 5
    figures = evaluate_heldout(path, episodes=2)
    assert figures["episodes"] == 2 and len(figures["outcomes"]) == 2
    assert json.loads(path.with_suffix(".json").read_text())["heldout_eval"] == json.loads(
        json.dumps(figures).replace("NaN", "null")
    )
    if robot_model == "gbm":
        return
    env = crowdnav_env("circle_crossing")
    assert env.unwrapped.config.robot_visible is False
    result = run_case(env, planners.make("ppo", env, path=str(path)), 0)
    assert result.outcome in ("success", "collision", "timeout") and result.steps > 0
    env.close()


def test_shipped_attention_models_have_their_own_names(tmp_path: Path, monkeypatch) -> None:
    import planners
    import planners.rl as rl

    assert "ppo-attention" in planners.available() and "sac-attention" in planners.available()
    monkeypatch.setattr(rl, "MODELS_DIR", tmp_path)
    assert rl.default_model_path("ppo", "vo_gym/Crowd-v1", "attention") == (
        tmp_path / "ppo-attention_Crowd-v1.zip"
    )
    assert rl.default_model_path("ppo", "vo_gym/Crowd-v1") == tmp_path / "ppo_Crowd-v1.zip"
    (tmp_path / "ppo-attention_Crossing-v0.zip").write_bytes(b"")  # an older version only
    assert rl.default_model_path("ppo", "vo_gym/Crossing-v1", "attention").name == (
        "ppo-attention_Crossing-v0.zip"
    )
    assert rl.default_model_path("ppo", "vo_gym/Crossing-v1").name == "ppo_Crossing-v1.zip"
    with pytest.raises(ValueError, match="policy must be one of"):
        rl.default_model_path("ppo", "vo_gym/Crowd-v1", "transformer")
    env = gym.make("vo_gym/Crowd-v1")
    with pytest.raises(FileNotFoundError, match=r"ppo-attention_Crowd-v1\.zip.*--policy attention"):
        planners.make("ppo-attention", env)
    env.close()
