"""The writer's side of a model's metadata: what a run records, and the atomic write.

The reader's side (file names, :func:`vo_gym.artifacts.read_metadata`) is in the core,
:mod:`vo_gym.artifacts`, so ``planners`` can load models without this wing.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from vo_gym.artifacts import metadata_path
from vo_gym.evaluation.provenance import command_line, git_commit
from vo_gym.evaluation.store import write_json
from vo_gym.rl.environments import make_training_env

__all__ = [
    "command_line",
    "encoder_settings",
    "git_commit",
    "library_versions",
    "reward_weights",
    "write_metadata",
]

_JSON_LEAVES = (str, int, float, bool, type(None), np.generic, np.ndarray, os.PathLike)


def _described(value: Any) -> Any:
    """``value`` with anything JSON cannot hold (an action-noise object, a torch
    class in ``policy_kwargs``) replaced by its ``repr``."""
    if isinstance(value, Mapping):
        return {k: _described(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_described(v) for v in value]
    return value if isinstance(value, _JSON_LEAVES) else repr(value)


def write_metadata(model_path: str | os.PathLike[str], meta: Mapping[str, Any]) -> Path:
    """Write ``meta`` as the metadata JSON beside ``model_path``, atomically.

    Keys are sorted; NaN and inf become null; objects JSON cannot hold become their
    ``repr``. Returns the JSON's path.
    """
    return write_json(metadata_path(model_path), _described(meta), sort_keys=True)


def library_versions() -> dict[str, str]:
    """Versions of Python and of the libraries that shape a trained model."""
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def reward_weights(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, float]:
    """The reward weights of ``gymnasium.make(env_id, **env_kwargs)`` (dimensionless)."""
    env = gym.make(env_id, **env_kwargs)
    try:
        return asdict(env.unwrapped.config.reward_weights)
    finally:
        env.close()


def encoder_settings(
    env_id: str, env_kwargs: dict[str, Any], encoder_kwargs: dict[str, Any]
) -> dict[str, Any]:
    """The :class:`vo_gym.encoding.EncoderConfig` of the training env, as a dict."""
    env = make_training_env(env_id, env_kwargs, encoder_kwargs)
    try:
        return env.get_wrapper_attr("encoder").config.to_dict()
    finally:
        env.close()
