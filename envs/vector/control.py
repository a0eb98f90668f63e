"""The batch's wheel controller and cached ``math`` functions, with fewer numpy calls.

:class:`WheelControl` is :class:`vo_gym.gbm.BatchWheelController` (the same floats, robot
by robot, as :class:`vo_gym.gbm.WheelController`) with the work that changes nothing
left out: the ``math.atan2`` of wheels that do not move, the branches that no robot
takes, a product by an alignment of exactly 1.0, and everything but the speed ramp when
every robot is told to stop. :class:`MathCache` is :class:`vo_gym.gbm.CachedMath` for
several functions of one array at once, compared once per call. The bit-equality tests of
``tests/test_vector.py`` hold them to the single env.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from vo_gym.gbm import ANGLE_TIE_EPS, BatchWheelController, batch_wrap_angle

__all__ = ["MathCache", "WheelControl"]

_HALF_PI = 0.5 * math.pi
_WIDE = _HALF_PI - ANGLE_TIE_EPS  # a steering error from here on may flip the wheel [rad]
_FLIP = _HALF_PI + ANGLE_TIE_EPS  # a steering error beyond this flips it [rad]


_TWO_PI = 2.0 * math.pi  # exact: twice the float pi
_NEAR = 2.5 * math.pi  # within it, wrap_angle's remainder subtracts one turn at most [rad]


def _wrapped(angle: np.ndarray) -> np.ndarray:
    """:func:`vo_gym.gbm.batch_wrap_angle` of a new float array [rad], in place.

    :func:`vo_gym.gbm.wrap_angle` keeps the entries in (-pi, pi] and gives
    ``math.remainder(x, 2 pi)`` of the others (plus 2 pi if that is <= -pi). For
    pi < |x| < 2.5 pi the remainder's quotient is ±1 (x = -pi, a tie, gives x, then
    x + 2 pi), and a remainder is exact: it is x - 2 pi for x > pi and x + 2 pi for
    x <= -pi, which subtraction and addition round to themselves; neither is <= -pi.
    Arrays with farther angles take :func:`vo_gym.gbm.batch_wrap_angle`.
    """
    high = angle > math.pi
    low = angle <= -math.pi
    n_high, n_low = np.count_nonzero(high), np.count_nonzero(low)
    if not (n_high or n_low):
        return angle
    above = angle[high] if n_high else None
    below = angle[low] if n_low else None
    if (above is not None and above.max() >= _NEAR) or (
        below is not None and below.min() <= -_NEAR
    ):
        return batch_wrap_angle(angle)
    if above is not None:
        angle[high] = above - _TWO_PI
    if below is not None:
        angle[low] = below + _TWO_PI
    return angle


class MathCache:
    """``math`` functions of the entries of contiguous float64 arrays, recomputed only
    for the entries whose bits changed since the last call (the same floats as calling
    them entry by entry: each function is deterministic, and a key of the raw bits tells
    -0.0 from 0.0).

    Args:
        *fns: functions of as many floats as the calls pass arrays, e.g. ``math.cos``
            and ``math.sin`` (of one array) or ``math.hypot`` (of two).
    """

    def __init__(self, *fns: Callable[..., float]) -> None:
        self.fns = fns
        self._keys: list[np.ndarray] = []
        self._values: tuple[np.ndarray, ...] = ()
        self._raw = b""  # the arguments' bytes at the last call

    def __call__(self, *xs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Each function of the entries of ``xs`` (C-contiguous float64 arrays of one
        shape), one array of that shape per function: the cache's own arrays, valid
        until the next call (which may change them in place); do not write to them."""
        raw = xs[0].tobytes() if len(xs) == 1 else b"".join([x.tobytes() for x in xs])
        if raw == self._raw and xs[0].shape == self._values[0].shape:
            return self._values  # the same bits as at the last call (one memcmp)
        self._raw = raw
        flats = [x.reshape(-1) for x in xs]
        keys = [flat.view(np.int64) for flat in flats]
        if not self._keys or keys[0].shape != self._keys[0].shape:
            self._keys = [key.copy() for key in keys]
            entries = [flat.tolist() for flat in flats]
            size, shape = flats[0].size, xs[0].shape
            self._values = tuple(
                np.fromiter(map(fn, *entries), np.float64, size).reshape(shape) for fn in self.fns
            )
            return self._values
        changed = keys[0] != self._keys[0]
        for key, old in zip(keys[1:], self._keys[1:], strict=True):
            changed |= key != old
        where = changed.nonzero()[0]
        if where.size:
            entries = [flat[where].tolist() for flat in flats]
            for fn, values in zip(self.fns, self._values, strict=True):
                values.reshape(-1)[where] = list(map(fn, *entries))
            for key, old in zip(keys, self._keys, strict=True):
                old[where] = key[where]
        return self._values


class WheelControl(BatchWheelController):
    """:class:`vo_gym.gbm.BatchWheelController`, the same floats with fewer numpy calls
    (see the module docstring).

    Args:
        spec: the robots' geometry and limits.
        stop_speed: wheel speed commands at or below this count as "stop" [m/s].
    """

    def step_world(
        self,
        cos_heading: np.ndarray,
        sin_heading: np.ndarray,
        wheels: np.ndarray,
        velocity_world: tuple[np.ndarray, np.ndarray],
        yaw_rate: np.ndarray | None,
        dt: float,
    ) -> None:
        """:meth:`vo_gym.gbm.BatchWheelController.step_world`, in place; ``yaw_rate``
        None is a yaw rate command of 0.0 for every robot [rad/s]."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be in (0, inf), got {dt!r}")
        vwx, vwy = velocity_world
        spec = self.spec
        n = vwx.size
        if not (
            np.count_nonzero(vwx)
            or np.count_nonzero(vwy)
            or (yaw_rate is not None and np.count_nonzero(yaw_rate))
        ):  # a zero command: every wheel's along and across speeds are ±0.0 (finite cos
            # and sin), math.hypot of which is 0.0
            self._advance(wheels, wheels[0::2].copy(), np.zeros((2, n)), dt)
            return
        vx = cos_heading * vwx + sin_heading * vwy
        vy = cos_heading * vwy - sin_heading * vwx
        across = np.empty((2, n))
        if yaw_rate is None:  # vy + 0.0 * a, vy - 0.0 * b for the offsets a, b > 0
            np.add(vy, 0.0, out=across[0])
            across[1] = vy
        else:
            np.add(vy, yaw_rate * spec.front_offset, out=across[0])
            np.subtract(vy, yaw_rate * spec.rear_offset, out=across[1])
        if not (np.count_nonzero(vx) or np.count_nonzero(across)):
            # math.hypot(±0.0, ±0.0) is 0.0: no wheel moves
            speed = np.zeros((2, n))
            self._advance(wheels, wheels[0::2].copy(), speed, dt)
            return
        along = vx.tolist() * 2  # rows front, rear, as flat lists
        across_flat = across.reshape(-1).tolist()
        speed = np.fromiter(map(math.hypot, along, across_flat), np.float64, 2 * n)
        speed = speed.reshape(2, n)
        vmax = spec.max_wheel_speed
        if speed.max() > vmax:
            peak = np.maximum(speed[0], speed[1])  # speeds are >= +0.0: the larger one
            big = (peak > vmax).nonzero()[0]
            speed[:, big] *= vmax / peak[big]
        moving = speed > 0.0  # elsewhere the wheel keeps its angle
        if np.count_nonzero(moving) == moving.size:
            steer = np.fromiter(map(math.atan2, across_flat, along), np.float64, 2 * n)
            steer = steer.reshape(2, n)
        else:
            steer = wheels[0::2].copy()
            turning = moving.reshape(-1).nonzero()[0].tolist()
            if turning:
                angles = [math.atan2(across_flat[k], along[k]) for k in turning]
                steer.reshape(-1)[turning] = angles
        self._advance(wheels, steer, speed, dt)

    def _advance(self, wheels: np.ndarray, steer: np.ndarray, speed: np.ndarray, dt: float) -> None:
        """Steps 2-5 of both wheels of every robot (``steer`` and ``speed`` the (2, B)
        targets [rad, m/s], rows front and rear), as
        :meth:`vo_gym.gbm.BatchWheelController._advance_wheel` takes them, in place."""
        spec = self.spec
        angle, now = wheels[0::2], wheels[1::2]  # views: read before the writes below
        vmax = spec.max_wheel_speed
        accel = spec.max_wheel_accel * dt
        stop = np.abs(speed) <= self.stop_speed
        if np.count_nonzero(stop) == stop.size:
            # goal steer = steer, goal speed 0.0: no turn (steer - steer is +0.0 for a
            # finite angle, and clamps to +0.0), an alignment of 1.0
            wheels[0::2] = _wrapped(angle + 0.0)
            if not np.count_nonzero(now):  # 0.0 - (±0.0) + (±0.0) is 0.0: wheels at rest
                wheels[1::2] = 0.0
                return
            change = np.subtract(0.0, now)
            np.minimum(np.maximum(change, -accel, out=change), accel, out=change)
            change += now
            wheels[1::2] = np.minimum(np.maximum(change, -vmax, out=change), vmax, out=change)
            return
        # steps 2-3 (WheelController._choose_target)
        error = _wrapped(steer - angle)
        goal_speed = speed
        size = np.abs(error)
        wide = size >= _WIDE
        if np.count_nonzero(wide):  # a flip needs a wide error (the flip | tie & reverse)
            flip = size > _FLIP
            flip |= wide & (speed * now < 0.0)
            if np.count_nonzero(flip):
                turned = np.where(error > 0.0, error - math.pi, error + math.pi)
                error = np.where(flip, turned, error)
                goal_speed = np.where(flip, -speed, speed)
        goal_steer = angle + error
        if np.count_nonzero(stop):
            goal_steer = np.where(stop, angle, goal_steer)
            goal_speed = np.where(stop, 0.0, goal_speed)
        # steps 4-5
        error = goal_steer - angle
        limit = spec.max_steer_rate * dt
        turn = np.minimum(np.maximum(error, -limit), limit)
        left = error - turn
        tilted = left.reshape(-1).nonzero()[0]
        if tilted.size:  # cos(±0.0) is 1.0 and x * 1.0 is x: only misaligned wheels change
            alignment = np.ones_like(left)
            alignment.reshape(-1)[tilted] = list(map(math.cos, left.reshape(-1)[tilted].tolist()))
            goal_speed = np.where(alignment > 0.0, goal_speed * alignment, 0.0)
        change = goal_speed - now
        np.minimum(np.maximum(change, -accel, out=change), accel, out=change)
        change += now
        new_speed = np.minimum(np.maximum(change, -vmax, out=change), vmax, out=change)
        wheels[0::2] = _wrapped(angle + turn)
        wheels[1::2] = new_speed
