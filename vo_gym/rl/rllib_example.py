"""RLlib PPO on ``vo_gym/Crossing-v1``: two env runners, each stepping the native vector env.

Beyond one machine: RLlib's env runners are Ray actors, so the same script samples on
a Ray cluster (``--address auto``) as on a laptop (the default starts a local Ray). Each
env runner builds its copies of the scenario through the id's **native vector env**
(:mod:`envs.vector`): RLlib 2.61's ``SingleAgentEnvRunner`` calls
``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`` when
``gym_env_vectorize_mode`` is ``VECTOR_ENTRY_POINT``, and the env creator registered here
then returns one :class:`envs.vector.VoGymVectorEnv` of ``num_envs`` copies instead of
``num_envs`` single envs. The network sees the flat encoding of :mod:`vo_gym.encoding`
(:class:`envs.rl_wrappers.RobotCentricVectorObservation`), the observation
stable-baselines3 trains on (:func:`vo_gym.rl.make_training_env`); the reward is the
env's own.

Run it in the RLlib environment (``ray[rllib]`` pins ``gymnasium==1.2.2``, so it has a
venv of its own: ``make rllib-install``, pins in ``constraints-rllib.txt``)::

    .venv-rllib/bin/python -m vo_gym.rl.rllib_example --out runs/rllib --iterations 10

or from Python::

    from vo_gym.rl.rllib_example import RLlibSettings, train_rllib

    run = train_rllib(RLlibSettings(iterations=10), out_dir="runs/rllib")
    run.checkpoint  # restore with ray.rllib.algorithms.algorithm.Algorithm.from_checkpoint

Units: env steps are control periods of the env's ``dt`` (0.1 s for Crossing); returns
are in the env's reward units (see :class:`envs.config.RewardWeights`); times in
seconds. Needs ``ray[rllib]`` and torch (the ``rllib`` extra); importing this module
does not.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

__all__ = [
    "ENV_NAME",
    "IterationReport",
    "RLlibRun",
    "RLlibSettings",
    "build_config",
    "main",
    "make_rllib_env",
    "train_rllib",
]

logger = logging.getLogger(__name__)

ENV_NAME = "vo_gym_rllib"
"""The name :func:`train_rllib` registers :func:`make_rllib_env` under in Ray's tune
registry (the ``env`` of the RLlib config)."""


def make_rllib_env(config: dict[str, Any]) -> gym.Env | gym.vector.VectorEnv:
    """RLlib's env creator: the encoded native vector env, or one encoded single env.

    RLlib calls it with its ``env_config`` (an ``EnvContext``); in the
    ``VECTOR_ENTRY_POINT`` mode it adds ``num_envs``, and the creator returns a
    :class:`envs.rl_wrappers.RobotCentricVectorObservation` of
    :func:`envs.vector.make_vector_env` (next-step autoreset, as RLlib's env runner
    expects). Without ``num_envs`` (RLlib's ``sync``/``async`` modes, or an id without a
    native vector env) it returns :func:`vo_gym.rl.make_training_env`'s single env.

    Args:
        config: ``env_id`` (default "vo_gym/Crossing-v1"), ``env_kwargs`` (config
            overrides and ``max_episode_steps``, as ``gymnasium.make`` takes them),
            ``encoder_kwargs`` (the encoding's settings) and, from RLlib, ``num_envs``.

    Returns:
        The env, whose observation is the (batched) flat float32 encoding.
    """
    import vo_gym  # noqa: F401 - registers the ids in the env runner processes
    from envs.rl_wrappers import RobotCentricVectorObservation
    from envs.vector import VECTOR_IDS, make_vector_env
    from vo_gym.rl.environments import make_training_env

    env_id = config.get("env_id", "vo_gym/Crossing-v1")
    env_kwargs = dict(config.get("env_kwargs") or {})
    encoder_kwargs = dict(config.get("encoder_kwargs") or {})
    num_envs = config.get("num_envs")
    if num_envs is None:
        return make_training_env(env_id, env_kwargs, encoder_kwargs)
    if env_id not in VECTOR_IDS:
        raise ValueError(
            f"{env_id!r} has no native vector env (ids with one: {sorted(VECTOR_IDS)}); "
            "use vectorize_mode='sync'"
        )
    venv = make_vector_env(env_id, int(num_envs), autoreset_mode="next-step", **env_kwargs)
    return RobotCentricVectorObservation(venv, **encoder_kwargs)


@dataclass(frozen=True)
class RLlibSettings:
    """What one RLlib PPO run trains on and how long.

    Args:
        env_id: a vo_gym id; the native vector env needs one of
            :data:`envs.vector.VECTOR_IDS`.
        env_kwargs: ``gymnasium.make`` overrides (e.g. ``{"max_episode_steps": 100}``).
        num_env_runners: RLlib env runners (Ray actors), each with
            ``num_cpus_per_env_runner`` CPUs.
        num_envs_per_env_runner: copies each env runner steps as one batch.
        vectorize_mode: "vector_entry_point" (the native vector env), "sync" or "async"
            (gymnasium's vectorization of single envs).
        train_batch_size: env steps per training iteration (all runners together).
        minibatch_size: env steps per SGD minibatch.
        num_epochs: passes over each batch.
        lr: Adam's learning rate.
        gamma: discount per env step.
        hidden: the policy's and value function's hidden layer sizes.
        iterations: training iterations (``Algorithm.train()`` calls).
        seed: RLlib's seed (env runner i's copies are seeded from it on their first reset).
        torch_threads: torch threads of the driver (the learner) and of each env runner.
        num_cpus_per_env_runner: Ray CPUs each env runner reserves.
    """

    env_id: str = "vo_gym/Crossing-v1"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    num_env_runners: int = 2
    num_envs_per_env_runner: int = 4
    vectorize_mode: str = "vector_entry_point"
    train_batch_size: int = 2000
    minibatch_size: int = 250
    num_epochs: int = 4
    lr: float = 3e-4
    gamma: float = 0.99
    hidden: tuple[int, ...] = (64, 64)
    iterations: int = 5
    seed: int = 0
    torch_threads: int = 1
    num_cpus_per_env_runner: int = 1


@dataclass(frozen=True)
class IterationReport:
    """One training iteration's numbers, from RLlib's result dict.

    Attributes:
        iteration: 1-based.
        env_steps: env steps sampled so far, all runners (lifetime count).
        episodes: episodes completed so far, all runners.
        episode_return_mean: mean return of the recent completed episodes [reward
            units]; NaN while none has ended.
        episode_len_mean: their mean length [env steps]; NaN while none has ended.
        wall_s: seconds the iteration took.
    """

    iteration: int
    env_steps: int
    episodes: int
    episode_return_mean: float
    episode_len_mean: float
    wall_s: float


@dataclass(frozen=True)
class RLlibRun:
    """What :func:`train_rllib` returns.

    Attributes:
        checkpoint: the saved algorithm's directory (``Algorithm.from_checkpoint``).
        iterations: one report per training iteration.
        vectorize_mode: the gymnasium vectorization the env runners used.
        runner_envs: per remote env runner, the class of its env (unwrapped) and its
            number of copies, as the runners report them: ``("CrossingVectorEnv", 4)``
            for the native vector env, ``("SyncVectorEnv", 4)`` for gymnasium's.
    """

    checkpoint: Path
    iterations: list[IterationReport]
    vectorize_mode: str
    runner_envs: list[tuple[str, int]]


def build_config(settings: RLlibSettings) -> Any:
    """RLlib's ``PPOConfig`` for ``settings``, on the new API stack (RLModule, Learner,
    ``SingleAgentEnvRunner``): env :data:`ENV_NAME`, one local learner.

    Raises:
        ValueError: ``vectorize_mode`` is not a ``gymnasium.VectorizeMode`` value.
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    modes = [mode.value for mode in gym.VectorizeMode]
    if settings.vectorize_mode not in modes:
        raise ValueError(f"vectorize_mode must be one of {modes}, got {settings.vectorize_mode!r}")
    env_config = {"env_id": settings.env_id, "env_kwargs": dict(settings.env_kwargs)}
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .environment(env=ENV_NAME, env_config=env_config)
        .framework("torch")
        .env_runners(
            num_env_runners=settings.num_env_runners,
            num_envs_per_env_runner=settings.num_envs_per_env_runner,
            gym_env_vectorize_mode=gym.VectorizeMode(settings.vectorize_mode),
            num_cpus_per_env_runner=settings.num_cpus_per_env_runner,
        )
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=settings.train_batch_size,
            minibatch_size=settings.minibatch_size,
            num_epochs=settings.num_epochs,
            lr=settings.lr,
            gamma=settings.gamma,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(settings.hidden)))
        .debugging(seed=settings.seed)
    )


def _report(iteration: int, result: dict[str, Any], wall_s: float) -> IterationReport:
    """The numbers of one ``Algorithm.train()`` result."""
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        EPISODE_LEN_MEAN,
        EPISODE_RETURN_MEAN,
        NUM_ENV_STEPS_SAMPLED_LIFETIME,
        NUM_EPISODES_LIFETIME,
    )

    runners = result.get(ENV_RUNNER_RESULTS, {})
    steps = result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, runners.get(NUM_ENV_STEPS_SAMPLED_LIFETIME))
    return IterationReport(
        iteration=iteration,
        env_steps=int(steps or 0),
        episodes=int(runners.get(NUM_EPISODES_LIFETIME, 0) or 0),
        episode_return_mean=float(runners.get(EPISODE_RETURN_MEAN, math.nan)),
        episode_len_mean=float(runners.get(EPISODE_LEN_MEAN, math.nan)),
        wall_s=wall_s,
    )


def _runner_env(runner: Any) -> tuple[str, int]:
    """The class name of an env runner's unwrapped env and its number of copies."""
    return type(runner.env.unwrapped).__name__, int(runner.num_envs)


def train_rllib(
    settings: RLlibSettings,
    out_dir: str | Path,
    address: str | None = "local",
) -> RLlibRun:
    """Train RLlib PPO with ``settings`` and save the algorithm under ``out_dir/checkpoint``.

    Registers :func:`make_rllib_env` as :data:`ENV_NAME` in Ray's tune registry, starts
    (or joins) Ray, builds :func:`build_config`'s algorithm, calls ``train()``
    ``settings.iterations`` times (logging each at INFO), saves it and stops it. Ray is
    shut down again when this call started it.

    Args:
        settings: the run's settings.
        out_dir: directory of the checkpoint (created).
        address: Ray's address: "local" starts a Ray instance of
            ``num_env_runners * num_cpus_per_env_runner`` CPUs here; "auto" or
            "ray://host:10001" joins a cluster; None lets ``ray.init`` decide.

    Returns:
        The checkpoint's path and the iterations' numbers.
    """
    import ray
    import torch
    from ray.tune.registry import register_env

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(settings.torch_threads)
    threads = str(settings.torch_threads)
    started = not ray.is_initialized()
    if started:
        options: dict[str, Any] = {
            "address": address,
            "include_dashboard": False,
            "runtime_env": {"env_vars": {"OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}},
        }
        if address == "local":
            options["num_cpus"] = max(1, settings.num_env_runners) * max(
                1, settings.num_cpus_per_env_runner
            )
        ray.init(**options)
    try:
        register_env(ENV_NAME, make_rllib_env)
        algo = build_config(settings).build_algo()
        try:
            runner_envs = list(
                algo.env_runner_group.foreach_env_runner(_runner_env, local_env_runner=False)
            )
            logger.info("env runners' envs (class, copies): %s", runner_envs)
            reports = []
            for i in range(1, settings.iterations + 1):
                start = time.perf_counter()
                result = algo.train()
                report = _report(i, result, time.perf_counter() - start)
                reports.append(report)
                logger.info(
                    "iteration %d: %d env steps, %d episodes, return mean %.3f, "
                    "length mean %.1f steps, %.1f s",
                    report.iteration,
                    report.env_steps,
                    report.episodes,
                    report.episode_return_mean,
                    report.episode_len_mean,
                    report.wall_s,
                )
            checkpoint = Path(algo.save_to_path((out / "checkpoint").resolve()))
            logger.info("checkpoint saved to %s", checkpoint)
        finally:
            algo.stop()
    finally:
        if started:
            ray.shutdown()
    return RLlibRun(checkpoint, reports, settings.vectorize_mode, runner_envs)


def _parser() -> argparse.ArgumentParser:
    defaults = RLlibSettings()
    p = argparse.ArgumentParser(
        prog="python -m vo_gym.rl.rllib_example",
        description="RLlib PPO on a vo_gym id with the native vector env; saves a checkpoint.",
    )
    p.add_argument("--out", required=True, help="directory of the checkpoint")
    p.add_argument("--env", default=defaults.env_id, help="a vo_gym id")
    p.add_argument("--iterations", type=int, default=defaults.iterations)
    p.add_argument("--num-env-runners", type=int, default=defaults.num_env_runners)
    p.add_argument("--envs-per-runner", type=int, default=defaults.num_envs_per_env_runner)
    p.add_argument(
        "--vectorize-mode",
        default=defaults.vectorize_mode,
        choices=[mode.value for mode in gym.VectorizeMode],
        help="vector_entry_point: the native vector env; sync/async: gymnasium's",
    )
    p.add_argument("--train-batch", type=int, default=defaults.train_batch_size)
    p.add_argument("--minibatch", type=int, default=defaults.minibatch_size)
    p.add_argument("--epochs", type=int, default=defaults.num_epochs)
    p.add_argument("--max-episode-steps", type=int, default=None, help="the id's by default")
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument(
        "--address", default="local", help="Ray: local (start one here), auto, ray://host:port"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """The command line: parse, train, log where the checkpoint is; returns 0."""
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    env_kwargs = (
        {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    )
    settings = RLlibSettings(
        env_id=args.env,
        env_kwargs=env_kwargs,
        num_env_runners=args.num_env_runners,
        num_envs_per_env_runner=args.envs_per_runner,
        vectorize_mode=args.vectorize_mode,
        train_batch_size=args.train_batch,
        minibatch_size=args.minibatch,
        num_epochs=args.epochs,
        iterations=args.iterations,
        seed=args.seed,
    )
    train_rllib(settings, args.out, address=args.address)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
