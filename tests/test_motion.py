"""Obstacle motion models against brute-force checks: finite differences, fine integration,
per-sample interpolation, waypoint timetables and speed bounds."""

from __future__ import annotations

import itertools
import math

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from envs.motion import (
    AnalyticMotion,
    ConstantAcceleration,
    ConstantVelocity,
    Irregular,
    MotionModel,
    ObstacleGroup,
    Replay,
    SCurve,
    WaypointPatrol,
    compose,
)

H = 1e-6  # finite-difference half step [s]
SPEED_EPS = 1e-9  # relative slack on speed bounds [-]


# ---------------------------------------------------------------------------
# strategies: (model, extra finite-difference tolerance [m/s])
# ---------------------------------------------------------------------------


def _vectors(n: int, lo: float, hi: float) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, (n, 2), elements=st.floats(lo, hi))


def _scalars(n: int, lo: float, hi: float) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, (n,), elements=st.floats(lo, hi))


n_obstacles = st.integers(1, 4)


@st.composite
def constant_velocity(draw: st.DrawFn) -> tuple[ConstantVelocity, float]:
    n = draw(n_obstacles)
    return ConstantVelocity(draw(_vectors(n, -50, 50)), draw(_vectors(n, -5, 5))), 0.0


@st.composite
def constant_acceleration(draw: st.DrawFn) -> tuple[ConstantAcceleration, float]:
    n = draw(n_obstacles)
    v0 = draw(_vectors(n, -3, 3))
    acc = draw(_vectors(n, -2, 2))
    limit = None
    if draw(st.booleans()):
        limit = np.hypot(v0[:, 0], v0[:, 1]) + draw(_scalars(n, 0.05, 4.0))
    model = ConstantAcceleration(draw(_vectors(n, -50, 50)), v0, acc, max_speed=limit)
    # the acceleration jumps at saturation: central differences err by up to H |a|
    return model, H * float(np.abs(acc).max()) * 2.0


@st.composite
def s_curve(draw: st.DrawFn) -> tuple[SCurve, float]:
    n = draw(n_obstacles)
    if draw(st.booleans()):
        heading = draw(_scalars(n, -math.pi, math.pi))
    else:
        heading = draw(_vectors(n, -1, 1))
        assume(np.all(np.hypot(heading[:, 0], heading[:, 1]) > 1e-3))
    model = SCurve(
        draw(_vectors(n, -50, 50)),
        heading,
        speed=draw(_scalars(n, 0, 3)),
        amplitude=draw(_scalars(n, 0, 3)),
        period=draw(_scalars(n, 0.5, 20)),
        phase=draw(_scalars(n, -math.pi, math.pi)),
    )
    return model, 0.0


@st.composite
def routes(draw: st.DrawFn, n: int) -> list[np.ndarray]:
    point = st.tuples(st.integers(-10, 10), st.integers(-10, 10))
    return [
        np.array(draw(st.lists(point, min_size=2, max_size=5, unique=True)), float)
        for _ in range(n)
    ]


@st.composite
def waypoint_patrol(draw: st.DrawFn) -> tuple[WaypointPatrol, float]:
    n = draw(n_obstacles)
    model = WaypointPatrol(
        draw(routes(n)),
        speed=draw(_scalars(n, 0.2, 3)),
        loop=draw(st.booleans()),
        start_distance=draw(_scalars(n, 0, 30)),
    )
    return model, 0.0


@st.composite
def smooth_replay(draw: st.DrawFn) -> tuple[Replay, float]:
    """Circles sampled at non-uniform times; velocities derived (or given exactly)."""
    n = draw(n_obstacles)
    radius = draw(_scalars(n, 0.5, 5))
    omega = draw(_scalars(n, -1.5, 1.5))
    gaps = draw(hnp.arrays(np.float64, (draw(st.integers(3, 60)),), elements=st.floats(0.02, 0.2)))
    time = np.concatenate(([draw(st.floats(0, 1))], gaps)).cumsum()
    ang = omega[None, :] * time[:, None]
    pos = radius[None, :, None] * np.stack((np.cos(ang), np.sin(ang)), axis=-1)
    vel = (radius * omega)[None, :, None] * np.stack((-np.sin(ang), np.cos(ang)), axis=-1)
    model = Replay(time, pos, vel if draw(st.booleans()) else None)
    # interpolated sample velocities vs the slope of the linear interpolant of positions:
    # within (Δ/2)|p''| + O(Δ²)
    accel = float(np.max(radius * omega**2))
    jerk = float(np.max(radius * np.abs(omega) ** 3))
    return model, gaps.max() * accel + 2.0 * gaps.max() ** 2 * (jerk + accel)


analytic_models = st.one_of(
    constant_velocity(), constant_acceleration(), s_curve(), waypoint_patrol(), smooth_replay()
)


@st.composite
def raw_replay(draw: st.DrawFn) -> dict[str, np.ndarray]:
    """Arbitrary recordings (no smoothness): for interpolation and speed bounds."""
    n = draw(n_obstacles)
    n_t = draw(st.integers(2, 12))
    gaps = draw(hnp.arrays(np.float64, (n_t - 1,), elements=st.floats(0.01, 2)))
    time = np.concatenate(([draw(st.floats(0, 2))], gaps)).cumsum()
    data = {
        "time": time,
        "positions": draw(hnp.arrays(np.float64, (n_t, n, 2), elements=st.floats(-20, 20))),
    }
    if draw(st.booleans()):
        data["velocities"] = draw(hnp.arrays(np.float64, (n_t, n, 2), elements=st.floats(-5, 5)))
    return data


def _speeds(v: np.ndarray) -> np.ndarray:
    return np.hypot(v[..., 0], v[..., 1])


# ---------------------------------------------------------------------------
# every analytic model
# ---------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(analytic_models, st.floats(H, 200.0))
def test_velocity_is_central_difference_of_position(case, t):
    model, extra_tol = case
    p_plus, _ = model.state_at(t + H)
    p_minus, _ = model.state_at(t - H)
    p_here, v = model.state_at(t)
    fd = (p_plus - p_minus) / (2 * H)
    # a corner (waypoint, end of a replay) inside [t - H, t + H]: no derivative to compare
    fwd, bwd = (p_plus - p_here) / H, (p_here - p_minus) / H
    assume(np.allclose(fwd, bwd, atol=1e-3 + 2 * extra_tol))
    tol = 1e-5 * (1.0 + model.max_speed) + 1e-9 * float(np.abs(p_here).max()) / H + extra_tol
    np.testing.assert_allclose(v, fd, rtol=0, atol=tol)


@settings(max_examples=80, deadline=None)
@given(
    st.one_of(analytic_models, raw_replay().map(lambda d: (Replay.from_dict(d), 0.0))),
    st.floats(1e-3, 0.5),
    st.integers(1, 400),
)
def test_stepping_has_no_drift_and_reset_returns_to_start(case, dt, k):
    model, _ = case
    p0, v0 = model.state_at(0.0)
    np.testing.assert_array_equal(model.positions, p0)
    for _ in range(k):
        model.step(dt)
    assert model.t == k * dt
    p, v = model.state_at(k * dt)
    np.testing.assert_array_equal(model.positions, p)
    np.testing.assert_array_equal(model.velocities, v)
    model.reset()
    assert model.t == 0.0
    np.testing.assert_array_equal(model.positions, p0)
    np.testing.assert_array_equal(model.velocities, v0)


@settings(max_examples=80, deadline=None)
@given(
    st.one_of(analytic_models, raw_replay().map(lambda d: (Replay.from_dict(d), 0.0))),
    st.lists(st.floats(0, 500), min_size=1, max_size=30),
)
def test_speed_never_exceeds_max_speed(case, times):
    model, _ = case
    if isinstance(model, ConstantAcceleration) and model.saturation_time.max() == math.inf:
        times = [min(t, model.horizon) for t in times]  # the bound holds up to the horizon
    bound = model.max_speed * (1 + SPEED_EPS) + 1e-12
    times = sorted([0.0, *times])
    for t in times:
        assert _speeds(model.state_at(t)[1]).max() <= bound
    # the path itself is no faster (what keeps substepping free of tunnelling)
    for t1, t2 in itertools.pairwise(times):
        step = _speeds(model.state_at(t2)[0] - model.state_at(t1)[0]).max()
        assert step <= bound * (t2 - t1) + 1e-9 * (1 + t2 * bound)


def test_state_is_read_only_and_old_arrays_survive_a_step():
    model = SCurve([[0.0, 0.0]], [0.3], 1.0, 0.5, 2.0)
    p, v = model.positions, model.velocities
    before = p.copy()
    with pytest.raises(ValueError, match="read-only"):
        p[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        v[0, 0] = 1.0
    model.step(0.1)
    np.testing.assert_array_equal(p, before)
    assert not np.array_equal(model.positions, before)


# ---------------------------------------------------------------------------
# constant velocity / acceleration
# ---------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(constant_velocity(), st.floats(0, 100))
def test_constant_velocity_is_a_straight_line(case, t):
    model, _ = case
    start, vel = model.state_at(0.0)
    p, v = model.state_at(t)
    np.testing.assert_allclose(p, start + vel * t, rtol=0, atol=1e-12 * (1 + t))
    np.testing.assert_array_equal(v, vel)
    assert model.max_speed == pytest.approx(_speeds(vel).max())


def _integrate_saturating(p0, v0, a, limit, t_end, dt):
    """Brute force: explicit small steps; once over the limit, the speed is projected onto it
    and the acceleration switched off (the direction reached is kept)."""
    p, v, a = p0.copy(), v0.copy(), a.copy()
    for _ in range(round(t_end / dt)):
        v_new = v + a * dt
        if limit is not None:
            speed = np.hypot(v_new[:, 0], v_new[:, 1])
            over = speed > limit
            v_new[over] *= (limit[over] / speed[over])[:, None]
            a[over] = 0.0
        p = p + 0.5 * (v + v_new) * dt
        v = v_new
    return p, v


@settings(max_examples=30, deadline=None)
@given(
    _vectors(3, -2, 2),
    _vectors(3, -2, 2).filter(lambda a: np.all(np.hypot(a[:, 0], a[:, 1]) > 0.1)),
    _scalars(3, 0.1, 3.0),
    st.booleans(),
    st.floats(0, 5),
)
def test_constant_acceleration_matches_fine_integration(v0, acc, room, saturate, t_end):
    limit = np.hypot(v0[:, 0], v0[:, 1]) + room if saturate else None
    start = np.array([[1.0, -2.0], [0.0, 0.0], [5.0, 3.0]])
    model = ConstantAcceleration(start, v0, acc, max_speed=limit)
    step = 2e-3
    t_end = round(t_end / step) * step
    p_ref, v_ref = _integrate_saturating(start, v0, acc, limit, t_end, step)
    p, v = model.state_at(t_end)
    # the brute force finds the saturation only to within one step
    tol_v = step * float(np.abs(acc).max()) * 3
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=tol_v)
    np.testing.assert_allclose(p, p_ref, rtol=0, atol=tol_v * t_end + 1e-6)
    if saturate:
        ts = model.saturation_time
        assert np.all(ts < math.inf)
        for i in range(3):
            assert _speeds(model.state_at(ts[i])[1])[i] == pytest.approx(limit[i], rel=1e-9)
            if ts[i] > 1e-3:
                assert _speeds(model.state_at(0.5 * ts[i])[1])[i] < limit[i]
            assert _speeds(model.state_at(ts[i] + 10.0)[1])[i] == pytest.approx(limit[i], 1e-9)


def test_constant_acceleration_saturation_edge_cases():
    # starting at the limit, accelerating at right angles: saturated at once
    model = ConstantAcceleration([[0, 0]], [[1.0, 0]], [[0, 1.0]], max_speed=1.0)
    assert model.saturation_time[0] == 0.0
    np.testing.assert_allclose(model.state_at(3.0)[0], [[3.0, 0.0]])
    # starting at the limit, braking: slows, turns around, back to the limit at t = 2
    model = ConstantAcceleration([[0, 0]], [[1.0, 0]], [[-1.0, 0]], max_speed=1.0)
    assert model.saturation_time[0] == pytest.approx(2.0)
    np.testing.assert_allclose(model.state_at(4.0), ([[-2.0, 0.0]], [[-1.0, 0.0]]), atol=1e-12)
    # no acceleration: never saturates, max speed is the constant speed
    model = ConstantAcceleration([[0, 0]], [[0.3, 0.4]], [[0.0, 0.0]], max_speed=2.0)
    assert model.saturation_time[0] == math.inf
    assert model.max_speed == pytest.approx(0.5)
    # no limit: max speed is the speed at the horizon
    model = ConstantAcceleration([[0, 0]], [[1.0, 0]], [[0.5, 0]], horizon=10.0)
    assert model.max_speed == pytest.approx(6.0)


# ---------------------------------------------------------------------------
# S-curve
# ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    _vectors(3, -50, 50),
    _scalars(3, -math.pi, math.pi),
    _scalars(3, 0, 3),
    _scalars(3, 0, 3),
    _scalars(3, 0.5, 20),
    _scalars(3, -math.pi, math.pi),
    st.floats(0, 300),
)
def test_s_curve_along_track_is_speed_times_t_and_sway_is_bounded(
    start, heading, speed, amplitude, period, phase, t
):
    model = SCurve(start, heading, speed, amplitude, period, phase)
    np.testing.assert_allclose(model.positions, start, rtol=0, atol=1e-12)
    u = np.column_stack((np.cos(heading), np.sin(heading)))
    np.testing.assert_allclose(model.direction, u)
    normal = np.column_stack((-u[:, 1], u[:, 0]))
    d = model.state_at(t)[0] - start
    along = np.einsum("ij,ij->i", d, u)
    lateral = np.einsum("ij,ij->i", d, normal)
    scale = 1e-12 * (1 + np.abs(start).max() + model.speed.max() * t)
    np.testing.assert_allclose(along, model.speed * t, rtol=1e-9, atol=scale * 100)
    assert np.all(np.abs(lateral) <= 2 * model.amplitude + 100 * scale)
    assert model.max_speed == pytest.approx(
        np.hypot(model.speed, 2 * np.pi * model.amplitude / model.period).max()
    )


def test_s_curve_heading_angles_and_vectors_agree():
    a = SCurve([[0, 0], [1, 1]], [0.0, math.pi / 2], 1.0, 0.7, 3.0, [0.2, 1.0])
    b = SCurve([[0, 0], [1, 1]], [[2.0, 0.0], [0.0, 0.5]], 1.0, 0.7, 3.0, [0.2, 1.0])
    for t in (0.0, 0.4, 2.9):
        np.testing.assert_allclose(a.state_at(t), b.state_at(t), atol=1e-12)


# ---------------------------------------------------------------------------
# waypoint patrol
# ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(routes(1), st.floats(0.2, 3), st.booleans(), st.integers(0, 2))
def test_patrol_passes_every_waypoint_on_time(route, speed, loop, lap):
    pts = route[0]
    model = WaypointPatrol(route, speed, loop=loop)
    # the timetable, computed independently: cumulative distance / speed
    walk = np.vstack((pts, pts[:1])) if loop else np.vstack((pts, pts[-2::-1]))
    cum = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(walk, axis=0), axis=1))))
    period = cum[-1] / speed
    assert model.period[0] == pytest.approx(period)
    for j, (point, s) in enumerate(zip(walk, cum, strict=True)):
        t = s / speed + lap * period
        np.testing.assert_allclose(model.state_at(t)[0][0], point, atol=1e-9 * (1 + t))
        if j + 1 < len(walk):
            # the next leg, traversed at the patrol speed
            heading = (walk[j + 1] - point) / np.linalg.norm(walk[j + 1] - point)
            t_mid = 0.5 * (s + cum[j + 1]) / speed + lap * period
            np.testing.assert_allclose(model.state_at(t_mid)[1][0], speed * heading, atol=1e-9)


def test_patrol_start_distance_shifts_the_timetable():
    square = [np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])]
    a = WaypointPatrol(square, 0.5)
    b = WaypointPatrol(square, 0.5, start_distance=3.0)  # 6 s ahead of a
    for t in (0.0, 1.3, 7.9, 20.0):
        np.testing.assert_allclose(b.state_at(t)[0], a.state_at(t + 6.0)[0], atol=1e-12)
    np.testing.assert_allclose(b.positions, [[2.0, 1.0]])
    # a closed route given with its first point repeated is the same route
    c = WaypointPatrol([np.vstack((square[0], square[0][:1]))], 0.5)
    assert c.route_length[0] == pytest.approx(8.0)
    np.testing.assert_allclose(c.state_at(5.0)[0], a.state_at(5.0)[0])


def test_patrol_stepping_through_many_segment_changes():
    rng = np.random.default_rng(3)
    model = WaypointPatrol([rng.uniform(-5, 5, (6, 2)) for _ in range(5)], 2.0, loop=False)
    for k in range(1, 3001):
        model.step(0.01)
        if k % 97 == 0:
            p, v = model.state_at(k * 0.01)
            np.testing.assert_array_equal(model.positions, p)
            np.testing.assert_array_equal(model.velocities, v)


# ---------------------------------------------------------------------------
# replay
# ---------------------------------------------------------------------------


def _brute_interp(time, values, t, outside_zero):
    """Per-sample linear interpolation by a linear scan over the samples."""
    if t < time[0]:
        return np.zeros_like(values[0]) if outside_zero else values[0]
    if t >= time[-1]:
        return np.zeros_like(values[-1]) if outside_zero else values[-1]
    for j in range(len(time) - 1):
        if time[j] <= t < time[j + 1]:
            w = (t - time[j]) / (time[j + 1] - time[j])
            return (1 - w) * values[j] + w * values[j + 1]
    raise AssertionError("unreachable")


@settings(max_examples=80, deadline=None)
@given(raw_replay(), st.lists(st.floats(0, 30), min_size=1, max_size=20))
def test_replay_matches_brute_force_interpolation(data, times):
    model = Replay.from_dict(data)
    vel = data.get("velocities")
    if vel is None:
        vel = np.gradient(
            data["positions"], data["time"], axis=0, edge_order=2 if len(data["time"]) > 2 else 1
        )
    for t in [*times, *data["time"].tolist()]:
        p, v = model.state_at(t)
        np.testing.assert_allclose(
            p, _brute_interp(data["time"], data["positions"], t, False), atol=1e-9
        )
        np.testing.assert_allclose(v, _brute_interp(data["time"], vel, t, True), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    hnp.arrays(np.float64, st.integers(3, 30), elements=st.floats(0.01, 1.0)),
    _vectors(2, -3, 3),
    _vectors(2, -2, 2),
    st.floats(0, 1, exclude_max=True),
)
def test_replay_derived_velocities_are_exact_on_a_quadratic(gaps, v0, acc, frac):
    time = np.concatenate(([0.0], gaps)).cumsum()
    t = time[:, None, None]
    pos = np.array([[1.0, 2.0], [-3.0, 0.5]]) + v0 * t + 0.5 * acc * t**2
    model = Replay(time, pos)
    scale = 1e-9 * (1 + np.abs(pos).max() / gaps.min())
    for tt in [*time[:-1].tolist(), frac * time[-1]]:
        np.testing.assert_allclose(model.state_at(tt)[1], v0 + acc * tt, atol=scale)


def test_replay_holds_outside_the_recording():
    time = np.array([1.0, 2.0, 4.0])
    pos = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[1.0, 2.0]]])
    model = Replay(time, pos)
    np.testing.assert_array_equal(model.positions, [[0.0, 0.0]])
    np.testing.assert_array_equal(model.velocities, [[0.0, 0.0]])
    assert np.any(model.state_at(1.0)[1] != 0)  # right-continuous: moving from time[0]
    np.testing.assert_array_equal(model.state_at(4.0), ([[1.0, 2.0]], [[0.0, 0.0]]))
    np.testing.assert_array_equal(model.state_at(100.0), ([[1.0, 2.0]], [[0.0, 0.0]]))
    assert model.duration == 4.0
    # the bound covers the speed of the interpolated path too, not only the samples
    still = Replay(time, pos, np.zeros_like(pos))
    assert still.max_speed == pytest.approx(1.0)
    assert np.all(still.state_at(1.5)[1] == 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"time": np.arange(50.0), "positions": np.zeros((50, 2))},
            r"positions must have shape \(T, n, 2\) = \(50, n, 2\).*got \(50, 2\)",
        ),
        (
            {"time": np.arange(50.0), "positions": np.zeros((49, 3, 2))},
            r"positions must have shape \(T, n, 2\) = \(50, n, 2\).*got \(49, 3, 2\)",
        ),
        (
            {
                "time": np.arange(50.0),
                "positions": np.zeros((50, 3, 2)),
                "velocities": np.zeros((50, 2, 2)),
            },
            r"velocities must have shape \(T, n, 2\) = \(50, 3, 2\), got \(50, 2, 2\)",
        ),
        (
            {"time": [0.0, 1.0, 1.0], "positions": np.zeros((3, 1, 2))},
            r"time must be strictly increasing; time\[2\] = 1\.0",
        ),
        ({"time": [0.0, np.nan], "positions": np.zeros((2, 1, 2))}, "time must be finite"),
        ({"time": [0.0], "positions": np.zeros((1, 1, 2))}, "time must hold at least 2"),
        ({"time": np.zeros((2, 2)), "positions": np.zeros((2, 1, 2))}, r"time must have shape"),
        (
            {"time": [0.0, 1.0], "positions": np.full((2, 1, 2), np.inf)},
            "positions must be finite",
        ),
    ],
)
def test_replay_validation_messages(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Replay(**kwargs)


def test_replay_npz_round_trip(tmp_path):
    rng = np.random.default_rng(7)
    time = np.cumsum(rng.uniform(0.05, 0.2, 40))
    pos = rng.normal(size=(40, 3, 2))
    for vel in (None, rng.normal(size=(40, 3, 2))):
        original = Replay(time, pos, vel)
        path = tmp_path / "recording.bin"  # any name: no suffix is added
        original.to_npz(path)
        loaded = Replay.from_npz(path)
        np.testing.assert_array_equal(loaded.time, time)
        assert sorted(loaded.to_dict()) == sorted(original.to_dict())
        for t in (0.0, 0.7, 3.3, 100.0):
            np.testing.assert_array_equal(loaded.state_at(t), original.state_at(t))
    # a file written by plain numpy, with extra keys, loads too
    np.savez(tmp_path / "plain.npz", time=time, positions=pos, radii=np.ones(3))
    assert Replay.from_npz(tmp_path / "plain.npz").n == 3


def test_replay_missing_file_and_missing_keys(tmp_path):
    missing = tmp_path / "nope.npz"
    with pytest.raises(FileNotFoundError, match=r"nope\.npz"):
        Replay.from_npz(missing)
    with pytest.raises(ValueError, match=r"missing keys \['positions'\]"):
        Replay.from_dict({"time": [0.0, 1.0]})
    np.savez(tmp_path / "bad.npz", time=np.arange(3.0))
    with pytest.raises(ValueError, match="missing keys"):
        Replay.from_npz(tmp_path / "bad.npz")


# ---------------------------------------------------------------------------
# irregular
# ---------------------------------------------------------------------------


def _run(model: MotionModel, dt: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    pos = np.empty((steps + 1, model.n, 2))
    vel = np.empty((steps + 1, model.n, 2))
    pos[0], vel[0] = model.positions, model.velocities
    for k in range(1, steps + 1):
        model.step(dt)
        pos[k], vel[k] = model.positions, model.velocities
    return pos, vel


def _irregular(seed=0, bounds=None, **kw):
    params = {"accel_std": 1.0, "tau": 1.0, "max_speed": 1.5} | kw
    start = np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 2.0], [2.0, -1.0]])
    vel = np.array([[0.5, 0.0], [0.0, -0.5], [0.3, 0.3], [0.0, 0.0]])
    return Irregular(start, vel, bounds=bounds, seed=seed, **params)


def test_irregular_velocity_is_derivative_of_position():
    h = 1e-3
    model = _irregular(accel_std=3.0, tau=0.3, max_speed=1.0)  # the speed limit bites
    pos, vel = [], []
    acc_max = 0.0
    for _ in range(3000):
        pos.append(model.positions)
        vel.append(model.velocities)
        acc_max = max(acc_max, float(_speeds(model.accelerations).max()))
        model.step(h)
    pos, vel = np.array(pos), np.array(vel)
    assert _speeds(vel).max() > 0.999  # clipped at some point
    # the position is the integral of the velocity (trapezoid rule on the samples)
    integral = np.concatenate((pos[:1], pos[0] + np.cumsum(0.5 * h * (vel[1:] + vel[:-1]), 0)))
    np.testing.assert_allclose(pos, integral, rtol=0, atol=1e-9)
    fd = (pos[2:] - pos[:-2]) / (2 * h)
    # (v_{k+1} - 2 v_k + v_{k-1}) / 4 with |v_{k+1} - v_k| <= h |a|
    np.testing.assert_allclose(vel[1:-1], fd, rtol=0, atol=h * acc_max + 1e-9)


@settings(max_examples=5, deadline=None)
@given(
    st.floats(0.1, 5),
    st.floats(0.1, 5),
    st.floats(0.2, 3),
    st.floats(0.01, 0.2),
    st.booleans(),
    st.integers(0, 2**32),
)
def test_irregular_long_run_respects_speed_limit_and_bounds(std, tau, vmax, dt, bounded, seed):
    box = ((-3.0, -2.0), (4.0, 3.0)) if bounded else None
    start = np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 2.0]])
    model = Irregular(start, np.zeros((3, 2)), std, tau, vmax, bounds=box)
    model.reset(np.random.default_rng(seed))
    pos, vel = _run(model, dt, 10_000)
    assert _speeds(vel).max() <= vmax * (1 + 1e-12)
    assert _speeds(np.diff(pos, axis=0)).max() <= vmax * dt * (1 + 1e-9)
    assert model.max_speed == vmax
    if bounded:
        assert np.all(pos[..., 0] >= -3.0) and np.all(pos[..., 0] <= 4.0)
        assert np.all(pos[..., 1] >= -2.0) and np.all(pos[..., 1] <= 3.0)


def test_irregular_reflects_at_the_walls():
    lo, hi = np.array([-2.5, -1.5]), np.array([2.5, 2.5])
    model = _irregular(bounds=(lo, hi), accel_std=2.0, max_speed=3.0)
    model.reset(np.random.default_rng(11))
    pos, vel = _run(model, 0.05, 4000)
    assert np.all(pos >= lo) and np.all(pos <= hi)
    # it did reach every wall
    assert np.all(pos.min(axis=(0, 1)) < lo + 0.1) and np.all(pos.max(axis=(0, 1)) > hi - 0.1)
    # crossing a wall would need a position outside; a bounce shows as a sign flip
    flips = np.sign(vel[1:]) * np.sign(vel[:-1]) < 0
    assert flips.sum() > 10


def test_irregular_is_deterministic_given_the_generator():
    a, b = _irregular(), _irregular()
    a.reset(np.random.default_rng(123))
    b.reset(np.random.default_rng(123))
    pa, va = _run(a, 0.1, 200)
    pb, vb = _run(b, 0.1, 200)
    np.testing.assert_array_equal(pa, pb)
    np.testing.assert_array_equal(va, vb)
    b.reset(np.random.default_rng(124))
    pc, _ = _run(b, 0.1, 200)
    assert np.abs(pa - pc).max() > 0.1
    # reset(None) replays the constructor's seeded run, every time
    c = _irregular(seed=5)
    first, _ = _run(c, 0.1, 100)
    c.reset()
    again, _ = _run(c, 0.1, 100)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(again[0], [[0.0, 0.0], [1.0, 1.0], [-1.0, 2.0], [2.0, -1.0]])
    assert np.abs(_run(_irregular(seed=6), 0.1, 100)[0] - first).max() > 0.01


def test_irregular_does_not_touch_global_numpy_state():
    before = np.random.get_state()  # noqa: NPY002 (the legacy state is what is checked)
    model = _irregular()
    model.step(0.1)
    model.reset(np.random.default_rng(1))
    _run(model, 0.1, 50)
    after = np.random.get_state()  # noqa: NPY002
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))


def test_irregular_acceleration_is_a_stationary_ou_process():
    std, tau, dt = 1.5, 0.7, 0.3  # dt comparable to tau: an Euler step would be off
    n = 400
    model = Irregular(np.zeros((n, 2)), np.zeros((n, 2)), std, tau, 1e9)
    model.reset(np.random.default_rng(2024))
    acc = []
    for _ in range(200):
        model.step(dt)
        acc.append(model.accelerations)
    acc = np.array(acc)
    assert acc.std() == pytest.approx(std, rel=0.03)
    lag1 = np.mean(acc[1:] * acc[:-1]) / np.mean(acc**2)
    assert lag1 == pytest.approx(math.exp(-dt / tau), abs=0.02)


# ---------------------------------------------------------------------------
# groups
# ---------------------------------------------------------------------------


def _members(seed):
    rng = np.random.default_rng(seed)
    return [
        ConstantVelocity(rng.normal(size=(2, 2)), rng.normal(size=(2, 2))),
        SCurve(rng.normal(size=(3, 2)), rng.uniform(-3, 3, 3), 1.0, 0.5, 2.0),
        Irregular(rng.normal(size=(2, 2)), np.zeros((2, 2)), 1.0, 1.0, 2.0),
    ]


def test_group_stacks_its_members():
    group = compose(_members(0))
    alone = _members(0)
    group.reset(np.random.default_rng(9))
    rng = np.random.default_rng(9)
    for m in alone:
        m.reset(rng)
    assert group.n == 7
    assert [s.stop - s.start for s in group.slices] == [2, 3, 2]
    assert group.max_speed == max(m.max_speed for m in alone)
    for _ in range(50):
        group.step(0.05)
        for m in alone:
            m.step(0.05)
        np.testing.assert_array_equal(group.positions, np.concatenate([m.positions for m in alone]))
        np.testing.assert_array_equal(
            group.velocities, np.concatenate([m.velocities for m in alone])
        )
    assert group.t == pytest.approx(2.5)
    start = np.concatenate([m.state_at(0.0)[0] for m in alone[:2]])
    group.reset()
    assert group.t == 0.0
    np.testing.assert_array_equal(group.positions[:5], start)
    for sl, m in zip(group.slices, group.models, strict=True):
        np.testing.assert_array_equal(group.positions[sl], m.positions)


def test_group_edge_cases():
    empty = ObstacleGroup([])
    assert empty.n == 0 and empty.max_speed == 0.0 and empty.positions.shape == (0, 2)
    empty.step(0.1)
    nested = compose([compose(_members(1)), ConstantVelocity([[0, 0]], [[1, 0]])])
    nested.step(0.1)
    assert nested.positions.shape == (8, 2)
    assert isinstance(nested, MotionModel) and not isinstance(nested, AnalyticMotion)
    with pytest.raises(TypeError, match=r"models\[1\] must be a MotionModel"):
        ObstacleGroup([nested, 3])


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------

Z = np.zeros((2, 2))


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: ConstantVelocity(Z, np.zeros((3, 2))), r"velocity must have shape \(2, 2\)"),
        (lambda: ConstantVelocity(np.zeros((0, 2)), np.zeros((0, 2))), "at least one obstacle"),
        (lambda: ConstantVelocity([[np.nan, 0]], [[0, 0]]), "start must be finite"),
        (lambda: ConstantVelocity([0.0, 1.0], [0.0, 1.0]), r"start must have shape \(\*, 2\)"),
        (lambda: ConstantAcceleration(Z, Z, Z, max_speed=0.0), r"max_speed\[0\] must be in \(0"),
        (
            lambda: ConstantAcceleration(Z, [[3, 0], [0, 0]], Z, max_speed=2.0),
            r"velocity\[0\] has speed 3 m/s.*\[0, 2\]",
        ),
        (lambda: ConstantAcceleration(Z, Z, Z, horizon=-1), r"horizon must be in \(0, inf\)"),
        (lambda: SCurve(Z, [0, 0], 1, 1, [1, 0]), r"period\[1\] must be in \(0, inf\)"),
        (lambda: SCurve(Z, [0, 0], 1, -1, 1), r"amplitude\[0\] must be in \[0, inf\)"),
        (lambda: SCurve(Z, [0, 0], -1, 1, 1), r"speed\[0\] must be in \[0, inf\)"),
        (lambda: SCurve(Z, [0, 0, 0], 1, 1, 1), r"heading must have shape \(2,?\)"),
        (lambda: SCurve(Z, [[1, 0], [0, 0]], 1, 1, 1), r"heading\[1\] must be a non-zero"),
        (lambda: SCurve(Z, [0, 0], 1, 1, [1, 2, 3]), r"period must have shape \(2,?\)"),
        (lambda: WaypointPatrol([[[0, 0]]], 1.0), "at least 2 points"),
        (lambda: WaypointPatrol([[[0, 0], [1, 0], [1, 0]]], 1.0), "zero-length segment"),
        (lambda: WaypointPatrol([[[0, 0], [1, 0]]], 0.0), r"speed\[0\] must be in \(0, inf\)"),
        (lambda: WaypointPatrol(np.zeros((3, 2)), 1.0), "list of"),
        (lambda: WaypointPatrol([], 1.0), "at least one route"),
        (lambda: Irregular(Z, Z, 1, 0, 1), r"tau\[0\] must be in \(0, inf\)"),
        (lambda: Irregular(Z, Z, -1, 1, 1), r"accel_std\[0\] must be in \[0, inf\)"),
        (lambda: Irregular(Z, Z, 1, 1, 0), r"max_speed\[0\] must be in \(0, inf\)"),
        (lambda: Irregular(Z, [[0, 0], [2, 0]], 1, 1, 1), r"velocity\[1\] has speed 2"),
        (lambda: Irregular(Z, Z, 1, 1, 1, bounds=((1, -1), (-1, 1))), "xmin < xmax"),
        (lambda: Irregular(Z, Z, 1, 1, 1, bounds=((1, 1), (2, 2))), r"start\[0\].*inside"),
        (lambda: Irregular(Z, Z, 1, 1, 1, bounds=(0, 1)), r"bounds must have shape \(2, 2\)"),
        (lambda: Irregular(Z, Z, 1, 1, 1, seed=-1), "seed must be an integer"),
        (lambda: ConstantVelocity(Z, Z).step(0.0), r"dt must be in \(0, inf\)"),
        (lambda: ConstantVelocity(Z, Z).step(math.nan), r"dt must be in \(0, inf\)"),
        (lambda: _irregular().step(-0.1), r"dt must be in \(0, inf\)"),
        (lambda: ConstantVelocity(Z, Z).state_at(-1.0), r"t must be in \[0, inf\)"),
    ],
)
def test_bad_input_names_the_field_and_range(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_irregular_rejects_a_non_generator():
    with pytest.raises(TypeError, match=r"numpy\.random\.Generator"):
        _irregular().reset(42)
