"""Resuming a training run from the newest state saved in its output folder."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from vo_gym.artifacts import (
    BEST_MODEL,
    CHECKPOINT_DIR,
    CHECKPOINT_PREFIX,
    FINAL_MODEL,
    algo_class,
    checkpoint_paths,
    latest_checkpoint,
    read_metadata,
    replay_buffer_path,
    vecnormalize_path,
)
from vo_gym.rl.settings import RunSettings

__all__ = ["resume_model", "resume_source"]

logger = logging.getLogger(__name__)


def resume_source(out_dir: Path) -> tuple[int, Path, Path | None, Path | None] | None:
    """(timesteps, model, vecnormalize, replay buffer) of the newest saved state."""
    candidates: list[tuple[int, Path, Path | None, Path | None]] = []
    latest = latest_checkpoint(out_dir / CHECKPOINT_DIR)
    if latest is not None:
        n, path = latest
        _, vn, rb = checkpoint_paths(path.parent, n)
        candidates.append((n, path, vn if vn.is_file() else None, rb if rb.is_file() else None))
    final = out_dir / FINAL_MODEL
    meta = read_metadata(final) if final.is_file() else None
    if meta is not None:
        vn = vecnormalize_path(final)
        rb = replay_buffer_path(final)
        candidates.append(
            (
                int(meta["num_timesteps"]),
                final,
                vn if vn.is_file() else None,
                rb if rb.is_file() else None,
            )
        )
    # on a tie prefer the final model: a checkpoint's replay buffer lacks the last transition
    return max(candidates, key=lambda c: (c[0], c[1] == final)) if candidates else None


def resume_model(
    run: RunSettings, venv: Any, tensorboard_log: str | None
) -> tuple[Any, Any, int, list[dict[str, Any]]]:
    """The newest model saved in ``run.out``, with its statistics and replay buffer.

    Returns:
        (model, training env — ``venv``, under the saved VecNormalize when normalizing —,
        timesteps done before, the earlier segments' records from the metadata).

    Raises:
        FileNotFoundError: nothing to resume, or VecNormalize statistics missing.
        ValueError: ``run.out`` holds a run of another algorithm, env or policy.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    out = run.out
    source = resume_source(out)
    if source is None:
        raise FileNotFoundError(
            f"resume=True but {out} holds no checkpoint ({CHECKPOINT_DIR}/{CHECKPOINT_PREFIX}_"
            f"<n>_steps.zip) and no {FINAL_MODEL} with metadata; train without resume first"
        )
    _, model_path, vn_path, rb_path = source
    segments: list[dict[str, Any]] = []
    old_meta = read_metadata(out / FINAL_MODEL) or read_metadata(out / BEST_MODEL)
    if old_meta is not None:
        if old_meta.get("algo") != run.algo or old_meta.get("env_id") != run.env_id:
            raise ValueError(
                f"resume: {out} holds a {old_meta.get('algo')!r} run on "
                f"{old_meta.get('env_id')!r}, not {run.algo!r} on {run.env_id!r}"
            )
        old_policy = old_meta.get("policy", "mlp")  # runs before --policy were MLP runs
        if old_policy != run.policy:
            raise ValueError(
                f"resume: {out} holds a run of policy {old_policy!r}, not {run.policy!r}; "
                f"resume it with policy={old_policy!r} (--policy {old_policy})"
            )
        segments = list(old_meta.get("segments", []))
    if run.normalize:
        if vn_path is None:
            raise FileNotFoundError(
                f"resume: no VecNormalize statistics beside {model_path} although normalize is on"
            )
        venv = VecNormalize.load(str(vn_path), venv)
        venv.training = True
    model = algo_class(run.algo, "training").load(
        str(model_path),
        env=venv,
        device=run.device,
        tensorboard_log=tensorboard_log,
        print_system_info=False,
    )
    if rb_path is not None and run.algo != "ppo":
        model.load_replay_buffer(str(rb_path))
    done_before = int(model.num_timesteps)
    logger.info("resuming %s from %s at %d timesteps", run.algo, model_path, done_before)
    return model, venv, done_before, segments
