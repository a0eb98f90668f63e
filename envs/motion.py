"""Obstacle motion models: how the moving obstacles of the vo-gym worlds move.

Every model moves a batch of ``n`` obstacles (obstacles on axis 0) and exposes the
same small interface, :class:`MotionModel`::

    model.reset(rng)          # back to t = 0 (rng: numpy Generator, used by random models)
    model.step(dt)            # advance by dt [s]
    model.positions           # (n, 2) [m], read-only
    model.velocities          # (n, 2) [m/s], the true time derivative of the motion
    model.max_speed           # bound on |velocity| over the whole episode [m/s]

The env reads ``positions``/``velocities`` after each step and uses ``max_speed`` to
choose physics substeps, so a fast obstacle cannot tunnel through the robot. The
arrays are read-only and never modified once returned (a step replaces them), so the
env may keep the previous step's arrays (e.g. to interpolate between them in its
substeps) without copying.

Analytic models (:class:`ConstantVelocity`, :class:`ConstantAcceleration`,
:class:`SCurve`, :class:`WaypointPatrol`, :class:`Replay`) evaluate a closed form at
the current time, so stepping never drifts: after ``k`` steps of a constant ``dt``
the clock reads exactly ``k * dt`` and the state equals :meth:`AnalyticMotion.state_at`
at that time. :class:`Irregular` integrates a random process; all of its randomness
comes from the ``numpy.random.Generator`` given to :meth:`Irregular.reset` (never
numpy's global state). :class:`ObstacleGroup` (or :func:`compose`) stacks several
models into one.

Radii, collision shapes and spawning are the env's business, not this module's.

Units: metres, seconds, radians.
"""

from __future__ import annotations

import abc
import bisect
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vo_gym.validation import check_finite_array, check_int, check_real

__all__ = [
    "AnalyticMotion",
    "ConstantAcceleration",
    "ConstantVelocity",
    "Irregular",
    "MotionModel",
    "ObstacleGroup",
    "Replay",
    "SCurve",
    "WaypointPatrol",
    "compose",
]

logger = logging.getLogger(__name__)

_SPEED_RTOL = 1e-9  # relative slack when comparing a given speed to its limit [-]


# ---------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------


def _readonly(arr: np.ndarray) -> np.ndarray:
    """Mark ``arr`` read-only and return it."""
    arr.flags.writeable = False
    return arr


def _points(name: str, value: Any, n: int | None = None) -> np.ndarray:
    """A finite float array of shape (n, 2), copied and read-only; n >= 1."""
    arr = check_finite_array(name, value, (n, 2)).copy()
    if arr.shape[0] == 0:
        raise ValueError(f"{name} must hold at least one obstacle, got shape {arr.shape}")
    return _readonly(arr)


def _per_obstacle(
    name: str,
    value: Any,
    n: int,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
) -> np.ndarray:
    """A scalar or (n,) array as a finite read-only (n,) float array within [low, high]."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = check_finite_array(name, arr, (n,)).copy()
    bad = (arr <= low if low_open else arr < low) | (arr > high)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        check_real(f"{name}[{i}]", arr[i], low, high, low_open=low_open)  # raises
    return _readonly(arr)


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not 0.0 < dt < math.inf:
        raise ValueError(f"dt must be in (0, inf) [s], got {dt!r}")
    return dt


def _check_time(t: float) -> float:
    t = float(t)
    if not 0.0 <= t < math.inf:
        raise ValueError(f"t must be in [0, inf) [s], got {t!r}")
    return t


def _row_norms(v: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row of an (n, 2) array."""
    return np.hypot(v[:, 0], v[:, 1])


# ---------------------------------------------------------------------------
# the interface
# ---------------------------------------------------------------------------


class MotionModel(abc.ABC):
    """A batch of ``n`` obstacles that move on their own clock.

    Subclasses keep their state in ``_t`` [s], ``_pos`` (n, 2) [m] and ``_vel``
    (n, 2) [m/s]; the clock is advanced by :meth:`_advance_clock`, which makes the
    time after ``k`` steps of one ``dt`` exactly ``k * dt`` (no summation drift).
    """

    _t: float
    _pos: np.ndarray
    _vel: np.ndarray

    def _reset_clock(self) -> None:
        self._t = 0.0
        self._clock_t0 = 0.0  # time at which the current run of equal dt began [s]
        self._clock_dt = math.nan  # that dt [s]
        self._clock_k = 0  # steps taken in that run

    def _advance_clock(self, dt: float) -> float:
        """Advance the clock by ``dt`` [s] and return the new time [s]."""
        if dt != self._clock_dt:
            self._clock_t0 = self._t
            self._clock_dt = dt
            self._clock_k = 0
        self._clock_k += 1
        self._t = self._clock_t0 + self._clock_k * dt
        return self._t

    @property
    def n(self) -> int:
        """Number of obstacles this model moves."""
        return self._pos.shape[0]

    @property
    def t(self) -> float:
        """Time since the last reset [s]."""
        return self._t

    @property
    def positions(self) -> np.ndarray:
        """Current positions (n, 2) [m], read-only."""
        return self._pos

    @property
    def velocities(self) -> np.ndarray:
        """Current velocities (n, 2) [m/s], read-only: the time derivative of the motion."""
        return self._vel

    @property
    @abc.abstractmethod
    def max_speed(self) -> float:
        """Upper bound on every obstacle's speed over the whole episode [m/s]."""

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Return to t = 0. ``rng`` is the only source of randomness (if the model has any)."""

    @abc.abstractmethod
    def step(self, dt: float) -> None:
        """Advance the motion by ``dt`` > 0 [s]."""

    def __repr__(self) -> str:
        try:
            return f"{type(self).__name__}(n={self.n}, t={self.t:.6g})"
        except AttributeError:  # not fully constructed
            return f"{type(self).__name__}(<uninitialised>)"


class AnalyticMotion(MotionModel):
    """A model whose state is a closed-form function of time.

    Subclasses implement :meth:`_state_at`; stepping evaluates it at the new time,
    so there is no drift and :meth:`reset` returns exactly to the start. ``reset``
    accepts an ``rng`` for interface compatibility and ignores it (these models are
    deterministic; randomised starts are the scenario's business).
    """

    def _init_state(self) -> None:
        """Call at the end of a subclass ``__init__``, once ``_state_at`` can run."""
        self.reset()

    @abc.abstractmethod
    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 2) [m] and velocities (n, 2) [m/s] at time ``t`` >= 0 [s]."""

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 2) [m] and velocities (n, 2) [m/s] at time ``t`` in [0, inf) [s].

        Does not change the model's state.
        """
        pos, vel = self._state_at(_check_time(t))
        return np.array(pos), np.array(vel)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Return to t = 0; ``rng`` is ignored (the motion is deterministic)."""
        self._reset_clock()
        self._set_state(*self._state_at(0.0))

    def step(self, dt: float) -> None:
        """Advance by ``dt`` > 0 [s] and evaluate the closed form at the new time."""
        t = self._advance_clock(_check_dt(dt))
        self._set_state(*self._state_at(t))

    def _set_state(self, pos: np.ndarray, vel: np.ndarray) -> None:
        if pos.flags.writeable:
            pos.flags.writeable = False
        if vel.flags.writeable:
            vel.flags.writeable = False
        self._pos = pos
        self._vel = vel


# ---------------------------------------------------------------------------
# 1. constant velocity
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
        return self._start + self._v * t, self._v


# ---------------------------------------------------------------------------
# 2. constant acceleration, optionally speed-limited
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


# ---------------------------------------------------------------------------
# 3. S-curve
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
        state += self._gain4 * np.sin(self._omega4 * t + self._shift4)
        state.flags.writeable = False
        return state[:, :2], state[:, 2:]


# ---------------------------------------------------------------------------
# 4. waypoint patrol
# ---------------------------------------------------------------------------


class WaypointPatrol(AnalyticMotion):
    """Piecewise-linear patrol through waypoints at constant speed.

    Obstacle i starts at arc length ``start_distance[i]`` along its route (0: at its
    first waypoint) and moves at ``speed[i]``, so at time t it has travelled
    s = start_distance + speed·t.

    - ``loop=True``: the route is closed, w_0 → … → w_{m-1} → w_0, and repeats
      (period L/speed, L the closed route's length). If the last waypoint equals the
      first, the route is already closed and no extra segment is added.
    - ``loop=False``: ping-pong, w_0 → … → w_{m-1} → … → w_0 and again (period
      2L/speed, L the open route's length); the velocity reverses at the ends.

    The position is a closed form of t: s modulo the cycle length gives the distance
    along the (for ping-pong: unfolded, out-and-back) route, and the segment is the
    one whose cumulative arc-length interval holds it (a row-wise ``searchsorted``,
    vectorised over obstacles; the current segments are cached and only searched
    again when an obstacle leaves one). The velocity is speed times the segment's
    unit direction; it jumps at the corners, where the motion has no derivative, and
    there the segment being entered is used.

    Args:
        waypoints: one (m_i, 2) array per obstacle [m], m_i >= 2, no two consecutive
            points equal.
        speed: patrol speed, scalar or (n,), in (0, inf) [m/s].
        loop: closed loop (True) or ping-pong (False).
        start_distance: initial arc length along the route, scalar or (n,), in
            [0, inf) [m].
    """

    def __init__(
        self,
        waypoints: Sequence[ArrayLike],
        speed: ArrayLike,
        loop: bool = True,
        start_distance: ArrayLike = 0.0,
    ) -> None:
        self.loop = bool(loop)
        routes = self._routes(waypoints, self.loop)
        n = len(routes)
        self.speed = _per_obstacle("speed", speed, n, 0.0, low_open=True)
        self.start_distance = _per_obstacle("start_distance", start_distance, n, 0.0)
        n_seg = max(len(r) - 1 for r in routes)
        seg_start = np.zeros((n, n_seg, 2))  # first point of each segment [m]
        seg_unit = np.zeros((n, n_seg, 2))  # unit direction of each segment
        seg_s0 = np.full((n, n_seg), math.inf)  # arc length where each segment starts [m]
        seg_s1 = np.full((n, n_seg), math.inf)  # ... and ends; inf for the last one [m]
        cycle = np.empty(n)  # arc length of one full cycle [m]
        for i, pts in enumerate(routes):
            d = np.diff(pts, axis=0)
            seg_len = _row_norms(d)
            k = len(seg_len)
            cum = np.concatenate(([0.0], np.cumsum(seg_len)))
            seg_start[i, :k] = pts[:-1]
            seg_unit[i, :k] = d / seg_len[:, None]
            seg_s0[i, :k] = cum[:-1]
            seg_s1[i, : k - 1] = cum[1:-1]
            cycle[i] = cum[-1]
        self._n_seg = n_seg
        self._seg_start = _readonly(seg_start.reshape(n * n_seg, 2))
        self._seg_unit = _readonly(seg_unit.reshape(n * n_seg, 2))
        self._seg_s0 = _readonly(seg_s0.reshape(n * n_seg))
        self._seg_s1 = _readonly(seg_s1.reshape(n * n_seg))
        self._breaks = _readonly(seg_s0[:, 1:].copy())  # interior breakpoints, inf-padded
        self._row_offset = _readonly(np.arange(n) * n_seg)
        self._cycle = _readonly(cycle)
        self._length = _readonly(cycle if self.loop else 0.5 * cycle)
        # per-obstacle scalars repeated over both columns: no broadcasting when stepping
        self._speed2 = _readonly(np.repeat(self.speed[:, None], 2, axis=1))
        self._s_init2 = _readonly(np.repeat(self.start_distance[:, None], 2, axis=1))
        self._cycle2 = _readonly(np.repeat(cycle[:, None], 2, axis=1))
        self._max_speed = float(self.speed.max())
        self._locate(np.remainder(self.start_distance, cycle))
        self._init_state()

    @staticmethod
    def _routes(waypoints: Sequence[ArrayLike], loop: bool) -> list[np.ndarray]:
        """Per obstacle, the polyline walked in one cycle (closed, or out and back)."""
        if isinstance(waypoints, np.ndarray) and waypoints.ndim == 2:
            raise ValueError(
                "waypoints must be a list of (m_i, 2) arrays, one per obstacle, "
                f"got a single array of shape {waypoints.shape}"
            )
        routes = []
        for i, w in enumerate(waypoints):
            pts = check_finite_array(f"waypoints[{i}]", w, (None, 2))
            if pts.shape[0] < 2:
                raise ValueError(
                    f"waypoints[{i}] must hold at least 2 points, got shape {pts.shape}"
                )
            same = np.all(pts[1:] == pts[:-1], axis=1)
            if same.any():
                j = int(np.flatnonzero(same)[0])
                raise ValueError(
                    f"waypoints[{i}] has a zero-length segment: points {j} and {j + 1} "
                    f"are both {pts[j].tolist()}"
                )
            if loop:
                if np.any(pts[-1] != pts[0]):
                    pts = np.vstack((pts, pts[:1]))
                elif pts.shape[0] == 2:
                    raise ValueError(
                        f"waypoints[{i}] is a closed loop of a single point {pts[0].tolist()}"
                    )
            else:
                pts = np.vstack((pts, pts[-2::-1]))  # out and back
            routes.append(pts)
        if not routes:
            raise ValueError("waypoints must hold at least one route, got an empty sequence")
        return routes

    def _locate(self, s: np.ndarray) -> None:
        """Find each obstacle's segment for arc lengths ``s`` (n,) in [0, cycle) and cache it."""
        seg = np.count_nonzero(self._breaks <= s[:, None], axis=1)
        flat = self._row_offset + seg
        unit = self._seg_unit.take(flat, axis=0)
        self._cur_start = self._seg_start.take(flat, axis=0)
        self._cur_unit = unit
        self._cur_vel = _readonly(unit * self._speed2)
        self._cur_s0 = np.repeat(self._seg_s0.take(flat)[:, None], 2, axis=1)
        self._cur_s1 = np.repeat(self._seg_s1.take(flat)[:, None], 2, axis=1)

    @property
    def route_length(self) -> np.ndarray:
        """Length of each route (n,) [m]: the closed route (loop) or one way (ping-pong)."""
        return self._length

    @property
    def period(self) -> np.ndarray:
        """Time of one full cycle (n,) [s]: L/speed (loop) or 2L/speed (ping-pong)."""
        return self._cycle / self.speed

    @property
    def max_speed(self) -> float:
        """Largest patrol speed [m/s]."""
        return self._max_speed

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s = np.remainder(self._s_init2 + self._speed2 * t, self._cycle2)  # both columns equal
        if np.count_nonzero(s < self._cur_s0) or np.count_nonzero(s >= self._cur_s1):
            self._locate(s[:, 0])
        pos = self._cur_start + self._cur_unit * (s - self._cur_s0)
        return pos, self._cur_vel


# ---------------------------------------------------------------------------
# 5. irregular ("unknown intentions")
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


# ---------------------------------------------------------------------------
# 6. replay of a recorded trajectory
# ---------------------------------------------------------------------------


class Replay(AnalyticMotion):
    """Replay of recorded trajectories, linearly interpolated in time.

    ``time`` is on the model's clock (t = 0 at reset). Between samples the position
    and the velocity are each interpolated linearly. When ``velocities`` is None it
    is derived from the positions with ``np.gradient(positions, time, axis=0,
    edge_order=2)`` (second order, non-uniform times; first order when T = 2), so on a
    smooth recording it follows the recorded motion's derivative (exactly, for a
    quadratic one) rather than the slope of the linear interpolant.

    Outside the recording the obstacle stands still: for t < time[0] it holds the
    first position and for t >= time[-1] the last, with zero velocity in both. The
    velocity is right-continuous: at t = time[0] it is velocities[0].

    :attr:`max_speed` bounds both the reported speed (the largest sample speed, since
    interpolation stays within it) and the speed of the interpolated position (the
    largest segment speed |Δp|/Δt).

    Args:
        time: sample times (T,) [s], finite, strictly increasing, T >= 2.
        positions: (T, n, 2) [m].
        velocities: (T, n, 2) [m/s] or None (derived from positions).
    """

    def __init__(
        self,
        time: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike | None = None,
    ) -> None:
        tm = check_finite_array("time", time, (None,)).copy()
        n_t = tm.shape[0]
        if n_t < 2:
            raise ValueError(f"time must hold at least 2 samples, got shape {tm.shape}")
        steps = np.diff(tm)
        if not (steps > 0.0).all():
            k = int(np.flatnonzero(~(steps > 0.0))[0]) + 1
            raise ValueError(
                f"time must be strictly increasing; time[{k}] = {float(tm[k])!r} is not greater "
                f"than time[{k - 1}] = {float(tm[k - 1])!r}"
            )
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim != 3 or pos.shape[0] != n_t or pos.shape[2] != 2 or pos.shape[1] < 1:
            raise ValueError(
                f"positions must have shape (T, n, 2) = ({n_t}, n, 2) with T = len(time) and "
                f"n >= 1, got {pos.shape}"
            )
        pos = check_finite_array("positions", pos).copy()
        n = pos.shape[1]
        self._given_velocities = velocities is not None
        if velocities is None:
            vel = np.gradient(pos, tm, axis=0, edge_order=2 if n_t >= 3 else 1)
        else:
            vel = np.asarray(velocities, dtype=np.float64)
            if vel.shape != pos.shape:
                raise ValueError(
                    f"velocities must have shape (T, n, 2) = ({n_t}, {n}, 2), got {vel.shape}"
                )
            vel = check_finite_array("velocities", vel).copy()
        self._time = _readonly(tm)
        self._time_list = tm.tolist()
        self._samples_pos = _readonly(pos)
        self._samples_vel = _readonly(vel)
        self._dpos = _readonly(np.diff(pos, axis=0))  # (T-1, n, 2)
        self._dvel = _readonly(np.diff(vel, axis=0))
        self._dt = steps.tolist()
        self._zero = _readonly(np.zeros((n, 2)))
        sample_speed = float(np.hypot(vel[..., 0], vel[..., 1]).max())
        seg_speed = float((np.hypot(self._dpos[..., 0], self._dpos[..., 1]) / steps[:, None]).max())
        self._max_speed = max(sample_speed, seg_speed)
        self._init_state()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Replay:
        """Build from a mapping with keys ``time``, ``positions`` and optionally ``velocities``.

        Other keys (e.g. radii or a seed saved alongside) are ignored.
        """
        missing = [k for k in ("time", "positions") if k not in data]
        if missing:
            raise ValueError(
                f"replay data is missing keys {missing}; expected 'time', 'positions' and "
                f"optionally 'velocities', got keys {sorted(data)}"
            )
        return cls(data["time"], data["positions"], data.get("velocities"))

    @classmethod
    def from_npz(cls, path: str | PathLike[str]) -> Replay:
        """Load a recording saved with :meth:`to_npz` (or any ``.npz`` with the same keys)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"replay file not found: {str(path)!r}")
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise ValueError(f"replay file {str(path)!r} is not an .npz archive")
            arrays = {key: data[key] for key in data.files}
        logger.debug("loaded replay %s with keys %s", path, sorted(arrays))
        return cls.from_dict(arrays)

    def to_dict(self) -> dict[str, np.ndarray]:
        """The recording as arrays (``velocities`` only if they were given, not derived)."""
        out = {"time": self._time.copy(), "positions": self._samples_pos.copy()}
        if self._given_velocities:
            out["velocities"] = self._samples_vel.copy()
        return out

    def to_npz(self, path: str | PathLike[str]) -> None:
        """Save the recording to ``path`` exactly as named (no ``.npz`` suffix is added)."""
        with open(path, "wb") as fh:
            np.savez(fh, **self.to_dict())

    @property
    def time(self) -> np.ndarray:
        """Sample times (T,) [s]."""
        return self._time

    @property
    def duration(self) -> float:
        """Time of the last sample [s]; from then on the obstacles stand still."""
        return self._time_list[-1]

    @property
    def max_speed(self) -> float:
        """Bound on reported and interpolated speed over the recording [m/s]."""
        return self._max_speed

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        times = self._time_list
        if t < times[0]:
            return self._samples_pos[0], self._zero
        if t >= times[-1]:
            return self._samples_pos[-1], self._zero
        i = bisect.bisect_right(times, t) - 1  # times[i] <= t < times[i + 1]
        w = (t - times[i]) / self._dt[i]
        pos = self._samples_pos[i] + w * self._dpos[i]
        vel = self._samples_vel[i] + w * self._dvel[i]
        return pos, vel


# ---------------------------------------------------------------------------
# 7. several models as one
# ---------------------------------------------------------------------------


class ObstacleGroup(MotionModel):
    """Several motion models seen as one batch of N = sum of their n obstacles.

    Rows follow the order of ``models`` (see :attr:`slices`). ``reset(rng)`` resets
    every member, in order, with the same ``rng``; ``step(dt)`` steps each member.
    Step the members only through the group: the stacked arrays are rebuilt lazily
    after each group step. An empty group is allowed (N = 0, max_speed 0).

    Args:
        models: the member models.
    """

    def __init__(self, models: Iterable[MotionModel]) -> None:
        self._models = tuple(models)
        for i, m in enumerate(self._models):
            if not isinstance(m, MotionModel):
                raise TypeError(f"models[{i}] must be a MotionModel, got {type(m).__name__}")
        slices = []
        start = 0
        for m in self._models:
            slices.append(slice(start, start + m.n))
            start += m.n
        self._slices = tuple(slices)
        self._n = start
        self._reset_clock()
        self._invalidate()

    def _invalidate(self) -> None:
        self._pos = None
        self._vel = None

    @property
    def models(self) -> tuple[MotionModel, ...]:
        """The member models, in row order."""
        return self._models

    @property
    def slices(self) -> tuple[slice, ...]:
        """Rows of :attr:`positions` belonging to each member."""
        return self._slices

    @property
    def n(self) -> int:
        """Total number of obstacles N."""
        return self._n

    @property
    def positions(self) -> np.ndarray:
        """Stacked positions (N, 2) [m], read-only."""
        if self._pos is None:
            self._pos = self._stack([m.positions for m in self._models])
        return self._pos

    @property
    def velocities(self) -> np.ndarray:
        """Stacked velocities (N, 2) [m/s], read-only."""
        if self._vel is None:
            self._vel = self._stack([m.velocities for m in self._models])
        return self._vel

    @staticmethod
    def _stack(parts: list[np.ndarray]) -> np.ndarray:
        if len(parts) == 1:
            return parts[0]
        if not parts:
            return _readonly(np.zeros((0, 2)))
        return _readonly(np.concatenate(parts, axis=0))

    @property
    def max_speed(self) -> float:
        """Largest member bound [m/s] (0 for an empty group)."""
        return max((m.max_speed for m in self._models), default=0.0)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Reset every member with ``rng`` (in order) and the group clock."""
        for m in self._models:
            m.reset(rng)
        self._reset_clock()
        self._invalidate()

    def step(self, dt: float) -> None:
        """Step every member by ``dt`` > 0 [s]."""
        dt = _check_dt(dt)
        for m in self._models:
            m.step(dt)
        self._advance_clock(dt)
        self._invalidate()


def compose(models: Iterable[MotionModel]) -> ObstacleGroup:
    """Stack ``models`` into one :class:`ObstacleGroup`."""
    return ObstacleGroup(models)
