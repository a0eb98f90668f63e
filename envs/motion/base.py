"""The motion-model interface, its validation helpers, and groups of models.

:class:`MotionModel` is the interface every model implements, :class:`AnalyticMotion`
the base of the closed-form models, :class:`ObstacleGroup` (or :func:`compose`) stacks
several models into one. Units: metres, seconds.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from vo_gym.validation import check_finite_array, check_real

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
# several models as one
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
