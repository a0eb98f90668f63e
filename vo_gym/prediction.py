"""Obstacle tracking and forecasting with constant-acceleration Kalman filters (filterpy).

Each observed obstacle identity gets its own filter (filterpy's model: a
:class:`filterpy.kalman.KalmanFilter`'s F, Q, H and R; all tracks' predict and update run
batched) with

- state ``(x, y, vx, vy, ax, ay)`` [m, m/s, m/s^2], world frame;
- measurement ``(x, y, vx, vy)`` (the env measures position and velocity);
- constant-acceleration transition over the control period ``dt`` and process noise from
  continuous white jerk of spectral density ``process_noise`` [m^2/s^5] on each axis.

:meth:`ObstacleTracker.forecast` propagates every track over a horizon at once, with
precomputed powers F^k and accumulated noise sum_j F^j Q F^jT (the same numbers as calling
filterpy's ``predict()`` k times), and inflates each obstacle's radius by its positional
uncertainty, so the danger region widens the farther the plan looks ahead.

Adaptive inflation (``TrackerConfig(adaptive=True)``)
-----------------------------------------------------
A linear Kalman filter's covariance does not depend on the measurements, so the filter's
sigma is the same for a steady obstacle and an erratic one. With ``adaptive`` on, each
track also learns how good its own forecasts are:

- after every update the track issues its forecast for the next A =
  ``calibration_steps`` instants (mean position and position covariance 1..A steps ahead
  at the tracker's ``dt``, from filterpy's F, Q and the filter's x, P) and keeps the
  forecasts it issued over the last A updates;
- at each update, before the filter's own update, the measured position z is scored
  against every stored forecast for that instant: e^2 = d^T S^-1 d with d = z - mean and
  S = forecast covariance + the position block of the filter's R. That is the normalised
  squared error, chi-square with 2 degrees of freedom and mean 2 when the filter's model
  and R are right;
- for each horizon j = 1..A separately, e^2 / 2 feeds an exponential moving average with
  time constant ``calibration_time`` [s]: the track's calibration ratio alpha_j, bounded
  in [``alpha_min``, ``alpha_max``], 1 for a new track. alpha = 1: the forecasts miss as
  much as the filter says; < 1: they hit better than claimed; > 1: worse. One ratio per
  horizon because the filter's error is not off by the same factor near and far (with
  one pooled ratio, the short horizons dominated and the 1 s inflation came out 40% too
  small on noise-free S-curve motion);
- :meth:`ObstacleTracker.forecast` interpolates alpha_j linearly in time to its instants
  (constant before ``dt`` and beyond A * ``dt``) and inflates by
  min(inflation_k * sqrt(alpha) * sigma, max_inflation): sqrt because alpha scales a
  variance. ``Forecast.sigma`` and ``position_cov`` stay the filter's own;
  ``Forecast.calibration`` holds the alpha applied (ones when not adaptive). The filter's
  estimates are untouched: adaptive and fixed trackers forecast the same means and
  covariances.

Measured with the default TrackerConfig (q = 1 m^2/s^5, R = 0.05 m / 0.1 m/s) at the
env's dt = 0.1 s, A = 10, ``calibration_time`` 1 s, on the obstacles of ``SCurve-v1``
seeds 5000-5019 while VO drives the robot, against the env's true obstacle positions,
forecasts issued after the first 3 s of each episode (1781 one-second forecasts
noise-free, 1436 noisy):

- noise-free sensing: the real 1 s forecast error is RMS 0.24 sigma (median 0.16 sigma),
  about a fifth as the issue says. The learnt alpha at 1 s has median 0.037 (p10 0.010,
  p90 0.11), so sqrt(alpha) sigma is about 0.19 sigma: the error over sqrt(alpha) sigma
  has RMS 1.19 (sqrt 2 = 1.41 is a calibrated 2-D error);
- sensor noise 0.15 m / 0.3 m/s (the filter still assuming 0.05 m / 0.1 m/s): the 1 sigma
  disc one step ahead covers the true position 6.3% of the time with the fixed schedule
  and 42% with sqrt(alpha) sigma (a calibrated isotropic 2-D Gaussian: 1 - e^-1/2 = 39%);
  at 1 s the error over sigma has RMS 2.18 before and 1.42 after adaptation (alpha at 1 s:
  median 2.4).
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np
from filterpy.kalman import KalmanFilter

from vo_gym.interface import Observation
from vo_gym.kalman import (
    DIM_X,
    DIM_Z,
    CovarianceSchedule,
    horizon_weights,
    make_ca_filter,
    propagators,
)
from vo_gym.validation import check_int, check_measurements, check_real

__all__ = ["Forecast", "ObstacleTracker", "TrackerConfig"]

logger = logging.getLogger(__name__)

# ---------------------------------------------------------------------------------------
# Configuration and forecast
# ---------------------------------------------------------------------------------------


_NON_REAL_FIELDS = ("adaptive", "calibration_steps", "alpha_min", "alpha_max")
"""TrackerConfig fields checked on their own (not as positive reals)."""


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
        adaptive: learn each track's calibration ratio alpha from its own forecast errors
            and inflate by min(k * sqrt(alpha) * sigma, max_inflation) (module docstring).
            False (default): alpha = 1, today's fixed schedule.
        calibration_steps: A, how many steps ahead (at ``dt``) the stored forecasts reach
            and how many past updates' forecasts are kept and scored [-].
        calibration_time: time constant of alpha's exponential moving average [s].
        alpha_min: lower bound of alpha [-], in (0, 1].
        alpha_max: upper bound of alpha [-], in [1, inf).
    """

    dt: float | None = None
    process_noise: float = 1.0
    position_noise: float = 0.05
    velocity_noise: float = 0.1
    initial_accel_std: float = 1.0
    inflation_k: float = 2.0
    max_inflation: float = 1.0
    adaptive: bool = False
    calibration_steps: int = 10
    calibration_time: float = 1.0
    alpha_min: float = 0.01
    alpha_max: float = 25.0

    def __post_init__(self) -> None:
        if not isinstance(self.adaptive, (bool, np.bool_)):
            raise ValueError(f"TrackerConfig.adaptive must be a bool, got {self.adaptive!r}")
        object.__setattr__(self, "adaptive", bool(self.adaptive))
        steps = check_int("TrackerConfig.calibration_steps", self.calibration_steps, 1, 1000)
        object.__setattr__(self, "calibration_steps", steps)
        check_real("TrackerConfig.alpha_min", self.alpha_min, 0.0, 1.0, low_open=True)
        check_real("TrackerConfig.alpha_max", self.alpha_max, 1.0, math.inf, high_open=True)
        for f in fields(self):
            if f.name in _NON_REAL_FIELDS or (f.name == "dt" and self.dt is None):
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
        inflated_radii: (H, N+1) radii + min(inflation_k * sqrt(calibration) * sigma,
            max_inflation) [m].
        dt: step length [s].
        calibration: (H, N+1) the calibration ratio alpha [-] applied at each step (see
            the module docstring); ones when the tracker is not adaptive (and when not
            given).
    """

    ids: np.ndarray
    radii: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    position_cov: np.ndarray
    sigma: np.ndarray
    inflated_radii: np.ndarray
    dt: float
    calibration: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.calibration is None:
            object.__setattr__(self, "calibration", np.ones(self.sigma.shape))

    @property
    def n_steps(self) -> int:
        """N, the number of steps ahead (the arrays hold N+1 instants)."""
        return self.positions.shape[1] - 1


def _parsed_measurements(
    ids: np.ndarray, positions: np.ndarray, velocities: np.ndarray, radii: np.ndarray
) -> bool:
    """Whether the measurements pass :func:`~vo_gym.validation.check_measurements`
    unchanged: int64 ids (M,), unique; float64 positions and velocities (M, 2) and radii
    (M,), all finite, radii >= 0."""
    m = len(ids)
    return (
        ids.dtype == np.int64
        and ids.ndim == 1
        and positions.dtype == velocities.dtype == radii.dtype == np.float64
        and positions.shape == velocities.shape == (m, 2)
        and radii.shape == (m,)
        and all(bool(np.isfinite(a).all()) for a in (positions, velocities, radii))
        and not bool((radii < 0.0).any())
        and len(set(ids.tolist())) == m
    )


# ---------------------------------------------------------------------------------------
# Tracker
# ---------------------------------------------------------------------------------------


class ObstacleTracker:
    """One constant-acceleration Kalman filter per observed obstacle identity.

    A track starts on an identity's first sighting (from the measurement, acceleration 0)
    and ends as soon as an update no longer observes it. The filters' model (F, Q, H, R
    and the initial P) is filterpy's (:func:`vo_gym.kalman.make_ca_filter`); their states
    are kept stacked, one row per track in the slot order of the last update, and every
    update runs filterpy's predict and update equations for all tracks at once
    (:func:`vo_gym.kalman.batch_predict`, :func:`vo_gym.kalman.batch_update`). Their
    covariance half depends on a track's age alone (updates since its first sighting):
    P, the gain and every forecast covariance are looked up by age in a
    :class:`~vo_gym.kalman.CovarianceSchedule`, the same numbers bit for bit.

    With adaptive inflation the tracker also keeps, per track: ``alpha`` (A,), the
    calibration ratio at 1..A steps ahead; the means of the forecasts issued over the last
    A updates, kept in a ring (the latest at slot ``head``), its column i the forecast i+1
    steps ahead of its issue (A, A, 2) [m] (their covariances, by age, in the schedule);
    and how many of those are valid.
    """

    def __init__(self, config: TrackerConfig) -> None:
        if not isinstance(config, TrackerConfig):
            raise ValueError(f"config must be a TrackerConfig, got {type(config).__name__}")
        if config.dt is None:
            raise ValueError("TrackerConfig.dt must be set (the control period [s]) for a tracker")
        self.config = config
        c = config
        self._model = make_ca_filter(
            c.dt, c.process_noise, c.position_noise, c.velocity_noise, c.initial_accel_std
        )
        a = c.calibration_steps
        self._weight = -math.expm1(-c.dt / c.calibration_time)  # alpha's EMA step weight
        self._ids: list[int] = []
        self._slot: dict[int, int] = {}  # id -> row of the stacked arrays
        self._x = np.empty((0, DIM_X, 1))  # states (H, 6, 1)
        self._age = np.zeros(0, dtype=np.int64)  # (folded) updates since each first sighting
        self._measured_cov = (c.position_noise**2) * np.eye(2)  # position block of R [m^2]
        self._schedule = CovarianceSchedule(
            self._model, c.dt, c.process_noise, a, self._measured_cov
        )  # the covariances, gains and forecast covariances by age
        self._radii = np.empty(0)  # last measured radii [m]
        self._alpha = np.ones((0, a))  # calibration ratios (adaptive)
        self._means = np.zeros((0, a, a, 2))  # issued forecast means [m] (adaptive)
        self._issued = np.zeros(0, dtype=np.int64)  # valid rows of means (adaptive)
        self._head = 0  # ring slot of the latest issued forecasts in means (adaptive)
        self._columns = np.arange(a)  # j: the forecasts issued j+1 updates ago
        self._rings = (np.arange(a)[:, None] - self._columns) % a  # head -> their ring slots

    def reset(self) -> None:
        """Drop every track (call at an episode's start)."""
        self._select(np.zeros(0, dtype=np.int64), [])
        self._radii = np.empty(0)

    def __len__(self) -> int:
        return len(self._ids)

    @property
    def ids(self) -> np.ndarray:
        """(H,) identities of the live tracks, in the slot order of the last update."""
        return np.array(self._ids, dtype=np.int64)

    @property
    def filters(self) -> MappingProxyType[int, KalmanFilter]:
        """Read-only view id -> a filterpy filter holding the track's model, state x and
        covariance P: a snapshot, built on each access (changing it leaves the track as
        it is)."""
        out = {}
        for h, ident in enumerate(self._ids):
            kf = copy.deepcopy(self._model)
            kf.x, kf.P = self._x[h].copy(), self._schedule.post(self._age[h])
            out[ident] = kf
        return MappingProxyType(out)

    def state(self, ident: int) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the track ``ident``'s state x (6,) [m, m/s, m/s^2] and covariance
        P (6, 6); KeyError if no live track has that identity."""
        h = self._slot[int(ident)]
        return self._x[h, :, 0].copy(), self._schedule.post(self._age[h])

    def observe(self, obs: Observation) -> None:
        """:meth:`update` from a parsed observation (its obstacles are all valid).

        Arrays as :func:`~vo_gym.interface.parse_observation` makes them (int64 ids,
        float64 rows, all finite, radii >= 0, ids unique) skip :meth:`update`'s
        conversions; anything else goes through them (and their errors)."""
        ids, positions = obs.obstacle_ids, obs.obstacle_positions
        velocities, radii = obs.obstacle_velocities, obs.obstacle_radii
        if _parsed_measurements(ids, positions, velocities, radii):
            self._update(ids, positions, velocities, radii)
        else:
            self.update(ids, np.ones(len(ids), dtype=bool), positions, velocities, radii)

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
        ids, positions, velocities, radii = check_measurements(
            ids, mask, positions, velocities, radii
        )
        self._update(ids, positions, velocities, radii)

    def _update(
        self, ids: np.ndarray, positions: np.ndarray, velocities: np.ndarray, radii: np.ndarray
    ) -> None:
        """:meth:`update` of checked measurements: the valid slots' int64 ids, float64
        positions (H, 2) [m], velocities (H, 2) [m/s] and radii (H,) [m]."""
        id_list = ids.tolist()
        z = np.concatenate([positions, velocities], axis=1)[:, :, None]  # (H, 4, 1)
        self._radii = radii.astype(np.float64)
        model, schedule = self._model, self._schedule
        if id_list == self._ids:  # the same tracks in the same slots: no re-stacking
            kept = None
        else:
            rows = [self._slot.get(ident, -1) for ident in id_list]
            for ident in self._slot.keys() - set(id_list):
                logger.debug("track %d ended", ident)
            old = np.array(rows, dtype=np.int64)
            kept = old >= 0
            for ident in ids[~kept].tolist():
                logger.debug("track %d started", ident)
            self._select(old, id_list)
        # filterpy's predict and update (batch_predict, batch_update), their covariance
        # half looked up by age: x = F x, then x + K (z - H x)
        if kept is None or kept.all():
            if id_list:
                ages = schedule.advance(self._age)
                x = model.F @ self._x
                if self.config.adaptive:
                    self._calibrate(None, positions)
                self._x = x + schedule.gains(ages) @ (z - model.H @ x)
                self._age = ages
        else:
            if kept.any():
                ages = schedule.advance(self._age[kept])
                x = model.F @ self._x[kept]
                if self.config.adaptive:
                    self._calibrate(kept, positions[kept])
                self._x[kept] = x + schedule.gains(ages) @ (z[kept] - model.H @ x)
                self._age[kept] = ages
            new = ~kept
            self._x[new, :DIM_Z] = z[new]
            self._x[new, DIM_Z:] = 0.0
            self._age[new] = 0
        if self.config.adaptive:
            self._issue_forecasts()

    def _select(self, old: np.ndarray, ids: list[int]) -> None:
        """Re-stack the per-track arrays: row i from the old row ``old[i]``, a fresh track
        (state to be filled in, alpha 1, nothing issued) where ``old[i]`` < 0."""
        new = old < 0
        src = np.where(new, 0, old)
        a = self.config.calibration_steps
        self._ids = ids
        self._slot = {ident: h for h, ident in enumerate(ids)}
        if len(self._x):
            self._x, self._age = self._x[src], self._age[src]
        else:
            self._x, self._age = np.zeros((len(ids), DIM_X, 1)), np.zeros(len(ids), np.int64)
        if not self.config.adaptive:
            return
        if len(self._alpha):
            self._alpha, self._issued = self._alpha[src], self._issued[src]
            self._means = self._means[src]
        else:
            self._alpha, self._issued = np.ones((len(ids), a)), np.zeros(len(ids), np.int64)
            self._means = np.zeros((len(ids), a, a, 2))
        self._alpha[new], self._issued[new] = 1.0, 0
        self._means[new] = 0.0

    def _calibrate(self, rows: np.ndarray | None, measured: np.ndarray) -> None:
        """Score the measured positions (R, 2) [m] of the tracks ``rows`` (a mask; None:
        all) against their stored forecasts for this instant and move each horizon's alpha
        toward its normalised squared error / 2 (horizons not yet issued are left alone).

        The forecasts are kept in a ring over the last A updates (:meth:`_issue_forecasts`):
        the one issued j+1 updates ago is at ring slot (head - j) mod A, and its column j
        is its forecast for now."""
        a, j = self.config.calibration_steps, self._columns
        means = self._means if rows is None else self._means[rows]
        # (R, A, 2): issued j+1 updates ago, j+1 steps ahead; ring slot (head - j) mod A
        means = means[:, self._rings[self._head], j]
        ages = self._age if rows is None else self._age[rows]  # S (+ R) by age, (R, A, 4):
        terms = self._schedule.calibration_terms(ages)  # S00, 2 S01, S11, det S
        d = measured[:, None, :] - means
        a_, b2, c, det = terms[..., 0], terms[..., 1], terms[..., 2], terms[..., 3]
        d0, d1 = d[..., 0], d[..., 1]
        e2 = (c * d0**2 - b2 * d0 * d1 + a_ * d1**2) / det  # b2 * d0 * d1 = 2.0 * b * d0 * d1
        cfg, weight = self.config, self._weight
        alpha = self._alpha if rows is None else self._alpha[rows]
        issued = self._issued if rows is None else self._issued[rows]
        moved = (1.0 - weight) * alpha + (weight * 0.5) * e2  # = (1-w) alpha + w * 0.5 * e2
        moved = np.minimum(np.maximum(moved, cfg.alpha_min), cfg.alpha_max)  # np.clip's
        if len(issued) and issued.min() < a:
            moved = np.where(j[None, :] < issued[:, None], moved, alpha)
        if rows is None:
            self._alpha = moved
        else:
            self._alpha[rows] = moved

    def _issue_forecasts(self) -> None:
        """Store every track's forecast 1..A steps ahead (A = calibration_steps) in the
        next slot of the ring of the last A updates' forecasts."""
        if not self._ids:
            return
        cfg = self.config
        a = cfg.calibration_steps
        powers = propagators(float(cfg.dt), cfg.process_noise, a)[0]
        x = np.ascontiguousarray(self._x[:, :, 0])
        g = powers[1:, :2]  # (A, 2, 6): rows of F^k giving position, k = 1..A
        self._head = (self._head + 1) % a
        self._means[:, self._head] = np.einsum("kij,hj->hki", g, x)  # (H, A, 2)
        self._issued = np.minimum(self._issued + 1, a)

    @property
    def calibration(self) -> np.ndarray:
        """(H, A) each live track's calibration ratio alpha [-] at 1..A steps ahead (A =
        ``calibration_steps``, at the config's ``dt``), in the slot order of the last
        update; ones when the tracker is not adaptive."""
        if not self.config.adaptive:
            return np.ones((len(self._ids), self.config.calibration_steps))
        return self._alpha.copy()

    def forecast(self, n_steps: int, dt: float | None = None) -> Forecast:
        """Predicted states and inflated radii of every track for k = 0..n_steps.

        Args:
            n_steps: N >= 0, the number of steps ahead.
            dt: step length [s]; defaults to the config's control period.

        Vectorized over tracks and steps; equal to k filterpy ``predict()`` calls with the
        transition and process noise of ``dt``.
        """
        if type(n_steps) is not int or n_steps < 0:  # (else check_int's own value)
            n_steps = check_int("n_steps", n_steps, 0)
        step = self.config.dt if dt is None else dt
        if dt is not None and (type(dt) is not float or not 0.0 < dt < math.inf):
            step = check_real("dt", dt, 0.0, math.inf, low_open=True)
        powers = propagators(float(step), self.config.process_noise, n_steps)[0]
        h = len(self._ids)
        x = np.ascontiguousarray(self._x[:, :, 0])
        states = np.einsum("kij,hj->hki", powers[:, :4], x)  # (H, N+1, 4): position, velocity
        covs, sigmas = self._schedule.forecast(step, n_steps)  # by age
        cov, sigma = covs[self._age], sigmas[self._age]
        radii = self._radii.copy()
        c = self.config
        if c.adaptive:
            weights = horizon_weights(float(step), n_steps, float(c.dt), c.calibration_steps)
            alpha = self._alpha @ weights.T  # (H, N+1)
            inflation = np.minimum(c.inflation_k * np.sqrt(alpha) * sigma, c.max_inflation)
        else:
            alpha = np.ones((h, n_steps + 1))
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
            calibration=alpha,
        )
