"""CrowdNav's RVO2 (ORCA) settings, shared by the ORCA people and the ORCA robot.

The numbers are CrowdNav's (``crowd_sim/envs/policy/orca.py``); RVO2 itself comes from
the ``pyrvo`` package (the ``[crowd]`` extra), imported by its users.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from vo_gym.validation import check_int, check_real

__all__ = ["RVOParams", "import_pyrvo"]

PYRVO_HINT = "pip install 'vo-gym[crowd]'"
"""How to get ``pyrvo``: the ``[crowd]`` extra."""


def import_pyrvo(who: str) -> Any:
    """The ``pyrvo`` module (the reference RVO2), for ``who`` (named in the message).

    Raises:
        ModuleNotFoundError: pyrvo is not installed; the message says how to install it.
    """
    try:
        return importlib.import_module("pyrvo")
    except ImportError as exc:
        raise ModuleNotFoundError(
            f"{who} needs pyrvo (the reference RVO2): {PYRVO_HINT}", name="pyrvo"
        ) from exc


@dataclass(frozen=True)
class RVOParams:
    """Settings of an RVO2 simulation, validated at construction.

    Attributes:
        neighbor_dist: how far an agent looks for neighbours [m].
        max_neighbors: how many neighbours it takes into account [-].
        time_horizon: ORCA's time horizon against other agents [s].
        time_horizon_obst: ORCA's time horizon against static obstacles [s].
        radius_margin: added to every agent's radius [m].
        other_max_speed: the speed limit of the agents an agent does not decide for [m/s]
            (it does not change the deciding agent's own velocity).
    """

    neighbor_dist: float = 10.0
    max_neighbors: int = 10
    time_horizon: float = 5.0
    time_horizon_obst: float = 5.0
    radius_margin: float = 0.01
    other_max_speed: float = 1.0

    def __post_init__(self) -> None:
        checked = {
            "neighbor_dist": check_real("neighbor_dist", self.neighbor_dist, 0.0),
            "max_neighbors": check_int("max_neighbors", self.max_neighbors, 0),
            "time_horizon": check_real("time_horizon", self.time_horizon, 0.0, low_open=True),
            "time_horizon_obst": check_real(
                "time_horizon_obst", self.time_horizon_obst, 0.0, low_open=True
            ),
            "radius_margin": check_real("radius_margin", self.radius_margin, 0.0),
            "other_max_speed": check_real("other_max_speed", self.other_max_speed, 0.0),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @property
    def agent_args(self) -> tuple[float, int, float, float]:
        """(neighbor_dist, max_neighbors, time_horizon, time_horizon_obst), the order
        RVO2's simulator and agent constructors take them in."""
        return (self.neighbor_dist, self.max_neighbors, self.time_horizon, self.time_horizon_obst)
