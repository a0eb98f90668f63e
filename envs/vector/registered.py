"""The registered ids' native vector envs: :data:`VECTOR_IDS`, :func:`make_vector_env`
and one :class:`envs.vector.VoGymVectorEnv` subclass per id, the vector entry points
that :mod:`vo_gym` registers (``envs.vector:SCurveVectorEnv`` and the others;
``envs.vector:CrowdVectorEnv`` is a :class:`envs.vector.crowd.CrowdBatchEnv`).
"""

from __future__ import annotations

from typing import Any, ClassVar

import vo_gym
from envs.vector.crowd import CrowdBatchEnv
from envs.vector.env import VoGymVectorEnv

__all__ = [
    "VECTOR_IDS",
    "CrossingVectorEnv",
    "CrowdVectorEnv",
    "HighwayRampVectorEnv",
    "IrregularVectorEnv",
    "SCurveVectorEnv",
    "make_vector_env",
]


VECTOR_IDS: dict[str, str] = {env_id: vo_gym.ENV_IDS[env_id][0] for env_id in vo_gym.VECTOR_IDS}
"""The ids with a native vector env, and their single env's class (its entry point)."""


def make_vector_env(
    env_id: str, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any
) -> VoGymVectorEnv:
    """The native vector env of ``env_id`` (one of :data:`VECTOR_IDS`): ``num_envs``
    copies, truncated after ``max_episode_steps`` (None: the id's registered limit);
    ``kwargs`` are :class:`VoGymVectorEnv`'s (``autoreset_mode``) and the config
    overrides. The same as ``gymnasium.make_vec(env_id, num_envs,
    vectorization_mode="vector_entry_point", **kwargs)``.

    Raises:
        ValueError: ``env_id`` has no native vector env (the message names the ids that
            have one).
    """
    if env_id not in VECTOR_IDS:
        raise ValueError(
            f"{env_id!r} has no native vector env; the ids with one are "
            f"{sorted(VECTOR_IDS)} (use vectorization_mode='sync' for the others)"
        )
    entry = _ENTRY_POINTS[env_id]
    return entry(num_envs=num_envs, max_episode_steps=max_episode_steps, **kwargs)


class _RegisteredVectorEnv(VoGymVectorEnv):
    """The native vector env of one registered id, as ``gymnasium.make_vec`` calls it.

    Args:
        num_envs: number of copies N.
        max_episode_steps: steps after which a copy is truncated (None: the id's
            registered limit, which ``make_vec`` passes).
        **kwargs: :class:`VoGymVectorEnv`'s (``autoreset_mode``) and config overrides.
    """

    env_id: ClassVar[str]

    def __init__(
        self, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any
    ) -> None:
        from gymnasium.envs.registration import load_env_creator

        if max_episode_steps is None:
            max_episode_steps = vo_gym.ENV_IDS[self.env_id][1]
        env_class = load_env_creator(VECTOR_IDS[self.env_id])
        super().__init__(env_class, num_envs, max_episode_steps, **kwargs)


class SCurveVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/SCurve-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/SCurve-v1"


class CrossingVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/Crossing-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/Crossing-v1"


class IrregularVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/Irregular-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/Irregular-v1"


class HighwayRampVectorEnv(_RegisteredVectorEnv):
    """``vo_gym/HighwayRamp-v1``'s native vector env (its vector entry point)."""

    env_id = "vo_gym/HighwayRamp-v1"


class CrowdVectorEnv(_RegisteredVectorEnv, CrowdBatchEnv):
    """``vo_gym/Crowd-v1``'s native vector env (its vector entry point): the robots
    batched, each copy's people its single env's (:class:`envs.vector.crowd.CrowdBatchEnv`)."""

    env_id = "vo_gym/Crowd-v1"


_ENTRY_POINTS: dict[str, type[_RegisteredVectorEnv]] = {
    cls.env_id: cls
    for cls in (
        SCurveVectorEnv,
        CrossingVectorEnv,
        IrregularVectorEnv,
        HighwayRampVectorEnv,
        CrowdVectorEnv,
    )
}
