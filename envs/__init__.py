"""Gymnasium environments of vo-gym: the pymunk world, motion models, scenarios.

Ids are registered when :mod:`vo_gym` is imported; the classes live here.
"""

__distribution__ = "vo-gym"  # checked by `import vo_gym`: PyPI has an unrelated `envs`

from envs.base import Layout, VoGymEnv
from envs.config import EnvConfig, RewardWeights

__all__ = ["EnvConfig", "Layout", "RewardWeights", "VoGymEnv"]
