"""Velocity-obstacle geometry against brute-force sampling of the relative motion."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from matplotlib.path import Path

from vo_gym.geometry import (
    REL_SPEED_SQ_EPS,
    VALUE_EPS,
    collision_cone,
    in_vo,
    penetration,
    time_to_collision,
    velocity_obstacle,
    vo_value,
)
from vo_gym.walls import arena_walls, in_wall_vo, wall_vo_value

N_SAMPLES = 2001  # time samples in [0, tau] for the brute-force checks
GRAZE = 1e-9  # [m] floating-point slack on "never within r"

coord = st.floats(-10.0, 10.0, allow_nan=False)
speed = st.floats(-3.0, 3.0, allow_nan=False)
point = st.tuples(coord, coord).map(np.array)
velocity = st.tuples(speed, speed).map(np.array)
radius = st.floats(0.1, 2.0)
horizon = st.floats(0.5, 10.0)


def _distances(v, p_a, p_b, v_b, t):
    """Centre distance |(p_b + v_b t) - (p_a + v t)| at times t, by direct simulation."""
    a = p_a[None, :] + t[:, None] * v[None, :]
    b = p_b[None, :] + t[:, None] * v_b[None, :]
    return np.linalg.norm(b - a, axis=1)


def _one(p_b, v_b, r):
    return p_b[None, :], v_b[None, :], np.array([r])


@settings(max_examples=300, deadline=None)
@given(point, point, velocity, velocity, radius, horizon)
# Exact graze at t = 5 (a sample): the relative path passes B at exactly r, a hit.
@example(np.zeros(2), np.array([5.0, 1.0]), np.array([1.0, 0.0]), np.zeros(2), 1.0, 10.0)
# Exact graze from a moving B: w = (1, 0) again, contact at t = 2.
@example(np.zeros(2), np.array([2.0, -0.5]), np.array([1.5, 0.5]), np.array([0.5, 0.5]), 0.5, 4.0)
def test_in_vo_matches_sampled_motion(p_a, p_b, v, v_b, r, tau):
    assume(np.linalg.norm(p_b - p_a) > r + 1e-3)
    t = np.linspace(0.0, tau, N_SAMPLES)
    dist = _distances(v, p_a, p_b, v_b, t)
    inside = bool(in_vo(v, p_a, *_one(p_b, v_b, r), tau=tau)[0])
    if inside:
        # Sampling can miss the closest approach by at most half a step of relative travel.
        step = np.linalg.norm(v - v_b) * tau / (N_SAMPLES - 1)
        assert dist.min() <= r + 0.5 * step + GRAZE
    else:
        assert dist.min() > r - GRAZE
        assert dist.min() > r  # a sampled contact, a graze included, is a hit


@settings(max_examples=300, deadline=None)
@given(point, point, velocity, velocity, radius)
def test_time_to_collision_matches_sampled_motion(p_a, p_b, v, v_b, r):
    assume(np.linalg.norm(p_b - p_a) > r + 1e-3)
    ttc = float(time_to_collision(v, p_a, *_one(p_b, v_b, r))[0])
    t_end = 50.0
    t = np.linspace(0.0, t_end, 20001)
    dist = _distances(v, p_a, p_b, v_b, t)
    assert ttc > 0.0
    if ttc <= t_end:
        assert _distances(v, p_a, p_b, v_b, np.array([ttc]))[0] == pytest.approx(r, abs=1e-7)
    assert np.all(dist[t < ttc] > r - GRAZE)
    step = np.linalg.norm(v - v_b) * t_end / (len(t) - 1)
    if dist.min() < r - step:
        assert ttc <= t[np.argmax(dist < r)]


@settings(max_examples=200, deadline=None)
@given(point, point, velocity, velocity, radius, st.one_of(st.none(), horizon))
def test_in_vo_agrees_with_sign_of_vo_value(p_a, p_b, v, v_b, r, tau):
    assume(np.linalg.norm(p_b - p_a) > r + 1e-3)
    assume(np.linalg.norm(v - v_b) > 0.1)
    # Exact closest distance over [0, tau] (or [0, inf)) from the projection.
    p, w = p_b - p_a, v - v_b
    t_star = max(float(p @ w) / float(w @ w), 0.0)
    if tau is not None:
        t_star = min(t_star, tau)
    closest = np.linalg.norm(p - w * t_star)
    assume(abs(closest - r) > 1e-3)
    value = float(vo_value(v, (p_b - p_a)[None], v_b[None], np.array([r]), tau)[0])
    inside = bool(in_vo(v, p_a, *_one(p_b, v_b, r), tau=tau)[0])
    assert inside == (value > 0.0)
    # Two smoothings separate vo_value from the exact r - closest: the distance norm's
    # (at most VALUE_EPS) and the regularised closest-approach time t* = p.w/(|w|^2 + d),
    # off by at most t* d/|w|^2, which moves the distance by at most |w| times that
    # (first order, where tau clips t*): |p| d / |w|^2 in all.
    bound = VALUE_EPS + np.linalg.norm(p) * REL_SPEED_SQ_EPS / float(w @ w)
    assert value == pytest.approx(r - closest, abs=bound + 1e-12)


@settings(max_examples=200, deadline=None)
@given(point, point, velocity, velocity, radius, st.one_of(st.none(), horizon))
def test_vo_is_cone_translated_by_obstacle_velocity(p_a, p_b, v, v_b, r, tau):
    assume(np.linalg.norm(p_b - p_a) > r + 1e-3)
    args = _one(p_b, v_b, r)
    moving = in_vo(v, p_a, *args, tau=tau)[0]
    static = in_vo(v - v_b, p_a, args[0], np.zeros((1, 2)), args[2], tau=tau)[0]
    assert moving == static
    # Untruncated: v - v_b in CC_AB <=> the angle to the axis is at most the half-angle.
    cone = collision_cone(p_a, args[0], args[2])
    w = v - v_b
    speed_w = np.linalg.norm(w)
    assume(speed_w > 1e-6)
    angle = np.arccos(np.clip(w @ cone.axis[0] / speed_w, -1.0, 1.0))
    assume(abs(angle - cone.half_angle[0]) > 1e-6)
    assert bool(in_vo(v, p_a, *args)[0]) == bool(angle < cone.half_angle[0])


@settings(max_examples=100, deadline=None)
@given(point, point, velocity, radius, horizon, st.integers(0, 2**32 - 1))
def test_polygon_contains_the_same_velocities_as_in_vo(p_a, p_b, v_b, r, tau, seed):
    assume(np.linalg.norm(p_b - p_a) > r + 1e-3)
    length = 40.0
    vo = velocity_obstacle(p_a, p_b, v_b, r, tau)
    poly = vo.polygon(length, n_arc=2000)
    assert poly.shape == (1, 4000, 2)
    rng = np.random.default_rng(seed)
    vs = v_b + rng.uniform(-6.0, 6.0, size=(400, 2))
    # Stay off the boundary, where the polygon's chords differ from the arcs.
    value = vo_value(vs, (p_b - p_a)[None], v_b[None], np.array([r]), tau)[:, 0]
    vs = vs[np.abs(value) > 0.02 * (1.0 + 1.0 / tau)]
    expected = vo.contains(vs)[:, 0]
    assert np.array_equal(Path(poly[0]).contains_points(vs), expected)
    assert np.array_equal(expected, in_vo(vs, p_a, p_b, v_b, r, tau)[:, 0])


def test_overlapping_discs_collide_at_once_for_every_velocity():
    p_a, p_b = np.zeros(2), np.array([[0.5, 0.0], [3.0, 0.0]])
    v_b, r = np.zeros((2, 2)), np.array([1.0, 1.0])
    vs = np.array([[0.0, 0.0], [-2.0, 0.0], [0.0, 5.0]])
    assert np.array_equal(time_to_collision(vs, p_a, p_b, v_b, r)[:, 0], np.zeros(3))
    assert in_vo(vs, p_a, p_b, v_b, r, tau=0.1)[:, 0].all()
    assert (vo_value(vs, p_b - p_a, v_b, r, 0.1)[:, 0] > 0.0).all()
    cone = collision_cone(p_a, p_b, r)
    assert cone.half_angle[0] == pytest.approx(np.pi / 2)
    assert cone.half_angle[1] == pytest.approx(np.arcsin(1.0 / 3.0))
    vo = velocity_obstacle(p_a, p_b, v_b, r, tau=1.0)
    ring = np.linalg.norm(vo.polygon(2.0, 8)[0], axis=1)
    assert np.allclose(ring, 2.0)


def test_cone_and_vo_fields_known_case():
    p_a, p_b = np.array([1.0, 1.0]), np.array([[1.0, 3.0]])
    v_b, r = np.array([[0.5, 0.0]]), np.array([1.0])
    cone = collision_cone(p_a, p_b, r)
    assert np.allclose(cone.apex, 0.0)
    assert np.allclose(cone.axis, [[0.0, 1.0]])
    assert cone.half_angle[0] == pytest.approx(np.pi / 6)
    assert cone.distance[0] == pytest.approx(2.0)
    vo = velocity_obstacle(p_a, p_b, v_b, r, tau=2.0)
    assert np.allclose(vo.apex, v_b)
    assert np.allclose(vo.disc_center, [[0.5, 1.0]])
    assert np.allclose(vo.disc_radius, [0.5])
    assert np.allclose(vo.left, [[-0.5, np.sqrt(3) / 2]])
    assert np.allclose(vo.right, [[0.5, np.sqrt(3) / 2]])
    # Head-on at relative speed 1 m/s: contact when the gap 2 - 1 = 1 m is closed.
    assert time_to_collision(np.array([0.5, 1.0]), p_a, p_b, v_b, r)[0] == pytest.approx(1.0)
    assert time_to_collision(np.array([0.5, -1.0]), p_a, p_b, v_b, r)[0] == np.inf
    assert time_to_collision(v_b[0], p_a, p_b, v_b, r)[0] == np.inf


def test_shapes_broadcast_over_velocities_and_obstacles():
    p_a = np.zeros(2)
    p_b = np.array([[4.0, 0.0], [0.0, 4.0], [-4.0, 0.0]])
    v_b, r = np.zeros((3, 2)), 0.5
    vs = np.ones((5, 7, 2))
    assert time_to_collision(vs, p_a, p_b, v_b, r).shape == (5, 7, 3)
    assert in_vo(vs[0], p_a, p_b, v_b, r, 2.0).shape == (7, 3)
    assert vo_value(vs[0, 0], p_b, v_b, r).shape == (3,)
    assert penetration(vs, p_a, p_b, v_b, r).shape == (5, 7, 3)
    vo = velocity_obstacle(p_a, p_b, v_b, r)
    assert vo.polygon(3.0, 5).shape == (3, 10, 2)
    assert vo.contains(vs[0]).shape == (7, 3)


def test_penetration_is_depth_inside_and_zero_outside():
    p_a, p_b, v_b, r = np.zeros(2), np.array([[4.0, 0.0]]), np.zeros((1, 2)), np.array([1.0])
    # Passing 0.4 m from the centre: 0.6 m inside the combined radius.
    head_on = np.array([[1.0, 0.1]])
    closest = 4.0 * 0.1 / np.hypot(1.0, 0.1)
    assert penetration(head_on, p_a, p_b, v_b, r)[0, 0] == pytest.approx(1.0 - closest, abs=1e-6)
    assert penetration(np.array([[-1.0, 0.0]]), p_a, p_b, v_b, r)[0, 0] == 0.0
    # Truncated: 1 m/s for 2 s stops 2 m short of the disc edge at 3 m.
    assert penetration(np.array([[1.0, 0.0]]), p_a, p_b, v_b, r, tau=2.0)[0, 0] == 0.0


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
@pytest.mark.parametrize("tau", [None, 2.5])
def test_vo_value_casadi_equals_numpy(sym, tau):
    rng = np.random.default_rng(3)
    h = 6
    v, p_a = sym.sym("v", 2), sym.sym("p_a", 2)
    p_b, v_b, r = sym.sym("p_b", h, 2), sym.sym("v_b", h, 2), sym.sym("r", h)
    p_rel = p_b - ca.repmat(p_a.T, h, 1)
    f = ca.Function("vo", [v, p_a, p_b, v_b, r], [vo_value(v, p_rel, v_b, r, tau)])
    for _ in range(20):
        vals = (
            rng.uniform(-2, 2, 2),
            rng.uniform(-5, 5, 2),
            rng.uniform(-5, 5, (h, 2)),
            rng.uniform(-1, 1, (h, 2)),
            rng.uniform(0.2, 1.5, h),
        )
        got = np.asarray(f(*vals)).ravel()
        want = vo_value(vals[0], vals[2] - vals[1], vals[3], vals[4], tau)
        assert np.allclose(got, want, rtol=0, atol=1e-12)


def test_vo_value_casadi_accepts_numbers_and_symbolic_tau():
    v, tau = ca.SX.sym("v", 2), ca.SX.sym("tau")
    p_rel, v_b = np.array([[3.0, 0.0], [0.0, -2.0]]), np.array([0.2, 0.0])
    f = ca.Function("vo", [v, tau], [vo_value(v, p_rel, v_b, 0.7, tau)])
    v_num = np.array([1.0, -0.5])
    got = np.asarray(f(v_num, 1.5)).ravel()
    assert np.allclose(got, vo_value(v_num, p_rel, v_b, 0.7, 1.5), atol=1e-12)
    with pytest.raises(ValueError, match="v must be a single velocity"):
        vo_value(ca.SX.sym("vv", 3, 2), p_rel, v_b, 0.7)


@pytest.mark.parametrize("which", ["t_zero", "t_tau"])
def test_vo_value_gradient_is_continuous_across_the_clip(which):
    tau = 2.0
    p = np.array([3.0, 1.0])
    p_hat, n_hat = p / np.linalg.norm(p), np.array([-1.0, 3.0]) / np.sqrt(10.0)
    if which == "t_zero":  # p.w = 0: t* leaves 0
        w0 = 0.8 * n_hat
    else:  # p.w / |w|^2 = tau: t* hits tau
        alpha = 0.5
        w0 = alpha * p_hat + np.sqrt(alpha * np.linalg.norm(p) / tau - alpha**2) * n_hat
    v = ca.SX.sym("v", 2)
    value = vo_value(v, p, np.zeros(2), 1.0, tau, speed_eps=0.0)
    grad = ca.Function("g", [v], [ca.gradient(value, v)])
    delta = 1e-7
    g_minus = np.asarray(grad(w0 - delta * p_hat)).ravel()
    g_plus = np.asarray(grad(w0 + delta * p_hat)).ravel()
    assert np.linalg.norm(g_plus - g_minus) < 1e-5
    if which == "t_tau":  # (at t* = 0 the value r - |p| is flat in v: zero gradient)
        assert np.linalg.norm(g_plus) > 0.1


def test_bad_inputs_raise_value_error_naming_the_field():
    p_a, p_b, v_b = np.zeros(2), np.ones((3, 2)), np.zeros((3, 2))
    with pytest.raises(ValueError, match="tau"):
        in_vo(np.zeros(2), p_a, p_b, v_b, 0.5, tau=0.0)
    with pytest.raises(ValueError, match="p_b"):
        collision_cone(p_a, np.ones((3, 3)), 0.5)
    with pytest.raises(ValueError, match="v_b"):
        time_to_collision(np.zeros(2), p_a, p_b, np.zeros((2, 2)), 0.5)
    with pytest.raises(ValueError, match="r "):
        vo_value(np.zeros(2), p_b, v_b, -1.0)
    with pytest.raises(ValueError, match="p_a"):
        time_to_collision(np.zeros(2), np.zeros(3), p_b, v_b, 0.5)
    with pytest.raises(ValueError, match="length"):
        velocity_obstacle(p_a, p_b, v_b, 0.5).polygon(0.0)


# ---------------------------------------------------------------------------------------
# Walls (static half-planes) and static circles
# ---------------------------------------------------------------------------------------

arena = st.tuples(
    st.floats(-10.0, -1.0), st.floats(-10.0, -1.0), st.floats(1.0, 10.0), st.floats(1.0, 10.0)
).map(np.array)
inner = st.tuples(st.floats(-0.9, 0.9), st.floats(-0.9, 0.9))


def _wall_reach(v, p_a, bounds, r, t):
    """Per wall (xmax, ymax, xmin, ymin): the deepest reach of the disc past the wall line
    over the sampled times t [m], by direct simulation of the disc's coordinates."""
    x = p_a[0] + t * v[0]
    y = p_a[1] + t * v[1]
    xmin, ymin, xmax, ymax = bounds
    return np.array(
        [(x + r - xmax).max(), (y + r - ymax).max(), (xmin - x + r).max(), (ymin - y + r).max()]
    )


@settings(max_examples=300, deadline=None)
@given(arena, inner, velocity, st.floats(0.0, 0.9), horizon)
# p_a = (0, 0) for frac (0.25, 0) in this arena.
# Graze: the disc (r = 1) reaches x = 3 exactly at t = tau = 2.
@example(np.array([-5.0, -5.0, 3.0, 5.0]), (0.25, 0.0), np.array([1.0, 0.0]), 1.0, 2.0)
# Touching the wall at t = 0 (r = 3) and moving away: still a hit.
@example(np.array([-5.0, -5.0, 3.0, 5.0]), (0.25, 0.0), np.array([-1.0, 0.0]), 3.0, 1.0)
# Moving along the wall (parallel): no hit; standing still: no hit.
@example(np.array([-5.0, -5.0, 3.0, 5.0]), (0.25, 0.0), np.array([0.0, 1.0]), 1.0, 2.0)
@example(np.array([-5.0, -5.0, 3.0, 5.0]), (0.25, 0.0), np.zeros(2), 1.0, 2.0)
# Stops just short: the disc reaches x = 2.9999 of a wall at 3.
@example(np.array([-5.0, -5.0, 3.0, 5.0]), (0.25, 0.0), np.array([0.99995, 0.0]), 1.0, 2.0)
def test_wall_vo_matches_sampled_motion(bounds, frac, v, r, tau):
    """In the wall's static VO iff the sampled disc reaches the wall line within tau; the
    value is the deepest reach past it. Times sampled on [0, tau], ends included."""
    xmin, ymin, xmax, ymax = bounds
    p_a = np.array(
        [
            0.5 * (xmin + xmax) + 0.5 * frac[0] * (xmax - xmin),
            0.5 * (ymin + ymax) + 0.5 * frac[1] * (ymax - ymin),
        ]
    )
    touching = _wall_reach(np.zeros(2), p_a, bounds, r, np.zeros(1))
    assume(np.all(touching <= 0.0))
    reach = _wall_reach(v, p_a, bounds, r, np.linspace(0.0, tau, N_SAMPLES))
    normals, offsets = arena_walls(bounds)
    inside = in_wall_vo(v, p_a, normals, offsets, r, tau)
    assert inside.shape == (4,)
    # The reach is linear in t, so its maximum is at a sampled end: the same verdict both
    # ways, but for a reach within rounding of 0 and not exactly 0 (a near graze), where
    # the two float forms of the same number may fall on either side.
    scale = 1.0 + np.abs(bounds).max() + r + tau * np.abs(v).max()
    decided = (reach == 0.0) | (np.abs(reach) > 1e-12 * scale)
    assert np.array_equal(inside[decided], (reach >= 0.0)[decided])
    assert np.allclose(wall_vo_value(v, p_a, normals, offsets, r, tau), reach, atol=1e-9)
    # Untruncated: a hit iff touching already or moving toward the wall at all.
    toward = np.array([v[0], v[1], -v[0], -v[1]]) > 0.0
    assert np.array_equal(in_wall_vo(v, p_a, normals, offsets, r), toward | (touching >= 0.0))


def test_wall_touching_at_start_is_in_the_vo_for_every_velocity():
    normals, offsets = arena_walls((-5.0, -5.0, 3.0, 5.0))
    vs = np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 2.0], [0.0, -3.0]])
    inside = in_wall_vo(vs, (2.0, 0.0), normals, offsets, 1.0, 0.5)
    assert inside.shape == (4, 4) and np.all(inside[:, 0]) and not inside[:, 1:].any()
    value = wall_vo_value(vs, (2.5, 0.0), normals, offsets, 1.0, 0.5)
    assert np.allclose(value[:, 0], 0.5 + 0.5 * np.maximum(vs[:, 0], 0.0))


def test_arena_walls_leave_out_infinite_sides_and_refuse_bad_bounds():
    normals, offsets = arena_walls((-np.inf, -2.0, np.inf, 8.0))
    assert np.array_equal(normals, [[0.0, 1.0], [0.0, -1.0]])
    assert np.array_equal(offsets, [8.0, 2.0])
    assert arena_walls(np.full(4, np.inf) * [-1, -1, 1, 1])[0].shape == (0, 2)
    assert in_wall_vo(np.ones((3, 2)), np.zeros(2), np.zeros((0, 2)), np.zeros(0), 1.0).shape == (
        3,
        0,
    )
    for bad in [(1.0, 0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (0.0, np.nan, 1.0, 1.0)]:
        with pytest.raises(ValueError, match="bounds"):
            arena_walls(bad)
    with pytest.raises(ValueError, match="offsets"):
        wall_vo_value(np.zeros(2), np.zeros(2), [[1.0, 0.0]], [np.inf], 1.0, 1.0)
    with pytest.raises(ValueError, match="r"):
        wall_vo_value(np.zeros(2), np.zeros(2), [[1.0, 0.0]], [1.0], -1.0, 1.0)


@settings(max_examples=200, deadline=None)
@given(point, point, velocity, radius, radius, horizon)
def test_static_circle_is_a_vo_with_zero_velocity(p_a, c, v, r_robot, r_circle, tau):
    """A static circle's VO is the collision cone (apex 0): the sampled disc meets it."""
    r = r_robot + r_circle
    assume(np.linalg.norm(c - p_a) > r + 1e-3)
    dist = _distances(v, p_a, c, np.zeros(2), np.linspace(0.0, tau, N_SAMPLES))
    inside = bool(in_vo(v, p_a, c[None], np.zeros((1, 2)), [r], tau)[0])
    step = np.linalg.norm(v) * tau / (N_SAMPLES - 1)
    if inside:
        assert dist.min() <= r + 0.5 * step + GRAZE
    else:
        assert dist.min() > r
    vo = velocity_obstacle(p_a, c, np.zeros(2), r, tau)
    assert np.array_equal(vo.apex, np.zeros((1, 2)))
