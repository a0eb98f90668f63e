"""Tests of the classic VO planner (planners/vo/planner.py) on hand-built scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scenes import (
    Obstacle,
    Scene,
    default_spec,
    make_observation,
    run_closed_loop,
    segment_min_distance,
    standard_scenes,
)
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
from planners.base import ideal_velocity
from planners.vo import (
    FALLBACK_EMPTY_RAV,
    FALLBACK_EMPTY_RAV_BRAKE,
    HEURISTICS,
    VOConfig,
    VOPlanner,
    reachable_velocities,
    select_velocity,
)
from vo_gym.geometry import VelocityObstacle
from vo_gym.interface import action_to_velocity, pack_observation, parse_observation

SPEC = default_spec()  # dt 0.1 s, 1.5 m/s, 1.5 m/s^2, radius 0.4 m
# A robot that can reach any velocity of its speed disc in one step (reach 3 m/s >= 2 v_max).
AGILE = default_spec(dt=1.0, max_accel=3.0)
FINE = {"grid_rings": 30, "grid_angles": 120}

SCENES = standard_scenes(SPEC)


def min_distance_over_horizon(
    v: np.ndarray, rel: np.ndarray, vel: np.ndarray, tau: float, n: int = 2001
) -> np.ndarray:
    """Brute force: min over n sampled t in [0, tau] of |p_rel - (v - v_b) t|.

    ``v`` (2,) or (M, 2) velocities, ``rel``/``vel`` (H, 2); returns (H,) or (M, H) [m].
    The sampled minimum overestimates the true one by at most |v - v_b| * tau / (2(n-1)).
    """
    t = np.linspace(0.0, tau, n)
    w = np.asarray(v)[..., None, :] - vel  # (..., H, 2)
    gx = rel[:, 0, None] - w[..., 0, None] * t
    gy = rel[:, 1, None] - w[..., 1, None] * t
    return np.sqrt(gx * gx + gy * gy).min(axis=-1)


def behind(v: np.ndarray, rel: np.ndarray, vel: np.ndarray) -> bool:
    """Robot passes behind B: at the closest approach it is on B's trailing side."""
    w = v - vel
    t_star = float(rel @ w) / float(w @ w)
    offset = w * t_star - rel  # robot minus obstacle at closest approach
    return float(offset @ vel) < 0.0


# ---------------------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("heuristic", "fastest"),
        ("tau", 0.0),
        ("tau", float("nan")),
        ("grid_rings", 0),
        ("grid_angles", 2.5),
        ("safety_margin", -0.1),
        ("mv_angle", 0.0),
        ("mv_angle", 4.0),
        ("accel_limit_scale", 1.5),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"VOConfig.{field}"):
        VOConfig(**{field: value})


def test_planner_options_as_keywords_config_or_registry() -> None:
    assert VOPlanner(SPEC, heuristic="tg", tau=2.0).config == VOConfig(heuristic="tg", tau=2.0)
    base = VOConfig(heuristic="mv", safety_margin=0.3)
    assert VOPlanner(SPEC, base, tau=1.0).config == VOConfig("mv", 1.0, safety_margin=0.3)
    policy = planners.make("vo", SPEC, heuristic="st")
    assert isinstance(policy, VOPlanner) and policy.config.heuristic == "st"
    with pytest.raises(ValueError, match="unknown VO option"):
        VOPlanner(SPEC, horizon=3.0)
    assert VOConfig(tau=math.inf).horizon is None


# ---------------------------------------------------------------------------------------
# Closed loop on hand-built scenes
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("heuristic", HEURISTICS)
@pytest.mark.parametrize("scene_name", sorted(SCENES))
def test_reaches_goal_without_collision_within_limits(scene_name: str, heuristic: str) -> None:
    scene = SCENES[scene_name]
    policy = VOPlanner(scene.spec, heuristic=heuristic)
    run = run_closed_loop(policy, scene, max_steps=300)
    assert run.reached, f"{scene_name}/{heuristic}: stopped at {run.positions[-1]}"
    # Centre distance never below robot radius + obstacle radius (exact within each step).
    assert run.min_clearance >= 0.0, run.min_clearance
    # Commanded velocities: speed limit, and reachable from the measured velocity.
    speed = np.hypot(run.commands[:, 0], run.commands[:, 1])
    assert speed.max() <= SPEC.max_speed + 1e-6
    measured = np.array([o["robot"][2:4] for o in run.observations], dtype=np.float64)
    step = np.hypot(*(run.commands - measured).T)
    assert step.max() <= SPEC.max_accel * SPEC.dt + 1e-5
    assert policy.total_fallbacks == 0


def test_obstacles_actually_force_a_detour() -> None:
    """Without avoidance the head-on run would collide; the planner leaves the line."""
    scene = SCENES["head_on"]
    run = run_closed_loop(VOPlanner(SPEC), scene, max_steps=300)
    assert np.abs(run.positions[:, 1]).max() > 0.5
    straight = np.array([[0.0, 0.0]]) + np.array([[1.5, 0.0]]) * np.arange(10)[:, None]
    obstacle = np.array([[12.0, 0.0]]) + np.array([[-1.5, 0.0]]) * np.arange(10)[:, None]
    assert np.hypot(*(straight - obstacle).T).min() < 0.8


def test_chosen_velocity_outside_vo_along_a_run() -> None:
    """Every step with non-empty RAV: brute-force sampling finds no contact within tau."""
    scene = SCENES["two_crossing"]
    policy = VOPlanner(SPEC, tau=3.0)
    checked = []

    def check(_: int, obs: dict[str, np.ndarray], action: np.ndarray) -> None:
        parsed = parse_observation(obs)
        assert policy.debug.fallback == ""
        rel = parsed.obstacle_positions - parsed.position
        combined = parsed.obstacle_radii + SPEC.radius + policy.config.safety_margin
        d = min_distance_over_horizon(
            policy.debug.chosen_velocity, rel, parsed.obstacle_velocities, 3.0
        )
        assert np.all(d >= combined - 1e-9), (d, combined)
        checked.append(len(rel))

    run_closed_loop(policy, scene, max_steps=300, on_step=check)
    assert len(checked) > 50 and max(checked) == 2


# ---------------------------------------------------------------------------------------
# One step, property tests against brute force
# ---------------------------------------------------------------------------------------

coord = st.floats(-6.0, 6.0, allow_nan=False)
speed_component = st.floats(-1.5, 1.5, allow_nan=False)
obstacle_st = st.tuples(coord, coord, speed_component, speed_component, st.floats(0.1, 0.8))


@settings(max_examples=120, deadline=None)
@given(
    v0=st.tuples(speed_component, speed_component),
    goal=st.tuples(coord, coord),
    obstacles=st.lists(obstacle_st, min_size=1, max_size=6),
    heuristic=st.sampled_from(HEURISTICS),
    tau=st.sampled_from([1.0, 3.0]),
)
def test_rav_membership_matches_brute_force(v0, goal, obstacles, heuristic, tau) -> None:
    table = np.array(obstacles)
    rel, vel, radii = table[:, 0:2], table[:, 2:4], table[:, 4]
    v0 = np.array(v0)
    ideal = np.array(goal) / max(1.0, np.hypot(*goal)) * 1.5
    cfg = VOConfig(heuristic=heuristic, tau=tau)
    sel = select_velocity(SPEC, v0, ideal, rel, vel, radii, cfg)
    combined = radii + SPEC.radius + cfg.safety_margin
    # Candidates are reachable: within max_accel*dt of the (speed-limited) velocity.
    v0_lim = v0 * min(1.0, SPEC.max_speed / max(np.hypot(*v0), 1e-12))
    reach = SPEC.max_accel * SPEC.dt
    assert np.all(np.hypot(*(sel.candidates - v0_lim).T) <= reach + 1e-9)
    assert np.all(np.hypot(*sel.candidates.T) <= SPEC.max_speed + 1e-9)
    # Free candidates never come within the combined radius over the horizon; candidates
    # inside some VO do (up to the sampling error of the brute force).
    d = min_distance_over_horizon(sel.candidates, rel, vel, tau)  # (M, H)
    w = np.hypot(*(sel.candidates[:, None, :] - vel).transpose(2, 0, 1))
    assert np.all(d[sel.free] >= combined - 1e-9)
    sampling_error = w * tau / (2 * 2000) + 1e-9
    assert np.all(np.any(d <= combined + sampling_error, axis=1)[~sel.free])
    if sel.free.any():
        assert sel.fallback == ""
        assert sel.free[sel.index]
        assert np.all(min_distance_over_horizon(sel.velocity, rel, vel, tau) >= combined - 1e-9)
    else:
        assert sel.fallback in (FALLBACK_EMPTY_RAV, FALLBACK_EMPTY_RAV_BRAKE)


@settings(max_examples=150, deadline=None)
@given(
    v0=st.tuples(speed_component, speed_component),
    ideal=st.tuples(speed_component, speed_component),
    reach=st.floats(0.01, 3.5),
)
def test_closest_reachable_point_beats_dense_sampling(v0, ideal, reach) -> None:
    v0, ideal = np.array(v0), np.array(ideal)
    v_max = SPEC.max_speed
    v0 = v0 * min(1.0, v_max / max(np.hypot(*v0), 1e-12))
    ideal = ideal * min(1.0, v_max / max(np.hypot(*ideal), 1e-12))
    rows = reachable_velocities(v0, ideal, reach, v_max)
    closest = rows[2]
    assert np.hypot(*(closest - v0)) <= reach + 1e-9
    assert np.hypot(*closest) <= v_max + 1e-9
    rng = np.random.default_rng(0)
    radius, angle = reach * np.sqrt(rng.random(20000)), rng.uniform(0, 2 * np.pi, 20000)
    samples = v0 + radius[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    samples = samples[np.hypot(*samples.T) <= v_max]
    if len(samples):
        assert np.hypot(*(closest - ideal)) <= np.hypot(*(samples - ideal).T).min() + 1e-9
    # Braking velocity: the reachable velocity closest to zero.
    assert np.hypot(*rows[1]) == pytest.approx(max(0.0, np.hypot(*v0) - reach), abs=1e-9)


def test_without_obstacles_takes_the_ideal_velocity_when_reachable() -> None:
    ideal = np.array([0.3, -0.4])
    sel = select_velocity(SPEC, np.array([0.35, -0.35]), ideal, np.zeros((0, 2)), [], [])
    np.testing.assert_allclose(sel.velocity, ideal)
    assert sel.rule == "opt" and sel.fallback == "" and sel.free.all()


# ---------------------------------------------------------------------------------------
# Heuristics
# ---------------------------------------------------------------------------------------


def _agile_pick(heuristic: str, rel, vel, radius: float, **options) -> np.ndarray:
    """Velocity picked with reach covering the whole speed disc, robot at rest."""
    cfg = VOConfig(heuristic=heuristic, **FINE, **options)
    ideal = np.array([1.5, 0.0])
    sel = select_velocity(AGILE, np.zeros(2), ideal, rel, vel, [radius], cfg)
    assert sel.fallback == ""
    return sel


def test_tg_mv_opt_differ_as_expected_on_a_truncated_static_cone() -> None:
    """Static obstacle 3 m ahead, combined radius 1.5 m (cone half-angle 30°), tau 3 s.

    VO^tau excludes straight-ahead speeds above (3 - 1.5)/3 = 0.5 m/s, and the cone.
    opt: projection of v_ideal = (1.5, 0) on the cone edge, speed 1.5 cos 30° ≈ 1.30.
    tg: full speed along the edge, goal-ward component 1.5 cos 30° ≈ 1.30.
    mv (alpha 10°): inside the 10° window, only slow velocities (≈ 0.5 m/s) are free.
    """
    rel, vel = np.array([[3.0, 0.0]]), np.zeros((1, 2))
    radius = 1.5 - AGILE.radius - 0.1  # combined radius 1.5 with the default margin
    opt = _agile_pick("opt", rel, vel, radius).velocity
    tg = _agile_pick("tg", rel, vel, radius).velocity
    mv_sel = _agile_pick("mv", rel, vel, radius, mv_angle=math.radians(10))
    mvtg_sel = _agile_pick("mv+tg", rel, vel, radius, mv_angle=math.radians(10))
    mv = mv_sel.velocity
    angle = {
        k: abs(math.degrees(math.atan2(v[1], v[0])))
        for k, v in {"opt": opt, "tg": tg, "mv": mv}.items()
    }
    assert np.hypot(*opt) == pytest.approx(1.5 * math.cos(math.radians(30)), abs=0.06)
    assert angle["opt"] == pytest.approx(30.0, abs=2.0)
    assert np.hypot(*tg) == pytest.approx(1.5, abs=1e-6)
    assert tg[0] == pytest.approx(1.5 * math.cos(math.radians(30)), abs=0.03)
    assert mv_sel.rule == "mv" and angle["mv"] <= 10.0 + 1e-6
    assert np.hypot(*mv) == pytest.approx(0.5, abs=0.05)
    assert mvtg_sel.rule == "mv+tg" and mvtg_sel.velocity[0] == pytest.approx(0.5, abs=0.05)
    ideal = np.array([1.5, 0.0])
    # opt is closest to the ideal velocity, tg makes the most progress toward the goal.
    assert np.hypot(*(opt - ideal)) < min(np.hypot(*(tg - ideal)), np.hypot(*(mv - ideal)))
    assert tg[0] > opt[0] + 0.1 and tg[0] > mv[0] + 0.5


def test_mv_without_a_free_window_falls_back_to_tg() -> None:
    rel, vel = np.array([[3.0, 0.0]]), np.zeros((1, 2))
    cfg = {"tau": math.inf}  # untruncated: no slow free velocity inside the cone
    radius = 1.5 - AGILE.radius - 0.1
    mv = _agile_pick("mv", rel, vel, radius, mv_angle=math.radians(10), **cfg)
    tg = _agile_pick("tg", rel, vel, radius, **cfg)
    assert mv.rule == "tg"
    np.testing.assert_allclose(mv.velocity, tg.velocity)


def test_st_passes_in_front_when_the_robot_reaches_the_crossing_first() -> None:
    """Obstacle at (2, -3) moving up at 2 m/s: crossing (2, 0) at 1.5 s, robot at 1.33 s.

    The perceived-risk rule passes in front; opt (closest to v_ideal) goes behind.
    """
    rel, vel = np.array([[2.0, -3.0]]), np.array([[0.0, 2.0]])
    st_sel = _agile_pick("st", rel, vel, 0.3)
    opt_sel = _agile_pick("opt", rel, vel, 0.3)
    assert st_sel.rule == "st"
    assert not behind(st_sel.velocity, rel[0], vel[0])
    assert behind(opt_sel.velocity, rel[0], vel[0])
    # Slower obstacle (1 m/s: crossing at 3 s, after the robot) still: in front. Faster
    # (4 m/s: 0.75 s, before the robot): behind.
    assert not behind(_agile_pick("st", rel, vel / 2, 0.3).velocity, rel[0], vel[0] / 2)
    assert behind(_agile_pick("st", rel, vel * 2, 0.3).velocity, rel[0], vel[0] * 2)


def test_heuristics_agree_without_goal_direction() -> None:
    """At the goal (v_ideal = 0) every heuristic reduces to opt (closest to zero)."""
    rel, vel = np.array([[2.0, 0.5]]), np.array([[-0.5, 0.0]])
    picks = {
        h: select_velocity(
            SPEC, np.array([0.2, 0.0]), np.zeros(2), rel, vel, [0.3], VOConfig(heuristic=h)
        )
        for h in HEURISTICS
    }
    for sel in picks.values():
        assert sel.rule == "opt"
        np.testing.assert_allclose(sel.velocity, picks["opt"].velocity)


# ---------------------------------------------------------------------------------------
# Empty RAV
# ---------------------------------------------------------------------------------------


def test_boxed_in_counts_fallback_and_does_not_raise() -> None:
    ring = [
        Obstacle((2.0 * math.cos(a), 2.0 * math.sin(a)), (-0.6 * math.cos(a), -0.6 * math.sin(a)))
        for a in np.linspace(0.0, 2 * math.pi, 8, endpoint=False)
    ]
    scene = Scene(SPEC, (0.0, 0.0), (10.0, 0.0), ring)
    policy = VOPlanner(SPEC)
    run = run_closed_loop(policy, scene, max_steps=20)
    assert policy.total_fallbacks > 0
    assert set(policy.fallbacks) <= {FALLBACK_EMPTY_RAV, FALLBACK_EMPTY_RAV_BRAKE}
    assert np.all(np.isfinite(run.actions)) and np.all(np.abs(run.actions) <= 1.0)


def test_empty_rav_brakes_when_nothing_penetrates_less() -> None:
    """Static obstacle already within the inflated radius, robot at rest: every velocity
    is in its VO and none improves on standing still (moving away is as deep: the
    overlap at t = 0), so the robot brakes."""
    rel, vel = np.array([[0.9, 0.0]]), np.zeros((1, 2))
    sel = select_velocity(SPEC, np.zeros(2), np.array([1.5, 0.0]), rel, vel, [0.45])
    assert sel.rav_empty and sel.fallback == FALLBACK_EMPTY_RAV_BRAKE and sel.rule == "brake"
    np.testing.assert_allclose(sel.velocity, np.zeros(2))
    policy = VOPlanner(SPEC)
    scene = Scene(SPEC, (0.0, 0.0), (5.0, 0.0), [Obstacle((0.9, 0.0), radius=0.45)])
    policy.act(make_observation(scene, np.zeros(2), np.zeros(2), rel, vel, np.array([0.45])))
    assert policy.fallbacks == {FALLBACK_EMPTY_RAV_BRAKE: 1}


def test_empty_rav_takes_least_penetrating_when_it_beats_braking() -> None:
    """Obstacle within the inflated radius and closing at 0.1 m/s: standing still lets it
    come closer, backing away at the full reach (0.15 m/s) does not."""
    rel, vel = np.array([[0.9, 0.0]]), np.array([[-0.1, 0.0]])
    sel = select_velocity(SPEC, np.zeros(2), np.array([1.5, 0.0]), rel, vel, [0.45])
    assert sel.rav_empty and sel.fallback == FALLBACK_EMPTY_RAV
    assert sel.rule == "least_penetrating"
    assert sel.velocity[0] <= -0.1 + 1e-9  # moves away at least as fast as B approaches
    assert sel.penetration == pytest.approx(SPEC.radius + 0.45 + 0.1 - 0.9, abs=1e-3)


# ---------------------------------------------------------------------------------------
# Planner interface
# ---------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    robot=st.tuples(coord, coord, speed_component, speed_component),
    goal=st.tuples(coord, coord),
    obstacles=st.lists(obstacle_st, max_size=5),
    heuristic=st.sampled_from(HEURISTICS),
)
def test_action_is_float32_in_box(robot, goal, obstacles, heuristic) -> None:
    table = np.array(obstacles, dtype=np.float64).reshape(-1, 5)
    scene = Scene(SPEC, robot[:2], goal, slots=6, slot_of=[5, 0, 3, 1, 4][: len(obstacles)])
    obs = make_observation(
        scene, np.array(robot[:2]), np.array(robot[2:]), table[:, :2], table[:, 2:4], table[:, 4]
    )
    policy = VOPlanner(SPEC, heuristic=heuristic)
    action = policy.act(obs)
    assert action.dtype == np.float32 and action.shape == (2,)
    assert np.all(np.abs(action) <= 1.0)
    np.testing.assert_allclose(
        action_to_velocity(action, SPEC), policy.debug.chosen_velocity, atol=1e-6
    )


def test_debug_holds_vos_ideal_and_chosen_velocity() -> None:
    scene = Scene(
        SPEC,
        (1.0, 1.0),
        (8.0, 1.0),
        [Obstacle((6.0, 1.2), (-0.5, 0.0), 0.3), Obstacle((3.0, -2.0), (0.0, 0.7), 0.5)],
        slots=5,
        slot_of=[4, 1],
    )
    pos, vel, rad = scene.obstacle_arrays()
    obs = make_observation(scene, np.array([1.0, 1.0]), np.zeros(2), pos, vel, rad)
    policy = VOPlanner(SPEC, safety_margin=0.2)
    action = policy.act(obs)
    vos = policy.debug.velocity_obstacles
    assert isinstance(vos, VelocityObstacle) and vos.apex.shape == (2, 2)
    # Slots 1 then 4 hold obstacles 1 and 0.
    np.testing.assert_allclose(vos.apex, vel[[1, 0]])
    np.testing.assert_allclose(vos.radius, rad[[1, 0]] + SPEC.radius + 0.2, rtol=1e-6)
    np.testing.assert_allclose(vos.distance, np.hypot(*(pos[[1, 0]] - [1.0, 1.0]).T), rtol=1e-6)
    np.testing.assert_allclose(
        policy.debug.ideal_velocity, ideal_velocity(parse_observation(obs), SPEC)
    )
    np.testing.assert_allclose(
        policy.debug.chosen_velocity, action_to_velocity(action, SPEC), atol=1e-6
    )
    assert policy.debug.fallback == "" and policy.last_selection is not None
    policy.reset()
    assert policy.last_selection is None and policy.steps == 0


def test_scene_helper_closest_approach_is_exact() -> None:
    # Relative motion passes the origin at distance 1 at t = 2 (inside a 3 s step).
    d = segment_min_distance(np.array([-2.0, 1.0]), np.array([1.0, 0.0]), 3.0)
    assert d == pytest.approx(1.0)
    assert segment_min_distance(np.array([-2.0, 1.0]), np.array([1.0, 0.0]), 1.0) == (
        pytest.approx(math.hypot(1.0, 1.0))
    )


# ---------------------------------------------------------------------------------------
# Static geometry: walls of the arena and static circles
# ---------------------------------------------------------------------------------------


class _WithMap:
    """A planner seeing a static map: adds bounds and static circles to each observation
    (the keys :func:`vo_gym.interface.pack_observation` writes), as an env with a map does."""

    def __init__(self, planner, bounds, circles=()):
        circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        packed = pack_observation(
            np.zeros(10),
            np.zeros(2),
            np.zeros((0, 5)),
            [],
            obstacle_slots=1,
            bounds=bounds,
            static_circles=circles,
            static_slots=max(len(circles), 1),
        )
        self.map = {k: packed[k] for k in ("bounds", "static_circles", "static_mask")}
        self.planner = planner

    def reset(self, seed=None):
        self.planner.reset(seed=seed)

    def act(self, obs):
        return self.planner.act({**obs, **self.map})


@pytest.mark.parametrize("heuristic", HEURISTICS)
def test_robot_heading_for_a_wall_stops_short_of_it(heuristic) -> None:
    """The goal lies beyond the wall x = 6: the robot closes in and stops, never touching."""
    scene = Scene(SPEC, (0.0, 0.0), (20.0, 1.0))
    bounds = (-10.0, -8.0, 6.0, 8.0)
    blind = run_closed_loop(VOPlanner(SPEC, heuristic=heuristic), scene, max_steps=150)
    assert blind.positions[:, 0].max() + SPEC.radius > 6.0  # without the map it crosses
    run = run_closed_loop(_WithMap(VOPlanner(SPEC, heuristic=heuristic), bounds), scene, 150)
    # Straight segments between steps: the wall distance is linear, the ends are exact.
    reach = run.positions[:, 0] + SPEC.radius
    assert reach.max() < 6.0
    assert reach[-1] > 6.0 - 0.6  # it did get near the wall
    assert abs(run.velocities[-1, 0]) < 0.05  # and stopped there (it may slide along it)


@pytest.mark.parametrize("heuristic", HEURISTICS)
def test_robot_goes_around_a_static_circle(heuristic) -> None:
    scene = Scene(SPEC, (0.0, 0.0), (10.0, 0.0))
    center, radius = np.array([5.0, 0.05]), 0.6
    planner = _WithMap(
        VOPlanner(SPEC, heuristic=heuristic), (-20.0, -8.0, 20.0, 8.0), [(*center, radius)]
    )
    run = run_closed_loop(planner, scene, max_steps=300)
    assert run.reached
    moves = np.diff(run.positions, axis=0) / SPEC.dt
    gaps = segment_min_distance(
        (center - run.positions[:-1])[:, None, :], -moves[:, None, :], SPEC.dt
    )
    assert gaps.min() > radius + SPEC.radius
    assert planner.planner.fallbacks.total() == 0


def test_static_circles_are_obstacles_at_rest_and_infinite_bounds_change_nothing() -> None:
    rng = np.random.default_rng(4)
    position = np.array([1.0, -2.0])
    rel = rng.uniform(-3.0, 3.0, (3, 2))
    vel = rng.uniform(-1.0, 1.0, (3, 2))
    radii = np.full(3, 0.3)
    circles = np.array([[2.5, -1.0, 0.5], [0.0, 0.0, 0.7]])
    v0, ideal = np.array([0.5, 0.2]), np.array([1.5, 0.0])
    with_map = select_velocity(
        SPEC, v0, ideal, rel, vel, radii, position=position, static_circles=circles
    )
    as_obstacles = select_velocity(
        SPEC,
        v0,
        ideal,
        np.concatenate([rel, circles[:, :2] - position]),
        np.concatenate([vel, np.zeros((2, 2))]),
        np.concatenate([radii, circles[:, 2]]),
    )
    assert np.array_equal(with_map.velocity, as_obstacles.velocity)
    assert np.array_equal(with_map.free, as_obstacles.free)
    plain = select_velocity(SPEC, v0, ideal, rel, vel, radii)
    unbounded = select_velocity(
        SPEC,
        v0,
        ideal,
        rel,
        vel,
        radii,
        position=position,
        bounds=np.array([-np.inf, -np.inf, np.inf, np.inf]),
        static_circles=np.zeros((0, 3)),
    )
    assert np.array_equal(plain.velocity, unbounded.velocity)
    assert np.array_equal(plain.free, unbounded.free) and plain.rule == unbounded.rule
    with pytest.raises(ValueError, match="position"):
        select_velocity(SPEC, v0, ideal, rel, vel, radii, bounds=np.array([-5, -5, 5, 5.0]))


def test_wall_vos_leave_rav_and_score_in_the_least_penetrating_fallback() -> None:
    bounds = np.array([-10.0, -8.0, 2.0, 8.0])
    none = np.zeros((0, 2))
    # 3.6 m from the wall x = 2 at 1 m/s toward it: RAV keeps only velocities that do not
    # bring the disc (radius 0.4 + 0.1 margin) onto it within tau = 3 s.
    sel = select_velocity(
        SPEC,
        np.array([1.0, 0.0]),
        np.array([1.5, 0.0]),
        none,
        none,
        np.zeros(0),
        position=np.array([-1.6, 0.0]),
        bounds=bounds,
    )
    gap = 2.0 - (-1.6) - (SPEC.radius + 0.1)
    toward = np.maximum(sel.candidates[:, 0], 0.0) * 3.0
    assert not sel.fallback and sel.free.any() and not sel.free.all()
    assert np.all(toward[sel.free] < gap + 1e-9) and np.all(toward[~sel.free] > gap - 1e-9)
    assert sel.velocity[0] * 3.0 < gap + 1e-9
    # The disc already past the wall line, moving toward it: every velocity is in the
    # wall's VO and the worst reach within tau (0.7 m + 3 s * vx) is least for the
    # slowest reachable vx: the fallback brakes as hard as it can (without the wall, RAV
    # would be the whole reachable disc and it would speed up toward the goal).
    stuck = select_velocity(
        SPEC,
        np.array([0.5, 0.0]),
        np.array([1.5, 0.0]),
        none,
        none,
        np.zeros(0),
        position=np.array([1.8, 0.0]),
        bounds=bounds,
    )
    assert stuck.rav_empty and stuck.fallback == FALLBACK_EMPTY_RAV_BRAKE
    assert stuck.velocity == pytest.approx([0.5 - SPEC.max_accel * SPEC.dt, 0.0])
    assert stuck.penetration == pytest.approx(1.8 + 0.5 - 2.0 + 3.0 * stuck.velocity[0])


def test_debug_velocity_obstacles_are_built_on_first_read_only(monkeypatch):
    """The VOs for drawing are deferred: a step nobody reads them on never builds them;
    reading builds them once, from the step's own inputs."""
    import gymnasium as gym

    import planners.vo.planner as vo_module
    import vo_gym
    from planners.base import PlanDebug

    gym.register_envs(vo_gym)

    calls = []
    real = vo_module.velocity_obstacle

    def counting(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(vo_module, "velocity_obstacle", counting)
    env = gym.make("vo_gym/Crossing-v1")
    obs, _ = env.reset(seed=1)
    policy = planners.make("vo", env)
    for _ in range(3):
        policy.act(obs)
        obs, *_ = env.step(policy.act(obs))
    assert calls == []
    vos = policy.debug.velocity_obstacles
    assert len(calls) == 1 and policy.debug.velocity_obstacles is vos
    (position, positions, velocities, radii, tau) = calls[0]
    np.testing.assert_array_equal(vos.apex, velocities)
    expected = real(position, positions, velocities, radii, tau)
    np.testing.assert_array_equal(vos.distance, expected.distance)
    assert len(vos.radius) == len(radii) > 0
    with pytest.raises(ValueError, match="deferred field"):
        PlanDebug().defer("forecast", lambda: None)
