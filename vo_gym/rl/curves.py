"""Learning curves of a run of several seeds: read them, and draw them in one figure.

A run of ``vo-gym train ... --seeds 0 1 2 --out RUN`` leaves ``RUN/seed_<s>/evaluations.npz``
(the evaluation callback's log: ``timesteps``, ``results`` — the return of each
evaluation episode — and ``successes``). :func:`learning_curves` reads them;
:func:`plot_learning_curves` draws the success rate and the mean return against env
steps, one line per seed and their mean (``vo-gym rl-curves RUN --out FIG.png``).

matplotlib (the ``[viz]`` extra) is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.artifacts import EVALUATIONS

__all__ = ["LearningCurve", "learning_curves", "mean_curve", "plot_learning_curves"]


@dataclass(frozen=True)
class LearningCurve:
    """One run's evaluations.

    Attributes:
        seed: the run's training seed (from its ``seed_<s>`` folder; -1 for a single
            run's own folder).
        timesteps: env steps (all envs) at each evaluation, (n,).
        mean_reward: mean return of each evaluation's episodes, (n,).
        success_rate: share of successful episodes of each evaluation in [0, 1], (n,)
            (NaN when the log has no successes).
    """

    seed: int
    timesteps: np.ndarray
    mean_reward: np.ndarray
    success_rate: np.ndarray

    @classmethod
    def read(cls, path: str | os.PathLike[str], seed: int) -> LearningCurve:
        """From an ``evaluations.npz``.

        Raises:
            ValueError: the file has no evaluations.
        """
        with np.load(path) as data:
            steps = np.asarray(data["timesteps"], dtype=np.int64)
            results = np.asarray(data["results"], dtype=np.float64)
            successes = data["successes"] if "successes" in data else None
            if steps.size == 0:
                raise ValueError(f"{path} holds no evaluation")
            if successes is not None and len(successes) == len(steps):
                success = np.asarray(successes, dtype=np.float64).mean(axis=1)
            else:
                success = np.full(steps.shape, math.nan)
        return cls(seed, steps, results.mean(axis=1), success)


def learning_curves(run_dir: str | os.PathLike[str]) -> list[LearningCurve]:
    """The curves of ``run_dir``'s seeds (``seed_<s>/evaluations.npz``), in seed order.

    A single run's folder (its own ``evaluations.npz``, no ``seed_<s>`` folders) gives
    one curve with seed -1.

    Raises:
        FileNotFoundError: no evaluation log under ``run_dir``.
    """
    from vo_gym.rl.seeds import seed_dirs

    root = Path(run_dir)
    found = [
        (s, d / EVALUATIONS) for s, d in seed_dirs(root).items() if (d / EVALUATIONS).is_file()
    ]
    if not found and (root / EVALUATIONS).is_file():
        found.append((-1, root / EVALUATIONS))
    if not found:
        raise FileNotFoundError(
            f"no {EVALUATIONS} under {root} (expected {root}/seed_<s>/{EVALUATIONS}, as "
            "`vo-gym train ... --seeds S1 S2 --out DIR` writes, with --eval-freq > 0)"
        )
    return [LearningCurve.read(path, seed) for seed, path in sorted(found)]


def mean_curve(curves: Sequence[LearningCurve]) -> LearningCurve:
    """The mean over seeds at the evaluation steps every curve has (seed -1).

    Runs with the same ``--eval-freq`` share their evaluation steps; one stopped
    early by ``--time-limit`` shortens the mean to its length.

    Raises:
        ValueError: no curves, or no evaluation step common to all.
    """
    if not curves:
        raise ValueError("mean_curve needs at least one curve")
    common = curves[0].timesteps
    for c in curves[1:]:
        common = np.intersect1d(common, c.timesteps)
    if common.size == 0:
        raise ValueError("the curves share no evaluation step; were they run with one eval_freq?")

    def at_common(c: LearningCurve, values: np.ndarray) -> np.ndarray:
        return values[np.searchsorted(c.timesteps, common)]

    reward = np.mean([at_common(c, c.mean_reward) for c in curves], axis=0)
    success = np.mean([at_common(c, c.success_rate) for c in curves], axis=0)
    return LearningCurve(-1, common, reward, success)


def _steps_label(x: float, _pos: object = None) -> str:
    """A tick label for env steps: 150000 → "150k", 1500000 → "1.5M"."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:g}k"
    return f"{x:g}"


def plot_learning_curves(
    run_dir: str | os.PathLike[str] | Sequence[LearningCurve],
    path: str | os.PathLike[str] | None = None,
    title: str | None = None,
) -> Any:
    """Success rate and mean return against env steps: one line per seed, and the mean.

    Args:
        run_dir: a multi-seed run's folder (see :func:`learning_curves`), or curves.
        path: save the figure there (format from the suffix) and close it.
        title: the figure's title (default: the folder's name).

    Returns:
        The matplotlib Figure (closed when saved).

    Raises:
        FileNotFoundError: no evaluation log under ``run_dir``.
        ImportError: matplotlib is not installed (the ``[viz]`` extra).
    """
    from vo_gym.evaluation.viz.common import pyplot, save_figure

    if isinstance(run_dir, str | os.PathLike):
        curves = learning_curves(run_dir)
        title = Path(run_dir).name if title is None else title
    else:
        curves = list(run_dir)
    plt = pyplot()
    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(10.0, 3.8), sharex=True)
    cmap = plt.get_cmap("tab10")
    has_success = any(np.isfinite(c.success_rate).any() for c in curves)
    for i, c in enumerate(curves):
        label = "run" if c.seed < 0 else f"seed {c.seed}"
        style = {"color": cmap(i % 10), "lw": 1.0, "alpha": 0.75, "label": label}
        ax_s.plot(c.timesteps, 100.0 * c.success_rate, **style)
        ax_r.plot(c.timesteps, c.mean_reward, **style)
    if len(curves) > 1:
        mean = mean_curve(curves)
        style = {"color": "black", "lw": 2.2, "label": f"mean of {len(curves)} seeds"}
        ax_s.plot(mean.timesteps, 100.0 * mean.success_rate, **style)
        ax_r.plot(mean.timesteps, mean.mean_reward, **style)
    ax_s.set_ylabel("success rate [%]" if has_success else "success rate (not logged)")
    ax_s.set_ylim(-2.0, 102.0)
    ax_r.set_ylabel("mean return")
    for ax in (ax_s, ax_r):
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(_steps_label)
        ax.grid(True, alpha=0.3)
    ax_r.legend(loc="lower right", fontsize="small")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
