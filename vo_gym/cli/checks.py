"""Up-front checks of the ``vo-gym`` command line's input: env ids, planner names,
shipped models, and env and planner options (built once before any work is done).

Each problem raises :class:`UsageError` (a ``ValueError``) with a message in the
command line's own terms, which ``vo-gym`` prints as one line before exiting with 2.
"""

from __future__ import annotations

import difflib
from typing import Any

__all__ = [
    "ENV_PREFIX",
    "UsageError",
    "build_check",
    "check_env",
    "check_model",
    "check_planner",
    "crowdnav_check",
    "did_you_mean",
    "env_ids",
    "listed_planners",
    "planner_names",
    "shipped_models",
]

ENV_PREFIX = "vo_gym/"


class UsageError(ValueError):
    """A usage problem found after parsing (unknown env, bad planner option...)."""


def env_ids() -> list[str]:
    """The registered ``vo_gym/`` env ids, sorted."""
    import gymnasium as gym

    import vo_gym  # noqa: F401  (registers the ids)

    return sorted(k for k in gym.registry if k.startswith(ENV_PREFIX))


def planner_names() -> list[str]:
    """The names :func:`planners.make` accepts."""
    import planners

    return planners.available()


def shipped_models() -> dict[str, list[str]]:
    """RL planner name (``ppo``, ``ppo-attention``, ...) -> the env names it has a shipped
    model for (``planners/models/``)."""
    from planners.rl import ALGOS, MODELS_DIR, POLICIES, planner_name

    found: dict[str, list[str]] = {}
    for algo in ALGOS:
        for policy in POLICIES:
            name = planner_name(algo, policy)
            envs = sorted(p.stem.removeprefix(f"{name}_") for p in MODELS_DIR.glob(f"{name}_*.zip"))
            found[name] = envs
    return found


def listed_planners() -> list[str]:
    """What ``vo-gym list`` offers: every planner except RL algorithms without a shipped
    model (those still load any model given with ``-o path=...``)."""
    shipped = shipped_models()
    return [name for name in planner_names() if shipped.get(name, [True])]


def did_you_mean(name: str, known: list[str], prefix: str = "") -> str:
    """ " (did you mean 'x'?)" for the entry of ``known`` closest to ``name`` (difflib, as
    ``gymnasium.make`` suggests ids), also trying ``name`` with ``prefix``; "" if none is
    close."""
    for candidate in (name, prefix + name) if prefix and not name.startswith(prefix) else (name,):
        close = difflib.get_close_matches(candidate, known, n=1, cutoff=0.6)
        if close:
            return f" (did you mean {close[0]!r}?)"
    return ""


def check_env(env_id: str) -> str:
    """``env_id`` if it is a registered vo_gym id, else a :class:`UsageError` with the
    closest id and the list."""
    known = env_ids()
    if env_id not in known:
        hint = did_you_mean(env_id, known, ENV_PREFIX)
        raise UsageError(f"unknown env {env_id!r}{hint}; known envs: {', '.join(known)}")
    return env_id


def check_planner(name: str) -> str:
    """``name`` if :func:`planners.make` knows it, else a :class:`UsageError` with the
    closest name and the list."""
    known = planner_names()
    if name not in known:
        hint = did_you_mean(name, known)
        raise UsageError(f"unknown planner {name!r}{hint}; known planners: {', '.join(known)}")
    return name


def check_model(
    planner: str, options: dict[str, Any], env_id: str, hint: str | None = None
) -> None:
    """An RL planner without ``-o path=...`` needs a shipped model for ``env_id``; say how
    to get one in this command line's own syntax (or give ``hint`` instead)."""
    from planners.rl import ALGOS, default_model_path

    if planner not in ALGOS or "path" in options:
        return
    if not default_model_path(planner, env_id).is_file():
        shipped = ", ".join(shipped_models().get(planner, [])) or "none"
        hint = hint or (
            f"train one with `vo-gym train {planner} {env_id} --out DIR` and pass "
            "`-o path=DIR/model.zip`"
        )
        raise UsageError(f"no shipped {planner} model for {env_id} (shipped: {shipped}); {hint}")


def build_check(
    planner: str, options: dict[str, Any], env_id: str, env_kwargs: dict[str, Any]
) -> Any:
    """Build the env and the policy once, so bad options fail fast with a usage error
    (before any output is written); return the env (the caller closes it)."""
    import gymnasium as gym

    from vo_gym.evaluation.runner import PlannerFactory

    try:
        env = gym.make(env_id, **env_kwargs)
    except (TypeError, ValueError, FileNotFoundError) as exc:
        raise UsageError(f"bad --env-option for {env_id}: {exc}") from None
    try:
        check_model(planner, options, env_id)
        PlannerFactory(planner, options)(env)
    except (TypeError, ValueError, FileNotFoundError) as exc:
        env.close()
        raise UsageError(f"bad --option for planner {planner!r} on {env_id}: {exc}") from None
    except UsageError:
        env.close()
        raise
    return env


def crowdnav_check(
    names: list[Any],
    n_people: int,
    people: str,
    robot_visible: bool,
    scenes: list[str] | None = None,
    robot_model: str = "holonomic",
) -> None:
    """Build and reset each crowdnav scene (:func:`vo_gym.experiments.crowdnav.crowdnav_env`'s
    arguments; default both) and build each planner (a name, or a variant with its
    options) on it once, so bad settings fail fast."""
    from vo_gym.experiments import crowdnav

    for scene in crowdnav.SCENES if scenes is None else scenes:
        if scene not in crowdnav.SCENES:
            raise UsageError(f"--scenes: unknown scene {scene!r}; one of {list(crowdnav.SCENES)}")
        try:
            env = crowdnav.crowdnav_env(scene, n_people, people, robot_visible, robot_model)
            env.reset(options={"case": 0})
        except (TypeError, ValueError) as exc:
            raise UsageError(
                f"bad crowdnav setting (--people {n_people}) for {scene}: {exc}"
            ) from None
        try:
            for entry in names:
                variant = crowdnav._variant(entry)
                options = dict(variant.options)
                check_model(variant.planner, options, "vo_gym/Crowd-v1",
                            hint="crowdnav runs shipped models only")  # fmt: skip
                try:
                    variant.make(env)
                except (TypeError, ValueError, FileNotFoundError) as exc:
                    raise UsageError(
                        f"planner {variant.label!r} on crowdnav's {scene}: {exc}"
                    ) from None
        finally:
            env.close()
