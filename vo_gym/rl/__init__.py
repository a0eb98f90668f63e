"""The RL wing: train stable-baselines3 agents (PPO, SAC, TD3) on the vo_gym environments.

Needs the ``[rl]`` extra (torch, stable-baselines3) to train; importing this package
does not need them. ``vo-gym train`` is the command line (:mod:`vo_gym.rl.cli`).

RL with stable-baselines3's own API. :func:`make_training_env` is the env an agent
trains on — ``gymnasium.make`` wrapped in :class:`envs.RobotCentricObservation`, the
flat observation of :mod:`vo_gym.encoding`::

    from stable_baselines3 import PPO
    from vo_gym.rl import make_training_env

    model = PPO("MlpPolicy", make_training_env("vo_gym/SCurve-v1")).learn(10_000)

What a run trains on. The env's own reward — the weighted sum of its named terms
(``info["rewards"]``) with the weights of :class:`envs.config.RewardWeights` unless
``env_kwargs`` overrides ``reward_weights``: progress toward the goal +1.0 per metre,
goal +10, collision -10, time -0.1 per second, smoothness -0.05 per m/s of command
change. The network sees the encoding of :mod:`vo_gym.encoding` (version
:data:`vo_gym.encoding.ENCODER_VERSION`); for PPO the observations (and the rewards)
are further normalized by ``VecNormalize``.

Policies (``policy=`` / ``--policy``): "mlp", stable-baselines3's ``MlpPolicy`` on the
flat encoding, or "attention", the same policy with the crowd-aware features extractor
:class:`vo_gym.rl.attention.CrowdAttention` (the obstacle slots as a set, attention
pooling in the spirit of SARL). Every setting, the reward weights included, is in one
documented file per algorithm, ``vo_gym/rl/hyperparameters/<algo>.toml``
(:func:`default_hyperparameters`).

Several seeds: ``vo-gym train ... --seeds 0 1 2 --out RUN`` (:mod:`vo_gym.rl.seeds`),
then ``vo-gym rl-heldout RUN`` (every seed on the held-out seeds, mean ± std over
training seeds) and ``vo-gym rl-curves RUN --out FIG.png`` (all seeds' learning curves
in one figure, :mod:`vo_gym.rl.curves`).

Seeds: see :mod:`vo_gym.rl.environments` (training ``seed + i``, evaluations from
:data:`EVAL_SEED_BASE`, held-out reporting from :data:`TEST_SEED_BASE`, 10 000).

Files in ``out_dir`` (names owned by :mod:`vo_gym.artifacts`)::

    model.zip                    the final model
    model.json                   metadata (algo, env id, seed, command, versions, steps/s,
                                 wall time, encoder settings, VecNormalize obs statistics)
    model_vecnormalize.pkl       VecNormalize statistics (when normalizing)
    model_replay_buffer.pkl      replay buffer (off-policy algorithms, for resume)
    best_model.zip (+ .json, _vecnormalize.pkl)   the best model of the evaluations
    checkpoints/rl_model_<n>_steps.zip (+ replay buffer, vecnormalize)
    evaluations.npz              EvalCallback's results
    tb/                          TensorBoard logs, only when tensorboard is importable

A model's sidecar files share its stem, so :class:`planners.rl.RLPolicy` finds them.
"""

from __future__ import annotations

from vo_gym.artifacts import ALGOS, read_metadata
from vo_gym.rl.environments import EVAL_SEED_BASE, TEST_SEED_BASE, make_training_env
from vo_gym.rl.heldout import evaluate_heldout
from vo_gym.rl.hyperparameters import default_hyperparameters
from vo_gym.rl.train import train

__all__ = [
    "ALGOS",
    "EVAL_SEED_BASE",
    "TEST_SEED_BASE",
    "default_hyperparameters",
    "evaluate_heldout",
    "make_training_env",
    "read_metadata",
    "train",
]
