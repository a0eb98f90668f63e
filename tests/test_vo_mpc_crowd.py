"""VO-MPC among people (issue 26): the holonomic spec, hard leading steps, one slack per
row, and the shield that never executes a first velocity inside the current uninflated VO
while classic VO finds one outside."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _scenes import Obstacle, Scene, default_spec, make_observation
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
from planners.vo import PENETRATION_TOL, VOConfig, in_any_vo, select_velocity, vo_penetration
from planners.vo_mpc import SolverResult, VOMPCConfig, VOMPCPlanner
from vo_gym.interface import parse_observation

SPEC = default_spec()  # dt 0.1 s, 1.5 m/s, 1.5 m/s^2, radius 0.4 m
HOLONOMIC = dataclasses.replace(default_spec(dt=0.25, max_speed=1.0), kinematics="holonomic")


class FixedPlan:
    """A :class:`PlanSolver` returning one fixed plan (N, 2) [m/s] (slacks 0)."""

    def __init__(self, plan: np.ndarray, n_x: int) -> None:
        self.x = np.zeros(n_x)
        self.x[: plan.size] = plan.ravel()
        self.calls = 0

    def solve(self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None) -> SolverResult:
        self.calls += 1
        return SolverResult(self.x.copy(), None, "Solve_Succeeded", True)


def head_on_obs(spec=HOLONOMIC, gap: float = 3.0) -> dict[str, np.ndarray]:
    """The robot at rest at the origin, goal 10 m ahead; a person ``gap`` m ahead walking
    at it at 1 m/s."""
    scene = Scene(spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((gap, 0.0), (-1.0, 0.0), 0.3)])
    pos, vel, rad = scene.obstacle_arrays()
    return make_observation(scene, np.zeros(2), np.zeros(2), pos, vel, rad)


def straight_planner(
    shield: bool, target: str = "nearest", spec=HOLONOMIC, empty_rav: bool = False
) -> VOMPCPlanner:
    """A soft VO-MPC whose solver always plans 'straight at the goal at 0.15 m/s', its
    shield testing VO^tau (3 s) as classic VO's defaults do."""
    policy = VOMPCPlanner(
        spec, horizon=5, hard_steps=0, shield=shield, shield_target=target,
        shield_empty_rav=empty_rav, robot_model="point", shield_tau=None,
    )  # fmt: skip
    plan = np.tile([0.15, 0.0], (5, 1))
    policy.solvers = (FixedPlan(plan, policy.problem.n_x),)
    return policy


# --------------------------------------------------------------------------- the spec


def test_holonomic_spec_plans_over_the_whole_speed_disc() -> None:
    policy = VOMPCPlanner(HOLONOMIC, horizon=4)
    n = policy.problem.n_steps
    change_rows = policy.problem.ubg[-n:]
    np.testing.assert_allclose(change_rows, (2.0 * HOLONOMIC.max_speed) ** 2)
    # classic VO's RV is the speed disc: the reverse of the current velocity is sampled
    sel = select_velocity(
        HOLONOMIC, np.array([1.0, 0.0]), np.array([1.0, 0.0]), np.zeros((0, 2)),
        np.zeros((0, 2)), np.zeros(0),
    )  # fmt: skip
    assert np.hypot(*sel.candidates.T).max() == pytest.approx(1.0)
    assert (sel.candidates[:, 0] < -0.9).any()
    # the point model's rows for the GBM spec: its acceleration disc
    gbm = VOMPCPlanner(default_spec(dt=0.25, max_speed=1.0), horizon=4, robot_model="point")
    np.testing.assert_allclose(gbm.problem.ubg[-n:], (1.5 * 0.25) ** 2)


def test_the_forecast_defaults_follow_the_robot_kinematics() -> None:
    """Issue 26, round 8: the holonomic robot's defaults forecast the tracked people by a
    social-force rollout; the GBM's keep the constant-acceleration Kalman filter (rounds 6
    and 7); an explicit tracker option replaces one field and keeps the rest."""
    holo = VOMPCPlanner(HOLONOMIC, horizon=4)
    assert (holo.config.tracker.forecast, holo.config.tracker.inflation_k) == ("social-force", 0.0)
    assert holo.tracker.config.forecast == "social-force"
    gbm = VOMPCPlanner(default_spec(dt=0.25, max_speed=1.0), horizon=4)
    assert gbm.config.tracker.forecast == "ca"
    # round 10: the GBM plans on its own reachable set; the holonomic robot on its disc;
    # round 11: the GBM's first velocity keeps an escape
    assert (gbm.config.robot_model, holo.config.robot_model) == ("gbm", "point")
    assert (gbm.config.escape_check, holo.config.escape_check) == (True, False)
    # round 12: the GBM's shield looks 2 s ahead, the plan's rows keep tau 3 s
    assert (gbm.config.shield_tau, gbm.config.tau, holo.config.shield_tau) == (2.0, 3.0, None)
    assert gbm._vo_fallback.tau == 2.0 and holo._vo_fallback.tau == 3.0
    assert VOMPCConfig().robot_model == "point"  # an explicit config is used as it is
    assert gbm.config.tracker.inflation_k == VOMPCConfig().tracker.inflation_k
    kept = VOMPCPlanner(HOLONOMIC, horizon=4, tracker={"forecast": "ca"})
    assert (kept.config.tracker.forecast, kept.config.tracker.inflation_k) == ("ca", 0.0)
    # the rollout moves the forecast: two people walking at each other, 0.2 m apart
    # sideways, bend away from each other; constant acceleration keeps them on their lines
    scene = Scene(
        HOLONOMIC, (0.0, -3.0), (10.0, -3.0),
        [Obstacle((3.0, 0.0), (-1.0, 0.0), 0.3), Obstacle((1.0, 0.2), (1.0, 0.0), 0.3)],
    )  # fmt: skip
    pos, vel, rad = scene.obstacle_arrays()
    obs = make_observation(scene, np.zeros(2), np.zeros(2), pos, vel, rad)
    means = {}
    for name, policy in (("social-force", holo), ("ca", kept)):
        policy.reset()
        policy.act(obs)
        means[name] = policy.tracker.forecast(8).positions
    np.testing.assert_allclose(means["ca"][:, :, 1], [[0.0], [0.2]] * np.ones(9), atol=1e-9)
    lateral = means["social-force"][:, -1, 1] - np.array([0.0, 0.2])
    assert lateral[0] < -1e-3 and lateral[1] > 1e-3  # each steps away from the other


# --------------------------------------------------------------------------- the shield


def test_shield_replaces_a_first_velocity_inside_the_current_vo() -> None:
    obs = head_on_obs()
    parsed = parse_observation(obs)
    vo = VOConfig(tau=3.0, safety_margin=0.1)
    args = (parsed.obstacle_positions, parsed.obstacle_velocities, parsed.obstacle_radii, vo)
    plain = straight_planner(shield=False)
    plain.act(obs)
    assert in_any_vo(HOLONOMIC, plain.debug.planned_velocities[:1], *args)[0]
    assert plain.counters["shielded_steps"] == 0 and not plain.debug.shielded
    for target in ("nearest", "vo"):
        policy = straight_planner(shield=True, target=target)
        policy.act(obs)
        first = policy.debug.planned_velocities[0]
        assert not in_any_vo(HOLONOMIC, first[None], *args)[0]
        assert policy.counters["shielded_steps"] == 1 and policy.debug.shielded
        assert np.hypot(*first) <= HOLONOMIC.max_speed + 1e-9
        if target == "vo":
            np.testing.assert_allclose(first, select_velocity(
                HOLONOMIC, np.zeros(2), policy.debug.ideal_velocity, *args[:3], vo
            ).velocity)  # fmt: skip
    # "nearest" moves the plan's first velocity no farther than classic VO's choice does
    nearest, classic = straight_planner(True, "nearest"), straight_planner(True, "vo")
    nearest.act(obs)
    classic.act(obs)
    gap = [np.hypot(*(p.debug.planned_velocities[0] - [0.15, 0.0])) for p in (nearest, classic)]
    assert gap[0] <= gap[1] + 1e-12


def test_shield_leaves_a_safe_first_velocity_alone() -> None:
    obs = head_on_obs(gap=30.0)  # the person is beyond reach within tau
    policy = straight_planner(shield=True)
    policy.act(obs)
    np.testing.assert_allclose(policy.debug.planned_velocities[0], [0.15, 0.0])
    assert policy.counters["shielded_steps"] == 0


@pytest.mark.parametrize(
    ("tau", "shield_tau", "fires"),
    [(2.0, None, False), (2.0, 3.0, True), (3.0, None, True), (3.0, 2.0, False)],
)
def test_shield_tau_sets_the_horizon_of_the_shields_test(tau, shield_tau, fires) -> None:
    # a plan at 0.15 m/s meets the person 3.6 m ahead after (3.6 - 0.8) / 1.15 = 2.43 s
    # (radii 0.4 + 0.3, margin 0.1): inside VO^3 s, outside VO^2 s
    obs = head_on_obs(gap=3.6)
    policy = VOMPCPlanner(
        HOLONOMIC, horizon=5, hard_steps=0, robot_model="point", tau=tau, shield_tau=shield_tau
    )
    policy.solvers = (FixedPlan(np.tile([0.15, 0.0], (5, 1)), policy.problem.n_x),)
    policy.act(obs)
    assert policy.counters["shielded_steps"] == int(fires)
    moved = not np.allclose(policy.debug.planned_velocities[0], [0.15, 0.0])
    assert moved == fires


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan"), "3"])
def test_shield_tau_refuses_a_value_outside_its_range(bad) -> None:
    with pytest.raises(ValueError, match=r"VOMPCConfig\.shield_tau"):
        VOMPCConfig(shield_tau=bad)


def test_shield_does_nothing_when_classic_vo_has_no_free_velocity() -> None:
    # the GBM spec's robot at rest reaches 0.15 m/s in a step: too little to leave the VO
    # of a person 3 m ahead walking at it, so classic VO's RAV is empty
    obs = head_on_obs(SPEC)
    parsed = parse_observation(obs)
    sel = select_velocity(
        SPEC, np.zeros(2), np.array([1.5, 0.0]), parsed.obstacle_positions,
        parsed.obstacle_velocities, parsed.obstacle_radii, VOConfig(),
    )  # fmt: skip
    assert sel.rav_empty
    policy = straight_planner(shield=True, spec=SPEC)
    policy.act(obs)
    assert policy.counters["shielded_steps"] == 0
    np.testing.assert_allclose(policy.debug.planned_velocities[0], [0.15, 0.0])


def test_shield_takes_classic_vos_least_bad_velocity_when_its_rav_is_empty() -> None:
    # the same scene: RAV empty, and the plan's 0.15 m/s straight at the person penetrates
    # deeper than classic VO's empty-RAV choice, which shield_empty_rav executes instead
    obs = head_on_obs(SPEC)
    parsed = parse_observation(obs)
    args = (parsed.obstacle_positions, parsed.obstacle_velocities, parsed.obstacle_radii)
    policy = straight_planner(shield=True, spec=SPEC, empty_rav=True)
    policy.act(obs)
    sel = select_velocity(SPEC, np.zeros(2), policy.debug.ideal_velocity, *args, VOConfig())
    assert sel.rav_empty and sel.fallback
    first = policy.debug.planned_velocities[0]
    np.testing.assert_allclose(first, sel.velocity)
    assert policy.counters["shielded_steps"] == 1 and policy.debug.shielded
    deeper, chosen = vo_penetration(SPEC, np.array([[0.15, 0.0], first]), *args, VOConfig())
    assert chosen == pytest.approx(sel.penetration)
    assert deeper > chosen + PENETRATION_TOL


def test_shield_keeps_a_plan_no_deeper_than_classic_vos_choice_when_rav_is_empty() -> None:
    obs = head_on_obs(SPEC)
    parsed = parse_observation(obs)
    args = (parsed.obstacle_positions, parsed.obstacle_velocities, parsed.obstacle_radii)
    probe = straight_planner(shield=True, spec=SPEC, empty_rav=True)
    probe.act(obs)
    least_bad = probe.debug.planned_velocities[0].copy()  # classic VO's empty-RAV choice
    policy = VOMPCPlanner(
        SPEC, horizon=5, hard_steps=0, shield=True, shield_empty_rav=True, robot_model="point",
        shield_tau=None,
    )  # fmt: skip
    policy.solvers = (FixedPlan(np.tile(least_bad, (5, 1)), policy.problem.n_x),)
    policy.act(obs)
    assert policy.counters["shielded_steps"] == 0
    np.testing.assert_allclose(policy.debug.planned_velocities[0], least_bad)
    assert vo_penetration(SPEC, least_bad[None], *args, VOConfig())[0] > 0.0


@settings(max_examples=60, deadline=None)
@given(
    rel=st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4)), min_size=1, max_size=3),
    vel=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=3),
    v=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_vo_penetration_is_positive_exactly_inside_a_vo_and_matches_a_brute_force(
    rel, vel, v
) -> None:
    rel_p = np.array(rel)
    vels = np.array(vel[: len(rel)])
    radii = np.full(len(rel), 0.3)
    cfg = VOConfig(tau=3.0, safety_margin=0.1)
    query = np.array([v])
    worst = vo_penetration(SPEC, query, rel_p, vels, radii, cfg)[0]
    inside = in_any_vo(SPEC, query, rel_p, vels, radii, cfg)[0]
    # brute force: the closest approach of the robot disc within tau at constant velocity
    t = np.linspace(0.0, cfg.tau, 30001)[:, None, None]
    gap = np.hypot(*(rel_p[None] + (vels[None] - query[0]) * t).transpose(2, 0, 1))
    combined = radii + SPEC.radius + cfg.safety_margin
    clearance = (gap.min(axis=0) - combined).min()
    if abs(clearance) > 1e-3:
        assert inside == (clearance < 0.0)
        assert (worst > 0.0) == inside


@settings(max_examples=40, deadline=None)
@given(
    rel=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=4),
    vel=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    v0=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_in_any_vo_is_the_complement_of_classic_vos_free_mask(rel, vel, v0) -> None:
    rel_p = np.array(rel)
    vels = np.tile(vel, (len(rel), 1))
    radii = np.full(len(rel), 0.3)
    bounds = np.array([-6.0, -6.0, 6.0, 6.0])
    sel = select_velocity(
        SPEC, np.array(v0), np.array([1.0, 0.5]), rel_p, vels, radii, VOConfig(),
        position=np.zeros(2), bounds=bounds,
    )  # fmt: skip
    inside = in_any_vo(
        SPEC, sel.candidates, rel_p, vels, radii, VOConfig(), position=np.zeros(2), bounds=bounds
    )
    np.testing.assert_array_equal(inside, ~sel.free)


# --------------------------------------------------------------------------- the slacks


@pytest.mark.parametrize("per_step", [False, True])
@pytest.mark.parametrize("hard_steps", [0, 2])
def test_slacks_and_hard_leading_steps(per_step: bool, hard_steps: int) -> None:
    policy = VOMPCPlanner(
        SPEC, horizon=5, slack_per_step=per_step, hard_steps=hard_steps, robot_model="point"
    )
    problem = policy.problem
    k, n = problem.n_slots, problem.n_steps
    assert problem.n_x == 2 * n + (n * k if per_step else k) + 1
    obs = head_on_obs(SPEC)
    policy.act(obs)  # fills the tracker; rebuild the parameters of a step
    parsed = parse_observation(obs)
    fc = policy.tracker.forecast(n, dt=problem.step_dt)
    radii = np.tile(fc.inflated_radii[:, 1 : n + 1] + SPEC.radius + 0.1, 1)
    params = problem.pack(
        parsed.position, parsed.velocity, parsed.goal, fc.positions[:, :n],
        fc.velocities[:, :n], radii,
    )  # fmt: skip
    # runs into the person, speeding up within the limits
    straight = np.column_stack([0.15 * np.arange(1, n + 1), np.zeros(n)])
    rows = problem.hard_rows(straight, params)[: n * k].reshape(n, k)
    assert rows[0, 0] > 0.0  # inside its VO from the first step on
    slacks = problem.slacks(straight, params)
    if per_step:
        expected = np.maximum(rows.ravel(), 0.0)
        expected[: hard_steps * k] = 0.0
        np.testing.assert_allclose(slacks[:-1], expected)
    else:
        np.testing.assert_allclose(slacks[0], max(rows[hard_steps:, 0].max(), 0.0))
    violation, _ = problem.assess(straight, params)
    if hard_steps:  # the leading steps are checked like a hard problem's
        assert violation == pytest.approx(rows[:hard_steps].max())
    else:
        assert violation <= 0.0


def test_per_step_slack_no_longer_buys_the_first_steps_inside_a_vo() -> None:
    """CrowdNav's square case 243 (holonomic robot): the inflated forecasts make the far
    steps infeasible; with one slack per slot that slack lets the first steps enter the
    nearest person's VO at no cost (0.79 m of slack at step 1) and the robot collides at
    t = 0.75 s; with one slack per row it passes. (Both with the options of the time:
    soft at every step, no shield, the inflation of ``inflation_k`` = 1, the Kalman
    filter's means; today's defaults pass too.)"""
    pytest.importorskip("pyrvo")
    from vo_gym.experiments.crowdnav import crowdnav_env, run_case

    env = crowdnav_env("square_crossing")
    outcomes = {}
    for per_step in (False, True):
        policy = planners.make(
            "vo-mpc", env, slack_per_step=per_step, shield=False, hard_steps=0,
            shield_empty_rav=False, tracker={"inflation_k": 1.0, "forecast": "ca"},
        )  # fmt: skip
        result = run_case(env, policy, 243)
        outcomes[per_step] = (result.outcome, result.steps)
    defaults = run_case(env, planners.make("vo-mpc", env), 243)
    env.close()
    assert outcomes[False] == ("collision", 3)
    assert outcomes[True][0] == "success"
    assert defaults.outcome == "success"


def test_config_validates_the_new_fields() -> None:
    with pytest.raises(ValueError, match=r"VOMPCConfig\.hard_steps"):
        VOMPCConfig(hard_steps=-1)
    with pytest.raises(ValueError, match=r"VOMPCConfig\.shield_target"):
        VOMPCConfig(shield_target="closest")
    with pytest.raises(ValueError, match=r"VOMPCConfig\.shield must be True or False"):
        VOMPCConfig(shield="yes")
    with pytest.raises(ValueError, match=r"VOMPCConfig\.slack_per_step must be True or False"):
        VOMPCConfig(slack_per_step=1)
    with pytest.raises(ValueError, match=r"VOMPCConfig\.shield_empty_rav must be True or False"):
        VOMPCConfig(shield_empty_rav="no")


@pytest.mark.parametrize("relax", [False, True])
def test_an_all_soft_plan_replaces_the_fallback_when_the_hard_first_step_is_infeasible(
    relax: bool,
) -> None:
    # the GBM spec's robot at rest reaches 0.15 m/s in a step: every first velocity is
    # inside the VO of the person walking at it, so no plan keeps the hard first-step rows
    obs = head_on_obs(SPEC)
    policy = VOMPCPlanner(SPEC, horizon=5, hard_steps=1, relax_hard_steps=relax)
    builds = policy.builds
    for _ in range(2):
        velocity = policy.act(obs)
    counters = policy.counters
    assert counters["relaxed_steps"] == (2 if relax else 0)
    assert counters["fallbacks"] == (0 if relax else 2)
    assert policy.debug.relaxed is relax
    assert policy.builds == builds + relax  # the all-soft problem is built once, on need
    # the executed velocity keeps the robot's limits either way
    assert np.hypot(*velocity) <= SPEC.max_velocity_change + 1e-9
    if relax:  # a solved plan: its first rows pay slack instead of braking blind
        assert policy.debug.fallback == "" and policy.debug.slack > 0.0


def test_relax_hard_steps_is_validated_and_idle_without_hard_rows() -> None:
    with pytest.raises(ValueError, match=r"VOMPCConfig\.relax_hard_steps must be True or False"):
        VOMPCConfig(relax_hard_steps="yes")
    # with hard_steps=0 there is nothing to relax: the fallback chain acts as before
    policy = VOMPCPlanner(SPEC, horizon=5, hard_steps=0, relax_hard_steps=True)
    policy.solvers = ()
    policy.act(head_on_obs(SPEC))
    assert policy.counters["relaxed_steps"] == 0 and policy.counters["fallbacks"] == 1


class WarmStartEcho:
    """A :class:`PlanSolver` whose 'solution' is its warm start (or a fixed plan once it
    is started from anything but the first call's start): records every start."""

    def __init__(self, second: np.ndarray | None = None) -> None:
        self.starts: list[np.ndarray] = []
        self.second = second

    def solve(self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None) -> SolverResult:
        self.starts.append(np.array(x0))
        x = np.array(x0)
        if self.second is not None and len(self.starts) > 1:
            x[: self.second.size] = self.second.ravel()
        return SolverResult(x, None, "Solve_Succeeded", True)


def echo_planner(second: np.ndarray | None = None, **options) -> VOMPCPlanner:
    policy = VOMPCPlanner(HOLONOMIC, horizon=5, hard_steps=0, shield=False, **options)
    policy.solvers = (WarmStartEcho(second),)
    return policy


def test_vo_warm_start_keeps_classic_vos_homotopy_when_its_objective_is_lower() -> None:
    # at rest, the first start holds v = 0 (no progress); classic VO's velocity makes
    # progress round the person, so its plan has the lower objective and is executed
    obs = head_on_obs(HOLONOMIC, gap=3.0)
    policy = echo_planner(vo_warm_start=True)
    velocity = policy.act(obs)
    parsed = parse_observation(obs)
    sel = select_velocity(
        HOLONOMIC, np.zeros(2), policy.debug.ideal_velocity, parsed.obstacle_positions,
        parsed.obstacle_velocities, parsed.obstacle_radii, policy._vo_fallback,
        position=parsed.position, bounds=parsed.bounds,
    )  # fmt: skip
    assert not sel.rav_empty and np.hypot(*sel.velocity) > 0.5
    assert policy.counters["second_starts"] == 1 and policy.counters["second_wins"] == 1
    np.testing.assert_allclose(velocity, sel.velocity, atol=1e-12)
    starts = policy.solvers[0].starts
    np.testing.assert_allclose(starts[1][:10], np.tile(sel.velocity, 5), atol=1e-12)
    # without the option: one solve, and its start (v = 0 held, nudged off the line of
    # sight) is executed
    plain = echo_planner(vo_warm_start=False)
    executed = plain.act(obs)
    assert plain.counters["second_starts"] == 0 and len(plain.solvers[0].starts) == 1
    np.testing.assert_allclose(executed, plain.solvers[0].starts[0][:2], atol=1e-6)
    assert np.hypot(*executed) < 0.2


def test_vo_warm_start_keeps_the_first_plan_when_the_second_objective_is_higher() -> None:
    obs = head_on_obs(HOLONOMIC, gap=3.0)
    away = np.tile([-1.0, 0.0], (5, 1))  # the second solve 'returns' a plan fleeing the goal
    policy = echo_planner(second=away, vo_warm_start=True)
    policy._plan_prev = np.tile([0.3, 0.95], (5, 1))  # clear of the person, on to the goal
    policy._shifts = 0
    velocity = policy.act(obs)
    assert policy.counters["second_starts"] == 1 and policy.counters["second_wins"] == 0
    np.testing.assert_allclose(velocity, [0.3, 0.95], atol=1e-12)


def test_vo_warm_start_skips_the_second_solve_when_vo_agrees_with_the_plan() -> None:
    # nobody near: classic VO's velocity is the ideal one, which the held start matches
    scene = Scene(HOLONOMIC, (0.0, 0.0), (10.0, 0.0), [Obstacle((0.0, 8.0), (0.0, 0.0), 0.3)])
    pos, vel, rad = scene.obstacle_arrays()
    obs = make_observation(scene, np.array([1.0, 0.0]), np.array([1.0, 0.0]), pos, vel, rad)
    policy = echo_planner(vo_warm_start=True)
    policy.act(obs)
    assert policy.counters["second_starts"] == 0
    with pytest.raises(ValueError, match=r"VOMPCConfig\.vo_warm_start must be True or False"):
        VOMPCConfig(vo_warm_start=1)
