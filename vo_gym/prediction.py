"""Obstacle tracking and forecasting with constant-acceleration Kalman filters (filterpy).

Each observed obstacle identity gets its own :class:`filterpy.kalman.KalmanFilter` with

- state ``(x, y, vx, vy, ax, ay)`` [m, m/s, m/s^2], world frame;
- measurement ``(x, y, vx, vy)`` (the env measures position and velocity);
- constant-acceleration transition over the control period ``dt`` and process noise from
  continuous white jerk of spectral density ``process_noise`` [m^2/s^5] on each axis.

:meth:`ObstacleTracker.forecast` propagates every track over a horizon at once, with
precomputed powers F^k and accumulated noise sum_j F^j Q F^jT (the same numbers as calling
filterpy's ``predict()`` k times), and inflates each obstacle's radius by its positional
uncertainty, so the danger region widens the farther the plan looks ahead.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, fields
from functools import lru_cache
from types import MappingProxyType
from typing import Any

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from vo_gym.interface import Observation
from vo_gym.validation import check_finite_array, check_int, check_real

__all__ = [
    "DIM_X",
    "DIM_Z",
    "Forecast",
    "ObstacleTracker",
    "TrackerConfig",
    "ca_process_noise",
    "ca_transition",
    "make_ca_filter",
]

logger = logging.getLogger(__name__)

DIM_X = 6
"""State size: x, y [m], vx, vy [m/s], ax, ay [m/s^2]."""

DIM_Z = 4
"""Measurement size: x, y [m], vx, vy [m/s]."""

_MEASURE = np.hstack([np.eye(DIM_Z), np.zeros((DIM_Z, 2))])
"""Measurement matrix H: picks position and velocity out of the state."""


# ---------------------------------------------------------------------------------------
# Model matrices
# ---------------------------------------------------------------------------------------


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
def _propagators(dt: float, process_noise: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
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


# ---------------------------------------------------------------------------------------
# Configuration and forecast
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of :class:`ObstacleTracker`.

    Attributes:
        dt: control period, the time between two :meth:`ObstacleTracker.update` calls [s];
            None while the config is a template whose owner sets it (a planner that nests
            a TrackerConfig fills in its control period); an :class:`ObstacleTracker`
            needs it set.
        process_noise: white-jerk spectral density q [m^2/s^5]; the acceleration variance
            grows by about q per second without measurements.
        position_noise: std of the measured obstacle position [m].
        velocity_noise: std of the measured obstacle velocity [m/s].
        initial_accel_std: prior std of a new track's acceleration [m/s^2].
        inflation_k: k in the radius inflation min(k * sigma, max_inflation) [-].
        max_inflation: cap on the radius inflation [m].
    """

    dt: float | None = None
    process_noise: float = 1.0
    position_noise: float = 0.05
    velocity_noise: float = 0.1
    initial_accel_std: float = 1.0
    inflation_k: float = 2.0
    max_inflation: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "dt" and self.dt is None:
                continue
            # dt and the noises must be positive; the inflation may be 0; an inf cap = no cap.
            check_real(
                f"TrackerConfig.{f.name}",
                getattr(self, f.name),
                0.0,
                math.inf,
                low_open=f.name not in ("inflation_k", "max_inflation"),
                high_open=f.name != "max_inflation",
            )


@dataclass(frozen=True)
class Forecast:
    """Predicted obstacle states over a horizon; H tracks, N steps (index 0 = now).

    Attributes:
        ids: (H,) obstacle identities, in the slot order of the last update.
        radii: (H,) last measured radii [m].
        positions: (H, N+1, 2) predicted positions [m]; index k is k*dt ahead.
        velocities: (H, N+1, 2) predicted velocities [m/s].
        position_cov: (H, N+1, 2, 2) position covariance [m^2].
        sigma: (H, N+1) sqrt of the largest eigenvalue of ``position_cov`` [m]: the
            position std along the most uncertain direction.
        inflated_radii: (H, N+1) radii + min(inflation_k * sigma, max_inflation) [m].
        dt: step length [s].
    """

    ids: np.ndarray
    radii: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    position_cov: np.ndarray
    sigma: np.ndarray
    inflated_radii: np.ndarray
    dt: float

    @property
    def n_steps(self) -> int:
        """N, the number of steps ahead (the arrays hold N+1 instants)."""
        return self.positions.shape[1] - 1


def _largest_std(cov: np.ndarray) -> np.ndarray:
    """sqrt of the largest eigenvalue of symmetric 2x2 matrices (..., 2, 2), closed form."""
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    half_trace, half_gap = 0.5 * (a + c), 0.5 * (a - c)
    return np.sqrt(np.maximum(half_trace + np.hypot(half_gap, b), 0.0))


# ---------------------------------------------------------------------------------------
# Tracker
# ---------------------------------------------------------------------------------------


@dataclass
class _Track:
    kf: KalmanFilter
    radius: float


class ObstacleTracker:
    """One constant-acceleration Kalman filter per observed obstacle identity.

    A track starts on an identity's first sighting (from the measurement, acceleration 0)
    and ends as soon as an update no longer observes it.
    """

    def __init__(self, config: TrackerConfig) -> None:
        if not isinstance(config, TrackerConfig):
            raise ValueError(f"config must be a TrackerConfig, got {type(config).__name__}")
        if config.dt is None:
            raise ValueError("TrackerConfig.dt must be set (the control period [s]) for a tracker")
        self.config = config
        self._tracks: dict[int, _Track] = {}

    def reset(self) -> None:
        """Drop every track (call at an episode's start)."""
        self._tracks = {}

    def __len__(self) -> int:
        return len(self._tracks)

    @property
    def ids(self) -> np.ndarray:
        """(H,) identities of the live tracks, in the slot order of the last update."""
        return np.fromiter(self._tracks, dtype=np.int64, count=len(self._tracks))

    @property
    def filters(self) -> MappingProxyType[int, KalmanFilter]:
        """Read-only view id -> the track's filterpy filter."""
        return MappingProxyType({i: t.kf for i, t in self._tracks.items()})

    def observe(self, obs: Observation) -> None:
        """:meth:`update` from a parsed observation (its obstacles are all valid)."""
        m = len(obs.obstacle_ids)
        self.update(
            obs.obstacle_ids,
            np.ones(m, dtype=bool),
            obs.obstacle_positions,
            obs.obstacle_velocities,
            obs.obstacle_radii,
        )

    def update(
        self,
        ids: Any,
        mask: Any,
        positions: Any,
        velocities: Any,
        radii: Any,
    ) -> None:
        """Feed one step of measurements for K slots; slots with ``mask`` 0 are ignored.

        Args:
            ids: (K,) integer identities, unique among the valid slots.
            mask: (K,) validity, nonzero where the slot holds an obstacle.
            positions: (K, 2) measured positions [m].
            velocities: (K, 2) measured velocities [m/s].
            radii: (K,) measured radii [m].
        """
        ids, positions, velocities, radii = _valid_measurements(
            ids, mask, positions, velocities, radii
        )
        tracks: dict[int, _Track] = {}
        for i, ident in enumerate(ids.tolist()):
            z = np.concatenate([positions[i], velocities[i]])
            track = self._tracks.get(ident)
            if track is None:
                track = _Track(self._new_filter(z), float(radii[i]))
                logger.debug("track %d started", ident)
            else:
                track.kf.predict()
                track.kf.update(z)
                track.radius = float(radii[i])
            tracks[ident] = track
        for ident in self._tracks.keys() - tracks.keys():
            logger.debug("track %d ended", ident)
        self._tracks = tracks

    def _new_filter(self, z: np.ndarray) -> KalmanFilter:
        c = self.config
        kf = make_ca_filter(
            c.dt, c.process_noise, c.position_noise, c.velocity_noise, c.initial_accel_std
        )
        kf.x = np.concatenate([z, np.zeros(2)])[:, None]
        return kf

    def forecast(self, n_steps: int, dt: float | None = None) -> Forecast:
        """Predicted states and inflated radii of every track for k = 0..n_steps.

        Args:
            n_steps: N >= 0, the number of steps ahead.
            dt: step length [s]; defaults to the config's control period.

        Vectorized over tracks and steps; equal to k filterpy ``predict()`` calls with the
        transition and process noise of ``dt``.
        """
        n_steps = check_int("n_steps", n_steps, 0)
        step = self.config.dt if dt is None else check_real("dt", dt, 0.0, math.inf, low_open=True)
        powers, noise = _propagators(float(step), self.config.process_noise, n_steps)
        h = len(self._tracks)
        tracks = self._tracks.values()
        x = np.array([t.kf.x[:, 0] for t in tracks]).reshape(h, DIM_X)
        p = np.array([t.kf.P for t in tracks]).reshape(h, DIM_X, DIM_X)
        states = np.einsum("kij,hj->hki", powers[:, :4], x)  # (H, N+1, 4): position, velocity
        g = powers[:, :2]  # (N+1, 2, 6): rows of F^k giving position
        cov = g[None] @ p[:, None] @ g.transpose(0, 2, 1)[None] + noise[None, :, :2, :2]
        sigma = _largest_std(cov)
        radii = np.array([t.radius for t in tracks], dtype=np.float64).reshape(h)
        c = self.config
        inflation = np.minimum(c.inflation_k * sigma, c.max_inflation)
        return Forecast(
            ids=self.ids,
            radii=radii,
            positions=states[..., :2],
            velocities=states[..., 2:4],
            position_cov=cov,
            sigma=sigma,
            inflated_radii=radii[:, None] + inflation,
            dt=float(step),
        )


def _valid_measurements(
    ids: Any, mask: Any, positions: Any, velocities: Any, radii: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Check the K-slot measurement arrays and keep the valid slots."""
    ids = np.asarray(ids)
    if ids.ndim != 1:
        raise ValueError(f"ids must have shape (K,), got {ids.shape}")
    k = ids.shape[0]
    if k and not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f"ids must be integers, got dtype {ids.dtype}")
    arrays = {"mask": mask, "positions": positions, "velocities": velocities, "radii": radii}
    shapes = {"mask": (k,), "positions": (k, 2), "velocities": (k, 2), "radii": (k,)}
    arrays = {name: np.asarray(a) for name, a in arrays.items()}
    for name, a in arrays.items():
        if a.shape != shapes[name]:
            raise ValueError(f"{name} must have shape {shapes[name]} (K={k} slots), got {a.shape}")
    valid = arrays["mask"].astype(bool)
    positions = check_finite_array("positions", arrays["positions"][valid])
    velocities = check_finite_array("velocities", arrays["velocities"][valid])
    radii = check_finite_array("radii", arrays["radii"][valid])
    if np.any(radii < 0.0):
        raise ValueError("radii must be in [0, inf), got a negative value")
    ids = ids[valid].astype(np.int64)
    if len(np.unique(ids)) != len(ids):
        raise ValueError(f"ids must be unique among valid slots, got {ids.tolist()}")
    return ids, positions, velocities, radii
