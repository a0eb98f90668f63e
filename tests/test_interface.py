"""The observation contract's map keys (bounds, static circles) and the ControlSpec."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vo_gym.gbm import GBMSpec
from vo_gym.interface import (
    OBSTACLE_FIELDS,
    ROBOT_FIELDS,
    STATIC_FIELDS,
    ControlSpec,
    pack_observation,
    parse_observation,
)

finite32 = st.floats(-1.0e3, 1.0e3, width=32)


@st.composite
def mapped_scenes(draw: st.DrawFn) -> tuple:
    """(robot, goal, obstacle rows, ids, K, bounds, static rows, S), float32-exact."""
    k = draw(st.integers(1, 6))
    m = draw(st.integers(0, k))
    s = draw(st.integers(1, 6))
    n = draw(st.integers(0, s))
    robot = draw(st.lists(finite32, min_size=len(ROBOT_FIELDS), max_size=len(ROBOT_FIELDS)))
    goal = draw(st.lists(finite32, min_size=2, max_size=2))
    cells = draw(st.lists(finite32, min_size=5 * m, max_size=5 * m))
    ids = draw(st.lists(st.integers(0, 2**31 - 1), min_size=m, max_size=m, unique=True))
    x = sorted(draw(st.lists(finite32, min_size=2, max_size=2)))
    y = sorted(draw(st.lists(finite32, min_size=2, max_size=2)))
    static = draw(st.lists(finite32, min_size=3 * n, max_size=3 * n))
    return (
        np.array(robot),
        np.array(goal),
        np.array(cells, dtype=np.float64).reshape(m, len(OBSTACLE_FIELDS)),
        np.array(ids, dtype=np.int64),
        k,
        ((x[0], y[0]), (x[1], y[1])),
        np.array(static, dtype=np.float64).reshape(n, len(STATIC_FIELDS)),
        s,
    )


@settings(max_examples=200, deadline=None)
@given(scene=mapped_scenes())
def test_parse_inverts_pack_with_bounds_and_static_circles(scene: tuple) -> None:
    robot, goal, rows, ids, k, bounds, static, s = scene
    obs = pack_observation(
        robot,
        goal,
        rows,
        ids,
        obstacle_slots=k,
        bounds=bounds,
        static_circles=static,
        static_slots=s,
    )
    assert obs["bounds"].shape == (4,) and obs["bounds"].dtype == np.float32
    assert obs["static_circles"].shape == (3 * s,) and obs["static_circles"].dtype == np.float32
    assert obs["static_mask"].shape == (s,) and obs["static_mask"].dtype == np.int8
    assert obs["static_mask"].sum() == len(static)
    np.testing.assert_array_equal(obs["static_circles"][3 * len(static) :], 0.0)
    o = parse_observation(obs)
    (x0, y0), (x1, y1) = bounds
    np.testing.assert_array_equal(o.bounds, (x0, y0, x1, y1))
    np.testing.assert_array_equal(o.static_circles, static)
    np.testing.assert_array_equal(o.obstacle_ids, ids)
    np.testing.assert_array_equal(o.obstacle_positions, rows[:, 0:2])
    # and back again: pack(parse(obs)) == obs
    again = pack_observation(
        (*o.position, *o.velocity, o.heading, o.yaw_rate, *o.steer, *o.wheel_speed),
        o.goal,
        np.column_stack((o.obstacle_positions, o.obstacle_velocities, o.obstacle_radii)),
        o.obstacle_ids,
        obstacle_slots=k,
        bounds=o.bounds,
        static_circles=o.static_circles,
        static_slots=s,
    )
    assert again.keys() == obs.keys()
    for key in obs:
        np.testing.assert_array_equal(again[key], obs[key])
        assert again[key].dtype == obs[key].dtype


def test_observation_without_map_keys_is_unbounded_and_has_no_static_circles() -> None:
    # what older code builds: only the five original keys
    obs = pack_observation(np.zeros(10), (1.0, 2.0), np.zeros((1, 5)), [0], obstacle_slots=2)
    assert set(obs) == {"robot", "goal", "obstacles", "obstacle_mask", "obstacle_id"}
    o = parse_observation(obs)
    np.testing.assert_array_equal(o.bounds, (-math.inf, -math.inf, math.inf, math.inf))
    assert o.static_circles.shape == (0, 3)
    # a hand-written dict without them reads the same
    hand = {key: obs[key] for key in ("robot", "goal", "obstacles", "obstacle_mask", "obstacle_id")}
    o = parse_observation(hand)
    assert np.all(np.isinf(o.bounds)) and o.static_circles.shape == (0, 3)


def test_bounds_alone_and_statics_alone() -> None:
    base = {"robot": np.zeros(10), "goal": np.zeros(2), "obstacles": [], "ids": []}
    only_bounds = pack_observation(**base, obstacle_slots=1, bounds=((-1, -2), (3, 4)))
    assert "bounds" in only_bounds and "static_mask" not in only_bounds
    np.testing.assert_array_equal(parse_observation(only_bounds).bounds, (-1, -2, 3, 4))
    empty_statics = pack_observation(**base, obstacle_slots=1, static_slots=3)
    assert "bounds" not in empty_statics
    np.testing.assert_array_equal(empty_statics["static_circles"], np.zeros(9))
    np.testing.assert_array_equal(empty_statics["static_mask"], np.zeros(3))
    o = parse_observation(empty_statics)
    assert o.static_circles.shape == (0, 3) and np.all(np.isinf(o.bounds))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"static_circles": np.zeros((3, 3)), "static_slots": 2}, "N <= static_slots"),
        ({"static_circles": np.zeros((1, 3))}, "N <= static_slots = 0"),
        ({"static_circles": np.zeros((1, 2)), "static_slots": 2}, "static_circles must have"),
        ({"bounds": (0.0, 0.0, 1.0)}, "bounds must be"),
        ({"bounds": ((1.0, 0.0), (0.0, 1.0))}, "xmin <= xmax"),
        ({"bounds": ((0.0, math.nan), (1.0, 1.0))}, "bounds must be"),
    ],
)
def test_pack_observation_rejects_bad_map(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        pack_observation(np.zeros(10), np.zeros(2), [], [], obstacle_slots=1, **kwargs)


def test_parse_observation_rejects_half_a_static_pair_and_bad_shapes() -> None:
    obs = pack_observation(
        np.zeros(10),
        np.zeros(2),
        [],
        [],
        obstacle_slots=1,
        bounds=((0, 0), (1, 1)),
        static_circles=[[0.5, 0.5, 0.1]],
        static_slots=2,
    )
    with pytest.raises(KeyError, match="static_mask"):
        parse_observation({k: v for k, v in obs.items() if k != "static_mask"})
    with pytest.raises(ValueError, match="static_circles"):
        parse_observation({**obs, "static_circles": np.zeros(5, np.float32)})
    with pytest.raises(ValueError, match="bounds"):
        parse_observation({**obs, "bounds": np.zeros(3, np.float32)})


def test_control_spec_declares_sensor_noise() -> None:
    spec = ControlSpec(GBMSpec(), dt=0.1)
    assert (spec.position_noise, spec.velocity_noise) == (0.0, 0.0)
    spec = ControlSpec(GBMSpec(), dt=0.1, position_noise=0.05, velocity_noise=0.1)
    assert (spec.position_noise, spec.velocity_noise) == (0.05, 0.1)
