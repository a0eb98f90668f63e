"""Training SARL (:mod:`planners.sarl`) as CrowdNav does: ORCA imitation, then RL.

``vo-gym train --algo sarl --env vo_gym/Crowd-v1 [--robot-model gbm]``, or
:func:`vo_gym.rl.sarl.train.train_sarl`. Torch is imported when a run starts.
"""

from __future__ import annotations

from vo_gym.rl.sarl.train import (
    EVAL_CASE_OFFSET,
    TRAIN_CASE_OFFSET,
    SARLTrainConfig,
    crowdnav_step_reward,
    discounted_returns,
    train_sarl,
)

__all__ = [
    "EVAL_CASE_OFFSET",
    "TRAIN_CASE_OFFSET",
    "SARLTrainConfig",
    "crowdnav_step_reward",
    "discounted_returns",
    "train_sarl",
]
