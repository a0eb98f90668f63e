"""Classic VO's per-step helpers as written for speed in round 5 of issue #15, each against
its plain form (the code it replaced) bit for bit: the reachable velocities (the three
rows in plain floats, the grid limited in place), the membership test in buffers (and
with the obstacles first), the walls' values in place, the observation parsing without
boolean indexing, and the finite-state check by one sum. Units: m, m/s, s."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scenes import default_spec
from hypothesis import example, given, settings
from hypothesis import strategies as st

from planners.base import _check_finite, ideal_velocity
from planners.vo.heuristics import SPEED_EPS, norm
from planners.vo.planner import VOConfig, _any_wall, reachable_velocities, select_velocity
from vo_gym.geometry import _obstacle_arrays, in_vo, time_to_collision
from vo_gym.interface import _UNBOUNDED, Observation, pack_observation, parse_observation
from vo_gym.walls import arena_walls, in_wall_vo, wall_vo_value

SPEC = default_spec()
SPEED = st.floats(-3.0, 3.0, allow_nan=False)
POSITION = st.floats(-8.0, 8.0, allow_nan=False)
LOW, HIGH = st.floats(-10.0, -1.0), st.floats(1.0, 10.0)
BOUNDS = st.tuples(LOW, LOW, HIGH, HIGH)  # xmin, ymin, xmax, ymax [m]


def _same(a: np.ndarray, b: np.ndarray) -> None:
    """The same dtype, shape and bytes (so -0.0 and 0.0 differ, and NaN's bits count)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    assert a.tobytes() == b.tobytes(), (a, b)


# ---------------------------------------------------------------------------------------
# Plain forms, as they were before round 5
# ---------------------------------------------------------------------------------------


def _plain_norm(v: np.ndarray) -> np.ndarray:
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def _plain_limit_speed(v: np.ndarray, v_max: float) -> np.ndarray:
    scale = np.asarray(_plain_norm(v))
    np.maximum(scale, SPEED_EPS, out=scale)
    np.divide(v_max, scale, out=scale)
    np.minimum(scale, 1.0, out=scale)
    return v * scale[..., None]


def _plain_closest_reachable(x, v0, reach, v_max):
    slack = 1e-12 * (1.0 + v_max + reach)
    d0 = x - v0
    dist0 = math.hypot(d0[0], d0[1])
    speed = math.hypot(x[0], x[1])
    in_reach, in_speed = dist0 <= reach + slack, speed <= v_max + slack
    if in_reach and in_speed:
        return x.copy()
    if not in_reach:
        on_reach = v0 + d0 * (reach / dist0)
        if math.hypot(on_reach[0], on_reach[1]) <= v_max + slack:
            return _plain_limit_speed(on_reach, v_max)
    if not in_speed:
        on_speed = x * (v_max / speed)
        if math.hypot(on_speed[0] - v0[0], on_speed[1] - v0[1]) <= reach + slack:
            return on_speed
    d = math.hypot(v0[0], v0[1])
    u = v0 / d
    a = (v_max * v_max - reach * reach + d * d) / (2.0 * d)
    h = math.sqrt(max(v_max * v_max - a * a, 0.0))
    perp = np.array([-u[1], u[0]])
    corners = a * u + np.array([h, -h])[:, None] * perp
    best = corners[np.argmin(_plain_norm(corners - x))]
    return _plain_limit_speed(best, v_max)


def _plain_reachable_velocities(velocity, ideal, reach, max_speed, rings, angles):
    from planners.vo.planner import _polar_grid

    v0 = _plain_limit_speed(np.asarray(velocity, dtype=np.float64).reshape(2), max_speed)
    speed0 = math.hypot(v0[0], v0[1])
    out = np.empty((3 + rings * angles, 2))
    out[0] = v0
    out[1] = 0.0 if speed0 <= reach else v0 * (1.0 - reach / speed0)
    out[2] = _plain_closest_reachable(np.asarray(ideal, dtype=np.float64), v0, reach, max_speed)
    radius = min(reach, speed0 + max_speed)
    out[3:] = _plain_limit_speed(v0 + _polar_grid(rings, angles, radius), max_speed)
    return out


def _plain_obstacle_arrays(p_b, v_b, r):
    p_b = np.atleast_2d(np.asarray(p_b, dtype=np.float64))
    if p_b.ndim != 2 or p_b.shape[1] != 2:
        raise ValueError(f"p_b must have shape (H, 2) or (2,), got {p_b.shape}")
    h = p_b.shape[0]
    v_b = np.atleast_2d(np.asarray(v_b, dtype=np.float64))
    if v_b.shape not in ((h, 2), (1, 2)):
        raise ValueError(f"v_b must have shape ({h}, 2) or (2,), got {v_b.shape}")
    r = np.asarray(r, dtype=np.float64)
    if r.shape not in ((), (1,), (h,)):
        raise ValueError(f"r must be a scalar or have shape ({h},), got {r.shape}")
    if (r < 0.0).any():
        raise ValueError("r (combined radius) must be in [0, inf), got a negative value")
    if v_b.shape != (h, 2):
        v_b = np.broadcast_to(v_b, (h, 2))
    return p_b, v_b, r if r.shape == (h,) else np.broadcast_to(r, (h,))


def _plain_in_vo(v, p_a, p_b, v_b, r, tau):
    p_b, v_b, r = _plain_obstacle_arrays(p_b, v_b, r)
    p = p_b - np.asarray(p_a, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    px, py = p[:, 0], p[:, 1]
    wx, wy = v[..., 0, None] - v_b[:, 0], v[..., 1, None] - v_b[:, 1]
    s = px * wx
    s += py * wy
    q = wx * wx
    q += wy * wy
    c = (px * px + py * py) - r * r
    disc = s * s
    disc -= q * c
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        np.sqrt(disc, out=disc)
        disc += s
        root = np.divide(c, disc, out=disc)
    inside = root <= tau
    inside &= s > 0.0
    inside |= c <= 0.0
    return inside


def _plain_wall_vo_value(v, p_a, normals, offsets, r, tau):
    n = np.atleast_2d(np.asarray(normals, dtype=np.float64))
    b = np.atleast_1d(np.asarray(offsets, dtype=np.float64))
    now = n @ np.asarray(p_a, dtype=np.float64) + float(r) - b
    toward = np.asarray(v, dtype=np.float64) @ n.T
    if tau is None:
        return np.where(toward > 0.0, np.inf, now + 0.0 * toward)
    return now + np.maximum(toward, 0.0) * tau


def _plain_parse_observation(obs):
    robot = np.asarray(obs["robot"], dtype=np.float64)
    mask = np.asarray(obs["obstacle_mask"]).astype(bool)
    table = np.asarray(obs["obstacles"], dtype=np.float64).reshape(-1, 5)[mask]
    bounds = _UNBOUNDED.copy()
    if "bounds" in obs:
        bounds = np.array(obs["bounds"], dtype=np.float64)
    statics = np.zeros((0, 3))
    if "static_mask" in obs:
        static_mask = np.asarray(obs["static_mask"]).astype(bool)
        cells = np.asarray(obs["static_circles"], dtype=np.float64)
        statics = cells.reshape(-1, 3)[static_mask]
    return Observation(
        position=robot[0:2].copy(),
        velocity=robot[2:4].copy(),
        heading=float(robot[4]),
        yaw_rate=float(robot[5]),
        steer=robot[6:8].copy(),
        wheel_speed=robot[8:10].copy(),
        goal=np.array(obs["goal"], dtype=np.float64),
        obstacle_ids=np.asarray(obs["obstacle_id"])[mask].astype(np.int64),
        obstacle_positions=table[:, 0:2].copy(),
        obstacle_velocities=table[:, 2:4].copy(),
        obstacle_radii=table[:, 4].copy(),
        bounds=bounds,
        static_circles=statics,
    )


def _plain_check_finite(obs: Observation) -> bool:
    """True when the plain check accepts the state (it raised otherwise)."""
    robot = np.concatenate(
        [obs.position, obs.velocity, [obs.heading, obs.yaw_rate], obs.steer, obs.wheel_speed]
    )
    return bool(np.isfinite(robot).all() and np.isfinite(obs.goal).all())


# ---------------------------------------------------------------------------------------
# Reachable velocities
# ---------------------------------------------------------------------------------------


@settings(max_examples=400, deadline=None)
@given(
    st.tuples(SPEED, SPEED),
    st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
    st.floats(0.01, 2.0),
    st.floats(0.2, 2.0),
    st.integers(1, 4),
    st.integers(3, 9),
)
@example((1.0, 0.0), (0.0, 3.0), 0.5, 1.5, 2, 4)  # beyond both circles: a corner
@example((0.0, -1.3), (2.0, -2.0), 0.4, 1.5, 2, 4)  # the other corner
@example((0.0, 0.0), (0.0, 0.0), 0.15, 1.5, 6, 24)  # at rest, no goal direction
@example((2.5, 0.0), (0.0, 0.0), 0.15, 1.5, 6, 24)  # beyond top speed: limited
@example((1e-10, 0.0), (3.0, 0.0), 0.15, 1.5, 1, 3)  # below SPEED_EPS
def test_reachable_velocities_equal_their_plain_form(velocity, ideal, reach, v_max, rings, angles):
    got = reachable_velocities(np.array(velocity), np.array(ideal), reach, v_max, rings, angles)
    want = _plain_reachable_velocities(velocity, ideal, reach, v_max, rings, angles)
    _same(got, want)


def test_reachable_velocities_carry_nan_where_the_plain_form_does():
    got = reachable_velocities(np.array([np.nan, 0.0]), np.array([1.0, 0.0]), 0.15, 1.5, 2, 3)
    want = _plain_reachable_velocities((np.nan, 0.0), (1.0, 0.0), 0.15, 1.5, 2, 3)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    assert np.isnan(got).all()


# ---------------------------------------------------------------------------------------
# Membership and walls
# ---------------------------------------------------------------------------------------


@st.composite
def _scenes(draw, max_h: int = 6, max_m: int = 12):
    h = draw(st.integers(0, max_h))
    m = draw(st.integers(1, max_m))
    pair = st.tuples(POSITION, POSITION)
    p_b = np.array(draw(st.lists(pair, min_size=h, max_size=h)), dtype=np.float64).reshape(h, 2)
    v_b = np.array(draw(st.lists(st.tuples(SPEED, SPEED), min_size=h, max_size=h))).reshape(h, 2)
    r = np.array(draw(st.lists(st.floats(0.0, 3.0), min_size=h, max_size=h)), dtype=np.float64)
    v = np.array(draw(st.lists(st.tuples(SPEED, SPEED), min_size=m, max_size=m)))
    p_a = np.array(draw(pair))
    if h and draw(st.booleans()):  # grazes and exact overlaps: B at distance r, or on A
        p_b[0] = p_a + np.array([r[0], 0.0])
        if h > 1:
            p_b[1] = p_a
    if h and m and draw(st.booleans()):  # w = 0 exactly
        v[0] = v_b[0]
    return v, p_a, p_b, v_b, r


@settings(max_examples=300, deadline=None)
@given(_scenes(), st.sampled_from([0.5, 3.0, 1e6]))
def test_in_vo_equals_its_plain_form_and_with_the_obstacles_first(scene, tau):
    v, p_a, p_b, v_b, r = scene
    want = _plain_in_vo(v, p_a, p_b, v_b, r, tau)
    _same(in_vo(v, p_a, p_b, v_b, r, tau), want)
    _same(in_vo(v, p_a, p_b, v_b, r, tau, obstacles_first=True), np.ascontiguousarray(want.T))
    _same(in_vo(v[0], p_a, p_b, v_b, r, tau), want[0])  # one velocity: (H,)
    _same(in_vo(v[0], p_a, p_b, v_b, r, tau, obstacles_first=True), want[0])


@settings(max_examples=100, deadline=None)
@given(_scenes())
def test_in_vo_untruncated_with_the_obstacles_first_moves_the_axis(scene):
    v, p_a, p_b, v_b, r = scene
    want = np.isfinite(time_to_collision(v, p_a, p_b, v_b, r))
    _same(in_vo(v, p_a, p_b, v_b, r), want)
    _same(in_vo(v, p_a, p_b, v_b, r, obstacles_first=True), np.ascontiguousarray(want.T))


def test_in_vo_keeps_a_batch_of_candidate_sets_in_order():
    rng = np.random.default_rng(5)
    v, p_b, v_b = rng.normal(size=(3, 4, 2)), rng.normal(size=(5, 2)) * 3, rng.normal(size=(5, 2))
    r = rng.uniform(0.2, 1.0, 5)
    want = _plain_in_vo(v, np.zeros(2), p_b, v_b, r, 2.0)
    _same(in_vo(v, np.zeros(2), p_b, v_b, r, 2.0), want)
    _same(in_vo(v, np.zeros(2), p_b, v_b, r, 2.0, obstacles_first=True), np.moveaxis(want, -1, 0))


@pytest.mark.parametrize(
    ("p_b", "v_b", "r"),
    [
        ([1.0, 2.0], [0.5, 0.0], 0.3),  # one obstacle as (2,), scalar radius
        ([[1.0, 2.0], [3.0, 4.0]], [0.5, 0.0], [0.3]),  # one velocity and radius for two
        ([[1.0, 2.0], [3.0, 4.0]], [[0.5, 0.0], [0.0, 1.0]], [0.3, 0.2]),
        (np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)),
    ],
)
def test_obstacle_arrays_equal_their_plain_form(p_b, v_b, r):
    for got, want in zip(
        _obstacle_arrays(p_b, v_b, r), _plain_obstacle_arrays(p_b, v_b, r), strict=True
    ):
        _same(got, want)


@pytest.mark.parametrize(
    ("p_b", "v_b", "r", "match"),
    [
        (3.0, [0.0, 0.0], 0.3, "p_b must have shape"),  # a scalar: (1, 1)
        ([1.0, 2.0, 3.0], [0.0, 0.0], 0.3, "p_b must have shape"),
        ([1.0, 2.0], [0.0, 0.0, 0.0], 0.3, "v_b must have shape"),
        ([1.0, 2.0], [0.0, 0.0], [0.3, 0.3], "r must be a scalar"),
        ([1.0, 2.0], [0.0, 0.0], -0.3, "must be in \\[0, inf\\)"),
    ],
)
def test_obstacle_arrays_refuse_what_the_plain_form_refused(p_b, v_b, r, match):
    with pytest.raises(ValueError, match=match):
        _plain_obstacle_arrays(p_b, v_b, r)
    with pytest.raises(ValueError, match=match):
        _obstacle_arrays(p_b, v_b, r)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(SPEED, SPEED), min_size=1, max_size=10),
    st.tuples(POSITION, POSITION),
    BOUNDS,
    st.floats(0.0, 1.0),
    st.sampled_from([None, 0.5, 3.0]),
)  # fmt: skip
def test_wall_values_equal_their_plain_form(v, p_a, bounds, r, tau):
    v, p_a = np.array(v), np.array(p_a)
    normals, offsets = arena_walls(bounds)
    want = _plain_wall_vo_value(v, p_a, normals, offsets, r, tau)
    _same(wall_vo_value(v, p_a, normals, offsets, r, tau), want)
    _same(wall_vo_value(v[0], p_a, normals, offsets, r, tau), want[0])
    _same(in_wall_vo(v, p_a, normals, offsets, r, tau), want >= 0.0)
    # one wall given as (2,) and a scalar offset, as np.atleast_2d / atleast_1d read them
    one = _plain_wall_vo_value(v, p_a, normals[0], offsets[0], r, tau)
    _same(wall_vo_value(v, p_a, normals[0], offsets[0], r, tau), one)


def test_walls_refuse_what_they_refused():
    # finite offsets whose sum overflows pass, as they did
    huge = wall_vo_value([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0], [-1.0, 0.0]], [1.7e308] * 2, 0.1)
    _same(huge, np.array([-1.7e308, -1.7e308]))
    with pytest.raises(ValueError, match="finite"):
        wall_vo_value([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0], [-1.0, 0.0]], [1.7e308, np.nan], 0.1)
    with pytest.raises(ValueError, match="normals must be"):
        wall_vo_value([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0]], [1.0, 2.0], 0.1)
    with pytest.raises(ValueError, match="finite"):
        wall_vo_value([0.0, 0.0], [0.0, 0.0], [[1.0, 0.0]], [np.inf], 0.1)
    with pytest.raises(ValueError, match="without NaN"):
        arena_walls([0.0, np.nan, 1.0, 1.0])


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 12), st.integers(1, 6), st.booleans())
def test_any_wall_is_any_over_the_rows(seed, m, w, strided):
    rng = np.random.default_rng(seed)
    inside = rng.random((m, 2 * w if strided else w)) < rng.uniform(0.0, 0.5)
    if strided:  # not contiguous: the plain reduction
        inside = inside[:, ::2]
    _same(_any_wall(inside), inside.any(axis=1))


@settings(max_examples=150, deadline=None)
@given(_scenes(max_h=8, max_m=1), st.tuples(SPEED, SPEED), st.sampled_from(["opt", "st", "tg"]))
def test_select_velocity_free_set_is_outside_every_plain_vo_and_wall(scene, ideal, heuristic):
    _, p_a, p_b, v_b, r = scene
    cfg = VOConfig(heuristic=heuristic)
    bounds = np.array([-10.0, -10.0, 10.0, 10.0])
    velocity = np.clip(np.array(ideal) * 0.5, -1.0, 1.0)
    sel = select_velocity(
        SPEC, velocity, np.array(ideal), p_b - p_a, v_b, r, cfg, position=p_a, bounds=bounds
    )
    radii = r + SPEC.radius + cfg.safety_margin
    inside = _plain_in_vo(sel.candidates, np.zeros(2), p_b - p_a, v_b, radii, cfg.tau)
    walls = _plain_wall_vo_value(
        sel.candidates, p_a, *arena_walls(bounds), SPEC.radius + cfg.safety_margin, cfg.tau
    )
    _same(sel.free, ~inside.any(axis=1) & ~(walls >= 0.0).any(axis=1))


# ---------------------------------------------------------------------------------------
# Parsing and the finite-state check
# ---------------------------------------------------------------------------------------


def _obs(rng, k: int, m: int, s_slots: int, n_static: int, bounds: bool, dtype=np.float32):
    robot = rng.normal(size=10)
    rows = np.column_stack([rng.normal(size=(m, 4)) * 3, rng.uniform(0.1, 1.0, m)])
    slots = rng.permutation(k)[:m]
    circles = np.column_stack([rng.normal(size=(n_static, 2)) * 3, rng.uniform(0.1, 1.0, n_static)])
    obs = pack_observation(
        robot, rng.normal(size=2), rows, rng.permutation(100)[:m], obstacle_slots=k,
        slot_index=slots, bounds=(-5.0, -6.0, 7.0, 8.0) if bounds else None,
        static_circles=circles, static_slots=s_slots,
    )  # fmt: skip
    return {
        key: value.astype(dtype) if value.dtype == np.float32 else value
        for key, value in obs.items()
    }


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(0, 6),
    st.data(),
    st.booleans(),
    st.sampled_from([np.float32, np.float64]),
)
def test_parse_observation_equals_its_plain_form(seed, k, data, bounds, dtype):
    m = data.draw(st.integers(0, k))  # m == k: every slot full (no boolean indexing)
    s_slots = data.draw(st.integers(0, 3))
    n_static = data.draw(st.integers(0, s_slots))  # 0: no circle (a fresh (0, 3))
    obs = _obs(np.random.default_rng(seed), k, m, s_slots, n_static, bounds, dtype)
    got, want = parse_observation(obs), _plain_parse_observation(obs)
    for name in Observation.__dataclass_fields__:
        a, b = getattr(got, name), getattr(want, name)
        if isinstance(b, float):
            assert type(a) is float and a == b
            continue
        _same(a, b)
        for source in obs.values():  # each field owns its memory
            assert not np.shares_memory(a, source)


def test_parse_observation_still_refuses_a_mask_of_the_wrong_length():
    obs = _obs(np.random.default_rng(0), 3, 3, 0, 0, False)
    obs["obstacle_mask"] = np.ones(2, dtype=np.int8)  # all set, but 2 slots for 3 rows
    with pytest.raises(IndexError):
        _plain_parse_observation(obs)
    with pytest.raises(IndexError):
        parse_observation(obs)


_ENTRY = st.one_of(
    st.floats(-1e3, 1e3),
    st.sampled_from([np.nan, np.inf, -np.inf, 1.7e308, -1.7e308, 0.0, -0.0]),
)


@settings(max_examples=400, deadline=None)
@given(st.lists(_ENTRY, min_size=12, max_size=12))
@example([1.7e308] * 12)  # finite, but the sum overflows: the full check decides
@example([np.inf, -np.inf] + [0.0] * 10)  # inf - inf: NaN
def test_the_finite_check_accepts_and_refuses_as_the_plain_form(entries):
    e = np.array(entries)
    obs = Observation(
        position=e[0:2], velocity=e[2:4], heading=float(e[4]), yaw_rate=float(e[5]),
        steer=e[6:8], wheel_speed=e[8:10], goal=e[10:12], obstacle_ids=np.zeros(0, np.int64),
        obstacle_positions=np.zeros((0, 2)), obstacle_velocities=np.zeros((0, 2)),
        obstacle_radii=np.zeros(0),
    )  # fmt: skip
    if _plain_check_finite(obs):
        _check_finite(obs)
    else:
        with pytest.raises(ValueError, match="must be finite"):
            _check_finite(obs)


# ---------------------------------------------------------------------------------------
# Norms and the ideal velocity
# ---------------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(), st.floats()), min_size=0, max_size=20), st.booleans())
def test_norm_equals_its_plain_form(rows, single):
    v = np.array(rows, dtype=np.float64).reshape(-1, 2)
    if single and len(rows):
        v = v[0]  # (2,): a numpy scalar, as before
    with np.errstate(over="ignore", invalid="ignore"):
        got, want = norm(v), _plain_norm(v)
    assert type(got) is type(want)
    _same(got, want)


def _plain_ideal_velocity(obs, spec):
    to_goal = obs.goal - obs.position
    dist = float(np.hypot(to_goal[0], to_goal[1]))
    if dist < 1e-9:
        return np.zeros(2)
    speed = min(spec.max_speed, float(np.sqrt(2.0 * spec.max_accel * dist)), dist / spec.dt)
    return to_goal / dist * speed


@settings(max_examples=300, deadline=None)
@given(st.tuples(POSITION, POSITION), st.tuples(POSITION, POSITION), st.floats(0.0, 1e-3))
def test_ideal_velocity_equals_its_plain_form(position, goal, nudge):
    goal = np.array(goal) + nudge  # from far to within braking distance and 1e-9 of it
    obs = Observation(
        position=np.array(position), velocity=np.zeros(2), heading=0.0, yaw_rate=0.0,
        steer=np.zeros(2), wheel_speed=np.zeros(2), goal=goal,
        obstacle_ids=np.zeros(0, np.int64), obstacle_positions=np.zeros((0, 2)),
        obstacle_velocities=np.zeros((0, 2)), obstacle_radii=np.zeros(0),
    )  # fmt: skip
    for p in (obs.position, obs.goal - np.array([1e-10, 0.0]), obs.goal - 0.05):
        moved = Observation(**{**obs.__dict__, "position": p})
        _same(ideal_velocity(moved, SPEC), _plain_ideal_velocity(moved, SPEC))
