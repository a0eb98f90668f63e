"""The Gymnasium wrapper that gives an RL agent the flat observation it trains on.

:class:`RobotCentricObservation` replaces a vo_gym env's ``Dict`` observation by the
vector of :class:`vo_gym.encoding.ObservationEncoder` (layout and units in
:mod:`vo_gym.encoding`). Use it to train with stable-baselines3's own API::

    import gymnasium as gym, vo_gym
    from envs import RobotCentricObservation
    from stable_baselines3 import PPO

    env = RobotCentricObservation(gym.make("vo_gym/SCurve-v1"))
    model = PPO("MlpPolicy", env).learn(10_000)

:func:`vo_gym.rl.make_training_env` builds the same env, as :func:`vo_gym.rl.train`
does.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs

from vo_gym.encoding import ObservationEncoder

__all__ = ["RobotCentricObservation"]


class RobotCentricObservation(gym.ObservationWrapper, RecordConstructorArgs):
    """Replaces a vo_gym env's Dict observation by the encoder's flat float32 vector.

    The encoder (:class:`~vo_gym.encoding.ObservationEncoder`, attribute ``encoder``)
    is built from the env's control spec, K included.

    Args:
        env: a vo_gym env (wrapped or not) with the Dict observation.
        order, position_scale, radius_scale, clip: see :class:`vo_gym.encoding.EncoderConfig`.

    Raises:
        ValueError: the env is not a vo_gym env, or its observation is not the raw Dict.
    """

    def __init__(
        self,
        env: gym.Env,
        order: str = "distance",
        position_scale: float = 10.0,
        radius_scale: float = 1.0,
        clip: float = 10.0,
    ) -> None:
        RecordConstructorArgs.__init__(
            self, order=order, position_scale=position_scale, radius_scale=radius_scale, clip=clip
        )
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or "obstacle_mask" not in space.spaces:
            raise ValueError(
                f"expected a vo_gym Dict observation space with an 'obstacle_mask' key, got {space}"
            )
        self.encoder = ObservationEncoder.for_env(
            env, order=order, position_scale=position_scale, radius_scale=radius_scale, clip=clip
        )
        self.observation_space = self.encoder.observation_space

    def observation(self, observation: dict[str, Any]) -> np.ndarray:
        """Encode the raw observation."""
        return self.encoder.encode(observation)
