"""GBM kinematics, wheel controller and pose integration, checked against brute force."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vo_gym.gbm import (
    ANGLE_TIE_EPS,
    GBMSpec,
    GBMState,
    WheelController,
    body_to_world,
    forward_kinematics,
    forward_twist,
    integrate_pose,
    inverse_kinematics,
    wheel_velocities,
    world_to_body,
    wrap_angle,
)

EPS = 1e-9  # tolerance on limits and exact-kinematics identities

specs = st.builds(
    GBMSpec,
    front_offset=st.floats(0.05, 1.0),
    rear_offset=st.floats(0.05, 1.0),
    radius=st.floats(0.1, 1.0),
    max_wheel_speed=st.floats(0.2, 3.0),
    max_wheel_accel=st.floats(0.2, 5.0),
    max_steer_rate=st.floats(0.5, 10.0),
)
angles = st.floats(-math.pi, math.pi).filter(lambda x: x > -math.pi)
unit = st.floats(0.0, 1.0)
dts = st.floats(0.005, 0.2)
raw_twists = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-4.0, 4.0))


def peak_wheel_speed(spec: GBMSpec, twist: np.ndarray) -> np.ndarray:
    """Largest wheel speed a twist (..., 3) needs, by direct rigid-body formulas [m/s]."""
    vx, vy, w = twist[..., 0], twist[..., 1], twist[..., 2]
    front = np.hypot(vx, vy + w * spec.front_offset)
    rear = np.hypot(vx, vy - w * spec.rear_offset)
    return np.maximum(front, rear)


def feasible(spec: GBMSpec, twist: np.ndarray, fraction: float) -> np.ndarray:
    """Scale each twist so its peak wheel speed is ``fraction`` of the limit at most."""
    peak = peak_wheel_speed(spec, twist)
    scale = np.where(
        peak > spec.max_wheel_speed, spec.max_wheel_speed / np.maximum(peak, 1e-300), 1
    )
    return twist * (scale * fraction)[..., None]


def random_state(spec: GBMSpec, values: tuple[float, ...]) -> GBMState:
    """A state within the limits from seven numbers in [0, 1]."""
    u = values
    vmax = spec.max_wheel_speed
    return GBMState(
        x=u[0],
        y=u[1],
        heading=wrap_angle(math.pi * (2 * u[2] - 1)),
        steer_front=wrap_angle(math.pi * (2 * u[3] - 1)),
        steer_rear=wrap_angle(math.pi * (2 * u[4] - 1)),
        speed_front=vmax * (2 * u[5] - 1),
        speed_rear=vmax * (2 * u[6] - 1),
    )


states_u = st.tuples(*[unit] * 7)


# ---------------------------------------------------------------------------
# Kinematics
# ---------------------------------------------------------------------------


@settings(max_examples=100, deadline=None)
@given(
    spec=specs,
    twist=hnp.arrays(
        np.float64,
        st.tuples(st.integers(1, 4), st.integers(1, 3), st.just(3)),
        elements=st.floats(-3.0, 3.0),
    ),
    fraction=unit,
)
# a wheel driven straight backwards with a -0.0 lateral component: atan2 gives -π, the
# wrap must turn it into π (front wheel: vy = ω = -0.0; rear wheel: vy = -0.0, ω = 0.0)
@example(spec=GBMSpec(), twist=np.array([[[-1.0, -0.0, -0.0], [-1.0, -0.0, 0.0]]]), fraction=0.5)
def test_forward_of_inverse_kinematics_is_identity(spec, twist, fraction):
    twist = feasible(spec, twist, fraction)
    steer, speed = inverse_kinematics(spec, twist)
    assert steer.shape == speed.shape == (*twist.shape[:-1], 2)
    assert np.all(speed <= spec.max_wheel_speed + EPS)
    assert np.all((steer > -math.pi) & (steer <= math.pi))
    np.testing.assert_allclose(forward_kinematics(spec, steer, speed), twist, atol=EPS)
    # the plain-float path agrees with the vectorized one
    for idx in np.ndindex(twist.shape[:-1]):
        (df, dr), (sf, sr) = steer[idx], speed[idx]
        np.testing.assert_allclose(forward_twist(spec, sf, df, sr, dr), twist[idx], atol=EPS)


@settings(max_examples=100, deadline=None)
@given(spec=specs, twist=hnp.arrays(np.float64, (5, 3), elements=st.floats(-3.0, 3.0)))
def test_inverse_kinematics_matches_rigid_body_point_velocity(spec, twist):
    steer, speed = inverse_kinematics(spec, twist)
    rebuilt = np.stack([speed * np.cos(steer), speed * np.sin(steer)], axis=-1)
    v3 = np.concatenate([twist[:, :2], np.zeros((5, 1))], axis=1)
    omega3 = np.zeros((5, 3))
    omega3[:, 2] = twist[:, 2]
    for i, r in enumerate([(spec.front_offset, 0.0, 0.0), (-spec.rear_offset, 0.0, 0.0)]):
        contact = v3 + np.cross(omega3, np.array(r))  # v + ω × r
        np.testing.assert_allclose(rebuilt[:, i], contact[:, :2], atol=EPS)
        np.testing.assert_allclose(wheel_velocities(spec, twist)[:, i], contact[:, :2], atol=EPS)


def test_inverse_kinematics_wraps_a_backward_wheel_to_plus_pi():
    # atan2(-0.0, x < 0) is -π: each wheel driven backwards must report +π
    steer, speed = inverse_kinematics(
        GBMSpec(), np.array([[-1.0, -0.0, -0.0], [-1.0, -0.0, 0.0], [-1.0, 0.0, 0.0]])
    )
    np.testing.assert_array_equal(steer, np.full((3, 2), math.pi))
    np.testing.assert_array_equal(speed, np.ones((3, 2)))


def test_inverse_kinematics_gives_zero_angle_to_a_wheel_at_rest():
    spec = GBMSpec(front_offset=0.2, rear_offset=0.4)
    # pivot about the rear wheel, then stand still with a negative-zero component
    steer, speed = inverse_kinematics(spec, np.array([[0.0, 0.4, 1.0], [-0.0, -0.0, 0.0]]))
    assert speed[0, 1] == 0.0 and steer[0, 1] == 0.0
    np.testing.assert_array_equal(steer[1], [0.0, 0.0])
    np.testing.assert_allclose(steer[0, 0], math.pi / 2)


@settings(max_examples=100, deadline=None)
@given(
    spec=specs,
    steer=hnp.arrays(np.float64, (4, 2), elements=st.floats(-4.0, 4.0)),
    speed=hnp.arrays(np.float64, (4, 2), elements=st.floats(-2.0, 2.0)),
)
def test_forward_kinematics_is_least_squares_when_wheels_disagree(spec, steer, speed):
    a, b = spec.front_offset, spec.rear_offset
    jacobian = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, a], [1.0, 0.0, 0.0], [0.0, 1.0, -b]])
    twist = forward_kinematics(spec, steer, speed)
    for k in range(4):
        wheels = np.array(
            [
                speed[k, 0] * math.cos(steer[k, 0]),
                speed[k, 0] * math.sin(steer[k, 0]),
                speed[k, 1] * math.cos(steer[k, 1]),
                speed[k, 1] * math.sin(steer[k, 1]),
            ]
        )
        expected = np.linalg.lstsq(jacobian, wheels, rcond=None)[0]
        np.testing.assert_allclose(twist[k], expected, atol=EPS)


@settings(max_examples=100, deadline=None)
@given(
    vec=hnp.arrays(np.float64, (6, 2), elements=st.floats(-5.0, 5.0)),
    heading=hnp.arrays(np.float64, (6,), elements=st.floats(-10.0, 10.0)),
)
def test_body_world_rotations(vec, heading):
    world = body_to_world(vec, heading)
    for k in range(6):
        c, s = math.cos(heading[k]), math.sin(heading[k])
        rotation = np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(world[k], rotation @ vec[k], atol=EPS)
        np.testing.assert_allclose(body_to_world(vec[k], heading[k]), world[k], atol=EPS)
    np.testing.assert_allclose(world_to_body(world, heading), vec, atol=EPS)


@settings(max_examples=100, deadline=None)
@given(spec=specs, u=states_u)
def test_state_world_velocity_is_the_rotated_twist(spec, u):
    state = random_state(spec, u)
    twist = np.array(state.twist(spec))
    expected = forward_kinematics(
        spec, [state.steer_front, state.steer_rear], [state.speed_front, state.speed_rear]
    )
    speed = float(np.hypot(*expected[:2]))
    if speed > spec.max_speed:  # the realised body velocity is limited to top speed (D10)
        expected[:2] *= spec.max_speed / speed
    np.testing.assert_allclose(twist, expected, atol=EPS)
    assert math.hypot(twist[0], twist[1]) <= spec.max_speed * (1.0 + 1e-12)
    np.testing.assert_allclose(
        state.world_velocity(spec), body_to_world(twist[:2], state.heading), atol=EPS
    )
    vx, vy, w = state.world_twist(spec)
    assert (vx, vy) == state.world_velocity(spec)  # one computation, the same bits
    assert w == twist[2]


@settings(max_examples=200, deadline=None)
@given(angle=st.floats(-50.0, 50.0))
@example(angle=-math.pi)
@example(angle=math.pi)
@example(angle=-0.0)
@example(angle=3 * math.pi)
@example(angle=-3 * math.pi)
def test_wrap_angle(angle):
    wrapped = wrap_angle(angle)
    assert -math.pi < wrapped <= math.pi
    turns = (angle - wrapped) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9
    if -math.pi < angle <= math.pi:
        assert wrapped == angle


# ---------------------------------------------------------------------------
# Pose integration
# ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(spec=specs, u=states_u, dt=st.floats(0.001, 1.0))
def test_integrate_pose_is_exact_for_a_constant_twist(spec, u, dt):
    state = random_state(spec, u)
    vx, vy, w = state.twist(spec)
    # brute force: trapezoid quadrature of the world velocity R(θ0 + ω t)·v over the step
    t = np.linspace(0.0, dt, 20001)
    theta = state.heading + w * t
    vel_x = np.cos(theta) * vx - np.sin(theta) * vy
    vel_y = np.sin(theta) * vx + np.cos(theta) * vy
    expected_x = state.x + np.trapezoid(vel_x, t)
    expected_y = state.y + np.trapezoid(vel_y, t)
    expected_heading = wrap_angle(state.heading + w * dt)
    out = integrate_pose(state, spec, dt)
    assert out is state
    assert state.x == pytest.approx(expected_x, abs=1e-7)
    assert state.y == pytest.approx(expected_y, abs=1e-7)
    assert abs(wrap_angle(state.heading - expected_heading)) < 1e-12


# ---------------------------------------------------------------------------
# Wheel controller
# ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    spec=specs,
    u=states_u,
    dt=dts,
    commands=st.lists(st.tuples(angles, unit, st.booleans(), st.integers(1, 30)), max_size=8),
)
def test_pure_translation_keeps_heading_exactly(spec, u, dt, commands):
    state = random_state(spec, u)
    state.steer_rear, state.speed_rear = state.steer_front, state.speed_front
    heading = state.heading
    controller = WheelController(spec)
    for direction, fraction, in_world, steps in commands:
        speed = 1.2 * fraction * spec.max_wheel_speed  # may exceed the limit, too
        vel = (speed * math.cos(direction), speed * math.sin(direction))
        for _ in range(steps):
            if in_world:
                controller.step_world(state, vel, 0.0, dt)
            else:
                controller.step(state, (*vel, 0.0), dt)
            integrate_pose(state, spec, dt)
            assert state.heading == heading
            assert state.steer_front == state.steer_rear
            assert state.speed_front == state.speed_rear


@settings(max_examples=60, deadline=None)
@given(
    spec=specs,
    u=states_u,
    dt=dts,
    commands=st.lists(
        st.tuples(raw_twists, st.integers(0, 2), st.integers(1, 20), angles, angles),
        min_size=1,
        max_size=10,
    ),
)
def test_wheels_respect_speed_accel_and_steer_rate_limits(spec, u, dt, commands):
    state = random_state(spec, u)
    controller = WheelController(spec)
    max_change = spec.max_wheel_accel * dt + EPS
    max_turn = spec.max_steer_rate * dt + EPS
    for twist, mode, steps, steer_f, steer_r in commands:
        for _ in range(steps):
            before = dataclasses.replace(state)
            if mode == 0:
                controller.step(state, twist, dt)
            elif mode == 1:
                controller.step_world(state, twist[:2], twist[2], dt)
            else:
                controller.step_wheels(state, steer_f, steer_r, twist[0], twist[1], dt)
            integrate_pose(state, spec, dt)
            for wheel in ("front", "rear"):
                speed, speed0 = getattr(state, f"speed_{wheel}"), getattr(before, f"speed_{wheel}")
                steer, steer0 = getattr(state, f"steer_{wheel}"), getattr(before, f"steer_{wheel}")
                assert abs(speed) <= spec.max_wheel_speed
                assert abs(speed - speed0) <= max_change
                assert abs(wrap_angle(steer - steer0)) <= max_turn
                assert -math.pi < steer <= math.pi


@settings(max_examples=200, deadline=None)
@given(spec=specs, u=states_u, twist=raw_twists)
# a wheel at rest asked to turn 90° + 1e-9: a tie (ANGLE_TIE_EPS), so it keeps its drive
# direction and turns the 90° + 1e-9, the other angle being 90° − 1e-9 away
@example(
    spec=GBMSpec(1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    u=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    twist=(1e-09, 0.0, 1.0),
)
def test_reversal_rule_never_turns_a_wheel_more_than_90_degrees(spec, u, twist):
    # Errors within ANGLE_TIE_EPS of ±90° are ties, settled by the drive direction, so
    # the turn may exceed 90° by ANGLE_TIE_EPS and the other angle's by twice that.
    state = random_state(spec, u)
    controller = WheelController(spec)
    targets = controller.wheel_targets(state, twist)
    wanted = feasible(spec, np.array(twist), 1.0)
    wheel_vel = wheel_velocities(spec, wanted)
    for i, wheel in enumerate(("front", "rear")):
        current = getattr(state, f"steer_{wheel}")
        steer, speed = getattr(targets, f"steer_{wheel}"), getattr(targets, f"speed_{wheel}")
        assert abs(wrap_angle(steer - current)) <= math.pi / 2 + ANGLE_TIE_EPS + EPS
        if np.hypot(*wheel_vel[i]) <= controller.stop_speed:
            assert (steer, speed) == (current, 0.0)
            continue
        # the set-point drives the wheel contact point at the commanded velocity ...
        np.testing.assert_allclose(
            [speed * math.cos(steer), speed * math.sin(steer)], wheel_vel[i], atol=EPS
        )
        # ... and of the two equivalent angles it is the nearer one
        other = wrap_angle(steer + math.pi)
        nearer = abs(wrap_angle(other - current))
        assert abs(wrap_angle(steer - current)) <= nearer + 2.0 * ANGLE_TIE_EPS + EPS


def test_reversing_the_command_reverses_the_drive_without_steering():
    spec = GBMSpec()
    state = GBMState(steer_front=0.3, steer_rear=0.3, speed_front=1.0, speed_rear=1.0)
    controller = WheelController(spec)
    cmd = (-1.5 * math.cos(0.3), -1.5 * math.sin(0.3), 0.0)
    for _ in range(100):
        controller.step(state, cmd, 0.05)
        assert state.steer_front == state.steer_rear == 0.3
    assert state.speed_front == pytest.approx(-1.5)


@pytest.mark.parametrize("speed", [1.0, -1.0])
def test_a_90_degree_tie_keeps_the_drive_direction(speed):
    state = GBMState(speed_front=speed, speed_rear=speed)
    targets = WheelController(GBMSpec()).wheel_targets(state, (0.0, 1.0, 0.0))
    assert targets.speed_front * speed > 0.0 and targets.speed_rear * speed > 0.0
    assert targets.steer_front == pytest.approx(math.copysign(math.pi / 2, speed))


@settings(max_examples=60, deadline=None)
@given(spec=specs, steer=angles, direction=angles, dt=dts)
def test_a_misaligned_wheel_waits_for_its_steering(spec, steer, direction, dt):
    state = GBMState(steer_front=steer, steer_rear=steer)
    controller = WheelController(spec)
    vmax = spec.max_wheel_speed
    cmd = (vmax * math.cos(direction), vmax * math.sin(direction), 0.0)
    for _ in range(int(math.pi / (spec.max_steer_rate * dt)) + 2):
        controller.step(state, cmd, dt)
        # angle between the wheel's rolling axis and the commanded direction, in [0, π/2]
        off_axis = abs(wrap_angle(state.steer_front - direction))
        off_axis = min(off_axis, math.pi - off_axis)
        assert abs(state.speed_front) <= vmax * math.cos(off_axis) + EPS
        # and what it does drive goes the commanded way
        along = state.speed_front * math.cos(state.steer_front - direction)
        assert along >= -EPS


@settings(max_examples=60, deadline=None)
@given(spec=specs, u=states_u, dt=dts, steps=st.integers(1, 100), tiny=raw_twists)
def test_a_wheel_at_rest_keeps_its_angle(spec, u, dt, steps, tiny):
    state = random_state(spec, u)
    state.speed_front = state.speed_rear = 0.0
    steer = (state.steer_front, state.steer_rear)
    controller = WheelController(spec)
    # zero, or a command whose wheel speeds are all below the stop threshold
    peak = float(peak_wheel_speed(spec, np.array(tiny)))
    nudge = tuple(0.5 * controller.stop_speed / peak * c for c in tiny) if peak > 0 else tiny
    for k in range(steps):
        controller.step(state, (0.0, 0.0, 0.0) if k % 2 else nudge, dt)
        assert (state.steer_front, state.steer_rear) == steer
        assert state.speed_front == state.speed_rear == 0.0


@settings(max_examples=60, deadline=None)
@given(spec=specs, u=states_u, dt=dts, w=st.floats(0.1, 2.0))
def test_stopping_wheels_keep_their_angle(spec, u, dt, w):
    state = random_state(spec, u)
    controller = WheelController(spec)
    enough = math.ceil(2 * spec.max_wheel_speed / (spec.max_wheel_accel * dt)) + 1  # to stop
    rear_steer = state.steer_rear
    # spin about the rear contact point: the rear wheel's commanded velocity is zero
    for _ in range(enough):
        controller.step(state, (0.0, w * spec.rear_offset, w), dt)
        assert state.steer_rear == rear_steer
    assert state.speed_rear == 0.0
    # then stop entirely: now the front wheel keeps whatever angle it reached
    front_steer = state.steer_front
    for _ in range(enough):
        controller.step(state, (0.0, 0.0, 0.0), dt)
        assert state.steer_front == front_steer
    assert state.speed_front == 0.0


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.5])
@pytest.mark.parametrize(
    ("spec", "dt"),
    [
        (GBMSpec(), 0.05),
        (GBMSpec(), 0.01),
        (GBMSpec(max_steer_rate=1.0, max_wheel_accel=3.0), 0.02),
        (GBMSpec(max_wheel_speed=2.0, max_wheel_accel=0.5, max_steer_rate=6.0), 0.03),
    ],
)
def test_a_90_degree_change_of_direction_takes_the_steering_time(spec, dt, heading):
    tolerance = 1e-3  # rad, "within a small angle of" the new direction
    state = GBMState(heading=heading)
    controller = WheelController(spec)
    vmax = spec.max_wheel_speed
    old = (vmax * math.cos(heading), vmax * math.sin(heading))
    new = (-vmax * math.sin(heading), vmax * math.cos(heading))
    for _ in range(int(2 * vmax / spec.max_wheel_accel / dt) + 2):  # reach full speed along old
        controller.step_world(state, old, 0.0, dt)
        integrate_pose(state, spec, dt)
    assert state.speed_front == state.speed_rear == pytest.approx(vmax)

    target = heading + math.pi / 2
    elapsed, steps = 0.0, 0
    while True:
        controller.step_world(state, new, 0.0, dt)
        integrate_pose(state, spec, dt)
        steps += 1
        elapsed = steps * dt
        vx, vy = state.world_velocity(spec)
        if math.hypot(vx, vy) > 0.0 and abs(wrap_angle(math.atan2(vy, vx) - target)) < tolerance:
            break
        assert steps < 10_000
    bound = (math.pi / 2 - tolerance) / spec.max_steer_rate
    assert elapsed >= bound
    # the wheels never stop (the tie keeps the drive direction), so no time to reaccelerate
    assert elapsed < bound + 2 * dt
    assert state.heading == heading


# ---------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(GBMSpec)])
@pytest.mark.parametrize("value", [-0.4, 0.0, math.nan, math.inf])
def test_spec_rejects_non_positive_or_non_finite_values(field, value):
    span = r"\[1e-06, inf\)" if field.startswith("max_") else r"\(0, inf\)"
    with pytest.raises(ValueError, match=rf"GBMSpec\.{field} must be in {span}"):
        GBMSpec(**{field: value})


@pytest.mark.parametrize("field", ["max_wheel_speed", "max_wheel_accel", "max_steer_rate"])
def test_spec_limits_are_at_least_a_micro_unit(field):
    assert getattr(GBMSpec(**{field: 1e-6}), field) == 1e-6
    for value in (1e-320, 5e-324, 9.99e-7):  # denormals included
        with pytest.raises(ValueError, match=rf"GBMSpec\.{field} must be in \[1e-06, inf\)"):
            GBMSpec(**{field: value})


def test_spec_negative_radius_message_names_field_and_range():
    with pytest.raises(ValueError, match=r"radius.*\(0, inf\).*-1"):
        GBMSpec(radius=-1.0)


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan, math.inf])
def test_controller_rejects_bad_dt(dt):
    with pytest.raises(ValueError, match=r"dt must be in \(0, inf\)"):
        WheelController(GBMSpec()).step(GBMState(), (1.0, 0.0, 0.0), dt)


def test_controller_rejects_bad_commands():
    controller = WheelController(GBMSpec())
    with pytest.raises(ValueError, match="twist_cmd_body must be finite"):
        controller.step(GBMState(), (math.nan, 0.0, 0.0), 0.1)
    with pytest.raises(ValueError, match="wheel targets must be finite"):
        controller.step_wheels(GBMState(), 0.0, math.inf, 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="stop_speed"):
        WheelController(GBMSpec(), stop_speed=-1.0)


def test_kinematics_reject_bad_shapes():
    spec = GBMSpec()
    with pytest.raises(ValueError, match=r"twist must have shape \(\.\.\., 3\)"):
        wheel_velocities(spec, np.zeros(2))
    with pytest.raises(ValueError, match=r"steer must have shape \(\.\.\., 2\)"):
        forward_kinematics(spec, np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="twist must be finite"):
        inverse_kinematics(spec, np.array([np.nan, 0.0, 0.0]))


# ---------------------------------------------------------------------------
# Edges pinned by mutation testing (tests/studies/mutation.py)
# ---------------------------------------------------------------------------


def test_kinematics_errors_name_the_argument():
    spec = GBMSpec()
    with pytest.raises(ValueError, match=r"^steer must be finite"):
        forward_kinematics(spec, [math.nan, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match=r"^speed must be finite"):
        forward_kinematics(spec, [0.0, 0.0], [0.0, math.inf])
    with pytest.raises(ValueError, match=r"^steer must have shape \(\.\.\., 2\), got \(4, 3\)$"):
        forward_kinematics(spec, np.zeros((4, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"^speed must have shape \(\.\.\., 2\), got \(4, 3\)$"):
        forward_kinematics(spec, np.zeros((4, 2)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"^vec must have shape \(\.\.\., 2\), got \(3,\)$"):
        body_to_world(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match=r"^vec must have shape \(\.\.\., 2\), got \(\)$"):
        world_to_body(np.float64(1.0), 0.0)


def test_wheel_controller_validates_stop_speed():
    spec = GBMSpec()
    controller = WheelController(spec, stop_speed=0.0)
    assert controller.spec is spec and controller.stop_speed == 0.0
    for bad in (-1e-9, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"^stop_speed must be (a real number )?in \[0, inf\)"):
            WheelController(spec, stop_speed=bad)


@pytest.mark.parametrize("turn", [9.9e-5, -6e-5, 2e-5])
def test_small_turn_series_matches_the_exact_arc(turn):
    # below SMALL_TURN the arc uses its Taylor series; it must agree with the closed form
    # (written without cancellation) to rounding, so a wrong coefficient shows
    spec = GBMSpec(front_offset=0.3, rear_offset=0.5)
    dt = 0.1
    state = GBMState(x=1.0, y=-2.0, heading=0.7, steer_front=0.4, steer_rear=0.4)
    vx, vy, _ = GBMState(steer_front=0.4, steer_rear=0.4, speed_front=1.2, speed_rear=1.2).twist(
        spec
    )
    # a front wheel slightly faster sideways gives the wanted yaw rate ω = turn / dt
    w = turn / dt
    front = (vx, vy + w * spec.front_offset)
    rear = (vx, vy - w * spec.rear_offset)
    state.steer_front, state.speed_front = math.atan2(front[1], front[0]), math.hypot(*front)
    state.steer_rear, state.speed_rear = math.atan2(rear[1], rear[0]), math.hypot(*rear)
    vx, vy, w = state.twist(spec)
    phi = w * dt
    assert abs(phi) < 1e-4
    sin_over_w = math.sin(phi) / w
    versin_over_w = 2.0 * math.sin(0.5 * phi) ** 2 / w
    dx = sin_over_w * vx - versin_over_w * vy
    dy = versin_over_w * vx + sin_over_w * vy
    c, s = math.cos(0.7), math.sin(0.7)
    integrate_pose(state, spec, dt)
    assert state.x - 1.0 == pytest.approx(c * dx - s * dy, rel=1e-13, abs=0.0)
    assert state.y + 2.0 == pytest.approx(s * dx + c * dy, rel=1e-13, abs=0.0)
    # the lateral drift of the arc alone (straight motion along x in the body frame)
    straight = GBMState(steer_front=0.0, steer_rear=0.0, speed_front=1.0, speed_rear=1.0)
    straight.steer_front = math.atan2(w * spec.front_offset, 1.0)
    straight.speed_front = math.hypot(1.0, w * spec.front_offset)
    straight.steer_rear = math.atan2(-w * spec.rear_offset, 1.0)
    straight.speed_rear = math.hypot(1.0, w * spec.rear_offset)
    vx, vy, w = straight.twist(spec)
    phi = w * dt
    integrate_pose(straight, spec, dt)
    expected_y = 2.0 * math.sin(0.5 * phi) ** 2 / w * vx + math.sin(phi) / w * vy
    assert straight.y == pytest.approx(expected_y, rel=1e-12, abs=0.0)


def test_step_wheels_drives_each_wheel_to_its_own_clipped_target():
    spec = GBMSpec(max_wheel_speed=1.5)
    controller = WheelController(spec)
    state = GBMState()
    for _ in range(200):
        controller.step_wheels(state, 0.3, -0.5, 1.0, -0.4, 0.05)
    assert (state.steer_front, state.steer_rear) == pytest.approx((0.3, -0.5), abs=1e-12)
    assert (state.speed_front, state.speed_rear) == pytest.approx((1.0, -0.4), abs=1e-12)
    for _ in range(200):
        controller.step_wheels(state, 0.3, -0.5, -10.0, 10.0, 0.05)
    assert (state.speed_front, state.speed_rear) == (-1.5, 1.5)


def test_a_turning_wheel_drives_at_the_speed_along_its_remaining_error():
    # no acceleration limit in one step: the new speed is target · cos(error left after turning)
    spec = GBMSpec(max_wheel_accel=100.0, max_steer_rate=1.0)
    state = GBMState()
    WheelController(spec).step_wheels(state, 1.2, -1.0, 1.0, 0.5, 0.1)
    assert (state.steer_front, state.steer_rear) == pytest.approx((0.1, -0.1), abs=1e-12)
    assert state.speed_front == pytest.approx(math.cos(1.1), abs=1e-12)
    assert state.speed_rear == pytest.approx(0.5 * math.cos(0.9), abs=1e-12)


def test_wheel_targets_at_the_stop_speed_and_at_a_ninety_degree_tie():
    spec = GBMSpec()
    controller = WheelController(spec, stop_speed=1e-3)
    state = GBMState(steer_front=0.5, steer_rear=-0.25)
    # a command exactly at stop_speed is a stop: angles held, speeds 0
    held = controller.wheel_targets(state, (1e-3, 0.0, 0.0))
    assert tuple(held) == (0.5, 0.0, -0.25, 0.0)
    # from rest, a sideways command is a ±90° tie: no flip, the wheels turn to +π/2
    tie = controller.wheel_targets(GBMState(), (0.0, 0.5, 0.0))
    assert tuple(tie) == pytest.approx((math.pi / 2, 0.5, math.pi / 2, 0.5), abs=1e-12)
