"""Straight-line kinematics: constant velocity and constant acceleration (optionally
speed-limited). Units: metres, seconds.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from envs.motion.base import (
    _SPEED_RTOL,
    AnalyticMotion,
    _per_obstacle,
    _points,
    _readonly,
    _row_norms,
)
from vo_gym.validation import check_real

# ---------------------------------------------------------------------------
# constant velocity
# ---------------------------------------------------------------------------


class ConstantVelocity(AnalyticMotion):
    """Straight lines at constant velocity: p(t) = start + velocity * t.

    Args:
        start: initial positions (n, 2) [m].
        velocity: velocities (n, 2) [m/s].
    """

    def __init__(self, start: ArrayLike, velocity: ArrayLike) -> None:
        self._start = _points("start", start)
        self._v = _points("velocity", velocity, self._start.shape[0])
        self._max_speed = float(_row_norms(self._v).max())
        self._init_state()

    @property
    def max_speed(self) -> float:
        """Largest obstacle speed [m/s] (constant in time)."""
        return self._max_speed

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pos = self._v * t
        pos += self._start  # start + v t, one array fewer (sums commute: same bits)
        return pos, self._v


# ---------------------------------------------------------------------------
# constant acceleration, optionally speed-limited
# ---------------------------------------------------------------------------


class ConstantAcceleration(AnalyticMotion):
    """Constant acceleration from an initial velocity, optionally until a speed limit.

    Without a speed limit: p(t) = p0 + v0 t + a t^2 / 2, v(t) = v0 + a t. The speed
    then grows without bound, so :attr:`max_speed` is the largest speed reached up to
    ``horizon`` [s]: max(|v0|, |v0 + a horizon|) (|v0 + a t| is convex in t, so its
    maximum on [0, horizon] is at an end). It is a valid bound only for episodes no
    longer than ``horizon``.

    With ``max_speed`` (v_max, scalar or per obstacle): each obstacle accelerates
    until its speed reaches v_max, then keeps the velocity it has at that moment.
    The saturation time t_s is the positive root of |v0 + a t|^2 = v_max^2,

        t_s = (v_max^2 - |v0|^2) / (v0·a + sqrt((v0·a)^2 + |a|^2 (v_max^2 - |v0|^2)))

    (the form without cancellation for v0·a >= 0; for v0·a < 0 the equivalent
    (sqrt(...) - v0·a) / |a|^2 is used), and t_s = inf when a = 0. With
    tau = min(t, t_s): v(t) = v0 + a tau and p(t) = p0 + v0 tau + a tau^2 / 2 +
    v(t) (t - tau). The initial speed must not exceed v_max.

    Args:
        start: initial positions (n, 2) [m].
        velocity: initial velocities v0 (n, 2) [m/s].
        acceleration: accelerations a (n, 2) [m/s^2].
        max_speed: speed limit v_max, scalar or (n,), in (0, inf) [m/s]; None for none.
        horizon: episode length over which :attr:`max_speed` bounds the speed when
            there is no limit, in (0, inf) [s]; ignored when ``max_speed`` is given.
    """

    def __init__(
        self,
        start: ArrayLike,
        velocity: ArrayLike,
        acceleration: ArrayLike,
        max_speed: ArrayLike | None = None,
        horizon: float = 60.0,
    ) -> None:
        self._start = _points("start", start)
        n = self._start.shape[0]
        self._v0 = _points("velocity", velocity, n)
        self._a = _points("acceleration", acceleration, n)
        self._half_a = _readonly(0.5 * self._a)
        self.horizon = check_real("horizon", horizon, 0.0, math.inf, low_open=True, high_open=True)
        speed0 = _row_norms(self._v0)
        accel_sq = np.einsum("ij,ij->i", self._a, self._a)
        if max_speed is None:
            self._limits = None
            t_sat = np.full(n, math.inf)
            bound = np.maximum(speed0, _row_norms(self._v0 + self._a * self.horizon))
        else:
            limits = _per_obstacle("max_speed", max_speed, n, 0.0, math.inf, low_open=True)
            too_fast = speed0 > limits * (1.0 + _SPEED_RTOL)
            if too_fast.any():
                i = int(np.flatnonzero(too_fast)[0])
                raise ValueError(
                    f"velocity[{i}] has speed {speed0[i]:g} m/s; the initial speed must be in "
                    f"[0, max_speed] = [0, {limits[i]:g}] m/s"
                )
            self._limits = limits
            t_sat = self._saturation_times(limits, speed0, accel_sq)
            bound = np.where(accel_sq > 0.0, np.maximum(limits, speed0), speed0)
        self._t_sat = _readonly(t_sat)
        self._max_speed = float(bound.max())
        # precomputed pieces for the two pure regimes (all before / all after saturation)
        self._t_first_sat = float(t_sat.min())
        self._t_last_sat = float(t_sat.max())
        self._t_sat2 = _readonly(np.repeat(t_sat[:, None], 2, axis=1))
        if math.isfinite(self._t_last_sat):
            ts = self._t_sat2
            v_sat = self._v0 + self._a * ts
            p_sat = self._start + (self._v0 + self._half_a * ts) * ts
            self._v_sat = _readonly(v_sat)
            self._p_sat_shift = _readonly(p_sat - v_sat * ts)  # p(t) = this + v_sat t
        self._init_state()

    def _saturation_times(
        self, limits: np.ndarray, speed0: np.ndarray, accel_sq: np.ndarray
    ) -> np.ndarray:
        """Per obstacle, the first t >= 0 at which |v0 + a t| = v_max (inf if a = 0)."""
        va = np.einsum("ij,ij->i", self._v0, self._a)
        room = np.maximum(limits**2 - speed0**2, 0.0)  # v_max^2 - |v0|^2 >= 0
        root = np.sqrt(va**2 + accel_sq * room)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t_pos = room / (va + root)  # v0·a >= 0: no cancellation
            t_neg = (root - va) / accel_sq  # v0·a < 0: no cancellation
        t_sat = np.where(va >= 0.0, t_pos, t_neg)
        t_sat = np.where(accel_sq > 0.0, t_sat, math.inf)
        # 0/0: already at the limit and accelerating at right angles -> saturated at once
        return np.where(np.isnan(t_sat), 0.0, t_sat)

    @property
    def max_speed(self) -> float:
        """Speed bound [m/s]: the speed limit, or without one the top speed up to ``horizon``."""
        return self._max_speed

    @property
    def saturation_time(self) -> np.ndarray:
        """Per obstacle, the time at which the speed limit is reached (n,) [s]; inf if never."""
        return self._t_sat

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if t <= self._t_first_sat:  # every obstacle still accelerating
            return self._start + (self._v0 + self._half_a * t) * t, self._v0 + self._a * t
        if t >= self._t_last_sat:  # every obstacle at its limit
            return self._p_sat_shift + self._v_sat * t, self._v_sat
        tau = np.minimum(self._t_sat2, t)
        vel = self._v0 + self._a * tau
        pos = self._start + (self._v0 + self._half_a * tau) * tau + vel * (t - tau)
        return pos, vel
