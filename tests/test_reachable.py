"""The GBM's one-step reachable set (vo_gym.reachable) against the WheelController itself."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import vo_gym
from vo_gym.gbm import GBMSpec, GBMState, WheelController, wrap_angle
from vo_gym.interface import ControlSpec, parse_observation
from vo_gym.reachable import ANGLE_MARGIN, observed_reach, realise, translation_reach

gym.register_envs(vo_gym)

TOP_SPEED = 2.5  # [m/s] the largest max_wheel_speed drawn below
OUTER_TOL = ANGLE_MARGIN * TOP_SPEED + 1e-9
"""[m/s] How far outside R a reached velocity may end: the sector stops ANGLE_MARGIN short
of 90° from the current direction, and a command inside that band is still reached (at
up to TOP_SPEED, an arc of ANGLE_MARGIN · TOP_SPEED), plus rounding."""
INNER_TOL = 2e-6  # [m/s] a commanded speed below stop_speed (1e-6 m/s) reaches 0

specs = st.builds(
    GBMSpec,
    max_wheel_speed=st.floats(0.5, TOP_SPEED),
    max_wheel_accel=st.floats(0.3, 4.0),
    max_steer_rate=st.floats(0.3, 25.0),
)
angles = st.floats(-math.pi, math.pi)


def _state(spec: GBMSpec, heading: float, steer: float, speed_frac: float) -> GBMState:
    s = speed_frac * spec.max_wheel_speed
    return GBMState(
        heading=heading, steer_front=steer, steer_rear=steer, speed_front=s, speed_rear=s
    )


def _reach(spec: GBMSpec, state: GBMState, dt: float):
    return translation_reach(spec, state.heading, state.steer_front, state.speed_front, dt)


@settings(max_examples=300, deadline=None)
@given(
    spec=specs,
    heading=angles,
    steer=angles,
    speed_frac=st.floats(-1.0, 1.0),
    dt=st.floats(0.02, 0.3),
    cmd_angle=angles,
    cmd_frac=st.floats(0.0, 1.3),
)
def test_outer_every_simulated_end_velocity_is_in_the_set(
    spec, heading, steer, speed_frac, dt, cmd_angle, cmd_frac
):
    state = _state(spec, heading, steer, speed_frac)
    reach = _reach(spec, state, dt)
    cmd = cmd_frac * spec.max_wheel_speed * np.array((math.cos(cmd_angle), math.sin(cmd_angle)))
    WheelController(spec).step_world(state, cmd, 0.0, dt)
    end = np.array(state.world_velocity(spec))
    assert state.steer_front == state.steer_rear and state.speed_front == state.speed_rear
    assert reach.distance(end) <= OUTER_TOL


@settings(max_examples=300, deadline=None)
@given(
    spec=specs,
    heading=angles,
    steer=angles,
    speed_frac=st.floats(-1.0, 1.0),
    dt=st.floats(0.02, 0.3),
    t=st.floats(-1.0, 1.0),
    u=st.floats(0.0, 1.0),
)
def test_inner_commanding_a_point_of_the_set_reaches_it(spec, heading, steer, speed_frac, dt, t, u):
    state = _state(spec, heading, steer, speed_frac)
    reach = _reach(spec, state, dt)
    s = reach.speed_lo + u * (reach.speed_hi - reach.speed_lo)
    phi = reach.direction + t * reach.half_angle
    target = s * np.array((math.cos(phi), math.sin(phi)))
    WheelController(spec).step_world(state, target, 0.0, dt)
    assert np.hypot(*(np.array(state.world_velocity(spec)) - target)) <= INNER_TOL


@settings(max_examples=60, deadline=None)
@given(spec=specs, steer=angles, speed_frac=st.floats(-1.0, 1.0), dt=st.floats(0.02, 0.3))
# found by hypothesis: one of the 4000 commands lies 2.5e-8 rad short of 90° from the
# current direction, inside the ANGLE_MARGIN band, and is reached at 1.75 m/s: 1.75e-6 m/s
# outside R, more than the 1e-6 m/s this test allowed before
@example(
    spec=GBMSpec(max_wheel_speed=2.0, max_wheel_accel=1.0, max_steer_rate=7.0),
    steer=0.95, speed_frac=1.0, dt=0.25,
)  # fmt: skip
def test_grid_and_candidates_are_reached_and_brute_force_spans_the_set(spec, steer, speed_frac, dt):
    heading = 0.3
    start = _state(spec, heading, steer, speed_frac)
    reach = _reach(spec, start, dt)
    points = reach.candidates(np.array((2.0, -1.0)), 4, 9)
    reached, _ = realise(spec, heading, (steer, steer), (start.speed_front,) * 2, dt, points[:1])
    assert np.allclose(reached[0], points[0], atol=INNER_TOL)  # row 0: holding is exact
    for p in points:
        state = _state(spec, heading, steer, speed_frac)
        WheelController(spec).step_world(state, p, 0.0, dt)
        assert np.hypot(*(np.array(state.world_velocity(spec)) - p)) <= INNER_TOL
    # brute force: 4000 random commands (up to 1.3 x top speed) end inside, and their
    # wheel states span the set's angle and speed intervals (to 10%): the set is no larger
    # than what is reached
    rng = np.random.default_rng(0)
    ang = rng.uniform(-math.pi, math.pi, 4000)
    mag = 1.3 * spec.max_wheel_speed * np.sqrt(rng.uniform(0.0, 1.0, 4000))  # beyond: scaled
    ends, turns, speeds = [], [], []
    for a, m in zip(ang, mag, strict=True):
        state = _state(spec, heading, steer, speed_frac)
        WheelController(spec).step_world(state, (m * math.cos(a), m * math.sin(a)), 0.0, dt)
        ends.append(state.world_velocity(spec))
        turns.append(wrap_angle(state.steer_front - steer))
        speeds.append(state.speed_front)
    assert reach.contains(np.array(ends), OUTER_TOL).all()
    assert max(np.abs(turns)) >= 0.9 * reach.half_angle
    width = reach.speed_hi - reach.speed_lo
    assert min(speeds) <= reach.speed_lo + 0.1 * width
    assert max(speeds) >= reach.speed_hi - 0.1 * width


@settings(max_examples=200, deadline=None)
@given(
    steer=angles,
    speed_frac=st.floats(-1.0, 1.0),
    tx=st.floats(-3.0, 3.0),
    ty=st.floats(-3.0, 3.0),
)
def test_closest_point_matches_a_dense_brute_force_search(steer, speed_frac, tx, ty):
    spec = GBMSpec()
    reach = _reach(spec, _state(spec, 0.0, steer, speed_frac), 0.1)
    target = np.array((tx, ty))
    best = reach.closest(target)
    dense = reach.grid(201, 201)
    brute = np.min(np.linalg.norm(dense - target, axis=1))
    assert reach.contains(best, 1e-12)
    assert math.dist(best, target) <= brute + 1e-12
    assert math.dist(best, target) >= brute - 0.01  # the dense grid is 0.0015 m/s apart


def test_sharp_turn_figure_of_issue_19():
    """90° change of direction at 1.5 m/s: the GBM (3 rad/s steering) gets there in 0.6 s,
    its speed dipping to 1.17 m/s; the point-mass model's |Δv| = 1.5·√2 m/s takes 1.41 s."""
    spec, dt = GBMSpec(), 0.1
    new = np.array((0.0, 1.5))
    vel, _ = realise(spec, 0.0, (0.0, 0.0), (1.5, 1.5), dt, np.tile(new, (20, 1)))
    arrived = np.flatnonzero(np.linalg.norm(vel - new, axis=1) <= 1e-9)
    assert (arrived[0] + 1) * dt == pytest.approx(0.6)
    assert np.linalg.norm(vel, axis=1).min() == pytest.approx(1.175, abs=1e-3)
    point_time = math.hypot(1.5, 1.5) / spec.max_wheel_accel
    assert point_time == pytest.approx(1.414, abs=1e-3)


def test_at_rest_the_set_is_narrow_at_speed_wide():
    spec = GBMSpec()
    rest = translation_reach(spec, 0.0, 0.0, 0.0, 0.1)
    assert (rest.speed_lo, rest.speed_hi) == pytest.approx((-0.15, 0.15))
    assert not rest.contains(np.array((0.0, 0.1)))  # sideways needs steering first
    assert rest.contains(np.array((-0.1, 0.0)))  # reversing the drive does not
    fast = translation_reach(spec, 0.0, 0.0, 1.5, 0.1)
    lateral = 1.5 * math.sin(0.3)
    assert fast.contains(np.array((1.5 * math.cos(0.3), lateral)))
    assert lateral > 2.0 * spec.max_wheel_accel * 0.1  # wider than the point-mass disc


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="dt"):
        translation_reach(GBMSpec(), 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="speed"):
        translation_reach(GBMSpec(), 0.0, 0.0, 3.0, 0.1)
    with pytest.raises(ValueError, match="heading"):
        translation_reach(GBMSpec(), math.nan, 0.0, 0.0, 0.1)


@pytest.mark.parametrize("env_id", ["vo_gym/SCurve-v1", "vo_gym/Crossing-v1"])
def test_env_velocity_steps_stay_in_the_observed_set(env_id):
    """In the env, the next observed velocity is in the set built from the observation,
    and a commanded point of the set is what the robot does (float32 observations)."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=4)
    unwrapped = env.unwrapped
    spec: ControlSpec = unwrapped.control_spec
    rng = np.random.default_rng(4)
    for k in range(60):
        o = parse_observation(obs)
        assert o.steer[0] == o.steer[1] and o.wheel_speed[0] == o.wheel_speed[1]
        reach = observed_reach(o, spec)
        if k % 2:
            pts = reach.grid(3, 5)
            cmd = pts[rng.integers(len(pts))]
        else:
            cmd = rng.uniform(-1.0, 1.0, 2) * spec.max_speed
        action = np.clip(cmd / spec.max_speed, -1.0, 1.0).astype(np.float32)
        commanded = action.astype(np.float64) * spec.max_speed
        obs, _, term, trunc, _ = env.step(action)
        after = parse_observation(obs).velocity
        assert reach.distance(after) <= 1e-5
        if k % 2 and np.hypot(*commanded) <= spec.max_speed:
            assert np.hypot(*(after - commanded)) <= 1e-5
        if term or trunc:
            break
    env.close()
