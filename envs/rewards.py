"""The named reward terms of a step and their weighted sum.

Terms (``info["rewards"]``, in this order): progress [m] toward the goal or current
waypoint this step, goal (1 on reaching it without a collision), collision (1 at any
contact), time (the step's duration [s]) and smoothness (the change of the world
velocity command [m/s]). The reward is Σ weight · term with the weights of
:class:`envs.config.RewardWeights`.
"""

from __future__ import annotations

import math
import operator
from dataclasses import fields
from functools import lru_cache

from envs.config import RewardWeights

__all__ = ["command_change", "reward_terms", "weighted_sum", "zero_terms"]


def command_change(command: tuple[float, float], last: tuple[float, float]) -> float:
    """Euclidean change between two world velocity commands [m/s]."""
    return math.hypot(command[0] - last[0], command[1] - last[1])


def reward_terms(
    progress: float, reached: bool, collided: bool, dt: float, smoothness: float
) -> dict[str, float]:
    """The named terms of one step.

    Args:
        progress: decrease of the distance to the goal or waypoint this step [m].
        reached: the goal was reached this step.
        collided: the robot touched something this step.
        dt: the step's duration [s].
        smoothness: :func:`command_change` of the velocity command [m/s].
    """
    return {
        "progress": float(progress),
        "goal": float(reached and not collided),
        "collision": float(collided),
        "time": dt,
        "smoothness": smoothness,
    }


def weighted_sum(terms: dict[str, float], weights: RewardWeights) -> float:
    """Σ weight · term over ``terms`` in their order."""
    factors = _factors(weights, tuple(terms))
    return float(sum(map(operator.mul, factors, terms.values())))


@lru_cache(maxsize=64)
def _factors(weights: RewardWeights, names: tuple[str, ...]) -> tuple[float, ...]:
    """The weights of the terms ``names``, in that order (cached: a config's weights are
    fixed)."""
    return tuple(getattr(weights, name) for name in names)


def zero_terms(weights: RewardWeights) -> dict[str, float]:
    """Every term of ``weights`` at 0.0 (the reset ``info``)."""
    return dict.fromkeys((f.name for f in fields(weights)), 0.0)
