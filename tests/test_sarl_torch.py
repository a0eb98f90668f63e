"""SARL with torch: the value network against a hand-written numpy forward pass, the
policy on Crowd-v1 for both robot models (the GBM's candidates and its lookahead against
the env), planners.make's options, and a tiny imitation-then-RL run that beats a random
policy on a 1-person scene."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import planners  # noqa: E402
from planners.base import control_spec_of  # noqa: E402
from planners.sarl.core import action_set, rotate  # noqa: E402
from planners.sarl.network import ValueNetwork  # noqa: E402
from planners.sarl.policy import default_model_path  # noqa: E402
from vo_gym.experiments.crowdnav import crowdnav_env, run_case  # noqa: E402
from vo_gym.interface import parse_observation  # noqa: E402
from vo_gym.reachable import observed_reach  # noqa: E402


def _layers(seq: torch.nn.Sequential) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(m.weight.detach().double().numpy(), m.bias.detach().double().numpy())
            for m in seq if isinstance(m, torch.nn.Linear)]  # fmt: skip


def _mlp(x: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]], last_relu: bool) -> np.ndarray:
    for i, (w, b) in enumerate(layers):
        x = x @ w.T + b
        if i < len(layers) - 1 or last_relu:
            x = np.maximum(x, 0.0)
    return x


def test_value_network_matches_a_numpy_forward_pass() -> None:
    torch.manual_seed(0)
    net = ValueNetwork()
    # sizes are CrowdNav's: 13→150→100, 100→100→50, 200→100→100→1, 56→150→100→100→1
    assert [w.shape for w, _ in _layers(net.mlp1)] == [(150, 13), (100, 150)]
    assert [w.shape for w, _ in _layers(net.mlp2)] == [(100, 100), (50, 100)]
    assert [w.shape for w, _ in _layers(net.attention)] == [(100, 200), (100, 100), (1, 100)]
    assert [w.shape[1] for w, _ in _layers(net.mlp3)] == [56, 150, 100, 100]
    robot = np.array([0.0, -4.0, 0.5, 0.2, 0.3, 0.0, 4.0, 1.0, 0.0])
    humans = np.array([[1.0, 0.0, -0.5, 0.1, 0.3], [-2.0, 2.0, 0.4, -0.7, 0.3],
                       [0.3, -3.0, 0.0, 0.0, 0.3]])  # fmt: skip
    s = rotate(robot, humans)  # (3, 13)
    e = _mlp(s, _layers(net.mlp1), last_relu=True)
    h = _mlp(e, _layers(net.mlp2), last_relu=False)
    g = np.repeat(e.mean(axis=0, keepdims=True), 3, axis=0)
    scores = _mlp(np.concatenate([e, g], axis=1), _layers(net.attention), False)[:, 0]
    w = np.exp(scores - scores.max())
    w /= w.sum()
    feature = (w[:, None] * h).sum(axis=0)
    expected = _mlp(np.concatenate([s[0, :6], feature]), _layers(net.mlp3), False)[0]
    with torch.no_grad():
        got = float(net(torch.as_tensor(s[None], dtype=torch.float32))[0, 0])
    assert math.isclose(got, expected, rel_tol=1e-4, abs_tol=1e-5)
    np.testing.assert_allclose(net.attention_weights.numpy()[0], w, rtol=1e-4)
    # the people are a set: permuting them leaves the value unchanged
    with torch.no_grad():
        permuted = float(net(torch.as_tensor(s[None, [2, 0, 1]], dtype=torch.float32))[0, 0])
    assert math.isclose(got, permuted, rel_tol=1e-5, abs_tol=1e-6)


def _write_model(tmp_path, robot_model: str = "holonomic") -> str:
    torch.manual_seed(1)
    path = tmp_path / "model.pt"
    torch.save(ValueNetwork().state_dict(), path)
    (tmp_path / "model.json").write_text(json.dumps({"robot_model": robot_model, "gamma": 0.9}))
    return str(path)


@pytest.mark.parametrize("robot_model", ["holonomic", "gbm"])
def test_make_acts_on_crowd_for_both_robot_models(tmp_path, robot_model: str) -> None:
    env = crowdnav_env("circle_crossing", robot_model=robot_model)
    policy = planners.make("sarl", env, path=_write_model(tmp_path, robot_model))
    obs, _ = env.reset(options={"case": 0})
    for _ in range(5):
        action = policy.act(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)
    result = run_case(env, policy, 1)
    assert result.outcome in ("success", "collision", "timeout")


@pytest.mark.parametrize("robot_model", ["holonomic", "gbm"])
def test_shipped_model_loads(robot_model: str) -> None:
    if not default_model_path(robot_model).is_file():
        pytest.fail(f"no shipped SARL model for the {robot_model} robot")
    env = crowdnav_env("circle_crossing", robot_model=robot_model)
    policy = planners.make("sarl", env)
    obs, _ = env.reset(options={"case": 0})
    assert env.action_space.contains(policy.act(obs))


def test_gbm_candidates_are_reachable_and_the_lookahead_is_exact(tmp_path) -> None:
    env = crowdnav_env("circle_crossing", robot_model="gbm")
    spec = control_spec_of(env)
    policy = planners.make("sarl", env, path=_write_model(tmp_path, "gbm"))
    obs, _ = env.reset(options={"case": 2})
    for _ in range(12):
        parsed = parse_observation(obs)
        _, commanded = policy.candidates(parsed)
        reach = observed_reach(parsed, spec)
        assert reach.contains(commanded, tol=1e-7).all()
        assert 1 < len(commanded) <= 81
        action = policy.act(obs)
        chosen = policy.last_velocity
        predicted = parsed.position + spec.dt * chosen
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
        np.testing.assert_allclose(parse_observation(obs).position, predicted, atol=1e-5)


def test_holonomic_candidates_are_the_action_set(tmp_path) -> None:
    env = crowdnav_env("circle_crossing")
    policy = planners.make("sarl", env, path=_write_model(tmp_path))
    obs, _ = env.reset(options={"case": 0})
    moving, commanded = policy.candidates(parse_observation(obs))
    np.testing.assert_array_equal(moving, action_set(1.0))
    np.testing.assert_array_equal(commanded, action_set(1.0))


@pytest.mark.parametrize(
    ("option", "value", "needle"),
    [
        ("gamma", 0.0, r"gamma must be in \(0, 1\]"),
        ("epsilon", 1.5, r"epsilon must be in \[0, 1\]"),
    ],
)
def test_bad_options_name_the_field(tmp_path, option: str, value: float, needle: str) -> None:
    env = crowdnav_env("circle_crossing")
    with pytest.raises(ValueError, match=needle):
        planners.make("sarl", env, path=_write_model(tmp_path), **{option: value})


def test_missing_model_says_how_to_train(tmp_path) -> None:
    env = crowdnav_env("circle_crossing")
    with pytest.raises(FileNotFoundError, match="vo-gym train --algo sarl"):
        planners.make("sarl", env, path=tmp_path / "none.pt")


def test_unknown_option_is_refused(tmp_path) -> None:
    env = crowdnav_env("circle_crossing")
    with pytest.raises(TypeError, match="horizon"):
        planners.make("sarl", env, path=_write_model(tmp_path), horizon=3)


class _Random:
    """A uniformly random action of the action set, seeded per case."""

    def __init__(self, spec) -> None:
        self.spec, self.acts = spec, action_set(spec.max_speed)
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs):
        from vo_gym.interface import velocity_to_action

        return velocity_to_action(self.acts[self.rng.integers(81)], self.spec)


def test_tiny_imitation_then_rl_beats_a_random_policy(tmp_path) -> None:
    from vo_gym.rl.sarl import SARLTrainConfig, train_sarl

    cfg = SARLTrainConfig(
        il_episodes=40, il_epochs=10, rl_episodes=10, train_batches=20, epsilon_decay=5,
        eval_interval=100, eval_cases=0, checkpoint_interval=5, n_people=1, capacity=5000,
    )  # fmt: skip
    path = train_sarl(tmp_path / "run", config=cfg, seed=0, progress=False)
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["episodes_run"] == {"il": 40, "rl": 10}
    assert (tmp_path / "run" / "checkpoint.pt").is_file()
    env = crowdnav_env("circle_crossing", n_people=1)
    sarl = planners.make("sarl", env, path=path)
    rand = _Random(control_spec_of(env))
    cases = range(20)
    sarl_success = sum(run_case(env, sarl, c).outcome == "success" for c in cases)
    rand_success = sum(run_case(env, rand, c).outcome == "success" for c in cases)
    assert sarl_success >= 15 and sarl_success > rand_success + 10, (sarl_success, rand_success)


def test_resume_continues_where_the_run_stopped(tmp_path) -> None:
    from vo_gym.rl.sarl import SARLTrainConfig, train_sarl

    small = {"il_episodes": 3, "il_epochs": 1, "train_batches": 2, "eval_cases": 0,
             "checkpoint_interval": 1, "n_people": 1, "capacity": 2000}  # fmt: skip
    out = tmp_path / "run"
    train_sarl(out, config=SARLTrainConfig(rl_episodes=2, **small), progress=False)
    path = train_sarl(out, config=SARLTrainConfig(rl_episodes=4, **small), resume=True,
                      progress=False)  # fmt: skip
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["episodes_run"] == {"il": 3, "rl": 4}
    lines = (out / "episodes.csv").read_text().splitlines()
    assert [ln.split(",")[:2] for ln in lines[1:]] == [
        ["il", "0"], ["il", "1"], ["il", "2"], ["rl", "0"], ["rl", "1"], ["rl", "2"], ["rl", "3"]
    ]  # fmt: skip


@pytest.mark.parametrize("robot_model", ["holonomic", "gbm"])
def test_crowdnav_experiment_runs_a_sarl_variant(tmp_path, robot_model: str) -> None:
    from vo_gym.experiments.crowdnav import PlannerVariant, run_crowdnav

    variant = PlannerVariant("sarl-x", "sarl", (("path", _write_model(tmp_path, robot_model)),))
    rows = run_crowdnav([variant], ["circle_crossing"], cases=2, robot_model=robot_model,
                        progress=False)  # fmt: skip
    assert [(r.planner, r.cases) for r in rows] == [("sarl-x", 2)]
