"""A benchmark cell's statistics, in one place: per planner, and paired against a reference.

Per planner (:class:`PlannerStats`): success, collision and timeout rates with Wilson 95%
intervals; time to goal over successes, and *censored* over all episodes (a failure
counts as the cell's time limit); path ratio; time ratio against the time-optimal bound
(:func:`~vo_gym.evaluation.metrics.time_optimal_bound`, rest to arrival over the straight
line less the goal tolerance); clearance, jerk, act() latency,
fallbacks (by kind), brakes to a standstill while an obstacle closes in, and
soft-constraint steps.

Against the reference planner on the same seeds (:class:`Comparison`):

- success by McNemar's exact test: on the discordant seeds (one planner succeeds, the
  other does not), the planner's wins are Binomial(b + c, 1/2) under equal success
  rates (``scipy.stats.binomtest``); the two-sided p, and the one-sided p of the
  hypothesis that the reference succeeds more often;
- time by the paired Student-t interval of (planner − reference) on the seeds both
  finish (:func:`~vo_gym.evaluation.stats.paired_difference`), at confidence 1 − α; the
  common-success means are reported beside it.

Verdict at level α: "worse" if McNemar's two-sided p < α and the reference wins more
discordant seeds, "better" if p < α and the planner wins more; otherwise, on time,
"better" if the paired interval lies below 0, "worse" if above; otherwise "same".
Safety first, then speed.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.stats

from vo_gym.evaluation.metrics import time_optimal_bound
from vo_gym.evaluation.records import EpisodeRecord
from vo_gym.evaluation.stats import Interval, Rate, mean_interval, paired_difference
from vo_gym.validation import check_real

__all__ = [
    "VERDICTS",
    "CellStats",
    "Comparison",
    "PlannerStats",
    "compare_cell",
    "mcnemar_exact",
    "parse_fallback_kinds",
]

VERDICTS: tuple[str, ...] = ("better", "same", "worse")
"""A planner's verdict against the reference."""


def mcnemar_exact(wins: int, losses: int) -> tuple[float, float]:
    """McNemar's exact test on discordant pairs: (two-sided p, one-sided p for losses > wins).

    ``wins``: pairs where the planner succeeds and the reference fails; ``losses``: the
    reverse. Under equal success probabilities ``wins`` ~ Binomial(wins + losses, 1/2).
    No discordant pair gives (1.0, 1.0).
    """
    n = wins + losses
    if n == 0:
        return 1.0, 1.0
    two = scipy.stats.binomtest(wins, n, 0.5, alternative="two-sided").pvalue
    one = scipy.stats.binomtest(wins, n, 0.5, alternative="less").pvalue
    return float(two), float(one)


def parse_fallback_kinds(text: str) -> Counter[str]:
    """``"brake=1;vo=3"`` (an :class:`EpisodeRecord`'s ``fallback_kinds``) as a Counter."""
    counts: Counter[str] = Counter()
    for part in filter(None, text.split(";")):
        kind, _, n = part.partition("=")
        counts[kind] += int(n or 0)
    return counts


@dataclass(frozen=True)
class Comparison:
    """A planner against the reference on their common seeds.

    Attributes:
        reference: the reference's label. pairs: seeds both ran.
        wins: seeds the planner finishes and the reference does not; losses: the reverse.
        p_two_sided: McNemar's exact two-sided p.
        p_reference_better: one-sided p of "the reference succeeds more often".
        time_difference: planner − reference time to goal on the common successes [s],
            paired t interval at confidence 1 − α.
        common_time, reference_common_time: both means on those seeds [s].
        verdict: one of :data:`VERDICTS`.
    """

    reference: str
    pairs: int
    wins: int
    losses: int
    p_two_sided: float
    p_reference_better: float
    time_difference: Interval
    common_time: Interval
    reference_common_time: Interval
    verdict: str


@dataclass(frozen=True)
class PlannerStats:
    """One planner's statistics in one cell (see the module docstring).

    Times in [s], clearance in [m], jerk in [m/s^3], latency in [ms]. ``comparison`` is
    None for the reference itself.
    """

    planner: str
    episodes: int
    steps: int
    success: Rate
    collision: Rate
    timeout: Rate
    time_to_goal: Interval
    censored_time: Interval
    path_ratio: Interval
    time_ratio: Interval
    min_clearance: Interval
    jerk_rms: Interval
    latency_mean_ms: Interval
    latency_p95_ms: float
    fallbacks: int
    fallback_rate: float
    fallback_kinds: dict[str, int]
    soft_steps: int
    soft_rate: float
    standstill_brakes: int
    comparison: Comparison | None

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (NaN kept as float NaN)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class CellStats:
    """Every planner's statistics in one cell, the reference first."""

    cell: str
    reference: str
    alpha: float
    planners: dict[str, PlannerStats]

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (NaN kept as float NaN)."""
        return {
            "cell": self.cell,
            "reference": self.reference,
            "alpha": self.alpha,
            "planners": {k: v.to_dict() for k, v in self.planners.items()},
        }


def _col(records: Sequence[EpisodeRecord], name: str) -> np.ndarray:
    return np.array([getattr(r, name) for r in records], dtype=np.float64)


def _time_ratios(
    records: Sequence[EpisodeRecord], max_speed: float, max_accel: float, goal_tolerance: float
) -> np.ndarray:
    """time to goal / time-optimal bound per success (NaN where undefined).

    The bound is of the straight start–goal line less the goal tolerance, from rest to
    arrival (an episode ends on reaching the goal region, without braking), so the ratio
    is ≥ 1 for every episode.
    """
    tol = goal_tolerance if math.isfinite(goal_tolerance) else 0.0
    out = []
    for r in records:
        if r.outcome != "success" or not (math.isfinite(max_speed) and math.isfinite(max_accel)):
            continue
        if not (math.isfinite(r.path_ratio) and r.path_ratio > 0.0):
            continue
        distance = max(0.0, r.path_length / r.path_ratio - tol)
        bound = time_optimal_bound(distance, max_speed, max_accel, stop=False)
        out.append(r.time_to_goal / bound if bound > 0.0 else math.nan)
    return np.array(out, dtype=np.float64)


def _own_stats(
    label: str,
    records: Sequence[EpisodeRecord],
    time_limit: float,
    max_speed: float,
    max_accel: float,
    goal_tolerance: float,
) -> dict[str, Any]:
    n = len(records)
    outcomes = Counter(r.outcome for r in records)
    ok = [r for r in records if r.outcome == "success"]
    steps = int(sum(r.steps for r in records))
    fallbacks = int(sum(r.fallbacks for r in records))
    kinds: Counter[str] = Counter()
    for r in records:
        kinds.update(parse_fallback_kinds(r.fallback_kinds))
    soft = int(sum(r.soft_steps for r in records))
    censored = [r.time_to_goal if r.outcome == "success" else time_limit for r in records]
    p95 = _col(records, "latency_p95_ms")
    return {
        "planner": label,
        "episodes": n,
        "steps": steps,
        "success": Rate.of(outcomes["success"], n),
        "collision": Rate.of(outcomes["collision"], n),
        "timeout": Rate.of(outcomes["timeout"], n),
        "time_to_goal": mean_interval(_col(ok, "time_to_goal")),
        "censored_time": mean_interval(censored),
        "path_ratio": mean_interval(_col(ok, "path_ratio")),
        "time_ratio": mean_interval(_time_ratios(records, max_speed, max_accel, goal_tolerance)),
        "min_clearance": mean_interval(_col(records, "min_clearance")),
        "jerk_rms": mean_interval(_col(ok, "jerk_rms")),
        "latency_mean_ms": mean_interval(_col(records, "latency_mean_ms")),
        "latency_p95_ms": float(np.nanmean(p95)) if np.isfinite(p95).any() else math.nan,
        "fallbacks": fallbacks,
        "fallback_rate": fallbacks / steps if steps else 0.0,
        "fallback_kinds": dict(sorted(kinds.items())),
        "soft_steps": soft,
        "soft_rate": soft / steps if steps else 0.0,
        "standstill_brakes": int(sum(r.standstill_brakes for r in records)),
    }


def _compare(
    reference: str,
    records: Mapping[int, EpisodeRecord],
    ref_records: Mapping[int, EpisodeRecord],
    alpha: float,
) -> Comparison:
    seeds = sorted(set(records) & set(ref_records))
    mine = [records[s].outcome == "success" for s in seeds]
    theirs = [ref_records[s].outcome == "success" for s in seeds]
    wins = sum(a and not b for a, b in zip(mine, theirs, strict=True))
    losses = sum(b and not a for a, b in zip(mine, theirs, strict=True))
    p_two, p_ref = mcnemar_exact(wins, losses)
    common = [s for s, a, b in zip(seeds, mine, theirs, strict=True) if a and b]
    t_mine = np.array([records[s].time_to_goal for s in common], dtype=np.float64)
    t_ref = np.array([ref_records[s].time_to_goal for s in common], dtype=np.float64)
    diff = paired_difference(t_mine, t_ref, confidence=1.0 - alpha)
    if p_two < alpha:
        verdict = "better" if wins > losses else "worse"
    elif diff.n >= 2 and math.isfinite(diff.high) and diff.high < 0.0:
        verdict = "better"
    elif diff.n >= 2 and math.isfinite(diff.low) and diff.low > 0.0:
        verdict = "worse"
    else:
        verdict = "same"
    return Comparison(
        reference=reference,
        pairs=len(seeds),
        wins=wins,
        losses=losses,
        p_two_sided=p_two,
        p_reference_better=p_ref,
        time_difference=diff,
        common_time=mean_interval(t_mine),
        reference_common_time=mean_interval(t_ref),
        verdict=verdict,
    )


def compare_cell(
    cell: str,
    records: Mapping[str, Sequence[EpisodeRecord]],
    reference: str,
    time_limit: float,
    max_speed: float = math.nan,
    max_accel: float = math.nan,
    alpha: float = 0.05,
    goal_tolerance: float = math.nan,
) -> CellStats:
    """Statistics of every planner of a cell, and each against ``reference`` (paired by seed).

    Args:
        records: planner label -> its episode records (any seed order).
        reference: the label every other planner is compared with (must be in ``records``).
        time_limit: the time a failed episode counts in the censored time [s].
        max_speed, max_accel: the robot's limits for the time-optimal bound [m/s, m/s^2]
            (NaN: no time ratio).
        goal_tolerance: the goal counts as reached this far from its centre [m]; the bound
            covers the straight distance less it (NaN: 0).
        alpha: level of the tests (the time interval's confidence is 1 − alpha).

    Raises:
        ValueError: no records for the reference or for a planner, or a bad alpha.
    """
    alpha = check_real("alpha", alpha, 0.0, 1.0, low_open=True, high_open=True)
    if reference not in records or not records[reference]:
        raise ValueError(f"reference {reference!r} has no records in cell {cell!r}")
    by_seed = {k: {r.seed: r for r in v} for k, v in records.items()}
    order = [reference, *(k for k in records if k != reference)]
    stats: dict[str, PlannerStats] = {}
    for label in order:
        recs = [by_seed[label][s] for s in sorted(by_seed[label])]
        if not recs:
            raise ValueError(f"planner {label!r} has no records in cell {cell!r}")
        own = _own_stats(label, recs, time_limit, max_speed, max_accel, goal_tolerance)
        comparison = (
            None
            if label == reference
            else _compare(reference, by_seed[label], by_seed[reference], alpha)
        )
        stats[label] = PlannerStats(**own, comparison=comparison)
    return CellStats(cell, reference, alpha, stats)
