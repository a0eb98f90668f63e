"""The ``"mpc"`` baseline (planners.baselines.mpc): IPOPT convergence, counted fallbacks,
plans inside the robot's limits, closed-loop success in a scene and in CrowdNav's crowd."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import Obstacle, Scene, default_spec, make_observation, run_closed_loop
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
from planners.baselines import MPCPlanner

pytest.importorskip("casadi")

SPEC = default_spec(dt=0.25, max_speed=1.0, max_accel=1.5, radius=0.3)
CROSSING = Scene(
    SPEC,
    (0.0, 0.0),
    (8.0, 0.0),
    [Obstacle((4.0, -2.5), (0.0, 0.6), 0.3), Obstacle((5.0, 2.5), (0.0, -0.6), 0.3)],
    slots=5,
)


def _limits_hold(plan: np.ndarray, v0: np.ndarray, spec: object) -> None:
    """Every planned velocity within v_max and every change within a_max·dt (1e-6 m/s)."""
    speeds = np.hypot(*plan.T)
    steps = np.hypot(*np.diff(np.vstack((v0, plan)), axis=0).T)
    assert speeds.max() <= spec.max_speed + 1e-6
    assert steps.max() <= spec.max_accel * spec.dt + 1e-6


def test_converges_and_reaches_goal_in_a_crossing() -> None:
    policy = MPCPlanner(SPEC)
    rollout = run_closed_loop(policy, CROSSING, max_steps=200)
    assert rollout.reached
    assert rollout.min_clearance > 0.0
    stats = policy.solver_stats
    assert stats["solves"] == rollout.steps
    assert stats["converged"] >= 0.95 * stats["solves"]
    assert stats["iterations"] <= 60 * stats["solves"]  # warm-started: tens, not max_iter
    # every solve that did not converge took a counted fallback
    assert policy.total_fallbacks == stats["solves"] - stats["converged"]


def test_unconverged_solve_falls_back_inside_the_limits_and_is_counted() -> None:
    policy = MPCPlanner(SPEC, max_iter=1)
    plans: list[np.ndarray] = []
    v0s: list[np.ndarray] = []

    def record(k: int, obs: dict[str, np.ndarray], action: np.ndarray) -> None:
        plans.append(policy.debug.planned_velocities.copy())
        v0s.append(obs["robot"][2:4].astype(np.float64))
        assert policy.debug.fallback == "solver_not_converged"

    rollout = run_closed_loop(policy, CROSSING, max_steps=20, on_step=record)
    assert rollout.steps == 20
    assert policy.solver_stats["converged"] == 0
    assert policy.solver_stats["status:Maximum_Iterations_Exceeded"] == 20
    assert policy.fallbacks["solver_not_converged"] == 20
    assert np.all(np.isfinite(rollout.actions))
    for plan, v0 in zip(plans, v0s, strict=True):
        _limits_hold(plan, v0, SPEC)


def test_solver_exception_falls_back_to_the_guess_and_is_counted() -> None:
    policy = MPCPlanner(SPEC)

    def broken(**_: object) -> None:
        raise RuntimeError("evaluation failed")

    policy._solver = broken  # the seam a casadi evaluation error comes through
    obs = make_observation(CROSSING, np.zeros(2), np.array([0.8, 0.0]), *CROSSING.obstacle_arrays())
    action = policy.act(obs)
    assert np.all(np.isfinite(action))
    assert policy.fallbacks["solver_failed"] == 1
    assert policy.solver_stats["status:exception"] == 1
    # the guess: the current velocity turned by the bias, inside the limits
    c, s = np.cos(policy.bias), np.sin(policy.bias)
    np.testing.assert_allclose(policy.debug.chosen_velocity, [0.8 * c, -0.8 * s], atol=1e-12)


def test_reset_clears_the_solver_stats_and_is_deterministic() -> None:
    policy = MPCPlanner(SPEC)
    first = run_closed_loop(policy, CROSSING, max_steps=40)
    stats = dict(policy.solver_stats)
    second = run_closed_loop(policy, CROSSING, max_steps=40)  # run_closed_loop resets
    assert dict(policy.solver_stats) == stats
    np.testing.assert_array_equal(first.actions, second.actions)


@settings(max_examples=40, deadline=None)
@given(
    v0=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    obstacles=st.lists(
        st.tuples(
            st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)
        ),
        min_size=0,
        max_size=5,
    ),
    max_iter=st.sampled_from([1, 3, 100]),
)
def test_plan_always_within_speed_and_acceleration_limits(
    v0: tuple[float, float], obstacles: list[tuple[float, float, float, float]], max_iter: int
) -> None:
    """Whatever the solver returns (converged or cut off), the executed plan satisfies the
    limits, checked directly on the plan from the current velocity."""
    vel = np.array(v0)
    speed = float(np.hypot(*vel))
    if speed > SPEC.max_speed:
        vel = vel * (SPEC.max_speed / speed)
    scene = Scene(
        SPEC,
        (0.0, 0.0),
        (6.0, 0.0),
        [Obstacle((x, y), (u, w), 0.3) for x, y, u, w in obstacles],
        slots=5,
    )
    policy = MPCPlanner(SPEC, max_iter=max_iter, horizon=8)
    obs = make_observation(scene, np.zeros(2), vel, *scene.obstacle_arrays())
    action = policy.act(obs)
    assert np.all(np.abs(action) <= 1.0)
    _limits_hold(policy.debug.planned_velocities, vel, SPEC)
    assert policy.debug.slack >= 0.0
    assert (
        policy.total_fallbacks == policy.solver_stats["solves"] - policy.solver_stats["converged"]
    )


def test_crowdnav_square_cases_succeed_with_converged_solves() -> None:
    pytest.importorskip("pyrvo")
    from vo_gym.experiments.crowdnav import crowdnav_env, run_case

    env = crowdnav_env("square_crossing")
    policy = planners.make("mpc", env)
    for case in (0, 1):
        result = run_case(env, policy, case)
        assert result.outcome == "success"
        stats = policy.solver_stats
        assert stats["converged"] >= 0.9 * stats["solves"]
    env.close()
