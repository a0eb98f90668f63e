"""The algorithms' constructor arguments that :func:`vo_gym.rl.train` starts from.

One documented TOML file per algorithm, beside this module: ``ppo.toml``, ``sac.toml``,
``td3.toml``. Each holds ``[algorithm]`` (the stable-baselines3 constructor
arguments), ``[policy.mlp]`` and ``[policy.attention]`` (the ``policy_kwargs`` of each
policy; ``[policy.attention.extractor]`` the settings of
:class:`vo_gym.rl.attention.CrowdAttention`), and ``[reward_weights]``, the reward
weights the runs use (the env defaults, :class:`envs.config.RewardWeights`).
"""

from __future__ import annotations

import copy
import difflib
import functools
import inspect
import sys
from pathlib import Path
from typing import Any

from vo_gym.artifacts import ALGOS
from vo_gym.validation import check_choice

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "POLICIES",
    "SET_BY_TRAIN",
    "check_hyperparameters",
    "default_hyperparameters",
    "hyperparameters_file",
    "read_hyperparameters",
    "reward_weights_used",
]

POLICIES: tuple[str, ...] = ("mlp", "attention")
"""The policies :func:`vo_gym.rl.train` builds: stable-baselines3's ``MlpPolicy`` on the
flat encoding, or with :class:`vo_gym.rl.attention.CrowdAttention` as its features
extractor."""

_DIR = Path(__file__).resolve().parent


def hyperparameters_file(algo: str) -> Path:
    """The documented TOML file of ``algo``'s settings."""
    return _DIR / f"{check_choice('algo', algo, ALGOS)}.toml"


@functools.cache
def _read(algo: str) -> dict[str, Any]:
    with hyperparameters_file(algo).open("rb") as f:
        return tomllib.load(f)


def read_hyperparameters(algo: str) -> dict[str, Any]:
    """The whole TOML file of ``algo`` as a dict (a fresh copy)."""
    return copy.deepcopy(_read(check_choice("algo", algo, ALGOS)))


def default_hyperparameters(algo: str, n_envs: int = 1, policy: str = "mlp") -> dict[str, Any]:
    """The constructor arguments :func:`vo_gym.rl.train` gives the algorithm (before overrides).

    From ``<algo>.toml`` (see the module docstring): its ``[algorithm]`` table plus
    ``policy_kwargs`` from ``[policy.<policy>]``. PPO: 1024 steps per env per update,
    minibatch 256, 10 epochs, lr 3e-4, γ 0.99, λ 0.95, two 64-unit tanh layers.
    SAC/TD3: 200 000-transition buffer, 1000 random steps first, batch 256, lr 3e-4,
    γ 0.99, two 256-unit ReLU layers; TD3 adds ``action_noise_std`` 0.1, the standard
    deviation of its Gaussian exploration noise (in action units, the action box being
    [-1, 1]). For ``policy="attention"``, ``policy_kwargs`` also holds
    ``features_extractor_kwargs`` (the extractor's layer sizes); :func:`vo_gym.rl.train`
    adds the extractor class itself, so this function needs no torch.

    Args:
        algo: "ppo", "sac" or "td3".
        n_envs: the run's training envs (the settings do not depend on it today).
        policy: "mlp" or "attention".
    """
    algo = check_choice("algo", algo, ALGOS)
    policy = check_choice("policy", policy, POLICIES)
    data = read_hyperparameters(algo)
    hp = dict(data["algorithm"])
    policy_kwargs = dict(data["policy"][policy])
    extractor = policy_kwargs.pop("extractor", None)
    if extractor is not None:
        policy_kwargs["features_extractor_kwargs"] = extractor
    hp["policy_kwargs"] = policy_kwargs
    return hp


def reward_weights_used(algo: str) -> dict[str, float]:
    """The ``[reward_weights]`` table of ``algo``'s file (dimensionless weights)."""
    return dict(read_hyperparameters(algo)["reward_weights"])


SET_BY_TRAIN: tuple[str, ...] = (
    "policy",
    "env",
    "seed",
    "device",
    "tensorboard_log",
    "verbose",
    "_init_setup_model",
)
"""Constructor arguments :func:`vo_gym.rl.train` passes itself (not overridable)."""


def _parameters(fn: Any) -> list[str]:
    """The keyword names a constructor takes (``self`` and ``*args``/``**kwargs`` aside)."""
    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return [
        name
        for name, p in inspect.signature(fn).parameters.items()
        if name != "self" and p.kind in kinds
    ]


def _unknown(what: str, given: Any, accepted: list[str]) -> str:
    """The message for the keys of ``given`` not in ``accepted``, with a "did you mean"."""
    unknown = sorted(set(given) - set(accepted))
    close = [m for k in unknown for m in difflib.get_close_matches(k, accepted, n=1)]
    hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
    return f"{what}: unknown key(s) {unknown}{hint}; accepted: {sorted(accepted)}"


def check_hyperparameters(
    algo: str, hyperparameters: dict[str, Any] | None, name: str = "hyperparameters"
) -> None:
    """Refuse overrides the algorithm's constructor (or its policy) would not take.

    The keys must be arguments of the stable-baselines3 class's constructor, less
    :data:`SET_BY_TRAIN`, plus ``action_noise_std`` for TD3; ``policy_kwargs`` must be
    a dict of the ``MlpPolicy`` class's arguments. Imports stable-baselines3.

    Args:
        algo: "ppo", "sac" or "td3".
        hyperparameters: the overrides (None: none).
        name: what the messages call them (the command line says ``--hyperparameters``).

    Raises:
        ValueError: an unknown or reserved key (the message names it and lists the
            accepted ones), or a ``policy_kwargs`` that is no dict.
        ImportError: stable-baselines3 is not installed.
    """
    from vo_gym.artifacts import algo_class

    algo = check_choice("algo", algo, ALGOS)
    hp = dict(hyperparameters or {})
    cls = algo_class(algo, "training")
    reserved = sorted(set(hp) & set(SET_BY_TRAIN))
    if reserved:
        raise ValueError(
            f"{name}: {reserved} are set by vo_gym.rl.train itself (its own "
            "arguments: seed, device; the policy and env it builds); leave them out"
        )
    accepted = [n for n in _parameters(cls.__init__) if n not in SET_BY_TRAIN]
    if algo == "td3":
        accepted.append("action_noise_std")
    elif "action_noise_std" in hp:
        raise ValueError(f"{name}: action_noise_std is a TD3 setting; use it with TD3 only")
    if set(hp) - set(accepted):
        raise ValueError(_unknown(f"{name} of {algo.upper()}", hp, accepted))
    policy_kwargs = hp.get("policy_kwargs")
    if policy_kwargs is None:
        return
    if not isinstance(policy_kwargs, dict):
        raise ValueError(
            f"{name}['policy_kwargs'] must be a dict, got {type(policy_kwargs).__name__}"
        )
    policy_cls = cls.policy_aliases["MlpPolicy"]
    skip = ("observation_space", "action_space", "lr_schedule")
    allowed = [n for n in _parameters(policy_cls.__init__) if n not in skip]
    if set(policy_kwargs) - set(allowed):
        what = f"{name}['policy_kwargs'] of {policy_cls.__name__}"
        raise ValueError(_unknown(what, policy_kwargs, allowed))
