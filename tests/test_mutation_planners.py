"""The planners' limit and fallback code, pinned where the mutation run
(``tests/studies/mutation.py``) found it loose: VO-MPC's plan limits, shifted and
braking plans, and classic VO's reachable velocities. Units: m/s, seconds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from planners.vo import reachable_velocities
from planners.vo_mpc.plans import braking_plan, shifted_plan, within_limits

component = st.floats(-2.5, 2.5, allow_nan=False)
vector = st.tuples(component, component).map(np.array)


def _brute_step(prev: np.ndarray, target: np.ndarray, v_max: float, dv_max: float) -> np.ndarray:
    """The point of the segment prev -> target farthest toward target that meets both
    limits, by scanning the segment (prev itself within the speed limit)."""
    lam = np.linspace(0.0, 1.0, 10_001)
    pts = prev[None, :] + lam[:, None] * (target - prev)[None, :]
    ok = (np.hypot(pts[:, 0], pts[:, 1]) <= v_max) & (lam * math.hypot(*(target - prev)) <= dv_max)
    return pts[np.flatnonzero(ok)[-1]]


@settings(max_examples=100, deadline=None)
@given(vector, vector, st.floats(0.5, 2.0), st.floats(0.05, 1.0))
@example(np.array([1.4, 0.0]), np.array([1.4, 0.8]), 1.5, 1.0)  # the speed limit binds
@example(np.array([0.0, 0.0]), np.array([2.0, 0.0]), 1.5, 0.3)  # the change limit binds
@example(np.array([1.0, 0.0]), np.array([1.3, 0.0]), 1.5, 0.3)  # a step of exactly dv_max
@example(np.array([1.5, 0.0]), np.array([1.5, 0.5]), 1.5, 1.0)  # from on the speed circle
def test_one_step_moves_toward_the_target_as_far_as_both_limits_allow(prev, target, v_max, dv):
    assume(math.hypot(*prev) <= v_max)
    got = within_limits(target[None, :], prev, v_max, dv)[0]
    want = _brute_step(prev, target, v_max, dv)
    step = math.hypot(*(target - prev))
    assert np.allclose(got, want, rtol=0.0, atol=2e-4 * step + 1e-12)
    assert math.hypot(*got) <= v_max + 1e-12 and math.hypot(*(got - prev)) <= dv + 1e-12
    if math.hypot(*target) <= v_max and step <= dv:
        assert np.array_equal(got, target)  # feasible: unchanged


def test_known_plans_are_limited_step_by_step():
    v_max, dv = 1.5, 0.3
    # the change limit: 0.3 m/s per step toward (2, 0), then the speed limit at 1.5
    plan = np.array([[2.0, 0.0], [2.0, 0.0], [2.0, 0.0]])
    got = within_limits(plan, np.array([1.0, 0.0]), v_max, dv)
    np.testing.assert_allclose(got, [[1.3, 0.0], [1.5, 0.0], [1.5, 0.0]], rtol=0, atol=1e-12)
    # the speed limit along the segment: (1.4, 0) -> (1.4, 0.8) stops on the speed circle
    got = within_limits(np.array([[1.4, 0.8]]), np.array([1.4, 0.0]), v_max, 1.0)
    np.testing.assert_allclose(got, [[1.4, math.sqrt(1.5**2 - 1.4**2)]], rtol=0, atol=1e-12)
    # a measured v0 above the speed limit: the held velocity is pulled onto the circle
    got = within_limits(np.array([[2.0, 0.0], [2.0, 0.0]]), np.array([2.0, 0.0]), v_max, 0.15)
    np.testing.assert_allclose(got, [[1.5, 0.0], [1.5, 0.0]], rtol=0, atol=1e-12)
    # the input is not changed in place
    assert np.array_equal(plan, [[2.0, 0.0]] * 3)


def test_shifted_plan_drops_the_first_and_repeats_the_last():
    plan = np.array([[1.0, 0.0], [2.0, 0.5], [3.0, 1.0]])
    np.testing.assert_array_equal(shifted_plan(plan), [[2.0, 0.5], [3.0, 1.0], [3.0, 1.0]])


def test_braking_plan_slows_by_dv_per_step_along_the_velocity():
    got = braking_plan(np.array([0.6, 0.8]), 0.3, 5)  # speed 1 along (0.6, 0.8)
    speeds = np.array([0.7, 0.4, 0.1, 0.0, 0.0])
    np.testing.assert_allclose(got, speeds[:, None] * [0.6, 0.8], rtol=0, atol=1e-12)
    assert braking_plan(np.zeros(2), 0.3, 4).shape == (4, 2)
    assert np.array_equal(braking_plan(np.zeros(2), 0.3, 4), np.zeros((4, 2)))
    assert np.array_equal(braking_plan(np.array([0.0, -0.2]), 0.3, 2), np.zeros((2, 2)))


@pytest.mark.parametrize(
    ("velocity", "reach", "brake"),
    [
        ((1.0, 0.0), 0.3, (0.7, 0.0)),
        ((0.0, -0.2), 0.3, (0.0, 0.0)),
        ((0.3, 0.4), 0.5, (0.0, 0.0)),  # reach = speed exactly: a full stop
        ((3.0, 4.0), 0.5, (0.6, 0.8)),  # above top speed 1.5: first limited to 1.5
    ],
)
def test_reachable_rows_are_current_brake_and_closest(velocity, reach, brake):
    v_max = 1.5
    rows = reachable_velocities(np.array(velocity), np.array([0.0, 1.4]), reach, v_max, 2, 8)
    assert rows.shape == (3 + 2 * 8, 2)
    v0 = np.array(velocity) * min(1.0, v_max / math.hypot(*velocity))
    np.testing.assert_allclose(rows[0], v0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[1], brake, rtol=0, atol=1e-12)
    speeds, steps = np.hypot(*rows.T), np.hypot(*(rows - v0).T)
    assert np.all(speeds <= v_max + 1e-12) and np.all(steps <= reach + 1e-12)


def test_a_measured_v0_above_the_speed_limit_is_pulled_onto_the_circle():
    v_max = 1.5
    # too fast, the plan's first velocity turns a little: the speed is limited along it
    for v0, target in (((2.0, 0.0), (1.9, 0.1)), ((0.5, 2.0), (0.5, 1.9))):
        got = within_limits(np.array([target]), np.array(v0), v_max, 0.5)[0]
        want = v_max * np.array(target) / math.hypot(*target)
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12)
    # a plan through the speed disc to beyond it: its end limited radially, not at the exit
    got = within_limits(np.array([[-1.7, 0.3]]), np.array([1.8, 0.0]), v_max, 5.0)[0]
    np.testing.assert_allclose(got, v_max * np.array([-1.7, 0.3]) / math.hypot(-1.7, 0.3))


def test_integer_plans_come_back_as_floats():
    got = within_limits(np.array([[3, 0], [3, 0]]), np.array([0, 0]), 1.5, 0.3)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, [[0.3, 0.0], [0.6, 0.0]], rtol=0.0, atol=1e-12)


def _disc_samples(v0: np.ndarray, reach: float, v_max: float) -> np.ndarray:
    """Dense samples of {|v - v0| <= reach} ∩ {|v| <= v_max}: its interior and both
    boundary circles (the brute-force check of the closest reachable velocity)."""
    rng = np.random.default_rng(0)
    r, a = reach * np.sqrt(rng.random(20_000)), rng.uniform(0.0, 2.0 * np.pi, 20_000)
    ring = np.linspace(0.0, 2.0 * np.pi, 4000, endpoint=False)
    unit = np.stack([np.cos(ring), np.sin(ring)], axis=1)
    pts = np.vstack(
        [
            v0 + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1),
            v0 + reach * unit,
            v_max * unit,
        ]
    )
    keep = (np.hypot(*pts.T) <= v_max + 1e-12) & (np.hypot(*(pts - v0).T) <= reach + 1e-12)
    return pts[keep]


@settings(max_examples=100, deadline=None)
@given(
    vector,
    st.tuples(st.floats(-4.0, 4.0), st.floats(-4.0, 4.0)).map(np.array),
    st.floats(0.05, 3.5),
)
@example(np.array([1.0, 0.0]), np.array([3.0, 0.0]), 0.8)  # ideal beyond top speed, reachable
@example(np.array([1.0, 0.0]), np.array([0.0, 3.0]), 0.5)  # beyond both: a corner
@example(np.array([1.2, 0.0]), np.array([3.0, 3.0]), 0.5)  # a corner, |v0| != 1
@example(np.array([0.8, 0.0]), np.array([3.0, 3.0]), 1.0)  # a corner, |v0| < 1
@example(np.array([0.0, -1.3]), np.array([2.0, -2.0]), 0.4)  # the other corner
@example(np.array([0.0, 0.0]), np.array([0.0, -2.5]), 2.0)  # on the speed circle's ray
def test_closest_reachable_to_any_ideal_beats_dense_sampling(v0, ideal, reach):
    """The ideal anywhere, inside or beyond top speed, reachable or not."""
    v_max = 1.5
    assume(math.hypot(*v0) <= v_max)
    closest = reachable_velocities(v0, ideal, reach, v_max, 2, 4)[2]
    assert math.hypot(*closest) <= v_max + 1e-9
    assert math.hypot(*(closest - v0)) <= reach + 1e-9
    samples = _disc_samples(v0, reach, v_max)
    best = np.hypot(*(samples - ideal).T).min()
    assert math.hypot(*(closest - ideal)) <= best + 1e-9


def _rotated(p: tuple[float, float], degrees: float) -> np.ndarray:
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def _corner(v0: np.ndarray, ideal: np.ndarray, reach: float, v_max: float) -> np.ndarray:
    """The crossing of |v| = v_max and |v - v0| = reach nearer to ``ideal``, by rotating
    into the frame where v0 lies on +x (crossings at (a, ±h)) and back."""
    d, phi = math.hypot(*v0), math.atan2(v0[1], v0[0])
    a = (v_max**2 - reach**2 + d**2) / (2.0 * d)
    h = math.sqrt(v_max**2 - a**2)
    both = [_rotated((a, h), math.degrees(phi)), _rotated((a, -h), math.degrees(phi))]
    return min(both, key=lambda c: math.hypot(*(c - ideal)))


@pytest.mark.parametrize(
    ("v0", "ideal"),
    [
        (_rotated((1.2, 0.0), 30.0), _rotated((3.0, 3.0), 30.0)),  # v0 off the axes, +h side
        (_rotated((1.2, 0.0), 30.0), _rotated((3.0, -3.0), 30.0)),  # the -h side
        (np.array([0.0, 1.2]), np.array([-3.0, 3.0])),  # v0 along +y; on_speed is 0.14 off in y
        (np.array([0.0, 1.4]), np.array([1.078, 2.8])),  # on_speed 0.54 away, 0.0002 in y
        (np.array([0.0, -1.3]), np.array([-2.0, -3.0])),  # along -y, the second crossing
    ],
)
def test_an_ideal_beyond_both_circles_takes_the_nearer_crossing(v0, ideal):
    reach, v_max = 0.5, 1.5
    closest = reachable_velocities(v0, ideal, reach, v_max, 2, 4)[2]
    assert math.hypot(*closest) == pytest.approx(v_max, abs=1e-12)
    assert math.hypot(*(closest - v0)) == pytest.approx(reach, abs=1e-12)
    np.testing.assert_allclose(closest, _corner(v0, ideal, reach, v_max), rtol=0, atol=1e-12)
    samples = _disc_samples(v0, reach, v_max)
    assert math.hypot(*(closest - ideal)) <= np.hypot(*(samples - ideal).T).min() + 1e-9


def test_a_candidate_within_the_slack_of_a_circle_is_taken_as_it_is():
    """``_closest_reachable`` accepts a candidate up to slack = 1e-12 (1 + v_max + reach)
    [m/s] outside either circle unchanged, bit for bit, and projects one beyond it."""
    reach, v_max = 0.5, 1.5
    slack = 1e-12 * (1.0 + v_max + reach)
    # the reach circle, around v0 = 0: exactly at reach + slack (the bound itself) is kept
    at = np.array([reach + slack, 0.0])
    assert np.array_equal(reachable_velocities(np.zeros(2), at, reach, v_max, 1, 3)[2], at)
    beyond = np.array([reach + 3.5e-12, 0.0])  # 0.5e-12 beyond the slack
    got = reachable_velocities(np.zeros(2), beyond, reach, v_max, 1, 3)[2]
    assert got[0] != beyond[0] and abs(got[0] - reach) <= 1e-15 and got[1] == 0.0
    # the speed circle, v0 = (1.2, 0) well within reach: v_max + slack is kept
    v0 = np.array([1.2, 0.0])
    at = np.array([v_max + slack, 0.0])
    assert np.array_equal(reachable_velocities(v0, at, reach, v_max, 1, 3)[2], at)


@pytest.mark.parametrize(
    ("v0", "ideal", "reach", "onto"),
    [  # found by a random search: here the crossing's own formula rounds differently
        ((-1.009030250172122, 0.5113238567670011), (-2.099183556586942, -0.43161898744862814),
         0.645661742304361, "reach"),
        ((-0.0435174734942769, 1.4396398689362482), (0.13107750290352585, 3.446009323980414),
         0.11670663912337546, "speed"),
    ],
)  # fmt: skip
def test_a_projection_landing_on_the_other_circle_is_taken_bit_for_bit(v0, ideal, reach, onto):
    """The ideal's projection on one circle that lies on the other (a crossing, to
    rounding) is returned as projected, not recomputed as a crossing."""
    v_max = 1.5
    v0, ideal = np.array(v0), np.array(ideal)
    if onto == "reach":  # projected on the reach circle, then limited radially
        d0 = ideal - v0
        p = v0 + d0 * (reach / math.hypot(*d0))
        want = p * min(1.0, v_max / math.hypot(*p))
    else:  # projected radially on the speed circle
        want = ideal * (v_max / math.hypot(*ideal))
    assert math.hypot(*want) == pytest.approx(v_max, abs=1e-12)
    assert math.hypot(*(want - v0)) == pytest.approx(reach, abs=1e-12)
    got = reachable_velocities(v0, ideal, reach, v_max, 1, 3)[2]
    assert np.array_equal(got, want)


def test_the_brake_row_is_plus_zero_when_the_reach_covers_the_speed():
    rows = reachable_velocities(np.array([-0.5, 0.0]), np.zeros(2), 0.5, 1.5, 1, 3)
    assert np.array_equal(rows[1], [0.0, 0.0]) and not np.signbit(rows[1]).any()
    rows = reachable_velocities(np.array([-0.5, 0.0]), np.zeros(2), 0.25, 1.5, 1, 3)
    assert np.array_equal(rows[1], [-0.25, 0.0])


@pytest.mark.parametrize(
    ("velocity", "ideal"),
    [
        ((2.0, 1.0), (0.0, 1.0)),  # v0 above top speed: limited
        ((1.25, 0.0), (3.0, 0.5)),  # the ideal's radial projection on the speed circle
        ((1.25, 0.0), (1.0, 0.25)),  # a feasible ideal, as it is
    ],
)
def test_rows_do_not_depend_on_the_inputs_float_width(velocity, ideal):
    """Inputs exact in float32 give the float64 rows bit for bit, whatever their dtype."""
    want = reachable_velocities(np.array(velocity), np.array(ideal), 0.5, 1.5, 2, 4)
    assert want.dtype == np.float64
    for dtype in (np.float32, np.float16):
        got = reachable_velocities(
            np.array(velocity, dtype), np.array(ideal, dtype), 0.5, 1.5, 2, 4
        )
        assert got.dtype == np.float64 and np.array_equal(got, want)


def test_reachable_grid_defaults_to_six_rings_of_24():
    rows = reachable_velocities(np.zeros(2), np.array([1.0, 0.0]), 0.3, 1.5)
    assert rows.shape == (3 + 6 * 24, 2)
    # ring by ring from the inside, each counter-clockwise from +x (odd rings staggered)
    np.testing.assert_allclose(rows[3], [0.05, 0.0], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(rows[4], 0.05 * np.array([np.cos(np.pi / 12), np.sin(np.pi / 12)]))
    # the sixth and outermost ring is the reach circle around v0 (here 0)
    np.testing.assert_allclose(np.hypot(*rows[3 + 5 * 24 :].T), 0.3, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(*rows[3 + 4 * 24 : 3 + 5 * 24].T), 0.25, rtol=0, atol=1e-12)


def test_velocity_may_be_given_as_one_row():
    a = reachable_velocities(np.array([[1.0, 0.2]]), np.array([0.0, 1.0]), 0.3, 1.5)
    b = reachable_velocities(np.array([1.0, 0.2]), np.array([0.0, 1.0]), 0.3, 1.5)
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------------------
# VO-MPC's solver loop: statuses, retries, warm starts and its debug log
# ---------------------------------------------------------------------------------------


class _Scripted:
    """A PlanSolver that records each call's ``lam0`` and answers from a script: a plan to
    delegate to ``inner``, or an exception to raise."""

    def __init__(self, inner, script):
        self.inner, self.script, self.lam0s = inner, list(script), []

    def solve(self, params, x0, lam0):
        self.lam0s.append(lam0)
        step = self.script.pop(0)
        if step == "solve":
            return self.inner.solve(params, x0, lam0)
        raise step


def _scene_obs(k: int):
    from _scenes import Obstacle, Scene, default_spec, make_observation

    spec = default_spec()
    scene = Scene(spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((4.0, 1.0))])
    pos, vel, rad = scene.obstacle_arrays()
    p = np.array([0.1 * k, 0.0])
    return spec, make_observation(scene, p, np.array([1.0, 0.0]), pos, vel, rad)


def test_solver_loop_statuses_retries_warm_starts_and_log(caplog):
    from planners.vo_mpc import FALLBACK_SHIFTED, SolverError, VOMPCPlanner

    spec, obs = _scene_obs(0)
    # one solve per step (the script counts the calls): no extra starts
    policy = VOMPCPlanner(spec, horizon=5, extra_starts=())
    assert policy.config.warm_start_duals
    first, second = policy.solvers[0], policy.solvers[-1]
    one = _Scripted(first, ["solve", SolverError("aborted: eigen"), "solve"])
    two = _Scripted(second, [RuntimeError("casadi broke")])
    policy.solvers = (one, two)
    with caplog.at_level("DEBUG", logger="planners.vo_mpc.planner"):
        policy.act(obs)  # step 0: solved by the first solver
        assert policy.retries == 0 and policy.debug.fallback == ""
        policy.act(_scene_obs(1)[1])  # step 1: both fail, the shifted plan is the cheapest
    assert policy.retries == 1 and policy.debug.fallback == FALLBACK_SHIFTED
    assert policy.last_status == "exception: casadi broke"
    # the first solver was warm-started without duals, then with the last solve's
    assert one.lam0s[0] is None and two.lam0s[0] is not None
    assert one.lam0s[1].shape == policy.problem.ubg.shape
    assert np.array_equal(one.lam0s[1], two.lam0s[0])
    messages = [r.getMessage() for r in caplog.records]
    assert "VO-MPC solver ended without a plan at step 1: aborted: eigen" in messages
    assert "VO-MPC: retrying with solver 1 at step 1" in messages
    assert "VO-MPC solver raised at step 1: casadi broke" in messages
    (fallback,) = [m for m in messages if m.startswith("VO-MPC fallback at step 1: ")]
    assert fallback.startswith("VO-MPC fallback at step 1: shifted_plan of (penetration [m], cost)")
    for kind in ("'shifted_plan': (0.0, ", "'vo': (0.0, ", "'hold': (0.0, ", "'brake': (0.0, "):
        assert kind in fallback
    # the status of an aborted solve is its message
    policy.solvers = (one,)
    one.script = [SolverError("aborted: again")]
    policy.act(_scene_obs(2)[1])
    assert policy.last_status == "aborted: again" and policy.retries == 1
    # the episode's retries add up
    one.script, two.script = [SolverError("aborted")], [RuntimeError("broke")]
    policy.solvers = (one, two)
    policy.act(_scene_obs(3)[1])
    assert policy.retries == 2


class _Returning:
    """A PlanSolver returning the decision vectors of a script, unconverged."""

    def __init__(self, xs):
        self.xs = list(xs)

    def solve(self, params, x0, lam0):
        from planners.vo_mpc import SolverResult

        return SolverResult(self.xs.pop(0), None, "Forced_Failure", False)


def test_plans_of_the_wrong_size_or_infeasible_are_refused(caplog):
    from planners.vo_mpc import FALLBACK_VO, VOMPCPlanner

    spec, obs = _scene_obs(0)
    policy = VOMPCPlanner(spec, horizon=5)
    n_x = policy.problem.n_x
    policy.solvers = (_Returning([np.zeros(n_x + 2), np.full(n_x, 50.0)]),) * 2
    with caplog.at_level("DEBUG", logger="planners.vo_mpc.planner"):
        action = policy.act(obs)  # a finite plan of the wrong size, then an infeasible one
    assert policy.debug.fallback == FALLBACK_VO and np.all(np.abs(action) <= 1.0)
    assert policy.retries == 1 and policy.last_status == "Forced_Failure"
    messages = [r.getMessage() for r in caplog.records]
    assert "VO-MPC solver returned a non-finite plan (Forced_Failure)" in messages
    rejected = [m for m in messages if m.startswith("VO-MPC plan rejected (Forced_Failure): ")]
    assert len(rejected) == 1 and float(rejected[0].rsplit(" ", 1)[1]) > 1.0


class _Unconverged:
    """Delegates, then reports the solve as unconverged, with ``lam`` replaced."""

    def __init__(self, inner, lam):
        self.inner, self.lam, self.lam0s = inner, lam, []

    def solve(self, params, x0, lam0):
        self.lam0s.append(lam0)
        result = self.inner.solve(params, x0, lam0)
        lam = result.lam if isinstance(self.lam, str) else self.lam
        return result._replace(lam=lam, status="Maximum_Iterations_Exceeded", success=False)


@pytest.mark.parametrize("lam", ["keep", "short", "nan"])
def test_a_feasible_unconverged_iterate_is_accepted_and_bad_duals_dropped(lam, caplog):
    from planners.vo_mpc import VOMPCPlanner

    spec, obs = _scene_obs(0)
    policy = VOMPCPlanner(spec, horizon=5, extra_starts=())  # the solver counts its calls
    m = policy.problem.ubg.shape[0]
    bad = {"keep": "keep", "short": np.zeros(m - 1), "nan": np.full(m, np.nan)}[lam]
    solver = _Unconverged(policy.solvers[0], bad)
    policy.solvers = (solver,)
    with caplog.at_level("DEBUG", logger="planners.vo_mpc.planner"):
        policy.act(obs)
    assert policy.debug.fallback == "" and policy.total_fallbacks == 0
    assert policy.last_status == "Maximum_Iterations_Exceeded"
    policy.act(_scene_obs(1)[1])
    messages = [r.getMessage() for r in caplog.records]
    assert "VO-MPC: feasible iterate accepted after Maximum_Iterations_Exceeded" in messages
    # duals of the right size and finite warm-start the next solve; others are dropped
    assert (solver.lam0s[1] is not None) == (lam == "keep")


def test_a_solved_plan_is_shifted_at_most_n_minus_1_times():
    """One solve (N = 5), then a failing solver; the robot does what was planned, at top
    speed toward the goal. The shifted plan is the least bad 4 times; then it would only
    hold v_N, and ties with VO's velocity (equal plans): VO is taken, as no fifth shift
    is a candidate (with one, the tie would go to the shifted plan)."""
    from _scenes import Obstacle, Scene, default_spec, make_observation

    from planners.vo_mpc import FALLBACK_SHIFTED, FALLBACK_VO, VOMPCPlanner

    spec = default_spec()
    scene = Scene(spec, (0.0, 0.0), (20.0, 0.0), [Obstacle((60.0, 60.0))])
    pos, vel, rad = scene.obstacle_arrays()
    policy = VOMPCPlanner(spec, horizon=5)
    policy.solvers = (_Scripted(policy.solvers[0], ["solve"] + [RuntimeError("x")] * 8),)
    p, v = np.zeros(2), np.array([1.5, 0.0])
    seq = []
    for _ in range(9):
        policy.act(make_observation(scene, p, v, pos, vel, rad))
        plan = policy.debug.planned_velocities
        seq.append(policy.debug.fallback)
        p, v = p + spec.dt * plan[0], plan[0].copy()
    assert seq == ["", *[FALLBACK_SHIFTED] * 4, *[FALLBACK_VO] * 4]
    assert dict(policy.fallbacks) == {FALLBACK_SHIFTED: 4, FALLBACK_VO: 4}


class _Spy:
    """A PlanSolver that keeps the parameters and always fails."""

    params = None

    def solve(self, params, x0, lam0):
        self.params = params
        raise RuntimeError("no plan")


@pytest.mark.parametrize(
    "circle", [(3.4, 3.1, 0.3), (3.9, 1.6, 0.2)], ids=["the-wall-binds", "the-circle-binds"]
)
def test_the_vo_candidate_is_classic_vo_on_the_whole_observation(circle, caplog):
    """The fallback's VO candidate (scored in its debug log) is classic VO's velocity for
    the observation as it is: obstacles relative to the robot, the walls, the static
    circles and the planner's tau and margin."""
    import re

    from _scenes import Obstacle, Scene, default_spec, make_observation

    from planners.base import ideal_velocity
    from planners.vo import VOConfig, select_velocity
    from planners.vo_mpc import VOMPCPlanner
    from vo_gym.interface import parse_observation

    spec = default_spec()
    scene = Scene(spec, (3.0, 2.0), (8.0, 2.0), [Obstacle((4.6, 2.1), (-0.5, 0.0))])
    pos, vel, rad = scene.obstacle_arrays()
    obs = make_observation(scene, np.array([3.0, 2.0]), np.array([1.0, -0.3]), pos, vel, rad)
    obs["bounds"] = np.float32([0.0, 1.3, 10.0, 6.0])
    obs["static_circles"] = np.float32(circle)
    obs["static_mask"] = np.int8([1])
    policy = VOMPCPlanner(spec, horizon=5, tau=2.0, safety_margin=0.15, robot_model="point")
    spy = _Spy()
    policy.solvers = (spy,)
    with caplog.at_level("DEBUG", logger="planners.vo_mpc.planner"):
        policy.act(obs)
    o = parse_observation(obs)
    sel = select_velocity(
        spec,
        o.velocity,
        ideal_velocity(o, spec),
        o.obstacle_positions - o.position,
        o.obstacle_velocities,
        o.obstacle_radii,
        VOConfig(tau=2.0, safety_margin=0.15),
        position=o.position,
        bounds=o.bounds,
        static_circles=o.static_circles,
    )
    dv = spec.max_accel * policy.problem.step_dt
    plan = within_limits(np.tile(sel.velocity, (5, 1)), o.velocity, spec.max_speed, dv)
    cost = float(policy.problem.cost(plan.ravel(), spy.params))
    (line,) = [r.getMessage() for r in caplog.records if "fallback at step 0" in r.getMessage()]
    kind = "vo_least_penetrating" if sel.fallback else "vo"
    logged = re.search(rf"'{kind}': \(([-0-9.e]+), ([-0-9.e]+)\)", line)
    assert logged is not None, line
    assert float(logged[2]) == pytest.approx(round(cost, 3), abs=1e-9)
    assert float(logged[1]) == pytest.approx(
        round(policy.problem.penetration(plan, spy.params), 4), abs=1e-9
    )
