"""VO and VO-MPC with robot_model="gbm": validation, reachability of what they command."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
import vo_gym
from planners.base import ideal_velocity
from planners.vo import VOConfig, VOPlanner, select_velocity
from planners.vo_mpc import VOMPCConfig, VOMPCPlanner
from planners.vo_mpc.problem import build_problem
from planners.vo_mpc.wheels import SPEED_SMOOTHING, horizon_frames
from vo_gym.gbm import GBMSpec
from vo_gym.interface import ControlSpec, Observation, parse_observation
from vo_gym.reachable import observed_reach, realise, translation_reach

gym.register_envs(vo_gym)

REACH_TOL = 1e-5  # [m/s] float32 observations, then the env's float64 wheel state


def test_robot_model_is_validated_with_the_allowed_names():
    with pytest.raises(ValueError, match=r"VOConfig.robot_model must be one of \['gbm', 'point'\]"):
        VOConfig(robot_model="car")
    with pytest.raises(ValueError, match=r"VOMPCConfig.robot_model must be one of"):
        VOMPCConfig(robot_model="holonomic")
    spec = ControlSpec(GBMSpec(), 0.1)
    with pytest.raises(ValueError, match="step_dt must be None or the control period"):
        VOMPCPlanner(spec, robot_model="gbm", step_dt=0.2)
    with pytest.raises(ValueError, match="needs reach"):
        select_velocity(
            spec, np.zeros(2), np.ones(2), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0),
            VOConfig(robot_model="gbm"),
        )  # fmt: skip


def _rollout(env_id: str, planner: str, seed: int, steps: int):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    policy = planners.make(planner, env, robot_model="gbm")
    policy.reset(seed=seed)
    spec = env.unwrapped.control_spec
    for _ in range(steps):
        o = parse_observation(obs)
        action = policy.act(obs)
        command = np.asarray(action, dtype=np.float64) * spec.max_speed
        yield o, policy, command
        obs, _, term, trunc, _ = env.step(action)
        reached = parse_observation(obs).velocity
        assert np.hypot(*(reached - command)) <= REACH_TOL, "the command was not reached"
        if term or trunc:
            break
    env.close()


@pytest.mark.parametrize("env_id", ["vo_gym/Crossing-v1", "vo_gym/SCurve-v1"])
def test_gbm_vo_commands_points_of_the_set_that_the_robot_reaches(env_id):
    for o, policy, command in _rollout(env_id, "vo", 2, 60):
        reach = observed_reach(o, policy.spec)
        assert reach.contains(policy.last_selection.candidates, 1e-9).all()
        assert reach.distance(command) <= 1e-6  # float32 action rounding


@pytest.mark.parametrize("env_id", ["vo_gym/Crossing-v1", "vo_gym/SCurve-v1"])
def test_gbm_vo_mpc_commands_are_reached_and_its_plans_are_flyable(env_id):
    for o, policy, _ in _rollout(env_id, "vo-mpc", 3, 50):
        plan = policy.debug.planned_velocities
        steer, speed = tuple(o.steer), tuple(o.wheel_speed)
        flown, _ = realise(policy.spec.robot, o.heading, steer, speed, policy.spec.dt, plan)
        assert np.abs(flown - plan).max() <= 1e-9  # each step reachable from the one before


def _obs(heading: float, steer: float, speed: float) -> Observation:
    robot = np.zeros(10)
    robot[4], robot[6:8], robot[8:10] = heading, steer, speed
    robot[2:4] = speed * np.array((math.cos(heading + steer), math.sin(heading + steer)))
    raw = {
        "robot": robot,
        "goal": np.array((5.0, 0.0)),
        "obstacles": np.zeros(5),
        "obstacle_mask": np.zeros(1, dtype=np.int8),
        "obstacle_id": -np.ones(1, dtype=np.int32),
    }
    return parse_observation(raw)


@settings(max_examples=60, deadline=None)
@given(
    heading=st.floats(-3.0, 3.0),
    steer=st.floats(-1.5, 1.5),
    speed=st.floats(-1.5, 1.5),
    seed=st.integers(0, 10_000),
)
def test_gbm_rows_of_step_one_are_inside_the_true_set(heading, steer, speed, seed):
    """Brute force: random v_1 in the speed box; those satisfying step 1's rows (exact frame)
    lie in the GBM's reachable set, to within the speed smoothing ε."""
    spec = ControlSpec(GBMSpec(), 0.1)
    cfg = VOMPCConfig(horizon=1, constraint_slots=0, robot_model="gbm")
    problem = build_problem(cfg, spec, 0.1)
    o = _obs(heading, steer, speed)
    frames = horizon_frames(spec.robot, o, 0.1, o.velocity[None], ideal_velocity(o, spec))
    params = problem.pack(
        o.position, o.velocity, o.goal, np.zeros((0, 1, 2)), np.zeros((0, 1, 2)),
        np.zeros((0, 1)), frames=frames,
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    v = rng.uniform(-1.5, 1.5, (400, 2))
    reach = translation_reach(spec.robot, heading, steer, speed, 0.1)
    feasible = [p for p in v if problem.violation(p[None], params) <= 0.0]
    assert reach.contains(np.array(feasible).reshape(-1, 2), SPEED_SMOOTHING).all()
    # and the rows do not shrink the set to nothing: a step along the frame passes
    ahead = frames[0] * max(0.0, min(float(frames[0] @ o.velocity) + 0.05, 1.5))
    assert problem.violation(ahead[None], params) <= 1e-9


def test_horizon_frames_follow_the_controller_along_the_warm_start():
    spec = GBMSpec()
    o = _obs(0.0, 0.0, 1.5)
    warm = np.tile((0.0, 1.5), (10, 1))  # turn left 90° at speed
    frames = horizon_frames(spec, o, 0.1, warm, np.array((0.0, 1.0)))
    _, wheels = realise(spec, 0.0, (0.0, 0.0), (1.5, 1.5), 0.1, warm)
    assert frames[0] == pytest.approx((1.0, 0.0))
    expected = np.stack([np.cos(wheels[:-1, 0]), np.sin(wheels[:-1, 0])], axis=-1)
    assert np.allclose(frames[1:], expected, atol=1e-12)
    assert frames[6] == pytest.approx((0.0, 1.0), abs=1e-12)  # turned after 6 steps (0.6 s)
    # at rest a wheel may go either way: the lobe toward the hint
    back = horizon_frames(spec, _obs(0.0, 0.0, 0.0), 0.1, np.zeros((3, 2)), np.array((-1.0, 0.0)))
    assert back[0] == pytest.approx((-1.0, 0.0))


def test_gbm_vo_turns_faster_than_point_on_a_sharp_change_of_direction():
    """Moving at 1.5 m/s along x with the goal straight to the left (ideal (0, 1.5) m/s):
    the GBM's VO takes the sector's point nearest the ideal, 0.3 rad of turn at the lowest
    speed 1.35 m/s (1.35·sin 0.3 = 0.40 m/s sideways); the point model's disc of radius
    a_max·Δt = 0.15 m/s gives 0.15·sin 45° = 0.11 m/s."""
    spec = ControlSpec(GBMSpec(), 0.1)
    o = _obs(0.0, 0.0, 1.5)
    o = dataclasses.replace(o, goal=np.array((0.0, 50.0)))
    lateral = {}
    for model in ("point", "gbm"):
        planner = VOPlanner(spec, robot_model=model)
        planner.reset(seed=0)
        lateral[model] = float(planner._plan(o)[1])
    assert lateral["point"] == pytest.approx(0.15 * math.sin(math.pi / 4), abs=1e-9)
    assert lateral["gbm"] == pytest.approx(1.35 * math.sin(0.3), abs=1e-9)


@pytest.mark.parametrize("planner", ["vo", "vo-mpc"])
def test_gbm_planners_are_deterministic(planner):
    def actions() -> np.ndarray:
        env = gym.make("vo_gym/Crossing-v1")
        obs, _ = env.reset(seed=11)
        policy = planners.make(planner, env, robot_model="gbm")
        policy.reset(seed=11)
        out = []
        for _ in range(30):
            out.append(policy.act(obs))
            obs, *_ = env.step(out[-1])
        return np.array(out)

    assert np.array_equal(actions(), actions())


def test_pack_refuses_frames_for_the_wrong_model():
    spec = ControlSpec(GBMSpec(), 0.1)
    empty = (np.zeros((0, 2, 2)), np.zeros((0, 2, 2)), np.zeros((0, 2)))
    point = build_problem(VOMPCConfig(horizon=2, constraint_slots=0), spec, 0.1)
    gbm = build_problem(VOMPCConfig(horizon=2, constraint_slots=0, robot_model="gbm"), spec, 0.1)
    with pytest.raises(ValueError, match="frames"):
        point.pack(np.zeros(2), np.zeros(2), np.ones(2), *empty, frames=np.ones((2, 2)))
    with pytest.raises(ValueError, match="frames"):
        gbm.pack(np.zeros(2), np.zeros(2), np.ones(2), *empty)
    assert gbm.ubg.size == point.ubg.size + 3 * 2  # 4N gbm rows instead of N


def test_with_frames_is_pack_with_other_frames():
    spec = ControlSpec(GBMSpec(), 0.1)
    one = (np.zeros((1, 2, 2)), np.ones((1, 2, 2)), np.full((1, 2), 0.5))
    gbm = build_problem(VOMPCConfig(horizon=2, constraint_slots=2, robot_model="gbm"), spec, 0.1)
    point = build_problem(VOMPCConfig(horizon=2, constraint_slots=2), spec, 0.1)
    args = (np.array([0.1, 0.2]), np.array([0.3, 0.0]), np.array([5.0, 1.0]), *one)
    old, new = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[0.6, 0.8], [-1.0, 0.0]])
    params = gbm.pack(*args, frames=old)
    swapped = gbm.with_frames(params, new)
    np.testing.assert_array_equal(swapped, gbm.pack(*args, frames=new))
    np.testing.assert_array_equal(params, gbm.pack(*args, frames=old))  # a copy
    with pytest.raises(ValueError, match="frames exist only when robot_model is 'gbm'"):
        point.with_frames(point.pack(*args), new)
