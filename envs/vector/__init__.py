"""The native vector env: N copies of a vo-gym scenario stepped as one batch.

:class:`VoGymVectorEnv` is a :class:`gymnasium.vector.VectorEnv` whose copies are the
episodes of N single envs of one scenario (each drawn by that env's own ``reset``, so
the layouts, motions, worlds and sensors are the single env's objects). Its step does
the per-copy Python work of :meth:`envs.base.VoGymEnv.step` once for the whole batch,
in numpy: action decoding, the wheel controller
(:class:`vo_gym.gbm_batch.BatchWheelController`), the robot's twist, the closed-form
obstacle motions (constant velocity, S-curves), observation packing, rewards,
termination, truncation and the info. What needs contacts
is pymunk's: each copy keeps its own :class:`envs.world.World` (one space per copy).

**The same episodes.** With the same seeds and actions, every copy's observations,
rewards, terminations, truncations and infos are those of ``gymnasium.make(id)`` (with
its ``TimeLimit``), bit for bit: the batch repeats the single env's IEEE operations in its
order, takes the transcendental functions from ``math`` as it does, and hands the physics
the same floats.

It is the registered vector entry point of the ids of :data:`VECTOR_IDS`::

    import gymnasium as gym
    import vo_gym

    envs = gym.make_vec("vo_gym/Crossing-v1", num_envs=64,
                        vectorization_mode="vector_entry_point")

(the other ids have none, and gymnasium says so for them, naming the id but not the
ids of :data:`VECTOR_IDS`; :func:`make_vector_env`'s refusal lists them).
:func:`make_vector_env` builds it by id, and :class:`VoGymVectorEnv` from a scenario
class::

    from envs.vector import VoGymVectorEnv
    from envs.scenarios.crossing import CrossingEnv

    envs = VoGymVectorEnv(CrossingEnv, num_envs=64, max_episode_steps=400)

Autoreset: ``autoreset_mode`` is ``"next-step"`` (the default, as in
:class:`gymnasium.vector.SyncVectorEnv`), ``"same-step"`` (``info["final_obs"]`` and
``info["final_info"]``) or ``"disabled"`` (reset ended copies with
``reset(options={"reset_mask": mask})``). Units are the single env's (metres, seconds,
radians).

The package's modules: :mod:`envs.vector.env` (the :class:`VoGymVectorEnv` class, its
gymnasium API, autoreset and reset of one copy, :class:`CopyView`),
:mod:`envs.vector.stepping` (the batched step: the single env's step pieces on every
copy's row at once), :mod:`envs.vector.control` (its wheel controller and cached
``math`` functions), :mod:`envs.vector.crowd` (:class:`CrowdBatchEnv`, Crowd-v1's: the
pieces its single env overrides, with each copy's people stepped by its single env's
own model) and :mod:`envs.vector.registered` (:data:`VECTOR_IDS`,
:func:`make_vector_env` and the registered ids' vector entry points). Import from
``envs.vector``.
"""

from envs.vector.crowd import CrowdBatchEnv
from envs.vector.env import CopyView, VoGymVectorEnv
from envs.vector.registered import (
    VECTOR_IDS,
    CrossingVectorEnv,
    CrowdVectorEnv,
    HighwayRampVectorEnv,
    IrregularVectorEnv,
    SCurveVectorEnv,
    make_vector_env,
)

__all__ = [
    "VECTOR_IDS",
    "CopyView",
    "CrossingVectorEnv",
    "CrowdBatchEnv",
    "CrowdVectorEnv",
    "HighwayRampVectorEnv",
    "IrregularVectorEnv",
    "SCurveVectorEnv",
    "VoGymVectorEnv",
    "make_vector_env",
]
