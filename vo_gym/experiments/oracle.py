"""The oracle: the global search given the obstacles' true future, for offline analysis.

:func:`true_future` copies the env's obstacle motion (a deep copy, so the episode is
untouched) and steps the copy to the end of the episode's time limit: the obstacles'
true positions, which no policy may see. :class:`OraclePolicy` is ``vo-tree`` in its
oracle mode, rebuilt from that future at every reset, and :func:`oracle_verdict`
answers, for one seed and config of a non-reactive scenario, "does a collision-free
motion to the goal within the time limit exist, found by the search?".

How the search's plan drives the GBM: the search plans velocities for a point robot
with acceleration ≤ ``max_accel`` over Δ = 1 s; the plan is executed closed-loop in
the env itself (the GBM tracks the planned velocity ramp within its wheel limits),
replanned every Δ from the state actually reached, with the true future. An episode
counts as **avoidable** only when that execution reaches the goal without a contact
within the time limit. "Not found" is not a proof of impossibility: the grid, Δ and the
depth limit can miss a narrow escape, and the GBM may fail to track a plan that the
point robot could fly.

Only scenarios whose obstacles ignore the robot are accepted (the SCurve family,
Crossing, Irregular, HighwayRamp, HighwayPaper, Replay): for a reactive crowd the
copy's future would not be the episode's.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from planners import control_spec_of
from planners.vo_tree import ObstacleFuture, VOTreeConfig, VOTreePlanner
from vo_gym.evaluation.rollout import run_episode
from vo_gym.validation import check_int

__all__ = [
    "NON_REACTIVE",
    "OraclePolicy",
    "OracleVerdict",
    "failed_seeds",
    "oracle_verdict",
    "true_future",
]

NON_REACTIVE: tuple[str, ...] = (
    "SCurveEnv",
    "CrossingEnv",
    "IrregularEnv",
    "HighwayRampEnv",
    "HighwayPaperEnv",
    "ReplayEnv",
)
"""Env classes whose obstacles move regardless of the robot."""


def _unwrapped(env: Any) -> Any:
    return getattr(env, "unwrapped", env)


def true_future(env: Any, duration: float | None = None) -> ObstacleFuture:
    """The obstacles' true positions from now on, from a deep copy of ``env``'s motion.

    Args:
        env: a vo_gym env (wrapped or not) of a :data:`NON_REACTIVE` scenario, after reset.
        duration: how far ahead [s]; default: to the time limit plus 10 s of search
            horizon beyond it.

    Returns:
        Positions at every control step from the current time, times measured from
        the episode's start [s].

    Raises:
        ValueError: a reactive scenario, or no episode started.
    """
    base = _unwrapped(env)
    if type(base).__name__ not in NON_REACTIVE:
        raise ValueError(
            f"the oracle needs obstacles that ignore the robot; {type(base).__name__} is not "
            f"one of {list(NON_REACTIVE)}"
        )
    episode = getattr(base, "_episode", None)
    if episode is None:
        raise ValueError("true_future needs a started episode: call env.reset() first")
    dt = float(base.dt)
    if duration is None:
        steps = getattr(getattr(env, "spec", None), "max_episode_steps", None) or 1000
        duration = steps * dt + 10.0
    n = max(2, math.ceil(duration / dt) + 1)
    motion = copy.deepcopy(episode.motion)
    positions = [np.array(motion.positions, float)]
    for _ in range(n - 1):
        motion.step(dt)
        positions.append(np.array(motion.positions, float))
    times = float(episode.time) + dt * np.arange(n)
    pos = np.stack(positions).reshape(n, -1, 2)
    return ObstacleFuture(times, pos, np.asarray(episode.radii, float).copy())


class OraclePolicy:
    """``vo-tree`` in oracle mode for ``env``: every ``reset`` reads the new episode's
    true future (call it after ``env.reset``, as :func:`vo_gym.evaluation.rollout.run_episode`
    does). ``options`` are :class:`~planners.vo_tree.VOTreeConfig` fields."""

    name = "vo-tree-oracle"

    def __init__(self, env: Any, **options: Any) -> None:
        self.env = env
        self.spec = control_spec_of(env)
        self.config = VOTreeConfig.from_options(None, **options)
        self.planner: VOTreePlanner | None = None

    def reset(self, seed: int | None = None) -> None:
        """Read the episode's true future and start a fresh search."""
        future = true_future(self.env)
        self.planner = VOTreePlanner(self.spec, self.config, future=future)
        self.planner.reset(seed)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The oracle search's action for ``obs``."""
        if self.planner is None:
            raise RuntimeError("call reset() after env.reset() before act()")
        return self.planner.act(obs)

    @property
    def debug(self) -> Any:
        """The planner's last :class:`~planners.base.PlanDebug`."""
        return self.planner.debug if self.planner is not None else None

    @property
    def fallbacks(self) -> Any:
        """The planner's fallback counts."""
        return self.planner.fallbacks if self.planner is not None else {}


@dataclass(frozen=True)
class OracleVerdict:
    """Whether the oracle found a collision-free motion to the goal.

    Attributes:
        env_id, seed, overrides, reset_options: the episode.
        avoidable: the oracle's closed-loop execution reached the goal without contact
            within the time limit.
        outcome: that execution's outcome (``success``, ``collision``, ``timeout``).
        time: its time to the goal [s] (NaN unless it succeeded).
        min_clearance: its smallest clearance [m].
        decisions: searches made; plan_time_mean: mean wall time per search [s].
    """

    env_id: str
    seed: int
    overrides: dict[str, Any]
    reset_options: dict[str, Any]
    avoidable: bool
    outcome: str
    time: float
    min_clearance: float
    decisions: int
    plan_time_mean: float


def oracle_verdict(
    env_id: str,
    seed: int,
    overrides: dict[str, Any] | None = None,
    reset_options: dict[str, Any] | None = None,
    **tree_options: Any,
) -> OracleVerdict:
    """Run the oracle on one episode (``gym.make(env_id, **overrides)``, ``reset(seed,
    reset_options)``) and say whether it was avoidable (see the module docstring).
    ``tree_options`` are :class:`~planners.vo_tree.VOTreeConfig` fields."""
    seed = check_int("seed", seed, 0)
    overrides = dict(overrides or {})
    options = dict(reset_options or {})
    env = gym.make(env_id, **overrides)
    try:
        policy = OraclePolicy(env, **tree_options)
        record, _ = run_episode(env, policy, seed, options)
    finally:
        env.close()
    planner = policy.planner
    times = planner.decision_times if planner is not None else []
    return OracleVerdict(
        env_id=env_id,
        seed=seed,
        overrides=overrides,
        reset_options=options,
        avoidable=record.outcome == "success",
        outcome=record.outcome,
        time=record.time_to_goal,
        min_clearance=record.min_clearance,
        decisions=len(times),
        plan_time_mean=float(np.mean(times)) if times else math.nan,
    )


def failed_seeds(episodes_jsonl: str | os.PathLike[str]) -> list[int]:
    """Seeds of the episodes that did not succeed in an ``episodes.jsonl`` written by
    :func:`vo_gym.evaluation.runner.evaluate` (one JSON record per line), sorted."""
    seeds = []
    with open(episodes_jsonl, encoding="utf-8") as fh:
        for line in fh:
            if line.strip():
                record = json.loads(line)
                if record["outcome"] != "success":
                    seeds.append(int(record["seed"]))
    return sorted(seeds)
