"""The pymunk world: contact detection against an analytic brute force, no tunnelling."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

from envs.world import TUNNEL_FRACTION, World, substeps_for


def min_distance_on_segment(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> float:
    """Closest distance from q to the segment p0→p1, by dense sampling (brute force)."""
    s = np.linspace(0.0, 1.0, 20001)[:, None]
    pts = p0 + s * (p1 - p0)
    return float(np.min(np.linalg.norm(pts - q, axis=1)))


@settings(max_examples=150, deadline=None)
@given(
    speed=st.floats(0.1, 40.0),
    angle=st.floats(-math.pi, math.pi),
    offset=st.floats(-1.5, 1.5),
    robot_r=st.floats(0.2, 0.6),
    obstacle_r=st.floats(0.1, 0.8),
)
@example(speed=10.0, angle=0.0, offset=0.0, robot_r=0.4, obstacle_r=0.3)  # head-on
@example(speed=40.0, angle=-math.pi, offset=0.69, robot_r=0.4, obstacle_r=0.3)  # a sure skim
@example(speed=0.1, angle=1.0, offset=0.72, robot_r=0.4, obstacle_r=0.3)  # passes clear
@example(speed=40.0, angle=0.5, offset=1.5, robot_r=0.6, obstacle_r=0.8)  # widest clear miss
def test_contact_detected_iff_discs_overlap_during_the_step(
    speed: float, angle: float, offset: float, robot_r: float, obstacle_r: float
) -> None:
    dt = 0.1
    u = np.array([math.cos(angle), math.sin(angle)])
    n = np.array([-u[1], u[0]])
    travel = speed * dt
    # the obstacle moves on a straight segment passing `offset` from the robot at the origin
    start = -0.5 * travel * u + offset * n - (robot_r + obstacle_r + 0.01) * u  # clear, behind
    end = start + (travel + 2 * (robot_r + obstacle_r) + 0.02) * u
    combined = robot_r + obstacle_r
    # the segment starts and ends clear of the robot (by construction, > combined + 0.01)
    assert min(np.linalg.norm(start), np.linalg.norm(end)) > combined
    seg_speed = float(np.linalg.norm(end - start)) / dt
    world = World(robot_r, np.array([obstacle_r]), ((-100.0, -100.0), (100.0, 100.0)))
    world.place_robot((0.0, 0.0), 0.0)
    world.place_obstacles(start[None])
    substeps = substeps_for(dt, seg_speed, combined)
    contacts = world.step(dt, substeps, (0.0, 0.0), 0.0, start[None], end[None])
    d = min_distance_on_segment(start, end, np.zeros(2))
    step_len = seg_speed * dt / substeps
    assert step_len <= TUNNEL_FRACTION * combined + 1e-12
    # guaranteed detection when the chord inside the combined disc exceeds one substep
    sure = math.sqrt(max(combined**2 - (0.5 * step_len) ** 2, 0.0))
    if d < sure - 1e-6:
        event("overlap: contact is certain")
        assert contacts == ["obstacle:0"], (d, combined, substeps)
    elif d > combined + 1e-6:
        event("clear: no contact")
        assert contacts == []
    else:
        event("graze band: either answer is right")  # within one substep of tangency


def test_fast_obstacle_tunnels_with_one_substep_but_not_with_enough() -> None:
    world = World(0.4, np.array([0.3]), ((-50.0, -50.0), (50.0, 50.0)))
    a, b = np.array([[-2.0, 0.0]]), np.array([[2.0, 0.0]])  # 40 m/s straight through
    world.place_robot((0.0, 0.0), 0.0)
    world.place_obstacles(a)
    assert world.step(0.1, 1, (0.0, 0.0), 0.0, a, b) == []  # the failure mode
    world.place_obstacles(a)
    n = substeps_for(0.1, 40.0, 0.7)
    assert n == math.ceil(0.1 * 40.0 / (TUNNEL_FRACTION * 0.7))
    assert world.step(0.1, n, (0.0, 0.0), 0.0, a, b) == ["obstacle:0"]


def test_fast_obstacle_in_env_is_detected() -> None:
    import gymnasium as gym

    rec = {"time": [0.0, 1.0], "positions": [[[-15.0, 0.0]], [[15.0, 0.0]]], "radii": [0.2]}
    env = gym.make("vo_gym/Replay-v1", replay=rec, start=(0.0, 0.0), goal=(0.0, 5.0))
    env.reset(seed=0)
    assert env.unwrapped.physics_substeps >= math.ceil(0.1 * (30.0 + 1.5) / (0.5 * 0.6))
    for _ in range(12):
        _, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
        if term:
            break
    assert info.get("collision_with") == "obstacle:0"


def test_obstacles_follow_their_models_exactly() -> None:
    world = World(0.4, np.array([0.3, 0.3]), ((-50.0, -50.0), (50.0, 50.0)))
    world.place_robot((0.0, 0.0), 0.0)
    p = np.array([[5.0, 5.0], [-5.0, 5.0]])
    world.place_obstacles(p)
    for k in range(50):
        q = p + np.array([[0.1, 0.02 * k], [-0.05, 0.0]])
        world.step(0.1, 3, (0.0, 0.0), 0.0, p, q)
        got = np.array([tuple(b.position) for b in world.obstacles])
        np.testing.assert_array_equal(got, q)
        p = q


def test_robot_integrates_commanded_velocity() -> None:
    world = World(0.4, np.zeros(0), ((-50.0, -50.0), (50.0, 50.0)))
    world.place_robot((1.0, 2.0), 0.5)
    empty = np.zeros((0, 2))
    for _ in range(10):
        world.step(0.1, 2, (1.0, -0.5), 0.2, empty, empty)
    x, y, h = world.robot_pose
    np.testing.assert_allclose([x, y, h], [2.0, 1.5, 0.7], atol=1e-9)
