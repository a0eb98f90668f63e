"""The Generalized Bicycle Model (GBM) robot: spec, kinematics and wheel controller.

Two wheels on the body's longitudinal axis, front at (+a, 0) and rear at (-b, 0)
in the body frame (wheelbase L = a + b). Each wheel steers about a vertical axis
and is driven independently, so the body can translate in any direction without
turning, within its steering-rate, wheel-speed and wheel-acceleration limits.

Units: metres, seconds, radians. Body frame: x forward, y left. A body *twist* is
(v_x, v_y, ω): the body-frame velocity of the body centre [m/s] and the yaw rate
[rad/s]. Wheel speeds are signed [m/s]: a wheel at angle δ with speed -s moves like
one at δ + π with speed +s.

Two layers:

- vectorized numpy kinematics (:func:`wheel_velocities`, :func:`inverse_kinematics`,
  :func:`forward_kinematics`, :func:`body_to_world`, :func:`world_to_body`), for
  planners and analysis, with any leading batch dimensions;
- a plain-float control path (:class:`WheelController`, :func:`forward_twist`,
  :func:`integrate_pose`, :class:`GBMState`) that the env calls every control step.

The same control path on a batch of robots, for the native vector env, is
:mod:`vo_gym.gbm_batch`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from vo_gym.validation import check_finite_array, check_real

__all__ = [
    "GBMSpec",
    "GBMState",
    "WheelController",
    "WheelTargets",
    "body_to_world",
    "forward_kinematics",
    "forward_twist",
    "integrate_pose",
    "inverse_kinematics",
    "wheel_velocities",
    "world_to_body",
    "wrap_angle",
]

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi
ANGLE_TIE_EPS = 1e-9  # rad; steering errors this close to ±90° count as a tie
SMALL_TURN = 1e-4  # rad; below this |ω·dt| the arc is integrated by its Taylor series
# relative slack before a body speed counts as above top speed: consistent wheels,
# whose centre speed is within top speed up to rounding, are never rescaled
SPEED_RTOL = 1e-12
_SPEED_SQ_SLACK = (1.0 + SPEED_RTOL) ** 2
MIN_LIMIT = 1e-6
"""Smallest accepted wheel speed [m/s], acceleration [m/s^2] and steering rate [rad/s]
limit of a :class:`GBMSpec`: below it the robot hardly moves, and a scenario's timing
(a distance over the top speed) overflows for a denormal one."""
_LIMITS = ("max_wheel_speed", "max_wheel_accel", "max_steer_rate")


@dataclass(frozen=True)
class GBMSpec:
    """Geometry and limits of a GBM robot, in SI units.

    Attributes:
        front_offset: a, distance from the body centre to the front wheel [m].
        rear_offset: b, distance from the body centre to the rear wheel [m].
        radius: radius of the body disc used for collisions [m].
        max_wheel_speed: limit on each wheel's drive speed |s_i| [m/s].
        max_wheel_accel: limit on each wheel's drive acceleration |ds_i/dt| [m/s^2].
        max_steer_rate: limit on each wheel's steering rate |dδ_i/dt| [rad/s].

    Lengths are in (0, inf), the three limits in [:data:`MIN_LIMIT`, inf).
    """

    front_offset: float = 0.3
    rear_offset: float = 0.3
    radius: float = 0.4
    max_wheel_speed: float = 1.5
    max_wheel_accel: float = 1.5
    max_steer_rate: float = 3.0

    def __post_init__(self) -> None:
        for f in fields(self):
            limit = f.name in _LIMITS
            value = check_real(
                f"GBMSpec.{f.name}",
                getattr(self, f.name),
                MIN_LIMIT if limit else 0.0,
                math.inf,
                low_open=not limit,
                high_open=True,
            )
            object.__setattr__(self, f.name, value)

    @property
    def wheelbase(self) -> float:
        """L = a + b [m]."""
        return self.front_offset + self.rear_offset

    @property
    def max_speed(self) -> float:
        """Top body speed in pure translation [m/s] (both wheels at full speed)."""
        return self.max_wheel_speed

    @property
    def max_accel(self) -> float:
        """Top body acceleration in pure translation [m/s^2]."""
        return self.max_wheel_accel


# ---------------------------------------------------------------------------
# Vectorized kinematics (numpy, leading batch dimensions allowed)
# ---------------------------------------------------------------------------


def wheel_velocities(spec: GBMSpec, twist: np.ndarray) -> np.ndarray:
    """Body-frame velocity vectors of the wheel contact points [m/s].

    Args:
        spec: robot geometry.
        twist: (..., 3) body twist (v_x [m/s], v_y [m/s], ω [rad/s]).

    Returns:
        (..., 2, 2): ``[..., 0, :]`` front wheel (v_x, v_y + ω a),
        ``[..., 1, :]`` rear wheel (v_x, v_y - ω b).
    """
    t = check_finite_array("twist", twist)
    if t.ndim < 1 or t.shape[-1] != 3:
        raise ValueError(f"twist must have shape (..., 3), got {t.shape}")
    vx, vy, w = t[..., 0], t[..., 1], t[..., 2]
    front = np.stack([vx, vy + w * spec.front_offset], axis=-1)
    rear = np.stack([vx, vy - w * spec.rear_offset], axis=-1)
    return np.stack([front, rear], axis=-2)


def inverse_kinematics(spec: GBMSpec, twist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel steering angles and speeds that realise a body twist.

    Args:
        spec: robot geometry.
        twist: (..., 3) body twist (v_x [m/s], v_y [m/s], ω [rad/s]).

    Returns:
        ``(steer, speed)``, each (..., 2) ordered (front, rear): δ_i = atan2(v_iy, v_ix)
        in (-π, π] [rad] and s_i = ‖v_i‖ ≥ 0 [m/s]. A wheel at zero speed gets angle 0
        (keeping the last angle is the controller's job). Speed limits are not applied.
    """
    v = wheel_velocities(spec, twist)
    speed = np.hypot(v[..., 0], v[..., 1])
    steer = np.arctan2(v[..., 1], v[..., 0])
    steer = np.where(steer <= -math.pi, steer + _TWO_PI, steer)
    steer = np.where(speed > 0.0, steer, 0.0)
    return steer, speed


def forward_kinematics(spec: GBMSpec, steer: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Body twist produced by given wheel states (least squares if the wheels disagree).

    The wheel velocities are linear in the twist, w = J·(v_x, v_y, ω) with the rows
    of J being (1, 0, 0), (0, 1, a) for the front wheel and (1, 0, 0), (0, 1, -b) for
    the rear. The least-squares solution of that 4×3 system is

        v_x = (s_f cos δ_f + s_r cos δ_r) / 2,
        ω   = (s_f sin δ_f - s_r sin δ_r) / L,
        v_y = (b s_f sin δ_f + a s_r sin δ_r) / L,

    exact whenever the wheels are consistent (s_f cos δ_f = s_r cos δ_r); otherwise
    the wheels' disagreement along the body axis is averaged out.

    Args:
        spec: robot geometry.
        steer: (..., 2) steering angles (front, rear) [rad, body frame].
        speed: (..., 2) signed wheel speeds (front, rear) [m/s].

    Returns:
        (..., 3) body twist (v_x [m/s], v_y [m/s], ω [rad/s]).
    """
    d = check_finite_array("steer", steer)
    s = check_finite_array("speed", speed)
    if d.ndim < 1 or d.shape[-1] != 2:
        raise ValueError(f"steer must have shape (..., 2), got {d.shape}")
    if s.ndim < 1 or s.shape[-1] != 2:
        raise ValueError(f"speed must have shape (..., 2), got {s.shape}")
    a, b, wheelbase = spec.front_offset, spec.rear_offset, spec.wheelbase
    along = s * np.cos(d)
    across = s * np.sin(d)
    vx = 0.5 * (along[..., 0] + along[..., 1])
    w = (across[..., 0] - across[..., 1]) / wheelbase
    vy = (b * across[..., 0] + a * across[..., 1]) / wheelbase
    return np.stack(np.broadcast_arrays(vx, vy, w), axis=-1)


def body_to_world(vec: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """Rotate (..., 2) body-frame vectors into the world frame by ``heading`` [rad].

    ``heading`` is a scalar or broadcasts against ``vec[..., 0]``.
    """
    v = np.asarray(vec, dtype=np.float64)
    if v.ndim < 1 or v.shape[-1] != 2:
        raise ValueError(f"vec must have shape (..., 2), got {v.shape}")
    c, s = np.cos(heading), np.sin(heading)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def world_to_body(vec: np.ndarray, heading: np.ndarray | float) -> np.ndarray:
    """Rotate (..., 2) world-frame vectors into the body frame of ``heading`` [rad]."""
    return body_to_world(vec, -np.asarray(heading, dtype=np.float64))


# ---------------------------------------------------------------------------
# Plain-float control path (called every control step)
# ---------------------------------------------------------------------------


def wrap_angle(angle: float) -> float:
    """Angle [rad] wrapped to (-π, π]; angles already in range are returned unchanged."""
    if -math.pi < angle <= math.pi:
        return angle
    angle = math.remainder(angle, _TWO_PI)
    return angle + _TWO_PI if angle <= -math.pi else angle


def forward_twist(
    spec: GBMSpec, sf: float, df: float, sr: float, dr: float
) -> tuple[float, float, float]:
    """Plain-float :func:`forward_kinematics` for one robot.

    Args:
        spec: robot geometry.
        sf, sr: signed front / rear wheel speeds [m/s].
        df, dr: front / rear steering angles [rad, body frame].

    Returns:
        Body twist (v_x [m/s], v_y [m/s], ω [rad/s]), least squares if the wheels disagree.
    """
    a = spec.front_offset
    b = spec.rear_offset
    wheelbase = a + b
    across_f = sf * math.sin(df)
    across_r = sr * math.sin(dr)
    vx = 0.5 * (sf * math.cos(df) + sr * math.cos(dr))
    return vx, (b * across_f + a * across_r) / wheelbase, (across_f - across_r) / wheelbase


@dataclass
class GBMState:
    """Pose and wheel state of one GBM robot (mutable; the controller updates it in place).

    Attributes:
        x, y: position of the body centre [m, world frame].
        heading: body orientation [rad, world frame].
        steer_front, steer_rear: steering angles [rad, body frame].
        speed_front, speed_rear: signed wheel drive speeds [m/s].
    """

    x: float = 0.0
    y: float = 0.0
    heading: float = 0.0
    steer_front: float = 0.0
    steer_rear: float = 0.0
    speed_front: float = 0.0
    speed_rear: float = 0.0

    def twist(self, spec: GBMSpec) -> tuple[float, float, float]:
        """Body twist (v_x [m/s], v_y [m/s], ω [rad/s]) that the current wheel state realises.

        :func:`forward_twist`, with the body velocity (v_x, v_y) limited to
        ``spec.max_speed`` in norm (ω kept). The centre of a rigid body moves at a
        convex combination of its wheels' velocities, so consistent wheels never
        exceed top speed; the least-squares fit of two disagreeing wheels (while they
        steer) can when a ≠ b, by up to about 11 %, and is then scaled onto the limit.
        """
        vx, vy, w = forward_twist(
            spec, self.speed_front, self.steer_front, self.speed_rear, self.steer_rear
        )
        top = spec.max_wheel_speed
        if vx * vx + vy * vy > top * top * _SPEED_SQ_SLACK:
            shrink = top / math.hypot(vx, vy)
            vx *= shrink
            vy *= shrink
        return vx, vy, w

    def world_twist(self, spec: GBMSpec) -> tuple[float, float, float]:
        """World-frame velocity of the body centre and yaw rate (v_x, v_y [m/s], ω [rad/s]).

        The body twist of the wheel state, its velocity rotated by ``heading``.
        """
        vx, vy, w = self.twist(spec)
        c, s = math.cos(self.heading), math.sin(self.heading)
        return c * vx - s * vy, s * vx + c * vy, w

    def world_velocity(self, spec: GBMSpec) -> tuple[float, float]:
        """Velocity of the body centre in the world frame (v_x, v_y) [m/s]."""
        vx, vy, _ = self.world_twist(spec)
        return vx, vy


def integrate_pose(state: GBMState, spec: GBMSpec, dt: float) -> GBMState:
    """Advance ``state``'s pose in place by ``dt`` [s] with its current wheel twist.

    Exact for a twist held constant over ``dt`` (motion along the circular arc of the
    SE(2) exponential; straight line when ω = 0, in which case the heading is left
    bit-for-bit unchanged). The heading is wrapped to (-π, π]. For use without the
    physics engine. Returns ``state``.
    """
    vx, vy, w = state.twist(spec)
    turn = w * dt
    if abs(turn) < SMALL_TURN:
        # sin(φ)/ω and (1 - cos φ)/ω by their Taylor series, exact to ~φ⁴
        sin_over_w = dt * (1.0 - turn * turn / 6.0)
        versin_over_w = dt * turn * (0.5 - turn * turn / 24.0)
    else:
        sin_over_w = math.sin(turn) / w
        versin_over_w = (1.0 - math.cos(turn)) / w
    dx_body = sin_over_w * vx - versin_over_w * vy
    dy_body = versin_over_w * vx + sin_over_w * vy
    c, s = math.cos(state.heading), math.sin(state.heading)
    state.x += c * dx_body - s * dy_body
    state.y += s * dx_body + c * dy_body
    state.heading = wrap_angle(state.heading + turn)
    return state


class WheelTargets(NamedTuple):
    """Wheel set-points chosen by :meth:`WheelController.wheel_targets` [rad, m/s]."""

    steer_front: float
    speed_front: float
    steer_rear: float
    speed_rear: float


class WheelController:
    """Turns body-twist (or world-velocity) commands into rate-limited wheel motion.

    Per wheel and per step:

    1. target (δ, s) by inverse kinematics; if either wheel would exceed
       ``max_wheel_speed``, both targets are scaled by the same factor, which scales
       the commanded twist instead of distorting it;
    2. a wheel whose commanded speed is at most ``stop_speed`` keeps its angle and
       targets speed 0;
    3. of (δ, s) and (δ ± π, -s) the one whose angle is nearest the current angle
       is chosen, so no wheel turns more than 90° when reversing its drive does the
       job (an exact ±90° tie keeps the current drive direction);
    4. the angle moves toward its target by at most ``max_steer_rate·dt`` and is
       wrapped to (-π, π];
    5. the speed target is scaled by max(cos(remaining angle error), 0), so a
       misaligned wheel does not drive in the wrong direction, and the speed moves
       toward it by at most ``max_wheel_accel·dt``, never beyond ``max_wheel_speed``.

    Only the wheel state is changed; the pose is left to the physics engine (or to
    :func:`integrate_pose`). The per-step path is plain float math.

    Args:
        spec: robot geometry and limits.
        stop_speed: wheel speed commands at or below this count as "stop" [m/s].
    """

    def __init__(self, spec: GBMSpec, stop_speed: float = 1e-6) -> None:
        self.spec = spec
        self.stop_speed = check_real("stop_speed", stop_speed, 0.0, math.inf, high_open=True)
        self._a = spec.front_offset
        self._b = spec.rear_offset
        self._max_speed = spec.max_wheel_speed
        self._max_accel = spec.max_wheel_accel
        self._max_rate = spec.max_steer_rate

    # -- public steps -------------------------------------------------------

    def step(self, state: GBMState, twist_cmd_body: Sequence[float], dt: float) -> GBMState:
        """Advance the wheels of ``state`` in place by ``dt`` [s] toward a body twist.

        Args:
            state: robot state; its steer/speed fields are updated, the pose is not.
            twist_cmd_body: commanded body twist (v_x [m/s], v_y [m/s], ω [rad/s]).
            dt: time step [s], > 0.

        Returns:
            ``state`` (the same object).
        """
        _check_dt(dt)
        vx, vy, w = twist_cmd_body
        self._advance(state, *self._ik_targets(state, vx, vy, w), dt)
        return state

    def step_world(
        self, state: GBMState, velocity_world: Sequence[float], yaw_rate: float, dt: float
    ) -> GBMState:
        """Like :meth:`step`, for a world-frame velocity [m/s] and a yaw rate [rad/s].

        The velocity is rotated into the body frame of ``state.heading``.
        """
        vwx, vwy = velocity_world
        c, s = math.cos(state.heading), math.sin(state.heading)
        return self.step(state, (c * vwx + s * vwy, c * vwy - s * vwx, yaw_rate), dt)

    def step_wheels(
        self,
        state: GBMState,
        steer_front: float,
        steer_rear: float,
        speed_front: float,
        speed_rear: float,
        dt: float,
    ) -> GBMState:
        """Advance the wheels in place toward direct wheel targets [rad, m/s].

        Target speeds are clipped to ±``max_wheel_speed``; steps 2-5 of the class
        description apply unchanged. Returns ``state``.
        """
        _check_dt(dt)
        targets = (float(steer_front), float(steer_rear), float(speed_front), float(speed_rear))
        if not all(math.isfinite(t) for t in targets):
            raise ValueError(f"wheel targets must be finite, got {targets!r}")
        vmax = self._max_speed
        sf = min(max(targets[2], -vmax), vmax)
        sr = min(max(targets[3], -vmax), vmax)
        self._advance(state, targets[0], sf, targets[1], sr, dt)
        return state

    def wheel_targets(self, state: GBMState, twist_cmd_body: Sequence[float]) -> WheelTargets:
        """The (angle, speed) set-points steps 1-3 choose for each wheel [rad, m/s].

        Angles are in (-π, π] and within 90° of the wheel's current angle.
        """
        vx, vy, w = twist_cmd_body
        df, sf, dr, sr = self._ik_targets(state, vx, vy, w)
        df, sf = self._choose_target(state.steer_front, state.speed_front, df, sf)
        dr, sr = self._choose_target(state.steer_rear, state.speed_rear, dr, sr)
        return WheelTargets(wrap_angle(df), sf, wrap_angle(dr), sr)

    # -- per-step internals (plain floats) ------------------------------------

    def _ik_targets(
        self, state: GBMState, vx: float, vy: float, w: float
    ) -> tuple[float, float, float, float]:
        """Step 1: (δ_f, s_f, δ_r, s_r) by inverse kinematics, scaled into the speed limit."""
        vx, vy, w = float(vx), float(vy), float(w)
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(w)):
            raise ValueError(f"twist_cmd_body must be finite, got {(vx, vy, w)!r}")
        front_y = vy + w * self._a
        rear_y = vy - w * self._b
        sf = math.hypot(vx, front_y)
        sr = math.hypot(vx, rear_y)
        peak = sf if sf > sr else sr
        if peak > self._max_speed:
            shrink = self._max_speed / peak
            sf *= shrink
            sr *= shrink
        df = math.atan2(front_y, vx) if sf > 0.0 else state.steer_front
        dr = math.atan2(rear_y, vx) if sr > 0.0 else state.steer_rear
        return df, sf, dr, sr

    def _choose_target(
        self, steer: float, speed: float, target_steer: float, target_speed: float
    ) -> tuple[float, float]:
        """Steps 2-3: hold the angle when stopping; else the nearer of (δ, s), (δ ± π, -s).

        Returns (target angle as steer + error with |error| ≤ π/2, target speed).
        """
        if abs(target_speed) <= self.stop_speed:
            return steer, 0.0
        error = wrap_angle(target_steer - steer)
        flip = abs(error) > _HALF_PI + ANGLE_TIE_EPS
        if abs(error) >= _HALF_PI - ANGLE_TIE_EPS and not flip:
            flip = target_speed * speed < 0.0  # a ±90° tie: keep the current drive direction
        if flip:
            error = error - math.pi if error > 0.0 else error + math.pi
            target_speed = -target_speed
        return steer + error, target_speed

    def _advance_wheel(
        self, steer: float, speed: float, target_steer: float, target_speed: float, dt: float
    ) -> tuple[float, float]:
        """Steps 2-5 for one wheel: its new (angle [rad], speed [m/s]) after ``dt``. Each
        clamp is min(max(x, -limit), limit) written out (the same floats for limit ≥ 0)."""
        goal_steer, goal_speed = self._choose_target(steer, speed, target_steer, target_speed)
        error, limit = goal_steer - steer, self._max_rate * dt
        turn = -limit if error < -limit else (limit if error > limit else error)
        alignment = math.cos(error - turn)
        goal_speed = goal_speed * alignment if alignment > 0.0 else 0.0
        change, limit = goal_speed - speed, self._max_accel * dt
        change = -limit if change < -limit else (limit if change > limit else change)
        vmax = self._max_speed
        speed += change
        speed = -vmax if speed < -vmax else (vmax if speed > vmax else speed)
        steer += turn
        return (steer if -math.pi < steer <= math.pi else wrap_angle(steer)), speed

    def _advance(
        self, state: GBMState, df: float, sf: float, dr: float, sr: float, dt: float
    ) -> None:
        state.steer_front, state.speed_front = self._advance_wheel(
            state.steer_front, state.speed_front, df, sf, dt
        )
        state.steer_rear, state.speed_rear = self._advance_wheel(
            state.steer_rear, state.speed_rear, dr, sr, dt
        )


def _check_dt(dt: float) -> None:
    """Raise ValueError unless dt is a finite time step in (0, inf) [s]."""
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be in (0, inf), got {dt!r}")
