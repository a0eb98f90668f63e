"""Wrappers that vo-gym's registered ids apply, and ones users may apply."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.utils import RecordConstructorArgs

__all__ = ["EpisodeOutcome"]


class EpisodeOutcome(gym.Wrapper, RecordConstructorArgs):
    """Names the outcome of an episode cut by the time limit.

    The unwrapped env sets ``info["outcome"]`` on termination ("success",
    "collision"); truncation happens outside it, in ``TimeLimit``. Registered ids
    apply this wrapper after ``TimeLimit``, so a truncated episode's last ``info``
    says ``outcome="timeout"`` and ``collision_with=""``.
    """

    def __init__(self, env: gym.Env) -> None:
        RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if truncated and not terminated and "outcome" not in info:
            info["outcome"] = "timeout"
            info["collision_with"] = ""
        return obs, reward, terminated, truncated, info
