"""The global search (vo-tree): its tree, its options, closed-loop runs, determinism."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
import vo_gym  # noqa: F401  (registers the ids)
from envs.scenarios.highway_paper import straight_line_time
from planners.vo_tree import ObstacleFuture, VOTreeConfig, VOTreePlanner
from planners.vo_tree.search import TreeProblem, child_velocities, search_tree
from vo_gym.evaluation.rollout import run_episode

finite = st.floats(-3.0, 3.0, allow_nan=False)


def _problem(obstacles, radii, goal=(6.0, 0.0), velocity=(0.0, 0.0), bounds=None):
    radii = np.asarray(radii, float)
    return TreeProblem(
        position=np.zeros(2),
        velocity=np.asarray(velocity, float),
        goal=np.asarray(goal, float),
        radius=0.5,
        max_speed=1.5,
        max_accel=1.5,
        obstacles=obstacles,
        obstacle_radii=radii,
        static_circles=np.zeros((0, 3)),
        bounds=np.array(
            bounds if bounds is not None else (-math.inf, -math.inf, math.inf, math.inf)
        ),
    )


def _search(problem, **kw):
    cfg = VOTreeConfig(**kw)
    return search_tree(
        problem, cfg.interval, cfg.depth, cfg.grid_rings, cfg.grid_angles, cfg.substeps,
        cfg.goal_radius, cfg.cost, cfg.merge_position, cfg.merge_velocity, cfg.max_nodes,
    )  # fmt: skip


def _replay(plan, interval=1.0, n=200):
    """Dense positions (brute force, independent of the search's samples) along a plan."""
    out, times = [], []
    for k in range(plan.velocities.shape[0] - 1):
        v0, v1, p0 = plan.velocities[k], plan.velocities[k + 1], plan.positions[k]
        s = np.linspace(0.0, interval, n)[:, None]
        out.append(p0 + v0 * s + 0.5 * (v1 - v0) / interval * s**2)
        times.append(k * interval + s[:, 0])
    return np.concatenate(out), np.concatenate(times)


@given(
    v=st.tuples(finite, finite), g=st.tuples(finite, finite), reach=st.floats(0.01, 3.0),
    rings=st.integers(1, 4), angles=st.integers(3, 12),
)  # fmt: skip
@settings(max_examples=200, deadline=None)
def test_children_are_reachable_and_within_top_speed(v, g, reach, rings, angles) -> None:
    kids = child_velocities(np.array([v]), np.array([g]), reach, 1.5, rings, angles)[0]
    assert kids.shape == (2 + rings * angles, 2)
    v0 = np.array(v) * min(1.0, 1.5 / max(math.hypot(*v), 1e-12))
    for k in kids:  # one by one, against the definition of RV
        assert math.hypot(*k) <= 1.5 + 1e-9
        assert math.hypot(*(k - v0)) <= reach + 1e-9


def test_in_free_space_the_search_finds_the_minimum_time_straight_line() -> None:
    plan = _search(_problem(lambda t: np.zeros((len(t), 0, 2)), []))
    assert plan.reaches_goal and not plan.empty
    # from rest: 1.5 m/s² to 1.5 m/s toward the goal, first sample within 0.25 m of it
    exact = straight_line_time(6.0 - 0.25, 1.5, 1.5)
    assert exact <= plan.arrival <= exact + 0.1 + 1e-9
    assert plan.levels == math.ceil(plan.arrival)


def test_a_blocking_obstacle_is_avoided_and_the_branch_is_collision_free() -> None:
    # an obstacle crossing the straight line at 1 m/s, due there when the robot would be
    start = np.array([[3.0, -3.0]])

    def obstacles(t):
        return start[None] + np.asarray(t)[:, None, None] * np.array([0.0, 1.0])

    problem = _problem(obstacles, [0.5])
    plan = _search(problem)
    assert plan.reaches_goal
    pos, t = _replay(plan)
    gap = np.linalg.norm(pos - obstacles(t)[:, 0], axis=1) - 1.0  # combined radius 1.0 m
    assert gap.min() > -1e-6
    # the minimum-time straight line would have hit it, and is faster
    free = _search(_problem(lambda t: np.zeros((len(t), 0, 2)), []))
    pos, t = _replay(free)
    assert (np.linalg.norm(pos - obstacles(t)[:, 0], axis=1) < 1.0).any()
    assert free.arrival < plan.arrival


def test_walls_are_kept() -> None:
    plan = _search(_problem(lambda t: np.zeros((len(t), 0, 2)), [], bounds=(-1, -0.6, 8, 0.6)))
    pos, _ = _replay(plan)
    assert plan.reaches_goal and np.abs(pos[:, 1]).max() <= 0.1 + 1e-6


def test_an_unavoidable_root_returns_the_least_bad_child() -> None:
    # the robot sits inside an obstacle's disc: no child is collision-free
    plan = _search(_problem(lambda t: np.zeros((len(t), 1, 2)), [1.0]))
    assert plan.empty and not plan.reaches_goal and plan.velocities.shape == (2, 2)


def test_distance_cost_is_no_longer_than_time_cost() -> None:
    start = np.array([[3.0, -3.0]])

    def obstacles(t):
        return start[None] + np.asarray(t)[:, None, None] * np.array([0.0, 1.0])

    by_time = _search(_problem(obstacles, [0.5]), depth=6)
    by_distance = _search(_problem(obstacles, [0.5]), depth=6, cost="distance")
    assert by_distance.reaches_goal and by_time.reaches_goal
    assert by_distance.length <= by_time.length + 1e-9
    assert by_time.arrival <= by_distance.arrival + 1e-9


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("interval", 0.0), ("interval", math.nan), ("depth", 0), ("depth", 11),
        ("grid_rings", 0), ("grid_angles", 2), ("cost", "energy"), ("safety_margin", -0.1),
        ("goal_radius", 0.0), ("substeps", 0), ("merge_position", -1.0),
        ("max_nodes", 0), ("replan_period", 0.0), ("depth", True), ("interval", "1"),
    ],
)  # fmt: skip
def test_bad_options_name_the_field(field, value) -> None:
    with pytest.raises(ValueError, match=rf"VOTreeConfig\.{field}"):
        VOTreeConfig(**{field: value})


def test_unknown_option_and_bad_future_are_refused() -> None:
    env = gym.make("vo_gym/HighwayPaper-v0")
    with pytest.raises(ValueError, match="unknown vo-tree option"):
        planners.make("vo-tree", env, horizon=3)
    with pytest.raises(ValueError, match="future must be an ObstacleFuture"):
        planners.make("vo-tree", env, future=np.zeros(3))
    with pytest.raises(ValueError, match=r"ObstacleFuture\.times"):
        ObstacleFuture(np.array([0.0, 0.0]), np.zeros((2, 1, 2)), np.ones(1))
    with pytest.raises(ValueError, match=r"ObstacleFuture\.radii"):
        ObstacleFuture(np.array([0.0, 1.0]), np.zeros((2, 1, 2)), np.zeros(1))


def test_future_interpolates_and_extrapolates() -> None:
    pos = np.array([[[0.0, 0.0]], [[1.0, 2.0]]])
    f = ObstacleFuture(np.array([0.0, 1.0]), pos, np.ones(1))
    np.testing.assert_allclose(f.at(np.array([0.5, 2.0]))[:, 0], [[0.5, 1.0], [2.0, 4.0]])


@pytest.mark.parametrize(
    ("env_id", "kwargs", "options"),
    [
        ("vo_gym/HighwayPaper-v0", {}, {"canonical": True}),
        ("vo_gym/HighwayPaper-v0", {}, {}),
        ("vo_gym/SCurve-v1", {"n_obstacles_range": (0, 0)}, {}),
    ],
)
def test_closed_loop_reaches_the_goal_without_collision(env_id, kwargs, options) -> None:
    env = gym.make(env_id, **kwargs)
    # free space is the search's largest tree: 3 levels keep the test short
    depth = 3 if env_id == "vo_gym/SCurve-v1" else 5
    policy = planners.make("vo-tree", env, depth=depth)
    assert isinstance(policy, VOTreePlanner)
    record, _ = run_episode(env, policy, 3, options)
    assert record.outcome == "success", record
    assert record.min_clearance > 0.0
    assert policy.decision_times and len(policy.decision_times) <= record.steps
    if env_id == "vo_gym/SCurve-v1":  # free space: near the straight-line minimum time
        start, goal = env.unwrapped.world_state()["start"], env.unwrapped.world_state()["goal"]
        exact = straight_line_time(float(np.linalg.norm(goal - start)) - 0.3, 1.5, 1.5)
        assert exact - 1e-9 <= record.time_to_goal <= exact + 1.0


def test_same_seed_same_actions() -> None:
    def actions():
        env = gym.make("vo_gym/HighwayPaper-v0")
        policy = planners.make("vo-tree", env)
        obs, _ = env.reset(seed=11)
        policy.reset(seed=11)
        out = []
        for _ in range(60):
            a = policy.act(obs)
            out.append(a)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        return np.array(out)

    a, b = actions(), actions()
    assert a.shape == b.shape and np.array_equal(a, b)


def test_replans_every_interval() -> None:
    env = gym.make("vo_gym/HighwayPaper-v0")
    policy = planners.make("vo-tree", env, interval=0.5, depth=4)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    for _ in range(20):  # 2 s at dt 0.1 s: searches at 0, 0.5, 1.0, 1.5 s
        obs, *_ = env.step(policy.act(obs))
    assert len(policy.decision_times) == 4
