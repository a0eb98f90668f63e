"""Irregular motion ("unknown intentions"): an Ornstein-Uhlenbeck acceleration process,
speed-limited and optionally reflected inside a box. Units: metres, seconds.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from envs.motion.base import (
    _SPEED_RTOL,
    MotionModel,
    _check_dt,
    _per_obstacle,
    _points,
    _readonly,
    _row_norms,
)
from vo_gym.validation import check_finite_array, check_int

# ---------------------------------------------------------------------------
# irregular ("unknown intentions")
# ---------------------------------------------------------------------------


class Irregular(MotionModel):
    """Random, unpredictable motion driven by an Ornstein-Uhlenbeck acceleration.

    Each acceleration component follows an OU process with mean 0, correlation time
    ``tau`` and stationary standard deviation ``accel_std`` (per component). A step
    of length dt uses its exact discretisation::

        a' = a·exp(-dt/tau) + accel_std·sqrt(1 - exp(-2 dt/tau))·ξ,   ξ ~ N(0, I)

    The velocity integrates the acceleration (trapezoid: v' = v + dt (a + a')/2) and
    is then limited to ``max_speed`` in norm; the position integrates the velocity
    exactly under a velocity that varies linearly over the step
    (p' = p + dt (v + v')/2). The path is therefore C^1 between reflections and the
    reported velocity is its true derivative; since the speed limit is a disc, the
    speed stays within ``max_speed`` during steps too. At t = 0 the acceleration is
    drawn from the stationary distribution N(0, accel_std^2).

    With ``bounds`` the obstacle's centre stays in the rectangle: a coordinate that
    leaves it is mirrored back across the wall and that component of velocity and
    acceleration flips sign (elastic reflection). Shrink the bounds by the radius in
    the env if the body, not only its centre, must stay inside.

    Randomness: ``reset(rng)`` stores ``rng`` and draws from it for the rest of the
    episode (the env hands in its ``np_random``). ``reset(None)`` (and construction)
    use a fresh ``numpy.random.default_rng(seed)``, so ``reset()`` replays the same
    trajectory every time. The global numpy random state is never used.

    Args:
        start: initial positions (n, 2) [m].
        velocity: initial velocities (n, 2) [m/s], speed within ``max_speed``.
        accel_std: stationary std of each acceleration component, scalar or (n,),
            in [0, inf) [m/s^2].
        tau: correlation time of the acceleration, scalar or (n,), in (0, inf) [s].
        max_speed: speed limit, scalar or (n,), in (0, inf) [m/s].
        bounds: ((xmin, ymin), (xmax, ymax)) [m] with xmin < xmax, ymin < ymax, and
            ``start`` inside; None for an unbounded plane.
        seed: seed of the generator used by ``reset(None)``, in [0, inf).
    """

    def __init__(
        self,
        start: ArrayLike,
        velocity: ArrayLike,
        accel_std: ArrayLike,
        tau: ArrayLike,
        max_speed: ArrayLike,
        bounds: ArrayLike | None = None,
        seed: int = 0,
    ) -> None:
        self._start = _points("start", start)
        n = self._start.shape[0]
        self._v_init = _points("velocity", velocity, n)
        self.accel_std = _per_obstacle("accel_std", accel_std, n, 0.0)
        self.tau = _per_obstacle("tau", tau, n, 0.0, low_open=True)
        self.speed_limits = _per_obstacle("max_speed", max_speed, n, 0.0, low_open=True)
        self.seed = check_int("seed", seed, 0)
        speed0 = _row_norms(self._v_init)
        too_fast = speed0 > self.speed_limits * (1.0 + _SPEED_RTOL)
        if too_fast.any():
            i = int(np.flatnonzero(too_fast)[0])
            raise ValueError(
                f"velocity[{i}] has speed {speed0[i]:g} m/s; the initial speed must be in "
                f"[0, max_speed] = [0, {self.speed_limits[i]:g}] m/s"
            )
        # within the tolerance: put the initial velocity exactly inside the limit
        self._v_init = _readonly(
            self._v_init * (self.speed_limits / np.maximum(speed0, self.speed_limits))[:, None]
        )
        self._lo, self._hi = self._check_bounds(bounds)
        if self._lo is not None:  # (n, 2) copies: same-shape comparisons are the cheapest
            self._lo2 = _readonly(np.tile(self._lo, (n, 1)))
            self._hi2 = _readonly(np.tile(self._hi, (n, 1)))
        self._limit_sq = _readonly(self.speed_limits**2)
        self._std_col = _readonly(self.accel_std[:, None])
        self._cached_dt = math.nan
        self._decay = np.ones((n, 2))  # exp(-dt/tau) for the cached dt
        self._noise = np.zeros((n, 2))  # accel_std * sqrt(1 - exp(-2 dt/tau))
        self._half_dt = np.zeros((n, 2))  # dt / 2 [s]
        self._max_speed = float(self.speed_limits.max())
        self.reset()

    def _check_bounds(
        self, bounds: ArrayLike | None
    ) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
        if bounds is None:
            return None, None
        box = check_finite_array("bounds", bounds, (2, 2))
        lo, hi = box[0].copy(), box[1].copy()
        if not (lo < hi).all():
            raise ValueError(
                "bounds must be ((xmin, ymin), (xmax, ymax)) with xmin < xmax and ymin < ymax, "
                f"got {box.tolist()}"
            )
        outside = ((self._start < lo) | (self._start > hi)).any(axis=1)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise ValueError(
                f"start[{i}] = {self._start[i].tolist()} must lie inside bounds {box.tolist()}"
            )
        return _readonly(lo), _readonly(hi)

    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """((xmin, ymin), (xmax, ymax)) [m], or None."""
        if self._lo is None:
            return None
        return (tuple(self._lo.tolist()), tuple(self._hi.tolist()))

    @property
    def max_speed(self) -> float:
        """Largest speed limit [m/s]."""
        return self._max_speed

    @property
    def accelerations(self) -> np.ndarray:
        """Current OU accelerations (n, 2) [m/s^2], read-only."""
        return self._acc

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Back to t = 0; draw from ``rng`` from now on (None: a fresh generator from ``seed``)."""
        if rng is None:
            rng = np.random.default_rng(self.seed)
        elif not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator or None, got {type(rng)!r}")
        self._rng = rng
        self._reset_clock()
        self._pos = self._start
        self._vel = self._v_init
        self._acc = _readonly(self._std_col * rng.standard_normal(self._start.shape))

    def step(self, dt: float) -> None:
        """Advance by ``dt`` > 0 [s]: OU step of the acceleration, then velocity, position."""
        dt = _check_dt(dt)
        if dt != self._cached_dt:
            shape = self._start.shape
            decay = np.exp(-dt / self.tau)
            noise = self.accel_std * np.sqrt(-np.expm1(-2.0 * dt / self.tau))
            self._decay = _readonly(np.repeat(decay[:, None], 2, axis=1))
            self._noise = _readonly(np.repeat(noise[:, None], 2, axis=1))
            self._half_dt = _readonly(np.full(shape, 0.5 * dt))
            self._cached_dt = dt
        acc = self._acc
        vel = self._vel
        half_dt = self._half_dt
        # acceleration: exact OU transition
        acc_new = self._rng.standard_normal(acc.shape)
        acc_new *= self._noise
        acc_new += acc * self._decay
        # velocity: trapezoid on the acceleration, then the speed limit
        vel_new = acc + acc_new
        vel_new *= half_dt
        vel_new += vel
        sq = vel_new * vel_new
        speed_sq = sq[:, 0] + sq[:, 1]
        if np.count_nonzero(speed_sq > self._limit_sq):
            with np.errstate(divide="ignore"):  # speed 0 -> inf -> no scaling
                scale = np.sqrt(np.minimum(self._limit_sq / speed_sq, 1.0))
            vel_new *= scale[:, None]
        # position: exact for a velocity linear over the step
        pos_new = vel + vel_new
        pos_new *= half_dt
        pos_new += self._pos
        if self._lo is not None:
            below = pos_new < self._lo2
            above = pos_new > self._hi2
            if np.count_nonzero(below) or np.count_nonzero(above):
                pos_new, vel_new, acc_new = self._reflect(pos_new, vel_new, acc_new, below, above)
        self._advance_clock(dt)
        acc_new.flags.writeable = False
        vel_new.flags.writeable = False
        pos_new.flags.writeable = False
        self._pos = pos_new
        self._vel = vel_new
        self._acc = acc_new

    def _reflect(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        acc: np.ndarray,
        below: np.ndarray,
        above: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mirror coordinates that left the box back inside; flip v and a along them."""
        lo, hi = self._lo2, self._hi2
        pos = np.where(below, 2.0 * lo - pos, np.where(above, 2.0 * hi - pos, pos))
        pos = np.clip(pos, lo, hi)  # only bites for a step longer than the box is wide
        flip = below | above
        return pos, np.where(flip, -vel, vel), np.where(flip, -acc, acc)
