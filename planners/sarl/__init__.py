"""SARL (Chen, Liu, Kreiss, Alahi, "Crowd-Robot Interaction", ICRA 2019) in vo-gym.

* :mod:`planners.sarl.core`: the rules in numpy (action set, robot-centric joint state,
  constant-velocity lookahead, CrowdNav's reward); no torch.
* :mod:`planners.sarl.network`: the attention value network (torch).
* :mod:`planners.sarl.policy`: :class:`SARLPolicy`, the one-step lookahead policy;
  ``planners.make("sarl", env)`` loads the shipped model for the env's robot model
  (``path=`` another). Torch is imported only when a model is built.

Training: :mod:`vo_gym.rl.sarl` (``vo-gym train --algo sarl``).
"""

from __future__ import annotations

from typing import Any

from planners.sarl.core import (
    JOINT_STATE_DIM,
    SELF_STATE_DIM,
    RewardConfig,
    action_set,
    crowdnav_reward,
    lookahead,
    rotate,
    segment_gaps,
)

__all__ = [
    "JOINT_STATE_DIM",
    "SELF_STATE_DIM",
    "RewardConfig",
    "action_set",
    "crowdnav_reward",
    "load",
    "lookahead",
    "rotate",
    "segment_gaps",
]


def load(env: Any, **options: Any) -> Any:
    """``planners.make("sarl", env, path=None, gamma=..., epsilon=..., seed=...)``: the
    :class:`planners.sarl.policy.SARLPolicy` of a trained model (torch imported here)."""
    from planners.sarl.policy import SARLPolicy

    return SARLPolicy.load(env, **options)
