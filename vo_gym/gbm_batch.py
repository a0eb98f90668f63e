"""The GBM's control path on a batch of robots of one spec, state in arrays (the native
vector env, :mod:`envs.vector`).

Every function here gives the same floats, robot by robot, as the plain-float path of
:mod:`vo_gym.gbm` (:class:`~vo_gym.gbm.WheelController`,
:meth:`~vo_gym.gbm.GBMState.world_twist`, :func:`~vo_gym.gbm.wrap_angle`): the same IEEE
operations in the same order, the branches as masks, and the transcendental functions
from ``math`` (numpy's own may round differently).

Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from vo_gym.gbm import (
    _HALF_PI,
    _SPEED_SQ_SLACK,
    _TWO_PI,
    ANGLE_TIE_EPS,
    GBMSpec,
    _check_dt,
    wrap_angle,
)
from vo_gym.validation import check_real

try:  # np.count_nonzero's C function, without its Python wrapper: the same counts
    from numpy._core._multiarray_umath import count_nonzero
except ImportError:  # pragma: no cover (another numpy's layout)
    from numpy import count_nonzero

__all__ = [
    "BatchWheelController",
    "CachedMath",
    "ViewsOf",
    "batch_world_twist",
    "batch_wrap_angle",
    "count_nonzero",
    "math_each",
]


def math_each(fn: Callable[..., float], *arrays: np.ndarray) -> np.ndarray:
    """``fn`` (a ``math`` function) applied entry by entry to float arrays of one shape.

    The batch path calls the very ``math`` functions of the plain-float path, so its
    results are the same bits (numpy's own transcendental functions may round
    differently); the loop runs in C (``map`` over lists). Returns an array of the
    arrays' shape.
    """
    first = arrays[0]
    if first.ndim == 1:
        lists = [a.tolist() for a in arrays]
        return np.fromiter(map(fn, *lists), np.float64, first.size)
    lists = [a.reshape(-1).tolist() for a in arrays]
    return np.fromiter(map(fn, *lists), np.float64, first.size).reshape(first.shape)


class ViewsOf:
    """The views ``make(source)`` of the last ``source`` array it was called with, made
    again only when another array comes (by identity): numpy's slicing costs about as
    much as a small copy, and a batch step hands in the same arrays step after step.
    The views see the source's memory, so they stay valid while its entries change."""

    __slots__ = ("_make", "_source", "_views")

    def __init__(self, make: Callable[[Any], Any]) -> None:
        self._make = make
        self._source: Any = None
        self._views: Any = None

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled and copied without its views (they are made again at the first call)."""
        return (ViewsOf, (self._make,))

    def __call__(self, source: Any) -> Any:
        """``make(source)``, kept for as long as the same ``source`` comes."""
        if source is not self._source:
            self._views = self._make(source)
            self._source = source
        return self._views


class CachedMath:
    """A ``math`` function of each entry of a float array, recomputed only for the
    entries whose bits changed since the last call (the same floats as
    :func:`math_each`: the function is deterministic, and a key of the raw bits tells
    -0.0 from 0.0).

    Args:
        fn: a one-argument ``math`` function, e.g. ``math.cos``.
    """

    def __init__(self, fn: Callable[[float], float]) -> None:
        self.fn = fn
        self._keys = np.empty(0, dtype=np.int64)
        self._values = np.empty(0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``fn`` of every entry of ``x`` (float64), a new array of its shape."""
        flat = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        keys = flat.view(np.int64)
        if keys.shape != self._keys.shape:
            self._keys = keys.copy()
            self._values = np.fromiter(map(self.fn, flat.tolist()), np.float64, flat.size)
        else:
            changed = np.flatnonzero(keys != self._keys)
            if changed.size:
                self._values[changed] = list(map(self.fn, flat[changed].tolist()))
                self._keys[changed] = keys[changed]
        return self._values.reshape(np.shape(x)).copy()


def batch_wrap_angle(angle: np.ndarray) -> np.ndarray:
    """:func:`wrap_angle` of every entry of a float array [rad] (a new array)."""
    out = np.array(angle, dtype=np.float64)
    if np.abs(out).max(initial=0.0) < math.pi:  # all in (-pi, pi): wrap_angle keeps them
        return out
    flat = out.reshape(-1)
    bad = np.flatnonzero(~((flat > -math.pi) & (flat <= math.pi)))
    if bad.size:
        flat[bad] = [wrap_angle(a) for a in flat[bad].tolist()]
    return out


def batch_world_twist(
    spec: GBMSpec,
    cos_heading: np.ndarray,
    sin_heading: np.ndarray,
    steer_front: np.ndarray,
    speed_front: np.ndarray,
    steer_rear: np.ndarray,
    speed_rear: np.ndarray,
    steer_sin_cos: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`GBMState.world_twist` of a batch of robots.

    Args:
        spec: the robots' geometry and limits (one spec for the batch).
        cos_heading, sin_heading: (B,) cos and sin of each heading (``math.cos``).
        steer_front, steer_rear: (B,) steering angles [rad, body frame].
        speed_front, speed_rear: (B,) signed wheel speeds [m/s].
        steer_sin_cos: ``math.sin`` and ``math.cos`` of the (2, B) rows steer front,
            steer rear, when the caller has them (e.g. from :class:`CachedMath`).

    Returns:
        (vx, vy, ω): (B,) world-frame velocity [m/s] and yaw rate [rad/s], the same
        floats as the plain-float path gives robot by robot.
    """
    a, b = spec.front_offset, spec.rear_offset
    wheelbase = a + b
    if steer_sin_cos is not None:
        sin, cos = steer_sin_cos
    else:
        n = steer_front.size
        steer = steer_front.tolist() + steer_rear.tolist()
        sin = np.fromiter(map(math.sin, steer), np.float64, 2 * n).reshape(2, n)
        cos = np.fromiter(map(math.cos, steer), np.float64, 2 * n).reshape(2, n)
    across_f = speed_front * sin[0]
    across_r = speed_rear * sin[1]
    vx = 0.5 * (speed_front * cos[0] + speed_rear * cos[1])
    vy = (b * across_f + a * across_r) / wheelbase
    w = (across_f - across_r) / wheelbase
    top = spec.max_wheel_speed
    over = np.flatnonzero(vx * vx + vy * vy > top * top * _SPEED_SQ_SLACK)
    if over.size:
        shrink = top / math_each(math.hypot, vx[over], vy[over])
        vx[over] *= shrink
        vy[over] *= shrink
    return (
        cos_heading * vx - sin_heading * vy,
        sin_heading * vx + cos_heading * vy,
        w,
    )


_WIDE = _HALF_PI - ANGLE_TIE_EPS  # a steering error from here on may flip the wheel [rad]
_FLIP = _HALF_PI + ANGLE_TIE_EPS  # a steering error beyond this flips it [rad]
_NEAR = 2.5 * math.pi  # within it, wrap_angle's remainder subtracts one turn at most [rad]
_largest = np.maximum.reduce  # an array's largest entry (ndarray.max without its wrapper)


def _constant(x: float) -> np.ndarray:
    """``x`` as a read-only 0-d float64 array: numpy takes it as an operand faster than a
    Python float, and computes the same floats with it (float64 arrays only)."""
    out = np.array(float(x))
    out.flags.writeable = False
    return out


_ZERO, _PI, _MINUS_PI, _TWO_PI_0 = (_constant(x) for x in (0.0, math.pi, -math.pi, _TWO_PI))
_WIDE_0, _FLIP_0 = _constant(_WIDE), _constant(_FLIP)


def _wrapped(angle: np.ndarray) -> np.ndarray:
    """:func:`batch_wrap_angle` of a new float array [rad], in place.

    :func:`wrap_angle` keeps the entries in (-pi, pi] and gives
    ``math.remainder(x, 2 pi)`` of the others (plus 2 pi if that is <= -pi). For
    pi < |x| < 2.5 pi the remainder's quotient is ±1 (x = -pi, a tie, gives x, then
    x + 2 pi), and a remainder is exact: it is x - 2 pi for x > pi and x + 2 pi for
    x <= -pi, which subtraction and addition round to themselves; neither is <= -pi.
    Arrays with farther angles take :func:`batch_wrap_angle`. (The largest magnitude
    tells the three cases apart: below pi nothing changes, and from 2.5 pi on some
    entry is far.)
    """
    size = _largest(np.abs(angle), axis=None)
    if size < math.pi:  # (NaN is not: it stays NaN below, as in wrap_angle)
        return angle
    if size >= _NEAR:
        return batch_wrap_angle(angle)
    np.subtract(angle, _TWO_PI_0, out=angle, where=angle > _PI)
    np.add(angle, _TWO_PI_0, out=angle, where=angle <= _MINUS_PI)
    return angle


def _wheel_rows(wheels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (4, B) ``wheels``' steering rows (0, 2) and speed rows (1, 3), as views."""
    return wheels[0::2], wheels[1::2]


class BatchWheelController:
    """:class:`WheelController` for a batch of B robots of one spec, state in arrays.

    Every step gives the same floats, robot by robot, as :class:`WheelController` does
    on a :class:`GBMState`: the same IEEE operations in the same order, the branches as
    masks, and the transcendental functions from ``math`` (see :func:`math_each`).

    Args:
        spec: the robots' geometry and limits.
        stop_speed: wheel speed commands at or below this count as "stop" [m/s].
    """

    def __init__(self, spec: GBMSpec, stop_speed: float = 1e-6) -> None:
        self.spec = spec
        self.stop_speed = check_real("stop_speed", stop_speed, 0.0, math.inf, high_open=True)
        # the limits as 0-d operands: the stop speed, -vmax and vmax [m/s]
        vmax = spec.max_wheel_speed
        self._limits = (_constant(self.stop_speed), _constant(-vmax), _constant(vmax))
        self._per_dt: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        # the (4, B) wheels' steering rows (0, 2) and speed rows (1, 3); a (2, B)
        # command's rows vx, vy
        self._split = ViewsOf(_wheel_rows)
        self._command_rows = ViewsOf(tuple)

    def _step_limits(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """-accel, accel [m/s] and -limit, limit [rad], 0-d: the largest wheel speed change
        and steering turn in a time step ``dt`` [s] (kept for the last dt)."""
        per_dt = self._per_dt
        if per_dt is None or per_dt[0] != dt:
            accel = self.spec.max_wheel_accel * dt
            limit = self.spec.max_steer_rate * dt
            bounds = (_constant(x) for x in (-accel, accel, -limit, limit))
            per_dt = self._per_dt = (dt, *bounds)
        return per_dt[1], per_dt[2], per_dt[3], per_dt[4]

    def step_world(
        self,
        cos_heading: np.ndarray,
        sin_heading: np.ndarray,
        wheels: np.ndarray,
        velocity_world: tuple[np.ndarray, np.ndarray] | np.ndarray,
        yaw_rate: np.ndarray | None,
        dt: float,
    ) -> None:
        """:meth:`WheelController.step_world` for every robot, in place.

        The work that changes no float is left out: the ``math.atan2`` of wheels that do
        not move, the branches no robot takes, a product by an alignment of exactly 1.0,
        and all but the speed ramp when every robot is told to stop.

        Args:
            cos_heading, sin_heading: (B,) cos and sin of the headings (``math``).
            wheels: (4, B) rows steer front [rad], speed front [m/s], steer rear [rad],
                speed rear [m/s]; updated in place.
            velocity_world: (vx, vy), each (B,), or the rows of one (2, B) array: the
                world-frame command [m/s].
            yaw_rate: (B,) commanded yaw rate [rad/s]; None is 0.0 for every robot.
            dt: time step [s], > 0.
        """
        _check_dt(dt)
        if type(velocity_world) is np.ndarray:  # its rows' views
            vwx, vwy = self._command_rows(velocity_world)
        else:
            vwx, vwy = velocity_world
        spec = self.spec
        n = vwx.size
        if not (
            count_nonzero(vwx)
            or count_nonzero(vwy)
            or (yaw_rate is not None and count_nonzero(yaw_rate))
        ):  # a zero command: every wheel's along and across speeds are ±0.0 (finite cos
            # and sin), math.hypot of which is 0.0: every wheel told to stop
            self._stop(wheels, dt)
            return
        vx = cos_heading * vwx + sin_heading * vwy
        vy = cos_heading * vwy - sin_heading * vwx
        across = np.empty((2, n))
        if yaw_rate is None:  # vy + 0.0 * a, vy - 0.0 * b for the offsets a, b > 0
            np.add(vy, _ZERO, out=across[0])
            across[1] = vy
        else:
            np.add(vy, yaw_rate * spec.front_offset, out=across[0])
            np.subtract(vy, yaw_rate * spec.rear_offset, out=across[1])
        if not (count_nonzero(vx) or count_nonzero(across)):
            # math.hypot(±0.0, ±0.0) is 0.0: no wheel moves, every wheel told to stop
            self._stop(wheels, dt)
            return
        along = vx.tolist() * 2  # rows front, rear, as flat lists
        across_flat = across.reshape(-1).tolist()
        speed = np.fromiter(map(math.hypot, along, across_flat), np.float64, 2 * n)
        speed = speed.reshape(2, n)
        vmax = self._limits[2]  # (0-d)
        if _largest(speed, axis=None) > vmax:
            peak = np.maximum(speed[0], speed[1])  # speeds are >= +0.0: the larger one
            # vmax / peak where the peak is over vmax, vmax / vmax = 1.0 elsewhere (and
            # x * 1.0 is x)
            np.maximum(peak, vmax, out=peak)
            speed *= np.divide(vmax, peak, out=peak)
        moving = speed > _ZERO  # elsewhere the wheel keeps its angle
        if count_nonzero(moving) == moving.size:
            steer = np.fromiter(map(math.atan2, across_flat, along), np.float64, 2 * n)
            steer = steer.reshape(2, n)
        else:
            steer = wheels[0::2].copy()
            turning = moving.reshape(-1).nonzero()[0].tolist()
            if turning:
                angles = [math.atan2(across_flat[k], along[k]) for k in turning]
                steer.reshape(-1)[turning] = angles
        self._advance(wheels, steer, speed, dt, unsigned=True)

    def step_wheels(self, wheels: np.ndarray, targets: np.ndarray, dt: float) -> None:
        """:meth:`WheelController.step_wheels` for every robot, in place.

        Args:
            wheels: (4, B) as in :meth:`step_world`; updated in place.
            targets: (4, B) rows steer front, steer rear [rad], speed front, speed rear
                [m/s] (finite).
            dt: time step [s], > 0.
        """
        _check_dt(dt)
        vmax = self.spec.max_wheel_speed
        speed = np.minimum(np.maximum(targets[2:4], -vmax), vmax)
        self._advance(wheels, targets[0:2], speed, dt)

    def _stop(self, wheels: np.ndarray, dt: float) -> None:
        """Steps 2-5 of :meth:`_advance` for wheels all told to stop (speed targets at
        most the stop speed), in place: goal steer = the wheel's angle, goal speed 0.0,
        so no turn (angle - angle is +0.0 for a finite angle, and clamps to +0.0) and
        an alignment of 1.0."""
        angle, now = self._split(wheels)  # views: read before the writes below
        _, low, vmax = self._limits
        slowest, accel, _, _ = self._step_limits(dt)
        angle[...] = _wrapped(angle + _ZERO)
        if not count_nonzero(now):  # 0.0 - (±0.0) + (±0.0) is 0.0: wheels at rest
            now[...] = 0.0
            return
        change = np.subtract(_ZERO, now)
        np.minimum(np.maximum(change, slowest, out=change), accel, out=change)
        change += now
        now[...] = np.minimum(np.maximum(change, low, out=change), vmax, out=change)

    def _advance(
        self,
        wheels: np.ndarray,
        steer: np.ndarray,
        speed: np.ndarray,
        dt: float,
        unsigned: bool = False,
    ) -> None:
        """Steps 2-5 (:meth:`WheelController._advance_wheel`) of both wheels of every
        robot, in place: ``steer`` and ``speed`` are the (2, B) targets [rad, m/s], rows
        front and rear; ``unsigned``: no speed is below +0.0 (math.hypot's, scaled by a
        positive factor), so that the stop test needs no absolute value."""
        angle, now = self._split(wheels)  # views: read before the writes below
        stop_speed, low, vmax = self._limits
        slowest, accel, least, limit = self._step_limits(dt)
        stop = (speed if unsigned else np.abs(speed)) <= stop_speed
        if count_nonzero(stop) == stop.size:
            self._stop(wheels, dt)
            return
        # steps 2-3 (WheelController._choose_target)
        error = _wrapped(steer - angle)
        goal_speed = speed
        size = np.abs(error)
        wide = size >= _WIDE_0
        if count_nonzero(wide):  # a flip needs a wide error (the flip | tie & reverse)
            flip = size > _FLIP_0
            flip |= wide & (speed * now < _ZERO)
            if count_nonzero(flip):
                # error - pi where error > 0, else error + pi (x - (-pi) is x + pi, bit
                # for bit); they part at error = +0.0 only, which no flip has (|error|
                # is at least _WIDE there)
                turned = error - np.copysign(_PI, error)
                error = np.where(flip, turned, error)
                goal_speed = np.where(flip, -speed, speed)
        goal_steer = angle + error
        if count_nonzero(stop):
            goal_steer = np.where(stop, angle, goal_steer)
            goal_speed = np.where(stop, 0.0, goal_speed)
        # steps 4-5
        error = goal_steer - angle
        turn = np.minimum(np.maximum(error, least), limit)
        left = error - turn
        if count_nonzero(left):  # cos(±0.0) is 1.0 and x * 1.0 is x: only misaligned
            # wheels change (the aligned ones' cos is taken too: one call for all)
            alignment = math_each(math.cos, left)
            goal_speed = np.where(alignment > _ZERO, goal_speed * alignment, _ZERO)
        change = goal_speed - now
        np.minimum(np.maximum(change, slowest, out=change), accel, out=change)
        change += now
        new_speed = np.minimum(np.maximum(change, low, out=change), vmax, out=change)
        angle[...] = _wrapped(angle + turn)
        now[...] = new_speed
