"""A trained model's files: the algorithms, the sidecar names, reading metadata and statistics.

The one owner of what a stable-baselines3 model of vo-gym looks like on disk, for the
writer (:mod:`vo_gym.rl`) and the reader (:mod:`planners.rl`). A model
``<stem>.zip`` comes with files that share its stem::

    <stem>.json                    metadata: algo, env id, seed, encoder settings,
                                   VecNormalize observation statistics, ...
    <stem>_vecnormalize.pkl        VecNormalize statistics (models trained normalized)
    <stem>_replay_buffer.pkl       replay buffer (off-policy algorithms, for resume)

A training run's folder holds :data:`FINAL_MODEL`, :data:`BEST_MODEL` (with their
sidecars), :data:`EVALUATIONS` (the evaluation callback's log) and, under
:data:`CHECKPOINT_DIR`, stable-baselines3's checkpoints
``rl_model_<n>_steps.zip``, ``rl_model_vecnormalize_<n>_steps.pkl`` and
``rl_model_replay_buffer_<n>_steps.pkl``.

Stable-baselines3 (the ``[rl]`` extra) is imported only inside the functions that
need it, so importing this module needs neither it nor torch.
"""

from __future__ import annotations

import json
import os
import pickle
import re
import zipfile
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

__all__ = [
    "ALGOS",
    "BEST_MODEL",
    "CHECKPOINT_DIR",
    "CHECKPOINT_PREFIX",
    "EVALUATIONS",
    "FINAL_MODEL",
    "algo_class",
    "checkpoint_paths",
    "detect_algo",
    "latest_checkpoint",
    "load_obs_normalization",
    "metadata_path",
    "obs_normalization",
    "read_metadata",
    "replay_buffer_path",
    "require_sb3",
    "vecnormalize_path",
]

ALGOS: tuple[str, ...] = ("ppo", "sac", "td3")
"""The stable-baselines3 algorithms vo-gym trains and loads."""

FINAL_MODEL = "model.zip"
"""A training run's final model, in its output folder."""

BEST_MODEL = "best_model.zip"
"""The best model of the evaluation callback (its name is stable-baselines3's)."""

EVALUATIONS = "evaluations.npz"
"""The evaluation callback's log (its name is stable-baselines3's)."""

CHECKPOINT_DIR = "checkpoints"
"""The checkpoints' sub-folder of a training run's output folder."""

CHECKPOINT_PREFIX = "rl_model"
"""Name prefix of the checkpoint files."""

_CHECKPOINT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")
_STEPS_STEM_RE = re.compile(r"^(.*)_(\d+)_steps$")

# Entries of an SB3 zip's ``data`` that only one of the algorithms saves.
_ALGO_MARKERS: dict[str, tuple[str, ...]] = {
    "ppo": ("n_epochs", "clip_range"),
    "td3": ("policy_delay", "target_policy_noise"),
    "sac": ("target_entropy", "ent_coef"),
}


# --------------------------------------------------------------------------- the algorithms


def require_sb3(what: str) -> ModuleType:
    """Import stable-baselines3 (and so torch) for ``what``, e.g. "training".

    Raises:
        ImportError: it is not installed; the message names the ``[rl]`` extra.
    """
    try:
        import stable_baselines3
        import torch  # noqa: F401 - the message below names both
    except ImportError as exc:
        raise ImportError(
            f"{what} needs stable-baselines3 and torch: pip install 'vo-gym[rl]'"
        ) from exc
    return stable_baselines3


def algo_class(algo: str, what: str | None = None) -> type:
    """The stable-baselines3 class of ``algo`` ("ppo", "sac" or "td3").

    Args:
        algo: one of :data:`ALGOS`.
        what: who needs it, for the ImportError's message (default: the algorithm).

    Raises:
        ValueError: unknown ``algo``.
        ImportError: stable-baselines3 is not installed.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {list(ALGOS)}, got {algo!r}")
    sb3 = require_sb3(what or algo.upper())
    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]


def detect_algo(path: str | os.PathLike[str]) -> str | None:
    """The algorithm ("ppo", "sac", "td3") that saved the SB3 zip at ``path``, if knowable.

    Reads the metadata JSON beside the zip when there is one, otherwise the zip's
    ``data`` entry (the algorithm's saved attributes). None if neither tells.
    """
    path = Path(path)
    meta = read_metadata(path)
    if meta is not None and meta.get("algo") in ALGOS:
        return str(meta["algo"])
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data").decode("utf-8"))
    except (KeyError, zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError):
        return None
    for algo in ("ppo", "td3", "sac"):  # TD3 before SAC: SAC lacks policy_delay
        if all(key in data for key in _ALGO_MARKERS[algo]):
            return algo
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in ("sac", "td3"):
        if f".{algo}." in module:
            return algo
    return None


# --------------------------------------------------------------------------- file names


def metadata_path(model_path: str | os.PathLike[str]) -> Path:
    """The metadata JSON of a model: same stem, ``.json``."""
    return Path(model_path).with_suffix(".json")


def vecnormalize_path(model_path: str | os.PathLike[str]) -> Path:
    """Where the VecNormalize statistics of a model are saved: ``<stem>_vecnormalize.pkl``."""
    path = Path(model_path)
    return path.with_name(path.stem + "_vecnormalize.pkl")


def replay_buffer_path(model_path: str | os.PathLike[str]) -> Path:
    """Where the replay buffer of a model is saved: ``<stem>_replay_buffer.pkl``."""
    path = Path(model_path)
    return path.with_name(path.stem + "_replay_buffer.pkl")


def checkpoint_paths(ckpt_dir: str | os.PathLike[str], steps: int) -> tuple[Path, Path, Path]:
    """(model, VecNormalize statistics, replay buffer) of the checkpoint at ``steps``."""
    d = Path(ckpt_dir)
    return (
        d / f"{CHECKPOINT_PREFIX}_{steps}_steps.zip",
        d / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl",
        d / f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl",
    )


def latest_checkpoint(ckpt_dir: str | os.PathLike[str]) -> tuple[int, Path] | None:
    """(timesteps, model zip) of the newest checkpoint in ``ckpt_dir``, or None."""
    found = []
    for p in Path(ckpt_dir).glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        m = _CHECKPOINT_RE.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return max(found) if found else None


# --------------------------------------------------------------------------- reading


def read_metadata(model_path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The metadata JSON beside a model (same stem, ``.json``), or None if there is none."""
    path = metadata_path(model_path)
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def obs_normalization(venv: Any) -> dict[str, Any]:
    """A ``VecNormalize``'s observation statistics, enough to normalize at inference.

    Returns:
        ``{"mean", "var"}`` (lists of the encoded observation's length), ``"count"``
        (samples seen), ``"clip_obs"`` and ``"epsilon"`` (VecNormalize's settings).
    """
    rms = venv.obs_rms
    return {
        "mean": np.asarray(rms.mean, dtype=np.float64).tolist(),
        "var": np.asarray(rms.var, dtype=np.float64).tolist(),
        "count": float(rms.count),
        "clip_obs": float(venv.clip_obs),
        "epsilon": float(venv.epsilon),
    }


def load_obs_normalization(model_path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """:func:`obs_normalization` of the VecNormalize pickle saved beside a model.

    Looks for ``<stem>_vecnormalize.pkl`` and, for a checkpoint
    ``rl_model_<n>_steps.zip``, ``rl_model_vecnormalize_<n>_steps.pkl``. None when
    there is neither. Unpickling needs stable-baselines3.
    """
    path = Path(model_path)
    pkl = vecnormalize_path(path)
    match = _STEPS_STEM_RE.match(path.stem)
    if not pkl.is_file() and match is not None:
        pkl = path.with_name(f"{match.group(1)}_vecnormalize_{match.group(2)}_steps.pkl")
    if not pkl.is_file():
        return None
    with pkl.open("rb") as f:
        venv = pickle.load(f)  # written by VecNormalize.save during training
    return obs_normalization(venv)
