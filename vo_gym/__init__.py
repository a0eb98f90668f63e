"""vo-gym: robot local planning among moving obstacles.

Importing this package registers the environment ids::

    import gymnasium as gym
    import vo_gym

    gym.register_envs(vo_gym)
    env = gym.make("vo_gym/SCurve-v1")

``gym.make("vo_gym:vo_gym/SCurve-v1")`` imports it on the way.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import gymnasium as gym

__version__ = "0.1.0"

_SIBLINGS = ("envs", "planners")  # import names this distribution installs beside vo_gym
_MARKER = '__distribution__ = "vo-gym"'


def check_sibling_packages() -> None:
    """Raise ImportError if ``envs`` or ``planners`` is not vo-gym's own package.

    Both import names also belong to unrelated projects on PyPI; installing one of
    them (``pip install envs``) overwrites ours. Each of our packages carries the
    line ``__distribution__ = "vo-gym"`` in its ``__init__.py``; this reads that
    file without importing the package.
    """
    for name in _SIBLINGS:
        spec = importlib.util.find_spec(name)
        origin = getattr(spec, "origin", None)
        if spec is None or origin is None or not Path(origin).is_file():
            raise ImportError(
                f"vo-gym's {name!r} package is missing (vo_gym found at "
                f"{Path(__file__).parent}); reinstall vo-gym: pip install --force-reinstall vo-gym"
            )
        with open(origin, encoding="utf-8", errors="replace") as fh:
            head = fh.read(4096)
        if _MARKER not in head:
            raise ImportError(
                f"the {name!r} package found at {origin} is not vo-gym's: another "
                f"distribution installs the same import name (PyPI's {name!r} is an unrelated "
                f"project). Uninstall it (pip uninstall {name}) and reinstall vo-gym."
            )


check_sibling_packages()

# id -> (entry point, max_episode_steps). Entry points are strings, so registering
# imports nothing heavy, and spawned vector-env workers re-import them on their own.
ENV_IDS: dict[str, tuple[str, int]] = {
    "vo_gym/SCurve-v1": ("envs.scenarios.scurve:SCurveEnv", 400),
    "vo_gym/Crossing-v1": ("envs.scenarios.crossing:CrossingEnv", 400),
    "vo_gym/HighwayRamp-v1": ("envs.scenarios.highway:HighwayRampEnv", 300),
    "vo_gym/HighwayPaper-v0": ("envs.scenarios.highway_paper:HighwayPaperEnv", 200),
    "vo_gym/Irregular-v1": ("envs.scenarios.irregular:IrregularEnv", 400),
    "vo_gym/Replay-v1": ("envs.scenarios.replay:ReplayEnv", 400),
    "vo_gym/Crowd-v1": ("envs.scenarios.crowd:CrowdEnv", 100),  # 25 s at dt 0.25 s
    "vo_gym/SharpTurn-v0": ("envs.scenarios.sharp_turn:SharpTurnEnv", 400),
}


# ids with a native vector env (envs.vector), and its vector entry point
VECTOR_ENTRY_POINTS: dict[str, str] = {
    "vo_gym/SCurve-v1": "envs.vector:SCurveVectorEnv",
    "vo_gym/Crossing-v1": "envs.vector:CrossingVectorEnv",
    "vo_gym/Irregular-v1": "envs.vector:IrregularVectorEnv",
    "vo_gym/HighwayRamp-v1": "envs.vector:HighwayRampVectorEnv",
    "vo_gym/Crowd-v1": "envs.vector:CrowdVectorEnv",
}
VECTOR_IDS: tuple[str, ...] = tuple(VECTOR_ENTRY_POINTS)


def _register() -> None:
    # No additional wrappers: gymnasium refuses vectorization_mode="vector_entry_point"
    # for a spec with any, so a truncated step's info names no outcome (truncated and not
    # terminated is the timeout; envs.wrappers.EpisodeOutcome names it for those who
    # want the key).
    for env_id, (entry_point, steps) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=steps,
                vector_entry_point=VECTOR_ENTRY_POINTS.get(env_id),
            )


_register()


__all__ = [
    "ENV_IDS",
    "VECTOR_ENTRY_POINTS",
    "VECTOR_IDS",
    "__version__",
    "check_sibling_packages",
    "evaluate",
]


def __getattr__(name: str) -> Any:
    # heavy parts load on first use
    if name == "evaluate":
        from vo_gym.evaluation.runner import evaluate

        return evaluate
    raise AttributeError(f"module 'vo_gym' has no attribute {name!r}")
