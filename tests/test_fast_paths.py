"""The step's and VO's fast paths against their plain forms, bit for bit: the batched
body setters of the world, the observation written into one buffer, clearance over
floats and VO membership without contact times. Units: metres, seconds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from envs.config import EnvConfig
from envs.sensing import _FLOAT_LOOP_MAX, Sensor, clearance
from envs.world import World
from vo_gym.geometry import in_vo, time_to_collision
from vo_gym.interface import pack_observation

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


@pytest.mark.parametrize(("h", "k", "s"), [(0, 3, 1), (3, 5, 2), (10, 10, 8), (4, 4, 1)])
def test_all_seen_observation_equals_pack_observation(h, k, s) -> None:
    rng = np.random.default_rng(h + 10 * k)
    config = EnvConfig(max_obstacles=k, max_static_circles=s)
    radii = rng.uniform(0.2, 0.6, h)
    circles = np.column_stack([rng.uniform(1, 9, (min(s, 2), 2)), np.full(min(s, 2), 0.5)])
    bounds = ((0.0, 0.0), (10.0, 8.0))
    sensor = Sensor(config, radii, rng, bounds, circles, bound=1.0e4)
    first = None
    for step in range(3):
        robot = tuple(rng.uniform(-3, 3, 10).tolist())
        goal = (7.5, 1.25)
        positions = rng.uniform(0, 10, (h, 2))
        velocities = rng.uniform(-2, 2, (h, 2))
        if step == 2 and h:
            positions[0, 0] = 3.0e4  # drove off: clipped to the bound
            velocities[-1, 1] = -math.inf
        obs = sensor.observe(robot, goal, positions, velocities)
        rows = np.column_stack([positions, velocities, radii])
        ref = pack_observation(
            robot, goal, rows, np.arange(h), obstacle_slots=k, bounds=bounds,
            static_circles=circles, static_slots=s,
        )  # fmt: skip
        for key in ("robot", "obstacles"):
            ref[key] = np.clip(ref[key], -1.0e4, 1.0e4)
        assert list(obs) == list(ref)
        for key in ref:
            assert obs[key].dtype == ref[key].dtype and obs[key].shape == ref[key].shape
            assert obs[key].tobytes() == ref[key].tobytes(), key
        if first is None:
            first = {key: value.copy() for key, value in obs.items()}
            obs["bounds"][:] = -1.0  # the caller may change what it was given
        elif step == 1:  # ... without changing the next observation
            assert obs["bounds"].tobytes() == first["bounds"].tobytes()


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


def test_world_step_refuses_obstacle_arrays_of_another_shape() -> None:
    world = World(0.4, np.full(3, 0.3), ((0.0, 0.0), (10.0, 10.0)))
    with pytest.raises(ValueError, match=r"obstacles must have shape \(3, 2\)"):
        world.step(0.1, 1, (0.0, 0.0), 0.0, np.zeros((3, 2)), np.zeros((2, 2)))
