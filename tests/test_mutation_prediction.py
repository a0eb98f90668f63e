"""The tracker's public contract where the mutation run (``tests/studies/mutation.py``)
found it loose: field names in its errors, zero radii, a Forecast's default calibration.
Written against the public API only (the tracker's internals are being rewritten)."""

from __future__ import annotations

import logging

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


# --- found by the re-measure after the batched rewrite ---------------------------------


def test_config_options_are_normalised_and_bounded_with_exact_messages():
    cfg = TrackerConfig(dt=DT, adaptive=np.bool_(True), calibration_steps=3.0)
    assert type(cfg.adaptive) is bool and cfg.adaptive is True
    assert type(cfg.calibration_steps) is int and cfg.calibration_steps == 3
    edges = TrackerConfig(dt=DT, calibration_steps=1000, alpha_min=1.0, alpha_max=1.0)
    assert (edges.calibration_steps, edges.alpha_min, edges.alpha_max) == (1000, 1.0, 1.0)
    assert TrackerConfig(dt=DT, calibration_steps=1).calibration_steps == 1
    bad = [
        ({"adaptive": 1}, r"^TrackerConfig\.adaptive must be a bool, got 1$"),
        ({"calibration_steps": 0}, r"^TrackerConfig\.calibration_steps must be .*\[1, 1000\]"),
        ({"calibration_steps": 1001}, r"^TrackerConfig\.calibration_steps must be .*\[1, 1000\]"),
        ({"alpha_min": 0.0}, r"^TrackerConfig\.alpha_min must be in \(0, 1\], got 0\.0$"),
        ({"alpha_min": 1.01}, r"^TrackerConfig\.alpha_min must be in \(0, 1\], got 1\.01$"),
        ({"alpha_max": 0.99}, r"^TrackerConfig\.alpha_max must be in \[1, inf\), got 0\.99$"),
        ({"alpha_max": np.inf}, r"^TrackerConfig\.alpha_max must be in \[1, inf\), got inf$"),
    ]
    for kwargs, match in bad:
        with pytest.raises(ValueError, match=match):
            TrackerConfig(dt=DT, **kwargs)


@pytest.mark.parametrize(
    "field", ["dt", "process_noise", "position_noise", "velocity_noise", "initial_accel_std"]
)
def test_positive_real_fields_refuse_zero_and_inf(field):
    for value in (0.0, np.inf):
        with pytest.raises(ValueError, match=rf"^TrackerConfig\.{field} must be in \(0, inf\)"):
            TrackerConfig(**{"dt": DT, field: value})


def test_forecast_errors_name_n_steps_and_dt():
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    with pytest.raises(ValueError, match=r"^n_steps must be an integer in \[0, inf\]"):
        tracker.forecast(-1)
    with pytest.raises(ValueError, match=r"^dt must be in \(0, inf\), got 0\.0$"):
        tracker.forecast(3, dt=0.0)


def test_a_new_track_starts_with_the_configured_acceleration_prior():
    cfg = TrackerConfig(dt=DT, position_noise=0.2, velocity_noise=0.3, initial_accel_std=2.5)
    tracker = ObstacleTracker(cfg)
    tracker.update(
        np.array([4]), np.ones(1), np.array([[1.0, 2.0]]), np.array([[0.5, -1.0]]), [0.3]
    )
    x, p = tracker.state(4)
    assert np.array_equal(x, [1.0, 2.0, 0.5, -1.0, 0.0, 0.0])
    assert np.array_equal(p, np.diag([0.2**2, 0.2**2, 0.3**2, 0.3**2, 6.25, 6.25]))


def test_alpha_moves_by_the_exponential_weight_of_dt_over_calibration_time():
    """One track, A = 1: alpha = (1 - w) * 1 + w * e2 / 2 with w = 1 - exp(-dt / tau) and
    e2 the squared error of the measured position normalised by the one-step forecast's
    covariance plus the measurement noise (computed here with a filterpy filter)."""
    from vo_gym.kalman import make_ca_filter

    tau, sigma_p = 0.37, 0.05
    cfg = TrackerConfig(dt=DT, adaptive=True, calibration_steps=1, calibration_time=tau)
    tracker = ObstacleTracker(cfg)
    p0, v0 = np.array([1.0, 2.0]), np.array([0.5, -1.0])
    tracker.update(np.array([9]), np.ones(1), p0[None], v0[None], [0.3])
    kf = make_ca_filter(DT, cfg.process_noise, sigma_p, cfg.velocity_noise)
    kf.x = np.concatenate([p0, v0, [0.0, 0.0]])[:, None]
    kf.predict()
    mean, cov = kf.x[:2, 0], kf.P[:2, :2] + sigma_p**2 * np.eye(2)
    measured = np.array([1.3, 1.75])
    tracker.update(np.array([9]), np.ones(1), measured[None], v0[None], [0.3])
    d = measured - mean
    e2 = d @ np.linalg.solve(cov, d)
    w = 1.0 - np.exp(-DT / tau)
    expected = (1.0 - w) + w * 0.5 * e2
    assert 1.0 < expected < cfg.alpha_max
    assert tracker.calibration[0, 0] == pytest.approx(expected, rel=1e-12)


def test_track_births_and_deaths_are_logged_at_debug(caplog):
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    zeros = np.zeros((2, 2))
    with caplog.at_level(logging.DEBUG, logger="vo_gym.prediction"):
        tracker.update(np.array([4, 7]), np.ones(2), zeros, zeros, np.ones(2))
        tracker.update(np.array([7, 9]), np.ones(2), zeros, zeros, np.ones(2))
    messages = [r.getMessage() for r in caplog.records if r.name == "vo_gym.prediction"]
    assert messages == ["track 4 started", "track 7 started", "track 4 ended", "track 9 started"]
    assert all(r.levelno == logging.DEBUG for r in caplog.records)


def test_a_new_tracker_forecasts_nothing():
    for adaptive in (False, True):
        tracker = ObstacleTracker(TrackerConfig(dt=DT, adaptive=adaptive, calibration_steps=2))
        assert len(tracker) == 0 and tracker.ids.shape == (0,)
        fc = tracker.forecast(2)
        assert fc.ids.shape == (0,) and fc.radii.shape == (0,)
        assert fc.positions.shape == fc.velocities.shape == (0, 3, 2)
        assert fc.position_cov.shape == (0, 3, 2, 2) and fc.inflated_radii.shape == (0, 3)
        assert tracker.calibration.shape == (0, 2)


def _two_tracks_then_reset(adaptive: bool) -> ObstacleTracker:
    tracker = ObstacleTracker(TrackerConfig(dt=DT, adaptive=adaptive, calibration_steps=2))
    z = np.zeros((2, 2))
    for _ in range(2):
        tracker.update(np.array([1, 2]), np.ones(2), z, z, np.ones(2))
    tracker.reset()
    return tracker


def test_reset_drops_every_track():
    for adaptive in (False, True):
        tracker = _two_tracks_then_reset(adaptive)
        assert len(tracker) == 0 and tracker.ids.shape == (0,)
        assert tracker.calibration.shape == (0, 2)
        tracker.update(np.array([5]), np.ones(1), np.ones((1, 2)), np.zeros((1, 2)), [0.4])
        fc = tracker.forecast(1)
        assert fc.ids.tolist() == [5] and fc.positions.shape == (1, 2, 2)
        assert np.array_equal(tracker.calibration, np.ones((1, 2)))


def test_a_reset_tracker_forecasts_nothing():
    fc = _two_tracks_then_reset(adaptive=False).forecast(2)
    assert fc.radii.shape == (0,) and fc.inflated_radii.shape == (0, 3)


def test_a_tracks_filter_snapshot_holds_a_state_column():
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    tracker.update(np.array([3]), np.ones(1), np.array([[1.0, 2.0]]), np.zeros((1, 2)), [0.2])
    kf = tracker.filters[3]
    assert kf.x.shape == (6, 1) and kf.P.shape == (6, 6)
    assert np.array_equal(kf.x[:, 0], [1.0, 2.0, 0.0, 0.0, 0.0, 0.0])
