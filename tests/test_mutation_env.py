"""The env's step, termination and reward, pinned where the mutation run
(``tests/studies/mutation.py``) found them loose: time, clearance, the action's scaling,
the waypoint reach and the episode's end. Units: metres, seconds, radians."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import Layout, VoGymEnv
from envs.motion import ConstantVelocity


class Open(VoGymEnv):
    """A 10 m x 8 m arena, a still disc at (5, 1) and a static circle at (1, 4); the robot
    starts at (1, 1), the goal is (8, 1)."""

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        return Layout(
            start=np.array([1.0, 1.0]),
            goal=np.array([8.0, 1.0]),
            bounds=((0.0, 0.0), (10.0, 8.0)),
            motions=[ConstantVelocity(start=[[5.0, 1.0]], velocity=[[0.0, 0.0]])],
            radii=np.array([0.5]),
            static_circles=np.array([[1.0, 4.0, 0.6]]),
        )


def _clearance(env: VoGymEnv) -> float:
    """Surface distance [m] from the robot to the nearest disc, circle or wall, written out."""
    ws = env.world_state()
    x, y = ws["robot_position"]
    r = ws["robot_radius"]
    walls = min(x - 0.0, 10.0 - x, y - 0.0, 8.0 - y) - r
    disc = math.hypot(x - 5.0, y - 1.0) - 0.5 - r
    circle = math.hypot(x - 1.0, y - 4.0) - 0.6 - r
    return min(walls, disc, circle)


def test_time_and_clearance_in_info_follow_the_world():
    env = Open()
    _, info = env.reset(seed=0)
    assert info["time"] == 0.0 and info["clearance"] == pytest.approx(_clearance(env), abs=1e-12)
    for k in range(1, 6):
        _, _, term, trunc, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        assert not term and not trunc
        assert info["time"] == pytest.approx(k * env.dt, abs=1e-12)
        assert env.world_state()["time"] == info["time"]
        assert info["clearance"] == pytest.approx(_clearance(env), abs=1e-12)
        assert "outcome" not in info and info["is_success"] is False
    assert env.world_state()["robot_position"][0] > 1.0  # it moved toward +x


def test_step_before_reset_names_the_call():
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before step\(\)$"):
        Open().step(np.zeros(2, dtype=np.float32))


class Counting(Open):
    """Open, counting the calls of render()."""

    renders = 0

    def render(self) -> None:
        self.renders += 1


@pytest.mark.parametrize(("mode", "per_step"), [("human", 1), (None, 0)])
def test_human_mode_draws_every_step_and_no_mode_never(mode, per_step):
    env = Counting(render_mode=mode)
    env.reset(seed=0)
    after_reset = env.renders
    assert after_reset == per_step
    for _ in range(3):
        env.step(np.zeros(2, dtype=np.float32))
    assert env.renders == after_reset + 3 * per_step


def _positions(env: VoGymEnv, action: np.ndarray, steps: int = 4) -> np.ndarray:
    env.reset(seed=0)
    out = []
    for _ in range(steps):
        env.step(action.astype(np.float32))
        ws = env.world_state()
        out.append([*ws["robot_position"], ws["robot_heading"], *ws["steer"]])
    return np.array(out)


@pytest.mark.parametrize(
    ("mode", "beyond", "clipped"),
    [
        ("velocity", (-3.0, 0.5), (-1.0, 0.5)),
        ("velocity", (3.0, -0.5), (1.0, -0.5)),
        ("velocity", (0.25, -4.0), (0.25, -1.0)),
        ("wheels", (-5.0, -5.0, 0.6, -5.0), (-1.0, -1.0, 0.6, -1.0)),
        ("wheels", (5.0, 5.0, 5.0, 0.6), (1.0, 1.0, 1.0, 0.6)),
        ("twist", (0.5, 0.0, -7.0), (0.5, 0.0, -1.0)),
    ],
)
def test_actions_beyond_the_box_act_as_their_clipped_values(mode, beyond, clipped):
    a, b = Open(action_mode=mode), Open(action_mode=mode)
    np.testing.assert_array_equal(_positions(a, np.array(beyond)), _positions(b, np.array(clipped)))


class Big(VoGymEnv):
    """A 200 m x 200 m arena with one far disc; the robot starts at the centre."""

    velocity = (0.0, 0.0)

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        return Layout(
            start=np.zeros(2),
            goal=np.array([90.0, 0.0]),
            bounds=((-100.0, -100.0), (100.0, 100.0)),
            motions=[ConstantVelocity(start=[[-90.0, 90.0]], velocity=[self.velocity])],
            radii=np.array([0.5]),
        )


def test_wheel_actions_set_the_steering_and_speed_targets():
    # wheels mode: steering targets a0, a1 times pi/2 [rad], speeds a2, a3 times v_wheel.
    env = Big(action_mode="wheels")
    v_wheel = env.config.robot.max_wheel_speed
    assert v_wheel != 1.0  # (so that a scale and its inverse differ)
    env.reset(seed=0)
    for _ in range(40):  # long enough for the rate limits to reach the targets
        env.step(np.array([0.5, -0.3, 0.4, 0.8], dtype=np.float32))
    ws = env.world_state()
    np.testing.assert_allclose(ws["steer"], np.float32([0.5, -0.3]) * (math.pi / 2), atol=1e-6)
    np.testing.assert_allclose(ws["wheel_speed"], np.float32([0.4, 0.8]) * v_wheel, atol=1e-6)


def test_twist_action_sets_the_yaw_rate():
    env = Big(action_mode="twist", max_yaw_rate=2.0)
    env.reset(seed=0)
    for _ in range(40):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.5], dtype=np.float32))
    assert obs["robot"][5] == pytest.approx(0.5 * 2.0, abs=1e-6)  # [rad/s]


def test_episode_counts_its_steps_and_keeps_the_trail():
    """The trail is kept for a renderer only (nothing else reads it); the steps always."""
    env = Open(render_mode="rgb_array")
    env.reset(seed=0)
    ep = env._episode
    trail = [tuple(env.world_state()["robot_position"].tolist())]
    for k in range(1, 4):
        env.step(np.array([0.5, 0.5], dtype=np.float32))
        trail.append(tuple(env.world_state()["robot_position"].tolist()))
        assert ep.steps == k
    assert ep.trail == trail
    headless = Open()
    headless.reset(seed=0)
    for k in range(1, 4):
        headless.step(np.array([0.5, 0.5], dtype=np.float32))
        assert headless._episode.steps == k
    assert headless._episode.trail == trail[:1]


class Fleeing(Big):
    velocity = (-9000.0, 0.0)


def test_far_negative_coordinates_are_clipped_to_minus_the_bound():
    env = Fleeing(sensor_range=math.inf)
    env.reset(seed=0)
    for _ in range(30):  # 27 km toward -x
        obs, *_ = env.step(np.zeros(2, np.float32))
    assert env.world_state()["obstacle_positions"][0, 0] < -1e4
    # x clipped to -1e4; y, the velocities and the radius as they are
    np.testing.assert_array_equal(obs["obstacles"][:5], np.float32([-1e4, 90.0, -9000.0, 0.0, 0.5]))
    assert env.observation_space.contains(obs)


class AtTolerance(VoGymEnv):
    """The robot starts exactly ``goal_tolerance`` = 0.25 m from the goal (binary-exact)."""

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        return Layout(
            start=np.array([0.5, 1.0]),
            goal=np.array([0.75, 1.0]),
            bounds=((0.0, 0.0), (10.0, 8.0)),
            motions=[ConstantVelocity(start=[[8.0, 6.0]], velocity=[[0.0, 0.0]])],
            radii=np.array([0.5]),
        )


def test_goal_at_exactly_the_tolerance_is_reached():
    env = AtTolerance(goal_tolerance=0.25)
    env.reset(seed=0)
    _, reward, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
    assert np.array_equal(env.world_state()["robot_position"], [0.5, 1.0])  # at rest
    assert term and not trunc and info["outcome"] == "success" and info["is_success"] is True
    assert info["rewards"]["goal"] == 1.0
    w = env.config.reward_weights
    assert reward == pytest.approx(w.goal + w.time * env.dt, abs=1e-12)
    # a hair farther, it is not
    env = AtTolerance(goal_tolerance=float(np.nextafter(0.25, 0.0)))
    env.reset(seed=0)
    _, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert not term and info["rewards"]["goal"] == 0.0


class WaypointAtReach(AtTolerance):
    """AtTolerance with a route: the first waypoint is 0.25 m from the start (exactly)."""

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        layout = super()._generate(rng, options)
        layout.goal = np.array([5.0, 1.0])
        layout.waypoints = np.array([[0.75, 1.0], [5.0, 1.0]])
        return layout


def test_a_waypoint_at_exactly_the_reach_is_passed():
    # reach = max(goal_tolerance, robot radius) = 0.25 m = the distance to the waypoint
    env = WaypointAtReach(goal_tolerance=0.25, robot_radius=0.25)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["goal"], np.float32([0.75, 1.0]))
    obs, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(obs["goal"], np.float32([5.0, 1.0]))
    assert not term and info["rewards"]["progress"] == 0.0 and info["rewards"]["goal"] == 0.0
    obs, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(obs["goal"], np.float32([5.0, 1.0]))
