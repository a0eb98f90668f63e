"""Velocity-obstacle geometry the mutation run (``tests/studies/mutation.py``) found
unpinned: the cone's boundary rays, coincident centres, field names in errors, the
CasADi branch's shapes and the drawing polygon. Units: metres, seconds."""

from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vo_gym.geometry import (
    REL_SPEED_SQ_EPS,
    VALUE_EPS,
    VelocityObstacle,
    collision_cone,
    in_vo,
    penetration,
    time_to_collision,
    velocity_obstacle,
    vo_value,
)

coord = st.floats(-10.0, 10.0, allow_nan=False)
point = st.tuples(coord, coord).map(np.array)
radius = st.floats(0.1, 2.0)


def _ray_distance(direction: np.ndarray, centre: np.ndarray, reach: float) -> float:
    """Closest distance [m] from ``centre`` to the ray s·direction, s in [0, reach], by
    sampling the ray densely (the brute-force check of a tangent)."""
    s = np.linspace(0.0, reach, 20_001)
    pts = s[:, None] * direction[None, :]
    return float(np.min(np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1])))


@settings(max_examples=60, deadline=None)
@given(point, point, radius)
def test_boundary_rays_are_unit_tangents_on_their_sides(p_a, p_b, r):
    p = p_b - p_a
    d = math.hypot(p[0], p[1])
    assume(d > r + 0.05)
    vo = velocity_obstacle(p_a, p_b, np.zeros(2), r)
    left, right, axis = vo.left[0], vo.right[0], vo.axis[0]
    for ray in (left, right):
        assert math.hypot(ray[0], ray[1]) == pytest.approx(1.0, abs=1e-12)
        # A tangent ray from A's centre just touches the disc of radius r around B.
        assert _ray_distance(ray, p, 2.0 * d) == pytest.approx(r, abs=1e-4)
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    assert cross(axis, left) > 0.0 > cross(axis, right)  # left is counter-clockwise


def test_coincident_centres_take_plus_x_as_axis_without_warnings():
    p_a = np.array([1.0, 2.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 on the way
        cone = collision_cone(p_a, np.array([[1.0, 2.0], [1.0, 2.0]]), np.array([0.0, 0.5]))
    assert np.array_equal(cone.axis, [[1.0, 0.0], [1.0, 0.0]])
    assert np.array_equal(cone.distance, [0.0, 0.0])
    assert np.array_equal(cone.half_angle, [np.pi / 2, np.pi / 2])  # overlapping, r = 0 too
    assert cone.apex.shape == (2, 2) and cone.apex.dtype == np.float64
    assert np.array_equal(cone.apex, np.zeros((2, 2)))


def test_direction_is_defined_from_direction_eps_on():
    # |p| = DIRECTION_EPS = 1e-12 exactly is a direction; below it +x is used.
    at_eps = collision_cone(np.zeros(2), np.array([[0.0, 1e-12]]), 0.0)
    below = collision_cone(np.zeros(2), np.array([[0.0, 0.5e-12]]), 0.0)
    assert np.array_equal(at_eps.axis, [[0.0, 1.0]])
    assert np.array_equal(below.axis, [[1.0, 0.0]])


def test_integer_inputs_give_float_fields():
    vo = velocity_obstacle([0, 0], [[3, 4]], [[1, 0]], 1, tau=2)
    for field in (vo.apex, vo.axis, vo.half_angle, vo.distance, vo.radius, vo.disc_center):
        assert field.dtype == np.float64
    assert np.array_equal(vo.apex, [[1.0, 0.0]]) and np.array_equal(vo.radius, [1.0])
    assert np.allclose(vo.disc_center, [[2.5, 2.0]])


def test_numpy_errors_name_the_field():
    p_b, v_b = np.ones((2, 2)), np.zeros((2, 2))
    with pytest.raises(ValueError, match=r"^v must have shape \(2,\) or \(\.\.\., 2\)"):
        in_vo(np.zeros(3), np.zeros(2), p_b, v_b, 0.5)
    with pytest.raises(ValueError, match=r"^p_a must have shape \(2,\)"):
        collision_cone(np.zeros(3), p_b, 0.5)
    with pytest.raises(ValueError, match=r"^p_a must have shape \(2,\)"):
        penetration(np.zeros(2), np.zeros(3), p_b, v_b, 0.5)


def test_penetration_is_measured_from_p_a():
    # A at (1, 2) heading at B (5, 2) at 1 m/s: a head-on hit, the full radius deep.
    got = penetration(np.array([1.0, 0.0]), np.array([1.0, 2.0]), [[5.0, 2.0]], [0.0, 0.0], 1.0)
    gap = 4.0 - 4.0 / (1.0 + REL_SPEED_SQ_EPS)  # t* = p.w / (|w|^2 + speed_eps)
    want = math.sqrt(1.0 + VALUE_EPS**2) - math.sqrt(gap * gap + VALUE_EPS**2)
    assert got[0] == pytest.approx(want, abs=1e-12)
    # Moving away from B: nothing.
    assert penetration(np.array([-1.0, 0.0]), [1.0, 2.0], [[5.0, 2.0]], [0.0, 0.0], 1.0)[0] == 0.0


def test_speed_eps_regularises_slow_relative_motion():
    # w = 1e-4 m/s toward B 1 m away: t* = p.w / (|w|^2 + speed_eps), written out by hand.
    p, w, r = np.array([1.0, 0.0]), np.array([1e-4, 0.0]), 0.5
    t_star = 1e-4 / (1e-8 + REL_SPEED_SQ_EPS)
    gap = 1.0 - 1e-4 * t_star
    want = math.sqrt(r * r + VALUE_EPS**2) - math.sqrt(gap * gap + VALUE_EPS**2)
    assert vo_value(w, p, np.zeros(2), r)[0] == pytest.approx(want, abs=1e-12)
    v = ca.SX.sym("v", 2)
    f = ca.Function("f", [v], [vo_value(v, p, np.zeros(2), r)])
    assert float(f(w)) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("symbolic", ["v", "p_rel", "v_b", "r", "tau"])
def test_any_symbolic_argument_gives_a_casadi_expression(symbolic):
    values = {
        "v": np.array([1.0, -0.5]),
        "p_rel": np.array([[3.0, 0.5], [-1.0, 2.0]]),
        "v_b": np.array([[0.2, 0.0], [0.0, -0.3]]),
        "r": np.array([0.7, 0.4]),
        "tau": 1.5,
    }
    shape = {"v": (2, 1), "p_rel": (2, 2), "v_b": (2, 2), "r": (2, 1), "tau": (1, 1)}
    sym = ca.SX.sym(symbolic, *shape[symbolic])
    args = dict(values, **{symbolic: sym})
    expr = vo_value(args["v"], args["p_rel"], args["v_b"], args["r"], args["tau"])
    assert isinstance(expr, ca.SX) and expr.shape == (2, 1)
    num = values[symbolic]
    num = np.reshape(num, shape[symbolic]) if symbolic != "tau" else num
    got = np.asarray(ca.Function("f", [sym], [expr])(num)).ravel()
    want = vo_value(values["v"], values["p_rel"], values["v_b"], values["r"], values["tau"])
    assert np.allclose(got, want, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("p_rel", "v_b", "r"),
    [
        (np.array([3.0, 0.5]), np.array([[0.2, 0.0], [0.0, -0.3], [1.0, 1.0]]), 0.6),
        (np.array([3.0, 0.5]), np.array([0.2, 0.0]), np.array([0.6, 0.3, 1.2])),
        (np.array([[3.0, 0.5], [-1.0, 2.0]]), np.zeros(2), np.array([0.6, 0.3])),
        (np.array([[3.0, 0.5], [-1.0, 2.0]]), np.zeros(2), ca.DM([[0.6, 0.3]])),
    ],
    ids=["H-from-v_b", "H-from-r", "r-column", "r-row"],
)
def test_casadi_broadcasts_single_rows_to_the_obstacle_count(p_rel, v_b, r):
    v = ca.SX.sym("v", 2)
    expr = vo_value(v, p_rel, v_b, r, 2.0)
    v_num = np.array([1.0, 0.2])
    got = np.asarray(ca.Function("f", [v], [expr])(v_num)).ravel()
    h = got.shape[0]
    p_num = np.broadcast_to(np.atleast_2d(p_rel), (h, 2))  # numpy does not broadcast p_rel
    want = vo_value(v_num, p_num, v_b, np.asarray(r).ravel(), 2.0)
    assert got.shape == want.shape and np.allclose(got, want, rtol=0.0, atol=1e-12)


def test_symbolic_row_of_radii_is_accepted():
    r = ca.SX.sym("r", 1, 2)
    p_rel = np.array([[3.0, 0.5], [-1.0, 2.0]])
    expr = vo_value(np.array([1.0, 0.2]), p_rel, np.zeros(2), r)
    got = np.asarray(ca.Function("f", [r], [expr])(np.array([[0.6, 0.3]]))).ravel()
    assert np.allclose(got, vo_value(np.array([1.0, 0.2]), p_rel, np.zeros(2), [0.6, 0.3]))


def test_casadi_errors_name_the_field():
    v = ca.SX.sym("v", 2)
    p2, p3 = np.ones((2, 2)), np.ones((3, 2))
    with pytest.raises(ValueError, match=r"^v must be n x 2 or a 2-vector"):
        vo_value(ca.SX.sym("v3", 3), p2, np.zeros(2), 0.5)
    with pytest.raises(ValueError, match=r"^p_rel must be n x 2 or a 2-vector"):
        vo_value(v, np.ones((2, 3)), np.zeros(2), 0.5)
    with pytest.raises(ValueError, match=r"^v_b must be n x 2 or a 2-vector"):
        vo_value(v, p2, np.ones((2, 3)), 0.5)
    with pytest.raises(ValueError, match=r"^r must be a scalar or a vector"):
        vo_value(v, p2, np.zeros(2), np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"^p_rel must have 1 or 3 rows"):
        vo_value(v, p2, np.zeros((3, 2)), 0.5)
    with pytest.raises(ValueError, match=r"^v_b must have 1 or 3 rows"):
        vo_value(v, p3, np.zeros((2, 2)), 0.5)
    with pytest.raises(ValueError, match=r"^r must have 1 or 3 rows"):
        vo_value(v, p3, np.zeros(2), np.ones(2))


def _vo(tau: float | None = 2.0) -> VelocityObstacle:
    return velocity_obstacle(np.zeros(2), np.array([[10.0, 0.0]]), np.array([[0.5, 0.5]]), 1.0, tau)


def test_polygon_sizes_and_arguments():
    vo = _vo()
    assert vo.polygon(3.0).shape == (1, 32, 2)  # n_arc = 16 by default
    assert vo.polygon(0.5, 2).shape == (1, 4, 2)  # any length > 0, n_arc from 2
    for bad in (2.5, 1):
        with pytest.raises(ValueError, match=r"^n_arc must be an integer in \[2, inf\)"):
            vo.polygon(3.0, bad)
    assert vo.polygon(3.0).dtype == np.float64


def test_polygon_far_arc_reaches_past_the_truncation_disc():
    # (d + r) / tau = 11 / 2 = 5.5 m/s beyond the asked length of 2.
    far = _vo(2.0).polygon(2.0, 8)[0, :8]
    assert np.allclose(np.linalg.norm(far - [0.5, 0.5], axis=1), 5.5)
    far = _vo(None).polygon(2.0, 8)[0, :8]  # untruncated: the asked length
    assert np.allclose(np.linalg.norm(far - [0.5, 0.5], axis=1), 2.0)


def test_untruncated_near_side_is_the_apex():
    near = _vo(None).polygon(2.0, 8)[0, 8:]
    assert np.array_equal(near, np.tile([0.5, 0.5], (8, 1)))
    # A VO with a tau but no truncation disc (built by hand) also draws its apex.
    vo = _vo(2.0)
    bare = VelocityObstacle(
        vo.apex, vo.axis, vo.half_angle, vo.distance, vo.radius, 2.0, None, vo.disc_radius
    )
    assert np.array_equal(bare.polygon(2.0, 8)[0, 8:], np.tile([0.5, 0.5], (8, 1)))


def test_overlapping_polygon_is_an_even_ring_starting_on_plus_x():
    apex = np.array([[0.3, -0.2]])
    vo = velocity_obstacle(np.zeros(2), np.array([[0.5, 0.0]]), apex, 1.0, 1.0)
    ring = vo.polygon(2.0, 4)[0]
    angles = 2.0 * np.pi * np.arange(8) / 8  # 2 n_arc points, the first on +x
    expected = apex + 2.0 * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    assert np.allclose(ring, expected, rtol=0.0, atol=1e-12)


def test_contact_exactly_at_tau_is_in_the_truncated_vo():
    # Head-on from 3 m at 1 m/s with r = 1: contact at t = 8 / (3 + 1) = 2 s exactly.
    p_b, v_b = np.array([[3.0, 0.0]]), np.zeros((1, 2))
    assert time_to_collision(np.array([1.0, 0.0]), np.zeros(2), p_b, v_b, 1.0)[0] == 2.0
    assert in_vo(np.array([1.0, 0.0]), np.zeros(2), p_b, v_b, 1.0, tau=2.0)[0]
    assert not in_vo(np.array([1.0, 0.0]), np.zeros(2), p_b, v_b, 1.0, tau=np.nextafter(2.0, 0))[0]


def test_touching_discs_are_in_contact_at_once_even_moving_apart():
    p_b, v_b = np.array([[1.0, 0.0]]), np.zeros((1, 2))  # |p| = r: touching
    vs = np.array([[-1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0]])
    assert np.array_equal(time_to_collision(vs, np.zeros(2), p_b, v_b, 1.0)[:, 0], np.zeros(4))


def test_barely_closing_overflows_to_inf_silently():
    # p.w = 3.5e-308: the root c / p.w = 11.25 / 3.5e-308 overflows; that is "never".
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ttc = time_to_collision(np.array([1e-308, 0.0]), np.zeros(2), [[3.5, 0.0]], [0, 0], 1.0)
    assert ttc[0] == np.inf
