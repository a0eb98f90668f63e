"""``vo-gym train`` through the command line's entry point."""

from __future__ import annotations

import json

import pytest

from vo_gym.cli import main


def test_train_requires_algo_and_env() -> None:
    assert main(["train", "--algo", "ppo"]) == 2
    assert main(["train", "--algo", "dqn", "--env", "vo_gym/SCurve-v1"]) == 2


@pytest.mark.rl
def test_train_tiny_ppo_with_issue_syntax(tmp_path) -> None:
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    code = main([
        "train", "--algo", "ppo", "--env", "vo_gym/SCurve-v1", "--timesteps", "256",
        "--n-envs", "1", "--seed", "3", "--out", str(out), "--no-progress",
        "--eval-freq", "128", "--eval-episodes", "1",
    ])  # fmt: skip
    assert code == 0
    assert (out / "model.zip").is_file()
    meta = json.loads(next(out.glob("*.json")).read_text())
    assert meta["algo"] == "ppo" and meta["seed"] == 3
