"""What the experiments share: a plain-text table, the 1998 paper's passing strategy of
an episode, a claim and its verdict, and a recorded run of a scenario's canonical
instance."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vo_gym.evaluation.records import EpisodeRecord, EpisodeTrace
from vo_gym.evaluation.rollout import run_episode
from vo_gym.evaluation.runner import PlannerFactory
from vo_gym.validation import check_real

__all__ = [
    "CANONICAL",
    "CANONICAL_SEED",
    "Claim",
    "format_table",
    "passing_strategy",
    "run_canonical",
]

CANONICAL = {"canonical": True}
CANONICAL_SEED = 0


def format_table(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    """Plain-text table: a header line, a rule, one line per row; columns left-aligned."""
    if not rows:
        return ""
    cols = list(columns) if columns is not None else list(rows[0])
    cells = [[str(r.get(c, "")) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    line = "  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True))
    rule = "  ".join("-" * w for w in widths)
    body = ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join([line, rule, *body])


def passing_strategy(trace: EpisodeTrace, max_clearance: float = 1.0) -> str:
    """The passing strategy of an episode in the 1998 paper's notation, e.g. ``"S_fr"``.

    For every obstacle that the robot came within ``max_clearance`` [m] of (surface to
    surface), in the order of those closest approaches: ``f`` if the robot passed in
    front of it (ahead along the obstacle's velocity at the closest approach), ``r`` if
    behind. ``"S_"`` alone when no obstacle came that close.
    """
    max_clearance = check_real("max_clearance", max_clearance, 0.0)
    radius = trace.robot_radius if math.isfinite(trace.robot_radius) else 0.0
    passes: list[tuple[int, str]] = []
    for j in range(trace.obstacle_ids.size):
        q = trace.obstacle_positions[:, j]
        gap = np.linalg.norm(trace.robot_position - q, axis=1) - radius - trace.obstacle_radii[j]
        if not np.isfinite(gap).any():
            continue
        k = int(np.nanargmin(gap))
        if gap[k] > max_clearance:
            continue
        ahead = float(np.dot(trace.robot_position[k] - q[k], trace.obstacle_velocities[k, j]))
        passes.append((k, "f" if ahead > 0.0 else "r"))
    return "S_" + "".join(letter for _, letter in sorted(passes))


@dataclass(frozen=True)
class Claim:
    """A claim of an experiment and whether the numbers support it."""

    name: str
    statement: str
    holds: bool
    evidence: str


def run_canonical(
    planner: str, options: dict[str, Any], env_id: str
) -> tuple[EpisodeRecord, EpisodeTrace, Any]:
    """Run ``env_id``'s canonical instance once with ``planner``, recorded; returns
    (record, trace, the policy after the episode)."""
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        policy = PlannerFactory(planner, options)(env)
        record, trace = run_episode(env, policy, CANONICAL_SEED, CANONICAL, record=True)
    finally:
        env.close()
    if trace is None:  # run_episode returns a trace whenever record=True
        raise RuntimeError("run_episode(record=True) returned no trace")
    return record, trace, policy
