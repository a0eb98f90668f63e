"""Evaluation: run a policy for many seeded episodes, measure them, summarise, save, replay.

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

Metrics (per episode, see :class:`EpisodeRecord`) are pure functions on arrays:
:func:`path_length`, :func:`path_ratio`, :func:`velocity_change_sum`, :func:`jerk_rms`,
:func:`latency_stats`; the statistics are :func:`wilson_interval` (rates) and
:func:`mean_interval` (Student-t interval from a built-in table: numpy only).

Files (``out_dir``): ``run.json`` (the run's configuration), ``episodes.jsonl`` (one JSON line
per finished episode, appended and flushed as episodes finish, so an interrupted run keeps
them), ``episodes.csv`` and ``summary.json`` (written atomically at the end),
``episodes.parquet`` when pyarrow happens to be importable, and ``traces/seed_<seed>.npz``
with ``record=True``.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import functools
import io
import json
import logging
import math
import multiprocessing
import os
import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vo_gym.bench.store import json_safe, write_atomic, write_json
from vo_gym.validation import check_int, check_real

__all__ = [
    "TIMING_FIELDS",
    "EnvFactory",
    "EpisodeRecord",
    "EpisodeTrace",
    "EvaluationResult",
    "Interval",
    "PlannerFactory",
    "Rate",
    "ReplayError",
    "Summary",
    "evaluate",
    "jerk_rms",
    "latency_stats",
    "load_results",
    "mean_interval",
    "paired_difference",
    "path_length",
    "path_ratio",
    "records_to_csv",
    "replay",
    "run_episode",
    "summarize",
    "t_quantile",
    "velocity_change_sum",
    "wilson_interval",
]

logger = logging.getLogger(__name__)

OUTCOMES: tuple[str, ...] = ("success", "collision", "timeout")
"""The three ways an episode ends."""

TIMING_FIELDS: tuple[str, ...] = ("latency_mean_ms", "latency_p95_ms", "latency_max_ms")
"""Record fields measured on the wall clock: they differ between otherwise identical runs."""

_EPS = 1e-12  # [m] below this a start-goal distance counts as zero


# --------------------------------------------------------------------------- metrics


def _as_points(name: str, value: Any) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (T, 2), got {arr.shape}")
    return arr


def path_length(positions: Any) -> float:
    """Length of the polyline through ``positions`` (T, 2) [m]: Σ_k ‖p_k − p_{k−1}‖."""
    p = _as_points("positions", positions)
    if len(p) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def path_ratio(positions: Any, start: Any, goal: Any) -> float:
    """Path length divided by the straight start–goal distance (≥ 1 for a path that arrives).

    NaN when start and goal coincide.
    """
    straight = float(
        np.linalg.norm(np.asarray(goal, dtype=np.float64) - np.asarray(start, dtype=np.float64))
    )
    if straight < _EPS:
        return math.nan
    return path_length(positions) / straight


def velocity_change_sum(velocities: Any) -> float:
    """Σ_k ‖v_k − v_{k−1}‖ over world velocities (T, 2) [m/s]: the VO-MPC smoothness cost."""
    v = _as_points("velocities", velocities)
    if len(v) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(v, axis=0), axis=1)))


def jerk_rms(velocities: Any, dt: float) -> float:
    """Root-mean-square jerk [m/s^3] of velocities (T, 2) [m/s] sampled every ``dt`` [s].

    Acceleration and jerk are forward finite differences, a_k = (v_{k+1} − v_k)/dt and
    j_k = (a_{k+1} − a_k)/dt; the result is sqrt(mean_k ‖j_k‖²). NaN with fewer than three
    samples (no jerk is defined).
    """
    v = _as_points("velocities", velocities)
    dt = check_real("dt", dt, 0.0, low_open=True)
    if len(v) < 3:
        return math.nan
    jerk = np.diff(v, n=2, axis=0) / dt**2
    return float(np.sqrt(np.mean(np.sum(jerk**2, axis=1))))


def latency_stats(latencies_s: Any) -> tuple[float, float, float]:
    """Mean, 95th percentile and maximum of per-step latencies given in [s], returned in [ms].

    NaNs when there are no samples.
    """
    x = np.asarray(latencies_s, dtype=np.float64).reshape(-1) * 1e3
    if x.size == 0:
        return math.nan, math.nan, math.nan
    return float(np.mean(x)), float(np.percentile(x, 95.0)), float(np.max(x))


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion ``k / n``.

    The bounds are the two proportions p with |k/n − p| = z·sqrt(p(1 − p)/n); z = 1.96
    gives the 95% interval. Unlike the normal (Wald) interval it stays inside [0, 1] and
    is not empty at k = 0 or k = n.

    Raises:
        ValueError: ``n < 1``, ``k`` outside [0, n], or ``z <= 0``.
    """
    n = check_int("n", n, 1)
    k = check_int("k", k, 0, n)
    z = check_real("z", z, 0.0, low_open=True)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


# Two-sided Student-t quantiles t_{(1+c)/2, df}, from scipy.stats.t.ppf (4 decimals), for
# the degrees of freedom in _T_DF; the last column (df = inf) is the normal quantile.
_T_DF = np.array(
    [*range(1, 31), 40, 50, 60, 80, 100, 120, 200, 500, 1000, math.inf], dtype=np.float64
)
_T_TABLE: dict[float, tuple[float, ...]] = {
    0.90: (
        6.3138, 2.9200, 2.3534, 2.1318, 2.0150, 1.9432, 1.8946, 1.8595, 1.8331, 1.8125,
        1.7959, 1.7823, 1.7709, 1.7613, 1.7531, 1.7459, 1.7396, 1.7341, 1.7291, 1.7247,
        1.7207, 1.7171, 1.7139, 1.7109, 1.7081, 1.7056, 1.7033, 1.7011, 1.6991, 1.6973,
        1.6839, 1.6759, 1.6706, 1.6641, 1.6602, 1.6577, 1.6525, 1.6479, 1.6464, 1.6449,
    ),
    0.95: (
        12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
        2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
        2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423,
        2.0211, 2.0086, 2.0003, 1.9901, 1.9840, 1.9799, 1.9719, 1.9647, 1.9623, 1.9600,
    ),
    0.99: (
        63.6567, 9.9248, 5.8409, 4.6041, 4.0321, 3.7074, 3.4995, 3.3554, 3.2498, 3.1693,
        3.1058, 3.0545, 3.0123, 2.9768, 2.9467, 2.9208, 2.8982, 2.8784, 2.8609, 2.8453,
        2.8314, 2.8188, 2.8073, 2.7969, 2.7874, 2.7787, 2.7707, 2.7633, 2.7564, 2.7500,
        2.7045, 2.6778, 2.6603, 2.6387, 2.6259, 2.6174, 2.6006, 2.5857, 2.5808, 2.5758,
    ),
}  # fmt: skip


def t_quantile(df: int, confidence: float = 0.95) -> float:
    """Two-sided Student-t critical value t_{(1+confidence)/2, df}.

    Exact (to 4 decimals) for df ≤ 30 and the tabulated larger df; between table rows it is
    interpolated linearly in 1/df, which is accurate to about 1e-3.

    Raises:
        ValueError: ``df < 1`` or ``confidence`` not one of 0.90, 0.95, 0.99.
    """
    df = check_int("df", df, 1)
    key = min(_T_TABLE, key=lambda c: abs(c - confidence))
    if abs(key - confidence) > 1e-9:
        raise ValueError(f"confidence must be one of {sorted(_T_TABLE)}, got {confidence!r}")
    inv = 1.0 / _T_DF  # decreasing, ends at 0 for df = inf
    return float(np.interp(1.0 / df, inv[::-1], np.asarray(_T_TABLE[key])[::-1]))


@dataclass(frozen=True)
class Interval:
    """A sample mean with its confidence interval.

    Attributes:
        mean: the sample mean (NaN with no samples), in the unit of the samples.
        low, high: the interval's bounds (NaN with fewer than two samples).
        n: number of finite samples used.
    """

    mean: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        """Half the interval's width."""
        return 0.5 * (self.high - self.low)

    def format(self, digits: int = 2) -> str:
        """``"mean ± half"`` (or ``"mean"`` / ``"–"`` when the interval is undefined)."""
        if self.n == 0 or not math.isfinite(self.mean):
            return "–"
        if not math.isfinite(self.half_width):
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} ± {self.half_width:.{digits}f}"


def mean_interval(x: Any, confidence: float = 0.95) -> Interval:
    """Mean of the finite entries of ``x`` with its Student-t confidence interval.

    mean ± t_{(1+c)/2, n−1} · s / sqrt(n), s the sample standard deviation; see
    :func:`t_quantile` (confidence 0.90, 0.95 or 0.99). Non-finite entries (e.g. the NaN
    time-to-goal of a failed episode) are left out and not counted in ``n``.
    """
    arr = np.asarray(x, dtype=np.float64).reshape(-1)
    arr = arr[np.isfinite(arr)]
    n = int(arr.size)
    if n == 0:
        t_quantile(1, confidence)  # validates confidence
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(np.mean(arr))
    if n == 1:
        t_quantile(1, confidence)
        return Interval(mean, math.nan, math.nan, 1)
    half = t_quantile(n - 1, confidence) * float(np.std(arr, ddof=1)) / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n)


def paired_difference(a: Any, b: Any, confidence: float = 0.95) -> Interval:
    """Mean of ``a − b`` over the pairs where both are finite, with its t-interval.

    ``a`` and ``b`` are aligned (same episode / seed at each index).
    """
    x = np.asarray(a, dtype=np.float64).reshape(-1)
    y = np.asarray(b, dtype=np.float64).reshape(-1)
    if x.shape != y.shape:
        raise ValueError(f"a and b must have the same length, got {x.size} and {y.size}")
    return mean_interval(x - y, confidence)


@dataclass(frozen=True)
class Rate:
    """A proportion ``k / n`` with its Wilson 95% interval."""

    rate: float
    low: float
    high: float
    k: int
    n: int

    @classmethod
    def of(cls, k: int, n: int) -> Rate:
        """The rate k/n with its Wilson 95% interval."""
        low, high = wilson_interval(k, n)
        return cls(k / n, low, high, k, n)

    def format(self) -> str:
        """``"96.0% [86.5, 98.9]"``."""
        return f"{100 * self.rate:.1f}% [{100 * self.low:.1f}, {100 * self.high:.1f}]"


# --------------------------------------------------------------------------- records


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

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (NaN kept as float NaN)."""
        return dataclasses.asdict(self)

    def comparable(self) -> dict[str, Any]:
        """The fields that identical runs reproduce exactly: all but :data:`TIMING_FIELDS`."""
        return {k: v for k, v in self.to_dict().items() if k not in TIMING_FIELDS}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeRecord:
        """Inverse of :meth:`to_dict`; ``None`` stands for NaN in float fields."""
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.name not in data:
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


# --------------------------------------------------------------------------- summary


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

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (NaN kept as float NaN)."""
        return dataclasses.asdict(self)

    def format(self) -> str:
        """A few human-readable lines."""
        lines = [
            f"episodes        {self.episodes} ({self.steps} steps)",
            f"success         {self.success.format()}",
            f"collision       {self.collision.format()}"
            + (f"  {dict(self.collisions_with)}" if self.collisions_with else ""),
            f"timeout         {self.timeout.format()}",
            f"time to goal    {self.time_to_goal.format()} s  (n={self.time_to_goal.n})",
            f"path length     {self.path_length.format()} m  (ratio {self.path_ratio.format(3)})",
            f"velocity change {self.velocity_change.format()} m/s",
            f"jerk (RMS)      {self.jerk_rms.format()} m/s^3",
            f"min clearance   {self.min_clearance.format(3)} m",
            f"act() latency   {self.latency_mean_ms.format()} ms  "
            f"(p95 {self.latency_p95_ms:.2f}, max {self.latency_max_ms:.2f})",
            f"fallbacks       {self.fallbacks} ({100 * self.fallback_rate:.2f}% of steps)",
        ]
        return "\n".join(lines)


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


# --------------------------------------------------------------------------- factories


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
        """``"vo_gym/SCurve-v0"`` or with its kwargs."""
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


# --------------------------------------------------------------------------- one episode


def _unwrapped(env: Any) -> Any:
    return getattr(env, "unwrapped", env)


def _world_state(env: Any) -> dict[str, Any]:
    getter = getattr(_unwrapped(env), "world_state", None)
    if getter is None:
        raise TypeError(
            f"{type(_unwrapped(env)).__name__} has no world_state(): evaluation needs a vo_gym "
            "env (see vo_gym.interface)"
        )
    return getter()


def _control_limits(env: Any) -> tuple[float, float, float]:
    spec = getattr(_unwrapped(env), "control_spec", None)
    if spec is None:
        return math.nan, math.nan, math.nan
    return float(spec.radius), float(spec.max_speed), float(spec.max_accel)


def _walls_array(walls: Any) -> np.ndarray:
    if walls is None:
        return np.zeros((0, 2, 2))
    try:
        arr = np.asarray(walls, dtype=np.float64)
    except (TypeError, ValueError):
        logger.debug("walls not convertible to (W, 2, 2) segments; not recorded")
        return np.zeros((0, 2, 2))
    if arr.size == 0:
        return np.zeros((0, 2, 2))
    if arr.ndim == 2 and arr.shape[1] == 4:
        arr = arr.reshape(-1, 2, 2)
    if arr.ndim != 3 or arr.shape[1:] != (2, 2):
        logger.debug("walls of shape %s are not (W, 2, 2) segments; not recorded", arr.shape)
        return np.zeros((0, 2, 2))
    return arr


_ForecastArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _forecast_arrays(forecast: Any) -> _ForecastArrays | None:
    """(ids (M,), positions (M, K, 2), covariances (M, K, 2, 2), radii (M, K)) of a
    ``vo_gym.prediction.Forecast``-like object, or None."""
    if forecast is None:
        return None
    positions = getattr(forecast, "positions", None)
    if positions is None:
        return None
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[-1] != 2:
        return None
    cov = getattr(forecast, "position_cov", None)
    cov_arr = (
        np.asarray(cov, dtype=np.float64)
        if cov is not None
        else np.full((*pos.shape[:2], 2, 2), math.nan)
    )
    ids = getattr(forecast, "ids", None)
    if ids is None:
        ids = getattr(forecast, "obstacle_ids", None)
    id_arr = np.asarray(ids, dtype=np.int64) if ids is not None else np.arange(pos.shape[0])
    radii = getattr(forecast, "inflated_radii", None)
    if radii is None:
        radii = getattr(forecast, "radii", None)
    rad_arr = np.full(pos.shape[:2], math.nan)
    if radii is not None:
        rad_arr = np.broadcast_to(
            np.asarray(radii, dtype=np.float64).reshape(pos.shape[0], -1), pos.shape[:2]
        ).copy()
    return id_arr, pos, cov_arr, rad_arr


class _Recorder:
    """Collects one episode's states (always the robot's; the rest with ``full=True``)."""

    def __init__(self, env: Any, full: bool) -> None:
        self.env = env
        self.full = full
        self.time: list[float] = []
        self.position: list[np.ndarray] = []
        self.velocity: list[np.ndarray] = []
        self.heading: list[float] = []
        self.steer: list[np.ndarray] = []
        self.obstacles: list[dict[int, tuple[np.ndarray, np.ndarray, float]]] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.clearance: list[float] = []
        self.chosen: list[np.ndarray] = []
        self.planned: list[np.ndarray | None] = []
        self.forecasts: list[_ForecastArrays | None] = []
        self.start = np.full(2, math.nan)
        self.goal = np.full(2, math.nan)
        self.walls = np.zeros((0, 2, 2))
        self.static_circles = np.zeros((0, 3))

    def observe(self, sim_time: float) -> None:
        world = _world_state(self.env)
        self.time.append(float(sim_time))
        self.position.append(np.asarray(world["robot_position"], dtype=np.float64).reshape(2))
        self.velocity.append(np.asarray(world["robot_velocity"], dtype=np.float64).reshape(2))
        if len(self.time) == 1:
            self.start = np.asarray(world.get("start", self.position[0]), dtype=np.float64)
            self.goal = np.asarray(world["goal"], dtype=np.float64).reshape(2)
            if self.full:
                self.walls = _walls_array(world.get("walls"))
                circles = world.get("static_circles")
                if circles is not None and np.size(circles):
                    self.static_circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        if not self.full:
            return
        self.heading.append(float(world.get("robot_heading", math.nan)))
        self.steer.append(
            np.asarray(world.get("steer", (math.nan, math.nan)), dtype=np.float64).reshape(2)
        )
        ids = np.asarray(world.get("obstacle_ids", ()), dtype=np.int64).reshape(-1)
        pos = np.asarray(world.get("obstacle_positions", ()), dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(world.get("obstacle_velocities", ()), dtype=np.float64).reshape(-1, 2)
        rad = np.asarray(world.get("obstacle_radii", ()), dtype=np.float64).reshape(-1)
        self.obstacles.append(
            {int(i): (pos[j].copy(), vel[j].copy(), float(rad[j])) for j, i in enumerate(ids)}
        )

    def act(self, action: Any, reward: float, info: dict[str, Any], policy: Any) -> None:
        self.rewards.append(float(reward))
        self.clearance.append(float(info.get("clearance", math.nan)))
        if not self.full:
            return
        self.actions.append(np.array(action, copy=True))
        debug = getattr(policy, "debug", None) if policy is not None else None
        chosen = getattr(debug, "chosen_velocity", None)
        self.chosen.append(
            np.asarray(chosen, dtype=np.float64).reshape(2)
            if chosen is not None
            else np.full(2, math.nan)
        )
        planned = getattr(debug, "planned_positions", None)
        self.planned.append(
            None if planned is None else np.asarray(planned, dtype=np.float64).reshape(-1, 2)
        )
        self.forecasts.append(_forecast_arrays(getattr(debug, "forecast", None)))

    def trace(
        self, seed: int, env_id: str, reset_options: dict[str, Any], outcome: str, hit: str
    ) -> EpisodeTrace:
        n_steps = len(self.actions)
        n_states = len(self.position)
        ids = sorted({i for frame in self.obstacles for i in frame})
        column = {i: j for j, i in enumerate(ids)}
        obs_pos = np.full((n_states, len(ids), 2), math.nan)
        obs_vel = np.full((n_states, len(ids), 2), math.nan)
        radii = np.full(len(ids), math.nan)
        for t, frame in enumerate(self.obstacles):
            for i, (p, v, r) in frame.items():
                obs_pos[t, column[i]] = p
                obs_vel[t, column[i]] = v
                radii[column[i]] = r
        horizon = max((len(p) for p in self.planned if p is not None), default=0)
        planned = np.full((n_steps, horizon, 2), math.nan)
        for t, p in enumerate(self.planned):
            if p is not None:
                planned[t, : len(p)] = p
        present = [f for f in self.forecasts if f is not None]
        m_max = max((len(f[0]) for f in present), default=0)
        k_max = max((f[1].shape[1] for f in present), default=0)
        f_ids = np.full((n_steps, m_max), -1, dtype=np.int64)
        f_pos = np.full((n_steps, m_max, k_max, 2), math.nan)
        f_cov = np.full((n_steps, m_max, k_max, 2, 2), math.nan)
        f_rad = np.full((n_steps, m_max, k_max), math.nan)
        for t, f in enumerate(self.forecasts):
            if f is None:
                continue
            fid, fpos, fcov, frad = f
            m, k = fpos.shape[:2]
            f_ids[t, :m] = fid
            f_pos[t, :m, :k] = fpos
            f_rad[t, :m, :k] = frad
            if fcov.shape == (m, k, 2, 2):
                f_cov[t, :m, :k] = fcov
        radius, max_speed, max_accel = _control_limits(self.env)
        action_shape = self.actions[0].shape if self.actions else (0,)
        return EpisodeTrace(
            seed=int(seed),
            env_id=env_id,
            reset_options=dict(reset_options),
            dt=float(_unwrapped(self.env).dt),
            robot_radius=radius,
            max_speed=max_speed,
            max_accel=max_accel,
            time=np.asarray(self.time),
            robot_position=np.asarray(self.position),
            robot_velocity=np.asarray(self.velocity),
            robot_heading=np.asarray(self.heading),
            steer=np.asarray(self.steer).reshape(n_states, 2),
            obstacle_ids=np.asarray(ids, dtype=np.int64),
            obstacle_radii=radii,
            obstacle_positions=obs_pos,
            obstacle_velocities=obs_vel,
            goal=self.goal,
            start=self.start,
            walls=self.walls,
            static_circles=self.static_circles,
            actions=np.asarray(self.actions).reshape(n_steps, *action_shape),
            rewards=np.asarray(self.rewards),
            clearance=np.asarray(self.clearance),
            chosen_velocity=np.asarray(self.chosen).reshape(n_steps, 2),
            planned_positions=planned,
            forecast_ids=f_ids,
            forecast_positions=f_pos,
            forecast_cov=f_cov,
            forecast_radii=f_rad,
            outcome=outcome,
            collision_with=hit,
        )


def _outcome_of(info: dict[str, Any], terminated: bool, truncated: bool) -> str:
    outcome = info.get("outcome")
    if outcome is None:
        if info.get("is_success", False):
            outcome = "success"
        elif truncated and not terminated:
            outcome = "timeout"
        else:
            outcome = "collision"
    if outcome not in OUTCOMES:
        raise ValueError(f"info['outcome'] must be one of {list(OUTCOMES)}, got {outcome!r}")
    return str(outcome)


def _env_id_of(env: Any) -> str:
    spec = getattr(env, "spec", None)
    return str(getattr(spec, "id", None) or type(_unwrapped(env)).__qualname__)


def run_episode(
    env: Any,
    policy: Any,
    seed: int,
    reset_options: dict[str, Any] | None = None,
    record: bool = False,
    max_steps: int | None = None,
) -> tuple[EpisodeRecord, EpisodeTrace | None]:
    """Run one episode of ``policy`` on ``env`` from ``seed`` and measure it.

    ``env.reset(seed=seed, options=reset_options)`` and ``policy.reset(seed=seed)`` start
    the episode; it ends when the env terminates or truncates, or after ``max_steps``
    steps (then counted as a timeout). Positions and velocities come from the env's
    ground truth (``env.unwrapped.world_state()``), times from ``info["time"]``.

    Returns:
        The episode's record, and its trace when ``record`` is true (else None).
    """
    seed = check_int("seed", seed, 0)
    if max_steps is not None:
        max_steps = check_int("max_steps", max_steps, 1)
    options = dict(reset_options or {})
    obs, info = env.reset(seed=seed, options=options or None)
    policy.reset(seed=seed)
    recorder = _Recorder(env, full=record)
    recorder.observe(float(info.get("time", 0.0)))
    dt = float(_unwrapped(env).dt)
    clearances = [float(info["clearance"])] if "clearance" in info else []
    latencies: list[float] = []
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        t0 = time.perf_counter()
        action = policy.act(obs)
        latencies.append(time.perf_counter() - t0)
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        recorder.observe(float(info.get("time", steps * dt)))
        recorder.act(action, float(reward), info, policy)
        if "clearance" in info:
            clearances.append(float(info["clearance"]))
        if max_steps is not None and steps >= max_steps and not (terminated or truncated):
            truncated = True
            info = {**info, "outcome": "timeout", "collision_with": ""}
    outcome = _outcome_of(info, terminated, truncated)
    hit = str(info.get("collision_with", "")) if outcome == "collision" else ""
    positions = np.asarray(recorder.position)
    velocities = np.asarray(recorder.velocity)
    duration = recorder.time[-1]
    lat_mean, lat_p95, lat_max = latency_stats(latencies)
    record_ = EpisodeRecord(
        seed=seed,
        outcome=outcome,
        collision_with=hit,
        steps=steps,
        duration=duration,
        time_to_goal=duration if outcome == "success" else math.nan,
        path_length=path_length(positions),
        path_ratio=path_ratio(positions, recorder.start, recorder.goal),
        min_clearance=float(np.min(clearances)) if clearances else math.nan,
        velocity_change=velocity_change_sum(velocities),
        jerk_rms=jerk_rms(velocities, dt),
        latency_mean_ms=lat_mean,
        latency_p95_ms=lat_p95,
        latency_max_ms=lat_max,
        fallbacks=int(getattr(policy, "total_fallbacks", 0) or 0),
        episode_return=float(np.sum(recorder.rewards)),
    )
    trace = recorder.trace(seed, _env_id_of(env), options, outcome, hit) if record else None
    return record_, trace


def replay(trace: EpisodeTrace, env: Any, check: bool = True, atol: float = 1e-9) -> EpisodeTrace:
    """Re-run ``trace``'s recorded actions on ``env`` from the recorded seed and options.

    The env is reset with ``trace.seed`` and ``trace.reset_options`` and stepped with the
    recorded actions (no policy is involved). Planner fields of the returned trace are NaN.

    Args:
        check: compare the re-simulated robot and obstacle positions with the recorded ones.
        atol: absolute tolerance of that comparison [m].

    Returns:
        The re-simulated trace.

    Raises:
        ReplayError: ``check`` and a position differs by more than ``atol`` (the message
            names the first step), or the episode ends earlier or later than recorded.
    """
    atol = check_real("atol", atol, 0.0)
    _, info = env.reset(seed=trace.seed, options=dict(trace.reset_options) or None)
    recorder = _Recorder(env, full=True)
    recorder.observe(float(info.get("time", 0.0)))
    dt = float(_unwrapped(env).dt)
    terminated = truncated = False
    for k, action in enumerate(trace.actions):
        if terminated or truncated:
            raise ReplayError(f"replay ended at step {k}, before the recorded {trace.steps} steps")
        _, reward, terminated, truncated, info = env.step(action)
        recorder.observe(float(info.get("time", (k + 1) * dt)))
        recorder.act(action, float(reward), info, None)
    ended = terminated or truncated
    outcome = _outcome_of(info, terminated, truncated) if ended else "timeout"
    hit = str(info.get("collision_with", "")) if outcome == "collision" else ""
    result = recorder.trace(trace.seed, trace.env_id, trace.reset_options, outcome, hit)
    if check:
        _check_same(trace, result, atol)
    return result


def _check_same(expected: EpisodeTrace, got: EpisodeTrace, atol: float) -> None:
    diff = np.max(np.abs(got.robot_position - expected.robot_position), axis=1)
    bad = np.flatnonzero(~(diff <= atol))
    if bad.size:
        k = int(bad[0])
        raise ReplayError(
            f"replay diverged at step {k}: robot at {got.robot_position[k]}, recorded "
            f"{expected.robot_position[k]} (|Δ| = {diff[k]:.3g} m > atol = {atol:g})"
        )
    if got.obstacle_positions.shape != expected.obstacle_positions.shape or not np.allclose(
        got.obstacle_positions, expected.obstacle_positions, rtol=0.0, atol=atol, equal_nan=True
    ):
        raise ReplayError("replay diverged: obstacle positions differ from the recorded ones")
    if got.outcome != expected.outcome:
        raise ReplayError(f"replay ended in {got.outcome!r}, recorded {expected.outcome!r}")


# --------------------------------------------------------------------------- files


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


_JSONL = "episodes.jsonl"
_RUN = "run.json"
_RESUME_KEYS = ("policy", "env", "reset_options", "max_steps")


def _read_jsonl(path: Path) -> dict[int, EpisodeRecord]:
    """seed -> record of the well-formed lines (a torn last line is skipped)."""
    found: dict[int, EpisodeRecord] = {}
    if not path.exists():
        return found
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = EpisodeRecord.from_dict(json.loads(line))
        except (ValueError, TypeError, KeyError) as exc:
            logger.warning("%s:%d unreadable episode line skipped (%s)", path, number, exc)
            continue
        found[record.seed] = record
    return found


def _trace_path(out: Path, seed: int) -> Path:
    return out / "traces" / f"seed_{seed}.npz"


def load_results(out_dir: str | os.PathLike[str]) -> EvaluationResult:
    """Read an evaluation's finished episodes (and traces) back from ``out_dir``."""
    out = Path(out_dir)
    records = _read_jsonl(out / _JSONL)
    if not records:
        raise ValueError(f"out_dir {str(out)!r} holds no finished episodes ({_JSONL})")
    config = json.loads((out / _RUN).read_text()) if (out / _RUN).exists() else {}
    ordered = [records[s] for s in sorted(records)]
    traces = {
        s: EpisodeTrace.load(_trace_path(out, s)) for s in records if _trace_path(out, s).exists()
    }
    return EvaluationResult(ordered, summarize(ordered), traces, config)


class _EpisodeLog:
    """Appends each finished episode to ``episodes.jsonl`` (flushed and fsynced)."""

    def __init__(self, out: Path, config: dict[str, Any], resume: bool, record: bool) -> None:
        self.out = out
        self.record = record
        out.mkdir(parents=True, exist_ok=True)
        path = out / _JSONL
        run_file = out / _RUN
        self.done: dict[int, EpisodeRecord] = {}
        self.traces: dict[int, EpisodeTrace] = {}
        if resume and path.exists():
            if run_file.exists():
                previous = json.loads(run_file.read_text())
                changed = [k for k in _RESUME_KEYS if previous.get(k) != json_safe(config.get(k))]
                if changed:
                    detail = ", ".join(
                        f"{k}: {previous.get(k)!r} -> {json_safe(config.get(k))!r}" for k in changed
                    )
                    raise ValueError(
                        f"resume: out_dir {str(out)!r} holds a different run ({detail}); "
                        "use another out_dir or resume=False"
                    )
            self.done = _read_jsonl(path)
            if record:
                for seed in list(self.done):
                    trace_file = _trace_path(out, seed)
                    if trace_file.exists():
                        self.traces[seed] = EpisodeTrace.load(trace_file)
                    else:
                        del self.done[seed]  # no trace: run it again
        elif path.exists():
            logger.info("%s exists and resume is off: starting a fresh log", path)
        # Rewrite the log with the readable lines only, then append to it.
        lines = "".join(self._line(self.done[s]) for s in sorted(self.done))
        write_atomic(path, lines)
        write_json(run_file, config)
        self._fh = path.open("a", encoding="utf-8")

    @staticmethod
    def _line(record: EpisodeRecord) -> str:
        return json.dumps(json_safe(record.to_dict())) + "\n"

    def add(self, record: EpisodeRecord, trace: EpisodeTrace | None) -> None:
        if trace is not None:
            trace.save(_trace_path(self.out, record.seed))
        self._fh.write(self._line(record))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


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
        progress: show a tqdm progress bar (stderr).
        max_steps: stop an episode after this many steps as a timeout (None: only the
            env's own truncation ends it).

    Returns:
        The :class:`EvaluationResult`, records in seed order.

    Raises:
        ValueError: a bad argument (named in the message).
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
    log = _EpisodeLog(Path(out_dir), config, resume, record) if out_dir is not None else None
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

    bar = tqdm(total=len(todo), desc=f"{policy_desc} @ {env_desc}", disable=not progress, unit="ep")
    try:
        if todo and n_jobs == 1:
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
