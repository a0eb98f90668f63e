"""Forecast means other than the Kalman filter's: constant velocity, ORCA and social-force
rollouts, the preferred-velocity estimate, and their choice through TrackerConfig."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from vo_gym.forecasters import (
    PreferenceEstimator,
    RobotPlan,
    SocialForceParams,
    _social_forces,
    orca_rollout,
    social_force_rollout,
)
from vo_gym.prediction import ObstacleTracker, TrackerConfig

pyrvo = pytest.importorskip("pyrvo")

DT = 0.25
RADIUS = 0.3
ROLLOUTS = ("orca", "social-force")


def _feed(tracker, positions, velocities, steps, ids=None):
    """Feed ``steps`` updates of people moving at constant ``velocities`` (H, 2) from
    ``positions`` (H, 2), noise-free; return their positions at the last update."""
    h = len(positions)
    ids = np.arange(h) if ids is None else ids
    for k in range(steps):
        p = positions + k * DT * velocities
        tracker.update(ids, np.ones(h), p, velocities, np.full(h, RADIUS))
    return positions + (steps - 1) * DT * velocities


def _head_on(offset=0.0):
    """Two people 6 m apart walking at each other at 1 m/s, ``offset`` [m] sideways."""
    return np.array([[-3.0, 0.0], [3.0, offset]]), np.array([[1.0, 0.0], [-1.0, 0.0]])


def _pair_distances(positions):
    """(N+1,) the smallest centre distance over all pairs at each step, by brute force."""
    h = positions.shape[0]
    best = np.full(positions.shape[1], np.inf)
    for i in range(h):
        for j in range(i + 1, h):
            best = np.minimum(best, np.linalg.norm(positions[i] - positions[j], axis=1))
    return best


# --- configuration ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [("forecast", "kalman", "['ca', 'cv', 'orca', 'social-force']"),
     ("preference", "goal", "['current', 'heading', 'smoothed']")],
)  # fmt: skip
def test_a_bad_choice_names_the_field_and_the_allowed_values(field, value, allowed):
    with pytest.raises(ValueError) as error:
        TrackerConfig(dt=DT, **{field: value})
    assert f"TrackerConfig.{field}" in str(error.value)
    assert allowed in str(error.value)


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_preference_time_must_be_positive_and_finite(value):
    with pytest.raises(ValueError, match=r"TrackerConfig\.preference_time"):
        TrackerConfig(dt=DT, preference_time=value)


def test_people_see_robot_must_be_a_bool():
    with pytest.raises(ValueError, match=r"TrackerConfig\.people_see_robot"):
        TrackerConfig(dt=DT, people_see_robot="yes")


def test_the_default_forecast_is_the_kalman_filters_constant_acceleration():
    assert TrackerConfig().forecast == "ca"
    default, explicit = (
        ObstacleTracker(TrackerConfig(dt=DT)),
        ObstacleTracker(
            TrackerConfig(dt=DT, forecast="ca", preference="heading", people_see_robot=True)
        ),
    )
    p, v = _head_on()
    rng = np.random.default_rng(3)
    for tracker in (default, explicit):
        for k in range(8):
            noise = np.random.default_rng(k).normal(0.0, 0.05, (2, 2))
            tracker.update(np.arange(2), np.ones(2), p + k * DT * v + noise, v, np.full(2, 0.3))
    robot = RobotPlan(np.zeros(2), rng.normal(size=(3, 2)), 0.3, DT)
    a, b = default.forecast(12), explicit.forecast(12, robot=robot)
    for name in ("positions", "velocities", "position_cov", "inflated_radii"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()


def test_robot_plan_is_checked():
    with pytest.raises(ValueError, match="at least one velocity"):
        RobotPlan(np.zeros(2), np.zeros((0, 2)), 0.3, DT)
    with pytest.raises(ValueError, match=r"RobotPlan\.dt"):
        RobotPlan(np.zeros(2), np.zeros((1, 2)), 0.3, 0.0)
    with pytest.raises(ValueError, match="position"):
        RobotPlan(np.array([np.nan, 0.0]), np.zeros((1, 2)), 0.3, DT)


# --- constant velocity ------------------------------------------------------------------


def test_constant_velocity_forecast_is_p_plus_t_v_of_the_filtered_state():
    tracker = ObstacleTracker(TrackerConfig(dt=DT, forecast="cv"))
    rng = np.random.default_rng(0)
    for _ in range(6):
        tracker.update(
            np.array([7, 3]), np.ones(2), rng.normal(size=(2, 2)), rng.normal(size=(2, 2)),
            np.full(2, 0.3),
        )  # fmt: skip
    step = 0.2
    fc = tracker.forecast(15, dt=step)
    for h, ident in enumerate(fc.ids):
        x = tracker.state(ident)[0]
        for k in range(16):
            assert np.array_equal(fc.positions[h, k], x[:2] + (step * k) * x[2:4])
            assert np.array_equal(fc.velocities[h, k], x[2:4])
    # the covariance is the Kalman filter's, whatever the means
    ca = ObstacleTracker(TrackerConfig(dt=DT))
    rng = np.random.default_rng(0)
    for _ in range(6):
        ca.update(
            np.array([7, 3]), np.ones(2), rng.normal(size=(2, 2)), rng.normal(size=(2, 2)),
            np.full(2, 0.3),
        )  # fmt: skip
    assert np.array_equal(ca.forecast(15, dt=step).position_cov, fc.position_cov)
    assert np.array_equal(ca.forecast(15, dt=step).inflated_radii, fc.inflated_radii)


def test_adaptive_calibration_scores_the_chosen_forecast():
    """Noise-free constant acceleration: the CA forecasts are exact, the CV ones miss, so
    the CV tracker learns a larger calibration ratio."""
    alphas = {}
    for model in ("ca", "cv"):
        tracker = ObstacleTracker(TrackerConfig(dt=DT, forecast=model, adaptive=True))
        for k in range(40):
            t = k * DT
            p = np.array([[0.5 * 0.4 * t * t, 0.0]])
            v = np.array([[0.4 * t, 0.0]])
            tracker.update(np.array([1]), np.ones(1), p, v, np.full(1, 0.3))
        alphas[model] = tracker.calibration[0, -1]
    assert alphas["cv"] > 10.0 * alphas["ca"]


# --- preferred velocity -----------------------------------------------------------------


@pytest.mark.parametrize("mode", ["current", "smoothed", "heading"])
def test_preferred_velocity_converges_on_a_straight_walker(mode):
    rng = np.random.default_rng(1)
    cfg = TrackerConfig(dt=DT, forecast="orca", preference=mode, position_noise=0.05)
    tracker = ObstacleTracker(cfg)
    v = np.array([0.6, -0.8])  # 1 m/s
    errors = []
    for k in range(60):
        p = np.array([1.0, 2.0]) + k * DT * v + rng.normal(0.0, 0.02, 2)
        tracker.update(np.array([5]), np.ones(1), p[None], (v + rng.normal(0.0, 0.05, 2))[None],
                       np.full(1, 0.3))  # fmt: skip
        errors.append(np.linalg.norm(tracker.preferred_velocities[0] - v))
    assert np.mean(errors[-20:]) < 0.15
    if mode != "current":  # the estimates smooth the noise out
        assert np.mean(errors[-20:]) < 0.08


def test_smoothed_and_heading_preferences_hold_through_a_swerve():
    """A walker heading along +x swerves for a second: its current velocity turns, the
    smoothed and heading estimates stay near the old direction."""
    p, turned = np.array([0.0, 0.0]), {}
    for mode in ("current", "smoothed", "heading"):
        tracker = ObstacleTracker(TrackerConfig(dt=DT, forecast="orca", preference=mode))
        p = np.zeros(2)
        for k in range(23):
            v = np.array([1.0, 0.0]) if k < 20 else np.array([0.6, 0.8])
            p = p + DT * v
            tracker.update(np.array([1]), np.ones(1), p[None], v[None], np.full(1, 0.3))
        pref = tracker.preferred_velocities[0]
        turned[mode] = math.degrees(math.atan2(pref[1], pref[0]))
    assert turned["current"] > 50.0
    assert turned["smoothed"] < 0.6 * turned["current"]
    assert turned["heading"] < 10.0


def test_preference_rows_follow_the_tracks():
    """Tracks that end and start keep their own estimates (slot re-stacking)."""
    tracker = ObstacleTracker(TrackerConfig(dt=DT, forecast="orca", preference="smoothed"))
    pa, pb = np.array([0.0, 0.0]), np.array([5.0, 5.0])
    va, vb = np.array([1.0, 0.0]), np.array([0.0, -0.5])
    p0, v = np.stack([pa, pb]), np.stack([va, vb])
    for k in range(10):
        tracker.update(np.array([1, 2]), np.ones(2), p0 + k * DT * v, v, np.full(2, 0.3))
    # track 1 vanishes, a new track 9 appears, track 2 moves to slot 1
    tracker.update(np.array([9, 2]), np.ones(2), np.array([[-4.0, 0.0], pb + 10 * DT * vb]),
                   np.array([[0.0, 0.7], vb]), np.full(2, 0.3))  # fmt: skip
    pref = tracker.preferred_velocities
    assert np.allclose(pref[0], [0.0, 0.7])
    assert np.allclose(pref[1], vb, atol=1e-3)


def test_estimator_on_its_own_starts_each_track_at_its_first_state():
    est = PreferenceEstimator("heading", DT, 1.0)
    est.select(np.array([-1]))
    est.update(np.array([[1.0, 1.0]]), np.array([[0.0, 0.0]]))
    assert np.array_equal(est.preferred(), np.zeros((1, 2)))  # no motion yet
    est.update(np.array([[1.0, 2.0]]), np.array([[0.0, 0.5]]))
    assert np.allclose(est.preferred(), [[0.0, 0.5]])


# --- rollouts ---------------------------------------------------------------------------


@pytest.mark.parametrize(("model", "offset"), [("orca", 0.0), ("orca", 0.1), ("social-force", 0.1)])
def test_two_people_walking_head_on_swerve_where_cv_collides(model, offset):
    p, v = _head_on(offset)
    cv = ObstacleTracker(TrackerConfig(dt=DT, forecast="cv"))
    crowd = ObstacleTracker(TrackerConfig(dt=DT, forecast=model))
    for tracker in (cv, crowd):
        _feed(tracker, p, v, 4)
    assert _pair_distances(cv.forecast(16).positions).min() < 2 * RADIUS
    fc = crowd.forecast(16)
    assert _pair_distances(fc.positions).min() >= 2 * RADIUS
    # they pass each other: sideways, and on past the meeting point
    assert np.abs(fc.positions[:, :, 1] - fc.positions[:, :1, 1]).max() > 0.1
    assert fc.positions[0, -1, 0] > fc.positions[1, -1, 0]


def test_exactly_head_on_social_force_people_stop_short_of_each_other():
    """The social force of a symmetric head-on pair has no sideways part: they brake."""
    p, v = _head_on(0.0)
    tracker = ObstacleTracker(TrackerConfig(dt=DT, forecast="social-force"))
    _feed(tracker, p, v, 4)
    fc = tracker.forecast(20)
    assert _pair_distances(fc.positions).min() >= 2 * RADIUS
    assert np.array_equal(fc.positions[:, :, 1], np.zeros((2, 21)))


@pytest.mark.parametrize("model", ROLLOUTS)
def test_people_who_see_the_robot_avoid_its_plan(model):
    """A person walks along +x; the robot stands on its path. Seen, it is avoided; unseen
    (or with people_see_robot off), the forecast walks through it."""
    p, v = np.array([[-3.0, 0.05]]), np.array([[1.0, 0.0]])
    robot = RobotPlan(np.array([0.0, 0.0]), np.zeros((1, 2)), 0.3, DT)
    out = {}
    for sees in (False, True):
        tracker = ObstacleTracker(TrackerConfig(dt=DT, forecast=model, people_see_robot=sees))
        _feed(tracker, p, v, 4)
        out[sees] = tracker.forecast(16, robot=robot)
        if not sees:
            assert np.array_equal(out[sees].positions, tracker.forecast(16).positions)
    gap = lambda fc: np.linalg.norm(fc.positions[0] - robot.position, axis=1).min()  # noqa: E731
    assert gap(out[False]) < 0.6
    assert gap(out[True]) >= 0.6 - 1e-6


@pytest.mark.parametrize("model", ["cv", "orca", "social-force"])
def test_forecasts_are_deterministic(model):
    def run():
        tracker = ObstacleTracker(
            TrackerConfig(dt=DT, forecast=model, adaptive=True, people_see_robot=True)
        )
        rng = np.random.default_rng(4)
        start = rng.uniform(-4.0, 4.0, (6, 2))
        vel = rng.uniform(-1.0, 1.0, (6, 2))
        _feed(tracker, start, vel, 5)
        robot = RobotPlan(np.zeros(2), rng.uniform(-1.0, 1.0, (8, 2)), 0.3, DT)
        return tracker.forecast(12, robot=robot)

    a, b = run(), run()
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert np.asarray(x).tobytes() == np.asarray(y).tobytes(), f.name


def test_an_unobstructed_person_walks_its_preferred_velocity():
    p = np.array([[0.0, 0.0]])
    pref = np.array([[0.3, 0.4]])
    for run in (orca_rollout, social_force_rollout):
        pos, vel = run(p, pref, np.array([0.3]), pref, np.array([0.5]), 8, DT)
        assert np.allclose(pos[0, -1], 8 * DT * pref[0], atol=1e-5), run.__name__
        assert np.allclose(vel[0, 1:], pref, atol=1e-5), run.__name__


def test_true_goals_are_reached_and_held():
    """For analysis: people given their goals walk to them and stop there."""
    p, goals = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    for run in (orca_rollout, social_force_rollout):
        pos, _ = run(p, np.zeros((1, 2)), np.array([0.3]), np.zeros((1, 2)), np.array([1.0]),
                     40, DT, goals=goals)  # fmt: skip
        assert np.linalg.norm(pos[0, -1] - goals[0]) < 0.05, run.__name__


def test_empty_and_zero_step_rollouts():
    for run in (orca_rollout, social_force_rollout):
        pos, vel = run(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)),
                       np.zeros(0), 5, DT)  # fmt: skip
        assert pos.shape == vel.shape == (0, 6, 2)
        one = np.array([[1.0, 2.0]])
        pos, vel = run(one, one, np.array([0.3]), one, np.array([1.0]), 0, DT)
        assert np.array_equal(pos, one[:, None]) and np.array_equal(vel, one[:, None])


# --- properties against brute force -----------------------------------------------------

_coord = st.floats(-5.0, 5.0, allow_nan=False)
_vel = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    position=st.tuples(_coord, _coord),
    plan=st.lists(st.tuples(_vel, _vel), min_size=1, max_size=6),
    plan_dt=st.sampled_from([0.1, 0.25, 0.4]),
    step=st.sampled_from([0.05, 0.1, 0.25, 0.3]),
    n=st.integers(0, 15),
)
def test_robot_plan_states_match_step_by_step_integration(position, plan, plan_dt, step, n):
    robot = RobotPlan(np.array(position), np.array(plan), 0.3, plan_dt)
    pos, vel = robot.states(n, step)
    for k in range(n + 1):
        t, here, j = k * step, np.array(position, dtype=float), 0
        # walk the plan's steps one by one up to t (the last velocity held beyond them)
        while True:
            v = np.array(plan[min(j, len(plan) - 1)], dtype=float)
            end = (j + 1) * plan_dt
            if j >= len(plan) - 1 or t < end:
                here = here + (t - j * plan_dt) * v
                break
            here, j = here + plan_dt * v, j + 1
        assert np.allclose(pos[k], here, atol=1e-9)
        if abs(t / plan_dt - round(t / plan_dt)) > 1e-6:  # on a knot either side will do
            assert np.array_equal(vel[k], v)


def _brute_force(pos, vel, radii, desired, o_pos, o_vel, o_rad, p):
    """The social force, one pair at a time (Helbing et al. 2000, eqs. 1-2)."""
    out = []
    for i in range(len(pos)):
        f = p.mass * (desired[i] - vel[i]) / p.tau
        for j in range(len(o_pos)):
            if j == i:
                continue
            diff = pos[i] - o_pos[j]
            d = math.hypot(*diff)
            n = diff / d if d > 0 else np.zeros(2)
            r = radii[i] + o_rad[j]
            t = np.array([-n[1], n[0]])
            g = max(r - d, 0.0)
            f = f + (p.a * math.exp((r - d) / p.b) + p.k * g) * n
            f = f + p.kappa * g * float(np.dot(o_vel[j] - vel[i], t)) * t
        out.append(f)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(
    h=st.integers(1, 5),
    extra=st.integers(0, 1),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.3, 4.0),
)
def test_social_forces_match_a_pair_by_pair_sum(h, extra, seed, spread):
    rng = np.random.default_rng(seed)
    m = h + extra
    pos = rng.uniform(-spread, spread, (m, 2))
    vel = rng.uniform(-1.0, 1.0, (m, 2))
    radii = rng.uniform(0.2, 0.4, m)
    desired = rng.uniform(-1.0, 1.0, (h, 2))
    p = SocialForceParams()
    fast = _social_forces(pos[:h], vel[:h], radii[:h], desired, pos, vel, radii, p)
    slow = _brute_force(pos[:h], vel[:h], radii[:h], desired, pos, vel, radii, p)
    assert np.allclose(fast, slow, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(slow).max()))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), h=st.integers(2, 4), model=st.sampled_from(ROLLOUTS))
@example(seed=187911, h=4, model="orca")
def test_rolled_out_people_never_overlap(seed, h, model):
    """People placed apart, walking toward random preferred velocities of up to 1 m/s,
    each able to walk at 1 m/s: no two of them ever overlap in the rollout (pairwise,
    every step). ORCA's guarantee needs every agent able to take its half of the
    avoidance: with each person's top speed its preferred one, a person standing almost
    still (seed 187911: 0.015 m/s) cannot, and one walking at it at 0.93 m/s came within
    0.593 m, 7 mm inside the two bodies."""
    rng = np.random.default_rng(seed)
    pos = []
    while len(pos) < h:  # rejection sampling: at least 0.2 m between bodies
        q = rng.uniform(-3.0, 3.0, 2)
        if all(np.linalg.norm(q - o) >= 2 * RADIUS + 0.2 for o in pos):
            pos.append(q)
    pos = np.array(pos)
    angle = rng.uniform(0.0, 2.0 * math.pi, h)
    speed = rng.uniform(0.0, 1.0, h)
    pref = np.stack([np.cos(angle), np.sin(angle)], axis=1) * speed[:, None]
    run = orca_rollout if model == "orca" else social_force_rollout
    out, _ = run(pos, pref, np.full(h, RADIUS), pref, np.ones(h), 16, DT)
    assert _pair_distances(out).min() >= 2 * RADIUS - 1e-4


def test_robot_plan_from_last_plan_follows_the_rest_of_it():
    plan = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    robot = RobotPlan.from_last_plan(np.zeros(2), np.array([9.0, 9.0]), plan, 0.3, DT)
    assert np.array_equal(robot.velocities, plan[1:])
    for none in (None, plan[:1]):
        held = RobotPlan.from_last_plan(np.zeros(2), np.array([0.2, 0.1]), none, 0.3, DT)
        assert np.array_equal(held.velocities, [[0.2, 0.1]])


@pytest.mark.parametrize("model", ROLLOUTS)
def test_vo_mpc_forecasts_with_the_tracker_config_it_is_given(model):
    """VO-MPC's ``tracker`` option selects the forecast; with people_see_robot the robot's
    last plan enters the rollout (the debug forecast is the tracker's own)."""
    import gymnasium as gym

    import planners
    import vo_gym  # noqa: F401

    env = gym.make("vo_gym/Crowd-v1", robot_model="holonomic", robot_visible=True)
    policy = planners.make(
        "vo-mpc", env, tracker={"forecast": model, "people_see_robot": True, "adaptive": False}
    )
    assert policy.tracker.config.forecast == model
    obs, _ = env.reset(options={"case": 0})
    policy.reset(seed=0)
    for _ in range(6):
        action = policy.act(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)
    fc = policy.debug.forecast
    people = fc.ids >= 0  # (static circles, if any, have negative ids)
    assert people.sum() == 5
    assert not np.allclose(fc.positions[people, -1], fc.positions[people, 0])  # they walk
    env.close()


@pytest.mark.parametrize("sees", [False, True])
def test_observe_keeps_the_plan_for_the_next_forecast(sees):
    from vo_gym.interface import Observation

    obs = Observation(
        position=np.array([0.0, 0.0]), velocity=np.array([0.0, 0.5]), heading=0.0,
        yaw_rate=0.0, steer=np.zeros(2), wheel_speed=np.zeros(2), goal=np.array([0.0, 4.0]),
        obstacle_ids=np.array([3], dtype=np.int64), obstacle_positions=np.array([[-2.0, 0.6]]),
        obstacle_velocities=np.array([[1.0, 0.0]]), obstacle_radii=np.array([0.3]),
    )  # fmt: skip
    plan = np.array([[0.0, 0.5], [0.0, 0.6], [0.1, 0.7]])
    cfg = TrackerConfig(dt=DT, forecast="orca", people_see_robot=sees)
    kept, given_ = ObstacleTracker(cfg), ObstacleTracker(cfg)
    kept.observe(obs, plan, 0.3)
    given_.observe(obs)
    robot = RobotPlan.from_last_plan(obs.position, obs.velocity, plan, 0.3, 0.2)
    a, b = kept.forecast(10, dt=0.2), given_.forecast(10, dt=0.2, robot=robot)
    assert np.array_equal(a.positions, b.positions)
    unseen = ObstacleTracker(dataclasses.replace(cfg, people_see_robot=False))
    unseen.observe(obs)
    assert np.array_equal(a.positions, unseen.forecast(10, dt=0.2).positions) == (not sees)
