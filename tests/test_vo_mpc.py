"""Tests of the VO-MPC planner (planners/vo_mpc/) on hand-built scenes, in closed loop."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from _scenes import (
    Obstacle,
    Scene,
    default_spec,
    make_observation,
    run_closed_loop,
    standard_scenes,
)
from hypothesis import event, given, settings
from hypothesis import strategies as st

import planners
from planners.vo_mpc import (
    FALLBACK_BRAKE,
    FALLBACK_HOLD,
    FALLBACK_SHIFTED,
    FALLBACK_VO,
    FALLBACK_VO_LEAST,
    HESSIANS,
    LIMIT_REPAIR_TOL,
    QP_SOLVERS,
    VO_MPC_TRACKER,
    PlanSolver,
    SolverResult,
    VOMPCConfig,
    VOMPCPlanner,
    relevant_tracks,
    step_taus,
    trusted_steps,
    within_limits,
)
from vo_gym.geometry import VelocityObstacle, vo_value
from vo_gym.prediction import Forecast, TrackerConfig

SPEC = default_spec()  # dt 0.1 s, 1.5 m/s, 1.5 m/s^2, radius 0.4 m
EPS = 1e-6  # [m/s] tolerance on the speed and velocity-change limits

SCENES = standard_scenes(SPEC)


@pytest.fixture(scope="module")
def planner() -> VOMPCPlanner:
    """One planner for the closed-loop scenes: reset() between runs, the problem reused."""
    return VOMPCPlanner(SPEC, robot_model="point")


class Recorder:
    """on_step hook keeping each step's measured velocity, position and the plan."""

    def __init__(self, policy: VOMPCPlanner) -> None:
        self.policy = policy
        self.v0: list[np.ndarray] = []
        self.p0: list[np.ndarray] = []
        self.velocities: list[np.ndarray] = []
        self.positions: list[np.ndarray] = []
        self.n_vos: list[int] = []
        self.solvers: set[int] = set()

    def __call__(self, k: int, obs: dict[str, np.ndarray], action: np.ndarray) -> None:
        debug = self.policy.debug
        self.v0.append(obs["robot"][2:4].astype(np.float64))
        self.p0.append(obs["robot"][0:2].astype(np.float64))
        self.velocities.append(debug.planned_velocities.copy())
        self.positions.append(debug.planned_positions.copy())
        self.n_vos.append(len(debug.velocity_obstacles.radius))
        self.solvers.add(id(self.policy.solvers[0]))


def check_plans(rec: Recorder, spec, step_dt: float) -> None:
    """Every plan: shapes, p_k = p_0 + dt cumsum(v), speed and velocity-change limits."""
    n = rec.policy.config.horizon
    for v0, p0, vel, pos in zip(rec.v0, rec.p0, rec.velocities, rec.positions, strict=True):
        assert vel.shape == (n, 2) and pos.shape == (n + 1, 2)
        np.testing.assert_allclose(pos[0], p0, atol=1e-6)
        np.testing.assert_allclose(pos[1:], p0 + step_dt * np.cumsum(vel, axis=0), atol=1e-9)
        assert np.all(np.hypot(vel[:, 0], vel[:, 1]) <= spec.max_speed + EPS)
        dv = np.diff(np.vstack([v0, vel]), axis=0)
        assert np.all(np.hypot(dv[:, 0], dv[:, 1]) <= spec.max_accel * step_dt + EPS)


class SpySolver:
    """A :class:`PlanSolver` that records the parameters it is given and delegates."""

    def __init__(self, inner: PlanSolver, seen: dict[str, np.ndarray]) -> None:
        self.inner = inner
        self.seen = seen

    def solve(self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None) -> SolverResult:
        self.seen["params"] = params
        return self.inner.solve(params, x0, lam0)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_closed_loop_reaches_goal_safely(planner: VOMPCPlanner, name: str) -> None:
    scene = SCENES[name]
    rec = Recorder(planner)
    rollout = run_closed_loop(planner, scene, max_steps=250, on_step=rec)
    assert rollout.reached, f"{name}: goal not reached in {rollout.steps} steps"
    assert rollout.min_clearance >= 0.0, f"{name}: collision, clearance {rollout.min_clearance}"
    assert planner.total_fallbacks == 0, dict(planner.fallbacks)
    check_plans(rec, SPEC, SPEC.dt)
    # Receding horizon: the command is the first planned velocity.
    np.testing.assert_allclose(rollout.commands[-1], rec.velocities[-1][0], atol=1e-5)
    assert planner.builds == 1 and len(rec.solvers) == 1


def test_head_on_passes_on_the_right(planner: VOMPCPlanner) -> None:
    """An exact collision course is left to the right (the symmetry-breaking nudge)."""
    rollout = run_closed_loop(planner, SCENES["head_on"], max_steps=250)
    track = rollout.obstacle_positions[:, 0]
    passing = np.argmin(np.abs(rollout.positions[:, 0] - track[:, 0]))
    assert rollout.positions[passing, 1] < -0.5
    # Passing takes no detour in time: within 20% of the straight-line time at top speed.
    assert rollout.steps <= 1.2 * 10.0 / (SPEC.max_speed * SPEC.dt) + 10


def test_longer_planning_step_and_short_horizon() -> None:
    policy = VOMPCPlanner(SPEC, robot_model="point", horizon=6, step_dt=0.2)
    rec = Recorder(policy)
    rollout = run_closed_loop(policy, SCENES["crossing_90"], max_steps=250, on_step=rec)
    assert rollout.reached and rollout.min_clearance >= 0.0
    check_plans(rec, SPEC, 0.2)


def test_without_obstacle_slots() -> None:
    """K = 0: obstacles are not constrained, the robot drives straight to the goal."""
    policy = VOMPCPlanner(SPEC, robot_model="point", constraint_slots=0)
    scene = Scene(SPEC, (0.0, 0.0), (6.0, 2.0), [Obstacle((60.0, 60.0))])
    rec = Recorder(policy)
    rollout = run_closed_loop(policy, scene, max_steps=150, on_step=rec)
    assert rollout.reached and policy.total_fallbacks == 0
    off_line = rollout.positions[:, 0] * 2.0 - rollout.positions[:, 1] * 6.0  # x*gy - y*gx
    assert np.abs(off_line).max() / math.hypot(6.0, 2.0) < 0.05
    check_plans(rec, SPEC, SPEC.dt)


def test_built_once_while_slots_switch_on_and_off() -> None:
    """Obstacles enter and leave sensor range and move between slots: never a rebuild."""
    obstacles = [
        Obstacle((4.0, -6.0), (0.0, 1.2)),
        Obstacle((9.0, 5.0), (0.0, -1.0), 0.3),
        Obstacle((30.0, 0.0)),  # never in range
        Obstacle((14.0, 0.5), (-0.5, 0.0)),
    ]
    scene = Scene(
        SPEC, (0.0, 0.0), (16.0, 0.0), obstacles, slots=6, slot_of=[4, 0, 2, 5], sensor_range=5.0
    )
    policy = VOMPCPlanner(SPEC, robot_model="point", constraint_slots=3)
    rec = Recorder(policy)
    rollout = run_closed_loop(policy, scene, max_steps=300, on_step=rec)
    assert rollout.reached and rollout.min_clearance >= 0.0
    assert 0 in rec.n_vos and max(rec.n_vos) >= 2  # slots went on and off
    # the all-soft problem of relax_hard_steps is built once, at its first need
    assert policy.builds == 1 + (policy.relaxed_steps > 0) and len(rec.solvers) == 1
    check_plans(rec, SPEC, SPEC.dt)


def test_waypoints_are_followed_in_order() -> None:
    waypoints = ((3.0, 3.0), (6.0, -3.0))
    policy = VOMPCPlanner(SPEC, robot_model="point", waypoints=waypoints, waypoint_tolerance=0.4)
    # (_scenes.run_closed_loop needs at least one obstacle: one far away, never relevant)
    scene = Scene(SPEC, (0.0, 0.0), (9.0, 0.0), [Obstacle((60.0, 60.0))])
    rollout = run_closed_loop(policy, scene, max_steps=300)
    assert rollout.reached
    hits = [
        int(np.argmax(np.hypot(*(rollout.positions - np.array(w)).T) <= 0.4)) for w in waypoints
    ]
    assert 0 < hits[0] < hits[1]


def test_reset_makes_runs_repeatable(planner: VOMPCPlanner) -> None:
    first = run_closed_loop(planner, SCENES["two_crossing"], max_steps=250)
    second = run_closed_loop(planner, SCENES["two_crossing"], max_steps=250)
    np.testing.assert_array_equal(first.positions, second.positions)


def test_debug_is_filled(planner: VOMPCPlanner) -> None:
    scene = SCENES["two_crossing"]
    planner.reset()
    pos, vel, rad = scene.obstacle_arrays()
    obs = make_observation(scene, np.zeros(2), np.zeros(2), pos, vel, rad)
    action = planner.act(obs)
    debug = planner.debug
    assert isinstance(debug.forecast, Forecast) and debug.forecast.n_steps == 10
    assert isinstance(debug.velocity_obstacles, VelocityObstacle)
    assert len(debug.velocity_obstacles.radius) == 2
    # The VOs of the first step: radius = robot + inflated obstacle (index 1) + margin.
    expected = np.sort(debug.forecast.inflated_radii[:, 1] + SPEC.radius + 0.1)
    np.testing.assert_allclose(np.sort(debug.velocity_obstacles.radius), expected)
    np.testing.assert_allclose(debug.chosen_velocity, debug.planned_velocities[0])
    np.testing.assert_allclose(action * SPEC.max_speed, debug.chosen_velocity, atol=1e-6)
    assert debug.fallback == "" and debug.solve_time > 0.0
    assert planner.last_status == "Solve_Succeeded"


def test_constraints_use_the_documented_forecast_indices(planner: VOMPCPlanner) -> None:
    """Row (k, j) = vo_value(v_k, p_Bj[k-1] - p_{k-1}, v_Bj[k-1], r + r~_j[k] + margin, tau_k)."""
    scene = SCENES["two_crossing"]
    planner.reset()
    seen: dict[str, np.ndarray] = {}
    solvers = planner.solvers
    planner.solvers = tuple(SpySolver(s, seen) for s in solvers)
    try:
        for k in range(3):  # a few updates so the Kalman forecast accelerates and inflates
            pos, vel, rad = scene.obstacle_arrays()
            obs = make_observation(
                scene, np.array([0.1 * k, 0.0]), np.array([1.0, 0.0]), pos + k * 0.1 * vel, vel, rad
            )
            planner.act(obs)
    finally:
        planner.solvers = solvers
    n, slots = planner.config.horizon, planner.config.constraint_slots
    rng = np.random.default_rng(0)
    plan = rng.uniform(-1.0, 1.0, (n, 2))
    rows = np.asarray(planner.problem.constraints(plan.ravel(), seen["params"])).ravel()
    vo_rows = rows[: n * slots].reshape(n, slots)
    forecast, p0 = planner.debug.forecast, np.array([0.2, 0.0])
    starts = p0 + SPEC.dt * np.vstack([np.zeros(2), np.cumsum(plan, axis=0)[:-1]])
    combined = forecast.inflated_radii + SPEC.radius + planner.config.safety_margin
    order = np.argsort(np.hypot(*(forecast.positions[:, 0] - p0).T) - combined[:, 1])
    for j, track in enumerate(order):
        for k in range(1, n + 1):
            expected = vo_value(
                plan[k - 1],
                forecast.positions[track, k - 1] - starts[k - 1],
                forecast.velocities[track, k - 1],
                combined[track, k],
                max(planner.config.tau - (k - 1) * SPEC.dt, SPEC.dt),  # tau_k, shrink_tau
                planner.config.vo_eps,
            )
            np.testing.assert_allclose(vo_rows[k - 1, j], expected[0], atol=1e-9)
    np.testing.assert_allclose(vo_rows[:, len(order) :], -1.0)  # switched-off slots
    np.testing.assert_allclose(rows[n * slots : n * slots + 4 * n], -1.0)  # no walls
    speeds = slice(n * slots + 4 * n, n * slots + 5 * n)
    np.testing.assert_allclose(rows[speeds], np.sum(plan**2, axis=1))


# ---------------------------------------------------------------------------------------
# Failures and fallbacks
# ---------------------------------------------------------------------------------------


class FakeSolver:
    """A :class:`PlanSolver` standing in for CasADi: raises, or returns a fixed (bad) answer.

    With ``succeed_first``, the first ``succeed_first`` calls go to ``inner`` (the real
    solver) instead.
    """

    def __init__(
        self,
        x: np.ndarray | None = None,
        inner: PlanSolver | None = None,
        succeed_first: int = 0,
    ) -> None:
        self.x = x
        self.inner = inner
        self.succeed_first = succeed_first
        self.calls = 0

    def solve(self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None) -> SolverResult:
        self.calls += 1
        if self.calls <= self.succeed_first:
            return self.inner.solve(params, x0, lam0)
        if self.x is None:
            raise RuntimeError("Error in Function::call for 'vo_mpc' [Sqpmethod]: forced")
        return SolverResult(self.x, None, "Forced_Failure", False)


def break_solver(policy: VOMPCPlanner, fake: FakeSolver) -> None:
    """The public seam: the planner tries ``fake`` twice (as the solver and the retry)."""
    policy.solvers = (fake, fake)


def one_obstacle_obs(scene: Scene, position, velocity) -> dict[str, np.ndarray]:
    pos, vel, rad = scene.obstacle_arrays()
    return make_observation(scene, np.asarray(position), np.asarray(velocity), pos, vel, rad)


N_STEPS = VOMPCConfig().horizon


@pytest.mark.parametrize(
    "x",
    [None, np.full(2 * N_STEPS, np.nan), np.full(2 * N_STEPS, 50.0)],
    ids=["raises", "nan", "infeasible"],
)
def test_failed_first_solve_falls_back_to_vo(x: np.ndarray | None) -> None:
    policy = VOMPCPlanner(SPEC, robot_model="point")
    fake = FakeSolver(x)
    break_solver(policy, fake)
    obs = one_obstacle_obs(SCENES["crossing_90"], (0.0, 0.0), (1.0, 0.0))
    action = policy.act(obs)
    assert fake.calls == 2  # the solver, then the retry
    assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    assert dict(policy.fallbacks) == {FALLBACK_VO: 1} and policy.debug.fallback == FALLBACK_VO
    assert policy.debug.planned_velocities.shape == (N_STEPS, 2)


def test_failed_solve_reuses_the_shifted_plan() -> None:
    policy = VOMPCPlanner(SPEC, robot_model="point")
    scene = SCENES["crossing_90"]
    policy.act(one_obstacle_obs(scene, (0.0, 0.0), (0.0, 0.0)))
    plan = policy.debug.planned_velocities.copy()
    break_solver(policy, FakeSolver())
    # The robot did what was planned: the old plan, shifted, is still feasible.
    obs = one_obstacle_obs(scene, SPEC.dt * plan[0], plan[0])
    action = policy.act(obs)
    assert dict(policy.fallbacks) == {FALLBACK_SHIFTED: 1}
    np.testing.assert_allclose(policy.debug.planned_velocities[:-1], plan[1:])
    np.testing.assert_allclose(action * SPEC.max_speed, plan[1], atol=1e-6)


def test_no_safe_motion_takes_the_least_bad() -> None:
    """Overlapping an obstacle that comes head on: nothing is safe, and no solver answers.
    (This test used to pin braking; braking is not the least bad here.) The fallback takes
    classic VO's least-penetrating velocity, which penetrates the planner's VO constraints
    less than braking would."""
    policy = VOMPCPlanner(SPEC, robot_model="point")
    seen: dict[str, np.ndarray] = {}
    break_solver(policy, SpySolver(FakeSolver(), seen))
    scene = Scene(SPEC, (0.0, 0.0), (10.0, 0.0), [Obstacle((0.5, 0.0), (-0.5, 0.0))])
    velocity = np.array([1.0, 0.0])
    action = policy.act(one_obstacle_obs(scene, (0.0, 0.0), velocity))
    assert dict(policy.fallbacks) == {FALLBACK_VO_LEAST: 1}
    assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    dv = SPEC.max_accel * SPEC.dt
    braking = np.outer(np.maximum(1.0 - dv * np.arange(1, N_STEPS + 1), 0.0), velocity)
    assert policy.debug.slack < policy.problem.penetration(braking, seen["params"])


CLOSING_RANGE = 3.0
"""[m] An obstacle within this distance that moves toward the robot "closes in"."""


def brakes_while_closing(policy: VOMPCPlanner, scene: Scene, max_steps: int = 200):
    """Run ``scene`` in closed loop; the rollout and the steps at which the fallback was
    "brake" to (near) zero speed while an obstacle within :data:`CLOSING_RANGE` closed in."""
    kinds: list[str] = []
    rollout = run_closed_loop(
        policy,
        scene,
        max_steps=max_steps,
        on_step=lambda k, o, a: kinds.append(policy.debug.fallback),
    )
    bad = []
    for k, kind in enumerate(kinds):
        if kind != FALLBACK_BRAKE:
            continue
        to_robot = rollout.positions[k] - rollout.obstacle_positions[k]  # (H, 2)
        moved = rollout.obstacle_positions[k + 1] - rollout.obstacle_positions[k]
        near = np.hypot(to_robot[:, 0], to_robot[:, 1]) < CLOSING_RANGE
        closing = near & (np.sum(moved * to_robot, axis=1) > 0.0)  # it moves at the robot
        stopping = np.hypot(*rollout.commands[k]) < SPEC.max_accel * SPEC.dt
        if closing.any() and stopping:
            bad.append(k)
    return rollout, kinds, bad


@pytest.mark.parametrize(
    "start, velocity",
    [((-3.0, 0.0), (1.5, 0.0)), ((0.0, 3.0), (0.0, -1.5)), ((-2.5, -2.5), (1.0, 1.0))],
    ids=["behind", "side", "diagonal-behind"],
)
def test_never_brakes_when_an_obstacle_comes_at_the_robot_at_rest(start, velocity) -> None:
    """Robot at rest, an obstacle coming at it from behind or the side, no solver: standing
    still is the worst choice; the fallback never brakes while it closes in, and the robot
    gets away."""
    policy = VOMPCPlanner(SPEC, robot_model="point", solvers=[FakeSolver()])
    scene = Scene(SPEC, (0.0, 0.0), (10.0, 0.0), [Obstacle(start, velocity)])
    rollout, kinds, bad = brakes_while_closing(policy, scene, max_steps=40)
    assert kinds[0] != FALLBACK_BRAKE and not bad, kinds
    assert rollout.min_clearance >= 0.0


@pytest.mark.parametrize("name", sorted(SCENES))
def test_no_scene_brakes_to_a_stop_while_an_obstacle_closes_in(name: str) -> None:
    """Every closed-loop scene, solved and with a solver that always fails."""
    for solvers in (None, [FakeSolver()]):
        policy = VOMPCPlanner(SPEC, robot_model="point", solvers=solvers)
        rollout, kinds, bad = brakes_while_closing(policy, SCENES[name], max_steps=250)
        assert not bad, (name, solvers, kinds)
        assert rollout.min_clearance >= 0.0, (name, solvers)


def test_closed_loop_survives_a_solver_that_always_fails() -> None:
    policy = VOMPCPlanner(SPEC, robot_model="point", horizon=5)
    break_solver(policy, FakeSolver())
    policy.reset()
    rollout = run_closed_loop(policy, SCENES["crossing_90"], max_steps=200)
    assert rollout.min_clearance >= 0.0 and rollout.reached
    assert policy.total_fallbacks == rollout.steps
    kinds = {FALLBACK_SHIFTED, FALLBACK_VO, FALLBACK_VO_LEAST, FALLBACK_HOLD, FALLBACK_BRAKE}
    assert set(policy.fallbacks) <= kinds


def fallback_sequence(policy: VOMPCPlanner, scene: Scene, max_steps: int = 200) -> list[str]:
    """Each step's ``debug.fallback`` over a closed-loop run ("" for a solved step)."""
    seq: list[str] = []
    run_closed_loop(
        policy,
        scene,
        max_steps=max_steps,
        on_step=lambda k, o, a: seq.append(policy.debug.fallback),
    )
    return seq


# The fallbacks of crossing_90 (N = 5) step by step, as (kind, consecutive steps). Without
# a solved plan: classic VO while it is safe and cheapest; one braking step where the
# crossing obstacle's inflated disc is penetrated by everything but slowing down; holding
# the velocity while that is safe and cheaper; braking only at the goal.
_FAILING_TAIL = [
    (FALLBACK_BRAKE, 1),
    (FALLBACK_HOLD, 14),
    (FALLBACK_VO, 1),
    (FALLBACK_HOLD, 16),
    (FALLBACK_VO, 35),
    (FALLBACK_HOLD, 1),
    (FALLBACK_VO, 1),
    (FALLBACK_BRAKE, 2),
]
FALLBACK_SEQUENCES = {
    0: [(FALLBACK_VO, 8), *_FAILING_TAIL],
    1: [("", 1), (FALLBACK_SHIFTED, 2), (FALLBACK_VO, 5), *_FAILING_TAIL],
}


@pytest.mark.parametrize("solved", [0, 1], ids=["always-fails", "fails-after-one-solve"])
def test_failing_solver_gives_the_documented_fallback_sequence(solved: int) -> None:
    """The least bad motion, step by step (:data:`FALLBACK_SEQUENCES`). A solved plan is
    shifted while it is the least bad (at most N-1 times). Every step but the solved ones
    is one counted fallback, and braking never brings the robot to a stop on the way.
    The tracker's fixed inflation schedule keeps the sequence about the fallback alone."""
    n = 5
    policy = VOMPCPlanner(
        SPEC, robot_model="point", horizon=n, tracker={"adaptive": False}, extra_starts=()
    )  # one solve a step: the fake counts them
    fake = FakeSolver(inner=policy.solvers[0], succeed_first=solved)
    policy.solvers = (fake,)
    seq = fallback_sequence(policy, SCENES["crossing_90"])
    steps = len(seq)
    expected = [kind for kind, count in FALLBACK_SEQUENCES[solved] for _ in range(count)]
    assert seq == expected
    counts: dict[str, int] = {}
    for kind in expected:
        if kind:
            counts[kind] = counts.get(kind, 0) + 1
    assert dict(policy.fallbacks) == counts
    assert policy.total_fallbacks == steps - solved and fake.calls == steps


@pytest.mark.parametrize("shift", [1, 2, 4, 5], ids=lambda s: f"shift-{s}")
def test_no_shifted_plan_is_accepted_without_its_constraint_check(shift: int) -> None:
    """A solved plan (N = 5), then a failing solver; the robot does what was planned, and at
    shift ``shift`` an obstacle appears 2 m ahead. The shifted plan runs into it: its solved
    steps fail the check (shifts 1-4), and after N-1 shifts no solved step is left to check
    (shift 5), so it must not be taken either: VO or braking, never the shifted plan."""
    n = 5
    policy = VOMPCPlanner(SPEC, robot_model="point", horizon=n)
    scene = Scene(SPEC, (0.0, 0.0), (20.0, 0.0), [Obstacle((60.0, 60.0)), Obstacle((0.0, 0.0))])
    far, blocker = scene.obstacle_arrays()[0][:1], np.zeros((1, 2))
    position, velocity = np.zeros(2), np.array([1.0, 0.0])
    fake = FakeSolver(inner=policy.solvers[0], succeed_first=1)
    policy.solvers = (fake,)
    for k in range(shift + 1):
        if k == shift:
            blocker = position + np.array([2.0, 0.0])
        pos = np.vstack([far, blocker]) if k == shift else far
        obs = make_observation(
            scene, position, velocity, pos, np.zeros_like(pos), np.full(len(pos), 0.4)
        )
        policy.act(obs)
        plan = policy.debug.planned_velocities
        position, velocity = position + SPEC.dt * plan[0], plan[0].copy()
        if k == 0:
            assert policy.debug.fallback == ""
    # Before the blocker, the shifted plan competes with VO and holding on cost (either
    # may win); once it runs into the blocker it is never the least bad.
    assert policy.debug.fallback != FALLBACK_SHIFTED


def test_solvers_can_be_injected_at_construction() -> None:
    """The seam: any PlanSolver; the default ones are CasADi solvers implementing it."""
    assert all(
        isinstance(s, PlanSolver)
        for s in VOMPCPlanner(SPEC, robot_model="point", horizon=3).solvers
    )
    fake = FakeSolver(np.full(2 * N_STEPS, 50.0))
    policy = planners.make("vo-mpc", SPEC, solvers=[fake])
    policy.act(one_obstacle_obs(SCENES["crossing_90"], (0.0, 0.0), (1.0, 0.0)))
    assert fake.calls == 1 and policy.retries == 0  # one solver: no retry
    assert policy.last_status == "Forced_Failure" and policy.debug.fallback == FALLBACK_VO


def test_margin_already_entered_is_not_infeasible() -> None:
    """Inside the safety margin of a static obstacle: a plan, not a fallback, moving out."""
    policy = VOMPCPlanner(SPEC, robot_model="point")
    scene = Scene(SPEC, (0.0, 0.0), (-6.0, 0.0), [Obstacle((0.85, 0.0))])  # gap 0.05 < 0.1
    rec = Recorder(policy)
    rollout = run_closed_loop(policy, scene, max_steps=150, on_step=rec)
    assert rollout.reached and rollout.min_clearance >= 0.0
    assert policy.total_fallbacks == 0


# ---------------------------------------------------------------------------------------
# Solver options
# ---------------------------------------------------------------------------------------

SOLVER_OPTIONS = [
    *({"qp_solver": qp} for qp in QP_SOLVERS),
    *({"hessian": h} for h in HESSIANS if h != "convex"),
    {"solver": "ipopt"},
    {"solver": "ipopt", "hessian": "exact"},
    {"solver": "ipopt", "hessian": "limited-memory"},
]


@pytest.mark.parametrize("options", SOLVER_OPTIONS, ids=lambda o: "-".join(o.values()))
def test_every_solver_option_plans_a_feasible_first_step(options: dict[str, str]) -> None:
    policy = VOMPCPlanner(SPEC, robot_model="point", horizon=8, **options)
    scene = SCENES["two_crossing"]
    for k in range(3):
        position = np.array([0.1 * k, 0.0])
        policy.act(one_obstacle_obs(scene, position, np.array([1.0, 0.0])))
        assert policy.debug.fallback == "", (options, policy.last_status)
    assert policy.builds == 1


def test_jit_compiles_once_and_matches(tmp_path) -> None:
    """The compiled problem is cached by hash, reused, and solves like the interpreted one."""
    small = {"horizon": 3, "constraint_slots": 1, "retry_exact": False}
    obs = one_obstacle_obs(SCENES["crossing_90"], (0.0, 0.0), (1.0, 0.0))
    plain = VOMPCPlanner(SPEC, robot_model="point", **small)
    compiled = VOMPCPlanner(SPEC, robot_model="point", jit=True, cache_dir=str(tmp_path), **small)
    (solver,) = compiled.solvers
    library = solver.library
    assert library.parent == tmp_path and library.exists()
    stamp = os.stat(library).st_mtime_ns
    again = VOMPCPlanner(SPEC, robot_model="point", jit=True, cache_dir=str(tmp_path), **small)
    assert [s.library for s in again.solvers] == [library]
    assert os.stat(library).st_mtime_ns == stamp
    for policy in (plain, compiled):
        policy.act(obs)
    np.testing.assert_allclose(
        compiled.debug.planned_velocities, plain.debug.planned_velocities, atol=1e-6
    )


# ---------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("horizon", 0),
        ("step_dt", -0.1),
        ("tau", 0.0),
        ("w_goal", -1.0),
        ("safety_margin", math.nan),
        ("constraint_slots", 2.5),
        ("solver", "snopt"),
        ("qp_solver", "gurobi"),
        ("hessian", "bfgs"),
        ("jit", "yes"),
        ("waypoints", ((1.0, 2.0, 3.0),)),
    ],
)
def test_bad_config_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        VOMPCConfig(**{field: value})


def test_options_and_registry() -> None:
    policy = planners.make("vo-mpc", SPEC, horizon=5, tau=2.0)
    assert isinstance(policy, VOMPCPlanner)
    assert policy.config.horizon == 5 and policy.config.tau == 2.0
    base = VOMPCConfig(horizon=7)
    assert VOMPCPlanner(SPEC, base, w_smooth=1.0).config == dataclasses.replace(base, w_smooth=1.0)
    with pytest.raises(ValueError, match="horizn"):
        VOMPCPlanner(SPEC, robot_model="point", horizn=5)
    with pytest.raises(ValueError, match="velocity"):
        VOMPCPlanner(dataclasses.replace(SPEC, action_mode="wheels"))


def test_tracker_config_is_nested_with_vo_mpcs_defaults() -> None:
    """VO-MPC's tracker: TrackerConfig's defaults but inflation_k = 1 (its own default is
    2) and adaptive inflation (its own default is the fixed schedule), run at the control
    period; overridable as a TrackerConfig or a mapping."""
    assert VOMPCConfig().tracker == VO_MPC_TRACKER == TrackerConfig(inflation_k=1.0, adaptive=True)
    assert TrackerConfig().inflation_k == 2.0 and not TrackerConfig().adaptive
    policy = VOMPCPlanner(SPEC, robot_model="point", horizon=3)
    assert policy.tracker.config == TrackerConfig(dt=SPEC.dt, inflation_k=1.0, adaptive=True)
    mapped = VOMPCPlanner(
        SPEC, robot_model="point", horizon=3, tracker={"inflation_k": 2.0, "max_inflation": 0.5}
    )
    assert mapped.tracker.config == TrackerConfig(
        dt=SPEC.dt, inflation_k=2.0, max_inflation=0.5, adaptive=True
    )
    given_cfg = TrackerConfig(dt=SPEC.dt, position_noise=0.2)
    assert (
        VOMPCPlanner(SPEC, robot_model="point", horizon=3, tracker=given_cfg).tracker.config
        == given_cfg
    )
    with pytest.raises(ValueError, match=r"tracker\.dt"):
        VOMPCPlanner(SPEC, robot_model="point", tracker=TrackerConfig(dt=2 * SPEC.dt))
    with pytest.raises(ValueError, match="tracker"):
        VOMPCConfig.from_options(tracker={"inflation": 2.0})
    with pytest.raises(ValueError, match=r"VOMPCConfig\.tracker"):
        VOMPCConfig(tracker={"inflation_k": 2.0})
    with pytest.raises(ValueError, match=r"TrackerConfig\.inflation_k"):
        VOMPCConfig(tracker=TrackerConfig(inflation_k=-1.0))
    with pytest.raises(ValueError, match="max_obstacles"):  # renamed: constraint_slots
        VOMPCPlanner(SPEC, robot_model="point", max_obstacles=3)


# ---------------------------------------------------------------------------------------
# Relevance of tracks (property test against brute force)
# ---------------------------------------------------------------------------------------


def _forecast(pos: np.ndarray, vel: np.ndarray, n: int, dt: float) -> Forecast:
    """Constant-velocity forecast of H obstacles, zero covariance."""
    k = np.arange(n + 1) * dt
    positions = pos[:, None, :] + vel[:, None, :] * k[None, :, None]
    velocities = np.broadcast_to(vel[:, None, :], positions.shape).copy()
    h = len(pos)
    return Forecast(
        ids=np.arange(h),
        radii=np.full(h, 0.4),
        positions=positions,
        velocities=velocities,
        position_cov=np.zeros((h, n + 1, 2, 2)),
        sigma=np.zeros((h, n + 1)),
        inflated_radii=np.full((h, n + 1), 0.4),
        dt=dt,
    )


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-25.0, 25.0), min_size=2, max_size=2),
    st.lists(st.floats(-1.5, 1.5), min_size=2, max_size=2),
    st.integers(0, 2**32 - 1),
)
def test_irrelevant_tracks_never_constrain_any_plan(obstacle, velocity, seed) -> None:
    """A track switched off as irrelevant stays clear of every plan within the speed limit.

    Brute force: random plans (N, 2) with |v_k| <= v_max plus the worst one (full speed
    straight at the obstacle); for each step the sampled closest approach over [0, tau]
    of the robot (from p_{k-1}, at v_k) and the obstacle (from its forecast at k-1, at its
    velocity) must exceed the combined radius.
    """
    n, dt, tau, v_max, radius = 10, 0.1, 3.0, SPEC.max_speed, 0.9
    forecast = _forecast(np.array([obstacle]), np.array([velocity]), n, dt)
    combined = np.full((1, n + 1), radius)
    if relevant_tracks(forecast, np.zeros(2), combined, v_max, dt, tau)[0]:
        return
    rng = np.random.default_rng(seed)
    plans = rng.normal(size=(64, n, 2))
    speeds = v_max * rng.uniform(0.0, 1.0, (64, n))
    plans *= (speeds / np.hypot(plans[..., 0], plans[..., 1]))[..., None]
    toward = np.asarray(obstacle) / max(math.hypot(*obstacle), 1e-9)
    plans[0] = v_max * toward
    starts = dt * np.concatenate([np.zeros((64, 1, 2)), np.cumsum(plans, axis=1)[:, :-1]], axis=1)
    t = np.linspace(0.0, tau, 301)
    rel = forecast.positions[0, :n][None] - starts  # (64, N, 2)
    w = plans - forecast.velocities[0, :n][None]
    gap = rel[..., None, :] - w[..., None, :] * t[:, None]  # (64, N, T, 2)
    assert np.hypot(gap[..., 0], gap[..., 1]).min() > radius


def test_relevance_keeps_obstacles_that_can_be_reached() -> None:
    """The bound is not vacuous: a near obstacle on the robot's way is relevant."""
    forecast = _forecast(np.array([[5.0, 0.0], [40.0, 0.0]]), np.zeros((2, 2)), 10, 0.1)
    combined = np.full((2, 11), 0.9)
    relevant = relevant_tracks(forecast, np.zeros(2), combined, SPEC.max_speed, 0.1, 3.0)
    assert relevant.tolist() == [True, False]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=20, max_size=20),
    st.floats(0.0, 1.5),
    st.floats(-math.pi, math.pi),
)
def test_within_limits_meets_both_limits(values, speed0, angle0) -> None:
    """Brute-force check of each step's two discs; feasible plans pass through unchanged."""
    v_max, dv_max = 1.5, 0.15
    v0 = speed0 * np.array([math.cos(angle0), math.sin(angle0)])
    plan = np.array(values).reshape(10, 2)
    out = within_limits(plan, v0, v_max, dv_max)
    steps = np.diff(np.vstack([v0, out]), axis=0)
    assert np.all(np.hypot(out[:, 0], out[:, 1]) <= v_max + 1e-12)
    assert np.all(np.hypot(steps[:, 0], steps[:, 1]) <= dv_max + 1e-12)
    np.testing.assert_allclose(within_limits(out, v0, v_max, dv_max), out, rtol=0, atol=1e-12)
    held = np.tile(v0, (10, 1))  # holding v0 is feasible when |v0| <= v_max: left as is
    if math.hypot(v0[0], v0[1]) <= v_max:
        np.testing.assert_array_equal(within_limits(held, v0, v_max, dv_max), held)
    else:  # speed0 = v_max can round a hair above it: then pulled onto the speed limit
        event("v0 rounds above v_max")
        assert np.all(np.hypot(*within_limits(held, v0, v_max, dv_max).T) <= v_max)


def test_nearest_obstacles_fill_the_slots() -> None:
    policy = VOMPCPlanner(SPEC, robot_model="point", constraint_slots=2)
    distances = [6.0, 3.0, 9.0, 4.0, 12.0]
    obstacles = [Obstacle((d, 2.0)) for d in distances]
    scene = Scene(SPEC, (0.0, 0.0), (20.0, 0.0), obstacles)
    policy.act(one_obstacle_obs(scene, (0.0, 0.0), (0.0, 0.0)))
    vos = policy.debug.velocity_obstacles
    np.testing.assert_allclose(np.sort(vos.distance), np.hypot([3.0, 4.0], 2.0), atol=1e-5)


def test_step_taus_end_every_step_at_the_same_instant() -> None:
    """tau_k = max(tau - (k-1) dt, dt) with shrinking, else tau; bad input raises."""
    np.testing.assert_allclose(step_taus(3.0, 4, 0.5), [3.0, 2.5, 2.0, 1.5])
    np.testing.assert_allclose(step_taus(1.0, 5, 0.3), [1.0, 0.7, 0.4, 0.3, 0.3])
    np.testing.assert_allclose(step_taus(3.0, 3, 0.1, shrink=False), [3.0, 3.0, 3.0])
    for args in ((0.0, 3, 0.1), (3.0, 0, 0.1), (3.0, 3, -0.1)):
        with pytest.raises(ValueError):
            step_taus(*args)


def test_constant_tau_rows_without_shrinking() -> None:
    """shrink_tau=False: every step's VO row is truncated at tau (checked on a plan that
    would hit the obstacle after 2 s from step 10's start: inside only with tau there)."""
    const = VOMPCPlanner(SPEC, robot_model="point", shrink_tau=False, horizon=10)
    shrink = VOMPCPlanner(SPEC, robot_model="point", horizon=10)
    scene = SCENES["head_on_static"]
    obs = make_observation(scene, np.zeros(2), np.zeros(2), *scene.obstacle_arrays())
    rows = {}
    for name, policy in (("const", const), ("shrink", shrink)):
        seen: dict[str, np.ndarray] = {}
        policy.solvers = tuple(SpySolver(s, seen) for s in policy.solvers)
        policy.act(obs)
        # creep toward the static obstacle at x = 5 (combined radius ~1.1 m) at 1.4 m/s
        plan = np.tile([1.4, 0.0], (10, 1)) * np.r_[np.zeros(9), 1.0][:, None]
        g = np.asarray(policy.problem.constraints(plan.ravel(), seen["params"])).ravel()
        rows[name] = g[: 10 * policy.config.constraint_slots : policy.config.constraint_slots]
    # step 10 starts at the origin: closest approach 5 - 1.4 tau_10: tau = 3 reaches the
    # obstacle, tau_10 = 3 - 0.9 = 2.1 stops 2.06 m short of its centre
    assert rows["const"][-1] > 0.0 > rows["shrink"][-1]
    np.testing.assert_allclose(rows["const"][0], rows["shrink"][0])


def test_highway_ramp_seed_1_reaches_the_exit() -> None:
    """HighwayRamp seed 1: with one tau at every step the robot was carried along with the
    traffic into the end wall at x = 12 m; with tau_k it cuts across to the exit. (The
    options of the time, before issue 26 made the first step hard and the shield a
    default: with those the robot still succeeds here, its plan reaching x = 9.1 m.)"""
    import gymnasium as gym

    import vo_gym  # noqa: F401  (registers the envs)

    env = gym.make("vo_gym/HighwayRamp-v1")
    policy = planners.make("vo-mpc", env, hard_steps=0, shield=False)
    obs, info = env.reset(seed=1)
    policy.reset(seed=1)
    xs = []
    while True:
        obs, _, term, trunc, info = env.step(policy.act(obs))
        xs.append(policy.debug.planned_positions[0, 0])
        if term or trunc:
            break
    env.close()
    assert info["outcome"] == "success"
    assert max(xs) < 9.0  # never carried far past the exit at x = 3 m


def test_scurve_dense_seed_5020_reaches_the_goal() -> None:
    """Issue 9's reproduction: SCurve with 4-6 obstacles, seed 5020. VO-MPC used to brake
    from step 1 and be hit at 1.4 s (VO solves it in 10.2 s)."""
    import gymnasium as gym

    import vo_gym  # noqa: F401  (registers the envs)

    env = gym.make("vo_gym/SCurve-v1", n_obstacles_range=(4, 6))
    policy = planners.make("vo-mpc", env)
    obs, info = env.reset(seed=5020)
    policy.reset(seed=5020)
    kinds = []
    while True:
        obs, _, term, trunc, info = env.step(policy.act(obs))
        kinds.append(policy.debug.fallback)
        if term or trunc:
            break
    env.close()
    assert info["outcome"] == "success", (info["outcome"], policy.counters)
    assert FALLBACK_BRAKE not in kinds and policy.steps * env.unwrapped.dt <= 10.2


def test_soft_constraints_plan_through_an_infeasible_scene() -> None:
    """Overlapping an obstacle's inflated disc: the hard problem has no plan (fallback);
    the soft one (soft at every step: ``hard_steps=0``) returns the plan of least
    violation, counted in soft_steps; with the default first step hard it re-solves all
    soft (``relax_hard_steps``, the default), and without that it falls back too."""
    scene = Scene(SPEC, (0.0, 0.0), (10.0, 0.0), [Obstacle((0.5, 0.0), (-0.5, 0.0))])
    obs = one_obstacle_obs(scene, (0.0, 0.0), (1.0, 0.0))
    hard = VOMPCPlanner(SPEC, robot_model="point", soft_constraints=False)
    hard.act(obs)
    assert hard.total_fallbacks == 1 and hard.soft_steps == 0
    first_hard = VOMPCPlanner(SPEC, robot_model="point", relax_hard_steps=False)
    first_hard.act(obs)
    assert first_hard.total_fallbacks == 1 and first_hard.relaxed_steps == 0
    relaxed = VOMPCPlanner(SPEC, robot_model="point")
    relaxed.act(obs)
    assert relaxed.total_fallbacks == 0 and relaxed.relaxed_steps == 1
    assert relaxed.soft_steps == 1 and relaxed.debug.relaxed and relaxed.builds == 2
    soft = VOMPCPlanner(SPEC, robot_model="point", hard_steps=0)
    soft.act(obs)
    assert soft.total_fallbacks == 0 and soft.soft_steps == 1 and soft.debug.slack > 0.0
    assert soft.counters["soft_steps"] == 1 and soft.counters["steps"] == 1
    assert soft.problem.n_x == 2 * soft.problem.n_steps + soft.problem.n_slots + 1


def test_soft_and_hard_agree_where_the_hard_problem_is_feasible() -> None:
    """The exact penalty: on a feasible scene, soft and hard plan the same (to tolerance)."""
    soft, hard = (
        VOMPCPlanner(SPEC, robot_model="point"),
        VOMPCPlanner(SPEC, robot_model="point", soft_constraints=False),
    )
    obs = one_obstacle_obs(SCENES["crossing_90"], (0.0, 0.0), (1.0, 0.0))
    soft.act(obs)
    hard.act(obs)
    assert soft.debug.slack == 0.0 and soft.soft_steps == 0
    np.testing.assert_allclose(
        soft.debug.planned_velocities, hard.debug.planned_velocities, atol=1e-3
    )


def _forecast_with_inflation(inflation: np.ndarray) -> Forecast:
    """A Forecast of H static tracks whose inflation [m] over N+1 instants is given (H, N+1)."""
    h, n1 = inflation.shape
    radii = np.full(h, 0.4)
    zeros = np.zeros((h, n1, 2))
    return Forecast(
        ids=np.arange(h),
        radii=radii,
        positions=zeros + 5.0,
        velocities=zeros,
        position_cov=np.zeros((h, n1, 2, 2)),
        sigma=inflation,
        inflated_radii=radii[:, None] + inflation,
        dt=0.1,
    )


def test_adaptive_horizon_shortens_for_a_poor_forecast_only() -> None:
    """A poorly forecast track (inflation growing fast) has its VO rows switched off
    beyond the trusted steps (at least min_trusted_steps); a good one keeps all N."""
    n = 10
    good = np.linspace(0.0, 0.2, n + 1)
    poor = np.linspace(0.0, 2.0, n + 1)  # 0.2 m per step: > 0.5 m from step 3
    steps = trusted_steps(_forecast_with_inflation(np.vstack([good, poor])), n, 0.5, 2)
    assert steps.tolist() == [n, 2]
    steps = trusted_steps(_forecast_with_inflation(np.vstack([good, poor])), n, 0.5, 3)
    assert steps.tolist() == [n, 3]
    # In the planner: the activity parameters follow (slot 0 on at every step).
    policy = VOMPCPlanner(
        SPEC, robot_model="point", adaptive_horizon=True, trust_inflation=1e-9, min_trusted_steps=2
    )
    seen: dict[str, np.ndarray] = {}
    policy.solvers = (SpySolver(policy.solvers[0], seen),)
    policy.act(one_obstacle_obs(SCENES["crossing_90"], (0.0, 0.0), (1.0, 0.0)))
    k = policy.problem.n_slots
    active = seen["params"][-n * k - 8 : -8].reshape(n, k)  # before the 4 walls and flags
    assert active[:, 0].tolist() == [1.0] * 2 + [0.0] * (n - 2)
    assert not active[:, 1:].any()


# ---------------------------------------------------------------------------------------
# Static geometry and declared noise
# ---------------------------------------------------------------------------------------


def with_map(obs: dict[str, np.ndarray], bounds=None, circles=()) -> dict[str, np.ndarray]:
    """``obs`` with the arena ``bounds`` (4,) [m] and static ``circles`` (S, 3) [m]."""
    out = dict(obs)
    if bounds is not None:
        out["bounds"] = np.asarray(bounds, dtype=np.float32)
    circles = np.asarray(circles, dtype=np.float32).reshape(-1, 3)
    out["static_circles"] = circles.ravel()
    out["static_mask"] = np.ones(len(circles), dtype=np.int8)
    return out


@pytest.mark.parametrize("soft", [True, False], ids=["soft", "hard"])
def test_walls_bound_every_planned_position(soft: bool) -> None:
    """A wall at y = 1 m, the goal beyond it: every planned position stays inside the arena
    shrunk by robot radius + margin (the plan slides along the wall)."""
    policy = VOMPCPlanner(SPEC, robot_model="point", soft_constraints=soft, constraint_slots=2)
    scene = Scene(SPEC, (0.0, 0.0), (5.0, 5.0), [Obstacle((60.0, 60.0))])
    bounds = (-10.0, -10.0, 10.0, 1.0)
    limit = 1.0 - SPEC.radius - policy.config.safety_margin
    position, velocity = np.zeros(2), np.zeros(2)
    for _ in range(20):
        obs = with_map(one_obstacle_obs(scene, position, velocity), bounds)
        policy.act(obs)
        planned = policy.debug.planned_positions
        assert np.all(planned[:, 1] <= limit + 1e-4), planned[:, 1].max()
        position, velocity = planned[1].copy(), policy.debug.planned_velocities[0].copy()
    assert policy.total_fallbacks == 0 and position[0] > 1.0  # it slid toward the goal's x


def test_static_circles_fill_slots_as_still_uninflated_obstacles() -> None:
    """A static circle on the straight line to the goal is avoided, held in a slot with a
    negative id, zero velocity and its bare radius (no inflation)."""
    policy = VOMPCPlanner(SPEC, robot_model="point")
    scene = Scene(SPEC, (0.0, 0.0), (6.0, 0.0), [Obstacle((60.0, 60.0))])
    position, velocity = np.zeros(2), np.zeros(2)
    closest = np.inf
    for k in range(80):
        obs = with_map(one_obstacle_obs(scene, position, velocity), circles=[(3.0, 0.0, 0.5)])
        policy.act(obs)
        forecast = policy.debug.forecast
        if k == 0:
            assert forecast.ids[-1] < -1 and np.all(forecast.velocities[-1] == 0.0)
            np.testing.assert_allclose(forecast.inflated_radii[-1], 0.5)
        position, velocity = (
            policy.debug.planned_positions[1].copy(),
            policy.debug.planned_velocities[0].copy(),
        )
        closest = min(closest, math.dist(position, (3.0, 0.0)))
    assert closest >= 0.5 + SPEC.radius and position[0] > 4.0
    assert policy.total_fallbacks == 0


def test_tracker_takes_the_declared_sensor_noise() -> None:
    """The env's declared noise (> 0) replaces the tracker config's; 0 keeps it."""
    noisy = dataclasses.replace(SPEC, position_noise=0.15, velocity_noise=0.3)
    tracker = VOMPCPlanner(noisy, horizon=3).tracker.config
    assert (tracker.position_noise, tracker.velocity_noise) == (0.15, 0.3)
    own = VOMPCPlanner(SPEC, robot_model="point", horizon=3).tracker.config
    assert own.position_noise == VO_MPC_TRACKER.position_noise
    assert own.velocity_noise == VO_MPC_TRACKER.velocity_noise


@pytest.mark.parametrize("over, repaired", [(0.01, True), (0.4, False)])
def test_a_plan_just_outside_the_limits_is_pulled_inside_not_rejected(
    over: float, repaired: bool
) -> None:
    """An SQP stopped by its iteration limit returns an iterate a little outside the
    velocity-change limit: with soft constraints it is pulled inside (and accepted, no
    fallback); one far outside (beyond LIMIT_REPAIR_TOL) is still rejected."""
    v0 = np.array([1.0, 0.0])
    dv_max = SPEC.max_accel * SPEC.dt
    step = np.array([dv_max + over, 0.0])  # the first change exceeds the limit by `over`
    probe = VOMPCPlanner(SPEC, robot_model="point")
    x = np.zeros(probe.problem.n_x)
    x[: 2 * N_STEPS] = np.tile(v0 + step, N_STEPS)
    excess = (dv_max + over) ** 2 - dv_max**2  # [m²/s²], the squared row's violation
    assert (excess <= LIMIT_REPAIR_TOL) == repaired
    policy = VOMPCPlanner(SPEC, robot_model="point", solvers=[FakeSolver(x)], extra_starts=())
    policy.act(one_obstacle_obs(SCENES["crossing_90"], (0.0, 0.0), v0))
    if repaired:
        assert policy.debug.fallback == "" and policy.total_fallbacks == 0
        assert policy.repairs == 1 and policy.counters["repairs"] == 1
        plan = policy.debug.planned_velocities
        np.testing.assert_allclose(plan[0], v0 + np.array([dv_max, 0.0]), atol=1e-9)  # limit
        assert np.all(np.hypot(*(np.diff(plan, axis=0)).T) <= dv_max + 1e-9)
    else:
        assert policy.debug.fallback != "" and policy.total_fallbacks == 1
        assert policy.repairs == 0
