"""``vo_gym/SharpTurn-v0``: the closing wall's geometry, its late reveal, and that it is solvable.

The geometry is checked against the docstring's design with independent computations: the
wall closed from the blocked side wall to its free end (brute force along its line), the
way round open and wide enough, the robot at full speed before the wall comes into range
and about 1.5 s from it then, a straight run ending on the wall.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
import vo_gym  # noqa: F401
from envs.scenarios.sharp_turn import SPACING, SharpTurnConfig, wall_count

ENV_ID = "vo_gym/SharpTurn-v0"
CFG = SharpTurnConfig()


def scene(seed: int, **make: object) -> dict:
    env = gym.make(ENV_ID, **make)
    env.reset(seed=seed)
    return env.unwrapped.world_state()


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_wall_is_drawn_as_designed(seed: int) -> None:
    s = scene(seed)
    assert np.array_equal(s["start"], (0.0, 0.0))
    d, gy = s["goal"]
    assert gy == 0.0 and CFG.distance_range[0] <= d <= CFG.distance_range[1]
    p, v, r = s["obstacle_positions"], s["obstacle_velocities"], s["obstacle_radii"]
    # one straight wall across the path, one radius, all moving together towards the robot
    assert np.all(p[:, 0] == p[0, 0])
    assert CFG.wall_distance_range[0] <= p[0, 0] <= CFG.wall_distance_range[1]
    assert np.all(r == r[0]) and CFG.radius_range[0] <= r[0] <= CFG.radius_range[1]
    assert np.all(v == v[0]) and v[0, 1] == 0.0
    assert CFG.wall_speed_range[0] <= -v[0, 0] <= CFG.wall_speed_range[1]
    (x0, y0), (x1, y1) = s["bounds"]
    assert (x0, x1) == (-3.0, d + 3.0)
    # the free end is past the line y = 0; the other end sits on the near side wall
    on_low, on_high = np.isclose(p[:, 1].min(), y0), np.isclose(p[:, 1].max(), y1)
    assert on_low != on_high  # exactly one end on a side wall
    side = 1.0 if on_low else -1.0
    end = float((side * p[:, 1]).max())
    assert CFG.overhang_range[0] <= end <= CFG.overhang_range[1]
    near, far = (y0, y1) if side > 0 else (y1, y0)
    assert CFG.side_room_range[0] <= abs(near) <= CFG.side_room_range[1]
    assert abs(far) == CFG.open_width
    # brute force: every point of the wall's line from the side wall to the end is covered
    ys = np.linspace(near, side * end, 2001)
    gap = np.abs(ys[:, None] - p[None, :, 1]).min(axis=1)
    assert gap.max() <= r[0] * SPACING / 2 + 1e-9
    # and a robot's disc cannot slip between two neighbours: their overlap is wider
    # than nothing (centres closer than 2r)
    assert np.diff(np.sort(p[:, 1])).max() < 2 * r[0]
    # the way round: from the end disc's edge to the far side wall, room for the robot
    assert abs(far) - (end + r[0]) >= 2 * s["robot_radius"] + 0.4
    assert len(r) == wall_count(abs(near) + end, r[0]) <= CFG.max_obstacles


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    a, b, c = scene(11), scene(11), scene(12)
    for key in ("goal", "obstacle_positions", "obstacle_velocities", "obstacle_radii"):
        assert np.array_equal(a[key], b[key])
    assert not np.array_equal(a["obstacle_positions"], c["obstacle_positions"])
    assert a["bounds"] == b["bounds"]


def test_both_sides_are_drawn() -> None:
    lows = set()
    for seed in range(20):
        s = scene(seed)
        lows.add(bool(np.isclose(s["obstacle_positions"][:, 1].min(), s["bounds"][0][1])))
    assert lows == {False, True}


@pytest.mark.parametrize("seed", range(6))
def test_a_straight_run_at_speed_sees_the_wall_late_and_ends_on_it(seed: int) -> None:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    assert not obs["obstacle_mask"].any()  # out of range at the start
    base = env.unwrapped
    robot_r = base.config.robot.radius
    seen = None
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        s = base.world_state()
        if seen is None and obs["obstacle_mask"].any():
            seen = s
            t_seen = s["time"]
        if terminated or truncated:
            break
    assert seen is not None and info["outcome"] == "collision"
    assert info["collision_with"].startswith("obstacle:")
    # full speed before the wall comes into range
    assert math.hypot(*seen["robot_velocity"]) == pytest.approx(1.5, abs=1e-6)
    # in range within one step's travel of sensor_range, then about 1.5 s from contact
    p, r, v = seen["obstacle_positions"], seen["obstacle_radii"], seen["obstacle_velocities"]
    gap = np.linalg.norm(p - seen["robot_position"], axis=1).min()
    closing = 1.5 - v[0, 0]
    step_travel = closing * base.config.dt
    assert CFG.sensor_range - step_travel <= gap <= CFG.sensor_range
    left = s["time"] - t_seen
    expected = (gap - r[0] - robot_r) / closing
    assert left == pytest.approx(expected, abs=base.config.dt + 1e-9)
    assert 1.2 <= left <= 1.9


def test_the_whole_wall_is_in_range_a_fifth_of_a_second_after_it_appears() -> None:
    env = gym.make(ENV_ID)
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        n = env.unwrapped.world_state()["obstacle_radii"].size
        first = None
        for k in range(200):
            obs, *_ = env.step(np.array([1.0, 0.0], np.float32))
            if obs["obstacle_mask"].any() and first is None:
                first = k
            if first is not None and k == first + 2:
                assert obs["obstacle_mask"].sum() == n, seed
                break


@pytest.mark.parametrize(
    ("make", "complaint"),
    [
        ({"wall_distance_range": (16.0, 20.0)}, "before distance_range"),
        ({"wall_distance_range": (1.2, 3.0), "radius_range": (0.9, 1.0)}, "must start above"),
        ({"overhang_range": (0.5, 9.0)}, "must end within open_width = 4 m"),
        ({"open_width": 1.0}, r"overhang_range = \(0.5, 1.2\) must end within open_width"),
        ({"overhang_range": (0.5, 2000.0)}, r"overhang_range\[1\] must be in \[0, 1000\]"),
        ({"side_room_range": (0.2, 1.0)}, "robot_radius"),
        ({"radius_range": (0.05, 0.1)}, "max_obstacles"),
        ({"wall_speed_range": (-1.0, 1.0)}, "wall_speed_range"),
        ({"open_width": math.nan}, "open_width"),
    ],
)
def test_bad_settings_are_refused_by_name(make: dict, complaint: str) -> None:
    with pytest.raises(ValueError, match=complaint):
        gym.make(ENV_ID, **make)


def test_more_slots_allow_thinner_walls() -> None:
    env = gym.make(ENV_ID, radius_range=(0.1, 0.1), max_obstacles=40)
    env.reset(seed=0)
    r = env.unwrapped.world_state()["obstacle_radii"]
    length = np.ptp(env.unwrapped.world_state()["obstacle_positions"][:, 1])
    assert np.all(r == 0.1) and r.size == wall_count(length, 0.1) > 10


@pytest.mark.parametrize(
    ("name", "model", "options"),
    [
        ("vo", "gbm", {}),
        ("vo-mpc", "point", {"hard_steps": 0}),
        # issue 26's round-3 defaults (hard_steps=1) braked at the corner when no first
        # velocity kept the hard rows, and the wall caught the robot (seeds 5000-5005 all
        # collided); relax_hard_steps (round 4's default) re-solves all soft instead
        ("vo-mpc", "point", {}),
    ],
)  # fmt: skip
def test_a_planner_gets_round_the_wall(name: str, model: str, options: dict) -> None:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=5000)
    planner = planners.make(name, env, robot_model=model, **options)
    planner.reset(seed=5000)
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(planner.act(obs))
        if terminated or truncated:
            break
    assert info["outcome"] == "success"
    assert env.unwrapped.world_state()["time"] < 14.0
