"""The envs an RL agent trains and is evaluated on, and how they are seeded.

:func:`make_training_env` is the one way to get the observation an agent trains on:
``gymnasium.make`` wrapped in :class:`envs.RobotCentricObservation`. Use it with
stable-baselines3's own API::

    from stable_baselines3 import PPO
    from vo_gym.rl import make_training_env

    model = PPO("MlpPolicy", make_training_env("vo_gym/SCurve-v1")).learn(10_000)

Seeds. Training env ``i`` (of ``n_envs``) is seeded once with ``seed + i`` and then
draws its episodes from that generator (a resumed segment ``s`` uses
``seed + 100 s + i``, :func:`training_seed`). The evaluation callback's env cycles
through the fixed seeds ``EVAL_SEED_BASE + seed*1000 + j`` (j < ``eval_episodes``,
:func:`evaluation_seeds`), so every evaluation scores the same episodes. Held-out test
seeds for reporting start at :data:`TEST_SEED_BASE` (10 000) and are never used in
training.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym

from envs.rl_wrappers import RobotCentricObservation

__all__ = [
    "EVAL_SEED_BASE",
    "TEST_SEED_BASE",
    "CycleSeeds",
    "EnvFactory",
    "evaluation_seeds",
    "make_training_env",
    "make_vec_env",
    "training_seed",
]

EVAL_SEED_BASE = 1_000_000
"""First seed of the evaluation callback's episodes (plus ``seed * 1000``)."""

TEST_SEED_BASE = 10_000
"""Held-out seeds for reporting start here; training and its evaluations never use them."""

VEC_ENVS: tuple[str, ...] = ("auto", "dummy", "subproc", "native")
"""Accepted kinds of vector env: Dummy for one env and Subproc for more, either, or the
native batch (:class:`vo_gym.rl.native.NativeVecEnv`, for the ids of
:data:`envs.vector.VECTOR_IDS`)."""


def training_seed(seed: int, segment: int) -> int:
    """The seed of training env 0 in the run's ``segment``-th segment (0 for a fresh run).

    Env ``i`` gets this plus ``i``: a resumed segment draws fresh training episodes.
    """
    return seed + 100 * segment


def evaluation_seeds(seed: int, episodes: int) -> list[int]:
    """The fixed seeds of the evaluation callback's ``episodes`` episodes for run ``seed``."""
    return [EVAL_SEED_BASE + seed * 1000 + j for j in range(episodes)]


class CycleSeeds(gym.Wrapper):
    """Resets with the next seed of a fixed list (cyclically) when reset gets no seed.

    The evaluation callback resets without seeds; this makes each evaluation score the
    same episodes, so successive evaluations are comparable.
    """

    def __init__(self, env: gym.Env, seeds: Sequence[int]) -> None:
        super().__init__(env)
        self._seeds = [int(s) for s in seeds]
        self._next = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset with ``seed``, or with the next seed of the list when it is None."""
        if seed is None:
            seed = self._seeds[self._next % len(self._seeds)]
            self._next += 1
        return self.env.reset(seed=seed, options=options)


def make_training_env(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    encoder_kwargs: dict[str, Any] | None = None,
    seeds: Sequence[int] | None = None,
) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs)`` wrapped in the RL observation encoding.

    Args:
        env_id: a registered vo_gym id, e.g. "vo_gym/SCurve-v1".
        env_kwargs: ``gymnasium.make`` overrides of the env config.
        encoder_kwargs: settings of :class:`envs.RobotCentricObservation` (order,
            position_scale [m], radius_scale [m], clip).
        seeds: when given, resets without a seed take these in turn (evaluation envs).

    Returns:
        The env, whose observation is the flat float32 vector of
        :mod:`vo_gym.encoding` (its encoder is ``env.get_wrapper_attr("encoder")``).
    """
    env = gym.make(env_id, **(env_kwargs or {}))
    env = RobotCentricObservation(env, **(encoder_kwargs or {}))
    if seeds is not None:
        env = CycleSeeds(env, seeds)
    return env


class EnvFactory:
    """Picklable :func:`make_training_env` call for the vector-env workers."""

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any],
        encoder_kwargs: dict[str, Any],
        seeds: Sequence[int] | None = None,
    ) -> None:
        self.env_id = env_id
        self.env_kwargs = env_kwargs
        self.encoder_kwargs = encoder_kwargs
        self.seeds = None if seeds is None else list(seeds)

    def __call__(self) -> gym.Env:
        """A fresh env (registers the ids first, for spawned workers)."""
        import vo_gym  # noqa: F401 - registers the ids in spawned workers

        return make_training_env(self.env_id, self.env_kwargs, self.encoder_kwargs, self.seeds)


def make_vec_env(fns: list[Callable[[], gym.Env]], kind: str) -> Any:
    """A stable-baselines3 vector env of ``fns``: ``kind`` is "auto", "dummy" or "subproc"
    (the native batch is built from an id, not from env factories: see
    :class:`vo_gym.rl.native.NativeVecEnv`).

    Raises:
        ValueError: ``kind`` is "native" or unknown.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if kind not in ("auto", "dummy", "subproc"):
        raise ValueError(
            f"make_vec_env builds 'auto', 'dummy' or 'subproc' vector envs, got {kind!r}; "
            "the native one is vo_gym.rl.native.NativeVecEnv(env_id, n_envs, ...)"
        )

    if kind == "subproc" or (kind == "auto" and len(fns) > 1):
        return SubprocVecEnv(fns)
    return DummyVecEnv(fns)
