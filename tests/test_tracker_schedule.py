"""The tracker's covariances by age (:class:`vo_gym.kalman.CovarianceSchedule`) against
the plain batched filter that keeps one covariance per track: states, covariances,
calibration ratios and forecasts bit for bit, over long tracks (past the table's fold
into its period), with tracks starting and ending at random. Units: m, m/s, s."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vo_gym.kalman import (
    CovarianceSchedule,
    batch_predict,
    batch_update,
    horizon_weights,
    largest_std,
    make_ca_filter,
    propagators,
)
from vo_gym.prediction import ObstacleTracker, TrackerConfig


class PlainTracker:
    """The tracker as it was before the schedule: every track's P stacked and updated,
    the issued forecast covariances kept in the ring beside the means."""

    def __init__(self, cfg: TrackerConfig) -> None:
        self.cfg = cfg
        self.model = make_ca_filter(
            cfg.dt, cfg.process_noise, cfg.position_noise, cfg.velocity_noise,
            cfg.initial_accel_std,
        )  # fmt: skip
        a = cfg.calibration_steps
        self.ids: list[int] = []
        self.x, self.p = np.zeros((0, 6, 1)), np.zeros((0, 6, 6))
        self.alpha, self.issued = np.ones((0, a)), np.zeros(0, np.int64)
        self.means, self.covs = np.zeros((0, a, a, 2)), np.zeros((0, a, a, 2, 2))
        self.head, self.radii = 0, np.zeros(0)
        self.weight = -np.expm1(-cfg.dt / cfg.calibration_time)
        self.measured = cfg.position_noise**2 * np.eye(2)

    def update(self, ids, positions, velocities, radii) -> None:
        m, a = self.model, self.cfg.calibration_steps
        z = np.concatenate([positions, velocities], axis=1)[:, :, None]
        self.radii = radii.astype(np.float64)
        slot = {ident: h for h, ident in enumerate(self.ids)}
        old = np.array([slot.get(i, -1) for i in ids], dtype=np.int64)
        kept, src = old >= 0, np.where(old >= 0, old, 0)
        if len(self.x):
            self.x, self.p = self.x[src], self.p[src]
            self.alpha, self.issued = self.alpha[src], self.issued[src]
            self.means, self.covs = self.means[src], self.covs[src]
        else:
            n = len(ids)
            self.x, self.p = np.zeros((n, 6, 1)), np.zeros((n, 6, 6))
            self.alpha, self.issued = np.ones((n, a)), np.zeros(n, np.int64)
            self.means, self.covs = np.zeros((n, a, a, 2)), np.zeros((n, a, a, 2, 2))
        new = ~kept
        self.alpha[new], self.issued[new] = 1.0, 0
        self.means[new], self.covs[new] = 0.0, np.eye(2)
        self.ids = list(ids)
        if kept.any():
            x, p = batch_predict(self.x[kept], self.p[kept], m.F, m.Q)
            if self.cfg.adaptive:
                self._calibrate(kept, positions[kept])
            self.x[kept], self.p[kept] = batch_update(x, p, z[kept], m.H, m.R)
        self.x[new, :4], self.x[new, 4:] = z[new], 0.0
        self.p[new] = m.P
        if self.cfg.adaptive and self.ids:
            powers, noise = propagators(float(self.cfg.dt), self.cfg.process_noise, a)
            g = powers[1:, :2]
            covs = g[None] @ self.p[:, None] @ g.transpose(0, 2, 1)[None] + noise[None, 1:, :2, :2]
            self.head = (self.head + 1) % a
            self.means[:, self.head] = np.einsum("kij,hj->hki", g, self.x[:, :, 0])
            self.covs[:, self.head] = covs + self.measured
            self.issued = np.minimum(self.issued + 1, a)

    def _calibrate(self, rows, measured) -> None:
        a, cfg = self.cfg.calibration_steps, self.cfg
        j = np.arange(a)
        ring = (self.head - j) % a
        means, s = self.means[rows][:, ring, j], self.covs[rows][:, ring, j]
        d = measured[:, None, :] - means
        a_, b, c = s[..., 0, 0], s[..., 0, 1], s[..., 1, 1]
        d0, d1 = d[..., 0], d[..., 1]
        e2 = (c * d0**2 - 2.0 * b * d0 * d1 + a_ * d1**2) / (a_ * c - b * b)
        alpha, issued = self.alpha[rows], self.issued[rows]
        w = self.weight
        moved = np.clip((1.0 - w) * alpha + w * 0.5 * e2, cfg.alpha_min, cfg.alpha_max)
        self.alpha[rows] = np.where(j[None, :] < issued[:, None], moved, alpha)

    def forecast(self, n: int, step: float):
        powers, noise = propagators(float(step), self.cfg.process_noise, n)
        x = np.ascontiguousarray(self.x[:, :, 0])
        states = np.einsum("kij,hj->hki", powers[:, :4], x)
        g = powers[:, :2]
        cov = g[None] @ self.p[:, None] @ g.transpose(0, 2, 1)[None] + noise[None, :, :2, :2]
        sigma = largest_std(cov)
        c = self.cfg
        weights = horizon_weights(float(step), n, float(c.dt), c.calibration_steps)
        alpha = self.alpha @ weights.T
        inflation = np.minimum(c.inflation_k * np.sqrt(alpha) * sigma, c.max_inflation)
        return states, cov, sigma, self.radii[:, None] + inflation


CONFIGS = [
    TrackerConfig(dt=0.1, inflation_k=1.0, adaptive=True),
    TrackerConfig(dt=0.25, inflation_k=1.0, adaptive=True, position_noise=0.15),
    TrackerConfig(dt=0.1, process_noise=100.0, position_noise=0.01, velocity_noise=0.01,
                  adaptive=True),  # P's period is 13 updates
    TrackerConfig(dt=0.5, adaptive=True, calibration_steps=4),  # period 12
    TrackerConfig(dt=0.1),  # not adaptive
]  # fmt: skip


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    config=st.sampled_from(CONFIGS),
    seed=st.integers(0, 2**32 - 1),
    churn=st.sampled_from([0.0, 0.01, 0.1]),
)
def test_tracker_equals_the_plain_batched_filter_bit_for_bit(config, seed, churn):
    rng = np.random.default_rng(seed)
    tracker, plain = ObstacleTracker(config), PlainTracker(config)
    live, next_id = list(range(6)), 6
    pos, vel = rng.uniform(-5, 5, (50, 2)), rng.uniform(-1, 1, (50, 2))
    for step in range(320):
        # tracks end and start at random; the others are measured with noise
        live = [i for i in live if rng.random() >= churn]
        while len(live) < 6 and rng.random() < 0.5:
            live.append(next_id % 50)
            next_id += 1
        live = list(dict.fromkeys(live))
        if rng.random() < 0.05:
            rng.shuffle(live)
        ids = np.array(live, dtype=np.int64)
        vel[ids] += rng.normal(0, 0.05, (len(ids), 2))
        pos[ids] += config.dt * vel[ids]
        positions = pos[ids] + rng.normal(0, 0.05, (len(ids), 2))
        velocities = vel[ids] + rng.normal(0, 0.1, (len(ids), 2))
        radii = np.full(len(ids), 0.3)
        tracker.update(ids, np.ones(len(ids)), positions, velocities, radii)
        plain.update(live, positions, velocities, radii)
        if step % 7 and step < 300:
            continue
        for h, ident in enumerate(live):
            x, p = tracker.state(ident)
            assert _same(x, plain.x[h, :, 0]) and _same(p, plain.p[h])
        if config.adaptive:
            assert _same(tracker.calibration, plain.alpha)
        for n, dt in ((10, None), (6, 0.3)):
            fc = tracker.forecast(n, dt=dt)
            states, cov, sigma, inflated = plain.forecast(n, config.dt if dt is None else dt)
            assert _same(fc.positions, states[..., :2])
            assert _same(fc.velocities, states[..., 2:4])
            assert _same(fc.position_cov, cov) and _same(fc.sigma, sigma)
            if config.adaptive:
                assert _same(fc.inflated_radii, inflated)


@pytest.mark.parametrize("config", CONFIGS[:4])
def test_the_schedule_folds_into_the_period_of_p(config):
    model = make_ca_filter(config.dt, config.process_noise, config.position_noise,
                           config.velocity_noise, config.initial_accel_std)  # fmt: skip
    measured = config.position_noise**2 * np.eye(2)
    schedule = CovarianceSchedule(model, config.dt, config.process_noise,
                                  config.calibration_steps, measured)  # fmt: skip
    ages, p = np.zeros(1, np.int64), model.P[None].copy()
    for _ in range(3000):
        prior = batch_predict(np.zeros((1, 6, 1)), p, model.F, model.Q)[1]
        p = batch_update(np.zeros((1, 6, 1)), prior, np.zeros((1, 4, 1)), model.H, model.R)[1]
        ages = schedule.advance(ages)
        assert _same(schedule.post(ages)[0], p[0])
    assert schedule._limit is not None and schedule._post.n == schedule._limit
    assert schedule._post.n < 3000


def test_a_tracks_covariance_is_a_copy():
    tracker = ObstacleTracker(CONFIGS[0])
    for _ in range(3):
        tracker.update([4], [1], [[0.0, 1.0]], [[0.5, 0.0]], [0.3])
    _, p = tracker.state(4)
    kept = p.copy()
    p[:] = 7.0  # the caller's copy, not the schedule's table
    assert np.array_equal(tracker.state(4)[1], kept)
    tracker.filters[4].P[:] = 9.0
    assert np.array_equal(tracker.state(4)[1], kept)
