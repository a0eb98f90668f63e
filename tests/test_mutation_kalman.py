"""The constant-acceleration Kalman model (``vo_gym/kalman.py``) where the mutation run
(``tests/studies/mutation.py``) needs exact numbers: the model matrices written out by
hand, the validation of each argument at both ends of its range, the cached propagators
against filterpy's own ``predict()``, and the batched predict/update against filterpy's
own ``predict()``/``update(z)`` bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from vo_gym.kalman import (
    DIM_X,
    DIM_Z,
    batch_predict,
    batch_update,
    ca_process_noise,
    ca_transition,
    make_ca_filter,
    propagators,
)

DT = 0.25  # a power of two: the hand-written products below are exact


def _white_jerk(dt: float, q: float) -> np.ndarray:
    """Q of continuous white jerk, written out per axis for state (x, y, vx, vy, ax, ay):
    q * [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]."""
    block = q * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    out = np.zeros((6, 6))
    for axis in range(2):
        for i in range(3):
            for j in range(3):
                out[2 * i + axis, 2 * j + axis] = block[i, j]
    return out


def test_transition_is_written_out_exactly():
    t, h = DT, 0.5 * DT * DT
    expected = np.array(
        [
            [1, 0, t, 0, h, 0],
            [0, 1, 0, t, 0, h],
            [0, 0, 1, 0, t, 0],
            [0, 0, 0, 1, 0, t],
            [0, 0, 0, 0, 1, 0],
            [0, 0, 0, 0, 0, 1],
        ],
        dtype=float,
    )
    assert np.array_equal(ca_transition(DT), expected)


@pytest.mark.parametrize(("dt", "q"), [(0.25, 0.7), (0.1, 2.0), (1.5, 0.3)])
def test_process_noise_is_white_jerk_per_axis(dt, q):
    np.testing.assert_allclose(ca_process_noise(dt, q), _white_jerk(dt, q), rtol=1e-13, atol=0)


def test_filter_matrices_and_the_default_acceleration_prior():
    kf = make_ca_filter(DT, 0.7, 0.05, 0.1)
    assert (kf.dim_x, kf.dim_z) == (DIM_X, DIM_Z) == (6, 4)
    assert np.array_equal(kf.F, ca_transition(DT))
    assert np.array_equal(kf.Q, ca_process_noise(DT, 0.7))
    assert np.array_equal(kf.H, np.hstack([np.eye(4), np.zeros((4, 2))]))
    assert np.array_equal(kf.R, np.diag([0.05**2, 0.05**2, 0.1**2, 0.1**2]))
    # the default prior std of acceleration is 1 m/s^2
    assert np.array_equal(kf.P, np.diag([0.05**2, 0.05**2, 0.1**2, 0.1**2, 1.0, 1.0]))
    assert np.array_equal(kf.x, np.zeros((6, 1)))
    p3 = make_ca_filter(DT, 0.7, 0.05, 0.1, initial_accel_std=3.0).P
    assert np.array_equal(np.diag(p3), [0.05**2, 0.05**2, 0.1**2, 0.1**2, 9.0, 9.0])


def test_each_filter_owns_its_measurement_matrix():
    first, second = make_ca_filter(DT, 1.0, 0.1, 0.1), make_ca_filter(DT, 1.0, 0.1, 0.1)
    first.H[0, 0] = 5.0
    assert second.H[0, 0] == 1.0
    assert make_ca_filter(DT, 1.0, 0.1, 0.1).H[0, 0] == 1.0


_OK = {"dt": DT, "process_noise": 0.7, "position_noise": 0.05, "velocity_noise": 0.1}
_FIELDS = ("dt", "process_noise", "position_noise", "velocity_noise", "initial_accel_std")


@pytest.mark.parametrize("field", _FIELDS)
@pytest.mark.parametrize("value", [0.0, -0.5, math.inf, math.nan])
def test_each_argument_must_be_positive_and_finite(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be in \(0, inf\), got "):
        make_ca_filter(**{**_OK, field: value})


@pytest.mark.parametrize("field", _FIELDS)
@pytest.mark.parametrize("value", [1e-300, 0.5, 1e6])
def test_small_and_large_positive_arguments_are_accepted(field, value):
    kf = make_ca_filter(**{**_OK, field: value})
    assert isinstance(kf, KalmanFilter)


def test_dt_may_be_any_real_number_type():
    kf = make_ca_filter(np.float32(0.25), 0.7, 0.05, 0.1)
    assert np.array_equal(kf.F, ca_transition(0.25))


@pytest.mark.parametrize("n_steps", [0, 1, 7])
def test_propagators_equal_repeated_filterpy_predicts(n_steps):
    dt, q = 0.2, 0.9
    powers, noise = propagators(dt, q, n_steps)
    assert powers.shape == noise.shape == (n_steps + 1, 6, 6)
    assert not powers.flags.writeable and not noise.flags.writeable
    assert np.array_equal(powers[0], np.eye(6)) and np.array_equal(noise[0], np.zeros((6, 6)))
    kf = make_ca_filter(dt, q, 0.1, 0.1)
    kf.P = np.zeros((6, 6))  # from P = 0, k predicts accumulate exactly the noise
    f = ca_transition(dt)
    for k in range(1, n_steps + 1):
        kf.predict()
        np.testing.assert_allclose(noise[k], kf.P, rtol=1e-14, atol=0)
        np.testing.assert_allclose(powers[k], np.linalg.matrix_power(f, k), rtol=1e-14, atol=0)


def _random_filters(rng: np.random.Generator, m: int) -> list[KalmanFilter]:
    """m filterpy filters with random non-diagonal states, covariances and noises."""
    out = []
    for _ in range(m):
        kf = make_ca_filter(0.1, 1.3, 0.2, 0.4, initial_accel_std=0.8)
        kf.x = rng.normal(size=(6, 1))
        a = rng.normal(size=(6, 6))
        kf.P = a @ a.T + 0.1 * np.eye(6)
        out.append(kf)
    return out


@pytest.mark.parametrize("m", [1, 3])
def test_batch_predict_is_filterpy_predict_bit_for_bit(m):
    rng = np.random.default_rng(4)
    filters = _random_filters(rng, m)
    x = np.stack([kf.x for kf in filters])
    p = np.stack([kf.P for kf in filters])
    kf0 = filters[0]
    xs, ps = batch_predict(x, p, kf0.F, kf0.Q)
    for i, kf in enumerate(filters):
        kf.predict()
        assert np.array_equal(xs[i], kf.x) and np.array_equal(ps[i], kf.P)


@pytest.mark.parametrize("m", [1, 3])
def test_batch_update_is_filterpy_update_bit_for_bit(m):
    rng = np.random.default_rng(5)
    filters = _random_filters(rng, m)
    r = np.array([[0.04, 0.01, 0.0, 0.002], [0.01, 0.05, 0.003, 0.0]])
    r = np.vstack([r, [[0.0, 0.003, 0.16, 0.02], [0.002, 0.0, 0.02, 0.2]]])
    for kf in filters:
        kf.R = r.copy()
    x = np.stack([kf.x for kf in filters])
    p = np.stack([kf.P for kf in filters])
    z = rng.normal(size=(m, 4, 1))
    xs, ps = batch_update(x, p, z, filters[0].H, r)
    for i, kf in enumerate(filters):
        kf.update(z[i])
        assert np.array_equal(xs[i], kf.x) and np.array_equal(ps[i], kf.P)
    # the update pulls the measured components toward z: the innovation shrinks
    h = filters[0].H
    assert np.all(np.abs(z - h @ xs) < np.abs(z - h @ x))
