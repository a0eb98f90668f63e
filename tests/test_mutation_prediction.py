"""The tracker's public contract where the mutation run (``tests/benchmarks/mutation.py``)
found it loose: field names in its errors, zero radii, a Forecast's default calibration.
Written against the public API only (the tracker's internals are being rewritten)."""

from __future__ import annotations

import numpy as np
import pytest

from vo_gym.prediction import Forecast, ObstacleTracker, TrackerConfig

DT = 0.1


def test_a_forecast_without_calibration_has_ones_of_sigmas_shape():
    h, n = 2, 3
    fc = Forecast(
        ids=np.arange(h),
        radii=np.ones(h),
        positions=np.zeros((h, n + 1, 2)),
        velocities=np.zeros((h, n + 1, 2)),
        position_cov=np.zeros((h, n + 1, 2, 2)),
        sigma=np.zeros((h, n + 1)),
        inflated_radii=np.ones((h, n + 1)),
        dt=DT,
    )
    assert isinstance(fc.calibration, np.ndarray)
    assert np.array_equal(fc.calibration, np.ones((h, n + 1)))
    assert fc.n_steps == n


def test_tracker_errors_name_the_field():
    with pytest.raises(ValueError, match=r"^config must be a TrackerConfig, got dict$"):
        ObstacleTracker({"dt": DT})
    with pytest.raises(ValueError, match=r"^TrackerConfig\.dt must be set \(the control period"):
        ObstacleTracker(TrackerConfig())
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    ok = (np.array([1, 2]), np.ones(2), np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2))
    nan = np.full((2, 2), np.nan)
    cases = [
        (r"^ids must have shape \(K,\)", (np.ones((2, 1), int), *ok[1:])),
        (r"^ids must be integers", (np.array([1.0, 2.0]), *ok[1:])),
        (r"^positions ", (*ok[:2], nan, *ok[3:])),
        (r"^velocities ", (*ok[:3], nan, ok[4])),
        (r"^radii ", (*ok[:4], np.array([np.nan, 1.0]))),
        (r"^radii must be in \[0, inf\), got a negative value$", (*ok[:4], -np.ones(2))),
    ]
    for match, args in cases:
        with pytest.raises(ValueError, match=match):
            tracker.update(*args)


def test_zero_radius_obstacles_are_tracked():
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    tracker.update(np.array([7]), np.ones(1), np.array([[1.0, 2.0]]), np.zeros((1, 2)), [0.0])
    fc = tracker.forecast(2)
    assert list(fc.ids) == [7] and np.array_equal(fc.radii, [0.0])
