"""Train stable-baselines3 agents (PPO, SAC, TD3) on the vo_gym environments.

Needs the ``[rl]`` extra (torch, stable-baselines3); they are imported inside the
functions, so importing this module does not need them.

What a run trains on. The env's own reward — the weighted sum of its named terms
(``info["rewards"]``) with the weights of :class:`envs.config.RewardWeights` unless
``env_kwargs`` overrides ``reward_weights``: progress toward the goal +1.0 per metre,
goal +10, collision -10, time -0.1 per second, smoothness -0.05 per m/s of command
change. The network sees :class:`envs.rl_wrappers.RobotCentricObservation`'s flat
vector (version :data:`envs.rl_wrappers.ENCODER_VERSION`); for PPO the observations
(and the rewards) are further normalized by ``VecNormalize``.

Seeds. Training env ``i`` (of ``n_envs``) is seeded once with ``seed + i`` and then draws
its episodes from that generator (a resumed segment ``s`` uses ``seed + 100 s + i``).
The evaluation callback's env cycles through the fixed seeds
``EVAL_SEED_BASE + seed*1000 + j`` (j < ``eval_episodes``), so every evaluation scores
the same episodes. Held-out test seeds for reporting start at
:data:`TEST_SEED_BASE` (10 000) and are never used here.

Files in ``out_dir``::

    model.zip                    the final model
    model.json                   metadata (algo, env, seed, command, versions, steps/s,
                                 wall time, encoder settings, VecNormalize obs statistics)
    model_vecnormalize.pkl       VecNormalize statistics (when normalizing)
    model_replay_buffer.pkl      replay buffer (off-policy algorithms, for resume)
    best_model.zip (+ .json, _vecnormalize.pkl)   the best model of the evaluations
    checkpoints/rl_model_<n>_steps.zip (+ replay buffer, vecnormalize)
    evaluations.npz              EvalCallback's results
    tb/                          TensorBoard logs, only when tensorboard is importable

A model's sidecar files share its stem, so :class:`planners.rl.RLPolicy` finds them.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import json
import logging
import math
import os
import platform
import re
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from vo_gym.validation import check_choice, check_int, check_real

__all__ = [
    "ALGOS",
    "EVAL_SEED_BASE",
    "TEST_SEED_BASE",
    "add_train_parser",
    "default_hyperparameters",
    "evaluate_heldout",
    "make_training_env",
    "read_metadata",
    "run_train_command",
    "train",
]

logger = logging.getLogger(__name__)

ALGOS: tuple[str, ...] = ("ppo", "sac", "td3")
"""Algorithms :func:`train` accepts."""

EVAL_SEED_BASE = 1_000_000
"""First seed of the evaluation callback's episodes (plus ``seed * 1000``)."""

TEST_SEED_BASE = 10_000
"""Held-out seeds for reporting start here; training and its evaluations never use them."""

_CHECKPOINT_PREFIX = "rl_model"
_CHECKPOINT_RE = re.compile(rf"^{_CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


def default_hyperparameters(algo: str, n_envs: int = 1) -> dict[str, Any]:
    """The constructor arguments :func:`train` gives the algorithm (before overrides).

    PPO: 1024 steps per env per update, minibatch 256, 10 epochs, lr 3e-4, γ 0.99,
    λ 0.95, two 64-unit tanh layers. SAC/TD3: 200 000-transition buffer, 1000 random
    steps first, batch 256, lr 3e-4, γ 0.99, two 256-unit ReLU layers.
    """
    algo = check_choice("algo", algo, ALGOS)
    if algo == "ppo":
        return {
            "n_steps": 1024,
            "batch_size": 256,
            "n_epochs": 10,
            "learning_rate": 3e-4,
            "gamma": 0.99,
            "gae_lambda": 0.95,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": [64, 64]},
        }
    common = {
        "buffer_size": 200_000,
        "learning_starts": 1000,
        "batch_size": 256,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [256, 256]},
    }
    if algo == "td3":
        common["action_noise_std"] = 0.1
    return common


# --------------------------------------------------------------------------- envs


class _CycleSeeds(gym.Wrapper):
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
        encoder_kwargs: settings of :class:`envs.rl_wrappers.RobotCentricObservation`.
        seeds: when given, resets without a seed take these in turn (evaluation envs).
    """
    from envs.rl_wrappers import RobotCentricObservation

    env = gym.make(env_id, **(env_kwargs or {}))
    env = RobotCentricObservation(env, **(encoder_kwargs or {}))
    if seeds is not None:
        env = _CycleSeeds(env, seeds)
    return env


class _EnvFn:
    """Picklable env factory for the vector-env workers."""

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
        import vo_gym  # noqa: F401 - registers the ids in spawned workers

        return make_training_env(self.env_id, self.env_kwargs, self.encoder_kwargs, self.seeds)


def _vec_env(fns: list[Callable[[], gym.Env]], kind: str) -> Any:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if kind == "subproc" or (kind == "auto" and len(fns) > 1):
        return SubprocVecEnv(fns)
    return DummyVecEnv(fns)


# --------------------------------------------------------------------------- callbacks


def _callbacks_module() -> Any:
    """Callback classes, built on first use (they subclass SB3's BaseCallback)."""
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class StepRate(BaseCallback):
        """Measures training throughput: env steps (all envs) per wall-clock second."""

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
        """Stops training once ``limit_s`` of wall time have passed."""

        def __init__(self, limit_s: float) -> None:
            super().__init__()
            self.limit_s = limit_s
            self.t0 = 0.0

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if time.perf_counter() - self.t0 < self.limit_s:
                return True
            logger.info(
                "time limit of %.0f s reached at %d steps", self.limit_s, self.num_timesteps
            )
            return False

    class TqdmBar(BaseCallback):
        """A tqdm progress bar over the run's timesteps (stderr)."""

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
        """Called by EvalCallback on a new best model: saves the matching sidecars."""

        def __init__(self, out_dir: Path, metadata: dict[str, Any]) -> None:
            super().__init__()
            self.out_dir = out_dir
            self.metadata = metadata

        def _on_step(self) -> bool:
            venv = self.model.get_vec_normalize_env()
            meta = dict(self.metadata)
            meta["num_timesteps"] = int(self.model.num_timesteps)
            meta["selected_by"] = "best mean reward of the evaluation callback"
            if venv is not None:
                venv.save(str(self.out_dir / "best_model_vecnormalize.pkl"))
                meta["obs_normalization"] = _obs_normalization(venv)
            _write_json(self.out_dir / "best_model.json", meta)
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

    return StepRate, TqdmBar, SaveNormalizationOnBest, PruningCheckpoint, TimeLimit


# --------------------------------------------------------------------------- metadata


def _obs_normalization(venv: Any) -> dict[str, Any]:
    """VecNormalize's observation statistics, enough to normalize at inference."""
    rms = venv.obs_rms
    return {
        "mean": np.asarray(rms.mean, dtype=np.float64).tolist(),
        "var": np.asarray(rms.var, dtype=np.float64).tolist(),
        "count": float(rms.count),
        "clip_obs": float(venv.clip_obs),
        "epsilon": float(venv.epsilon),
    }


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n")
    os.replace(tmp, path)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return repr(obj)


def read_metadata(model_path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The metadata JSON beside a model (same stem, ``.json``), or None if there is none."""
    path = Path(model_path).with_suffix(".json")
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def _versions() -> dict[str, str]:
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


def _git_commit() -> str | None:
    """The source checkout's HEAD commit (plus "+dirty" if it has changes), or None."""
    import subprocess

    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def _command_line() -> str:
    """This process's command line, as typed: ``python -m vo_gym.training ...``,
    ``python script.py ...`` or ``vo-gym train ...``."""
    argv0 = sys.argv[0] if sys.argv else ""
    if Path(argv0).resolve() == Path(__file__).resolve():
        return shlex.join(["python", "-m", "vo_gym.training", *sys.argv[1:]])
    if argv0.endswith(".py") or argv0 in ("", "-c"):
        return shlex.join(["python", *sys.argv])
    return shlex.join([Path(argv0).name, *sys.argv[1:]])


def _reward_weights(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, float]:
    from dataclasses import asdict

    env = gym.make(env_id, **env_kwargs)
    try:
        return asdict(env.unwrapped.config.reward_weights)
    finally:
        env.close()


# --------------------------------------------------------------------------- resume


def _latest_checkpoint(ckpt_dir: Path) -> tuple[int, Path] | None:
    found = []
    for p in ckpt_dir.glob(f"{_CHECKPOINT_PREFIX}_*_steps.zip"):
        m = _CHECKPOINT_RE.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return max(found) if found else None


def _resume_source(out_dir: Path) -> tuple[int, Path, Path | None, Path | None] | None:
    """(timesteps, model, vecnormalize, replay buffer) of the newest saved state."""
    candidates: list[tuple[int, Path, Path | None, Path | None]] = []
    latest = _latest_checkpoint(out_dir / "checkpoints")
    if latest is not None:
        n, path = latest
        d = path.parent
        vn = d / f"{_CHECKPOINT_PREFIX}_vecnormalize_{n}_steps.pkl"
        rb = d / f"{_CHECKPOINT_PREFIX}_replay_buffer_{n}_steps.pkl"
        candidates.append((n, path, vn if vn.is_file() else None, rb if rb.is_file() else None))
    final = out_dir / "model.zip"
    meta = read_metadata(final) if final.is_file() else None
    if meta is not None:
        vn = out_dir / "model_vecnormalize.pkl"
        rb = out_dir / "model_replay_buffer.pkl"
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


# --------------------------------------------------------------------------- train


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
) -> Path:
    """Train ``algo`` on ``env_id`` for ``timesteps`` env steps and save the model.

    Args:
        algo: "ppo", "sac" or "td3" (stable-baselines3, ``MlpPolicy``).
        env_id: a registered vo_gym id, e.g. "vo_gym/SCurve-v0".
        timesteps: total env steps of the run (all envs together; on resume, the total
            including the steps already done).
        n_envs: parallel training envs (≥ 1).
        seed: seeds the algorithm (torch, numpy) and the training envs (``seed + i``).
        out_dir: where the model, metadata, checkpoints and logs go (see module docs).
        env_kwargs: ``gymnasium.make`` overrides of the env config.
        resume: continue from the newest checkpoint or final model in ``out_dir`` (model,
            replay buffer, VecNormalize statistics; the timestep count continues).
        progress: show a progress bar (stderr).
        eval_freq: evaluate every this many env steps (all envs); 0 disables.
        eval_episodes: episodes per evaluation (fixed seeds, see module docs).
        checkpoint_freq: save a checkpoint every this many env steps; 0 disables.
        normalize: wrap in ``VecNormalize`` (obs and reward); None means PPO only.
        hyperparameters: overrides of :func:`default_hyperparameters` (constructor
            arguments; ``action_noise_std`` for TD3's Gaussian exploration noise).
        encoder_kwargs: settings of the observation encoding (order, scales, clip).
        vec_env: "auto" (Dummy for one env, Subproc for more), "dummy" or "subproc".
        torch_threads: torch intra-op threads (1 suits small MLPs on shared cores).
        device: torch device.
        command: the command line recorded in the metadata (default ``sys.argv``).
        time_limit_s: stop this run's training after this much wall time [s] (checked
            every step; the model is saved as usual, ``num_timesteps`` in the metadata
            says how far it got). None: no limit.

    Returns:
        The path of the saved final model (``out_dir/model.zip``).

    Raises:
        ValueError: a bad argument (named in the message).
        FileNotFoundError: ``resume`` with nothing to resume in ``out_dir``.
    """
    try:
        import stable_baselines3 as sb3
        import torch
    except ImportError as exc:
        raise ImportError(
            "training needs stable-baselines3 and torch: pip install 'vo-gym[rl]'"
        ) from exc
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    import vo_gym

    algo = check_choice("algo", algo, ALGOS)
    if env_id not in gym.registry:
        raise ValueError(f"env_id must be a registered id, e.g. {sorted(vo_gym.ENV_IDS)}")
    timesteps = check_int("timesteps", timesteps, 1)
    n_envs = check_int("n_envs", n_envs, 1, 64)
    seed = check_int("seed", seed, 0)
    eval_freq = check_int("eval_freq", eval_freq, 0)
    eval_episodes = check_int("eval_episodes", eval_episodes, 1)
    checkpoint_freq = check_int("checkpoint_freq", checkpoint_freq, 0)
    vec_env = check_choice("vec_env", vec_env, ("auto", "dummy", "subproc"))
    torch_threads = check_int("torch_threads", torch_threads, 1, 256)
    if time_limit_s is not None:
        time_limit_s = check_real("time_limit_s", time_limit_s, 0.0, math.inf, low_open=True)
    env_kwargs = dict(env_kwargs or {})
    encoder_kwargs = dict(encoder_kwargs or {})
    if normalize is None:
        normalize = algo == "ppo"
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(torch_threads)

    # --- envs
    train_fns = [_EnvFn(env_id, env_kwargs, encoder_kwargs) for _ in range(n_envs)]
    venv = VecMonitor(_vec_env(train_fns, vec_env), info_keywords=("is_success",))
    eval_seeds = [EVAL_SEED_BASE + seed * 1000 + j for j in range(eval_episodes)]
    eval_venv = VecMonitor(
        _vec_env([_EnvFn(env_id, env_kwargs, encoder_kwargs, eval_seeds)], "dummy"),
        info_keywords=("is_success",),
    )

    try:
        # --- model (new or resumed)
        algo_class = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
        # deep copy: SB3 edits policy_kwargs in place (adds use_sde), which would leak
        # into the caller's dict and break a later run with another algorithm
        hp = copy.deepcopy({**default_hyperparameters(algo, n_envs), **(hyperparameters or {})})
        noise_std = hp.pop("action_noise_std", None)
        if noise_std is not None and algo != "td3":
            raise ValueError("action_noise_std is a TD3 setting; use it with algo='td3' only")
        tb_dir = str(out / "tb") if importlib.util.find_spec("tensorboard") is not None else None
        done_before = 0
        segments: list[dict[str, Any]] = []
        if resume:
            source = _resume_source(out)
            if source is None:
                raise FileNotFoundError(
                    f"resume=True but {out} holds no checkpoint (checkpoints/{_CHECKPOINT_PREFIX}_"
                    "<n>_steps.zip) and no model.zip with metadata; train without resume first"
                )
            done_before, model_path, vn_path, rb_path = source
            old_meta = read_metadata(out / "model.zip") or read_metadata(out / "best_model.zip")
            if old_meta is not None:
                if old_meta.get("algo") != algo or old_meta.get("env_id") != env_id:
                    raise ValueError(
                        f"resume: {out} holds a {old_meta.get('algo')!r} run on "
                        f"{old_meta.get('env_id')!r}, not {algo!r} on {env_id!r}"
                    )
                segments = list(old_meta.get("segments", []))
            if normalize:
                if vn_path is None:
                    raise FileNotFoundError(
                        f"resume: no VecNormalize statistics beside {model_path} although "
                        "normalize is on"
                    )
                venv = VecNormalize.load(str(vn_path), venv)
                venv.training = True
            model = algo_class.load(
                str(model_path),
                env=venv,
                device=device,
                tensorboard_log=tb_dir,
                print_system_info=False,
            )
            if rb_path is not None and algo != "ppo":
                model.load_replay_buffer(str(rb_path))
            done_before = int(model.num_timesteps)
            logger.info("resuming %s from %s at %d timesteps", algo, model_path, done_before)
        else:
            if normalize:
                venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=hp["gamma"])
            if noise_std is not None:
                n_act = venv.action_space.shape[0]
                hp["action_noise"] = NormalActionNoise(np.zeros(n_act), noise_std * np.ones(n_act))
            model = algo_class(
                "MlpPolicy", venv, seed=seed, device=device, tensorboard_log=tb_dir, verbose=0, **hp
            )
        if normalize:
            eval_venv = VecNormalize(eval_venv, training=False, norm_obs=True, norm_reward=False)
        # a resumed segment draws fresh training episodes: env i of segment s gets seed+100s+i
        train_seed = seed + 100 * len(segments)
        model.get_env().seed(train_seed)

        remaining = timesteps - done_before
        base_meta: dict[str, Any] = {
            "algo": algo,
            "env_id": env_id,
            "env_kwargs": env_kwargs,
            "seed": seed,
            "timesteps": timesteps,
            "n_envs": n_envs,
            "vec_env": type(venv.unwrapped).__name__ if hasattr(venv, "unwrapped") else vec_env,
            "normalize": bool(normalize),
            "hyperparameters": {**hp, **({"action_noise_std": noise_std} if noise_std else {})},
            "encoder": _encoder_config(env_id, env_kwargs, encoder_kwargs),
            "reward_weights": _reward_weights(env_id, env_kwargs),
            "train_env_seeds": [train_seed + i for i in range(n_envs)],
            "eval_seeds": [eval_seeds[0], eval_seeds[-1]],
            "test_seed_base": TEST_SEED_BASE,
            "command": command if command is not None else _command_line(),
            "call": (
                f"vo_gym.training.train(algo={algo!r}, env_id={env_id!r}, timesteps={timesteps}, "
                f"n_envs={n_envs}, seed={seed}, env_kwargs={env_kwargs!r}, "
                f"normalize={normalize!r}, "
                f"hyperparameters={hyperparameters!r}, encoder_kwargs={encoder_kwargs!r})"
            ),
            "versions": _versions(),
            "git_commit": _git_commit(),
            "device": device,
            "torch_threads": torch_threads,
            "machine": {"processor": platform.machine(), "cpu_count": os.cpu_count()},
        }
        if remaining <= 0:
            logger.info(
                "%s already holds %d >= %d timesteps; nothing to train", out, done_before, timesteps
            )
            return out / "model.zip"

        # --- callbacks
        step_rate_cls, bar_cls, on_best_cls, ckpt_cls, limit_cls = _callbacks_module()
        step_rate = step_rate_cls()
        callbacks: list[Any] = [step_rate]
        if time_limit_s is not None:
            callbacks.append(limit_cls(time_limit_s))
        if checkpoint_freq:
            callbacks.append(
                ckpt_cls(
                    save_freq=max(checkpoint_freq // n_envs, 1),
                    save_path=str(out / "checkpoints"),
                    name_prefix=_CHECKPOINT_PREFIX,
                    save_replay_buffer=algo != "ppo",
                    save_vecnormalize=bool(normalize),
                )
            )
        if eval_freq:
            callbacks.append(
                EvalCallback(
                    eval_venv,
                    callback_on_new_best=on_best_cls(out, base_meta),
                    n_eval_episodes=eval_episodes,
                    eval_freq=max(eval_freq // n_envs, 1),
                    log_path=str(out),
                    best_model_save_path=str(out),
                    deterministic=True,
                    verbose=0,
                )
            )
        use_rich = progress and importlib.util.find_spec("rich") is not None
        if progress and not use_rich:
            callbacks.append(bar_cls(remaining))

        # --- learn
        logger.info(
            "training %s on %s for %d steps (%d envs) into %s", algo, env_id, remaining, n_envs, out
        )
        t0 = time.perf_counter()
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(callbacks),
            reset_num_timesteps=not resume,
            progress_bar=use_rich,
            tb_log_name=algo,
        )
        wall = time.perf_counter() - t0
        steps_done = int(model.num_timesteps) - done_before
        rate = steps_done / wall if wall > 0 else math.nan
        logger.info("trained %d steps in %.1f s: %.0f env steps/s", steps_done, wall, rate)

        # --- save
        model_path = out / "model.zip"
        model.save(str(model_path))
        meta = dict(base_meta)
        meta["num_timesteps"] = int(model.num_timesteps)
        meta["time_limit_s"] = time_limit_s
        segments.append(
            {
                "from_timestep": done_before,
                "to_timestep": int(model.num_timesteps),
                "wall_time_s": round(wall, 3),
                "env_steps_per_s": round(rate, 1),
                "command": meta["command"],
            }
        )
        meta["segments"] = segments
        meta["wall_time_s"] = round(sum(s["wall_time_s"] for s in segments), 3)
        meta["env_steps_per_s"] = round(
            (meta["num_timesteps"] - segments[0]["from_timestep"]) / meta["wall_time_s"], 1
        )
        norm_env = model.get_vec_normalize_env()
        if norm_env is not None:
            norm_env.save(str(out / "model_vecnormalize.pkl"))
            meta["obs_normalization"] = _obs_normalization(norm_env)
        if algo != "ppo":
            model.save_replay_buffer(str(out / "model_replay_buffer.pkl"))
        evals = out / "evaluations.npz"
        if evals.is_file():
            data = np.load(evals)
            meta["last_eval"] = {
                "timestep": int(data["timesteps"][-1]),
                "mean_reward": float(np.mean(data["results"][-1])),
                "success_rate": float(np.mean(data["successes"][-1]))
                if "successes" in data and len(data["successes"])
                else None,
            }
        _write_json(out / "model.json", meta)
        return model_path
    finally:
        venv.close()
        eval_venv.close()


def _encoder_config(
    env_id: str, env_kwargs: dict[str, Any], encoder_kwargs: dict[str, Any]
) -> dict[str, Any]:
    env = make_training_env(env_id, env_kwargs, encoder_kwargs)
    try:
        return env.get_wrapper_attr("encoder").config.to_dict()
    finally:
        env.close()


# --------------------------------------------------------------------------- held-out evaluation


def evaluate_heldout(
    model_path: str | os.PathLike[str],
    episodes: int = 100,
    seed: int = TEST_SEED_BASE,
    n_jobs: int = 1,
    write: bool = True,
) -> dict[str, Any]:
    """Score a trained model on held-out seeds ``seed .. seed + episodes - 1``.

    Runs :func:`vo_gym.bench.evaluate` with the model as a deterministic policy on
    the env (and env kwargs) recorded in its metadata. With ``write``, the figures are
    stored under ``"heldout_eval"`` in the model's metadata JSON.

    Returns:
        ``{"seed": first seed, "episodes": n, "success_rate", "collision_rate",
        "timeout_rate", "success_ci95": [lo, hi], "time_to_goal_mean_s" (successes),
        "outcomes": per-seed outcome list}``.

    Raises:
        FileNotFoundError: no metadata JSON beside the model.
    """
    import functools

    import planners
    from vo_gym.bench.runner import evaluate

    path = Path(model_path)
    meta = read_metadata(path)
    if meta is None:
        raise FileNotFoundError(f"no metadata {path.with_suffix('.json')} beside {path}")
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
        _write_json(path.with_suffix(".json"), meta)
    return figures


# --------------------------------------------------------------------------- command line


def add_train_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``train`` subcommand to an ``argparse`` subparsers object.

    The parser's ``func`` default is :func:`run_train_command`, so a CLI can call
    ``args.func(args)`` after parsing.
    """
    p = subparsers.add_parser(
        "train",
        help="train a PPO/SAC/TD3 baseline (needs the [rl] extra)",
        description="Train a stable-baselines3 agent on a vo_gym env; see vo_gym.training.",
    )
    p.add_argument("algo", nargs="?", choices=ALGOS, help="algorithm (or --algo)")
    p.add_argument("env_id", nargs="?", help="registered id, e.g. vo_gym/SCurve-v0 (or --env)")
    p.add_argument("--algo", dest="algo_option", choices=ALGOS, help="algorithm")
    p.add_argument("--env", dest="env_option", help="registered env id")
    p.add_argument("--timesteps", type=int, default=200_000, help="total env steps")
    p.add_argument("--n-envs", type=int, default=1, help="parallel training envs")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="output dir (default runs/<algo>_<env>)")
    p.add_argument(
        "--env-kwargs", default="{}", help="JSON dict of env overrides, e.g. '{\"dt\": 0.2}'"
    )
    p.add_argument(
        "--hyperparameters", default="{}", help="JSON dict of algorithm constructor overrides"
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evals")
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--checkpoint-freq", type=int, default=50_000)
    norm = p.add_mutually_exclusive_group()
    norm.add_argument("--normalize", dest="normalize", action="store_true", default=None)
    norm.add_argument("--no-normalize", dest="normalize", action="store_false")
    p.add_argument("--vec-env", choices=("auto", "dummy", "subproc"), default="auto")
    p.add_argument(
        "--time-limit", type=float, default=None, help="stop after this many wall seconds"
    )
    p.set_defaults(func=run_train_command)
    return p


def run_train_command(args: argparse.Namespace) -> int:
    """Run :func:`train` from parsed ``train`` arguments; prints the model path. Returns 0."""
    for positional, option, flag in (
        ("algo", "algo_option", "--algo"),
        ("env_id", "env_option", "--env"),
    ):
        given = {getattr(args, positional, None), getattr(args, option, None)} - {None}
        if len(given) != 1:
            raise ValueError(f"train needs exactly one {positional} (positional or {flag})")
        setattr(args, positional, given.pop())
    for name in ("env_kwargs", "hyperparameters"):
        try:
            value = json.loads(getattr(args, name))
        except json.JSONDecodeError as exc:
            raise ValueError(f"--{name.replace('_', '-')} must be a JSON object: {exc}") from None
        if not isinstance(value, dict):
            raise ValueError(f"--{name.replace('_', '-')} must be a JSON object, got {value!r}")
        setattr(args, name, value)
    out = args.out or f"runs/{args.algo}_{args.env_id.split('/')[-1]}"
    path = train(
        args.algo,
        args.env_id,
        args.timesteps,
        n_envs=args.n_envs,
        seed=args.seed,
        out_dir=out,
        env_kwargs=args.env_kwargs,
        resume=args.resume,
        progress=not args.no_progress,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        checkpoint_freq=args.checkpoint_freq,
        normalize=args.normalize,
        hyperparameters=args.hyperparameters,
        vec_env=args.vec_env,
        time_limit_s=args.time_limit,
    )
    sys.stdout.write(f"{path}\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vo_gym.training ALGO ENV_ID [options]`` (same options as ``vo-gym train``)."""
    parser = argparse.ArgumentParser(prog="python -m vo_gym.training")
    sub = parser.add_subparsers(dest="command", required=True)
    add_train_parser(sub)
    argv = ["train", *(sys.argv[1:] if argv is None else argv)]
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
