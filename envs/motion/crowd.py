"""People who react: ORCA people (the reference RVO2 through ``pyrvo``) and social-force
people (Helbing), both walking from a start to a goal and stopping there.

Both are :class:`~envs.motion.MotionModel` s with one addition: before each ``step`` the
env tells them where the robot is (:meth:`CrowdMotion.see_robot`). People who see the
robot treat it as one more agent; people who do not (CrowdNav's "invisible robot")
ignore it. All people decide from the same state, then all move: p ← p + v·dt.
People get no new goals: at the goal their preferred velocity is zero, and others may
push them off it.

:class:`OrcaCrowd` follows CrowdNav's humans rule for rule: each person is decided by
a one-step RVO2 simulation holding itself and the others at their observed position
and velocity (neighbour distance 10 m, 10 neighbours, time horizons 5 s, agent
radius = radius + 0.01 m, preferred velocity toward the goal, shortened to 1 m/s when
longer, and zero for the others). RVO2 computes an agent's new velocity from its own
preferred velocity and maximum speed and from the others' positions, velocities and
radii only, never from the others' preferred velocities or speed limits, so one shared
simulation holding everyone with their own preferred velocity gives each person the
same velocity as its own simulation. That shared simulation is the default (it is 15×
faster at 20 people); ``one_sim_per_person=True`` runs CrowdNav's literal scheme, and
the tests check that both agree bit for bit.

:class:`SocialForceCrowd` is the social force model of Helbing, Farkas & Vicsek,
"Simulating dynamical features of escape panic", Nature 407 (2000), with its published
parameters, vectorized over pairs of people.

Units: metres, seconds, kilograms.
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

from envs.motion.base import MotionModel, _check_dt, _per_obstacle, _points, _readonly
from vo_gym.rvo import RVOParams, import_pyrvo
from vo_gym.validation import check_real

_ORCA_PEOPLE = "Crowd's ORCA people (people='orca', the default; 'social_force' needs none)"
"""Who needs pyrvo, in its install hint."""

__all__ = ["CrowdMotion", "OrcaCrowd", "SocialForceCrowd", "preferred_velocities"]


def preferred_velocities(positions: np.ndarray, goals: np.ndarray, cap: float = 1.0) -> np.ndarray:
    """CrowdNav's preferred velocity: goal − position, shortened to ``cap`` [m/s] when longer.

    Args:
        positions, goals: (n, 2) [m].
        cap: the longest preferred velocity [m/s] (CrowdNav: 1, whatever v_pref).

    Returns:
        (n, 2) [m/s].
    """
    delta = goals - positions
    norm = np.hypot(delta[:, 0], delta[:, 1])
    long = norm > cap
    out = delta.copy()
    out[long] = delta[long] / norm[long, None] * cap
    return out


class CrowdMotion(MotionModel):
    """People walking from ``starts`` to ``goals``, who may see the robot.

    Args:
        starts, goals: (n, 2) [m].
        radii: (n,) or scalar body radius [m].
        v_pref: (n,) or scalar preferred (top) speed [m/s].
        robot_visible: the people react to the robot.
    """

    def __init__(
        self,
        starts: Any,
        goals: Any,
        radii: Any = 0.3,
        v_pref: Any = 1.0,
        *,
        robot_visible: bool = False,
    ) -> None:
        self._starts = _points("starts", starts)
        n = self._starts.shape[0]
        self._goals = _points("goals", goals, n)
        self.radii = _per_obstacle("radii", radii, n, 0.0, 100.0, low_open=True)
        self.v_pref = _per_obstacle("v_pref", v_pref, n, 0.0, 100.0, low_open=True)
        self.robot_visible = bool(robot_visible)
        self._robot = (0.0, 0.0, 0.0, 0.0, 0.3)  # x, y [m], vx, vy [m/s], radius [m]
        self.reset()

    @property
    def goals(self) -> np.ndarray:
        """(n, 2) goals [m], read-only."""
        return self._goals

    @property
    def max_speed(self) -> float:
        """Largest preferred speed [m/s] (what a person walks at when unhindered)."""
        return float(self.v_pref.max())

    def see_robot(
        self, position: tuple[float, float], velocity: tuple[float, float], radius: float
    ) -> None:
        """The robot's observable state for the next step: position [m], velocity [m/s],
        radius [m]. Ignored by people who do not see the robot."""
        self._robot = (
            float(position[0]),
            float(position[1]),
            float(velocity[0]),
            float(velocity[1]),
            float(radius),
        )

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Back to the starts, at rest; ``rng`` is unused (the people are deterministic)."""
        self._reset_clock()
        self._pos = self._starts
        self._vel = _readonly(np.zeros_like(self._starts))
        self._reset_model()

    def step(self, dt: float) -> None:
        """Everyone decides from the current state, then everyone moves by ``dt`` [s]."""
        dt = _check_dt(dt)
        vel = self._decide(dt)
        self._pos = _readonly(self._pos + vel * dt)
        self._vel = _readonly(vel)
        self._advance_clock(dt)

    def _reset_model(self) -> None:
        """Subclass hook: forget per-episode state."""

    @abc.abstractmethod
    def _decide(self, dt: float) -> np.ndarray:
        """The new velocities (n, 2) [m/s] from the current state."""


class OrcaCrowd(CrowdMotion):
    """ORCA people, as CrowdNav's humans (see the module docstring).

    Args:
        starts, goals, radii, v_pref, robot_visible: as :class:`CrowdMotion`.
        one_sim_per_person: run one RVO2 simulation per person per step (CrowdNav's
            literal scheme) instead of one shared simulation (the same velocities, faster).
        neighbor_dist: RVO2 neighbour distance [m]. max_neighbors: RVO2 neighbour count.
        time_horizon, time_horizon_obst: RVO2 time horizons [s].
        radius_margin: added to every radius in the RVO2 simulation [m].
        other_max_speed: the speed limit given to the other agents of a person's own
            simulation [m/s] (CrowdNav: 1; it does not change the person's velocity).
    """

    def __init__(
        self,
        starts: Any,
        goals: Any,
        radii: Any = 0.3,
        v_pref: Any = 1.0,
        *,
        robot_visible: bool = False,
        one_sim_per_person: bool = False,
        neighbor_dist: float = 10.0,
        max_neighbors: int = 10,
        time_horizon: float = 5.0,
        time_horizon_obst: float = 5.0,
        radius_margin: float = 0.01,
        other_max_speed: float = 1.0,
    ) -> None:
        self._rvo = import_pyrvo(_ORCA_PEOPLE)
        self.one_sim_per_person = bool(one_sim_per_person)
        self.rvo = RVOParams(
            neighbor_dist, max_neighbors, time_horizon, time_horizon_obst, radius_margin,
            other_max_speed,
        )  # fmt: skip
        self._sims: list[Any] = []
        self._sim_dt = math.nan
        super().__init__(starts, goals, radii, v_pref, robot_visible=robot_visible)

    def _reset_model(self) -> None:
        self._sims = []
        self._sim_dt = math.nan

    def _build(self, dt: float) -> None:
        """The RVO2 simulations (agent radii and speed limits are fixed at creation)."""
        params = self.rvo.agent_args
        n = self.n
        radii = (self.radii + self.rvo.radius_margin).tolist()
        robot_radius = self._robot[4] + self.rvo.radius_margin
        sims = []
        owners = range(n) if self.one_sim_per_person else [None]
        for owner in owners:
            sim = self._rvo.RVOSimulator(dt, *params, 0.3, 1.0)
            for j in self._agent_order(owner):
                speed = (
                    float(self.v_pref[j])
                    if owner is None or j == owner
                    else self.rvo.other_max_speed
                )
                sim.add_agent((0.0, 0.0), *params, radii[j], speed, (0.0, 0.0))
            if self.robot_visible:
                sim.add_agent(
                    (0.0, 0.0), *params, robot_radius, self.rvo.other_max_speed, (0.0, 0.0)
                )
            sims.append(sim)
        self._sims = sims
        self._sim_dt = dt

    def _agent_order(self, owner: int | None) -> list[int]:
        """The people in a simulation: the owner first, then the others in order."""
        if owner is None:
            return list(range(self.n))
        return [owner] + [j for j in range(self.n) if j != owner]

    def _decide(self, dt: float) -> np.ndarray:
        if not self._sims or dt != self._sim_dt:
            self._build(dt)
        pos = self._pos.tolist()
        vel = self._vel.tolist()
        pref = preferred_velocities(self._pos, self._goals).tolist()
        rx, ry, rvx, rvy, _ = self._robot
        if self.one_sim_per_person:
            out = []
            for owner, sim in enumerate(self._sims):
                order = self._agent_order(owner)
                for a, j in enumerate(order):
                    sim.set_agent_position(a, pos[j])
                    sim.set_agent_velocity(a, vel[j])
                if self.robot_visible:
                    sim.set_agent_position(len(order), (rx, ry))
                    sim.set_agent_velocity(len(order), (rvx, rvy))
                sim.set_agent_pref_velocity(0, pref[owner])  # the others' stay (0, 0)
                sim.do_step()
                out.append(sim.get_agent_velocity(0).to_tuple())
            return np.array(out, dtype=np.float64).reshape(self.n, 2)
        sim = self._sims[0]
        for j in range(self.n):
            sim.set_agent_position(j, pos[j])
            sim.set_agent_velocity(j, vel[j])
            sim.set_agent_pref_velocity(j, pref[j])
        if self.robot_visible:
            sim.set_agent_position(self.n, (rx, ry))
            sim.set_agent_velocity(self.n, (rvx, rvy))
        sim.do_step()
        return np.array(
            [sim.get_agent_velocity(j).to_tuple() for j in range(self.n)], dtype=np.float64
        ).reshape(self.n, 2)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_rvo"] = None
        state["_sims"] = []  # rebuilt on the next step (RVO2 keeps no state between steps)
        state["_sim_dt"] = math.nan
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._rvo = import_pyrvo(_ORCA_PEOPLE)


class SocialForceCrowd(CrowdMotion):
    """Social-force people (Helbing, Farkas & Vicsek 2000), vectorized over pairs.

    Person i is driven by m (v0_i e_i − v_i) / τ toward its goal, pushed by every other
    person j (and the robot, if seen) with A exp((r_ij − d_ij) / B) along n_ij, and, on
    contact (d_ij < r_ij), by the body force k (r_ij − d_ij) n_ij and the sliding
    friction κ (r_ij − d_ij) Δv_ji·t_ij t_ij. Speeds are capped at ``speed_cap``·v0.
    Within ``slow_radius`` of the goal the desired speed falls linearly to zero, so
    people stop there. Integrated by semi-implicit Euler in substeps of at most ``h``.

    Args:
        starts, goals, radii, v_pref, robot_visible: as :class:`CrowdMotion`.
        mass: [kg] (80). tau: relaxation time [s] (0.5). a: interaction strength [N]
            (2000). b: interaction range [m] (0.08). k: body stiffness [kg/s²] (1.2e5).
        kappa: sliding friction [kg/(m·s)] (2.4e5). speed_cap: top speed over v0 (1.3).
        slow_radius: [m]. h: longest integration substep [s].
    """

    def __init__(
        self,
        starts: Any,
        goals: Any,
        radii: Any = 0.3,
        v_pref: Any = 1.0,
        *,
        robot_visible: bool = False,
        mass: float = 80.0,
        tau: float = 0.5,
        a: float = 2000.0,
        b: float = 0.08,
        k: float = 1.2e5,
        kappa: float = 2.4e5,
        speed_cap: float = 1.3,
        slow_radius: float = 0.5,
        h: float = 0.01,
    ) -> None:
        self.mass = check_real("mass", mass, 0.0, low_open=True)
        self.tau = check_real("tau", tau, 0.0, low_open=True)
        self.a = check_real("a", a, 0.0)
        self.b = check_real("b", b, 0.0, low_open=True)
        self.k = check_real("k", k, 0.0)
        self.kappa = check_real("kappa", kappa, 0.0)
        self.speed_cap = check_real("speed_cap", speed_cap, 1.0)
        self.slow_radius = check_real("slow_radius", slow_radius, 0.0, low_open=True)
        self.h = check_real("h", h, 0.0, 1.0, low_open=True)
        super().__init__(starts, goals, radii, v_pref, robot_visible=robot_visible)

    @property
    def max_speed(self) -> float:
        """The speed cap [m/s]."""
        return float(self.speed_cap * self.v_pref.max())

    def forces(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Total force on each person (n, 2) [N] at positions ``pos`` and velocities ``vel``."""
        to_goal = self._goals - pos
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        direction = np.divide(
            to_goal, dist[:, None], out=np.zeros_like(to_goal), where=dist[:, None] > 0
        )
        speed = self.v_pref * np.minimum(1.0, dist / self.slow_radius)
        force = self.mass * (speed[:, None] * direction - vel) / self.tau
        # others: the people, and the robot if it is seen
        o_pos, o_vel, o_rad = pos, vel, self.radii
        if self.robot_visible:
            rx, ry, rvx, rvy, rr = self._robot
            o_pos = np.vstack((pos, (rx, ry)))
            o_vel = np.vstack((vel, (rvx, rvy)))
            o_rad = np.append(self.radii, rr)
        diff = pos[:, None, :] - o_pos[None, :, :]  # (n, m, 2), from j to i
        d = np.hypot(diff[..., 0], diff[..., 1])
        n = pos.shape[0]
        self_pair = np.zeros(d.shape, dtype=bool)
        self_pair[np.arange(n), np.arange(n)] = True
        d_safe = np.where(self_pair | (d == 0.0), 1.0, d)
        normal = diff / d_safe[..., None]
        overlap = self.radii[:, None] + o_rad[None, :] - d  # r_ij − d_ij
        push = self.a * np.exp(overlap / self.b)
        touching = np.maximum(overlap, 0.0)
        push = push + self.k * touching
        tangent = np.stack((-normal[..., 1], normal[..., 0]), axis=-1)
        slide = ((o_vel[None, :, :] - vel[:, None, :]) * tangent).sum(-1)
        pair = push[..., None] * normal + (self.kappa * touching * slide)[..., None] * tangent
        pair[self_pair] = 0.0
        return force + pair.sum(axis=1)

    def _decide(self, dt: float) -> np.ndarray:
        steps = max(1, math.ceil(dt / self.h - 1e-9))
        h = dt / steps
        pos = np.array(self._pos)
        vel = np.array(self._vel)
        cap = (self.speed_cap * self.v_pref)[:, None]
        for _ in range(steps):
            vel = vel + self.forces(pos, vel) * (h / self.mass)
            speed = np.hypot(vel[:, 0], vel[:, 1])[:, None]
            vel = np.where(speed > cap, vel * (cap / np.maximum(speed, 1e-12)), vel)
            pos = pos + vel * h
        # the step moves by the mean velocity, so p + v·dt lands where the substeps did
        return (pos - self._pos) / dt
