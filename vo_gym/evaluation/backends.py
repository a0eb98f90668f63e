"""Run a benchmark suite's episodes on this machine or on a Ray cluster, into one store.

A suite run is a set of *jobs*, one per (cell, planner): an env recipe
(:class:`~vo_gym.evaluation.runner.EnvFactory`), a planner recipe
(:class:`~vo_gym.evaluation.runner.PlannerFactory`), reset options, a step limit and the seeds.
The missing seeds of each job are cut into *batches*; a worker runs a batch with
:func:`run_batch`, which builds the job's env and planner once per worker (kept in a small
per-worker cache) and runs :func:`~vo_gym.evaluation.rollout.run_episode` on each seed. An
episode depends on its seed only, so every backend gives the same records (the wall-clock
latency fields aside).

Backends:

- :class:`LocalBackend` (``n_jobs``): in this process (``n_jobs=1``), or one pool of
  ``n_jobs`` worker processes for the whole suite (the ``forkserver`` context, as
  :func:`vo_gym.evaluation.evaluate` uses).
- :class:`RayBackend`: one Ray actor per worker (``ray.init(address=...)`` joins a
  cluster, no address starts a local one), batches as actor tasks; Ray is imported only
  here, when the backend starts (the ``[ray]`` extra).

Both also :meth:`~LocalBackend.map` any picklable function over items (the RL seeds).
:func:`vo_gym.evaluation.suite_runs.run_suite` cuts a suite into batches and stores the
records; a run resumes from its store whatever backend wrote it.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import logging
import multiprocessing
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vo_gym.evaluation.records import EpisodeRecord
from vo_gym.evaluation.rollout import run_episode
from vo_gym.evaluation.runner import EnvFactory, PlannerFactory
from vo_gym.evaluation.suite import SuiteError
from vo_gym.validation import check_int

__all__ = [
    "BACKENDS",
    "Batch",
    "LocalBackend",
    "RayBackend",
    "clear_worker_cache",
    "make_backend",
    "mp_context",
    "run_batch",
]

logger = logging.getLogger(__name__)

BACKENDS: tuple[str, ...] = ("local", "ray")
"""Names accepted by :func:`make_backend`."""

_CACHE_SIZE = 4  # (env, policy) pairs a worker keeps


@dataclass(frozen=True)
class Batch:
    """Seeds of one job, run by one worker with one env and one planner.

    Attributes:
        key: the job, ``"<cell>/<planner>"`` (also the results directory under out_dir).
        env_factory, planner_factory: the picklable recipes.
        reset_options: ``options`` of every ``env.reset``.
        max_steps: step limit (a timeout), None: the env's own.
        seeds: the episodes' seeds, in order.
    """

    key: str
    env_factory: EnvFactory
    planner_factory: PlannerFactory
    reset_options: dict[str, Any]
    max_steps: int | None
    seeds: tuple[int, ...]


_CACHE: collections.OrderedDict[str, tuple[Any, Any]] = collections.OrderedDict()


def run_batch(batch: Batch) -> list[EpisodeRecord]:
    """Run a batch's episodes with this worker's env and planner for its job.

    The env and planner are built on the job's first batch in this process and kept for
    its later batches (the last few jobs are kept; older ones' envs are closed).
    """
    entry = _CACHE.get(batch.key)
    if entry is None:
        env = batch.env_factory()
        entry = (env, batch.planner_factory(env))
        _CACHE[batch.key] = entry
        while len(_CACHE) > _CACHE_SIZE:
            _, (old_env, _old_policy) = _CACHE.popitem(last=False)
            old_env.close()
    else:
        _CACHE.move_to_end(batch.key)
    env, policy = entry
    return [
        run_episode(env, policy, s, batch.reset_options, False, batch.max_steps)[0]
        for s in batch.seeds
    ]


def clear_worker_cache() -> None:
    """Close this process's cached envs and drop its planners."""
    while _CACHE:
        _, (env, _policy) = _CACHE.popitem()
        env.close()


Sink = Callable[[Batch, list[EpisodeRecord]], None]
"""Receives each batch's records as the batch finishes."""

TaskSink = Callable[[Any, Any], None]
"""Receives ``(item, result)`` of each task of :meth:`LocalBackend.map` as it finishes."""


_PRELOAD = ["vo_gym.evaluation.backends", "envs", "planners.vo", "planners.vo_mpc"]


def mp_context() -> multiprocessing.context.BaseContext:
    """The ``forkserver`` context (``spawn`` where there is none), the forkserver
    preloading the simulator and planners so each worker starts without importing them."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)
    return ctx


class LocalBackend:
    """Episodes in this process (``n_jobs=1``) or in one pool of ``n_jobs`` processes."""

    name = "local"

    def __init__(self, n_jobs: int = 1) -> None:
        self.n_jobs = check_int("n_jobs", n_jobs, 1)

    @property
    def workers(self) -> int:
        """Number of episodes run at once."""
        return self.n_jobs

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], sink: TaskSink) -> None:
        """Call the picklable module-level ``fn`` on each item in the workers, handing
        ``(item, result)`` to ``sink`` as each finishes (any order)."""
        if self.n_jobs == 1 or len(items) <= 1:
            for item in items:
                sink(item, fn(item))
            return
        workers = min(self.n_jobs, len(items))
        with cf.ProcessPoolExecutor(workers, mp_context=mp_context()) as pool:
            futures = {pool.submit(fn, item): item for item in items}
            try:
                for future in cf.as_completed(futures):
                    sink(futures[future], future.result())
            except BaseException:
                for f in futures:
                    f.cancel()
                raise

    def run(self, batches: Sequence[Batch], sink: Sink) -> None:
        """Run the batches, handing each one's records to ``sink`` as it finishes."""
        if self.n_jobs == 1:
            try:
                for batch in batches:
                    sink(batch, run_batch(batch))
            finally:
                clear_worker_cache()
            return
        with cf.ProcessPoolExecutor(max_workers=self.n_jobs, mp_context=mp_context()) as pool:
            futures = {pool.submit(run_batch, b): b for b in batches}
            try:
                for future in cf.as_completed(futures):
                    sink(futures[future], future.result())
            except cf.process.BrokenProcessPool as exc:
                raise RuntimeError(
                    "a benchmark worker process died; a script that runs a suite with "
                    'n_jobs > 1 must do so under `if __name__ == "__main__":` (the finished '
                    "episodes are kept in out_dir: run again to resume)"
                ) from exc
            except BaseException:
                for f in futures:
                    f.cancel()
                raise


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise SuiteError(
            "the ray backend needs Ray: pip install 'vo-gym[ray]' (or use --backend local)"
        ) from None
    return ray


def _source_roots() -> list[str]:
    """Directories holding the vo_gym, envs and planners packages this process imports."""
    import envs
    import planners
    import vo_gym

    roots = {str(Path(m.__file__).resolve().parents[1]) for m in (vo_gym, envs, planners)}
    return sorted(roots)


class RayBackend:
    """Episodes as Ray actor tasks: one actor per worker, each fed batches as it frees up.

    Args:
        address: a running cluster's address (``"auto"``, ``"ray://host:10001"``); None
            starts a local cluster of ``num_cpus`` CPUs (default: all of this machine's).
            A cluster's nodes must have the same vo-gym installed; a local cluster's
            workers get this process's package directories on their ``PYTHONPATH``.
        workers: actors to start (default: the cluster's CPUs).
        num_cpus: CPUs of a local cluster (ignored with an address).
    """

    name = "ray"

    def __init__(
        self, address: str | None = None, workers: int | None = None, num_cpus: int | None = None
    ) -> None:
        self.address = address
        self._workers = None if workers is None else check_int("workers", workers, 1)
        self.num_cpus = None if num_cpus is None else check_int("num_cpus", num_cpus, 1)

    @property
    def workers(self) -> int:
        """Number of actors (known once the cluster is up; the requested number before)."""
        return self._workers or 1

    def _init(self, ray: Any) -> bool:
        """Start or join the cluster; True if this call started it (and must shut it down)."""
        if ray.is_initialized():
            return False
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if self.address is not None:
            ray.init(address=self.address, **kwargs)
        else:
            path = os.pathsep.join([*_source_roots(), os.environ.get("PYTHONPATH", "")])
            ray.init(
                address="local",  # a new cluster, never one found on the machine
                num_cpus=self.num_cpus,
                runtime_env={"env_vars": {"PYTHONPATH": path.rstrip(os.pathsep)}},
                **kwargs,
            )
        return True

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], sink: TaskSink) -> None:
        """Call the picklable ``fn`` on each item as one Ray task (1 CPU each), handing
        ``(item, result)`` to ``sink`` as each finishes (any order)."""
        ray = _import_ray()
        started = self._init(ray)
        try:
            remote = ray.remote(num_cpus=1)(fn)
            pending = {remote.remote(item): item for item in items}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    sink(pending.pop(ref), ray.get(ref))
        finally:
            if started:
                ray.shutdown()

    def run(self, batches: Sequence[Batch], sink: Sink) -> None:
        """Run the batches on the actors, handing each one's records to ``sink``."""
        ray = _import_ray()
        started = self._init(ray)
        try:
            if self._workers is None:
                self._workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
            worker_cls = ray.remote(num_cpus=1)(_RayWorker)
            actors = [worker_cls.remote() for _ in range(max(1, min(self.workers, len(batches))))]
            # Two batches in flight per actor; the next goes to whichever actor finishes
            # first. Batches come job by job, so an actor meets a job's batches together
            # and its cache builds each planner once.
            queue = collections.deque(batches)
            pending: dict[Any, tuple[Batch, Any]] = {}

            def submit(actor: Any) -> None:
                if queue:
                    batch = queue.popleft()
                    pending[actor.run.remote(batch)] = (batch, actor)

            for actor in actors:
                submit(actor)
                submit(actor)
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    batch, actor = pending.pop(ref)
                    sink(batch, ray.get(ref))
                    submit(actor)
            for actor in actors:
                ray.kill(actor)
        finally:
            if started:
                ray.shutdown()


class _RayWorker:
    """A Ray actor's body: :func:`run_batch` in the actor's process (its cache included)."""

    def run(self, batch: Batch) -> list[EpisodeRecord]:
        return run_batch(batch)


def make_backend(
    name: str = "local",
    n_jobs: int = 1,
    address: str | None = None,
    num_cpus: int | None = None,
) -> LocalBackend | RayBackend:
    """``"local"`` with ``n_jobs`` processes, or ``"ray"`` (``n_jobs`` workers if > 1, else
    the cluster's CPUs) at ``address``.

    Raises:
        ValueError: an unknown name, or an address with the local backend.
    """
    if name == "local":
        if address is not None:
            raise ValueError("--address is for the ray backend only")
        return LocalBackend(n_jobs)
    if name == "ray":
        return RayBackend(address, workers=n_jobs if n_jobs > 1 else None, num_cpus=num_cpus)
    raise ValueError(f"backend must be one of {list(BACKENDS)}, got {name!r}")
