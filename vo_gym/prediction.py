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

The forecast's means are a choice (``TrackerConfig.forecast``): the filter's own constant
acceleration (the default), constant velocity, or an ORCA or social-force rollout of the
tracked people among themselves, each pursuing a preferred velocity estimated from its
own track (:mod:`vo_gym.forecasters`). Whatever the means, the covariance and the
inflation around them are the filter's.

With ``TrackerConfig(adaptive=True)`` each track also learns how good its own forecasts
are, and the inflation follows (:mod:`vo_gym.calibration`).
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

from vo_gym.calibration import ForecastCalibration
from vo_gym.forecasters import (
    FORECASTS,
    PREFERENCES,
    Forecast,
    PreferenceEstimator,
    RobotPlan,
    constant_velocity,
    rollout,
)
from vo_gym.interface import Observation
from vo_gym.kalman import (
    DIM_X,
    DIM_Z,
    CovarianceSchedule,
    horizon_weights,
    make_ca_filter,
    propagators,
)
from vo_gym.validation import check_choice, check_int, check_measurements, check_real

__all__ = ["Forecast", "ObstacleTracker", "TrackerConfig"]

logger = logging.getLogger(__name__)

# ---------------------------------------------------------------------------------------
# Configuration and forecast
# ---------------------------------------------------------------------------------------


_NON_REAL_FIELDS = (
    "adaptive",
    "calibration_steps",
    "alpha_min",
    "alpha_max",
    "forecast",
    "preference",
    "people_see_robot",
)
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
        forecast: the model of the forecast means (:data:`vo_gym.forecasters.FORECASTS`):
            "ca" (default) the Kalman filter's constant acceleration; "cv" constant
            velocity from the filtered state; "orca" and "social-force" rollouts of the
            tracked people among themselves (:mod:`vo_gym.forecasters`). The covariance
            and the inflation are the Kalman filter's whatever the means; with
            ``adaptive``, alpha scores the chosen model's forecasts.
        preference: how a rollout estimates each person's preferred velocity from its
            track (:data:`vo_gym.forecasters.PREFERENCES`): "current" (default: in the
            forecast-accuracy benchmark, docs/forecast.json, the most accurate of the
            three in every crowd and column, except social-force rollouts of the
            circle's social-force people, where "heading" is, by up to 0.05 m at 3 s),
            "smoothed" or "heading". Unused by "ca" and "cv".
        preference_time: time constant of the smoothed velocity of "smoothed" [s].
        people_see_robot: the rollouts put the robot, on the plan the caller passes to
            :meth:`ObstacleTracker.forecast`, among the people as an agent they avoid.
            False (default): the people are forecast as if they ignored the robot.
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
    forecast: str = "ca"
    preference: str = "current"
    preference_time: float = 1.0
    people_see_robot: bool = False

    def __post_init__(self) -> None:
        check_choice("TrackerConfig.forecast", self.forecast, FORECASTS)
        check_choice("TrackerConfig.preference", self.preference, PREFERENCES)
        if not isinstance(self.people_see_robot, (bool, np.bool_)):
            raise ValueError(
                f"TrackerConfig.people_see_robot must be a bool, got {self.people_see_robot!r}"
            )
        object.__setattr__(self, "people_see_robot", bool(self.people_see_robot))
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

    With adaptive inflation a :class:`~vo_gym.calibration.ForecastCalibration` keeps each
    track's calibration ratios and the forecasts it issued (their covariances, by age, in
    the schedule). With a crowd rollout a
    :class:`~vo_gym.forecasters.PreferenceEstimator` keeps each track's preferred velocity.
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
        self._ids: list[int] = []
        self._slot: dict[int, int] = {}  # id -> row of the stacked arrays
        self._x = np.empty((0, DIM_X, 1))  # states (H, 6, 1)
        self._age = np.zeros(0, dtype=np.int64)  # (folded) updates since each first sighting
        self._measured_cov = (c.position_noise**2) * np.eye(2)  # position block of R [m^2]
        self._schedule = CovarianceSchedule(
            self._model, c.dt, c.process_noise, a, self._measured_cov
        )  # the covariances, gains and forecast covariances by age
        self._radii = np.empty(0)  # last measured radii [m]
        self._calibration = ForecastCalibration(
            a, c.dt, c.calibration_time, c.alpha_min, c.alpha_max
        )  # (adaptive)
        self._robot: tuple[np.ndarray, np.ndarray, np.ndarray | None, float] | None = None
        self._preference: PreferenceEstimator | None = None  # the rollouts' (not ca, cv)
        if c.forecast in ("orca", "social-force"):
            if c.forecast == "orca":
                try:
                    import pyrvo  # noqa: F401  (the [crowd] extra)
                except ImportError as error:
                    raise ImportError(
                        "TrackerConfig.forecast='orca' needs pyrvo, the [crowd] extra: "
                        "pip install 'vo-gym[crowd]'"
                    ) from error
            self._preference = PreferenceEstimator(c.preference, c.dt, c.preference_time)

    def reset(self) -> None:
        """Drop every track (call at an episode's start)."""
        self._select(np.zeros(0, dtype=np.int64), [])
        self._radii = np.empty(0)
        self._robot = None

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

    def observe(
        self, obs: Observation, plan: np.ndarray | None = None, radius: float | None = None
    ) -> None:
        """:meth:`update` from a parsed observation (its obstacles are all valid).

        Arrays as :func:`~vo_gym.interface.parse_observation` makes them (int64 ids,
        float64 rows, all finite, radii >= 0, ids unique) skip :meth:`update`'s
        conversions; anything else goes through them (and their errors).

        A planner may also pass its last plan ``plan`` (N, 2) [m/s], made one step ago in
        steps of the ``dt`` it will ask :meth:`forecast` for, and the robot's ``radius``
        [m]: the next forecast's crowd rollout then puts the robot, at the observed
        position, on the rest of that plan (:meth:`RobotPlan.from_last_plan
        <vo_gym.forecasters.RobotPlan.from_last_plan>`), when the config's
        ``people_see_robot`` says the people see it."""
        self._robot = None if radius is None else (obs.position, obs.velocity, plan, radius)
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
                    self._calibration.score(None, positions, schedule.calibration_terms(self._age))
                self._x = x + schedule.gains(ages) @ (z - model.H @ x)
                self._age = ages
        else:
            if kept.any():
                ages = schedule.advance(self._age[kept])
                x = model.F @ self._x[kept]
                if self.config.adaptive:
                    terms = schedule.calibration_terms(self._age[kept])
                    self._calibration.score(kept, positions[kept], terms)
                self._x[kept] = x + schedule.gains(ages) @ (z[kept] - model.H @ x)
                self._age[kept] = ages
            new = ~kept
            self._x[new, :DIM_Z] = z[new]
            self._x[new, DIM_Z:] = 0.0
            self._age[new] = 0
        if self._preference is not None:
            self._preference.update(self._x[:, :2, 0], self._x[:, 2:4, 0])
        if self.config.adaptive:
            self._issue_forecasts()

    def _select(self, old: np.ndarray, ids: list[int]) -> None:
        """Re-stack the per-track arrays: row i from the old row ``old[i]``, a fresh track
        (state to be filled in, alpha 1, nothing issued) where ``old[i]`` < 0."""
        src = np.where(old < 0, 0, old)
        self._ids = ids
        self._slot = {ident: h for h, ident in enumerate(ids)}
        if self._preference is not None:
            self._preference.select(old)
        if len(self._x):
            self._x, self._age = self._x[src], self._age[src]
        else:
            self._x, self._age = np.zeros((len(ids), DIM_X, 1)), np.zeros(len(ids), np.int64)
        if self.config.adaptive:
            self._calibration.select(old)

    def _issue_forecasts(self) -> None:
        """Store every track's forecast 1..A steps ahead (A = calibration_steps) in the
        next slot of the ring of the last A updates' forecasts."""
        if not self._ids:
            return
        cfg = self.config
        a = cfg.calibration_steps
        if cfg.forecast == "ca":
            powers = propagators(float(cfg.dt), cfg.process_noise, a)[0]
            x = np.ascontiguousarray(self._x[:, :, 0])
            g = powers[1:, :2]  # (A, 2, 6): rows of F^k giving position, k = 1..A
            self._calibration.issue(np.einsum("kij,hj->hki", g, x))  # (H, A, 2)
        else:  # the chosen model's forecast (without the robot: no plan is known here)
            self._calibration.issue(self._means_ahead(a, float(cfg.dt), None)[0][:, 1:])

    @property
    def calibration(self) -> np.ndarray:
        """(H, A) each live track's calibration ratio alpha [-] at 1..A steps ahead (A =
        ``calibration_steps``, at the config's ``dt``), in the slot order of the last
        update; ones when the tracker is not adaptive."""
        if not self.config.adaptive:
            return np.ones((len(self._ids), self.config.calibration_steps))
        return self._calibration.alpha.copy()

    def _means_ahead(
        self, n_steps: int, step: float, robot: RobotPlan | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The forecast means of the config's ``forecast`` other than "ca": positions and
        velocities (H, N+1, 2) [m, m/s] at k*``step`` [s] ahead, from the filtered
        states (the robot, on its plan, among the people of a rollout when it is given
        and the config says they see it)."""
        positions = np.ascontiguousarray(self._x[:, :2, 0])
        velocities = np.ascontiguousarray(self._x[:, 2:4, 0])
        if self._preference is None:
            return constant_velocity(positions, velocities, n_steps, step)
        estimator = self._preference
        return rollout(
            self.config.forecast,
            positions,
            velocities,
            self._radii,
            estimator.preferred(),
            estimator.speeds,
            n_steps,
            step,
            robot if self.config.people_see_robot else None,
        )

    @property
    def preferred_velocities(self) -> np.ndarray:
        """(H, 2) each live track's estimated preferred velocity [m/s] (the rollouts'
        ``preference``), in the slot order of the last update; the filtered velocities
        when the forecast is not a rollout."""
        if self._preference is None:
            return self._x[:, 2:4, 0].copy()
        return self._preference.preferred()

    def forecast(
        self, n_steps: int, dt: float | None = None, robot: RobotPlan | None = None
    ) -> Forecast:
        """Predicted states and inflated radii of every track for k = 0..n_steps.

        Args:
            n_steps: N >= 0, the number of steps ahead.
            dt: step length [s]; defaults to the config's control period.
            robot: the robot's plan, which enters the crowd rollouts as an agent the
                people avoid when the config's ``people_see_robot`` is set (ignored
                otherwise, and by "ca" and "cv"); None: the one :meth:`observe` was given.

        Vectorized over tracks and steps. The covariances are k filterpy ``predict()``
        calls' with the transition and process noise of ``dt``, and so are the means
        with ``forecast="ca"``; other models' means come from :mod:`vo_gym.forecasters`.
        """
        if type(n_steps) is not int or n_steps < 0:  # (else check_int's own value)
            n_steps = check_int("n_steps", n_steps, 0)
        step = self.config.dt if dt is None else dt
        if dt is not None and (type(dt) is not float or not 0.0 < dt < math.inf):
            step = check_real("dt", dt, 0.0, math.inf, low_open=True)
        h = len(self._ids)
        if self.config.forecast == "ca":
            powers = propagators(float(step), self.config.process_noise, n_steps)[0]
            x = np.ascontiguousarray(self._x[:, :, 0])
            states = np.einsum("kij,hj->hki", powers[:, :4], x)  # (H, N+1, 4): p, v
            means = states[..., :2], states[..., 2:4]
        else:
            if robot is None and self._robot is not None and self.config.people_see_robot:
                robot = RobotPlan.from_last_plan(*self._robot, step)
            means = self._means_ahead(n_steps, float(step), robot)
        covs, sigmas = self._schedule.forecast(step, n_steps)  # by age
        cov, sigma = covs[self._age], sigmas[self._age]
        radii = self._radii.copy()
        c = self.config
        if c.adaptive:
            weights = horizon_weights(float(step), n_steps, float(c.dt), c.calibration_steps)
            alpha = self._calibration.alpha @ weights.T  # (H, N+1)
            inflation = np.minimum(c.inflation_k * np.sqrt(alpha) * sigma, c.max_inflation)
        else:
            alpha = np.ones((h, n_steps + 1))
            inflation = np.minimum(c.inflation_k * sigma, c.max_inflation)
        return Forecast(
            ids=self.ids,
            radii=radii,
            positions=means[0],
            velocities=means[1],
            position_cov=cov,
            sigma=sigma,
            inflated_radii=radii[:, None] + inflation,
            dt=float(step),
            calibration=alpha,
        )
