"""A suite run: a suite's (cell, planner, seed) episodes on a backend, into one store.

:func:`run_suite` builds every planner once (bad options fail before any episode), cuts
each (cell, planner) job's missing seeds into :class:`~vo_gym.evaluation.backends.Batch`es,
runs them on a :mod:`~vo_gym.evaluation.backends` backend and appends each record as its
batch comes back.

Store: ``out_dir/suite.json`` holds the suite, its sha256 and each cell's limits
(:class:`CellLimits`); ``out_dir/<cell>/<planner>/`` (:func:`run_dir`) is an
:func:`~vo_gym.evaluation.evaluate` results directory (``run.json``, ``episodes.jsonl``
appended and fsynced as records arrive, then ``episodes.csv`` and ``summary.json``).
A run resumes from the store whatever backend wrote it, and
``evaluate(..., out_dir=<cell>/<planner>, resume=True)`` accepts those directories too.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vo_gym.evaluation.backends import Batch, LocalBackend, RayBackend
from vo_gym.evaluation.provenance import write_provenance
from vo_gym.evaluation.records import EpisodeRecord, EvaluationResult, summarize
from vo_gym.evaluation.results import EpisodeLog
from vo_gym.evaluation.store import json_safe, write_json
from vo_gym.evaluation.suite import Cell, Suite, SuiteError, parse_suite
from vo_gym.progress import progress_bar

__all__ = ["SUITE_FILE", "CellLimits", "RunStats", "cell_limits", "run_dir", "run_suite"]

logger = logging.getLogger(__name__)

SUITE_FILE = "suite.json"
"""The manifest of a suite run, in its out_dir."""


@dataclass(frozen=True)
class CellLimits:
    """What a cell's statistics need from its env: control period [s], the episode's time
    limit [s], the robot's top speed [m/s] and acceleration [m/s^2], and the distance
    from the goal's centre at which it counts as reached [m] (NaN where unknown)."""

    dt: float
    time_limit: float
    max_speed: float
    max_accel: float
    goal_tolerance: float = math.nan


def cell_limits(cell: Cell) -> CellLimits:
    """Build the cell's env once to read its control period, time limit and robot limits."""
    env = cell.env_factory()()
    try:
        dt = float(env.unwrapped.dt)
        steps = getattr(getattr(env, "spec", None), "max_episode_steps", None)
        if cell.max_steps is not None:
            steps = cell.max_steps if steps is None else min(steps, cell.max_steps)
        spec = getattr(env.unwrapped, "control_spec", None)
        return CellLimits(
            dt=dt,
            time_limit=dt * steps if steps else math.nan,
            max_speed=float(spec.max_speed) if spec is not None else math.nan,
            max_accel=float(spec.max_accel) if spec is not None else math.nan,
            goal_tolerance=float(
                getattr(getattr(env.unwrapped, "config", None), "goal_tolerance", math.nan)
            ),
        )
    finally:
        env.close()


def run_dir(out_dir: str | os.PathLike[str], cell: str, planner: str) -> Path:
    """The results directory of one (cell, planner) of a suite run."""
    return Path(out_dir) / cell / planner


def _run_config(suite: Suite, cell: Cell, label: str) -> dict[str, Any]:
    """The ``run.json`` of a job: :func:`~vo_gym.evaluation.evaluate`'s keys plus the suite's."""
    return {
        "policy": suite.planner(label).factory().describe(),
        "env": cell.env_factory().describe(),
        "reset_options": dict(cell.reset_options),
        "max_steps": cell.max_steps,
        "seed": cell.seeds.start,
        "episodes": cell.seeds.count,
        "record": False,
        "suite": {
            "name": suite.name,
            "sha256": suite.sha256,
            "cell": cell.name,
            "planner": label,
        },
    }


def _check_store(out: Path, suite: Suite) -> None:
    """Refuse an out_dir holding the results of another suite file."""
    manifest = out / SUITE_FILE
    if not manifest.exists():
        return
    previous = json.loads(manifest.read_text())
    if previous.get("sha256") != suite.sha256:
        raise SuiteError(
            f"{out} holds results of suite {previous.get('name')!r} with sha256 "
            f"{str(previous.get('sha256'))[:12]}…, not of this file ({suite.sha256[:12]}…): "
            "a pre-registered suite cannot change under its results; use another --out"
        )


def _merged_manifest(out: Path, suite: Suite, limits: dict[str, CellLimits]) -> dict[str, Any]:
    """The manifest of ``suite`` (a selection, maybe) joined with the one already in
    ``out`` (same file, checked): the cells and planners of earlier runs stay, this run's
    replace those of the same name, all in the file's order, so that the report of a
    store filled by several ``--cells`` runs covers every cell."""
    manifest = suite.manifest()
    manifest["limits"] = {k: dataclasses.asdict(v) for k, v in limits.items()}
    path = out / SUITE_FILE
    if not path.exists():
        return manifest
    previous = json.loads(path.read_text())
    full = parse_suite(suite.text, suite.source)
    for key, name, order in (
        ("cells", "name", [c.name for c in full.cells]),
        ("planners", "label", [p.label for p in full.planners]),
    ):
        joined = {e[name]: e for e in previous.get(key, [])}
        joined.update({e[name]: e for e in manifest[key]})
        rank = {n: i for i, n in enumerate(order)}
        manifest[key] = sorted(joined.values(), key=lambda e: rank.get(e[name], len(rank)))
    manifest["limits"] = {**previous.get("limits", {}), **manifest["limits"]}
    return manifest


def _chunks(seeds: Sequence[int], size: int) -> Iterator[tuple[int, ...]]:
    for i in range(0, len(seeds), size):
        yield tuple(seeds[i : i + size])


@dataclass(frozen=True)
class RunStats:
    """What a suite run did: episodes run now and found done, workers, wall time [s]."""

    episodes_run: int
    episodes_resumed: int
    workers: int
    wall_time_s: float

    @property
    def episodes_per_s(self) -> float:
        """Episodes run per wall-clock second."""
        return self.episodes_run / self.wall_time_s if self.wall_time_s > 0 else math.nan


def run_suite(
    suite: Suite,
    out_dir: str | os.PathLike[str],
    backend: LocalBackend | RayBackend | None = None,
    batch_size: int | None = None,
    progress: bool = True,
) -> RunStats:
    """Run every (cell, planner, seed) of ``suite`` missing in ``out_dir``.

    The planners are built once first (:meth:`Suite.check_planners`), so a bad option fails
    before any episode. Finished episodes already in ``out_dir`` are kept (resume), as long
    as it holds the same suite file (same sha256).

    Args:
        backend: where episodes run (default: this process).
        batch_size: seeds per batch (default: a job's missing seeds spread over four
            batches per worker, at most 25).
        progress: a progress bar on stderr over the episodes to run (counts, ETA),
            advanced as each batch's records come back, on any backend (drawn only when
            stderr is a terminal; :func:`vo_gym.progress.progress_bar`).

    Raises:
        SuiteError: another suite's results in ``out_dir``, or a planner's bad options.
    """
    backend = backend or LocalBackend(1)
    out = Path(out_dir)
    _check_store(out, suite)
    suite.check_planners()
    limits = {c.name: cell_limits(c) for c in suite.cells}
    write_json(out / SUITE_FILE, _merged_manifest(out, suite, limits))

    logs: dict[str, tuple[EpisodeLog, dict[str, Any], list[int]]] = {}
    batches: list[Batch] = []
    resumed = 0
    for cell in suite.cells:
        for planner in suite.planners:
            if not planner.runs_on(cell.name):
                continue
            key = f"{cell.name}/{planner.label}"
            config = _run_config(suite, cell, planner.label)
            log = EpisodeLog(run_dir(out, cell.name, planner.label), config, True, False)
            seeds = cell.seeds.seeds()
            todo = [s for s in seeds if s not in log.done]
            resumed += len(seeds) - len(todo)
            logs[key] = (log, config, seeds)
            size = batch_size or max(1, min(25, math.ceil(len(todo) / (4 * backend.workers))))
            batches.extend(
                Batch(
                    key,
                    cell.env_factory(),
                    planner.factory(),
                    dict(cell.reset_options),
                    cell.max_steps,
                    chunk,
                )
                for chunk in _chunks(todo, size)
            )
    ran = 0
    bar = progress_bar(sum(len(b.seeds) for b in batches), f"suite {suite.name}", progress)

    def sink(batch: Batch, records: list[EpisodeRecord]) -> None:
        nonlocal ran
        log = logs[batch.key][0]
        for record in records:
            log.add(record, None)
            log.done[record.seed] = record
        ran += len(records)
        bar.update(len(records))

    if resumed:
        logger.info("resume: %d episodes already finished in %s", resumed, out)
    start = time.perf_counter()
    try:
        if batches:
            backend.run(batches, sink)
    finally:
        bar.close()
        for log, _config, _seeds in logs.values():
            log.close()
    wall = time.perf_counter() - start
    for log, config, seeds in logs.values():
        records = [log.done[s] for s in seeds]
        EvaluationResult(records, summarize(records), {}, json_safe(config)).save(log.out)
    write_provenance(
        out,
        suite=suite.name,
        suite_sha256=suite.sha256,
        cells=[c.name for c in suite.cells],
        episodes_run=ran,
        episodes_resumed=resumed,
        backend=backend.name,
        workers=backend.workers,
        wall_time_s=round(wall, 1),
    )
    return RunStats(ran, resumed, backend.workers, wall)
