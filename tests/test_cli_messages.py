"""Issue #27's mistakes, each driven from the command line: one line on stderr that
names what the user typed (and what is accepted), exit 2, never a traceback."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from vo_gym import cli
from vo_gym.evaluation.suite import available_suites

EVAL = ["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v1", "-n", "1", "-q"]


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """The one stderr line of a command that must fail with exit 2."""
    code = cli.main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"vo-gym {argv[0]}: error: "), err
    return err


def test_a_misspelt_hyperparameter_names_the_key_and_the_accepted_ones(
    capsys, tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    argv = ["train", "ppo", "vo_gym/SCurve-v1", "--timesteps", "64", "--out", str(out)]
    err = _error(capsys, [*argv, "--hyperparameters", '{"learnin_rate": 1e-3}'])
    assert "--hyperparameters of PPO: unknown key(s) ['learnin_rate']" in err
    assert "did you mean 'learning_rate'?" in err and "'n_steps'" in err
    assert not out.exists()  # refused before anything was written
    err = _error(capsys, [*argv, "--hyperparameters", '{"policy_kwargs": {"net_arc": [8]}}'])
    assert "['net_arc']" in err and "did you mean 'net_arch'?" in err
    err = _error(capsys, [*argv, "--seeds", "0", "1", "--hyperparameters", '{"seed": 3}'])
    assert "['seed'] are set by vo_gym.rl.train itself" in err


def test_check_hyperparameters_accepts_every_shipped_default() -> None:
    pytest.importorskip("stable_baselines3")
    from vo_gym.rl.hyperparameters import check_hyperparameters, default_hyperparameters

    for algo in ("ppo", "sac", "td3"):
        for policy in ("mlp", "attention"):
            check_hyperparameters(algo, default_hyperparameters(algo, policy=policy))
    with pytest.raises(ValueError, match="TD3 setting"):
        check_hyperparameters("sac", {"action_noise_std": 0.1})


@pytest.mark.parametrize(
    ("option", "field", "span"),
    [("max_speed=-1", "max_wheel_speed", "[1e-06, inf)"),
     ("max_accel=0", "max_wheel_accel", "[1e-06, inf)"),
     ("robot_radius=-0.1", "radius", "(0, inf)")],
)  # fmt: skip
def test_a_bad_robot_alias_names_the_option_typed(capsys, option, field, span) -> None:
    err = _error(capsys, [*EVAL, "-e", option])
    typed = option.split("=")[0]
    assert f"{typed} (GBMSpec.{field}) must be in {span}" in err


@pytest.mark.parametrize(
    ("argv", "suggestion"),
    [
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurv-v1", "-n", "1"], "vo_gym/SCurve-v1"),
        (["eval", "--planner", "vo", "--env", "Crossing-v1", "-n", "1"], "vo_gym/Crossing-v1"),
        (["eval", "--planner", "vo", "--env", "vo_gym/SCurve-v0", "-n", "1"], "vo_gym/SCurve-v1"),
        (["eval", "--planner", "vo-mcp", "--env", "vo_gym/SCurve-v1", "-n", "1"], "vo-mpc"),
        (["train", "ppo", "vo_gym/Scurve-v1", "--out", "{tmp}/x"], "vo_gym/SCurve-v1"),
    ],
    ids=["typo", "no-prefix", "old-version", "planner", "train"],
)
def test_an_unknown_name_gets_a_did_you_mean(
    capsys, tmp_path: Path, argv: list[str], suggestion: str
) -> None:
    err = _error(capsys, [a.format(tmp=tmp_path) for a in argv])
    assert f"(did you mean {suggestion!r}?)" in err


def test_crowd_without_pyrvo_says_what_to_install(capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrvo", None)  # import pyrvo raises ImportError
    crowd = ["eval", "--env", "vo_gym/Crowd-v1", "-n", "1", "-q"]
    err = _error(capsys, [*crowd, "--planner", "straight"])
    assert "ORCA people" in err and "pip install 'vo-gym[crowd]'" in err
    err = _error(capsys, [*crowd, "--planner", "orca", "-e", "people='social_force'"])
    assert "the orca planner needs pyrvo" in err and "pip install 'vo-gym[crowd]'" in err


def test_a_model_trained_on_the_raw_dict_observation_says_what_to_do(
    capsys, tmp_path: Path
) -> None:
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    env = gym.make("vo_gym/SCurve-v1")
    PPO("MultiInputPolicy", env, n_steps=64, batch_size=64, device="cpu").save(tmp_path / "m")
    env.close()
    argv = ["eval", "--planner", "ppo", "--env", "vo_gym/SCurve-v1", "-n", "1"]
    err = _error(capsys, [*argv, "-o", f"path={str(tmp_path / 'm.zip')!r}"])
    assert "trained on a Dict observation" in err and "MultiInputActorCriticPolicy" in err
    assert "'obstacle_mask'" in err and "vo-gym train" in err
    assert "shape ()" not in err


def test_benchmark_help_lists_every_shipped_suite(capsys) -> None:
    assert cli.main(["benchmark", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps the description
    assert {"smoke", "robustness", "ablation", "horizon", "robot-model", "rl-baselines"} <= set(
        available_suites()
    )
    for name in available_suites():
        assert name in text.replace("- ", "-"), name


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([*EVAL, "-e", "max_speed=1e-320"], "max_speed (GBMSpec.max_wheel_speed) must be in [1e-"),
        ([*EVAL, "-e", "max_accel=1e-320"], "max_accel (GBMSpec.max_wheel_accel) must be in [1e-"),
        (
            ["eval", "--planner", "vo", "--env", "vo_gym/HighwayRamp-v1", "-n", "1", "-q",
             "-e", "lane_width=1e-320"],
            "lane_width = 9.99989e-321 m and vehicle_radius = 0.4 m",
        ),
        (
            [*EVAL, "-e", "reward_weights={'smoothness': 1e308}"],
            "reward_weights.smoothness must be in [-1e+06, 1e+06], got 1e+308",
        ),
    ],
    ids=["denormal-max_speed", "denormal-max_accel", "denormal-lane_width", "huge-weight"],
)  # fmt: skip
def test_fuzz_edges_name_the_field_set_from_the_cli(capsys, argv, expected) -> None:
    assert expected in _error(capsys, argv)
