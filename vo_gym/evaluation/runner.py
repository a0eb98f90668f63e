"""Evaluate a policy for many seeded episodes, in this process or in worker processes.

Seeds. Episode ``i`` of an evaluation with base ``seed`` uses seed ``seed + i`` for both
``env.reset(seed=...)`` and ``policy.reset(seed=...)``. An episode therefore depends on its
seed only, never on which process ran it or in which order: :func:`evaluate` gives the same
records (timing fields aside) with any ``n_jobs``, and ``resume`` can run the missing seeds
alone.

Parallel runs. With ``n_jobs > 1`` the episodes run in worker processes started with the
``forkserver`` context (``spawn`` where forkserver is unavailable). Each worker builds its
own env and policy once, so both must be given as picklable recipes: an env id (plus
``env_kwargs``) or a picklable env factory, and a planner name, a :class:`PlannerFactory`,
``functools.partial(planners.make, "vo-mpc")`` or any module-level ``factory(env) -> Policy``.
Those workers re-import the calling script's main module, so a script that calls
:func:`evaluate` with ``n_jobs > 1`` must do so under ``if __name__ == "__main__":``.

Files (``out_dir``): ``run.json`` (the run's configuration), ``episodes.jsonl`` (one JSON line
per finished episode, appended and flushed as episodes finish, so an interrupted run keeps
them), ``episodes.csv`` and ``summary.json`` (written atomically at the end),
``episodes.parquet`` when pyarrow happens to be importable, and ``traces/seed_<seed>.npz``
with ``record=True``.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import logging
import multiprocessing
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vo_gym.evaluation.records import EpisodeRecord, EpisodeTrace, EvaluationResult, summarize
from vo_gym.evaluation.results import EpisodeLog
from vo_gym.evaluation.rollout import run_batch, run_episode
from vo_gym.evaluation.store import json_safe
from vo_gym.validation import check_int

__all__ = ["EnvFactory", "PlannerFactory", "evaluate"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlannerFactory:
    """Picklable recipe ``planners.make(name, env, **options)`` for parallel evaluation."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)

    def __call__(self, env: Any) -> Any:
        import planners

        return planners.make(self.name, env, **self.options)

    def describe(self) -> str:
        """``"vo-mpc"`` or ``"vo(heuristic='tg')"``."""
        if not self.options:
            return self.name
        opts = ", ".join(f"{k}={v!r}" for k, v in sorted(self.options.items()))
        return f"{self.name}({opts})"


@dataclass(frozen=True)
class EnvFactory:
    """Picklable recipe ``gymnasium.make(env_id, **kwargs)`` (importing vo_gym first)."""

    env_id: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    def __call__(self) -> Any:
        import gymnasium

        import vo_gym  # noqa: F401  (registers the vo_gym ids)

        return gymnasium.make(self.env_id, **self.kwargs)

    def describe(self) -> str:
        """``"vo_gym/SCurve-v1"`` or with its kwargs."""
        if not self.kwargs:
            return self.env_id
        opts = ", ".join(f"{k}={v!r}" for k, v in sorted(self.kwargs.items()))
        return f"{self.env_id}({opts})"


def _is_policy(obj: Any) -> bool:
    return callable(getattr(obj, "act", None)) and callable(getattr(obj, "reset", None))


def _is_env(obj: Any) -> bool:
    return callable(getattr(obj, "step", None)) and callable(getattr(obj, "reset", None))


def _describe_callable(fn: Any) -> str:
    describe = getattr(fn, "describe", None)
    if callable(describe):
        return str(describe())
    if isinstance(fn, functools.partial):
        parts = [repr(a) for a in fn.args] + [f"{k}={v!r}" for k, v in sorted(fn.keywords.items())]
        return f"{_describe_callable(fn.func)}({', '.join(parts)})"
    module = getattr(fn, "__module__", None) or type(fn).__module__
    name = getattr(fn, "__qualname__", None) or type(fn).__qualname__
    return f"{module}.{name}"


def _policy_factory(policy_or_factory: Any) -> tuple[Callable[[Any], Any] | None, Any, str]:
    """(factory, instance, description) for what :func:`evaluate` was given."""
    if isinstance(policy_or_factory, str):
        factory = PlannerFactory(policy_or_factory)
        return factory, None, factory.describe()
    if _is_policy(policy_or_factory):
        name = getattr(policy_or_factory, "name", None)
        kind = f"{type(policy_or_factory).__module__}.{type(policy_or_factory).__qualname__}"
        return None, policy_or_factory, f"{kind}({name!r})" if name else kind
    if callable(policy_or_factory):
        return policy_or_factory, None, _describe_callable(policy_or_factory)
    raise TypeError(
        "policy_or_factory must be a planner name, a Policy (reset/act) or a callable "
        f"factory(env) -> Policy, got {type(policy_or_factory).__name__}"
    )


def _env_factory(
    env_id_or_env: Any, env_kwargs: dict[str, Any] | None
) -> tuple[Callable[[], Any] | None, Any, str]:
    """(factory, instance, description) for what :func:`evaluate` was given."""
    if isinstance(env_id_or_env, str):
        factory = EnvFactory(env_id_or_env, dict(env_kwargs or {}))
        return factory, None, factory.describe()
    if env_kwargs:
        raise ValueError("env_kwargs can only be given with an env id (a str)")
    if _is_env(env_id_or_env):
        spec = getattr(env_id_or_env, "spec", None)
        desc = getattr(spec, "id", None) or type(env_id_or_env).__qualname__
        return None, env_id_or_env, str(desc)
    if callable(env_id_or_env):
        return env_id_or_env, None, _describe_callable(env_id_or_env)
    raise TypeError(
        "env_id_or_env must be an env id, a gymnasium env or a callable factory() -> env, "
        f"got {type(env_id_or_env).__name__}"
    )


# --------------------------------------------------------------------------- evaluate

_WORKER: dict[str, Any] = {}  # per worker process: its env, policy and settings


def _worker_init(
    env_factory: Callable[[], Any],
    policy_factory: Callable[[Any], Any],
    reset_options: dict[str, Any],
    record: bool,
    max_steps: int | None,
) -> None:
    env = env_factory()
    _WORKER.update(
        env=env,
        policy=policy_factory(env),
        reset_options=reset_options,
        record=record,
        max_steps=max_steps,
    )


def _worker_run(seed: int) -> tuple[EpisodeRecord, EpisodeTrace | None]:
    return run_episode(
        _WORKER["env"],
        _WORKER["policy"],
        seed,
        _WORKER["reset_options"],
        _WORKER["record"],
        _WORKER["max_steps"],
    )


_BROKEN_POOL = (
    "evaluate(n_jobs > 1): a worker process died before finishing its episodes. The workers "
    "start by re-importing the calling script, so a script must call evaluate() under "
    '`if __name__ == "__main__":`; otherwise use n_jobs=1. (The episodes finished '
    "before it are kept in out_dir for resume.)"
)


def _mp_context() -> multiprocessing.context.BaseContext:
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    return multiprocessing.get_context(method)


def evaluate(
    policy_or_factory: Any,
    env_id_or_env: Any,
    episodes: int = 20,
    seed: int = 0,
    n_jobs: int = 1,
    env_kwargs: dict[str, Any] | None = None,
    reset_options: dict[str, Any] | None = None,
    record: bool = False,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool = True,
    max_steps: int | None = None,
    vector_envs: int | None = None,
) -> EvaluationResult:
    """Evaluate a policy on ``episodes`` seeded episodes of an env.

    Episode ``i`` uses seed ``seed + i`` (env and policy), so the records do not depend
    on ``n_jobs`` (the wall-clock latency fields aside, see :data:`TIMING_FIELDS`).

    Args:
        policy_or_factory: a planner name (``planners.make(name, env)``), a picklable
            ``factory(env) -> Policy`` (e.g. :class:`PlannerFactory` or
            ``functools.partial(planners.make, "vo-mpc")``), or a Policy instance
            (``n_jobs=1`` only).
        env_id_or_env: a registered env id (made with ``env_kwargs``), a picklable
            ``factory() -> env``, or an env instance (``n_jobs=1`` only).
        episodes: number of episodes (≥ 1).
        seed: base seed (≥ 0).
        n_jobs: worker processes (≥ 1); 1 runs in this process.
        env_kwargs: keyword arguments of ``gymnasium.make`` (env id only).
        reset_options: ``options`` of every ``env.reset``, e.g. ``{"canonical": True}``.
        record: keep an :class:`EpisodeTrace` per episode (also saved under ``out_dir``).
        out_dir: directory for ``episodes.jsonl``, ``episodes.csv``, ``summary.json`` and
            traces; None writes nothing.
        resume: with ``out_dir``, keep the episodes already finished there (same policy,
            env and options, else ValueError) and run only the missing seeds.
        progress: show a tqdm progress bar on stderr (only when stderr is a terminal).
        max_steps: stop an episode after this many steps as a timeout (None: only the
            env's own truncation ends it).
        vector_envs: run the episodes on the id's native vector env of this many copies
            (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``), one
            policy per copy from the factory (:func:`~vo_gym.evaluation.rollout.run_batch`):
            the same records as the serial run. Needs an env id with a native vector env
            (``vo_gym.VECTOR_IDS``; another id is a ValueError that names them), a policy
            name or factory, and ``n_jobs=1``. None: one env.

    Returns:
        The :class:`EvaluationResult`, records in seed order.

    Raises:
        ValueError: a bad argument (named in the message).
        RuntimeError: ``n_jobs > 1`` and a worker process died (typically a script that
            calls evaluate without an ``if __name__ == "__main__":`` guard).
        Exception: whatever an episode raised; the episodes finished before it are kept in
            ``out_dir`` for ``resume``.
    """
    episodes = check_int("episodes", episodes, 1)
    seed = check_int("seed", seed, 0)
    n_jobs = check_int("n_jobs", n_jobs, 1)
    if max_steps is not None:
        max_steps = check_int("max_steps", max_steps, 1)
    if resume and out_dir is None:
        raise ValueError("resume=True needs an out_dir to resume from")
    policy_factory, policy, policy_desc = _policy_factory(policy_or_factory)
    env_factory, env, env_desc = _env_factory(env_id_or_env, env_kwargs)
    if n_jobs > 1 and (policy_factory is None or env_factory is None):
        what = "policy" if policy_factory is None else "env"
        raise ValueError(
            f"n_jobs > 1 runs episodes in other processes and needs a picklable {what} "
            f"recipe (a name/id or a factory), got a {what} instance; use n_jobs=1"
        )
    if vector_envs is not None:
        vector_envs = check_int("vector_envs", vector_envs, 1)
        if n_jobs != 1 or not isinstance(env_id_or_env, str) or policy_factory is None:
            raise ValueError(
                "vector_envs needs an env id (a str), a policy name or factory (one policy "
                "per copy) and n_jobs=1"
            )
        import gymnasium as gym

        import vo_gym

        # gymnasium's own refusal names the id only; this one names the ids that have one
        if gym.spec(env_id_or_env).vector_entry_point is None:
            raise ValueError(
                f"{env_id_or_env!r} has no native vector env, so vector_envs cannot run on "
                f"it; the ids with one are {sorted(vo_gym.VECTOR_IDS)} (or leave "
                "vector_envs=None)"
            )
    options = dict(reset_options or {})
    seeds = [seed + i for i in range(episodes)]
    config = {
        "policy": policy_desc,
        "env": env_desc,
        "reset_options": options,
        "max_steps": max_steps,
        "seed": seed,
        "episodes": episodes,
        "record": record,
    }
    log = EpisodeLog(Path(out_dir), config, resume, record) if out_dir is not None else None
    done: dict[int, EpisodeRecord] = dict(log.done) if log else {}
    traces: dict[int, EpisodeTrace] = dict(log.traces) if log else {}
    todo = [s for s in seeds if s not in done]
    if log and len(todo) < len(seeds):
        logger.info("resume: %d of %d episodes already finished", len(seeds) - len(todo), episodes)

    def finished(rec: EpisodeRecord, trace: EpisodeTrace | None) -> None:
        done[rec.seed] = rec
        if trace is not None:
            traces[rec.seed] = trace
        if log is not None:
            log.add(rec, trace)

    from tqdm import tqdm

    # disable=None: tqdm draws only when stderr is a terminal (no bars in logs and pipes)
    bar = tqdm(
        total=len(todo),
        desc=f"{policy_desc} @ {env_desc}",
        disable=None if progress else True,
        unit="ep",
    )
    try:
        if todo and vector_envs is not None:
            import gymnasium as gym

            assert policy_factory is not None  # checked above
            venv = gym.make_vec(
                env_id_or_env,
                num_envs=min(vector_envs, len(todo)),
                vectorization_mode="vector_entry_point",
                autoreset_mode="disabled",
                **dict(env_kwargs or {}),
            )
            try:
                views = [venv.copy_view(j) for j in range(venv.num_envs)]
                policies = [policy_factory(view) for view in views]
                for rec, trace in run_batch(venv, policies, todo, options, record, max_steps):
                    finished(rec, trace)
                    bar.update(1)
            finally:
                venv.close()
        elif todo and n_jobs == 1:
            own_env = env is None
            env = env_factory() if own_env else env
            try:
                policy = policy_factory(env) if policy is None else policy
                for s in todo:
                    finished(*run_episode(env, policy, s, options, record, max_steps))
                    bar.update(1)
            finally:
                if own_env:
                    env.close()
        elif todo:
            workers = min(n_jobs, len(todo))
            with cf.ProcessPoolExecutor(
                max_workers=workers,
                mp_context=_mp_context(),
                initializer=_worker_init,
                initargs=(env_factory, policy_factory, options, record, max_steps),
            ) as pool:
                futures = [pool.submit(_worker_run, s) for s in todo]
                try:
                    for future in cf.as_completed(futures):
                        finished(*future.result())
                        bar.update(1)
                except cf.process.BrokenProcessPool as exc:
                    raise RuntimeError(_BROKEN_POOL) from exc
                except BaseException:
                    for f in futures:
                        f.cancel()
                    raise
    finally:
        bar.close()
        if log is not None:
            log.close()
    records = [done[s] for s in seeds]
    result = EvaluationResult(
        records=records,
        summary=summarize(records),
        traces={s: traces[s] for s in seeds if s in traces},
        config=json_safe(config),
    )
    if out_dir is not None:
        result.save(out_dir)
    return result
