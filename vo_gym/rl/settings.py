"""The settings of a training run, checked once at its start."""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

import vo_gym
from vo_gym.artifacts import ALGOS
from vo_gym.rl.environments import VEC_ENVS
from vo_gym.rl.hyperparameters import POLICIES
from vo_gym.validation import check_choice, check_int, check_real

__all__ = ["RunSettings", "check_settings"]


@dataclass(frozen=True)
class RunSettings:
    """A training run's checked settings (see :func:`vo_gym.rl.train` for their meaning)."""

    algo: str
    policy: str
    env_id: str
    timesteps: int
    n_envs: int
    seed: int
    out: Path
    env_kwargs: dict[str, Any]
    encoder_kwargs: dict[str, Any]
    resume: bool
    progress: bool
    eval_freq: int
    eval_episodes: int
    checkpoint_freq: int
    normalize: bool
    hyperparameters: dict[str, Any] | None
    vec_env: str
    torch_threads: int
    device: str
    command: str | None
    time_limit_s: float | None


def check_settings(
    *,
    algo: str,
    policy: str,
    env_id: str,
    timesteps: int,
    n_envs: int,
    seed: int,
    out_dir: str | os.PathLike[str],
    env_kwargs: dict[str, Any] | None,
    resume: bool,
    progress: bool,
    eval_freq: int,
    eval_episodes: int,
    checkpoint_freq: int,
    normalize: bool | None,
    hyperparameters: dict[str, Any] | None,
    encoder_kwargs: dict[str, Any] | None,
    vec_env: str,
    torch_threads: int,
    device: str,
    command: str | None,
    time_limit_s: float | None,
) -> RunSettings:
    """:func:`vo_gym.rl.train`'s arguments, checked, with the defaults resolved.

    Raises:
        ValueError: a bad argument (named in the message).
    """
    algo = check_choice("algo", algo, ALGOS)
    if env_id not in gym.registry:
        close = difflib.get_close_matches(str(env_id), sorted(vo_gym.ENV_IDS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(
            f"env_id must be a registered id, got {env_id!r}{hint}; the vo_gym ids: "
            f"{sorted(vo_gym.ENV_IDS)}"
        )
    if time_limit_s is not None:
        time_limit_s = check_real("time_limit_s", time_limit_s, 0.0, math.inf, low_open=True)
    return RunSettings(
        algo=algo,
        policy=check_choice("policy", policy, POLICIES),
        env_id=env_id,
        timesteps=check_int("timesteps", timesteps, 1),
        n_envs=check_int("n_envs", n_envs, 1, 64),
        seed=check_int("seed", seed, 0),
        out=Path(out_dir),
        env_kwargs=dict(env_kwargs or {}),
        encoder_kwargs=dict(encoder_kwargs or {}),
        resume=bool(resume),
        progress=bool(progress),
        eval_freq=check_int("eval_freq", eval_freq, 0),
        eval_episodes=check_int("eval_episodes", eval_episodes, 1),
        checkpoint_freq=check_int("checkpoint_freq", checkpoint_freq, 0),
        normalize=algo == "ppo" if normalize is None else normalize,
        hyperparameters=hyperparameters,
        vec_env=check_choice("vec_env", vec_env, VEC_ENVS),
        torch_threads=check_int("torch_threads", torch_threads, 1, 256),
        device=device,
        command=command,
        time_limit_s=time_limit_s,
    )
