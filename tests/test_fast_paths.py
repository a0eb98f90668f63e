"""The step's, VO's and the RL encoder's fast paths against their plain forms, bit for
bit: the batched body setters of the world, the observation written into one buffer,
clearance over floats, VO membership without contact times, the GBM wheel controller
written out in one function, the reward's weighted sum without hashing the weights, the
float-array action check, the motion models' closed forms evaluated in place and the
encoder's obstacle rows computed at once. Units: metres, seconds, radians."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from envs.base import Layout, VoGymEnv
from envs.checks import action_floats
from envs.config import EnvConfig, RewardWeights
from envs.motion import ConstantVelocity, SCurve
from envs.rewards import reward_terms, weighted_sum
from envs.scenarios.crossing import CrossingEnv
from envs.sensing import _FLOAT_LOOP_MAX, Sensor, clearance
from envs.world import World
from vo_gym.encoding import EncoderConfig, ObservationEncoder
from vo_gym.gbm import GBMSpec, GBMState, WheelController, wrap_angle
from vo_gym.geometry import in_vo, time_to_collision
from vo_gym.interface import ControlSpec, pack_observation, unit_to_velocity

# small integers over 4 make exact zeros, grazes and parallel motion common
coord = st.integers(-8, 8).map(lambda k: k / 4.0) | st.floats(-6.0, 6.0)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(coord, coord), min_size=1, max_size=12),
    st.lists(st.tuples(coord, coord, coord, coord, st.floats(0.0, 2.0)), min_size=1, max_size=6),
    st.floats(0.05, 5.0) | st.just(1.0),
)
@example([(0.0, 0.0)], [(1.0, 0.0, 0.0, 0.0, 1.0)], 1.0)  # at rest, touching
@example([(1.0, 0.0)], [(2.0, 0.0, 0.0, 0.0, 1.0)], 1.0)  # a graze at exactly tau
@example([(0.0, 1.0)], [(2.0, 0.0, 0.0, 0.0, 1.0)], 1.0)  # tangent ray: disc == 0
def test_in_vo_is_time_to_collision_within_tau(velocities, obstacles, tau) -> None:
    v = np.array(velocities)
    table = np.array(obstacles)
    p_b, v_b, r = table[:, 0:2], table[:, 2:4], table[:, 4]
    p_a = np.array([0.25, -0.5])
    expected = time_to_collision(v, p_a, p_b, v_b, r) <= tau
    got = in_vo(v, p_a, p_b, v_b, r, tau)
    assert got.dtype == bool and got.shape == (len(v), len(p_b))
    np.testing.assert_array_equal(got, expected)


def _clearance_numpy(x, y, robot_radius, bounds, positions, radii, circles) -> float:
    """The plain numpy form (what clearance computed for every obstacle count)."""
    (x0, y0), (x1, y1) = bounds
    best = min(x - x0, x1 - x, y - y0, y1 - y) - robot_radius
    if radii.size:
        rx, ry = positions[:, 0] - x, positions[:, 1] - y
        best = min(best, float((np.sqrt(rx * rx + ry * ry) - radii).min()) - robot_radius)
    if circles.size:
        d = np.hypot(circles[:, 0] - x, circles[:, 1] - y) - circles[:, 2]
        best = min(best, float(d.min()) - robot_radius)
    return best


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2 * _FLOAT_LOOP_MAX),
    st.integers(0, 2**32 - 1),
    st.floats(0.1, 19.9),
    st.floats(0.1, 14.9),
)
def test_clearance_over_floats_equals_the_numpy_form(n, seed, x, y) -> None:
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-5.0, 25.0, (n, 2))
    radii = rng.uniform(0.1, 1.0, n)
    circles = np.column_stack([rng.uniform(0, 20, (2, 2)), rng.uniform(0.2, 1.0, 2)])
    bounds = ((0.0, 0.0), (20.0, 15.0))
    for c in (circles, np.zeros((0, 3))):
        got = clearance(x, y, 0.4, bounds, positions, radii, c)
        assert got == _clearance_numpy(x, y, 0.4, bounds, positions, radii, c)  # exact


def _clearance_min(x, y, robot_radius, bounds, positions, radii, circles) -> float:
    """clearance() as it was before its float loop was written out: ``min()`` over the
    list of the obstacles' distances (the plain form Sensor.clearance replaced)."""
    if not radii.size or radii.size > _FLOAT_LOOP_MAX:
        return float(_clearance_numpy(x, y, robot_radius, bounds, positions, radii, circles))
    # walls and static circles as the numpy form has them (no obstacles), then the list
    best = _clearance_numpy(x, y, robot_radius, bounds, positions[:0], radii[:0], circles)
    nearest = min(
        [
            math.sqrt((px - x) * (px - x) + (py - y) * (py - y)) - r
            for (px, py), r in zip(positions.tolist(), radii.tolist(), strict=True)
        ]
    )
    return float(min(best, nearest - robot_radius))


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2 * _FLOAT_LOOP_MAX),
    st.integers(0, 2**32 - 1),
    st.floats(-2.0, 22.0) | st.sampled_from([0.0, 20.0, 0.4]),
    st.floats(-2.0, 17.0) | st.sampled_from([0.0, 15.0, 0.4]),
    st.integers(0, 3),
    st.sampled_from([0.4, 0.25]),
    st.sampled_from([None, 0, 1, 5]),
)
def test_sensor_clearance_equals_the_function(
    n, seed, x, y, n_static, robot_radius, nan_at
) -> None:
    """Sensor.clearance (the episode's constants read once, the minimum written out) and
    clearance() against the min() form, NaN distances included (min keeps a leading NaN
    only)."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-5.0, 25.0, (n, 2))
    positions[:2] = np.reshape(((x + 0.5, y), (x, y - 0.3))[:n], (-1, 2))  # touching the robot
    if nan_at is not None and nan_at < n:
        positions[nan_at, 1] = math.nan
    radii = rng.uniform(0.1, 1.0, n)
    circles = np.column_stack([rng.uniform(0, 20, (n_static, 2)), rng.uniform(0.2, 1.0, n_static)])
    bounds = ((0.0, 0.0), (20.0, 15.0))
    config = EnvConfig(max_obstacles=max(n, 1), max_static_circles=3).replace(
        robot=GBMSpec(radius=robot_radius)
    )
    sensor = Sensor(config, radii, rng, bounds, circles, bound=1.0e4)
    got = sensor.clearance(x, y, positions)
    want = _clearance_min(x, y, robot_radius, bounds, positions, radii, circles)
    assert clearance(x, y, robot_radius, bounds, positions, radii, circles).hex() == want.hex()
    assert type(got) is float and got.hex() == want.hex()
    assert sensor.clearance(x, y, np.asfortranarray(positions)).hex() == want.hex()


@pytest.mark.parametrize(
    ("h", "k", "s", "noise"),
    [(0, 3, 1, 0.0), (3, 5, 2, 0.0), (10, 10, 8, 0.0), (4, 4, 1, 0.0), (6, 8, 3, 0.0),
     (10, 10, 2, 0.05), (5, 5, 1, 0.2)],
)  # fmt: skip
def test_all_seen_observation_equals_pack_observation(h, k, s, noise) -> None:
    rng = np.random.default_rng(h + 10 * k)
    config = EnvConfig(
        max_obstacles=k, max_static_circles=s, position_noise=noise, velocity_noise=2 * noise
    )
    radii = rng.uniform(0.2, 0.6, h)
    circles = np.column_stack([rng.uniform(1, 9, (min(s, 2), 2)), np.full(min(s, 2), 0.5)])
    bounds = ((0.0, 0.0), (10.0, 8.0))
    sensor = Sensor(config, radii, np.random.default_rng(7), bounds, circles, bound=1.0e4)
    plain = Sensor(config, radii, np.random.default_rng(7), bounds, circles, bound=1.0e4)
    assert sensor._all_seen
    plain._all_seen = False  # the general path: pack_observation, then the clip
    noise_rng = np.random.default_rng(7)  # the sensor's draws, made again here
    first = None
    for step in range(4):
        robot = tuple(rng.uniform(-3, 3, 10).tolist())
        if step == 3:
            robot = (2.0e4, *robot[1:5], -math.inf, *robot[6:])  # beyond the bound
        goal = (7.5, 1.25)
        positions = rng.uniform(0, 10, (h, 2))
        velocities = rng.uniform(-2, 2, (h, 2))
        if step == 2 and h:
            positions[0, 0] = 3.0e4  # drove off: clipped to the bound
            velocities[-1, 1] = -math.inf
        obs = sensor.observe(robot, goal, positions, velocities)
        pos, vel = positions, velocities
        if noise and h:
            pos = pos + noise_rng.normal(0.0, noise, pos.shape)
            vel = vel + noise_rng.normal(0.0, 2 * noise, vel.shape)
        rows = np.column_stack([pos, vel, radii])
        ref = pack_observation(
            robot, goal, rows, np.arange(h), obstacle_slots=k, bounds=bounds,
            static_circles=circles, static_slots=s,
        )  # fmt: skip
        for key in ("robot", "obstacles"):
            ref[key] = np.clip(ref[key], -1.0e4, 1.0e4)
        general = plain.observe(robot, goal, positions, velocities)
        for want in (ref, general):
            assert list(obs) == list(want)
            for key in want:
                assert obs[key].dtype == want[key].dtype and obs[key].shape == want[key].shape
                assert obs[key].tobytes() == want[key].tobytes(), key
        if first is None:
            first = {key: value.copy() for key, value in obs.items()}
            for value in obs.values():  # the caller may change what it was given ...
                value[:] = -1
        else:  # ... without changing the next observation
            for key in ("bounds", "obstacle_mask", "obstacle_id"):
                assert obs[key].tobytes() == first[key].tobytes(), key
        assert not np.shares_memory(obs["robot"], sensor._groups[0][0])  # a copy


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_batched_body_setters_move_the_world_as_the_per_body_setters(n, seed, substeps) -> None:
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.2, 0.6, n)
    bounds = ((0.0, 0.0), (12.0, 12.0))
    circles = np.array([[6.0, 6.0, 0.5]])
    worlds = [World(0.4, radii, bounds, circles) for _ in range(2)]
    assert worlds[0]._batch is not None
    worlds[1]._batch = None  # the per-body Chipmunk setters
    start = rng.uniform(1.0, 11.0, (n, 2))
    for w in worlds:
        w.place_robot((2.0, 2.0), 0.3)
        w.place_obstacles(start)
    now = start
    for _ in range(15):
        nxt = now + rng.uniform(-0.2, 0.2, (n, 2))
        twist = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)))
        yaw = float(rng.uniform(-1, 1))
        contacts = [w.step(0.1, substeps, twist, yaw, now, nxt) for w in worlds]
        assert contacts[0] == contacts[1]
        assert worlds[0].robot_pose == worlds[1].robot_pose
        for a, b in zip(worlds[0].obstacles, worlds[1].obstacles, strict=True):
            assert tuple(a.position) == tuple(b.position) == tuple(a.position)
            assert tuple(a.velocity) == tuple(b.velocity)
        assert tuple(worlds[0].robot.velocity) == tuple(worlds[1].robot.velocity)
        assert worlds[0].space.static_body.position == worlds[1].space.static_body.position
        now = nxt
    np.testing.assert_array_equal(
        np.array([tuple(b.position) for b in worlds[0].obstacles]), now
    )  # snapped onto the motion's positions


def _direct_and_space_step(n: int, seed: int, substeps: int) -> int:
    """Step a world through cpSpaceStep directly and a twin through pymunk's Space.step
    (obstacles sweeping about the robot), asserting the same bodies and contacts after
    every step; return the steps with a contact."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.2, 0.6, n)
    bounds = ((0.0, 0.0), (8.0, 8.0))
    circles = np.array([[4.0, 4.0, 0.5]])
    worlds = [World(0.4, radii, bounds, circles) for _ in range(2)]
    assert worlds[0]._cp_step is not None
    worlds[1]._cp_step = None  # every substep through Space.step
    start = rng.uniform(1.0, 7.0, (n, 2))
    for w in worlds:
        w.place_robot((4.0, 2.5), 0.3)
        w.place_obstacles(start)
    assert worlds[0].space._bodies_to_check  # the first step checks the new bodies
    now, touched = start, 0
    for _ in range(25):
        nxt = now + rng.uniform(-0.5, 0.5, (n, 2))
        twist = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)))
        yaw = float(rng.uniform(-1, 1))
        contacts = [list(w.step(0.1, substeps, twist, yaw, now, nxt)) for w in worlds]
        assert contacts[0] == contacts[1]
        touched += bool(contacts[0])
        assert worlds[0].robot_pose == worlds[1].robot_pose
        for a, b in zip(worlds[0].obstacles, worlds[1].obstacles, strict=True):
            assert tuple(a.position) == tuple(b.position)
            assert tuple(a.velocity) == tuple(b.velocity)
        assert tuple(worlds[0].robot.velocity) == tuple(worlds[1].robot.velocity)
        assert not worlds[0].space._bodies_to_check and not worlds[0].space._locked
        now = nxt
    return touched


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_direct_chipmunk_step_moves_the_world_as_space_step(n, seed, substeps) -> None:
    _direct_and_space_step(n, seed, substeps)


def test_direct_chipmunk_step_reports_the_contacts_of_space_step() -> None:
    """Seeds whose obstacles touch the robot in many steps (walls, obstacles, the
    static circle): the comparison above covers contacts."""
    assert _direct_and_space_step(6, 3, 4) >= 5
    assert _direct_and_space_step(12, 2, 1) >= 3


def test_world_step_refuses_obstacle_arrays_of_another_shape() -> None:
    world = World(0.4, np.full(3, 0.3), ((0.0, 0.0), (10.0, 10.0)))
    with pytest.raises(ValueError, match=r"obstacles must have shape \(3, 2\)"):
        world.step(0.1, 1, (0.0, 0.0), 0.0, np.zeros((3, 2)), np.zeros((2, 2)))


# --------------------------------------------------------------------------- GBM controller


def _same(a: float, b: float) -> bool:
    """Equal as floats, the sign of zero included (NaN never occurs here)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def _advance_wheel_plain(
    ctl: WheelController, steer: float, speed: float, target_steer: float, target_speed: float,
    dt: float,
) -> tuple[float, float]:  # fmt: skip
    """Steps 2-5 for one wheel as the controller computed them through its functions."""
    goal_steer, goal_speed = ctl._choose_target(steer, speed, target_steer, target_speed)
    error = goal_steer - steer
    max_turn = ctl.spec.max_steer_rate * dt
    turn = min(max(error, -max_turn), max_turn)
    alignment = math.cos(error - turn)
    goal_speed = goal_speed * alignment if alignment > 0.0 else 0.0
    max_change = ctl.spec.max_wheel_accel * dt
    change = min(max(goal_speed - speed, -max_change), max_change)
    vmax = ctl.spec.max_wheel_speed
    return wrap_angle(steer + turn), min(max(speed + change, -vmax), vmax)


def _step_plain(ctl: WheelController, state: GBMState, twist: tuple, dt: float) -> None:
    """WheelController.step through its functions (inverse kinematics, then each wheel)."""
    vx, vy, w = twist
    df, sf, dr, sr = ctl._ik_targets(state, vx, vy, w)
    state.steer_front, state.speed_front = _advance_wheel_plain(
        ctl, state.steer_front, state.speed_front, df, sf, dt
    )
    state.steer_rear, state.speed_rear = _advance_wheel_plain(
        ctl, state.steer_rear, state.speed_rear, dr, sr, dt
    )


half = math.pi / 2
tie = 1e-9  # the controller's ANGLE_TIE_EPS
# angles near the ±90° ties and the ±π wrap, beside arbitrary ones (also beyond ±π)
wheel_angle = st.sampled_from(
    [0.0, half, -half, half + tie, half - tie, math.pi, -math.pi, 3.5, -7.0]
) | st.floats(-10.0, 10.0)
wheel_speed = st.sampled_from([0.0, -0.0, 1e-6, -1e-6, 1.5, -1.5]) | st.floats(-3.0, 3.0)
gbm_specs = st.builds(
    GBMSpec,
    max_wheel_speed=st.floats(0.2, 3.0),
    max_wheel_accel=st.floats(0.2, 5.0),
    max_steer_rate=st.floats(0.5, 10.0),
)


@settings(max_examples=500, deadline=None)
@given(
    gbm_specs, wheel_angle, wheel_speed, wheel_angle, wheel_speed,
    st.floats(0.001, 0.5) | st.just(0.1), st.sampled_from([1e-6, 0.0, 0.5]),
)  # fmt: skip
@example(GBMSpec(), 0.0, 1.0, half, 1.0, 0.1, 1e-6)  # a 90° tie, same drive direction
@example(GBMSpec(), 0.0, -1.0, half, 1.0, 0.1, 1e-6)  # a 90° tie, reversed drive
@example(GBMSpec(), 0.3, 0.5, 2.0, 1e-6, 0.1, 1e-6)  # a command at the stop speed
@example(GBMSpec(), 3.1, 1.0, -3.1, 1.0, 0.1, 1e-6)  # the wrap at ±π
@example(GBMSpec(), -math.pi, 0.0, 1.0, 0.0, 0.1, 1e-6)  # held at -π: wrapped to +π
@example(GBMSpec(), 0.0, 1e-13 - 1.5, 0.0, 1e-13 - 1.5, 0.1, 1e-6)  # just inside -vmax
@example(GBMSpec(), 0.0, 1.5 - 1e-13, 0.0, 1.5 - 1e-13, 0.1, 1e-6)  # just inside +vmax
@example(GBMSpec(), 0.0, 0.0, 0.0, 0.15 - 1e-9, 0.1, 1e-6)  # just inside the accel limit
def test_advance_wheel_written_out_equals_the_plain_form(
    spec, steer, speed, target_steer, target_speed, dt, stop
) -> None:
    ctl = WheelController(spec, stop_speed=stop)
    got = ctl._advance_wheel(steer, speed, target_steer, target_speed, dt)
    want = _advance_wheel_plain(ctl, steer, speed, target_steer, target_speed, dt)
    assert _same(got[0], want[0]) and _same(got[1], want[1]), (got, want)


@settings(max_examples=150, deadline=None)
@given(
    gbm_specs,
    st.lists(
        st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-4.0, 4.0),
                  st.booleans()),
        min_size=1, max_size=40,
    ),
    st.floats(0.01, 0.3),
    st.floats(-math.pi, math.pi),
)  # fmt: skip
def test_controller_steps_equal_the_plain_composition(spec, commands, dt, heading) -> None:
    ctl = WheelController(spec)
    fast, plain = GBMState(heading=heading), GBMState(heading=heading)
    for vx, vy, w, in_world in commands:
        if in_world:
            ctl.step_world(fast, (vx, vy), w, dt)
            c, s = math.cos(heading), math.sin(heading)
            _step_plain(ctl, plain, (c * vx + s * vy, c * vy - s * vx, w), dt)
        else:
            ctl.step(fast, (vx, vy, w), dt)
            _step_plain(ctl, plain, (vx, vy, w), dt)
        for name in ("steer_front", "speed_front", "steer_rear", "speed_rear"):
            assert _same(getattr(fast, name), getattr(plain, name)), name


def test_controller_fast_path_refuses_what_the_plain_one_refused() -> None:
    ctl = WheelController(GBMSpec())
    for dt in (0.0, -0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"^dt must be in \(0, inf\)"):
            ctl.step_world(GBMState(), (1.0, 0.0), 0.0, dt)
    with pytest.raises(ValueError, match=r"^twist_cmd_body must be finite"):
        ctl.step_world(GBMState(), (math.inf, 0.0), 0.0, 0.1)
    state = GBMState(steer_front=0.2, speed_front=0.4)
    with pytest.raises(ValueError, match=r"^twist_cmd_body must be finite"):
        ctl.step(state, (0.0, 0.0, math.nan), 0.1)
    assert (state.steer_front, state.speed_front) == (0.2, 0.4)  # untouched


# --------------------------------------------------------------------------- reward, action


def _weighted_sum_plain(terms: dict[str, float], weights: RewardWeights) -> float:
    return float(sum(getattr(weights, name) * value for name, value in terms.items()))


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 2),
            st.floats(-2.0, 2.0), st.booleans(), st.booleans(), st.floats(0.01, 1.0),
            st.floats(0.0, 3.0), st.booleans(),
        ),
        min_size=1, max_size=12,
    )
)  # fmt: skip
def test_weighted_sum_equals_the_plain_sum_across_weights_and_orders(calls) -> None:
    weights = [
        RewardWeights(),
        RewardWeights(progress=2.0, goal=5.0, collision=-3.0, time=-0.3, smoothness=-0.01),
        RewardWeights(),  # equal to the first, another object
    ]
    for which, progress, reached, collided, dt, smooth, reverse in calls:
        terms = reward_terms(progress, reached, collided, dt, smooth)
        if reverse:  # the same names in another order: other factors
            terms = dict(reversed(terms.items()))
        got = weighted_sum(terms, weights[which])
        assert got == _weighted_sum_plain(terms, weights[which])
        assert type(got) is float
    partial = {"time": 0.1, "goal": 1.0}  # a subset of the terms
    assert weighted_sum(partial, weights[1]) == -0.3 * 0.1 + 5.0 * 1.0
    with pytest.raises(AttributeError):
        weighted_sum({"speed": 1.0}, weights[0])


def _action_floats_general(action: object, shape: tuple[int, ...]) -> list[float]:
    """action_floats by its general path (a list is never taken by the fast one)."""
    return action_floats(np.asarray(action).tolist(), shape)


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from([np.float32, np.float64]),
    st.lists(
        st.floats(allow_nan=True, allow_infinity=True, width=32) | st.just(-0.0),
        min_size=1, max_size=4,
    ),
    st.sampled_from([None, (2,), (3,), (4,)]),
)  # fmt: skip
def test_action_floats_of_float_arrays_equal_the_general_path(dtype, values, shape) -> None:
    action = np.array(values, dtype=dtype)
    shape = action.shape if shape is None else shape
    try:
        want: list[float] | str = _action_floats_general(action, shape)
    except ValueError as err:
        want = str(err).split(",")[0]
    try:
        got: list[float] | str = action_floats(action, shape)
    except ValueError as err:
        got = str(err).split(",")[0]
    if isinstance(want, str):
        assert got == want
    else:
        assert all(type(v) is float for v in got)
        assert [v.hex() for v in got] == [v.hex() for v in want]


def _apply_action_plain(env, action) -> tuple[float, float]:
    """VoGymEnv._apply_action in the velocity and twist modes as it was written: every
    entry clipped to [-1, 1] first, then the velocity and the yaw rate."""
    a = action_floats(action, env.action_space.shape)
    a = [-1.0 if x < -1.0 else (1.0 if x > 1.0 else x) for x in a]
    cfg, ep = env.config, env._episode
    vx, vy = unit_to_velocity(a[0], a[1], ep.spec.max_speed)
    yaw_rate = a[2] * cfg.max_yaw_rate if cfg.action_mode == "twist" else 0.0
    ep.controller.step_world(ep.robot, (vx, vy), yaw_rate, cfg.dt)
    return (vx, vy)


action_entry = st.sampled_from([0.0, -0.0, 1.0, -1.0, 1.5, -7.0, 1e-300]) | st.floats(-3.0, 3.0)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(["velocity", "twist"]),
    st.lists(st.tuples(action_entry, action_entry, action_entry), min_size=1, max_size=20),
)
def test_apply_action_clips_as_the_plain_form(mode, actions) -> None:
    """Only the entries used are clipped (unit_to_velocity clips the velocity's own): the
    same command and the same wheel states, bit for bit."""
    envs = [CrossingEnv(action_mode=mode) for _ in range(2)]
    for env in envs:
        env.reset(seed=3)
    width = envs[0].action_space.shape[0]
    for values in actions:
        action = np.array(values[:width], dtype=np.float64)
        got = envs[0]._apply_action(action)
        want = _apply_action_plain(envs[1], action)
        assert [v.hex() for v in got] == [v.hex() for v in want]
        fast, plain = envs[0]._episode.robot, envs[1]._episode.robot
        for name in ("steer_front", "speed_front", "steer_rear", "speed_rear"):
            assert _same(getattr(fast, name), getattr(plain, name)), name


class _Route(VoGymEnv):
    """An empty arena, a still obstacle in a corner and a route of three waypoints."""

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        return Layout(
            start=np.zeros(2),
            goal=np.array([4.0, 3.0]),
            bounds=((-2.0, -2.0), (6.0, 5.0)),
            motions=[ConstantVelocity(start=[[-1.5, -1.5]], velocity=[[0.0, 0.0]])],
            radii=np.array([0.2]),
            waypoints=np.array([[2.0, 0.0], [2.0, 3.0], [4.0, 3.0]]),
        )


def _update_route_plain(env: VoGymEnv) -> bool:
    """VoGymEnv._update_route as it was written, for every waypoint the same way."""
    cfg, ep = env.config, env._episode
    reached = ep.goal_distance() <= cfg.goal_tolerance and ep.at_final_waypoint()
    ep.advance_waypoint(max(cfg.goal_tolerance, cfg.robot.radius))
    return reached


route_coord = st.integers(-8, 24).map(lambda i: i / 4.0) | st.floats(-2.0, 6.0)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(route_coord, route_coord), min_size=1, max_size=12),
    st.sampled_from([0.25, 0.5, 0.4]),
)
@example([(2.0, 0.0), (2.0, 3.0), (4.0, 3.5), (4.25, 3.0), (4.0, 3.0), (9.0, 9.0)], 0.25)
@example([(2.0, 0.4), (2.0, 2.6), (4.4, 3.0), (4.0, 2.5), (3.75, 3.0)], 0.5)  # at the reach
def test_update_route_at_the_goal_equals_the_plain_form(points, tolerance) -> None:
    """Robot positions about the route (on and at the tolerances of its waypoints): the
    same reached flags, waypoint index, current waypoint and switch flag."""
    envs = [_Route(goal_tolerance=tolerance) for _ in range(2)]
    for env in envs:
        env.reset(seed=0)
    for x, y in points:
        for env in envs:
            env._episode.robot.x, env._episode.robot.y = x, y
        assert envs[0]._update_route() is _update_route_plain(envs[1])
        fast, plain = envs[0]._episode, envs[1]._episode
        assert (fast.waypoint_index, fast.waypoint) == (plain.waypoint_index, plain.waypoint)
        assert fast.waypoint_switched is plain.waypoint_switched


# --------------------------------------------------------------------------- motion


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1), st.floats(0.01, 0.5), st.integers(1, 30))
def test_motion_closed_forms_in_place_equal_the_plain_expressions(n, seed, dt, steps) -> None:
    rng = np.random.default_rng(seed)
    start, velocity = rng.uniform(-10, 10, (n, 2)), rng.uniform(-2, 2, (n, 2))
    cv = ConstantVelocity(start, velocity)
    sc = SCurve(
        start, rng.uniform(-4, 4, n), rng.uniform(0, 2, n), rng.uniform(0, 1, n),
        rng.uniform(0.5, 5, n), rng.uniform(-3, 3, n),
    )  # fmt: skip
    for _ in range(steps):
        cv.step(dt)
        sc.step(dt)
    t = cv.t
    assert cv.positions.tobytes() == (start + velocity * t).tobytes()
    plain = sc._base4 + sc._drift4 * t + sc._gain4 * np.sin(sc._omega4 * t + sc._shift4)
    assert sc.positions.tobytes() == np.ascontiguousarray(plain[:, :2]).tobytes()
    assert sc.velocities.tobytes() == np.ascontiguousarray(plain[:, 2:]).tobytes()
    assert not (cv.positions.flags.writeable or sc.positions.flags.writeable)


# --------------------------------------------------------------------------- RL encoder


def _obstacle_rows_plain(enc: ObservationEncoder, obs: dict) -> np.ndarray:
    """The encoder's vector as it computed the obstacle rows block by block."""
    k = enc.config.max_obstacles
    robot = np.asarray(obs["robot"], dtype=np.float64)
    table = np.asarray(obs["obstacles"], dtype=np.float64)
    out = np.zeros(enc.size)
    out[:16] = enc.encode(obs)[:16]  # the robot part (unchanged floats; checked in bits below)
    filled = np.flatnonzero(obs["obstacle_mask"])
    if filled.size:
        rows = table.reshape(k, 5)[filled]
        rel = rows[:, 0:2] - robot[0:2]
        centre = np.hypot(rel[:, 0], rel[:, 1])
        if enc.config.order == "distance":
            order = np.argsort(centre, kind="stable")
            rows, rel, centre = rows[order], rel[order], centre[order]
            place = slice(0, filled.size)
        else:
            place = filled
        inv_pos = 1.0 / enc.config.position_scale
        block = out[16:].reshape(k, 7)
        block[place, 0:2] = rel * inv_pos
        block[place, 2:4] = (rows[:, 2:4] - robot[2:4]) * (1.0 / enc.spec.max_speed)
        block[place, 4] = rows[:, 4] * (1.0 / enc.config.radius_scale)
        block[place, 5] = (centre - rows[:, 4] - enc.spec.radius) * inv_pos
        block[place, 6] = 1.0
    clip = enc.config.clip
    np.clip(out, -clip, clip, out=out)
    return out.astype(np.float32)


def _robot_part_plain(enc: ObservationEncoder, obs: dict) -> np.ndarray:
    x, y, vx, vy, heading, yaw, sf, sr, wf, wr = np.asarray(obs["robot"], float).tolist()
    gx, gy = (np.asarray(obs["goal"], float) - (x, y)).tolist()
    dist = math.hypot(gx, gy)
    ux, uy = (gx / dist, gy / dist) if dist > 1e-9 else (0.0, 0.0)
    spec, inv_pos = enc.spec, 1.0 / enc.config.position_scale
    wheel = 1.0 / spec.robot.max_wheel_speed
    part = [
        vx * (1.0 / spec.max_speed), vy * (1.0 / spec.max_speed), math.sin(heading),
        math.cos(heading), yaw * (1.0 / spec.max_yaw_rate), math.sin(sf), math.cos(sf),
        math.sin(sr), math.cos(sr), wf * wheel, wr * wheel, gx * inv_pos, gy * inv_pos,
        dist * inv_pos, ux, uy,
    ]  # fmt: skip
    clip = enc.config.clip
    return np.clip(np.array(part), -clip, clip).astype(np.float32)


ENC_SPEC = ControlSpec(GBMSpec(rear_offset=0.4), dt=0.1, max_yaw_rate=0.8, obstacle_slots=6)
# coarse coordinates make equal distances (ties of the sort) and exact clip values common
enc_coord = st.integers(-40, 40).map(lambda i: i / 2.0) | st.floats(-1.0e4, 1.0e4, width=32)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(enc_coord, enc_coord, enc_coord, enc_coord, st.floats(0.1, 2.0)),
             min_size=6, max_size=6),
    st.lists(st.booleans(), min_size=6, max_size=6),
    st.tuples(enc_coord, enc_coord), st.tuples(enc_coord, enc_coord),
    st.sampled_from(["distance", "slot"]),
    st.sampled_from([10.0, 0.75, 1.3, 1e6]),
    st.sampled_from([np.float32, np.float64]),
)  # fmt: skip
def test_encoder_rows_at_once_equal_the_plain_form(
    rows, mask, robot_xy, goal, order, clip, dtype
) -> None:
    enc = ObservationEncoder(ENC_SPEC, EncoderConfig(max_obstacles=6, order=order, clip=clip))
    robot = [*robot_xy, 0.4, -0.2, 2.5, 0.3, 0.1, -0.4, 0.8, -0.5]
    obs = {
        "robot": np.array(robot, dtype),
        "goal": np.array(goal, dtype),
        "obstacles": np.array(rows, dtype).reshape(-1),
        "obstacle_mask": np.array(mask, np.int8),
        "obstacle_id": np.arange(6, dtype=np.int32),
    }
    got = enc.encode(obs)
    assert got.dtype == np.float32 and got.shape == (enc.size,)
    assert got[:16].tobytes() == _robot_part_plain(enc, obs).tobytes()
    assert got.tobytes() == _obstacle_rows_plain(enc, obs).tobytes()


@pytest.mark.parametrize("order", ["distance", "slot"])
def test_encoder_keeps_slot_order_among_many_equal_distances(order) -> None:
    """40 filled slots on a ring of radius 2 m (ties everywhere): the stable order, which
    numpy's default sort does not keep beyond 16 entries."""
    k = 40
    spec = ControlSpec(GBMSpec(), dt=0.1, obstacle_slots=k)
    enc = ObservationEncoder(spec, EncoderConfig(max_obstacles=k, order=order))
    ring = [(2.0, 0.0), (0.0, 2.0), (-2.0, 0.0), (0.0, -2.0)]
    rows = [(*ring[i % 4], 0.0, 0.0, 0.2 + 0.01 * i) for i in range(k)]
    mask = np.ones(k, np.int8)
    mask[[3, 17]] = 0
    obs = {
        "robot": np.zeros(10, np.float32),
        "goal": np.array([5.0, 0.0], np.float32),
        "obstacles": np.array(rows, np.float32).reshape(-1),
        "obstacle_mask": mask,
        "obstacle_id": np.arange(k, dtype=np.int32),
    }
    got = enc.encode(obs)
    assert got.tobytes() == _obstacle_rows_plain(enc, obs).tobytes()
    radii = got[16:].reshape(k, 7)[:, 4]
    want = [0.2 + 0.01 * i for i in range(k) if mask[i]]
    if order == "distance":
        np.testing.assert_allclose(radii[: k - 2], want, rtol=1e-6)  # slot order kept
    else:
        assert radii[3] == radii[17] == 0.0
