"""The Gymnasium wrappers that give an RL agent the flat observation it trains on.

:class:`RobotCentricObservation` replaces a vo_gym env's ``Dict`` observation by the
vector of :class:`vo_gym.encoding.ObservationEncoder` (layout and units in
:mod:`vo_gym.encoding`); :class:`RobotCentricVectorObservation` does the same for the
native vector env (:mod:`envs.vector`), a batch at a time. Use the first to train with
stable-baselines3's own API::

    import gymnasium as gym, vo_gym
    from envs import RobotCentricObservation
    from stable_baselines3 import PPO

    env = RobotCentricObservation(gym.make("vo_gym/SCurve-v1"))
    model = PPO("MlpPolicy", env).learn(10_000)

:func:`vo_gym.rl.make_training_env` builds the same env, as :func:`vo_gym.rl.train`
does; :mod:`vo_gym.rl.rllib_example` hands RLlib the second.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import RecordConstructorArgs
from gymnasium.vector import VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from vo_gym.encoding import ObservationEncoder

__all__ = ["RobotCentricObservation", "RobotCentricVectorObservation"]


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


class RobotCentricVectorObservation(VectorWrapper):
    """Replaces a vo_gym vector env's batched Dict observation by the (N, D) float32
    encoding: row i is :class:`RobotCentricObservation`'s vector of copy i, the same bits
    (:meth:`vo_gym.encoding.ObservationEncoder.encode_batch`).

    Every autoreset mode: with ``"same-step"`` the ended copies' ``info["final_obs"]``
    are encoded too (gymnasium's ``VectorObservationWrapper`` refuses that mode). The
    encoder (attribute ``encoder``) is built from the first copy's control spec, K
    included.

    Args:
        env: a vector env of vo_gym copies that holds them in ``env.unwrapped.envs``:
            the native one (:class:`envs.vector.VoGymVectorEnv`,
            ``gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point")``) or
            gymnasium's ``SyncVectorEnv``.
        order, position_scale, radius_scale, clip: see :class:`vo_gym.encoding.EncoderConfig`.

    Raises:
        ValueError: ``env`` holds no vo_gym copies with the raw Dict observation.
    """

    def __init__(
        self,
        env: VectorEnv,
        order: str = "distance",
        position_scale: float = 10.0,
        radius_scale: float = 1.0,
        clip: float = 10.0,
    ) -> None:
        super().__init__(env)
        copies = getattr(env.unwrapped, "envs", None)
        space = env.single_observation_space
        if not copies or not isinstance(space, spaces.Dict) or "obstacle_mask" not in space.spaces:
            raise ValueError(
                "expected a vector env of vo_gym copies (envs.vector.VoGymVectorEnv or a "
                f"SyncVectorEnv) with their Dict observation, got {type(env.unwrapped).__name__} "
                f"with {space}"
            )
        self.encoder = ObservationEncoder.for_env(
            copies[0],
            order=order,
            position_scale=position_scale,
            radius_scale=radius_scale,
            clip=clip,
        )
        self.single_observation_space = self.encoder.observation_space
        self.observation_space = batch_space(self.encoder.observation_space, env.num_envs)

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the copies; encode their observations."""
        observations, infos = self.env.reset(seed=seed, options=options)
        return self.observations(observations), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step the copies; encode their observations (and ``info["final_obs"]``)."""
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if "final_obs" in infos:
            final = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(infos["_final_obs"]).tolist():
                final[i] = self.encoder.encode(infos["final_obs"][i])
            infos = {**infos, "final_obs": final}
        return self.observations(observations), rewards, terminations, truncations, infos

    def observations(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        """Encode a batch of raw observations into (N, D) float32."""
        return self.encoder.encode_batch(observations)
