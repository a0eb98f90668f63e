"""One training run, in named steps: check the settings, build the envs, build (or
resume) the model, record the metadata, attach the callbacks, learn, save the artifacts.

Stable-baselines3 and torch are imported when :func:`train` runs, not before.
"""

from __future__ import annotations

import copy
import importlib.util
import logging
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.artifacts import (
    CHECKPOINT_DIR,
    CHECKPOINT_PREFIX,
    EVALUATIONS,
    FINAL_MODEL,
    algo_class,
    obs_normalization,
    replay_buffer_path,
    require_sb3,
    vecnormalize_path,
)
from vo_gym.rl.environments import (
    TEST_SEED_BASE,
    EnvFactory,
    evaluation_seeds,
    make_vec_env,
    training_seed,
)
from vo_gym.rl.hyperparameters import check_hyperparameters, default_hyperparameters
from vo_gym.rl.metadata import (
    command_line,
    encoder_settings,
    git_commit,
    library_versions,
    reward_weights,
    write_metadata,
)
from vo_gym.rl.resume import resume_model
from vo_gym.rl.settings import RunSettings, check_settings

__all__ = ["train"]

logger = logging.getLogger(__name__)


@dataclass
class _Model:
    """The model of a run, its (possibly VecNormalize-wrapped) training env, and where
    it starts: the timesteps done before and the earlier segments' records."""

    model: Any
    venv: Any
    done_before: int
    segments: list[dict[str, Any]]


def train(
    algo: str,
    env_id: str,
    timesteps: int,
    n_envs: int = 1,
    seed: int = 0,
    out_dir: str | os.PathLike[str] = "runs/rl",
    env_kwargs: dict[str, Any] | None = None,
    resume: bool = False,
    progress: bool = True,
    eval_freq: int = 10_000,
    eval_episodes: int = 20,
    checkpoint_freq: int = 50_000,
    normalize: bool | None = None,
    hyperparameters: dict[str, Any] | None = None,
    encoder_kwargs: dict[str, Any] | None = None,
    vec_env: str = "auto",
    torch_threads: int = 1,
    device: str = "cpu",
    command: str | None = None,
    time_limit_s: float | None = None,
    policy: str = "mlp",
) -> Path:
    """Train ``algo`` on ``env_id`` for ``timesteps`` env steps and save the model.

    Args:
        algo: "ppo", "sac" or "td3" (stable-baselines3, ``MlpPolicy``; see ``policy``).
        env_id: a registered vo_gym id, e.g. "vo_gym/SCurve-v1".
        timesteps: total env steps of the run (all envs together; on resume, the total
            including the steps already done).
        n_envs: parallel training envs (≥ 1).
        seed: seeds the algorithm (torch, numpy) and the training envs (``seed + i``).
        out_dir: where the model, metadata, checkpoints and logs go (see
            :mod:`vo_gym.rl`).
        env_kwargs: ``gymnasium.make`` overrides of the env config.
        resume: continue from the newest checkpoint or final model in ``out_dir`` (model,
            replay buffer, VecNormalize statistics; the timestep count continues).
        progress: show a progress bar (stderr).
        eval_freq: evaluate every this many env steps (all envs); 0 disables.
        eval_episodes: episodes per evaluation (fixed seeds, see
            :mod:`vo_gym.rl.environments`).
        checkpoint_freq: save a checkpoint every this many env steps; 0 disables.
        normalize: wrap in ``VecNormalize`` (obs and reward); None means PPO only.
        hyperparameters: overrides of :func:`default_hyperparameters` (constructor
            arguments; ``action_noise_std`` for TD3's Gaussian exploration noise).
        encoder_kwargs: settings of the observation encoding (order, scales, clip).
        vec_env: "auto" (Dummy for one env, Subproc for more), "dummy", "subproc" or
            "native" (:class:`vo_gym.rl.native.NativeVecEnv`: the copies stepped as one
            numpy batch, the same episodes as "dummy"; ids of :data:`envs.vector.VECTOR_IDS`).
        torch_threads: torch intra-op threads (1 suits small MLPs on shared cores).
        device: torch device.
        command: the command line recorded in the metadata (default ``sys.argv``).
        time_limit_s: stop this run's training after this much wall time [s] (checked
            every step; the model is saved as usual, ``num_timesteps`` in the metadata
            says how far it got). None: no limit.
        policy: "mlp" (``MlpPolicy`` on the flat encoding) or "attention" (the same
            policy with :class:`vo_gym.rl.attention.CrowdAttention` as its features
            extractor, sizes from the algorithm's hyperparameters file). On resume it
            must be the run's own.

    Returns:
        The path of the saved final model (``out_dir/model.zip``).

    Raises:
        ValueError: a bad argument (named in the message).
        FileNotFoundError: ``resume`` with nothing to resume in ``out_dir``.
        ImportError: stable-baselines3 or torch is not installed.
    """
    require_sb3("training")
    import torch

    run = check_settings(
        algo=algo,
        policy=policy,
        env_id=env_id,
        timesteps=timesteps,
        n_envs=n_envs,
        seed=seed,
        out_dir=out_dir,
        env_kwargs=env_kwargs,
        resume=resume,
        progress=progress,
        eval_freq=eval_freq,
        eval_episodes=eval_episodes,
        checkpoint_freq=checkpoint_freq,
        normalize=normalize,
        hyperparameters=hyperparameters,
        encoder_kwargs=encoder_kwargs,
        vec_env=vec_env,
        torch_threads=torch_threads,
        device=device,
        command=command,
        time_limit_s=time_limit_s,
    )
    check_hyperparameters(run.algo, run.hyperparameters)  # before any env is built
    run.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(run.torch_threads)

    eval_seeds = evaluation_seeds(run.seed, run.eval_episodes)
    venv, eval_venv = _build_envs(run, eval_seeds)
    try:
        hp, noise_std = _hyperparameters(run)
        built = _build_model(run, venv, hp, noise_std)
        venv = built.venv
        if run.normalize:
            from stable_baselines3.common.vec_env import VecNormalize

            eval_venv = VecNormalize(eval_venv, training=False, norm_obs=True, norm_reward=False)
        train_seed = training_seed(run.seed, len(built.segments))
        built.model.get_env().seed(train_seed)

        remaining = run.timesteps - built.done_before
        base_meta = _base_metadata(run, venv, hp, noise_std, train_seed, eval_seeds)
        if remaining <= 0:
            logger.info(
                "%s already holds %d >= %d timesteps; nothing to train",
                run.out, built.done_before, run.timesteps,
            )  # fmt: skip
            return run.out / FINAL_MODEL

        callbacks, use_rich = _callbacks(run, base_meta, eval_venv, remaining)
        wall, rate = _learn(run, built, callbacks, use_rich, remaining)
        return _save_artifacts(run, built, base_meta, wall, rate)
    finally:
        venv.close()
        eval_venv.close()


def _hyperparameters(run: RunSettings) -> tuple[dict[str, Any], float | None]:
    """(constructor arguments, TD3's action-noise std or None) of the run."""
    # deep copy: SB3 edits policy_kwargs in place (adds use_sde), which would leak
    # into the caller's dict and break a later run with another algorithm
    hp = copy.deepcopy(
        {
            **default_hyperparameters(run.algo, run.n_envs, run.policy),
            **(run.hyperparameters or {}),
        }
    )
    if run.policy == "attention":
        from vo_gym.rl.attention import CrowdAttention

        hp["policy_kwargs"] = {"features_extractor_class": CrowdAttention, **hp["policy_kwargs"]}
    noise_std = hp.pop("action_noise_std", None)
    if noise_std is not None and run.algo != "td3":
        raise ValueError("action_noise_std is a TD3 setting; use it with algo='td3' only")
    return hp, noise_std


# --------------------------------------------------------------------------- envs


def _build_envs(run: RunSettings, eval_seeds: list[int]) -> tuple[Any, Any]:
    """(training vector env, evaluation vector env), both under ``VecMonitor``."""
    from stable_baselines3.common.vec_env import VecMonitor

    if run.vec_env == "native":
        from vo_gym.rl.native import NativeVecEnv

        batch = NativeVecEnv(run.env_id, run.n_envs, run.env_kwargs, run.encoder_kwargs)
        venv = VecMonitor(batch, info_keywords=("is_success",))
    else:
        train_fns = [
            EnvFactory(run.env_id, run.env_kwargs, run.encoder_kwargs) for _ in range(run.n_envs)
        ]
        venv = VecMonitor(make_vec_env(train_fns, run.vec_env), info_keywords=("is_success",))
    eval_fn = EnvFactory(run.env_id, run.env_kwargs, run.encoder_kwargs, eval_seeds)
    eval_venv = VecMonitor(make_vec_env([eval_fn], "dummy"), info_keywords=("is_success",))
    return venv, eval_venv


# --------------------------------------------------------------------------- model


def _tensorboard_dir(run: RunSettings) -> str | None:
    return str(run.out / "tb") if importlib.util.find_spec("tensorboard") is not None else None


def _build_model(
    run: RunSettings, venv: Any, hp: dict[str, Any], noise_std: float | None
) -> _Model:
    """A new model, or with ``run.resume`` the newest saved state of ``run.out``."""
    if run.resume:
        return _Model(*resume_model(run, venv, _tensorboard_dir(run)))
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecNormalize

    if run.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=hp["gamma"])
    if noise_std is not None:
        n_act = venv.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n_act), noise_std * np.ones(n_act))
    model = algo_class(run.algo, "training")(
        "MlpPolicy",
        venv,
        seed=run.seed,
        device=run.device,
        tensorboard_log=_tensorboard_dir(run),
        verbose=0,
        **hp,
    )
    return _Model(model, venv, 0, [])


# --------------------------------------------------------------------------- metadata


def _base_metadata(
    run: RunSettings,
    venv: Any,
    hp: dict[str, Any],
    noise_std: float | None,
    train_seed: int,
    eval_seeds: list[int],
) -> dict[str, Any]:
    """What every model of the run records: the run's settings, seeds and machine."""
    return {
        "algo": run.algo,
        "policy": run.policy,
        "env_id": run.env_id,
        "env_kwargs": run.env_kwargs,
        "seed": run.seed,
        "timesteps": run.timesteps,
        "n_envs": run.n_envs,
        "vec_env": type(venv.unwrapped).__name__ if hasattr(venv, "unwrapped") else run.vec_env,
        "normalize": bool(run.normalize),
        "hyperparameters": {**hp, **({"action_noise_std": noise_std} if noise_std else {})},
        "encoder": encoder_settings(run.env_id, run.env_kwargs, run.encoder_kwargs),
        "reward_weights": reward_weights(run.env_id, run.env_kwargs),
        "train_env_seeds": [train_seed + i for i in range(run.n_envs)],
        "eval_seeds": [eval_seeds[0], eval_seeds[-1]],
        "test_seed_base": TEST_SEED_BASE,
        "command": run.command if run.command is not None else command_line(),
        "call": (
            f"vo_gym.rl.train(algo={run.algo!r}, policy={run.policy!r}, env_id={run.env_id!r}, "
            f"timesteps={run.timesteps}, n_envs={run.n_envs}, seed={run.seed}, "
            f"env_kwargs={run.env_kwargs!r}, normalize={run.normalize!r}, "
            f"hyperparameters={run.hyperparameters!r}, encoder_kwargs={run.encoder_kwargs!r})"
        ),
        "versions": library_versions(),
        "git_commit": git_commit(),
        "device": run.device,
        "torch_threads": run.torch_threads,
        "machine": {"processor": platform.machine(), "cpu_count": os.cpu_count()},
    }


# --------------------------------------------------------------------------- callbacks


def _callbacks(
    run: RunSettings, base_meta: dict[str, Any], eval_venv: Any, remaining: int
) -> tuple[list[Any], bool]:
    """(the run's callbacks, whether SB3's rich progress bar is used instead of tqdm)."""
    from vo_gym.rl import callbacks as cb

    out = run.out
    callbacks: list[Any] = [cb.StepRate()]
    if run.time_limit_s is not None:
        callbacks.append(cb.TimeLimit(run.time_limit_s))
    if run.checkpoint_freq:
        callbacks.append(
            cb.PruningCheckpoint(
                save_freq=max(run.checkpoint_freq // run.n_envs, 1),
                save_path=str(out / CHECKPOINT_DIR),
                name_prefix=CHECKPOINT_PREFIX,
                save_replay_buffer=run.algo != "ppo",
                save_vecnormalize=bool(run.normalize),
            )
        )
    if run.eval_freq:
        callbacks.append(
            cb.ContinuedEval(
                eval_venv,
                resume=run.resume,
                callback_on_new_best=cb.SaveNormalizationOnBest(out, base_meta),
                n_eval_episodes=run.eval_episodes,
                eval_freq=max(run.eval_freq // run.n_envs, 1),
                log_path=str(out),
                best_model_save_path=str(out),
                deterministic=True,
                verbose=0,
            )
        )
    use_rich = run.progress and importlib.util.find_spec("rich") is not None
    if run.progress and not use_rich:
        callbacks.append(cb.TqdmBar(remaining))
    return callbacks, use_rich


# --------------------------------------------------------------------------- learn and save


def _learn(
    run: RunSettings, built: _Model, callbacks: list[Any], use_rich: bool, remaining: int
) -> tuple[float, float]:
    """Train for ``remaining`` env steps; returns (wall time [s], env steps per second)."""
    from stable_baselines3.common.callbacks import CallbackList

    logger.info(
        "training %s on %s for %d steps (%d envs) into %s",
        run.algo, run.env_id, remaining, run.n_envs, run.out,
    )  # fmt: skip
    t0 = time.perf_counter()
    built.model.learn(
        total_timesteps=remaining,
        callback=CallbackList(callbacks),
        reset_num_timesteps=not run.resume,
        progress_bar=use_rich,
        tb_log_name=run.algo,
    )
    wall = time.perf_counter() - t0
    steps_done = int(built.model.num_timesteps) - built.done_before
    rate = steps_done / wall if wall > 0 else math.nan
    logger.info("trained %d steps in %.1f s: %.0f env steps/s", steps_done, wall, rate)
    return wall, rate


def _save_artifacts(
    run: RunSettings, built: _Model, base_meta: dict[str, Any], wall: float, rate: float
) -> Path:
    """Save the final model, its sidecars and metadata; returns the model's path."""
    model, out = built.model, run.out
    model_path = out / FINAL_MODEL
    model.save(str(model_path))
    meta = dict(base_meta)
    meta["num_timesteps"] = int(model.num_timesteps)
    meta["time_limit_s"] = run.time_limit_s
    segments = [
        *built.segments,
        {
            "from_timestep": built.done_before,
            "to_timestep": int(model.num_timesteps),
            "wall_time_s": round(wall, 3),
            "env_steps_per_s": round(rate, 1),
            "command": meta["command"],
        },
    ]
    meta["segments"] = segments
    meta["wall_time_s"] = round(sum(s["wall_time_s"] for s in segments), 3)
    meta["env_steps_per_s"] = round(
        (meta["num_timesteps"] - segments[0]["from_timestep"]) / meta["wall_time_s"], 1
    )
    norm_env = model.get_vec_normalize_env()
    if norm_env is not None:
        norm_env.save(str(vecnormalize_path(model_path)))
        meta["obs_normalization"] = obs_normalization(norm_env)
    if run.algo != "ppo":
        model.save_replay_buffer(str(replay_buffer_path(model_path)))
    last_eval = _last_evaluation(out / EVALUATIONS)
    if last_eval is not None:
        meta["last_eval"] = last_eval
    write_metadata(model_path, meta)
    return model_path


def _last_evaluation(evals: Path) -> dict[str, Any] | None:
    """The evaluation callback's last figures (timestep, mean reward, success rate)."""
    if not evals.is_file():
        return None
    data = np.load(evals)
    return {
        "timestep": int(data["timesteps"][-1]),
        "mean_reward": float(np.mean(data["results"][-1])),
        "success_rate": float(np.mean(data["successes"][-1]))
        if "successes" in data and len(data["successes"])
        else None,
    }
