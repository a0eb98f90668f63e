"""What an evaluation keeps: episode records, traces, their summary and the result.

:class:`EpisodeRecord` holds one episode's measurements, :class:`EpisodeTrace` everything
recorded along it (for figures and replay), :class:`Summary` (:func:`summarize`) the
aggregate with its intervals, :class:`EvaluationResult` all of them for one run.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.evaluation.stats import Interval, Rate, mean_interval
from vo_gym.evaluation.store import json_safe, write_atomic, write_json

__all__ = [
    "OUTCOMES",
    "TIMING_FIELDS",
    "EpisodeRecord",
    "EpisodeTrace",
    "EvaluationResult",
    "ReplayError",
    "Summary",
    "records_to_csv",
    "summarize",
]

OUTCOMES: tuple[str, ...] = ("success", "collision", "timeout")
"""The three ways an episode ends."""

TIMING_FIELDS: tuple[str, ...] = ("latency_mean_ms", "latency_p95_ms", "latency_max_ms")
"""Record fields measured on the wall clock: they differ between otherwise identical runs."""


@dataclass(frozen=True)
class EpisodeRecord:
    """The measurements of one episode.

    Attributes:
        seed: the seed given to ``env.reset`` and ``policy.reset``.
        outcome: "success", "collision" or "timeout".
        collision_with: what was hit ("" unless a collision), e.g. "obstacle:3", "wall".
        steps: number of env steps.
        duration: simulated time at the episode's end [s].
        time_to_goal: simulated time to reach the goal [s], NaN unless success.
        path_length: length of the robot's path [m].
        path_ratio: path length over the straight start–goal distance.
        min_clearance: smallest surface distance to an obstacle or wall over the episode [m]
            (≤ 0 at a collision).
        velocity_change: Σ_k ‖v_k − v_{k−1}‖ of the robot's world velocity [m/s].
        jerk_rms: RMS jerk of the robot's world velocity [m/s^3] (NaN under 2 steps).
        latency_mean_ms, latency_p95_ms, latency_max_ms: wall time of ``policy.act`` [ms].
        fallbacks: planner fallbacks in the episode (``policy.total_fallbacks``, else 0).
        episode_return: sum of the rewards.
        fallback_kinds: the fallbacks by kind, ``"brake=1;vo=3"`` (sorted by kind) from the
            policy's ``fallbacks`` Counter; "" when none or when the policy has no Counter.
        soft_steps: steps whose plan used a non-zero slack of a soft constraint
            (``policy.soft_steps``, else 0).
        standstill_brakes: steps at which the policy's fallback was a brake (a kind
            named ``*brake*`` in its ``fallbacks`` Counter), the robot ended the step
            below :data:`~vo_gym.evaluation.rollout.STANDSTILL_SPEED` and an obstacle was
            closing in (see :func:`~vo_gym.evaluation.rollout.closing_in`): the freeze the
            VO-MPC issue rules out. 0 for policies without a ``fallbacks`` Counter.

    The last three fields were added later: records written before them read back with
    their defaults ("", 0 and 0).
    """

    seed: int
    outcome: str
    collision_with: str
    steps: int
    duration: float
    time_to_goal: float
    path_length: float
    path_ratio: float
    min_clearance: float
    velocity_change: float
    jerk_rms: float
    latency_mean_ms: float
    latency_p95_ms: float
    latency_max_ms: float
    fallbacks: int
    episode_return: float
    fallback_kinds: str = ""
    soft_steps: int = 0
    standstill_brakes: int = 0

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (NaN kept as float NaN)."""
        return dataclasses.asdict(self)

    def comparable(self) -> dict[str, Any]:
        """The fields that identical runs reproduce exactly: all but :data:`TIMING_FIELDS`."""
        return {k: v for k, v in self.to_dict().items() if k not in TIMING_FIELDS}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeRecord:
        """Inverse of :meth:`to_dict`; ``None`` stands for NaN in float fields.

        A field with a default (one added after the first records were written) may be
        missing and takes its default.
        """
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name not in data:
                if f.default is not dataclasses.MISSING:
                    kwargs[f.name] = f.default
                    continue
                raise ValueError(f"episode record is missing field {f.name!r}")
            value = data[f.name]
            if f.type in ("int",):
                kwargs[f.name] = int(value)
            elif f.type in ("float",):
                kwargs[f.name] = math.nan if value is None else float(value)
            else:
                kwargs[f.name] = str(value)
        return cls(**kwargs)


_RECORD_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(EpisodeRecord))


@dataclass
class EpisodeTrace:
    """Everything recorded along one episode (``record=True``), for plots and replay.

    T is the number of steps, U the number of distinct obstacles seen in the episode;
    obstacle arrays hold NaN at the steps where an obstacle did not exist. Planner arrays
    hold NaN where the policy exposed nothing.

    Attributes:
        seed, env_id, reset_options: what reproduces the episode.
        dt: control period [s]. robot_radius [m], max_speed [m/s], max_accel [m/s^2]
            (NaN when the env has no control spec).
        time: (T+1,) simulated time [s]; index 0 is the reset state.
        robot_position (T+1, 2) [m], robot_velocity (T+1, 2) [m/s], robot_heading (T+1,)
            [rad], steer (T+1, 2) [rad]: ground truth from ``world_state()``.
        obstacle_ids (U,), obstacle_radii (U,) [m], obstacle_positions (T+1, U, 2) [m],
            obstacle_velocities (T+1, U, 2) [m/s].
        goal (2,), start (2,) [m]; walls (W, 2, 2) wall segments [m] (empty when the env
            gives none in that form); static_circles (S, 3) fixed round obstacles x, y,
            radius [m].
        actions (T, A) as sent to ``env.step``; rewards (T,); clearance (T,) [m].
        chosen_velocity (T, 2) [m/s]: the planner's command (``policy.debug``).
        planned_positions (T, P, 2) [m]: VO-MPC's planned positions (P = 0 if none).
        forecast_ids (T, M) (−1 padding), forecast_positions (T, M, K, 2) [m],
            forecast_cov (T, M, K, 2, 2) [m^2], forecast_radii (T, M, K) [m]: predicted
            obstacle positions, covariances and uncertainty-inflated radii.
        outcome, collision_with: how the episode ended.
    """

    seed: int
    env_id: str
    reset_options: dict[str, Any]
    dt: float
    robot_radius: float
    max_speed: float
    max_accel: float
    time: np.ndarray
    robot_position: np.ndarray
    robot_velocity: np.ndarray
    robot_heading: np.ndarray
    steer: np.ndarray
    obstacle_ids: np.ndarray
    obstacle_radii: np.ndarray
    obstacle_positions: np.ndarray
    obstacle_velocities: np.ndarray
    goal: np.ndarray
    start: np.ndarray
    walls: np.ndarray
    static_circles: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    clearance: np.ndarray
    chosen_velocity: np.ndarray
    planned_positions: np.ndarray
    forecast_ids: np.ndarray
    forecast_positions: np.ndarray
    forecast_cov: np.ndarray
    forecast_radii: np.ndarray
    outcome: str
    collision_with: str

    _META = ("seed", "env_id", "reset_options", "dt", "robot_radius", "max_speed", "max_accel",
             "outcome", "collision_with")  # fmt: skip

    @property
    def steps(self) -> int:
        """Number of env steps T."""
        return int(self.actions.shape[0])

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the trace to ``path`` (.npz, compressed; written atomically)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"path must end in .npz, got {str(path)!r}")
        meta = {name: getattr(self, name) for name in self._META}
        arrays = {
            f.name: np.asarray(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if f.name not in self._META
        }
        buffer = io.BytesIO()
        np.savez_compressed(buffer, _meta=np.array(json.dumps(meta, default=str)), **arrays)
        write_atomic(path, buffer.getvalue())
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> EpisodeTrace:
        """Read a trace written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as data:
            meta = json.loads(str(data["_meta"]))
            arrays = {k: data[k] for k in data.files if k != "_meta"}
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in {*meta, *arrays}]
        if missing:
            raise ValueError(f"{path}: not an EpisodeTrace file (missing {missing})")
        meta["seed"] = int(meta["seed"])
        for name in ("dt", "robot_radius", "max_speed", "max_accel"):
            meta[name] = float(meta[name])
        return cls(**meta, **arrays)


class ReplayError(RuntimeError):
    """Replaying a trace's actions did not reproduce the recorded states."""


@dataclass(frozen=True)
class Summary:
    """Aggregate of an evaluation's episodes.

    Rates carry Wilson 95% intervals, means Student-t 95% intervals. Trajectory metrics
    (time to goal, path length and ratio, velocity change, jerk) are over successful
    episodes only, where they measure the same task; clearance and latency over all.

    Attributes:
        episodes: number of episodes. steps: total env steps.
        success, collision, timeout: outcome rates.
        collisions_with: count of collisions per kind ("obstacle", "static", "wall", ...).
        time_to_goal [s], path_length [m], path_ratio, velocity_change [m/s],
            jerk_rms [m/s^3]: over successes.
        min_clearance [m]: per-episode minimum clearance, over all episodes.
        latency_mean_ms: per-episode mean act() latency [ms], over all episodes.
        latency_p95_ms: mean of the per-episode 95th percentiles [ms].
        latency_max_ms: the largest act() latency seen [ms].
        fallbacks: total planner fallbacks. fallback_rate: fallbacks per step.
        standstill_brakes: brakes to a standstill while an obstacle closed in (see
            :attr:`EpisodeRecord.standstill_brakes`).
    """

    episodes: int
    steps: int
    success: Rate
    collision: Rate
    timeout: Rate
    collisions_with: dict[str, int]
    time_to_goal: Interval
    path_length: Interval
    path_ratio: Interval
    velocity_change: Interval
    jerk_rms: Interval
    min_clearance: Interval
    latency_mean_ms: Interval
    latency_p95_ms: float
    latency_max_ms: float
    fallbacks: int
    fallback_rate: float
    standstill_brakes: int = 0

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (NaN kept as float NaN)."""
        return dataclasses.asdict(self)

    def format(self) -> str:
        """The summary as labelled lines: rates with their Wilson 95% intervals, means ±
        the half-width of their t 95% intervals, each with its unit (also ``str(summary)``)."""
        kinds = ", ".join(f"{kind} {count}" for kind, count in self.collisions_with.items())
        rows = [
            ("success", f"{self.success.format()}  (Wilson 95%)"),
            ("collision", self.collision.format() + (f"  ({kinds})" if kinds else "")),
            ("timeout", self.timeout.format()),
            ("time to goal", f"{self.time_to_goal.format()} s  (t 95%, n={self.time_to_goal.n})"),
            ("path length", f"{self.path_length.format()} m"),
            ("path ratio", self.path_ratio.format(3)),
            ("velocity change", f"{self.velocity_change.format()} m/s"),
            ("jerk (RMS)", f"{self.jerk_rms.format()} m/s^3"),
            ("min clearance", f"{self.min_clearance.format(3)} m"),
            (
                "act() latency",
                f"{self.latency_mean_ms.format()} ms  "
                f"(p95 {self.latency_p95_ms:.2f}, max {self.latency_max_ms:.2f})",
            ),
            (
                "fallbacks",
                f"{self.fallbacks} ({100 * self.fallback_rate:.2f}% of steps)"
                + (
                    f", {self.standstill_brakes} brakes at a standstill with an obstacle closing"
                    if self.standstill_brakes
                    else ""
                ),
            ),
        ]
        width = max(len(name) for name, _ in rows)
        lines = [f"{self.episodes} episodes ({self.steps} steps)"]
        lines += [f"  {name.ljust(width)}  {value}" for name, value in rows]
        lines.append("  (time to goal, path and smoothness over successes; the rest over all)")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.format()


def summarize(records: Sequence[EpisodeRecord]) -> Summary:
    """Aggregate episode records into a :class:`Summary`.

    Raises:
        ValueError: no records.
    """
    if len(records) == 0:
        raise ValueError("records must hold at least one episode, got none")
    n = len(records)
    outcomes = Counter(r.outcome for r in records)
    ok = [r for r in records if r.outcome == "success"]

    def col(rows: Iterable[EpisodeRecord], name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in rows], dtype=np.float64)

    kinds = Counter(
        r.collision_with.split(":")[0] or "unknown" for r in records if r.outcome == "collision"
    )
    steps = int(sum(r.steps for r in records))
    fallbacks = int(sum(r.fallbacks for r in records))
    p95 = col(records, "latency_p95_ms")
    worst = col(records, "latency_max_ms")
    return Summary(
        episodes=n,
        steps=steps,
        success=Rate.of(outcomes["success"], n),
        collision=Rate.of(outcomes["collision"], n),
        timeout=Rate.of(outcomes["timeout"], n),
        collisions_with=dict(sorted(kinds.items())),
        time_to_goal=mean_interval(col(ok, "time_to_goal")),
        path_length=mean_interval(col(ok, "path_length")),
        path_ratio=mean_interval(col(ok, "path_ratio")),
        velocity_change=mean_interval(col(ok, "velocity_change")),
        jerk_rms=mean_interval(col(ok, "jerk_rms")),
        min_clearance=mean_interval(col(records, "min_clearance")),
        latency_mean_ms=mean_interval(col(records, "latency_mean_ms")),
        latency_p95_ms=float(np.nanmean(p95)) if np.isfinite(p95).any() else math.nan,
        latency_max_ms=float(np.nanmax(worst)) if np.isfinite(worst).any() else math.nan,
        fallbacks=fallbacks,
        fallback_rate=fallbacks / steps if steps else 0.0,
        standstill_brakes=int(sum(r.standstill_brakes for r in records)),
    )


@dataclass
class EvaluationResult:
    """Per-episode records (sorted by seed), their summary, traces and the run's configuration.

    Attributes:
        records: one :class:`EpisodeRecord` per episode, in seed order.
        summary: :func:`summarize` of the records.
        traces: seed -> :class:`EpisodeTrace` (``record=True`` only).
        config: what was evaluated (policy, env, seeds, options) as plain JSON values.
    """

    records: list[EpisodeRecord]
    summary: Summary
    traces: dict[int, EpisodeTrace] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        """One record field over the episodes, in seed order (float or object array)."""
        if name not in _RECORD_FIELDS:
            raise ValueError(f"name must be one of {list(_RECORD_FIELDS)}, got {name!r}")
        values = [getattr(r, name) for r in self.records]
        if values and isinstance(values[0], str):
            return np.array(values, dtype=object)
        return np.array(values, dtype=np.float64)

    def by_seed(self) -> dict[int, EpisodeRecord]:
        """seed -> record."""
        return {r.seed: r for r in self.records}

    def save(self, out_dir: str | os.PathLike[str]) -> None:
        """Write ``episodes.csv``, ``summary.json`` (and ``episodes.parquet`` if pyarrow is
        importable) into ``out_dir``, each atomically."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(out / "episodes.csv", records_to_csv(self.records))
        payload = {"config": self.config, "summary": json_safe(self.summary.to_dict())}
        write_json(out / "summary.json", payload)
        _write_parquet(out / "episodes.parquet", self.records)


def records_to_csv(records: Sequence[EpisodeRecord]) -> str:
    """CSV text (header + one row per record); NaN written as ``nan``."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(_RECORD_FIELDS), lineterminator="\n")
    writer.writeheader()
    for r in records:
        writer.writerow(
            {k: (repr(v) if isinstance(v, float) else v) for k, v in r.to_dict().items()}
        )
    return buffer.getvalue()


def _write_parquet(path: Path, records: Sequence[EpisodeRecord]) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return
    table = pa.Table.from_pylist([r.to_dict() for r in records])
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    write_atomic(path, sink.getvalue().to_pybytes())
