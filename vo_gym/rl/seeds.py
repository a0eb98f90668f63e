"""One model per seed, trained in parallel through the benchmark engine's backends.

:func:`train_seeds` runs :func:`vo_gym.rl.train` once per seed, into
``out_dir/seed_<seed>/``, as tasks of a :class:`~vo_gym.evaluation.backends.LocalBackend`
(worker processes) or a :class:`~vo_gym.evaluation.backends.RayBackend` (one Ray task per
seed), and summarizes the seeds' last evaluations: mean ± sample standard deviation and
the range over seeds. Each run is an ordinary training run (stable-baselines3, its own
metadata, checkpoints and ``resume``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vo_gym.artifacts import BEST_MODEL, FINAL_MODEL, read_metadata
from vo_gym.evaluation.stats import Spread
from vo_gym.rl.environments import TEST_SEED_BASE
from vo_gym.validation import check_choice, check_int

__all__ = [
    "MODEL_CHOICES",
    "SeedRun",
    "SeedsSummary",
    "Spread",
    "score_seeds",
    "seed_dir",
    "seed_dirs",
    "train_seeds",
]

MODEL_CHOICES: dict[str, str] = {"best": BEST_MODEL, "final": FINAL_MODEL}
"""Which model of a seed's run is scored: the evaluation callback's best (selected on
the evaluation seeds, never the held-out ones) or the final one."""


def seed_dir(out_dir: str | os.PathLike[str], seed: int) -> Path:
    """The run directory of one seed."""
    return Path(out_dir) / f"seed_{seed}"


def seed_dirs(out_dir: str | os.PathLike[str]) -> dict[int, Path]:
    """The ``seed_<s>`` folders under ``out_dir``, by seed, in seed order."""
    root = Path(out_dir)
    found = {}
    if root.is_dir():
        for child in root.iterdir():
            name = child.name
            if child.is_dir() and name.startswith("seed_") and name[5:].isdigit():
                found[int(name[5:])] = child
    return dict(sorted(found.items()))


@dataclass(frozen=True)
class SeedRun:
    """One seed's trained model and its last evaluation (NaN when none was made).

    Attributes:
        seed, model: the seed and the saved model's path.
        timesteps: env steps trained. wall_time_s: training time [s].
        mean_reward: mean return of the last evaluation. success_rate: its share of
            successes (NaN when the env reports none).
        heldout_success: success rate on the held-out seeds (``heldout_eval`` of the
            model's metadata; NaN when not scored). heldout_time_s: mean time to goal of
            those successes [s] (NaN without any). heldout_episodes: how many (0: none).
    """

    seed: int
    model: Path
    timesteps: int
    wall_time_s: float
    mean_reward: float
    success_rate: float
    heldout_success: float = math.nan
    heldout_time_s: float = math.nan
    heldout_episodes: int = 0

    @classmethod
    def read(cls, seed: int, model: Path) -> SeedRun:
        """From a trained model's metadata."""
        meta = read_metadata(model) or {}
        last = meta.get("last_eval") or {}
        success = last.get("success_rate")
        held = meta.get("heldout_eval") or {}
        ttg = held.get("time_to_goal_mean_s")
        return cls(
            seed=seed,
            model=model,
            timesteps=int(meta.get("num_timesteps", 0)),
            wall_time_s=float(meta.get("wall_time_s", math.nan)),
            mean_reward=float(last.get("mean_reward", math.nan)),
            success_rate=math.nan if success is None else float(success),
            heldout_success=float(held.get("success_rate", math.nan)),
            heldout_time_s=math.nan if ttg is None else float(ttg),
            heldout_episodes=int(held.get("episodes", 0)),
        )


@dataclass(frozen=True)
class SeedsSummary:
    """The seeds' runs (in seed order) and the spread of their last evaluations."""

    runs: list[SeedRun]

    @property
    def mean_reward(self) -> Spread:
        """Last-evaluation mean return over seeds."""
        return Spread.of([r.mean_reward for r in self.runs])

    @property
    def success_rate(self) -> Spread:
        """Last-evaluation success rate over seeds."""
        return Spread.of([r.success_rate for r in self.runs])

    @property
    def heldout_success(self) -> Spread:
        """Held-out success rate over the scored seeds."""
        return Spread.of([r.heldout_success for r in self.runs])

    @property
    def heldout_time(self) -> Spread:
        """Held-out mean time to goal [s] over the scored seeds."""
        return Spread.of([r.heldout_time_s for r in self.runs])

    def lines(self) -> list[str]:
        """The summary as report lines: one per seed, then mean ± std over seeds."""
        out = []
        for r in self.runs:
            line = f"seed {r.seed}: {r.model} ({r.timesteps} timesteps"
            line += "), " if math.isnan(r.wall_time_s) else f", {r.wall_time_s:.1f} s), "
            line += "last evaluation " if math.isnan(r.mean_reward) else ""
            line += f"return {r.mean_reward:.2f}" if math.isfinite(r.mean_reward) else "–"
            line += "" if math.isnan(r.success_rate) else f", success {r.success_rate:.0%}"
            if r.heldout_episodes:
                line += f"; held-out success {r.heldout_success:.0%} of {r.heldout_episodes}"
                if math.isfinite(r.heldout_time_s):
                    line += f", time to goal {r.heldout_time_s:.2f} s"
            out.append(line)
        n = len(self.runs)
        out.append(f"over {n} seeds: return {self.mean_reward.format()}")
        if self.success_rate.n:
            out.append(f"over {n} seeds: success rate {self.success_rate.format()}")
        if self.heldout_success.n:
            out.append(
                f"over {self.heldout_success.n} seeds: held-out success rate "
                f"{self.heldout_success.format()}"
            )
        if self.heldout_time.n:
            out.append(
                f"over {self.heldout_time.n} seeds: held-out time to goal [s] "
                f"{self.heldout_time.format()}"
            )
        return out


def _train_one(job: tuple[int, dict[str, Any]]) -> str:
    """Train one seed (a module-level function, so worker processes and Ray can run it)."""
    from vo_gym.rl.train import train

    seed, kwargs = job
    return str(train(seed=seed, **kwargs))


def train_seeds(
    algo: str,
    env_id: str,
    timesteps: int,
    seeds: Sequence[int],
    out_dir: str | os.PathLike[str],
    backend: Any = None,
    **train_kwargs: Any,
) -> SeedsSummary:
    """Train one model per seed, in parallel on ``backend``, and summarize them.

    Args:
        seeds: distinct seeds (each a :func:`vo_gym.rl.train` ``seed``).
        out_dir: seed ``s`` trains into ``out_dir/seed_<s>/``.
        backend: a :class:`~vo_gym.evaluation.backends.LocalBackend` or
            :class:`~vo_gym.evaluation.backends.RayBackend` (default: one seed after the other
            in this process). On a multi-machine Ray cluster ``out_dir`` must be on a
            file system every node shares.
        train_kwargs: the other arguments of :func:`vo_gym.rl.train` (``progress`` is
            forced off in parallel runs).

    Raises:
        ValueError: no seeds, repeated seeds, or ``seed``/``out_dir`` in ``train_kwargs``.
    """
    from vo_gym.evaluation.backends import LocalBackend

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, got {seeds}")
    clash = sorted({"seed", "out_dir"} & set(train_kwargs))
    if clash:
        raise ValueError(f"train_seeds sets {clash} itself (seeds, out_dir/seed_<s>)")
    backend = backend or LocalBackend(1)
    parallel = not (isinstance(backend, LocalBackend) and backend.n_jobs == 1)
    kwargs = {"algo": algo, "env_id": env_id, "timesteps": timesteps, **train_kwargs}
    if parallel:
        kwargs["progress"] = False
    jobs = [(s, {**kwargs, "out_dir": str(seed_dir(out_dir, s))}) for s in seeds]
    models: dict[int, Path] = {}

    def sink(job: tuple[int, dict[str, Any]], path: str) -> None:
        models[job[0]] = Path(path)

    backend.map(_train_one, jobs, sink)
    return SeedsSummary([SeedRun.read(s, models[s]) for s in seeds])


def score_seeds(
    out_dir: str | os.PathLike[str],
    episodes: int = 100,
    seed: int = TEST_SEED_BASE,
    model: str = "best",
    n_jobs: int = 1,
) -> SeedsSummary:
    """Score every seed's model of a :func:`train_seeds` run on held-out seeds.

    Runs :func:`vo_gym.rl.evaluate_heldout` (seeds ``seed .. seed + episodes - 1``, the
    episodes of ``vo-gym bench -n episodes --seed seed``) on each ``out_dir/seed_<s>``'s
    model, one seed after the other, and writes the figures into that model's metadata
    (``heldout_eval``).

    Args:
        model: "best" (``best_model.zip``, the evaluation callback's pick; the final
            model when a run has none) or "final" (``model.zip``).
        n_jobs: worker processes of each evaluation.

    Raises:
        FileNotFoundError: no ``seed_<s>`` folder with a model under ``out_dir``.
        ValueError: a bad argument (named in the message).
    """
    from vo_gym.rl.heldout import evaluate_heldout

    model = check_choice("model", model, tuple(MODEL_CHOICES))
    episodes = check_int("episodes", episodes, 1)
    runs = []
    for s, folder in seed_dirs(out_dir).items():
        path = folder / MODEL_CHOICES[model]
        if not path.is_file():
            path = folder / FINAL_MODEL
        if not path.is_file():
            continue
        evaluate_heldout(path, episodes=episodes, seed=seed, n_jobs=n_jobs)
        runs.append(SeedRun.read(s, path))
    if not runs:
        raise FileNotFoundError(
            f"no trained seed under {out_dir} (expected {out_dir}/seed_<s>/{FINAL_MODEL}, "
            "as `vo-gym train ... --seeds S1 S2 --out DIR` writes)"
        )
    return SeedsSummary(runs)
