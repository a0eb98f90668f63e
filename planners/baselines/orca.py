"""``"orca"``: CrowdNav's ORCA robot, through the reference RVO2 (``pyrvo``).

Each step runs a one-step RVO2 simulation holding the robot (radius R + 0.01 +
safety space, top speed v_max, preferred velocity toward the goal shortened to
1 m/s when longer) and every observed obstacle at its measured position and velocity
(radius r + 0.01 + safety space, preferred velocity zero), with CrowdNav's
parameters: neighbour distance 10 m, 10 neighbours, time horizons 5 s. The robot's
new velocity is the command. Obstacles are assumed to share the avoidance (ORCA's
reciprocity), which invisible people break.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planners.base import Planner
from vo_gym.interface import ControlSpec, Observation
from vo_gym.rvo import RVOParams, import_pyrvo
from vo_gym.validation import check_real

__all__ = ["ORCAPlanner"]


class ORCAPlanner(Planner):
    """CrowdNav's ORCA policy as a vo-gym planner.

    Args:
        spec: the env's control spec.
        safety_space: added to every radius [m] (CrowdNav's test uses 0).
        neighbor_dist: [m]. max_neighbors: count. time_horizon, time_horizon_obst: [s].
        radius_margin: added to every radius [m] (CrowdNav: 0.01).
        other_max_speed: the speed limit of the other agents [m/s] (CrowdNav: 1).
        pref_speed_cap: the preferred velocity is shortened to this [m/s] (CrowdNav: 1).
    """

    name = "orca"

    def __init__(
        self,
        spec: ControlSpec,
        safety_space: float = 0.0,
        neighbor_dist: float = 10.0,
        max_neighbors: int = 10,
        time_horizon: float = 5.0,
        time_horizon_obst: float = 5.0,
        radius_margin: float = 0.01,
        other_max_speed: float = 1.0,
        pref_speed_cap: float = 1.0,
    ) -> None:
        super().__init__(spec)
        self._rvo = import_pyrvo("the orca planner")
        self.safety_space = check_real("safety_space", safety_space, 0.0)
        self.rvo = RVOParams(
            neighbor_dist, max_neighbors, time_horizon, time_horizon_obst, radius_margin,
            other_max_speed,
        )  # fmt: skip
        self.pref_speed_cap = check_real("pref_speed_cap", pref_speed_cap, 0.0)
        self._sim: Any = None
        self._radii: tuple[float, ...] = ()

    def _reset(self, seed: int | None) -> None:
        self._sim = None

    def _simulation(self, radii: np.ndarray) -> Any:
        """The RVO2 simulation for these obstacle radii (rebuilt when they change)."""
        key = tuple(radii.tolist())
        if self._sim is None or key != self._radii:
            pad = self.rvo.radius_margin + self.safety_space
            args = self.rvo.agent_args
            sim = self._rvo.RVOSimulator(self.spec.dt, *args, 0.3, 1.0)
            sim.add_agent((0.0, 0.0), *args, self.spec.radius + pad, self.spec.max_speed)
            for r in key:
                sim.add_agent((0.0, 0.0), *args, r + pad, self.rvo.other_max_speed)
            self._sim, self._radii = sim, key
        return self._sim

    def _plan(self, obs: Observation) -> np.ndarray:
        t0 = time.perf_counter()
        sim = self._simulation(obs.obstacle_radii)
        sim.set_agent_position(0, obs.position.tolist())
        sim.set_agent_velocity(0, obs.velocity.tolist())
        for i, (p, v) in enumerate(
            zip(obs.obstacle_positions.tolist(), obs.obstacle_velocities.tolist(), strict=True)
        ):
            sim.set_agent_position(i + 1, p)
            sim.set_agent_velocity(i + 1, v)
            sim.set_agent_pref_velocity(i + 1, (0.0, 0.0))
        to_goal = obs.goal - obs.position
        dist = float(np.linalg.norm(to_goal))
        pref = to_goal / dist * self.pref_speed_cap if dist > self.pref_speed_cap else to_goal
        sim.set_agent_pref_velocity(0, pref.tolist())
        sim.do_step()
        velocity = np.array(sim.get_agent_velocity(0).to_tuple())
        self.debug.ideal_velocity = pref
        self.debug.solve_time = time.perf_counter() - t0
        return velocity

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_rvo"] = None
        state["_sim"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._rvo = import_pyrvo("the orca planner")
