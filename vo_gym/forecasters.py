"""Forecasts of tracked obstacles (:class:`Forecast`), and their means other than the
Kalman filter's: constant velocity and crowd-model rollouts.

:class:`~vo_gym.prediction.ObstacleTracker` forecasts each track's mean with the model
its config names (``TrackerConfig.forecast``); the covariance, and so the radius
inflation, is always the constant-acceleration Kalman filter's (a schedule by track age,
:mod:`vo_gym.kalman`). This module holds the means other than the Kalman filter's own:

- :func:`constant_velocity`: p + t·v from each track's filtered position and velocity;
- :func:`orca_rollout`: the tracked people as ORCA agents (the reference RVO2 through
  ``pyrvo``, the ``[crowd]`` extra) among themselves, each pursuing a preferred velocity;
- :func:`social_force_rollout`: the same people as social-force agents (Helbing, Farkas &
  Vicsek, Nature 407, 2000, with its published parameters, :class:`SocialForceParams`).

In both rollouts the robot may enter as an agent that the people avoid but that does not
yield to them: it moves along its own plan (:class:`RobotPlan`). That is the way SICNav
(Samavi et al., 2023) puts ORCA people into its MPC.

A person's preferred velocity is never its true goal: the planner knows only what it has
observed. :class:`PreferenceEstimator` estimates it online from each track's filtered
states (:data:`PREFERENCES`):

- ``"current"``: the filtered velocity now;
- ``"smoothed"``: the direction of an exponential moving average of the filtered velocity
  (time constant ``preference_time`` [s]), at the track's preferred speed;
- ``"heading"``: the direction from where the track was first seen to where it is now (a
  goal extrapolated straight along the track), at the track's preferred speed.

A track's preferred speed is the largest speed its smoothed velocity has reached (people in
CrowdNav's scenes walk at their preferred speed when unhindered and slow down to avoid).
The smoothed velocity starts from the first filtered velocity of at least
:data:`MOVING_SPEED`, so a person who starts from rest is not taken for a slow walker
while the average catches up.

Units: metres, seconds, kilograms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vo_gym.rvo import RVOParams
from vo_gym.validation import check_finite_array, check_real

__all__ = [
    "FORECASTS",
    "PREFERENCES",
    "Forecast",
    "PreferenceEstimator",
    "RobotPlan",
    "SocialForceParams",
    "constant_velocity",
    "orca_rollout",
    "social_force_rollout",
]

FORECASTS = ("ca", "cv", "orca", "social-force")
"""The mean forecasts a tracker can make: constant acceleration (the Kalman filter's own),
constant velocity, an ORCA rollout and a social-force rollout."""

PREFERENCES = ("current", "smoothed", "heading")
"""How a crowd rollout estimates each person's preferred velocity (module docstring)."""

MOVING_SPEED = 0.1
"""[m/s] A track whose filtered speed reaches this has started to walk."""

_KNOT_TOL = 1e-9  # [-] of a plan step: an instant this close to a knot is on it
_MIN_TRAVEL = 1e-6  # [m] a track that has moved less has no heading yet
_MIN_SPEED = 1e-9  # [m/s] slower counts as standing still


@dataclass(frozen=True)
class Forecast:
    """Predicted obstacle states over a horizon; H tracks, N steps (index 0 = now).

    Attributes:
        ids: (H,) obstacle identities, in the slot order of the last update.
        radii: (H,) last measured radii [m].
        positions: (H, N+1, 2) predicted positions [m]; index k is k*dt ahead.
        velocities: (H, N+1, 2) predicted velocities [m/s].
        position_cov: (H, N+1, 2, 2) position covariance [m^2].
        sigma: (H, N+1) sqrt of the largest eigenvalue of ``position_cov`` [m]: the
            position std along the most uncertain direction.
        inflated_radii: (H, N+1) radii + min(inflation_k * sqrt(calibration) * sigma,
            max_inflation) [m].
        dt: step length [s].
        calibration: (H, N+1) the calibration ratio alpha [-] applied at each step (see
            the module docstring); ones when the tracker is not adaptive (and when not
            given).
    """

    ids: np.ndarray
    radii: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    position_cov: np.ndarray
    sigma: np.ndarray
    inflated_radii: np.ndarray
    dt: float
    calibration: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.calibration is None:
            object.__setattr__(self, "calibration", np.ones(self.sigma.shape))

    @property
    def n_steps(self) -> int:
        """N, the number of steps ahead (the arrays hold N+1 instants)."""
        return self.positions.shape[1] - 1


@dataclass(frozen=True)
class SocialForceParams:
    """Social-force rollout settings (Helbing, Farkas & Vicsek 2000), validated.

    Attributes:
        mass: [kg]. tau: relaxation time toward the preferred velocity [s].
        a: interaction strength [N]. b: interaction range [m].
        k: body stiffness [kg/s^2]. kappa: sliding friction [kg/(m s)].
        speed_cap: top speed over the preferred speed [-].
        h: longest integration substep [s] (semi-implicit Euler).
    """

    mass: float = 80.0
    tau: float = 0.5
    a: float = 2000.0
    b: float = 0.08
    k: float = 1.2e5
    kappa: float = 2.4e5
    speed_cap: float = 1.3
    h: float = 0.05

    def __post_init__(self) -> None:
        for name in ("mass", "tau", "b"):
            check_real(f"SocialForceParams.{name}", getattr(self, name), 0.0, low_open=True)
        for name in ("a", "k", "kappa"):
            check_real(f"SocialForceParams.{name}", getattr(self, name), 0.0)
        check_real("SocialForceParams.speed_cap", self.speed_cap, 1.0)
        check_real("SocialForceParams.h", self.h, 0.0, 1.0, low_open=True)


@dataclass(frozen=True)
class RobotPlan:
    """The robot as a rollout agent: it moves along its plan and does not yield.

    Attributes:
        position: (2,) where the robot is now [m].
        velocities: (M, 2) its planned velocities for the next M steps of ``dt`` [m/s]
            (M >= 1); beyond them it keeps the last one.
        radius: its radius [m].
        dt: the plan's step [s].
    """

    position: np.ndarray
    velocities: np.ndarray
    radius: float
    dt: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", check_finite_array("position", self.position, (2,)))
        velocities = check_finite_array("velocities", self.velocities, (None, 2))
        if len(velocities) == 0:
            raise ValueError("RobotPlan.velocities must hold at least one velocity")
        object.__setattr__(self, "velocities", velocities)
        object.__setattr__(self, "radius", check_real("RobotPlan.radius", self.radius, 0.0))
        dt = check_real("RobotPlan.dt", self.dt, 0.0, math.inf, low_open=True)
        object.__setattr__(self, "dt", dt)

    @classmethod
    def from_last_plan(
        cls,
        position: np.ndarray,
        velocity: np.ndarray,
        plan: np.ndarray | None,
        radius: float,
        dt: float,
    ) -> RobotPlan:
        """The rest of a receding-horizon plan: ``plan`` (N, 2) [m/s] was made one step
        ago and its first velocity has been executed, so the robot at ``position`` [m]
        follows ``plan[1:]``; without a plan (or with one of a single step) it keeps its
        measured ``velocity`` [m/s]."""
        if plan is None or len(plan) < 2:
            rest = np.asarray(velocity, dtype=np.float64).reshape(1, 2)
        else:
            rest = np.asarray(plan, dtype=np.float64)[1:]
        return cls(np.asarray(position, dtype=np.float64), rest, radius, dt)

    def states(self, n_steps: int, step: float) -> tuple[np.ndarray, np.ndarray]:
        """The robot's positions (N+1, 2) [m] and velocities (N+1, 2) [m/s] at k*``step``
        [s] ahead, k = 0..N: the plan's velocity at each instant (held piecewise constant
        over its own steps), integrated exactly."""
        t = step * np.arange(n_steps + 1)
        m = len(self.velocities)
        # the plan's step j covers [j dt, (j+1) dt); positions are its integral
        knots = self.dt * np.arange(m + 1)
        travelled = np.zeros((m + 1, 2))
        np.cumsum(self.velocities * self.dt, axis=0, out=travelled[1:])
        # an instant on a knot (within rounding) takes the velocity of the step it starts
        index = np.minimum(np.floor(t / self.dt + _KNOT_TOL).astype(np.int64), m - 1)
        positions = (
            self.position
            + travelled[index]
            + (t - knots[index])[:, None] * (self.velocities[index])
        )
        return positions, self.velocities[index].copy()


def constant_velocity(
    positions: np.ndarray, velocities: np.ndarray, n_steps: int, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity means p + (k*step)·v for k = 0..N: positions (H, N+1, 2) [m] and
    velocities (H, N+1, 2) [m/s] from positions (H, 2) [m] and velocities (H, 2) [m/s]."""
    t = step * np.arange(n_steps + 1)
    ahead = positions[:, None, :] + t[None, :, None] * velocities[:, None, :]
    return ahead, np.repeat(velocities[:, None, :], n_steps + 1, axis=1)


class PreferenceEstimator:
    """Each track's preferred velocity, estimated online from its filtered states.

    The per-track arrays are kept in the tracker's slot order; :meth:`select` re-stacks
    them as the tracker re-stacks its tracks.

    Args:
        mode: one of :data:`PREFERENCES`.
        dt: time between two updates [s].
        preference_time: time constant of the smoothed velocity [s].
    """

    def __init__(self, mode: str, dt: float, preference_time: float) -> None:
        self.mode = mode
        self._weight = -math.expm1(-dt / preference_time)  # the EMA's step weight
        self._smoothed = np.zeros((0, 2))  # EMA of the filtered velocity [m/s]
        self._speed = np.zeros(0)  # largest smoothed speed seen [m/s]
        self._moving = np.zeros(0, dtype=bool)  # has walked (the EMA has started)
        self._start = np.zeros((0, 2))  # first filtered position [m]
        self._current = np.zeros((0, 2))  # filtered velocity now [m/s]
        self._position = np.zeros((0, 2))  # filtered position now [m]
        self._fresh = np.zeros(0, dtype=bool)  # rows that start with the next update

    def select(self, old: np.ndarray) -> None:
        """Re-stack: row i from old row ``old[i]``; a fresh row where ``old[i]`` < 0 (filled
        in by the next :meth:`update`)."""
        src = np.where(old < 0, 0, old)
        if len(self._speed):
            self._smoothed, self._speed = self._smoothed[src], self._speed[src]
            self._start, self._moving = self._start[src], self._moving[src]
        else:
            self._smoothed, self._speed = np.zeros((len(old), 2)), np.zeros(len(old))
            self._start = np.zeros((len(old), 2))
            self._moving = np.zeros(len(old), dtype=bool)
        self._fresh = old < 0

    def update(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        """Feed the tracks' filtered positions (H, 2) [m] and velocities (H, 2) [m/s] after
        an update (rows in slot order)."""
        fresh = self._fresh
        w = self._weight
        smoothed = (1.0 - w) * self._smoothed + w * velocities
        moving = np.hypot(*velocities.T) >= MOVING_SPEED
        restart = fresh | (moving & ~self._moving)  # a new track, or its first steps
        smoothed[restart] = velocities[restart]
        start = self._start.copy()
        start[fresh] = positions[fresh]
        speed = np.maximum(np.where(fresh, 0.0, self._speed), np.hypot(*smoothed.T))
        self._smoothed, self._start, self._speed = smoothed, start, speed
        self._moving = np.where(fresh, moving, self._moving | moving)
        self._current, self._position = velocities.copy(), positions.copy()
        self._fresh = np.zeros(len(positions), dtype=bool)

    @property
    def speeds(self) -> np.ndarray:
        """(H,) each track's preferred speed: the largest smoothed speed seen [m/s]."""
        return self._speed.copy()

    def preferred(self) -> np.ndarray:
        """(H, 2) each track's preferred velocity [m/s] (:data:`PREFERENCES`)."""
        if self.mode == "current":
            return self._current.copy()
        if self.mode == "smoothed":
            direction = self._smoothed
        else:
            travel = self._position - self._start
            moved = np.hypot(*travel.T) > _MIN_TRAVEL
            direction = np.where(moved[:, None], travel, self._smoothed)
        norm = np.hypot(*direction.T)
        unit = np.divide(
            direction, norm[:, None], out=np.zeros_like(direction), where=norm[:, None] > 0
        )
        return unit * self._speed[:, None]


def _goal_preferred(positions: np.ndarray, goals: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """Toward ``goals`` (H, 2) [m] from ``positions`` (H, 2) [m], as CrowdNav's people
    want: goal − position, shortened to ``speeds`` (H,) [m/s] when longer."""
    delta = goals - positions
    norm = np.hypot(*delta.T)
    scale = np.minimum(1.0, np.divide(speeds, norm, out=np.ones_like(norm), where=norm > 0))
    return delta * scale[:, None]


def orca_rollout(
    positions: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    preferred: np.ndarray,
    speeds: np.ndarray,
    n_steps: int,
    step: float,
    robot: RobotPlan | None = None,
    params: RVOParams | None = None,
    goals: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The people as ORCA agents (RVO2) among themselves, ``n_steps`` steps of ``step`` [s].

    Args:
        positions, velocities: (H, 2) now [m, m/s].
        radii: (H,) [m] (RVO2 adds ``params.radius_margin``).
        preferred: (H, 2) each person's preferred velocity [m/s], held over the rollout.
        speeds: (H,) each person's top speed [m/s]; at least its current speed is allowed.
        n_steps, step: how many steps of which length [s].
        robot: the robot as an agent the people avoid (it follows its plan), or None.
        params: RVO2 settings (default CrowdNav's, :class:`~vo_gym.rvo.RVOParams`).
        goals: (H, 2) [m], for analysis only: the people head for these (CrowdNav's
            rule, at most ``speeds``) instead of ``preferred``.

    Returns:
        positions (H, N+1, 2) [m] and velocities (H, N+1, 2) [m/s]; index k is k*step
        ahead, and the velocity at k is the one the person moved with over the last step.
    """
    import pyrvo  # the [crowd] extra

    params = RVOParams() if params is None else params
    h = len(positions)
    out_p = np.empty((h, n_steps + 1, 2))
    out_v = np.empty((h, n_steps + 1, 2))
    out_p[:, 0], out_v[:, 0] = positions, velocities
    if h == 0 or n_steps == 0:
        out_p[:, 1:], out_v[:, 1:] = positions[:, None], velocities[:, None]
        return out_p, out_v
    args = params.agent_args
    sim = pyrvo.RVOSimulator(step, *args, 0.3, 1.0)
    top = np.maximum(speeds, np.hypot(*velocities.T))
    for j in range(h):
        sim.add_agent(
            tuple(positions[j].tolist()), *args, float(radii[j]) + params.radius_margin,
            float(top[j]), tuple(velocities[j].tolist()),
        )  # fmt: skip
    robot_states = None
    if robot is not None:
        robot_states = robot.states(n_steps, step)
        sim.add_agent(
            tuple(robot.position.tolist()), *args, robot.radius + params.radius_margin,
            params.other_max_speed, tuple(robot_states[1][0].tolist()),
        )  # fmt: skip
    pos = positions
    for k in range(n_steps):
        if k == 0 or goals is not None:  # fixed preferences are set once
            pref = (preferred if goals is None else _goal_preferred(pos, goals, speeds)).tolist()
            for j in range(h):
                sim.set_agent_pref_velocity(j, tuple(pref[j]))
        if robot_states is not None:  # placed on its plan, never moved by RVO2
            sim.set_agent_position(h, tuple(robot_states[0][k].tolist()))
            sim.set_agent_velocity(h, tuple(robot_states[1][k].tolist()))
        sim.do_step()
        out_v[:, k + 1] = [sim.get_agent_velocity(j).to_tuple() for j in range(h)]
        out_p[:, k + 1] = out_p[:, k] + step * out_v[:, k + 1]
        for j in range(h):  # RVO2 integrates in float; keep our own float64 positions
            sim.set_agent_position(j, tuple(out_p[j, k + 1].tolist()))
        pos = out_p[:, k + 1]
    return out_p, out_v


def _social_forces(
    pos: np.ndarray,
    vel: np.ndarray,
    radii: np.ndarray,
    desired: np.ndarray,
    o_pos: np.ndarray,
    o_vel: np.ndarray,
    o_rad: np.ndarray,
    p: SocialForceParams,
) -> np.ndarray:
    """Total force (H, 2) [N] on the people at ``pos``, ``vel`` (H, 2) with radii (H,):
    relaxation toward ``desired`` (H, 2) [m/s], and the pair forces of every agent at
    ``o_pos``, ``o_vel`` (M, 2) with radii ``o_rad`` (M,): the people themselves first
    (rows 0..H-1, no force on oneself), then any agents that push but are not pushed."""
    force = p.mass * (desired - vel) / p.tau
    dx = pos[:, None, 0] - o_pos[None, :, 0]  # (H, M), from j to i
    dy = pos[:, None, 1] - o_pos[None, :, 1]
    d = np.hypot(dx, dy)
    h = len(pos)
    idx = np.arange(h)
    d[idx, idx] = np.inf  # oneself: exp(-inf) = 0, no push, no contact
    d_safe = np.where(d == 0.0, 1.0, d)
    nx, ny = dx / d_safe, dy / d_safe
    overlap = radii[:, None] + o_rad[None, :] - d  # r_ij - d_ij [m]
    push = p.a * np.exp(overlap / p.b)
    fx, fy = (push * nx).sum(axis=1), (push * ny).sum(axis=1)
    touching = np.maximum(overlap, 0.0)
    if touching.any():  # bodies in contact: the body force and the sliding friction
        # tangent t = (-ny, nx); friction kappa (r - d) (dv_ji . t) t
        body = p.k * touching
        slide = p.kappa * touching * ((o_vel[None, :, 0] - vel[:, None, 0]) * -ny
                                      + (o_vel[None, :, 1] - vel[:, None, 1]) * nx)  # fmt: skip
        fx = fx + (body * nx - slide * ny).sum(axis=1)
        fy = fy + (body * ny + slide * nx).sum(axis=1)
    return force + np.stack((fx, fy), axis=1)


def social_force_rollout(
    positions: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    preferred: np.ndarray,
    speeds: np.ndarray,
    n_steps: int,
    step: float,
    robot: RobotPlan | None = None,
    params: SocialForceParams | None = None,
    goals: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The people as social-force agents among themselves, ``n_steps`` steps of ``step``.

    Arguments and result as :func:`orca_rollout`; each person relaxes toward its
    preferred velocity, is pushed by the others (and by the robot on its plan, which is
    not pushed back), and is held below ``params.speed_cap`` times its speed (at least its
    current speed). Semi-implicit Euler in substeps of at most ``params.h``; the velocity
    at instant k is the mean velocity of the last step.
    """
    p = SocialForceParams() if params is None else params
    h = len(positions)
    out_p = np.empty((h, n_steps + 1, 2))
    out_v = np.empty((h, n_steps + 1, 2))
    out_p[:, 0], out_v[:, 0] = positions, velocities
    if h == 0 or n_steps == 0:
        out_p[:, 1:], out_v[:, 1:] = positions[:, None], velocities[:, None]
        return out_p, out_v
    subs = max(1, math.ceil(step / p.h - 1e-9))
    sub = step / subs
    cap = np.maximum(p.speed_cap * speeds, np.hypot(*velocities.T))[:, None]
    robot_states = robot.states(n_steps * subs, sub) if robot is not None else None
    # every agent that pushes: the people (rows 0..h-1, moved in place), then the robot
    m = h + (robot is not None)
    o_pos, o_vel = np.empty((m, 2)), np.empty((m, 2))
    o_pos[:h], o_vel[:h] = positions, velocities
    o_rad = radii if robot is None else np.append(radii, robot.radius)
    pos, vel = o_pos[:h], o_vel[:h]  # views
    for k in range(n_steps):
        start = pos.copy()
        for s in range(subs):
            desired = preferred if goals is None else _goal_preferred(pos, goals, speeds)
            if robot_states is not None:
                o_pos[h], o_vel[h] = robot_states[0][k * subs + s], robot_states[1][k * subs + s]
            force = _social_forces(pos, vel, radii, desired, o_pos, o_vel, o_rad, p)
            vel += force * (sub / p.mass)
            speed = np.hypot(vel[:, 0], vel[:, 1])[:, None]
            np.copyto(vel, vel * (cap / np.maximum(speed, _MIN_SPEED)), where=speed > cap)
            pos += vel * sub
        out_p[:, k + 1] = pos
        out_v[:, k + 1] = (pos - start) / step
    return out_p, out_v


def rollout(
    forecast: str,
    positions: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    preferred: np.ndarray,
    speeds: np.ndarray,
    n_steps: int,
    step: float,
    robot: RobotPlan | None = None,
    **kwargs: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`orca_rollout` (``forecast="orca"``) or :func:`social_force_rollout`
    (``"social-force"``) with these arguments."""
    run = orca_rollout if forecast == "orca" else social_force_rollout
    return run(positions, velocities, radii, preferred, speeds, n_steps, step, robot, **kwargs)
