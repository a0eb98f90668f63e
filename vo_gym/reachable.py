"""The GBM's reachable velocities over one control step, under the env's WheelController.

A planner that outputs world-frame velocity commands (the env's ``velocity`` action
mode: yaw rate 0) drives both wheels toward the same (angle, speed) target. Starting from
the same state (as every episode does), the two wheels therefore stay identical, the yaw
rate is 0 and the body velocity is the wheels' common contact velocity s·(cos φ, sin φ),
φ = heading + steering angle [rad, world frame], s the signed wheel speed [m/s].

One control step of Δt [s] under :class:`vo_gym.gbm.WheelController` moves a wheel at
(δ₀, s₀) to exactly the states

    δ₁ = δ₀ + t,  |t| ≤ Δ = min(max_steer_rate·Δt, π/2)  [rad],
    s₁ ∈ [s₀ − max_wheel_accel·Δt, s₀ + max_wheel_accel·Δt] ∩ [−max_wheel_speed, max_wheel_speed],

and every such state is reached by commanding its own velocity (the turn is within the
steering limit, so the wheel ends aligned and the speed target is not scaled down). So
the velocities reachable at the end of the step are the *annular sector*

    R = { s·(cos φ, sin φ) : |φ − φ₀| ≤ Δ, s_lo ≤ s ≤ s_hi },

a sector of directions around the wheel axis φ₀ and, when s_lo < 0 < s_hi (a slow wheel,
which may reverse its drive), also its mirror image through the origin. Commanding any
point of R gives that point (it is the controller's fixed point), and no command leaves R
(:class:`TranslationReach`). The point-mass model replaces R by the disc
|v − v₀| ≤ max_accel·Δt: at speed R is much wider across the direction of travel (the
wheels steer at 3 rad/s), at rest much narrower (the wheels must steer first).

When the two wheels disagree (only after ``twist`` or ``wheels`` actions), the front
wheel's state stands for both: an approximation, stated here and in
:func:`observed_reach`.

:func:`realise` runs the controller along a sequence of velocity commands and returns the
velocities reached and the wheel state after each step: the horizon propagation of
VO-MPC's ``robot_model="gbm"``.

The holonomic robot (:attr:`ControlSpec.kinematics` ``"holonomic"``, e.g. Crowd's
``robot_model="holonomic"``) applies its command at once: from any velocity, one step
reaches exactly the speed disc |v| ≤ max_speed (:class:`HolonomicReach`).
:func:`one_step_reach` gives the set the spec states, for either robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vo_gym.gbm import GBMSpec, GBMState, WheelController, wrap_angle
from vo_gym.interface import ControlSpec, Observation
from vo_gym.validation import check_real

__all__ = [
    "ANGLE_MARGIN",
    "PLANNING_MODELS",
    "HolonomicReach",
    "TranslationReach",
    "observed_reach",
    "one_step_reach",
    "realise",
    "translation_reach",
]

PLANNING_MODELS: tuple[str, ...] = ("point", "gbm")
"""Robot models a planner may plan with: ``point`` (velocity changes by at most
max_accel·Δt per step, in any direction) or ``gbm`` (this module's reachable set)."""

ANGLE_MARGIN = 1e-6
"""[rad] The sector's half-angle stays this far below 90°: at exactly ±90° the controller
breaks a tie by the drive direction, so a command there may reverse the wheel instead.
A command inside the band is still reached, so R misses velocities at most
ANGLE_MARGIN·|v| [m/s] outside it (tests/test_reachable.py allows for that)."""

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class TranslationReach:
    """World-frame velocities reachable in one control step: the annular sector R.

    R = {s·(cos φ, sin φ) : |wrap(φ − direction)| ≤ half_angle, speed_lo ≤ s ≤ speed_hi}.

    Attributes:
        direction: φ₀, the wheel axis in the world frame (heading + steering angle) [rad].
        speed: s₀, the current signed wheel speed [m/s].
        half_angle: Δ, how far the wheels can steer in one step [rad], in [0, π/2).
        speed_lo: the lowest signed wheel speed at the end of the step [m/s].
        speed_hi: the highest signed wheel speed at the end of the step [m/s].
    """

    direction: float
    speed: float
    half_angle: float
    speed_lo: float
    speed_hi: float

    @property
    def axis(self) -> np.ndarray:
        """Unit vector (2,) along the wheel axis φ₀ [-]."""
        return np.array((math.cos(self.direction), math.sin(self.direction)))

    def current(self) -> np.ndarray:
        """The velocity the wheels realise now, s₀·(cos φ₀, sin φ₀) (2,) [m/s]."""
        return self.speed * self.axis

    def braking(self) -> np.ndarray:
        """The reachable velocity closest to zero (2,) [m/s], on the current axis."""
        s = min(max(0.0, self.speed_lo), self.speed_hi)
        return s * self.axis

    def closest(self, target: np.ndarray) -> np.ndarray:
        """The point of R closest to ``target`` (2,) [m/s].

        For a fixed angle φ the best speed is the projection clamped to [speed_lo,
        speed_hi]; over φ the distance is least either at an end of the angle interval
        or where the axis is parallel to ``target`` (φ = its angle, or that + π), so
        those (up to four) angles are compared.
        """
        x = np.asarray(target, dtype=np.float64).reshape(2)
        angles = [self.direction - self.half_angle, self.direction + self.half_angle]
        phi = math.atan2(x[1], x[0])
        for cand in (phi, phi + math.pi):
            if abs(wrap_angle(cand - self.direction)) <= self.half_angle:
                angles.append(cand)
        best, best_d = np.zeros(2), math.inf
        for ang in angles:
            u = np.array((math.cos(ang), math.sin(ang)))
            s = min(max(float(x @ u), self.speed_lo), self.speed_hi)
            d = math.hypot(x[0] - s * u[0], x[1] - s * u[1])
            if d < best_d:
                best, best_d = s * u, d
        return best

    def grid(self, speeds: int, angles: int) -> np.ndarray:
        """``speeds``·``angles`` points (M, 2) [m/s] of R on a polar grid: signed speeds
        evenly from speed_lo to speed_hi, angles evenly across [φ₀ − Δ, φ₀ + Δ] (ends
        included)."""
        if speeds < 1 or angles < 1:
            raise ValueError(f"speeds and angles must be >= 1, got {speeds}, {angles}")
        s = np.linspace(self.speed_lo, self.speed_hi, speeds) if speeds > 1 else [self.speed_hi]
        t = np.linspace(-self.half_angle, self.half_angle, angles) if angles > 1 else [0.0]
        phi = self.direction + np.asarray(t, dtype=np.float64)
        u = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        return (np.asarray(s, dtype=np.float64)[:, None, None] * u[None]).reshape(-1, 2)

    def candidates(self, ideal: np.ndarray, speeds: int, angles: int) -> np.ndarray:
        """VO's reachable velocities (3 + speeds·angles, 2) [m/s]: rows 0, 1, 2 the current,
        braking and closest-to-``ideal`` velocities, then :meth:`grid`."""
        head = np.stack([self.current(), self.braking(), self.closest(ideal)])
        return np.concatenate([head, self.grid(speeds, angles)], axis=0)

    def distance(self, velocity: np.ndarray) -> np.ndarray:
        """Distance of each of ``velocity`` (..., 2) [m/s] to R [m/s]; 0 inside."""
        v = np.asarray(velocity, dtype=np.float64)
        flat = v.reshape(-1, 2)
        out = np.array([math.dist(p, self.closest(p)) for p in flat])
        return out.reshape(v.shape[:-1])

    def contains(self, velocity: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Whether each of ``velocity`` (..., 2) [m/s] is within ``tol`` [m/s] of R."""
        return self.distance(velocity) <= tol


@dataclass(frozen=True)
class HolonomicReach:
    """World-frame velocities a holonomic robot reaches in one step: the speed disc.

    D = {v : |v| ≤ max_speed}, from any current velocity (the command is applied at once).
    The same methods as :class:`TranslationReach`, so VO samples either the same way.

    Attributes:
        max_speed: top speed, the disc's radius [m/s].
        velocity: the current velocity (2,) [m/s] (row 0 of :meth:`candidates`).
    """

    max_speed: float
    velocity: tuple[float, float] = (0.0, 0.0)

    def current(self) -> np.ndarray:
        """The current velocity, pulled onto the speed circle if beyond it (2,) [m/s]."""
        return self.closest(np.array(self.velocity, dtype=np.float64))

    def braking(self) -> np.ndarray:
        """The reachable velocity closest to zero: zero itself (2,) [m/s]."""
        return np.zeros(2)

    def closest(self, target: np.ndarray) -> np.ndarray:
        """The point of D closest to ``target`` (2,) [m/s]: itself, or its radial
        projection onto the speed circle."""
        x = np.array(target, dtype=np.float64).reshape(2)
        speed = math.hypot(x[0], x[1])
        if speed > self.max_speed:
            x *= self.max_speed / speed
        return x

    def grid(self, speeds: int, angles: int) -> np.ndarray:
        """``speeds``·``angles`` points (M, 2) [m/s] of D on a polar grid about the
        origin: ``speeds`` rings at radii k/speeds·max_speed (k = 1..speeds) of
        ``angles`` directions each, odd rings turned by half an angular step."""
        if speeds < 1 or angles < 1:
            raise ValueError(f"speeds and angles must be >= 1, got {speeds}, {angles}")
        radius = self.max_speed * np.arange(1, speeds + 1, dtype=np.float64) / speeds
        phase = 0.5 * (np.arange(speeds) % 2)
        theta = (np.arange(angles)[None, :] + phase[:, None]) * (_TWO_PI / angles)
        grid = radius[:, None, None] * np.stack([np.cos(theta), np.sin(theta)], axis=-1)
        return grid.reshape(-1, 2)

    def candidates(self, ideal: np.ndarray, speeds: int, angles: int) -> np.ndarray:
        """VO's reachable velocities (3 + speeds·angles, 2) [m/s]: rows 0, 1, 2 the current,
        braking and closest-to-``ideal`` velocities, then :meth:`grid`."""
        head = np.stack([self.current(), self.braking(), self.closest(ideal)])
        return np.concatenate([head, self.grid(speeds, angles)], axis=0)

    def distance(self, velocity: np.ndarray) -> np.ndarray:
        """Distance of each of ``velocity`` (..., 2) [m/s] to D [m/s]; 0 inside."""
        v = np.asarray(velocity, dtype=np.float64)
        return np.maximum(np.hypot(v[..., 0], v[..., 1]) - self.max_speed, 0.0)

    def contains(self, velocity: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Whether each of ``velocity`` (..., 2) [m/s] is within ``tol`` [m/s] of D."""
        return self.distance(velocity) <= tol


def translation_reach(
    spec: GBMSpec, heading: float, steer: float, speed: float, dt: float
) -> TranslationReach:
    """R for a wheel at steering angle ``steer`` [rad, body frame] and signed speed
    ``speed`` [m/s] on a body at ``heading`` [rad], over one step of ``dt`` [s]."""
    dt = check_real("dt", dt, 0.0, math.inf, low_open=True, high_open=True)
    heading = check_real("heading", heading, high_open=True, low_open=True)
    steer = check_real("steer", steer, high_open=True, low_open=True)
    vmax = spec.max_wheel_speed
    speed = check_real("speed", speed, -vmax * (1.0 + 1e-6), vmax * (1.0 + 1e-6))
    speed = min(max(speed, -vmax), vmax)
    change = spec.max_wheel_accel * dt
    half = min(spec.max_steer_rate * dt, 0.5 * math.pi - ANGLE_MARGIN)
    direction = heading + steer
    direction = direction - _TWO_PI * math.floor((direction + math.pi) / _TWO_PI)
    return TranslationReach(
        direction=direction,
        speed=speed,
        half_angle=half,
        speed_lo=max(speed - change, -vmax),
        speed_hi=min(speed + change, vmax),
    )


def observed_reach(obs: Observation, spec: ControlSpec) -> TranslationReach:
    """R from an observation's heading and front wheel (angle, speed), over ``spec.dt``.

    The front wheel stands for both (they agree under velocity commands). The
    observation is float32-rounded, so R is known to about 1e-7 m/s.
    """
    speed = float(obs.wheel_speed[0])
    vmax = spec.robot.max_wheel_speed
    speed = min(max(speed, -vmax), vmax)  # float32 rounding may exceed the limit by 1 ulp
    return translation_reach(spec.robot, obs.heading, float(obs.steer[0]), speed, spec.dt)


def one_step_reach(obs: Observation, spec: ControlSpec) -> TranslationReach | HolonomicReach:
    """The velocities the spec's robot reaches in one control step from ``obs``: the
    speed disc for ``kinematics="holonomic"``, else the GBM's :func:`observed_reach`."""
    if spec.kinematics == "holonomic":
        vx, vy = (float(c) for c in obs.velocity)
        return HolonomicReach(spec.max_speed, (vx, vy))
    return observed_reach(obs, spec)


def realise(
    spec: GBMSpec,
    heading: float,
    steer: tuple[float, float],
    speed: tuple[float, float],
    dt: float,
    commands: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Run the env's :class:`~vo_gym.gbm.WheelController` along velocity commands.

    Args:
        spec: robot limits.
        heading: body heading [rad], held (the yaw rate is 0 while the wheels agree).
        steer: (front, rear) steering angles [rad, body frame].
        speed: (front, rear) signed wheel speeds [m/s].
        dt: control step [s].
        commands: (N, 2) world-frame velocity commands [m/s].

    Returns:
        ``(velocities, wheels)``: the world-frame velocity (N, 2) [m/s] at the end of each
        step, and the wheel state (N, 4) after it: front angle, front speed, rear angle,
        rear speed [rad, m/s].
    """
    cmds = np.asarray(commands, dtype=np.float64).reshape(-1, 2)
    state = GBMState(
        heading=float(heading),
        steer_front=float(steer[0]),
        steer_rear=float(steer[1]),
        speed_front=float(speed[0]),
        speed_rear=float(speed[1]),
    )
    controller = WheelController(spec)
    velocities = np.zeros_like(cmds)
    wheels = np.zeros((len(cmds), 4))
    for k, (vx, vy) in enumerate(cmds.tolist()):
        controller.step_world(state, (vx, vy), 0.0, dt)
        velocities[k] = state.world_velocity(spec)
        wheels[k] = (state.steer_front, state.speed_front, state.steer_rear, state.speed_rear)
    return velocities, wheels
