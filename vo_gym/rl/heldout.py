"""Scoring a trained model on held-out seeds, the figures its metadata reports."""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

import planners
from vo_gym.artifacts import metadata_path, read_metadata
from vo_gym.rl.environments import TEST_SEED_BASE
from vo_gym.rl.metadata import write_metadata
from vo_gym.validation import check_int

__all__ = ["evaluate_heldout"]


def evaluate_heldout(
    model_path: str | os.PathLike[str],
    episodes: int = 100,
    seed: int = TEST_SEED_BASE,
    n_jobs: int = 1,
    write: bool = True,
) -> dict[str, Any]:
    """Score a trained model on held-out seeds ``seed .. seed + episodes - 1``.

    Runs :func:`vo_gym.evaluation.evaluate` with the model as a deterministic policy on
    the env (and env kwargs) recorded in its metadata. With ``write``, the figures are
    stored under ``"heldout_eval"`` in the model's metadata JSON.

    Returns:
        ``{"seed": first seed, "episodes": n, "success_rate", "collision_rate",
        "timeout_rate", "success_ci95": [lo, hi], "time_to_goal_mean_s" (successes;
        NaN, written as null, when there is none), "outcomes": per-seed outcome list}``.

    Raises:
        FileNotFoundError: no metadata JSON beside the model.
    """
    from vo_gym.evaluation.runner import evaluate

    path = Path(model_path)
    meta = read_metadata(path)
    if meta is None:
        raise FileNotFoundError(f"no metadata {metadata_path(path)} beside {path}")
    episodes = check_int("episodes", episodes, 1)
    seed = check_int("seed", seed, 0)
    factory = functools.partial(planners.make, meta["algo"], path=str(path.resolve()))
    result = evaluate(
        factory,
        meta["env_id"],
        episodes=episodes,
        seed=seed,
        n_jobs=n_jobs,
        env_kwargs=meta.get("env_kwargs") or None,
        progress=False,
    )
    summary = result.summary
    outcomes = [r.outcome for r in result.records]
    ttg = [r.time_to_goal for r in result.records if r.outcome == "success"]
    figures = {
        "seed": seed,
        "episodes": episodes,
        "success_rate": summary.success.rate,
        "success_ci95": [summary.success.low, summary.success.high],
        "collision_rate": summary.collision.rate,
        "timeout_rate": summary.timeout.rate,
        "time_to_goal_mean_s": float(np.mean(ttg)) if ttg else math.nan,
        "outcomes": outcomes,
    }
    if write:
        meta["heldout_eval"] = figures
        write_metadata(path, meta)
    return figures
