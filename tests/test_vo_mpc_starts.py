"""VO-MPC's extra starts (``extra_starts``): which plans they solve from, which plan is
kept, the GBM's own wheel frames per start, and the option's validation."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from test_vo_mpc_crowd import HOLONOMIC, echo_planner, head_on_obs

import planners
import vo_gym  # noqa: F401  (registers the envs)
from planners.vo_mpc import VOMPCConfig
from planners.vo_mpc.config import EXTRA_STARTS, default_config
from planners.vo_mpc.wheels import horizon_frames
from vo_gym.interface import parse_observation
from vo_gym.reachable import realise

ALL = ("goal", "left", "right", "stop")


def _turned(v: np.ndarray, degrees: float) -> np.ndarray:
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def test_extra_starts_are_solved_from_each_named_velocity_held() -> None:
    obs = head_on_obs(HOLONOMIC, gap=3.0)
    policy = echo_planner(vo_warm_start=False, extra_starts=ALL)
    policy.act(obs)
    ideal = policy.debug.ideal_velocity
    np.testing.assert_allclose(ideal, [1.0, 0.0], atol=1e-12)
    starts = [s[:10].reshape(5, 2) for s in policy.solvers[0].starts]
    assert len(starts) == 5  # the warm start, then the four extra starts in their order
    expected = [ideal, _turned(ideal, 60.0), _turned(ideal, -60.0), np.zeros(2)]
    for got, velocity in zip(starts[1:], expected, strict=True):
        np.testing.assert_allclose(got, np.tile(velocity, (5, 1)), atol=1e-12)
    assert policy.counters["extra_starts"] == 4


def test_the_plan_of_lowest_objective_is_kept_and_a_tie_keeps_the_earlier() -> None:
    # a person 3 m ahead walks at the robot: straight at the goal (and the held v = 0 of
    # the warm start, or standing still) cost more than turning 60 degrees away; left and
    # right tie by symmetry, and the earlier one (left) is kept
    obs = head_on_obs(HOLONOMIC, gap=3.0)
    policy = echo_planner(vo_warm_start=False, extra_starts=ALL)
    velocity = policy.act(obs)
    np.testing.assert_allclose(velocity, _turned(np.array([1.0, 0.0]), 60.0), atol=1e-12)
    assert policy.counters["extra_wins"] == 1
    swapped = echo_planner(vo_warm_start=False, extra_starts=("right", "left"))
    np.testing.assert_allclose(swapped.act(obs), _turned(np.array([1.0, 0.0]), -60.0), atol=1e-12)
    # nobody in the way: the plan straight at the goal is the best of all
    far = head_on_obs(HOLONOMIC, gap=40.0)
    free = echo_planner(vo_warm_start=False, extra_starts=ALL)
    np.testing.assert_allclose(free.act(far), [1.0, 0.0], atol=1e-12)


def test_the_gbm_defaults_solve_from_every_extra_start() -> None:
    assert default_config("gbm").extra_starts == ALL
    assert default_config("holonomic").extra_starts == ()


def test_without_extra_starts_one_solve_and_no_counts() -> None:
    policy = echo_planner(vo_warm_start=False)
    policy.act(head_on_obs(HOLONOMIC, gap=3.0))
    assert len(policy.solvers[0].starts) == 1
    assert policy.counters["extra_starts"] == 0 and policy.counters["extra_wins"] == 0


class Recording:
    """A PlanSolver that solves with ``inner`` and records every (params, start)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def solve(self, params, x0, lam0):
        self.calls.append((np.array(params, dtype=np.float64), np.array(x0)))
        return self.inner.solve(params, x0, lam0)


def test_gbm_extra_starts_get_the_wheel_frames_of_their_own_velocities() -> None:
    env = gym.make("vo_gym/Crowd-v1")
    obs, _ = env.reset(seed=7910)
    policy = planners.make("vo-mpc", env, extra_starts=ALL, vo_warm_start=False)
    recording = Recording(policy.solvers[0])
    policy.solvers = (recording,)
    policy.act(obs)
    n = policy.problem.n_steps
    parsed = parse_observation(obs)
    spec, dt = policy.spec.robot, policy.problem.step_dt
    assert len(recording.calls) == 1 + len(ALL)
    main = recording.calls[0][0]
    ideal = policy.debug.ideal_velocity
    for name, (params, x0) in zip(ALL, recording.calls[1:], strict=True):
        held = {"goal": ideal, "left": _turned(ideal, 60.0), "right": _turned(ideal, -60.0),
                "stop": np.zeros(2)}[name]  # fmt: skip
        steer = tuple(float(a) for a in parsed.steer)
        speed = tuple(float(a) for a in parsed.wheel_speed)
        reached, _ = realise(spec, parsed.heading, steer, speed, dt, np.tile(held, (n, 1)))
        np.testing.assert_array_equal(x0[: 2 * n], reached.ravel())
        frames = horizon_frames(spec, parsed, dt, reached, ideal)
        np.testing.assert_array_equal(params[-2 * n :], frames.ravel())
        # everything else is the warm start's problem
        np.testing.assert_array_equal(params[: -2 * n], main[: -2 * n])
    # a turned start's frames differ from the warm start's
    assert not np.allclose(recording.calls[2][0][-2 * n :], main[-2 * n :])


def test_gbm_extra_starts_take_the_short_way_round_on_a_traced_seed() -> None:
    # Crowd-v1 seed 7910 (issue 26's research log): with round 12's defaults VO-MPC waits
    # to pass behind two people walking west and runs along beside them (14.5 s); solving
    # from the extra starts too (the GBM's defaults since round 16), it passes and
    # arrives in 8.75 s
    def arrival(**options) -> tuple[bool, float]:
        env = gym.make("vo_gym/Crowd-v1")
        obs, _ = env.reset(seed=7910)
        policy = planners.make("vo-mpc", env, **options)
        for step in range(1, 400):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            if terminated or truncated:
                return bool(info["is_success"]), step * 0.25
        raise AssertionError("the episode did not end")

    assert arrival(extra_starts=()) == (True, 14.5)
    assert arrival() == (True, 8.75)


def test_extra_starts_are_validated() -> None:
    assert EXTRA_STARTS == ALL
    assert VOMPCConfig(extra_starts=["stop", "goal"]).extra_starts == ("stop", "goal")
    with pytest.raises(ValueError, match=r"VOMPCConfig\.extra_starts must be one of"):
        VOMPCConfig(extra_starts=("behind",))
    with pytest.raises(ValueError, match=r"VOMPCConfig\.extra_starts must be a tuple"):
        VOMPCConfig(extra_starts="goal")
    with pytest.raises(ValueError, match=r"VOMPCConfig\.extra_starts names a start twice"):
        VOMPCConfig(extra_starts=("left", "left"))
