"""The algorithms' constructor arguments that :func:`vo_gym.rl.train` starts from."""

from __future__ import annotations

from typing import Any

from vo_gym.artifacts import ALGOS
from vo_gym.validation import check_choice

__all__ = ["default_hyperparameters"]


def default_hyperparameters(algo: str, n_envs: int = 1) -> dict[str, Any]:
    """The constructor arguments :func:`vo_gym.rl.train` gives the algorithm (before overrides).

    PPO: 1024 steps per env per update, minibatch 256, 10 epochs, lr 3e-4, γ 0.99,
    λ 0.95, two 64-unit tanh layers. SAC/TD3: 200 000-transition buffer, 1000 random
    steps first, batch 256, lr 3e-4, γ 0.99, two 256-unit ReLU layers; TD3 adds
    ``action_noise_std`` 0.1, the standard deviation of its Gaussian exploration noise
    (in action units, the action box being [-1, 1]).
    """
    algo = check_choice("algo", algo, ALGOS)
    if algo == "ppo":
        return {
            "n_steps": 1024,
            "batch_size": 256,
            "n_epochs": 10,
            "learning_rate": 3e-4,
            "gamma": 0.99,
            "gae_lambda": 0.95,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": [64, 64]},
        }
    common = {
        "buffer_size": 200_000,
        "learning_starts": 1000,
        "batch_size": 256,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [256, 256]},
    }
    if algo == "td3":
        common["action_noise_std"] = 0.1
    return common
