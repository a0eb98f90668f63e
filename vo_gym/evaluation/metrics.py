"""Per-episode metrics: pure functions on recorded arrays (positions [m], velocities [m/s]).

:func:`path_length`, :func:`path_ratio`, :func:`velocity_change_sum`, :func:`jerk_rms` and
:func:`latency_stats` are what :class:`~vo_gym.evaluation.records.EpisodeRecord` holds;
:func:`time_optimal_bound` is the yardstick of a time to goal.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vo_gym.validation import check_real

__all__ = [
    "jerk_rms",
    "latency_stats",
    "path_length",
    "path_ratio",
    "time_optimal_bound",
    "velocity_change_sum",
]

_EPS = 1e-12  # [m] below this a start-goal distance counts as zero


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


def time_optimal_bound(
    distance: float, max_speed: float, max_accel: float, stop: bool = True
) -> float:
    """Least time [s] to cover ``distance`` [m] from rest on a straight line.

    The robot accelerates at ``max_accel`` [m/s^2] up to ``max_speed`` [m/s] and cruises.

    - ``stop=True`` (rest to rest, braking at ``max_accel`` at the end): t* = d/v + v/a
      when d ≥ v²/a (the top speed is reached), else 2·sqrt(d/a) (a triangular profile).
    - ``stop=False`` (rest to arrival at full speed, as an episode that ends when the goal
      is reached): t* = d/v + v/(2a) when d ≥ v²/(2a), else sqrt(2d/a).

    No obstacle-free motion is faster, so a time divided by the matching t* is ≥ 1.
    ``distance`` 0 gives 0.

    Raises:
        ValueError: a negative distance, or a speed or acceleration that is not > 0.
    """
    d = check_real("distance", distance, 0.0)
    v = check_real("max_speed", max_speed, 0.0, low_open=True)
    a = check_real("max_accel", max_accel, 0.0, low_open=True)
    if stop:
        if d >= v * v / a:
            return d / v + v / a
        return 2.0 * math.sqrt(d / a)
    if d >= v * v / (2.0 * a):
        return d / v + v / (2.0 * a)
    return math.sqrt(2.0 * d / a)
