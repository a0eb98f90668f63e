"""Gymnasium environments of vo-gym: the pymunk world, motion models, scenarios.

Ids are registered when :mod:`vo_gym` is imported; the classes live here.
:class:`RobotCentricObservation` wraps an env into the flat observation that RL
agents train on (see :mod:`envs.rl_wrappers`).
"""

__distribution__ = "vo-gym"  # checked by `import vo_gym`: PyPI has an unrelated `envs`

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig, RewardWeights
from envs.rl_wrappers import RobotCentricObservation

__all__ = ["EnvConfig", "Layout", "RewardWeights", "RobotCentricObservation", "VoGymEnv"]
