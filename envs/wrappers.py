"""Wrappers that vo-gym's registered ids apply, and ones users may apply."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.utils import RecordConstructorArgs

__all__ = ["EpisodeOutcome"]


class EpisodeOutcome(gym.Wrapper, RecordConstructorArgs):
    """Names the outcome of an episode cut by the time limit.

    The unwrapped env sets ``info["outcome"]`` on termination ("success",
    "collision"); truncation happens outside it, in ``TimeLimit``, and its step names
    no outcome. Applied after ``TimeLimit``, this wrapper makes a truncated episode's
    last ``info`` say ``outcome="timeout"`` and ``collision_with=""``::

        env = EpisodeOutcome(gym.make("vo_gym/Crossing-v1"))
        envs = gym.make_vec("vo_gym/Replay-v1", 4, vectorization_mode="sync",
                            wrappers=[EpisodeOutcome])

    The registered ids do not apply it (gymnasium refuses a vector entry point beside
    additional wrappers); vo-gym's rollouts read a truncation as a timeout without it.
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
