"""RL: the observation encoding, training (PPO, SAC), resume, RLPolicy loading and errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import vo_gym
from envs import RobotCentricObservation
from vo_gym.encoding import ENCODER_VERSION, EncoderConfig, ObservationEncoder, encoded_size
from vo_gym.gbm import GBMSpec
from vo_gym.interface import ControlSpec

# one xdist worker runs the whole file, so the tiny training runs (module fixtures) happen once
pytestmark = pytest.mark.xdist_group("rl")

SPEC = ControlSpec(GBMSpec(), dt=0.1)
SCURVE = "vo_gym/SCurve-v1"
MODELS = Path(__file__).resolve().parents[1] / "planners" / "models"


def hand_obs() -> dict[str, np.ndarray]:
    """K = 3: slot 0 empty, slot 1 three metres up, slot 2 one metre to the right."""
    robot = np.array([1.0, 2.0, 0.5, 0.0, math.pi / 2, 0.2, 0.1, -0.1, 0.6, 0.3], np.float32)
    table = np.array(
        [[0, 0, 0, 0, 0], [1.0, 5.0, 0.0, -1.0, 0.5], [2.0, 2.0, 1.0, 0.0, 0.2]], np.float32
    )
    return {
        "robot": robot,
        "goal": np.array([4.0, 6.0], np.float32),
        "obstacles": table.reshape(-1),
        "obstacle_mask": np.array([0, 1, 1], np.int8),
        "obstacle_id": np.array([-1, 7, 3], np.int32),
    }


# --------------------------------------------------------------------------- encoder


def test_encoder_hand_built_observation() -> None:
    enc = ObservationEncoder(SPEC, EncoderConfig(max_obstacles=3))
    x = enc.encode(hand_obs())
    vmax, r = SPEC.max_speed, SPEC.radius
    assert x.dtype == np.float32 and x.shape == (encoded_size(3),) == (37,)
    expected_robot = [
        0.5 / vmax, 0.0, 1.0, 0.0, 0.2 / SPEC.max_yaw_rate,
        math.sin(0.1), math.cos(0.1), math.sin(-0.1), math.cos(-0.1),
        0.6 / SPEC.robot.max_wheel_speed, 0.3 / SPEC.robot.max_wheel_speed,
        0.3, 0.4, 0.5, 0.6, 0.8,
    ]  # fmt: skip
    np.testing.assert_allclose(x[:16], expected_robot, atol=1e-6)
    rows = x[16:].reshape(3, 7)
    # nearest first: the slot-2 obstacle (1 m to the right), then slot 1 (3 m up), then empty
    np.testing.assert_allclose(
        rows[0], [0.1, 0.0, 0.5 / vmax, 0.0, 0.2, (1.0 - 0.2 - r) / 10, 1.0], atol=1e-6
    )
    np.testing.assert_allclose(
        rows[1], [0.0, 0.3, -0.5 / vmax, -1.0 / vmax, 0.5, (3.0 - 0.5 - r) / 10, 1.0], atol=1e-6
    )
    np.testing.assert_array_equal(rows[2], np.zeros(7))
    by_slot = ObservationEncoder(SPEC, EncoderConfig(max_obstacles=3, order="slot")).encode(
        hand_obs()
    )
    slot_rows = by_slot[16:].reshape(3, 7)
    np.testing.assert_array_equal(slot_rows[0], np.zeros(7))
    np.testing.assert_allclose(slot_rows[1], rows[1], atol=1e-6)
    np.testing.assert_allclose(slot_rows[2], rows[0], atol=1e-6)


def test_encoder_ignores_ids_and_clips() -> None:
    enc = ObservationEncoder(SPEC, EncoderConfig(max_obstacles=3, clip=2.0))
    obs = hand_obs()
    other = {**obs, "obstacle_id": np.array([-1, 0, 1], np.int32)}
    np.testing.assert_array_equal(enc.encode(obs), enc.encode(other))
    far = {**obs, "goal": np.array([500.0, 6.0], np.float32)}
    assert np.max(np.abs(enc.encode(far))) == pytest.approx(2.0)


def test_encoder_rejects_wrong_slot_count_and_settings() -> None:
    enc = ObservationEncoder(SPEC, EncoderConfig(max_obstacles=4))
    with pytest.raises(ValueError, match="K=4"):
        enc.encode(hand_obs())
    with pytest.raises(ValueError, match="order"):
        EncoderConfig(order="random")
    with pytest.raises(ValueError, match="position_scale"):
        EncoderConfig(position_scale=0.0)
    with pytest.raises(ValueError, match="version"):
        EncoderConfig(version=ENCODER_VERSION + 1)


coord = st.floats(-20.0, 20.0, allow_nan=False, width=32)


@settings(max_examples=60, deadline=None)
@given(
    shift=st.tuples(coord, coord),
    positions=st.lists(st.tuples(coord, coord), min_size=4, max_size=4),
    mask=st.lists(st.booleans(), min_size=4, max_size=4),
    perm=st.permutations(range(4)),
)
def test_encoder_translation_and_permutation_invariance(shift, positions, mask, perm) -> None:
    """Distance order: moving the whole scene or reshuffling the slots changes nothing;
    each filled row's surface distance matches a direct computation."""
    enc = ObservationEncoder(SPEC, EncoderConfig(max_obstacles=4, clip=1e6))
    table = np.zeros((4, 5))
    table[:, 0:2] = positions
    table[:, 2:4] = [[0.3, -0.2], [0.0, 1.0], [-1.0, 0.5], [0.2, 0.2]]
    table[:, 4] = [0.3, 0.4, 0.5, 0.6]
    robot = np.array([0.5, -1.0, 0.4, 0.1, 0.3, 0.0, 0.0, 0.0, 0.4, 0.4])
    obs = {
        "robot": robot,
        "goal": np.array([7.0, 1.0]),
        "obstacles": table.reshape(-1),
        "obstacle_mask": np.array(mask, np.int8),
        "obstacle_id": np.arange(4, dtype=np.int32),
    }
    centres = np.hypot(table[:, 0] - robot[0], table[:, 1] - robot[1])[np.array(mask, bool)]
    assume(np.all(np.diff(np.sort(centres)) > 1e-3))  # equal distances keep slot order
    x = enc.encode(obs)
    moved_robot = robot.copy()
    moved_robot[0:2] += shift
    moved_table = table.copy()
    moved_table[:, 0:2] += shift
    p = list(perm)
    moved = {
        "robot": moved_robot,
        "goal": obs["goal"] + shift,
        "obstacles": moved_table[p].reshape(-1),
        "obstacle_mask": obs["obstacle_mask"][p],
        "obstacle_id": obs["obstacle_id"][p],
    }
    np.testing.assert_allclose(enc.encode(moved), x, atol=2e-5)
    rows = x[16:].reshape(4, 7)
    n = int(sum(mask))
    assert rows[:, 6].tolist() == [1.0] * n + [0.0] * (4 - n)
    filled = table[np.array(mask, bool)]
    centre = np.hypot(filled[:, 0] - robot[0], filled[:, 1] - robot[1])
    want = (centre - filled[:, 4] - SPEC.radius)[np.argsort(centre)]
    np.testing.assert_allclose(rows[:n, 5] * 10.0, want, atol=1e-4)


def test_wrapper_on_env_is_deterministic_and_in_space() -> None:
    from gymnasium.utils.env_checker import check_env

    env = RobotCentricObservation(gym.make("vo_gym/Crossing-v1"))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped version.*")
        check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (encoded_size(10),)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=5)
        seq = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.array([0.8, 0.1], np.float32))
            assert env.observation_space.contains(obs)
            seq.append(obs)
        runs.append(np.stack(seq))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_imports_work_without_torch() -> None:
    # torch and SB3 cannot be imported, as when the [rl] extra is not installed (a finder
    # that refuses them; a None in sys.modules would also break scipy's torch probe)
    code = (
        "import importlib.abc, sys\n"
        "class NoRL(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('torch', 'stable_baselines3'):\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, NoRL())\n"
        "import vo_gym, planners, envs, envs.rl_wrappers, planners.rl\n"
        "import vo_gym.encoding, vo_gym.artifacts, vo_gym.rl, vo_gym.rl.cli\n"
        "assert 'ppo' in planners.available()\n"
        "try:\n"
        "    planners.make('ppo', 'vo_gym/SCurve-v1', path=planners.rl.__file__)\n"
        "except ImportError as e:\n"
        "    assert 'vo-gym[rl]' in str(e), e\n"
        "else:\n"
        "    raise AssertionError('no ImportError')\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


# --------------------------------------------------------------------------- training


TINY_PPO = {"n_steps": 256, "batch_size": 128, "n_epochs": 2, "policy_kwargs": {"net_arch": [32]}}
TINY_SAC = {
    "buffer_size": 2000,
    "learning_starts": 200,
    "batch_size": 32,
    "policy_kwargs": {"net_arch": [32, 32]},
}


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("stable_baselines3")
    from vo_gym.rl import train

    out = tmp_path_factory.mktemp("ppo")
    return train(
        "ppo", SCURVE, 1024, n_envs=2, seed=3, out_dir=out, progress=False, eval_freq=512,
        eval_episodes=2, checkpoint_freq=512, hyperparameters=TINY_PPO, vec_env="dummy",
        command="pytest tests/test_rl.py",
    )  # fmt: skip


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("stable_baselines3")
    from vo_gym.rl import train

    out = tmp_path_factory.mktemp("sac")
    return train(
        "sac", SCURVE, 400, seed=4, out_dir=out, progress=False, eval_freq=0,
        checkpoint_freq=200, hyperparameters=TINY_SAC,
    )  # fmt: skip


def rollout(policy, seed: int, steps: int = 40) -> np.ndarray:
    env = gym.make(SCURVE)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    actions = []
    for _ in range(steps):
        action = policy.act(obs)
        assert action.dtype == np.float32 and env.action_space.contains(action)
        actions.append(action)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    return np.stack(actions)


@pytest.mark.rl
def test_ppo_train_save_load_act(ppo_run: Path) -> None:
    import planners

    out = ppo_run.parent
    assert ppo_run == out / "model.zip" and ppo_run.is_file()
    for name in ("model.json", "model_vecnormalize.pkl", "best_model.zip", "evaluations.npz"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "model.json").read_text())
    assert meta["algo"] == "ppo" and meta["env_id"] == SCURVE and meta["seed"] == 3
    assert meta["num_timesteps"] == 1024 and meta["normalize"] is True
    assert meta["encoder"]["version"] == ENCODER_VERSION
    assert meta["env_steps_per_s"] > 0 and meta["wall_time_s"] > 0
    assert meta["reward_weights"]["goal"] == 10.0 and meta["command"] == "pytest tests/test_rl.py"
    assert {"stable_baselines3", "torch"} <= set(meta["versions"]) and "git_commit" in meta
    assert len(meta["obs_normalization"]["mean"]) == encoded_size(10)

    env = gym.make(SCURVE)
    policy = planners.make("ppo", env, path=ppo_run)
    obs, _ = env.reset(seed=1)
    a1, a2 = policy.act(obs), policy.act(obs)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(rollout(policy, 11), rollout(policy, 11))


@pytest.mark.rl
def test_policy_matches_training_pipeline(ppo_run: Path) -> None:
    """act() on a raw observation equals the model on VecNormalize(encoded observation)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import planners
    from vo_gym.rl import make_training_env

    venv = VecNormalize.load(
        str(ppo_run.parent / "model_vecnormalize.pkl"),
        DummyVecEnv([lambda: make_training_env(SCURVE)]),
    )
    model = PPO.load(str(ppo_run), device="cpu")
    env = gym.make(SCURVE)
    policy = planners.make("ppo", env, path=ppo_run)
    encoder = ObservationEncoder.for_env(env)
    obs, _ = env.reset(seed=2)
    for _ in range(5):
        x = venv.normalize_obs(encoder.encode(obs)[None])
        want, _ = model.predict(x, deterministic=True)
        np.testing.assert_allclose(policy.act(obs), np.clip(want[0], -1, 1), atol=1e-6)
        obs, *_ = env.step(policy.act(obs))


@pytest.mark.rl
def test_predict_works_with_evaluate_policy(ppo_run: Path) -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    import planners
    from vo_gym.evaluation import run_episode

    venv = make_vec_env(SCURVE, n_envs=1, seed=0)
    policy = planners.make("ppo", venv.envs[0], path=ppo_run)
    rewards, lengths = evaluate_policy(policy, venv, n_eval_episodes=1, return_episode_rewards=True)
    # SB3's episode (make_vec_env seeds its env with 0) is the one vo-gym's runner plays
    rec, _ = run_episode(gym.make(SCURVE), policy, seed=0)
    assert (len(rewards), lengths[0]) == (1, rec.steps)
    assert rewards[0] == pytest.approx(rec.episode_return, rel=1e-5)


@pytest.mark.rl
def test_resume_continues_the_evaluations_and_the_best_model(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import numpy as np

    from vo_gym.rl import train

    kwargs = dict(
        seed=5, out_dir=tmp_path, progress=False, eval_freq=256, eval_episodes=2,
        checkpoint_freq=0, hyperparameters=TINY_PPO, vec_env="dummy",
    )  # fmt: skip
    train("ppo", SCURVE, 512, **kwargs)
    with np.load(tmp_path / "evaluations.npz") as first:
        steps, results = first["timesteps"].tolist(), first["results"].copy()
    assert steps == [256, 512]
    train("ppo", SCURVE, 1024, resume=True, **kwargs)
    with np.load(tmp_path / "evaluations.npz") as whole:
        assert whole["timesteps"].tolist() == [256, 512, 768, 1024]
        np.testing.assert_array_equal(whole["results"][:2], results)  # kept, not replaced
        means = whole["results"].mean(axis=1)
    best = json.loads((tmp_path / "best_model.json").read_text())
    # the best model is the best evaluation of the whole run (the first on a tie)
    assert best["num_timesteps"] == [256, 512, 768, 1024][int(np.argmax(means))]


@pytest.mark.rl
def test_resume_continues_timesteps(ppo_run: Path, sac_run: Path) -> None:
    from vo_gym.rl import train

    out = ppo_run.parent
    train(
        "ppo", SCURVE, 1536, n_envs=2, seed=3, out_dir=out, resume=True, progress=False,
        eval_freq=0, checkpoint_freq=512, hyperparameters=TINY_PPO, vec_env="dummy",
    )  # fmt: skip
    meta = json.loads((out / "model.json").read_text())
    assert meta["num_timesteps"] == 1536
    assert [(s["from_timestep"], s["to_timestep"]) for s in meta["segments"]] == [
        (0, 1024),
        (1024, 1536),
    ]
    from stable_baselines3 import PPO, SAC

    assert PPO.load(str(out / "model.zip"), device="cpu").num_timesteps == 1536

    sout = sac_run.parent
    assert (sout / "model_replay_buffer.pkl").is_file()
    train(
        "sac", SCURVE, 600, seed=4, out_dir=sout, resume=True, progress=False, eval_freq=0,
        checkpoint_freq=200, hyperparameters=TINY_SAC,
    )  # fmt: skip
    model = SAC.load(str(sout / "model.zip"), device="cpu")
    model.load_replay_buffer(str(sout / "model_replay_buffer.pkl"))
    assert model.num_timesteps == 600
    assert model.replay_buffer.size() == 600  # the buffer came along: 400 + 200
    # nothing left to do: returns at once
    assert train("sac", SCURVE, 600, out_dir=sout, resume=True, progress=False) == sout / (
        "model.zip"
    )


@pytest.mark.rl
def test_sac_loads_and_acts(sac_run: Path) -> None:
    import planners

    policy = planners.make("sac", SCURVE, path=sac_run)
    actions = rollout(policy, 7, steps=20)
    assert np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(actions, rollout(policy, 7, steps=20))


@pytest.mark.rl
def test_clear_errors(ppo_run: Path, sac_run: Path, tmp_path: Path) -> None:
    import planners
    from planners.rl import RLPolicy
    from vo_gym.rl import train

    env = gym.make(SCURVE)
    with pytest.raises(ValueError, match=r"holds a SAC model.*loaded as 'ppo'"):
        planners.make("ppo", env, path=sac_run)
    with pytest.raises(ValueError, match=r"holds a PPO model.*loaded as 'td3'"):
        planners.make("td3", env, path=ppo_run)
    missing = tmp_path / "none.zip"
    with pytest.raises(FileNotFoundError, match=r"none\.zip.*Train one"):
        planners.make("ppo", env, path=missing)
    small = gym.make(SCURVE, max_obstacles=4)
    with pytest.raises(ValueError, match=r"incompatible observation space.*\(86,\).*\(44,\)"):
        planners.make("ppo", small, path=ppo_run)
    with pytest.raises(ValueError, match="algo must be one of"):
        RLPolicy.load("a2c", env, path=ppo_run)
    with pytest.raises(FileNotFoundError, match="resume"):
        train("ppo", SCURVE, 10, out_dir=tmp_path / "empty", resume=True, progress=False)
    with pytest.raises(ValueError, match="timesteps"):
        train("ppo", SCURVE, 0, out_dir=tmp_path / "x", progress=False)
    with pytest.raises(ValueError, match="env_id"):
        train("ppo", "vo_gym/Nope-v0", 10, out_dir=tmp_path / "x", progress=False)


# --------------------------------------------------------------------------- pretrained


SHIPPED = sorted(MODELS.glob("*.zip")) if MODELS.is_dir() else []


@pytest.mark.rl
@pytest.mark.parametrize("model_path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_pretrained_reproduces_reported_outcomes(model_path: Path) -> None:
    """The shipped model replays its recorded held-out outcomes on the first seeds, on the
    current version of the scenario it was trained on (a later version must leave its
    default episodes unchanged, or the model must be retrained)."""
    pytest.importorskip("stable_baselines3")
    import planners
    from vo_gym.evaluation import run_episode

    meta = json.loads(model_path.with_suffix(".json").read_text())
    report = meta["heldout_eval"]
    assert report["seed"] >= 10_000  # held-out seeds, never used in training
    scenario = meta["env_id"].rpartition("-v")[0]
    (current,) = [i for i in vo_gym.ENV_IDS if i.rpartition("-v")[0] == scenario]
    env = gym.make(current, **meta.get("env_kwargs", {}))
    from planners.rl import planner_name

    name = planner_name(meta["algo"], meta.get("policy", "mlp"))
    policy = planners.make(name, env)  # the default: this model, or one for the current id
    current_model = model_path.with_name(f"{name}_{current.split('/')[-1]}.zip")
    assert policy.path in (model_path, current_model) and policy.path.is_file()
    policy = planners.make(name, env, path=model_path)
    n = 6
    got = [run_episode(env, policy, report["seed"] + i)[0].outcome for i in range(n)]
    expected = report["outcomes"][:n]
    # deterministic policy and env: the outcomes replay (one flip allowed for float drift)
    assert sum(g != e for g, e in zip(got, expected, strict=True)) <= 1, (got, expected)


@pytest.mark.rl
def test_td3_trains_and_loads(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    import planners
    from vo_gym.artifacts import detect_algo
    from vo_gym.rl import train

    path = train(
        "td3", SCURVE, 300, seed=5, out_dir=tmp_path, progress=False, eval_freq=0,
        checkpoint_freq=0, hyperparameters={**TINY_SAC, "action_noise_std": 0.2},
    )  # fmt: skip
    assert detect_algo(path) == "td3"
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["hyperparameters"]["action_noise_std"] == 0.2 and meta["normalize"] is False
    policy = planners.make("td3", SCURVE, path=path)
    actions = rollout(policy, 9, steps=10)
    np.testing.assert_array_equal(actions, rollout(policy, 9, steps=10))
    with pytest.raises(ValueError, match="action_noise_std"):
        train("sac", SCURVE, 10, out_dir=tmp_path / "s", progress=False,
              hyperparameters={"action_noise_std": 0.1})  # fmt: skip
