"""Constant-acceleration obstacle tracking: convergence, forecasts, identities, validation."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from hypothesis import given, settings
from hypothesis import strategies as st

from vo_gym.interface import parse_observation
from vo_gym.kalman import ca_process_noise, ca_transition, forecast_covariances, make_ca_filter
from vo_gym.prediction import ObstacleTracker, TrackerConfig

DT = 0.1


def _true_motion(p0, v0, a, t):
    """Exact constant-acceleration positions and velocities at times t: (T, 2) each."""
    t = t[:, None]
    return p0 + v0 * t + 0.5 * a * t * t, v0 + a * t


def _run(tracker, rng, p0, v0, a, n_steps, sigma_p, sigma_v):
    """Feed n_steps noisy measurements of CA motions (H obstacles); return the true states."""
    h = len(p0)
    t = DT * np.arange(n_steps)
    truth = [_true_motion(p0[i], v0[i], a[i], t) for i in range(h)]
    for k in range(n_steps):
        pos = np.array([tr[0][k] for tr in truth]) + rng.normal(0.0, sigma_p, (h, 2))
        vel = np.array([tr[1][k] for tr in truth]) + rng.normal(0.0, sigma_v, (h, 2))
        tracker.update(np.arange(h), np.ones(h), pos, vel, np.full(h, 0.3))
    return truth


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_estimates_converge_to_a_true_constant_acceleration_motion(seed):
    rng = np.random.default_rng(seed)
    sigma = 0.2  # [m] and [m/s], per axis
    cfg = TrackerConfig(dt=DT, process_noise=1e-3, position_noise=sigma, velocity_noise=sigma)
    tracker = ObstacleTracker(cfg)
    p0 = np.array([[0.0, 0.0], [5.0, -3.0]])
    v0 = np.array([[1.0, 0.5], [-0.5, 0.2]])
    a = np.array([[0.3, -0.2], [-0.1, 0.4]])
    errors = []  # (step, obstacle, [position, velocity, acceleration]) error norms
    for k in range(100):
        pos, vel = p0 + v0 * k * DT + 0.5 * a * (k * DT) ** 2, v0 + a * k * DT
        noisy = (pos + rng.normal(0.0, sigma, (2, 2)), vel + rng.normal(0.0, sigma, (2, 2)))
        tracker.update(np.array([4, 8]), np.ones(2), *noisy, np.full(2, 0.3))
        x = np.array([tracker.filters[i].x[:, 0] for i in (4, 8)])
        truth = np.stack([pos, vel, a], axis=1)
        errors.append(np.linalg.norm(x.reshape(2, 3, 2) - truth, axis=-1))
    rms_last = np.sqrt(np.mean(np.square(errors[-20:]), axis=(0, 1)))
    raw_rms = sigma * np.sqrt(2.0)  # RMS norm of a raw 2-D measurement error
    assert rms_last[0] < 0.5 * raw_rms
    assert rms_last[1] < 0.5 * raw_rms
    assert rms_last[2] < 0.08  # [m/s^2]; acceleration is never measured
    # The forecast of the next second follows the true motion too.
    fc = tracker.forecast(10)
    t_future = DT * (99 + np.arange(11))
    for i in range(2):
        pos, vel = _true_motion(p0[i], v0[i], a[i], t_future)
        assert np.max(np.linalg.norm(fc.positions[i] - pos, axis=1)) < 0.35
        assert np.max(np.linalg.norm(fc.velocities[i] - vel, axis=1)) < 0.2


def _tracker_with_history(seed=5, h=4, n=30, **overrides):
    rng = np.random.default_rng(seed)
    cfg = TrackerConfig(dt=DT, **overrides)
    tracker = ObstacleTracker(cfg)
    p0 = rng.uniform(-5.0, 5.0, (h, 2))
    v0 = rng.uniform(-1.0, 1.0, (h, 2))
    a = rng.uniform(-0.5, 0.5, (h, 2))
    _run(tracker, rng, p0, v0, a, n, cfg.position_noise, cfg.velocity_noise)
    return tracker


@pytest.mark.parametrize("dt", [None, 0.25])
def test_vectorized_forecast_equals_filterpy_predict_loop(dt):
    tracker = _tracker_with_history()
    n = 15
    fc = tracker.forecast(n, dt=dt)
    step = DT if dt is None else dt
    q = tracker.config.process_noise
    rng = np.random.default_rng(11)
    correlated = []  # covariances with correlations, so sigma's eigen-part counts
    for h, ident in enumerate(fc.ids):
        kf = copy.deepcopy(tracker.filters[int(ident)])
        if dt is not None:
            kf.F, kf.Q = ca_transition(step), ca_process_noise(step, q)
        m = rng.normal(0.0, 0.3, (6, 6))
        twin = copy.deepcopy(kf)
        twin.P = m @ m.T + 1e-3 * np.eye(6)
        correlated.append(twin.P.copy())
        twin_cov, twin_sigma = forecast_covariances(twin.P[None], step, q, n)
        for k in range(n + 1):
            if k:
                kf.predict()
                twin.predict()
            assert np.allclose(fc.positions[h, k], kf.x[0:2, 0], rtol=1e-12, atol=1e-12)
            assert np.allclose(fc.velocities[h, k], kf.x[2:4, 0], rtol=1e-12, atol=1e-12)
            for cov, sigma, f in (
                (fc.position_cov[h, k], fc.sigma[h, k], kf),
                (twin_cov[0, k], twin_sigma[0, k], twin),
            ):
                assert np.allclose(cov, f.P[0:2, 0:2], rtol=1e-10, atol=1e-14)
                eig_max = np.linalg.eigvalsh(f.P[0:2, 0:2])[-1]
                assert sigma == pytest.approx(np.sqrt(eig_max), rel=1e-9)
    # stacked, each matrix as on its own
    stacked = forecast_covariances(np.array(correlated), step, q, n)
    for h, p in enumerate(correlated):
        alone = forecast_covariances(p[None], step, q, n)
        assert np.array_equal(stacked[0][h], alone[0][0])
        assert np.array_equal(stacked[1][h], alone[1][0])
    assert fc.dt == step


def test_forecast_matches_constant_acceleration_kinematics():
    tracker = _tracker_with_history()
    fc = tracker.forecast(8, dt=0.2)
    t = 0.2 * np.arange(9)
    for h, ident in enumerate(fc.ids):
        x = tracker.filters[int(ident)].x[:, 0]
        pos, vel = _true_motion(x[0:2], x[2:4], x[4:6], t)
        assert np.allclose(fc.positions[h], pos, atol=1e-12)
        assert np.allclose(fc.velocities[h], vel, atol=1e-12)


def test_uncertainty_grows_with_the_horizon_and_inflation_is_capped():
    tracker = _tracker_with_history(inflation_k=2.0, max_inflation=0.5)
    fc = tracker.forecast(20)
    trace = np.trace(fc.position_cov, axis1=-2, axis2=-1)
    assert np.all(np.diff(trace, axis=1) > 0.0)
    assert np.all(np.diff(fc.sigma, axis=1) > 0.0)
    inflation = fc.inflated_radii - fc.radii[:, None]
    assert np.allclose(inflation, np.minimum(2.0 * fc.sigma, 0.5))
    assert np.all(np.diff(inflation, axis=1) >= 0.0)
    assert inflation[:, 0].max() < 0.5 and np.allclose(inflation[:, -1], 0.5)
    # Covariances stay symmetric positive definite.
    assert np.allclose(fc.position_cov, fc.position_cov.swapaxes(-1, -2))
    assert np.all(np.linalg.eigvalsh(fc.position_cov) > 0.0)


def test_tracks_follow_identities_across_slots():
    cfg = TrackerConfig(dt=DT)
    tracker = ObstacleTracker(cfg)
    pos = {7: np.array([0.0, 0.0]), 3: np.array([10.0, 0.0]), 9: np.array([0.0, -8.0])}
    vel = {7: np.array([1.0, 0.0]), 3: np.array([0.0, 1.0]), 9: np.array([-1.0, 0.0])}

    def feed(slots, mask, step):
        ids = np.array([s if s is not None else -1 for s in slots])
        p = np.array([pos[s] + vel[s] * DT * step if s is not None else [0, 0] for s in slots])
        v = np.array([vel[s] if s is not None else [0, 0] for s in slots])
        tracker.update(ids, np.array(mask), p, v, np.array([0.3, 0.5, 0.4])[: len(slots)])

    feed([7, 3, None], [1, 1, 0], 0)
    assert list(tracker.ids) == [7, 3]
    fresh_p = tracker.state(7)[1]
    feed([3, 7, None], [1, 1, 0], 1)  # re-ordered slots
    assert list(tracker.ids) == [3, 7]
    p7 = tracker.state(7)[1]
    assert np.all(np.diag(p7)[:4] < np.diag(fresh_p)[:4])  # updated, not restarted
    fc = tracker.forecast(0)
    assert np.allclose(fc.positions[:, 0], [pos[3] + vel[3] * DT, pos[7] + vel[7] * DT], atol=0.05)
    assert np.allclose(fc.radii, [0.3, 0.5])  # radii follow the slots they were measured in
    feed([9, 7, 3], [1, 1, 0], 2)  # 9 is new, 3 is lost (masked out)
    assert list(tracker.ids) == [9, 7]
    assert 3 not in tracker.filters
    assert np.allclose(tracker.filters[9].x[:, 0], [*pos[9] + vel[9] * 2 * DT, *vel[9], 0, 0])
    assert not np.allclose(tracker.state(7)[1], fresh_p)  # 7 goes on (not restarted)
    feed([3, None, None], [1, 0, 0], 3)  # 3 comes back: a fresh track
    assert list(tracker.ids) == [3] and len(tracker) == 1
    assert np.allclose(tracker.filters[3].x[4:6, 0], 0.0)
    tracker.reset()
    assert len(tracker) == 0


def test_forecast_without_tracks_has_empty_arrays_of_the_right_shapes():
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    tracker.update(np.array([-1, -1]), np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2))
    fc = tracker.forecast(12)
    assert fc.ids.shape == (0,) and fc.radii.shape == (0,)
    assert fc.positions.shape == (0, 13, 2) and fc.velocities.shape == (0, 13, 2)
    assert fc.position_cov.shape == (0, 13, 2, 2)
    assert fc.sigma.shape == (0, 13) and fc.inflated_radii.shape == (0, 13)
    assert fc.n_steps == 12
    tracker.update(np.zeros(0, int), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    assert tracker.forecast(3).positions.shape == (0, 4, 2)


def test_make_ca_filter_model_matrices():
    kf = make_ca_filter(0.2, 0.7, 0.05, 0.1, initial_accel_std=2.0)
    x = np.array([1.0, 2.0, 0.5, -0.5, 0.1, 0.3])
    t = 0.2
    expected = np.concatenate([x[0:2] + x[2:4] * t + 0.5 * x[4:6] * t * t, x[2:4] + x[4:6] * t])
    assert np.allclose((kf.F @ x)[:4], expected)
    assert np.allclose((kf.F @ x)[4:], x[4:])
    assert np.allclose(kf.Q, Q_continuous_white_noise(3, 0.2, 0.7, 2, order_by_dim=False))
    assert kf.Q[4, 4] == pytest.approx(0.7 * 0.2)  # accel variance grows by q per second
    assert np.allclose(kf.H @ x, x[:4])
    assert np.allclose(np.diag(kf.R), [0.05**2, 0.05**2, 0.1**2, 0.1**2])
    assert np.allclose(np.diag(kf.P), [0.05**2, 0.05**2, 0.1**2, 0.1**2, 4.0, 4.0])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dt", 0.0),
        ("dt", float("inf")),
        ("process_noise", -1.0),
        ("position_noise", 0.0),
        ("velocity_noise", float("nan")),
        ("initial_accel_std", 0.0),
        ("inflation_k", -0.5),
        ("max_inflation", -1.0),
    ],
)
def test_bad_config_raises_value_error_naming_the_field(field, value):
    kwargs = {"dt": DT, field: value}
    with pytest.raises(ValueError, match=f"TrackerConfig.{field}"):
        TrackerConfig(**kwargs)


def test_config_edge_values_are_accepted():
    cfg = TrackerConfig(dt=DT, inflation_k=0.0, max_inflation=float("inf"))
    assert dataclasses.replace(cfg, max_inflation=0.0).max_inflation == 0.0


def test_config_without_dt_is_a_template_a_tracker_refuses():
    """dt may be left None (a planner nesting the config fills in its control period)."""
    template = TrackerConfig(inflation_k=1.0)
    assert template.dt is None
    with pytest.raises(ValueError, match=r"TrackerConfig\.dt"):
        ObstacleTracker(template)
    assert ObstacleTracker(dataclasses.replace(template, dt=DT)).config.dt == DT


def test_bad_measurements_raise_value_error_naming_the_field():
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    ok = (np.array([1, 2]), np.ones(2), np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2))
    cases = {
        "mask": (ok[0], np.ones(3), *ok[2:]),
        "positions": (*ok[:2], np.zeros((2, 3)), *ok[3:]),
        "velocities": (*ok[:3], np.full((2, 2), np.nan), ok[4]),
        "radii": (*ok[:4], -np.ones(2)),
        "ids": (np.array([4, 4]), *ok[1:]),
    }
    for name, args in cases.items():
        with pytest.raises(ValueError, match=name):
            tracker.update(*args)
    with pytest.raises(ValueError, match="n_steps"):
        tracker.forecast(-1)
    with pytest.raises(ValueError, match="dt"):
        tracker.forecast(3, dt=0.0)


def test_observe_takes_the_valid_obstacles_of_an_observation():
    obs = {
        "robot": np.zeros(10, np.float32),
        "goal": np.zeros(2, np.float32),
        "obstacles": np.array([[1, 2, 0.5, 0, 0.3], [0, 0, 0, 0, 0], [4, 5, 0, -1, 0.6]], "f4"),
        "obstacle_mask": np.array([1, 0, 1], np.int8),
        "obstacle_id": np.array([12, -1, 30], np.int32),
    }
    tracker = ObstacleTracker(TrackerConfig(dt=DT))
    tracker.observe(parse_observation(obs))
    fc = tracker.forecast(2)
    assert list(fc.ids) == [12, 30]
    assert np.allclose(fc.radii, [0.3, 0.6])
    assert np.allclose(fc.positions[:, 0], [[1, 2], [4, 5]])
    assert np.allclose(fc.positions[:, 2], [[1.1, 2], [4, 4.8]])


def test_make_ca_filter_rejects_bad_noise():
    with pytest.raises(ValueError, match="velocity_noise"):
        make_ca_filter(0.1, 1.0, 0.05, -0.1)
    with pytest.raises(ValueError, match="dt"):
        make_ca_filter(0.0, 1.0, 0.05, 0.1)


# ---------------------------------------------------------------------------------------
# Adaptive inflation: the calibration ratio alpha learnt from each track's own misses
# ---------------------------------------------------------------------------------------


def _adaptive(**overrides):
    return ObstacleTracker(TrackerConfig(dt=DT, adaptive=True, **overrides))


def _feed(tracker, states, rng=None, noise=(0.0, 0.0)):
    """Feed positions/velocities (T, H, 4) with optional Gaussian sensor noise [m, m/s]."""
    for x in states:
        pos, vel = x[:, :2], x[:, 2:4]
        if rng is not None:
            pos = pos + rng.normal(0.0, noise[0], pos.shape)
            vel = vel + rng.normal(0.0, noise[1], vel.shape)
        h = len(x)
        tracker.update(np.arange(h), np.ones(h), pos, vel, np.full(h, 0.3))


def _constant_velocity(n, p0=(1.0, 0.0), v=(0.8, -0.5)):
    t = DT * np.arange(n)[:, None]
    pos = np.asarray(p0) + t * np.asarray(v)
    return np.concatenate([pos, np.broadcast_to(v, pos.shape)], axis=1)[:, None, :]


def _ornstein_uhlenbeck(n, rng, theta=1.0, sigma=2.0):
    """An erratic obstacle: velocity mean-reverting with rate theta [1/s], noise sigma
    [m/s/sqrt(s)] (Euler-Maruyama at DT); returns (n, 1, 4) position and velocity."""
    p, v = np.zeros(2), np.array([1.0, 0.0])
    out = np.empty((n, 1, 4))
    for k in range(n):
        out[k, 0] = np.concatenate([p, v])
        v = v - theta * v * DT + sigma * np.sqrt(DT) * rng.normal(size=2)
        p = p + v * DT
    return out


def _filter_model_motion(n, rng, cfg):
    """Motion drawn from the filter's own model: x' = F x + w, w ~ N(0, Q); (n, 1, 4)."""
    f, q = ca_transition(DT), ca_process_noise(DT, cfg.process_noise)
    w = rng.multivariate_normal(np.zeros(6), q, size=n, method="eigh")
    x, out = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), np.empty((n, 1, 4))
    for k in range(n):
        out[k, 0] = x[:4]
        x = f @ x + w[k]
    return out


def test_adaptive_off_is_the_fixed_schedule_and_on_keeps_the_filter():
    fixed = _tracker_with_history()
    assert fixed.calibration.shape == (4, 10) and np.all(fixed.calibration == 1.0)
    fc = fixed.forecast(12)
    assert np.all(fc.calibration == 1.0) and fc.calibration.shape == fc.sigma.shape
    assert np.array_equal(fc.inflated_radii, fc.radii[:, None] + np.minimum(2.0 * fc.sigma, 1.0))
    adaptive = _tracker_with_history(adaptive=True)
    fa = adaptive.forecast(12)
    for name in ("ids", "radii", "positions", "velocities", "position_cov", "sigma"):
        assert np.array_equal(getattr(fa, name), getattr(fc, name)), name
    assert not np.all(fa.calibration == 1.0)


def test_constant_velocity_without_noise_shrinks_alpha_and_inflation():
    states = _constant_velocity(100)
    tracker, fixed = _adaptive(), ObstacleTracker(TrackerConfig(dt=DT))
    _feed(tracker, states)
    _feed(fixed, states)
    alpha = tracker.calibration[0]
    assert np.all(alpha < 0.05), alpha  # measured: all at alpha_min = 0.01
    fa, fc = tracker.forecast(10), fixed.forecast(10)
    assert np.all(fa.inflated_radii[:, 1:] < fc.inflated_radii[:, 1:])
    assert np.allclose(fa.inflated_radii - fa.radii, 2.0 * np.sqrt(fa.calibration) * fa.sigma)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_erratic_ornstein_uhlenbeck_obstacle_raises_alpha(seed):
    rng = np.random.default_rng(seed)
    tracker = _adaptive()
    cfg = tracker.config
    _feed(tracker, _ornstein_uhlenbeck(150, rng), rng, (cfg.position_noise, cfg.velocity_noise))
    alpha = tracker.calibration[0]
    assert np.all(alpha > 1.0), alpha  # measured: 1.9-3.0 one step ahead, 14-25 at 1 s
    assert alpha[-1] > 5.0
    fa = tracker.forecast(10)
    fixed = np.minimum(2.0 * fa.sigma, cfg.max_inflation)
    assert np.all(fa.inflated_radii - fa.radii >= fixed)


def test_sensor_noise_matching_r_keeps_alpha_near_one():
    """Motion from the filter's own model, measured with the filter's R: alpha ~ 1.

    Measured over 20 seeds, steps 100-299: the mean alpha per horizon 1.00-1.02, each
    seed's time-average (over horizons) 0.84-1.12, each seed's per-horizon average
    0.74-1.34.
    """
    cfg = TrackerConfig(dt=DT, adaptive=True)
    averages = []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        tracker = ObstacleTracker(cfg)
        states = _filter_model_motion(300, rng, cfg)
        history = []
        for k in range(300):
            _feed(tracker, states[k : k + 1], rng, (cfg.position_noise, cfg.velocity_noise))
            if k >= 100:
                history.append(tracker.calibration[0])
        averages.append(np.mean(history, axis=0))
    averages = np.array(averages)  # (seeds, A)
    assert np.all(np.abs(averages.mean(axis=0) - 1.0) < 0.1)
    assert np.all((averages.mean(axis=1) > 0.7) & (averages.mean(axis=1) < 1.4))
    assert np.all((averages > 0.5) & (averages < 2.0))


def test_alpha_is_per_track():
    """A steady and an erratic obstacle tracked together learn what each learns alone."""
    n = 150
    steady = _constant_velocity(n)
    erratic = _ornstein_uhlenbeck(n, np.random.default_rng(3))
    both = _adaptive()
    _feed(both, np.concatenate([steady, erratic], axis=1))
    alone = [_adaptive(), _adaptive()]
    _feed(alone[0], steady)
    _feed(alone[1], erratic)
    alpha = both.calibration
    assert np.array_equal(alpha[0], alone[0].calibration[0])
    assert np.array_equal(alpha[1], alone[1].calibration[0])
    assert np.all(alpha[0] < 0.05) and np.all(alpha[1] > 1.0)
    fc = both.forecast(10)
    inflation = fc.inflated_radii - fc.radii[:, None]
    assert np.all(inflation[0, 1:] < inflation[1, 1:])


def test_forecast_interpolates_alpha_over_its_own_steps():
    tracker = _adaptive(calibration_steps=4)
    _feed(tracker, _ornstein_uhlenbeck(60, np.random.default_rng(0)))
    alpha = tracker.calibration[0]  # at 0.1, 0.2, 0.3, 0.4 s
    same = tracker.forecast(6).calibration[0]
    assert np.array_equal(same, np.concatenate([alpha[:1], alpha, alpha[-1:].repeat(2)]))
    half = tracker.forecast(4, dt=0.05).calibration[0]  # at 0, 0.05, ..., 0.2 s
    assert np.allclose(half, [alpha[0], alpha[0], alpha[0], 0.5 * (alpha[0] + alpha[1]), alpha[1]])


def test_a_new_track_starts_calibrated_and_a_returning_identity_starts_again():
    tracker = _adaptive()
    _feed(tracker, _constant_velocity(50))
    assert np.all(tracker.calibration < 0.05)
    tracker.update(np.array([1]), np.ones(1), np.zeros((1, 2)), np.zeros((1, 2)), np.ones(1))
    assert np.all(tracker.calibration == 1.0)  # identity 0 ended, identity 1 is new
    tracker.update(np.array([0, 1]), np.ones(2), np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2))
    assert np.all(tracker.calibration[0] == 1.0)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(1e-3, 1e3),
    st.floats(0.01, 1.0),
    st.floats(1.0, 100.0),
)
def test_alpha_stays_within_its_bounds(seed, scale, alpha_min, alpha_max):
    """Whatever the measurements (here random walks of any scale), alpha is in bounds."""
    rng = np.random.default_rng(seed)
    tracker = _adaptive(alpha_min=alpha_min, alpha_max=alpha_max, calibration_time=0.2)
    states = np.cumsum(rng.normal(0.0, scale, (40, 2, 4)), axis=0)
    for k, x in enumerate(states):
        _feed(tracker, x[None])
        alpha = tracker.calibration
        assert np.all((alpha >= alpha_min) & (alpha <= alpha_max)), (k, alpha)
    inflation = tracker.forecast(15).inflated_radii - 0.3
    assert np.all(inflation <= tracker.config.max_inflation + 1e-12)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("adaptive", 1),
        ("calibration_steps", 0),
        ("calibration_time", 0.0),
        ("alpha_min", 0.0),
        ("alpha_min", 1.5),
        ("alpha_max", 0.5),
        ("alpha_max", float("inf")),
    ],
)
def test_bad_adaptive_options_raise_value_error_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"TrackerConfig.{field}"):
        TrackerConfig(dt=DT, **{field: value})


# --- the batched filters against filterpy's own predict/update -------------------------


class _ReferenceTracker:
    """The tracker as one filterpy KalmanFilter per identity, stepped with filterpy's own
    ``predict()`` and ``update()``, with the adaptive calibration written per track in
    plain loops: the independent check of the batched tracker."""

    def __init__(self, cfg):
        self.cfg, self.tracks = cfg, {}

    def update(self, ids, positions, velocities):
        cfg, a = self.cfg, self.cfg.calibration_steps
        weight = -np.expm1(-cfg.dt / cfg.calibration_time)
        tracks = {}
        for i, ident in enumerate(ids):
            z = np.concatenate([positions[i], velocities[i]])
            if ident not in self.tracks:
                kf = make_ca_filter(
                    cfg.dt, cfg.process_noise, cfg.position_noise, cfg.velocity_noise
                )
                kf.x = np.concatenate([z, np.zeros(2)])[:, None]
                tracks[ident] = {"kf": kf, "alpha": np.ones(a), "issued": []}
                continue
            t = tracks[ident] = self.tracks[ident]
            t["kf"].predict()
            for j, (mean, cov) in enumerate(t["issued"]):  # j+1 updates ago
                d = positions[i] - mean[j]
                e2 = d @ np.linalg.solve(cov[j], d)
                new = (1.0 - weight) * t["alpha"][j] + weight * 0.5 * e2
                t["alpha"][j] = min(max(new, cfg.alpha_min), cfg.alpha_max)
            t["kf"].update(z)
        for t in tracks.values():  # issue the forecasts 1..A steps ahead, newest first
            kf = copy.deepcopy(t["kf"])
            means, covs = [], []
            for _ in range(a):
                kf.predict()
                means.append(kf.x[:2, 0].copy())
                covs.append(kf.P[:2, :2] + cfg.position_noise**2 * np.eye(2))
            t["issued"] = [(np.array(means), np.array(covs)), *t["issued"]][:a]
        self.tracks = tracks


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_steps=st.integers(1, 12),
    adaptive=st.booleans(),
)
def test_batched_filters_equal_filterpy_predict_update_with_births_and_deaths(
    seed, n_steps, adaptive
):
    rng = np.random.default_rng(seed)
    cfg = TrackerConfig(dt=DT, adaptive=adaptive, calibration_steps=int(rng.integers(1, 6)))
    tracker, reference = ObstacleTracker(cfg), _ReferenceTracker(cfg)
    for _ in range(n_steps):
        # a random subset of 8 identities, in random slot order: tracks are born and die
        ids = rng.permutation(8)[: rng.integers(0, 9)]
        pos = rng.uniform(-5.0, 5.0, (len(ids), 2))
        vel = rng.uniform(-2.0, 2.0, (len(ids), 2))
        tracker.update(ids, np.ones(len(ids)), pos, vel, np.full(len(ids), 0.3))
        reference.update(ids.tolist(), pos, vel)
        assert tracker.ids.tolist() == ids.tolist()
        for h, ident in enumerate(ids.tolist()):
            x, p = tracker.state(ident)
            kf = reference.tracks[ident]["kf"]
            np.testing.assert_allclose(x, kf.x[:, 0], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(p, kf.P, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(tracker.filters[ident].P, kf.P, rtol=1e-12, atol=1e-12)
            if adaptive:
                alpha = reference.tracks[ident]["alpha"]
                np.testing.assert_allclose(tracker.calibration[h], alpha, rtol=1e-9)
