"""Adaptive inflation (``TrackerConfig(adaptive=True)``): each track's calibration ratios.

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

import math

import numpy as np

__all__ = ["ForecastCalibration"]


class ForecastCalibration:
    """Per track: the calibration ratios alpha (A,) at 1..A steps ahead, the means of the
    forecasts issued over the last A updates, kept in a ring (the latest at slot
    ``head``), its column i the forecast i+1 steps ahead of its issue (A, A, 2) [m], and
    how many of those are valid. Rows in the tracker's slot order.

    Args:
        steps: A, how many steps ahead the issued forecasts reach [-].
        dt: time between two updates [s].
        calibration_time: time constant of alpha's exponential moving average [s].
        alpha_min, alpha_max: bounds of alpha [-].
    """

    def __init__(
        self, steps: int, dt: float, calibration_time: float, alpha_min: float, alpha_max: float
    ) -> None:
        a = steps
        self._a, self._alpha_min, self._alpha_max = a, alpha_min, alpha_max
        self._weight = -math.expm1(-dt / calibration_time)  # alpha's EMA step weight
        self.alpha = np.ones((0, a))  # calibration ratios
        self._means = np.zeros((0, a, a, 2))  # issued forecast means [m]
        self._issued = np.zeros(0, dtype=np.int64)  # valid rows of means
        self._head = 0  # ring slot of the latest issued forecasts in means
        self._columns = np.arange(a)  # j: the forecasts issued j+1 updates ago
        self._rings = (np.arange(a)[:, None] - self._columns) % a  # head -> their ring slots

    def select(self, old: np.ndarray) -> None:
        """Re-stack: row i from the old row ``old[i]``, a fresh track (alpha 1, nothing
        issued) where ``old[i]`` < 0."""
        new = old < 0
        src = np.where(new, 0, old)
        a, n = self._a, len(old)
        if len(self.alpha):
            self.alpha, self._issued = self.alpha[src], self._issued[src]
            self._means = self._means[src]
        else:
            self.alpha, self._issued = np.ones((n, a)), np.zeros(n, np.int64)
            self._means = np.zeros((n, a, a, 2))
        self.alpha[new], self._issued[new] = 1.0, 0
        self._means[new] = 0.0

    def score(self, rows: np.ndarray | None, measured: np.ndarray, terms: np.ndarray) -> None:
        """Score the measured positions (R, 2) [m] of the tracks ``rows`` (a mask; None:
        all) against their stored forecasts for this instant and move each horizon's alpha
        toward its normalised squared error / 2 (horizons not yet issued are left alone).

        ``terms`` (R, A, 4): the covariances S (+ R) of those forecasts, by the tracks'
        ages (:meth:`~vo_gym.kalman.CovarianceSchedule.calibration_terms`): S00, 2 S01,
        S11, det S. The forecasts are kept in a ring over the last A updates
        (:meth:`issue`): the one issued j+1 updates ago is at ring slot (head - j) mod A,
        and its column j is its forecast for now."""
        a, j = self._a, self._columns
        means = self._means if rows is None else self._means[rows]
        # (R, A, 2): issued j+1 updates ago, j+1 steps ahead; ring slot (head - j) mod A
        means = means[:, self._rings[self._head], j]
        d = measured[:, None, :] - means
        a_, b2, c, det = terms[..., 0], terms[..., 1], terms[..., 2], terms[..., 3]
        d0, d1 = d[..., 0], d[..., 1]
        e2 = (c * d0**2 - b2 * d0 * d1 + a_ * d1**2) / det  # b2 * d0 * d1 = 2.0 * b * d0 * d1
        weight = self._weight
        alpha = self.alpha if rows is None else self.alpha[rows]
        issued = self._issued if rows is None else self._issued[rows]
        moved = (1.0 - weight) * alpha + (weight * 0.5) * e2  # = (1-w) alpha + w * 0.5 * e2
        moved = np.minimum(np.maximum(moved, self._alpha_min), self._alpha_max)  # np.clip's
        if len(issued) and issued.min() < a:
            moved = np.where(j[None, :] < issued[:, None], moved, alpha)
        if rows is None:
            self.alpha = moved
        else:
            self.alpha[rows] = moved

    def issue(self, means: np.ndarray) -> None:
        """Store every track's forecast means (H, A, 2) [m], 1..A steps ahead, in the next
        slot of the ring of the last A updates' forecasts."""
        self._head = (self._head + 1) % self._a
        self._means[:, self._head] = means
        self._issued = np.minimum(self._issued + 1, self._a)
