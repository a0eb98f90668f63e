"""S-curve motion: travel along a line while swaying sinusoidally to either side.
Units: metres, seconds, radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from envs.motion.base import (
    AnalyticMotion,
    _per_obstacle,
    _points,
    _readonly,
    _row_norms,
)
from vo_gym.validation import check_finite_array

# ---------------------------------------------------------------------------
# S-curve
# ---------------------------------------------------------------------------


class SCurve(AnalyticMotion):
    """Travel along a straight line while swaying sinusoidally to either side.

    With u the unit travel direction and n̂ = (-u_y, u_x) its left normal::

        p(t) = start + u·speed·t + n̂·A·(sin(2πt/T + φ) - sin φ)
        v(t) = u·speed + n̂·A·(2π/T)·cos(2πt/T + φ)

    so p(0) = start (to rounding), the along-track coordinate is speed·t and the lateral offset
    from the line through ``start`` stays within [-2A, 2A].
    :attr:`max_speed` = max sqrt(speed^2 + (2πA/T)^2).

    Args:
        start: initial positions (n, 2) [m].
        heading: travel directions: (n,) angles [rad], or (n, 2) non-zero vectors
            (normalised here).
        speed: along-track speed, scalar or (n,), in [0, inf) [m/s].
        amplitude: sway amplitude A, scalar or (n,), in [0, inf) [m].
        period: sway period T, scalar or (n,), in (0, inf) [s].
        phase: sway phase φ at t = 0, scalar or (n,) [rad].
    """

    def __init__(
        self,
        start: ArrayLike,
        heading: ArrayLike,
        speed: ArrayLike,
        amplitude: ArrayLike,
        period: ArrayLike,
        phase: ArrayLike = 0.0,
    ) -> None:
        self._start = _points("start", start)
        n = self._start.shape[0]
        self._u = self._directions(heading, n)
        self.speed = _per_obstacle("speed", speed, n, 0.0)
        self.amplitude = _per_obstacle("amplitude", amplitude, n, 0.0)
        self.period = _per_obstacle("period", period, n, 0.0, low_open=True)
        self.phase = _per_obstacle("phase", phase, n)
        normal = np.column_stack((-self._u[:, 1], self._u[:, 0]))
        omega = 2.0 * np.pi / self.period  # [rad/s]
        travel = self._u * self.speed[:, None]  # [m/s]
        sway = normal * self.amplitude[:, None]  # [m]
        origin = self._start - sway * np.sin(self.phase)[:, None]  # [m]
        # Position and velocity are evaluated together as one (n, 4) array [p | v], using
        # cos x = sin(x + π/2):  [p | v] = base + drift t + gain sin(ω t + shift).
        zeros = np.zeros_like(travel)
        self._base4 = _readonly(np.hstack((origin, travel)))
        self._drift4 = _readonly(np.hstack((travel, zeros)))
        self._gain4 = _readonly(np.hstack((sway, sway * omega[:, None])))
        self._omega4 = _readonly(np.repeat(omega[:, None], 4, axis=1))
        shift = np.repeat(self.phase[:, None], 4, axis=1)
        shift[:, 2:] += 0.5 * np.pi
        self._shift4 = _readonly(shift)
        self._max_speed = float(np.hypot(self.speed, self.amplitude * omega).max())
        self._init_state()

    @staticmethod
    def _directions(heading: ArrayLike, n: int) -> np.ndarray:
        arr = np.asarray(heading, dtype=np.float64)
        if arr.ndim == 2:
            vec = check_finite_array("heading", arr, (n, 2))
            norm = _row_norms(vec)
            if (norm <= 0.0).any():
                i = int(np.flatnonzero(norm <= 0.0)[0])
                raise ValueError(f"heading[{i}] must be a non-zero direction vector, got (0, 0)")
            return _readonly(vec / norm[:, None])
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        angle = check_finite_array("heading", arr, (n,))
        return _readonly(np.column_stack((np.cos(angle), np.sin(angle))))

    @property
    def direction(self) -> np.ndarray:
        """Unit travel directions (n, 2)."""
        return self._u

    @property
    def max_speed(self) -> float:
        """max over obstacles of sqrt(speed^2 + (2πA/T)^2) [m/s]."""
        return self._max_speed

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        state = self._drift4 * t
        state += self._base4
        sway = self._omega4 * t
        sway += self._shift4
        np.sin(sway, out=sway)
        sway *= self._gain4  # gain·sin(ω t + shift), in place (products commute: same bits)
        state += sway
        state.flags.writeable = False
        return state[:, :2], state[:, 2:]
