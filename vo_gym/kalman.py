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
    "batch_predict",
    "batch_update",
    "ca_process_noise",
    "ca_transition",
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
    y = z - h @ x
    pht = p @ h.T
    s = h @ pht + r
    k = pht @ np.linalg.inv(s)
    x = x + k @ y
    i_kh = _identity(p.shape[-1]) - k @ h
    kt = k.transpose(0, 2, 1)
    return x, (i_kh @ p) @ i_kh.transpose(0, 2, 1) + (k @ r) @ kt
