"""Policies for vo-gym: classic VO, VO-MPC, the global search (vo-tree), the baselines
(ORCA, APF, DWA, MPC, straight), RL adapters, behind one ``act()`` interface.

Build one with :func:`make`::

    import gymnasium as gym, vo_gym, planners
    env = gym.make("vo_gym/SCurve-v1")
    policy = planners.make("vo-mpc", env)
"""

from __future__ import annotations

__distribution__ = "vo-gym"  # checked by `import vo_gym`: PyPI has an unrelated `planners`

from collections.abc import Callable
from typing import Any

from planners.base import PlanDebug, Planner, Policy, control_spec_of
from planners.rl import POLICIES, planner_name
from vo_gym.artifacts import ALGOS

__all__ = ["PlanDebug", "Planner", "Policy", "available", "control_spec_of", "make", "register"]

_REGISTRY: dict[str, Callable[..., Any]] = {}


def register(name: str, factory: Callable[..., Any]) -> None:
    """Register ``factory(env_or_spec, **options) -> Policy`` under ``name``."""
    _REGISTRY[name] = factory


def available() -> list[str]:
    """Names accepted by :func:`make`."""
    return sorted(_REGISTRY)


def make(name: str, env: Any, **options: Any) -> Policy:
    """Build the policy ``name`` for ``env`` (a vo_gym env, wrapped or not, or a ControlSpec).

    Raises:
        ValueError: unknown name (the message lists the known ones).
    """
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; choose one of {available()}") from None
    return factory(env, **options)


def _vo(env: Any, **options: Any) -> Policy:
    from planners.vo import VOPlanner

    return VOPlanner(control_spec_of(env), **options)


def _vo_mpc(env: Any, **options: Any) -> Policy:
    from planners.vo_mpc import VOMPCPlanner

    return VOMPCPlanner(control_spec_of(env), **options)


def _vo_tree(env: Any, **options: Any) -> Policy:
    from planners.vo_tree import VOTreePlanner

    return VOTreePlanner(control_spec_of(env), **options)


def _baseline(cls_name: str) -> Callable[..., Any]:
    def factory(env: Any, **options: Any) -> Policy:
        from planners import baselines

        return getattr(baselines, cls_name)(control_spec_of(env), **options)

    return factory


def _rl(algo: str, policy: str = "mlp") -> Callable[..., Any]:
    def factory(env: Any, **options: Any) -> Policy:
        from planners.rl import RLPolicy

        return RLPolicy.load(algo, env, policy=policy, **options)

    return factory


register("vo", _vo)
register("vo-mpc", _vo_mpc)
register("vo-tree", _vo_tree)
register("orca", _baseline("ORCAPlanner"))
register("straight", _baseline("StraightPlanner"))
register("apf", _baseline("APFPlanner"))
register("dwa", _baseline("DWAPlanner"))
register("mpc", _baseline("MPCPlanner"))


def _sarl(env: Any, **options: Any) -> Policy:
    from planners.sarl import load

    return load(env, **options)


register("sarl", _sarl)
for _algo in ALGOS:
    for _policy in POLICIES:
        register(planner_name(_algo, _policy), _rl(_algo, _policy))
