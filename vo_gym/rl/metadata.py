"""The writer's side of a model's metadata: what a run records, and the atomic write.

The reader's side (file names, :func:`vo_gym.artifacts.read_metadata`) is in the core,
:mod:`vo_gym.artifacts`, so ``planners`` can load models without this wing.
"""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from vo_gym.artifacts import metadata_path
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

_REPO_ROOT = Path(__file__).resolve().parents[2]
_CLI = Path(__file__).resolve().with_name("cli.py")
_MAIN_CLI = Path(__file__).resolve().parents[1] / "cli" / "__main__.py"  # ``vo-gym``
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


def git_commit() -> str | None:
    """The source checkout's HEAD commit (plus "+dirty" if it has changes), or None."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=_REPO_ROOT, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def command_line() -> str:
    """This process's command line, as typed: ``python -m vo_gym.rl.cli ...``,
    ``python script.py ...`` or ``vo-gym train ...`` (also for ``python -m vo_gym.cli``,
    which is the same program; not the path of the file it ran from)."""
    argv0 = sys.argv[0] if sys.argv else ""
    program = Path(argv0).resolve()
    if program == _CLI:
        return shlex.join(["python", "-m", "vo_gym.rl.cli", *sys.argv[1:]])
    if program == _MAIN_CLI:  # python -m vo_gym.cli: the vo-gym command
        return shlex.join(["vo-gym", *sys.argv[1:]])
    if argv0.endswith(".py") or argv0 in ("", "-c"):
        return shlex.join(["python", *sys.argv])
    return shlex.join([Path(argv0).name, *sys.argv[1:]])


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
