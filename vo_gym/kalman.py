"""The constant-acceleration Kalman model of an obstacle, from filterpy's building blocks.

State ``(x, y, vx, vy, ax, ay)`` [m, m/s, m/s^2], world frame; measurement
``(x, y, vx, vy)``; transition over ``dt`` with constant acceleration; process noise of
continuous white jerk (filterpy's ``Q_continuous_white_noise``). :func:`propagators`
precomputes F^k and the accumulated noise over a horizon, the numbers k filterpy
``predict()`` calls produce, for vectorized forecasts (:mod:`vo_gym.prediction`).
:func:`batch_predict` and :func:`batch_update` run filterpy's ``predict()`` and
``update()`` equations for a stack of filters at once (same operations in the same order,
so the same numbers bit for bit; ``tests/test_prediction.py`` checks them against
filterpy's own methods).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from vo_gym.validation import check_real

__all__ = [
    "DIM_X",
    "DIM_Z",
    "CovarianceSchedule",
    "batch_gain",
    "batch_predict",
    "batch_update",
    "ca_process_noise",
    "ca_transition",
    "forecast_covariances",
    "horizon_weights",
    "largest_std",
    "make_ca_filter",
    "propagators",
]

DIM_X = 6
"""State size: x, y [m], vx, vy [m/s], ax, ay [m/s^2]."""

DIM_Z = 4
"""Measurement size: x, y [m], vx, vy [m/s]."""

_MEASURE = np.hstack([np.eye(DIM_Z), np.zeros((DIM_Z, 2))])
"""Measurement matrix H: picks position and velocity out of the state."""


def ca_transition(dt: float) -> np.ndarray:
    """Constant-acceleration transition F (6, 6) over ``dt`` [s], state (x, y, vx, vy, ax, ay)."""
    i2 = np.eye(2)
    return np.block(
        [
            [i2, dt * i2, 0.5 * dt * dt * i2],
            [0 * i2, i2, dt * i2],
            [0 * i2, 0 * i2, i2],
        ]
    )


def ca_process_noise(dt: float, process_noise: float) -> np.ndarray:
    """Process noise Q (6, 6) of white jerk with spectral density ``process_noise`` [m^2/s^5]."""
    return Q_continuous_white_noise(
        dim=3, dt=dt, spectral_density=process_noise, block_size=2, order_by_dim=False
    )


def make_ca_filter(
    dt: float,
    process_noise: float,
    position_noise: float,
    velocity_noise: float,
    initial_accel_std: float = 1.0,
) -> KalmanFilter:
    """A filterpy constant-acceleration filter for one obstacle, state at zero.

    Args:
        dt: time between two predict/update cycles [s].
        process_noise: white-jerk spectral density [m^2/s^5], per axis.
        position_noise: std of the measured position [m], per axis.
        velocity_noise: std of the measured velocity [m/s], per axis.
        initial_accel_std: prior std of the (unmeasured) acceleration [m/s^2].

    The initial covariance P is diagonal: the measurement variances on position and
    velocity (the filter is meant to start from a measurement) and ``initial_accel_std^2``
    on acceleration.
    """
    dt = check_real("dt", dt, 0.0, math.inf, low_open=True, high_open=True)
    for name, value in (
        ("process_noise", process_noise),
        ("position_noise", position_noise),
        ("velocity_noise", velocity_noise),
        ("initial_accel_std", initial_accel_std),
    ):
        check_real(name, value, 0.0, math.inf, low_open=True, high_open=True)
    kf = KalmanFilter(dim_x=DIM_X, dim_z=DIM_Z)
    kf.F = ca_transition(dt)
    kf.Q = ca_process_noise(dt, process_noise)
    kf.H = _MEASURE.copy()
    pos_var, vel_var = position_noise**2, velocity_noise**2
    kf.R = np.diag([pos_var, pos_var, vel_var, vel_var])
    kf.P = np.diag([pos_var, pos_var, vel_var, vel_var] + [initial_accel_std**2] * 2)
    return kf


@lru_cache(maxsize=32)
def propagators(dt: float, process_noise: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """F^k (N+1, 6, 6) and accumulated noise sum_{j<k} F^j Q F^jT (N+1, 6, 6), k = 0..N.

    The recursion A_k = F A_{k-1} F^T + Q is exactly what k filterpy ``predict()`` calls add
    to F^k P F^kT. Cached: the planner asks for the same (dt, N) every step.
    """
    f, q = ca_transition(dt), ca_process_noise(dt, process_noise)
    powers = np.empty((n_steps + 1, DIM_X, DIM_X))
    noise = np.empty((n_steps + 1, DIM_X, DIM_X))
    powers[0], noise[0] = np.eye(DIM_X), 0.0
    for k in range(1, n_steps + 1):
        powers[k] = f @ powers[k - 1]
        noise[k] = f @ noise[k - 1] @ f.T + q
    powers.flags.writeable = False
    noise.flags.writeable = False
    return powers, noise


@lru_cache(maxsize=8)
def _identity(n: int) -> np.ndarray:
    """The read-only n x n identity (filterpy's ``_I``)."""
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


def batch_predict(
    x: np.ndarray, p: np.ndarray, f: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """filterpy's ``KalmanFilter.predict()`` (no control input, fading memory 1) for a stack.

    Args:
        x: (M, n, 1) state column vectors (units of the model's state).
        p: (M, n, n) state covariances.
        f: (n, n) transition F.
        q: (n, n) process noise Q.

    Returns:
        The prior states (M, n, 1) and covariances (M, n, n): x = F x, P = F P F^T + Q.
    """
    return f @ x, (f @ p) @ f.T + q


def batch_update(
    x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """filterpy's ``KalmanFilter.update(z)`` for a stack, with its Joseph-form covariance.

    Args:
        x: (M, n, 1) prior states.
        p: (M, n, n) prior covariances.
        z: (M, m, 1) measurements (units of the measurement).
        h: (m, n) measurement matrix H.
        r: (m, m) measurement noise R.

    Returns:
        The posterior states (M, n, 1) and covariances (M, n, n): y = z - H x,
        S = H P H^T + R, K = P H^T S^-1, x + K y and (I - K H) P (I - K H)^T + K R K^T.
    """
    k, posterior = batch_gain(p, h, r)
    return x + k @ (z - h @ x), posterior


def batch_gain(p: np.ndarray, h: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The covariance half of :func:`batch_update`: the gains K = P H^T S^-1 (M, n, m) and
    the posterior covariances (M, n, n) of the prior covariances ``p`` (M, n, n), with
    S = H P H^T + R and the Joseph form (I - K H) P (I - K H)^T + K R K^T."""
    pht = p @ h.T
    s = h @ pht + r
    k = pht @ np.linalg.inv(s)
    i_kh = _identity(p.shape[-1]) - k @ h
    kt = k.transpose(0, 2, 1)
    return k, (i_kh @ p) @ i_kh.transpose(0, 2, 1) + (k @ r) @ kt


@lru_cache(maxsize=32)
def horizon_weights(step: float, n_steps: int, dt: float, n_alpha: int) -> np.ndarray:
    """(N+1, A) weights mapping alpha at j*dt ahead (j = 1..A) to the forecast instants
    k*step (k = 0..N): linear interpolation in time, held constant before dt and beyond
    A*dt. Cached like :func:`propagators`."""
    t = step * np.arange(n_steps + 1)
    knots = dt * np.arange(1, n_alpha + 1)
    weights = np.array([np.interp(t, knots, e) for e in np.eye(n_alpha)]).T
    weights.flags.writeable = False
    return weights


def forecast_covariances(
    p: np.ndarray, step: float, process_noise: float, n_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """The position covariances (M, N+1, 2, 2) [m^2] of forecasts k*``step`` [s] ahead
    (k = 0..N) from the state covariances ``p`` (M, 6, 6) (k filterpy ``predict()`` calls'
    F^k P F^kT + sum_j F^j Q F^jT, position block, with white-jerk density
    ``process_noise`` [m^2/s^5]), and their largest std (M, N+1) [m] (:func:`largest_std`)."""
    powers, noise = propagators(float(step), process_noise, n_steps)
    g = powers[:, :2]  # (N+1, 2, 6): rows of F^k giving position
    cov = g[None] @ p[:, None] @ g.transpose(0, 2, 1)[None] + noise[None, :, :2, :2]
    return cov, largest_std(cov)


def largest_std(cov: np.ndarray) -> np.ndarray:
    """sqrt of the largest eigenvalue of symmetric 2x2 matrices (..., 2, 2), closed form."""
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    half_trace, half_gap = 0.5 * (a + c), 0.5 * (a - c)
    return np.sqrt(np.maximum(half_trace + np.hypot(half_gap, b), 0.0))


class _Rows:
    """A growable stack of equally shaped float64 rows; :attr:`array` holds the first
    :attr:`n` (a view, for fancy indexing by row)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self._data = np.zeros((16, *shape))
        self.n = 0
        self.array = self._data[:0]

    def append(self, rows: np.ndarray) -> None:
        """Add ``rows`` (k, *shape) at the end."""
        end = self.n + len(rows)
        if end > len(self._data):
            grown = np.zeros((max(2 * len(self._data), end), *self._data.shape[1:]))
            grown[: self.n] = self._data[: self.n]
            self._data = grown
        self._data[self.n : end] = rows
        self.n = end
        self.array = self._data[:end]


class CovarianceSchedule:
    """Everything of a constant-acceleration track that depends on its age alone.

    A linear Kalman filter's covariance does not depend on the measurements: after a
    updates following its first sighting every track of the model (filterpy's F, Q, H, R
    and initial P, :func:`make_ca_filter`) has the same covariance P_a. This table holds,
    by age, P_a, the gain K_a of the update that reached it, the covariances of the
    forecasts a track issues for its calibration (1..A steps of ``dt`` ahead, plus the
    position block ``measured_cov`` of R) and those of :meth:`forecast` (any step and
    horizon), each computed once with the very expressions the batched filter evaluates
    (:func:`batch_predict`, :func:`batch_gain`, on a stack of one). numpy evaluates each
    matrix of a stack on its own, so these are bit for bit the numbers the batched filter
    computes for every track (tested against it).

    In floating point the sequence P_a becomes periodic (it repeats a P byte for byte,
    after 26 to 1,879 updates in 20 settings with control periods 0.05 to 0.5 s; the
    period is 1 to 21). From then on the table folds ages into one period
    (:meth:`advance`), so it grows only as far as the track ages it has seen, and at most
    A plus one period beyond the first repeated P.
    """

    def __init__(
        self,
        model: KalmanFilter,
        dt: float,
        process_noise: float,
        calibration_steps: int,
        measured_cov: np.ndarray,
    ) -> None:
        self._model = model
        self._dt, self._q, self._a = float(dt), float(process_noise), int(calibration_steps)
        self._measured_cov = measured_cov
        self._post = _Rows((DIM_X, DIM_X))
        self._gain = _Rows((DIM_X, DIM_Z))
        self._issued: list[np.ndarray] = []  # (A, 2, 2) per age, issued after reaching it
        self._terms = _Rows((self._a, 4))  # a, b, c, det of the forecasts scored at an age
        self._forecasts: dict[tuple[float, int], tuple[_Rows, _Rows]] = {}
        self._seen: dict[bytes, int] = {}
        self._limit: int | None = None  # first age folded back by one period
        self._period = 0
        self._append(model.P[None].copy(), np.zeros((1, DIM_X, DIM_Z)))

    def post(self, ages: np.ndarray) -> np.ndarray:
        """P of tracks of (folded) ``ages`` (H,) (or of one age: (6, 6)): (H, 6, 6), a copy."""
        return np.take(self._post.array, ages, axis=0)

    def gains(self, ages: np.ndarray) -> np.ndarray:
        """K (H, 6, 4) of the updates that brought tracks to (folded) ``ages``, a copy."""
        return self._gain.array[ages]

    def calibration_terms(self, ages: np.ndarray) -> np.ndarray:
        """(H, A, 4) for tracks of (folded) ``ages`` before an update: of the forecast
        issued j+1 updates ago for now (j = 0..A-1), its covariance's s00, 2 s01, s11 and
        determinant s00 s11 - s01 s01 [m^2, m^4]; the identity's where it was not issued."""
        return self._terms.array[ages]

    def advance(self, ages: np.ndarray) -> np.ndarray:
        """The (folded) ages (H,) after one more update of tracks of (folded) ``ages``,
        the tables grown to hold them."""
        ages = ages + 1
        top = int(ages.max()) if len(ages) else 0
        while self._limit is None and self._post.n <= top:
            self._grow()
        if self._limit is not None:
            ages = np.where(ages >= self._limit, ages - self._period, ages)
        return ages

    def forecast(self, step: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """By age, the position covariances (L, N+1, 2, 2) [m^2] of a forecast k*step
        ahead (k = 0..N) and their largest std (L, N+1) [m] (:func:`largest_std`), as
        :meth:`~vo_gym.prediction.ObstacleTracker.forecast` computes them."""
        key = (float(step), int(n_steps))
        tables = self._forecasts.get(key)
        if tables is None:
            tables = self._forecasts[key] = (
                _Rows((n_steps + 1, 2, 2)),
                _Rows((n_steps + 1,)),
            )
        cov, sigma = tables
        if cov.n < self._post.n:
            rows = forecast_covariances(self._post.array[cov.n :], key[0], self._q, key[1])
            cov.append(rows[0])
            sigma.append(rows[1])
        return cov.array, sigma.array

    def _grow(self) -> None:
        """Add the next age (and on a repeated P, the rest of one period)."""
        post = self._next()
        first = self._seen.get(post.tobytes())
        if first is None:
            self._seen[post.tobytes()] = self._post.n - 1
            return
        # P_a = P_first: periodic from `first`; the forecasts scored at an age reach A
        # updates back, so only ages from first + A on are folded.
        self._period = self._post.n - 1 - first
        limit = first + self._a + self._period
        while self._post.n < limit:
            self._next()
        self._limit = limit
        self._seen.clear()

    def _next(self) -> np.ndarray:
        """Append the age after the last one (one predict and update); its P (1, 6, 6)."""
        model = self._model
        prior = batch_predict(np.zeros((1, DIM_X, 1)), self._post.array[-1:], model.F, model.Q)[1]
        gain, post = batch_gain(prior, model.H, model.R)
        self._append(post, gain)
        return post

    def _append(self, post: np.ndarray, gain: np.ndarray) -> None:
        """Add one age's P (1, 6, 6) and gain (1, 6, 4), its issued forecasts and the
        terms of the forecasts scored at it."""
        a = self._a
        powers, noise = propagators(self._dt, self._q, a)
        g = powers[1:, :2]  # (A, 2, 6): rows of F^k giving position, k = 1..A
        covs = g[None] @ post[:, None] @ g.transpose(0, 2, 1)[None] + noise[None, 1:, :2, :2]
        self._issued.append((covs + self._measured_cov)[0])
        self._post.append(post)
        self._gain.append(gain)
        age = self._post.n - 1
        s = np.broadcast_to(np.eye(2), (a, 2, 2)).copy()
        for j in range(min(age, a - 1) + 1):  # issued j+1 updates ago, at age - j
            s[j] = self._issued[age - j][j]
        s00, s01, s11 = s[:, 0, 0], s[:, 0, 1], s[:, 1, 1]
        terms = [s00, 2.0 * s01, s11, s00 * s11 - s01 * s01]
        self._terms.append(np.stack(terms, axis=1)[None])
