"""The stable-baselines3 callbacks of a training run.

This module imports stable-baselines3 at its top: it is imported only when a run
starts (by :func:`vo_gym.rl.train`), so the rest of the package stays torch-free.
"""

from __future__ import annotations

import logging
import math
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

from vo_gym.artifacts import BEST_MODEL, obs_normalization, vecnormalize_path
from vo_gym.rl.metadata import write_metadata

__all__ = [
    "ContinuedEval",
    "PruningCheckpoint",
    "SaveNormalizationOnBest",
    "StepRate",
    "TimeLimit",
    "TqdmBar",
]

logger = logging.getLogger(__name__)


class StepRate(BaseCallback):
    """Measures training throughput: env steps (all envs) per wall-clock second.

    ``rate`` holds the latest figure [steps/s] (NaN before the first rollout ends); it
    is also logged as ``time/env_steps_per_s``.
    """

    def __init__(self) -> None:
        super().__init__()
        self.t0 = 0.0
        self.steps0 = 0
        self.rate = math.nan

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()
        self.steps0 = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        elapsed = time.perf_counter() - self.t0
        if elapsed > 0:
            self.rate = (self.model.num_timesteps - self.steps0) / elapsed
            self.logger.record("time/env_steps_per_s", self.rate)


class TimeLimit(BaseCallback):
    """Stops training once ``limit_s`` of wall time [s] have passed."""

    def __init__(self, limit_s: float) -> None:
        super().__init__()
        self.limit_s = limit_s
        self.t0 = 0.0

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if time.perf_counter() - self.t0 < self.limit_s:
            return True
        logger.info("time limit of %.0f s reached at %d steps", self.limit_s, self.num_timesteps)
        return False


class TqdmBar(BaseCallback):
    """A tqdm progress bar over the run's ``total`` timesteps (stderr)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=self.total, initial=0, unit="step", file=sys.stderr)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


class SaveNormalizationOnBest(BaseCallback):
    """Called by EvalCallback on a new best model: saves the matching sidecars.

    Writes the best model's metadata (``metadata`` plus the timestep count) and, when
    training normalizes, its VecNormalize statistics, into ``out_dir``.
    """

    def __init__(self, out_dir: Path, metadata: dict[str, Any]) -> None:
        super().__init__()
        self.out_dir = out_dir
        self.metadata = metadata

    def _on_step(self) -> bool:
        best = self.out_dir / BEST_MODEL
        venv = self.model.get_vec_normalize_env()
        meta = dict(self.metadata)
        meta["num_timesteps"] = int(self.model.num_timesteps)
        meta["selected_by"] = "best mean reward of the evaluation callback"
        if venv is not None:
            venv.save(str(vecnormalize_path(best)))
            meta["obs_normalization"] = obs_normalization(venv)
        write_metadata(best, meta)
        return True


class PruningCheckpoint(CheckpointCallback):
    """CheckpointCallback that keeps only the newest replay buffer (they are large)."""

    def _on_step(self) -> bool:
        result = super()._on_step()
        if self.save_replay_buffer and self.n_calls % self.save_freq == 0:
            buffers = sorted(
                Path(self.save_path).glob(f"{self.name_prefix}_replay_buffer_*_steps.pkl"),
                key=lambda p: int(re.findall(r"(\d+)_steps", p.name)[0]),
            )
            for old in buffers[:-1]:
                old.unlink()
        return result


class ContinuedEval(EvalCallback):
    """stable-baselines3's EvalCallback that continues an earlier run's evaluations.

    With ``resume`` and an ``evaluations.npz`` in ``log_path``, its time steps, returns,
    lengths and successes are loaded first, so the file keeps the whole run's learning
    curve, and the best mean return so far is the earlier segments' best: a resumed run
    replaces ``best_model.zip`` only with a better one. Without them it is EvalCallback.
    """

    def __init__(self, *args: Any, resume: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        path = Path(f"{self.log_path}.npz") if self.log_path is not None else None
        if not (resume and path is not None and path.is_file()):
            return
        with np.load(path) as earlier:
            self.evaluations_timesteps = [int(t) for t in earlier["timesteps"]]
            self.evaluations_results = [list(r) for r in earlier["results"]]
            self.evaluations_length = [list(n) for n in earlier["ep_lengths"]]
            if "successes" in earlier.files:
                self.evaluations_successes = [list(x) for x in earlier["successes"]]
        if self.evaluations_results:
            self.best_mean_reward = max(float(np.mean(r)) for r in self.evaluations_results)
