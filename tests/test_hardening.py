"""Issue #13: every reproduction of the adversarial run, as a regression test.

D1/D7 physics (walls, substep cap), D10 top speed, D2 zero obstacles, D3 HighwayRamp's
start and exit, D4 reward weights, D5 strings and bools, D6 obstacle counts, D8
infeasible starts, D9 per-episode reset options, D12 layouts, actions, observation
bound and the substep warning. The property tests of each class are at the end (the
fuzz over every id is ``tests/test_fuzz.py``).
"""

from __future__ import annotations

import logging
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import vo_gym
from envs.base import Layout, VoGymEnv
from envs.motion import ConstantVelocity
from envs.world import MAX_SUBSTEPS
from vo_gym.gbm import GBMSpec, GBMState, WheelController, forward_twist
from vo_gym.validation import check_finite_array, check_int, check_real

gym.register_envs(vo_gym)

LEFT = np.array([-1.0, 0.0], np.float32)
GENERATED = ("Crossing", "SCurve", "Irregular")


def run_into_wall(env: gym.Env, action: np.ndarray, steps: int) -> tuple[dict, dict]:
    """Step ``action`` until the episode ends; return the last observation and info."""
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return obs, info


def inside(env: gym.Env, x: float, y: float, margin: float = 0.0) -> bool:
    """(x, y) [m] lies in the arena widened by ``margin`` [m]."""
    (x0, y0), (x1, y1) = env.unwrapped.world_state()["bounds"]
    return x0 - margin <= x <= x1 + margin and y0 - margin <= y <= y1 + margin


def one_step(env: gym.Env) -> float:
    """How far the robot can move in one control step [m]: the contact ends the
    episode at the end of the step in which it happened."""
    cfg = env.unwrapped.config
    return cfg.dt * cfg.robot.max_speed


# ---------------------------------------------------------------------------- D1, D7


def test_d1_small_robot_among_large_obstacles_stops_at_the_wall() -> None:
    rec = {"time": [0.0, 100.0], "positions": [[[8.0, 8.0]], [[8.0, 8.0]]], "radii": [3.0]}
    env = gym.make("vo_gym/Replay-v1", dt=0.65, replay=rec)
    env.reset(seed=0)
    obs, info = run_into_wall(env, LEFT, 90)
    assert info["outcome"] == "collision" and info["collision_with"] == "wall"
    assert inside(env, *obs["robot"][:2].tolist(), margin=one_step(env))


def test_d1_tiny_robot_with_a_long_step_stops_at_the_wall() -> None:
    env = gym.make("vo_gym/Irregular-v1", robot_radius=0.05, dt=0.5, n_obstacles_range=(0, 0))
    env.reset(seed=0)
    obs, info = run_into_wall(env, LEFT, 400)
    assert info["collision_with"] == "wall"
    assert inside(env, *obs["robot"][:2].tolist(), margin=one_step(env))
    # the robot moves at most half its radius per substep
    assert 0.5 * 1.5 / env.unwrapped.physics_substeps <= 0.5 * 0.05 + 1e-12


def test_d7_a_huge_jump_in_a_recording_is_refused_naming_the_positions() -> None:
    far = {"time": [0.0, 1.0], "positions": [[[5.0, 5.0]], [[1e6, 5.0]]], "radii": [0.3]}
    with pytest.raises(ValueError, match=r"replay\['positions'\]"):
        gym.make("vo_gym/Replay-v1", replay=far)
    fast = {"time": [0.0, 1e-3], "positions": [[[5.0, 5.0]], [[8000.0, 5.0]]], "radii": [0.3]}
    with pytest.raises(ValueError, match=r"replay\['positions'\].*substeps"):
        gym.make("vo_gym/Replay-v1", replay=fast)
    env = gym.make("vo_gym/Replay-v1")
    with pytest.raises(ValueError, match=r"replay\['positions'\]"):  # per episode too
        env.reset(seed=0, options={"replay": fast})


def test_d7_an_absurd_top_speed_is_refused_at_make() -> None:
    with pytest.raises(ValueError, match=r"max_speed.*substeps") as err:
        gym.make("vo_gym/SCurve-v1", max_speed=1e308)
    assert str(MAX_SUBSTEPS) in str(err.value)


def test_d7_fast_obstacles_beyond_the_cap_are_refused_naming_their_field() -> None:
    with pytest.raises(ValueError, match="obstacle_speed_range"):
        gym.make(
            "vo_gym/Crossing-v1",
            dt=10.0,
            robot_radius=0.05,
            obstacle_speed_range=(100.0, 100.0),
            radius_range=(0.01, 0.01),
        )


# ---------------------------------------------------------------------------- D10


def test_d10_wheels_mode_never_exceeds_top_speed_with_unequal_offsets() -> None:
    env = gym.make("vo_gym/SCurve-v1", action_mode="wheels", front_offset=0.02, rear_offset=0.3)
    env.reset(seed=0)
    top = env.unwrapped.config.robot.max_speed
    action = np.array([math.acos(1 / 3) / (math.pi / 2), 0, 1, 1], np.float32)
    for _ in range(30):
        obs, _, terminated, _, _ = env.step(action)
        assert math.hypot(*obs["robot"][2:4].tolist()) <= top * (1 + 1e-6)
        speed = np.hypot(*env.unwrapped.world_state()["robot_velocity"])
        assert speed <= top * (1 + 1e-12)
        if terminated:
            break


def test_d10_twist_mode_never_exceeds_top_speed_with_unequal_offsets() -> None:
    env = gym.make("vo_gym/SCurve-v1", action_mode="twist", front_offset=0.02, rear_offset=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(60):
        _, _, terminated, _, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert np.hypot(*env.unwrapped.world_state()["robot_velocity"]) <= 1.5 * (1 + 1e-12)
        if terminated:
            env.reset()


offsets = st.floats(0.01, 1.0)
angles = st.floats(-math.pi, math.pi)


@settings(max_examples=300, deadline=None)
@given(a=offsets, b=offsets, df=angles, dr=angles, sf=st.floats(-1, 1), sr=st.floats(-1, 1))
def test_d10_realised_speed_is_the_fit_capped_at_top_speed(a, b, df, dr, sf, sr) -> None:
    spec = GBMSpec(front_offset=a, rear_offset=b)
    top = spec.max_speed
    state = GBMState(steer_front=df, steer_rear=dr, speed_front=sf * top, speed_rear=sr * top)
    vx, vy, w = state.twist(spec)
    # brute force: the least-squares fit of the two wheels' velocities (4x3 system)
    jac = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, a], [1.0, 0.0, 0.0], [0.0, 1.0, -b]])
    wheels = np.array(
        [
            state.speed_front * math.cos(df),
            state.speed_front * math.sin(df),
            state.speed_rear * math.cos(dr),
            state.speed_rear * math.sin(dr),
        ]
    )
    fit = np.linalg.lstsq(jac, wheels, rcond=None)[0]
    fit_speed = math.hypot(fit[0], fit[1])
    assert math.hypot(vx, vy) <= top * (1 + 1e-12)
    assert w == pytest.approx(fit[2], abs=1e-9)
    if fit_speed <= top:
        np.testing.assert_allclose((vx, vy), fit[:2], atol=1e-9)
    else:  # the same direction, at top speed
        np.testing.assert_allclose((vx, vy), fit[:2] * (top / fit_speed), atol=1e-9)
    # the pure kinematic fit is unchanged
    np.testing.assert_allclose(
        forward_twist(spec, state.speed_front, df, state.speed_rear, dr), fit, atol=1e-9
    )


def test_d10_equal_offsets_are_never_rescaled() -> None:
    spec = GBMSpec()
    rng = np.random.default_rng(1)
    for _ in range(2000):
        df, dr = rng.uniform(-math.pi, math.pi, 2)
        sf, sr = rng.uniform(-1.5, 1.5, 2)
        state = GBMState(steer_front=df, steer_rear=dr, speed_front=sf, speed_rear=sr)
        assert state.twist(spec) == forward_twist(spec, sf, df, sr, dr)


# ---------------------------------------------------------------------------- D2


@pytest.mark.parametrize("name", GENERATED)
def test_d2_zero_obstacles_works(name: str) -> None:
    env = gym.make(f"vo_gym/{name}-v1", n_obstacles_range=(0, 0))
    obs, _ = env.reset(seed=0)
    assert obs["obstacle_mask"].sum() == 0
    for _ in range(5):
        obs, reward, *_ = env.step(np.array([1.0, 0.0], np.float32))
        assert env.observation_space.contains(obs) and math.isfinite(reward)


def test_d2_zero_obstacles_in_a_replay() -> None:
    empty = {"time": [0.0, 1.0], "positions": np.zeros((2, 0, 2)), "radii": np.zeros(0)}
    env = gym.make("vo_gym/Replay-v1", replay=empty)
    obs, _ = env.reset(seed=0)
    assert obs["obstacle_mask"].sum() == 0
    env.step(np.array([1.0, 0.0], np.float32))


# ---------------------------------------------------------------------------- D3


@pytest.mark.parametrize(
    "overrides,field",
    [
        ({"start": (math.nan, 0.0)}, "start"),
        ({"exit": (math.inf, 0.0)}, "exit"),
        ({"exit": (1e999, 0.0)}, "exit"),
        ({"exit": (100.0, 4.4)}, "exit"),
        ({"start": "ab"}, "start"),
        ({"start": (0.0, -0.8, 1.0)}, "start"),
    ],
)
def test_d3_highway_start_and_exit_are_validated(overrides: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        gym.make("vo_gym/HighwayRamp-v1", **overrides)


def test_d3_a_valid_highway_exit_is_stored_as_floats() -> None:
    env = gym.make("vo_gym/HighwayRamp-v1", exit=(2, 5))
    assert env.unwrapped.config.exit == (2.0, 5.0)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs["goal"], [2.0, 5.0])


# ---------------------------------------------------------------------------- D4, D5


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan, "1", True])
def test_d4_reward_weights_must_be_finite_numbers(value) -> None:
    with pytest.raises(ValueError, match=r"reward_weights\.goal"):
        gym.make("vo_gym/SCurve-v1", reward_weights={"goal": value})


@pytest.mark.parametrize(
    "overrides,field",
    [
        ({"goal_tolerance": "0.3"}, "goal_tolerance"),
        ({"dt": "0.1"}, "dt"),
        ({"dt": True}, "dt"),
        ({"max_obstacles": True}, "max_obstacles"),
        ({"max_obstacles": "3"}, "max_obstacles"),
        ({"robot_radius": "0.3"}, "radius"),
        ({"physics_substeps": 2.5}, "physics_substeps"),
        ({"render_size": None}, "render_size"),
        ({"n_obstacles_range": ("1", 2)}, "n_obstacles_range"),
        ({"radius_range": (0.3, True)}, "radius_range"),
        ({"action_mode": ["velocity"]}, "action_mode"),
    ],
)
def test_d5_strings_and_bools_are_refused_naming_the_field(overrides: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field) as err:
        gym.make("vo_gym/Crossing-v1", **overrides)
    assert "TypeError" not in str(err.value)


def test_d5_numbers_are_stored_as_python_numbers() -> None:
    cfg = gym.make(
        "vo_gym/SCurve-v1",
        dt=np.float32(0.25),
        goal_tolerance=1,
        max_obstacles=np.int64(4),
        n_obstacles_range=(1.0, 2),
        robot_radius=np.float64(0.3),
    ).unwrapped.config
    assert type(cfg.dt) is float and cfg.dt == 0.25
    assert type(cfg.goal_tolerance) is float
    assert type(cfg.max_obstacles) is int and cfg.max_obstacles == 4
    assert cfg.n_obstacles_range == (1, 2) and all(type(n) is int for n in cfg.n_obstacles_range)
    assert type(cfg.robot.radius) is float


def test_d5_validation_helpers_refuse_non_numbers() -> None:
    for bad in ("0.1", True, np.bool_(False), None, [1.0], 10**400, object()):
        with pytest.raises(ValueError, match="dt must be a real number"):
            check_real("dt", bad)
        if type(bad) is not int:  # a (large) int is an int
            with pytest.raises(ValueError, match="n must be an integer"):
                check_int("n", bad)
    with pytest.raises(ValueError, match=r"n must be an integer in \[0, 5\]"):
        check_int("n", 10**400, 0, 5)
    assert check_real("dt", np.array(0.5)) == 0.5 and type(check_real("dt", 1)) is float
    assert check_int("n", 3.0) == 3 and type(check_int("n", np.int32(3))) is int
    with pytest.raises(ValueError, match="x must be an array of real numbers"):
        check_finite_array("x", ["1", "0"])


# ---------------------------------------------------------------------------- D6


@pytest.mark.parametrize(
    "overrides",
    [
        {"max_obstacles": 2, "n_obstacles_range": (6, 8)},
        {"n_obstacles_range": (0, 10**30)},
        {"n_obstacles_range": (10**5, 10**5)},
    ],
)
@pytest.mark.parametrize("name", GENERATED)
def test_d6_obstacle_count_upper_bound_is_checked(name: str, overrides: dict) -> None:
    with pytest.raises(ValueError, match="n_obstacles_range"):
        gym.make(f"vo_gym/{name}-v1", **overrides)


def test_d6_more_obstacles_than_slots_needs_a_finite_sensor_range() -> None:
    env = gym.make(
        "vo_gym/Crossing-v1", max_obstacles=2, n_obstacles_range=(6, 8), sensor_range=5.0
    )
    obs, _ = env.reset(seed=0)
    assert obs["obstacle_mask"].shape == (2,)


# ---------------------------------------------------------------------------- D8


def test_d8_highway_robot_too_large_is_refused_at_make() -> None:
    with pytest.raises(ValueError, match="robot_radius"):
        gym.make("vo_gym/HighwayRamp-v1", robot_radius=2.0)


@pytest.mark.parametrize("name,room", [("Crossing", 3.0), ("SCurve", 3.0), ("Irregular", 4.0)])
def test_d8_robot_larger_than_its_room_is_refused_at_make(name: str, room: float) -> None:
    with pytest.raises(ValueError, match="robot_radius"):
        gym.make(f"vo_gym/{name}-v1", robot_radius=room)
    gym.make(f"vo_gym/{name}-v1", robot_radius=0.9 * room).reset(seed=0)


def test_d8_replay_start_inside_an_obstacle_is_a_value_error_naming_start() -> None:
    rec = {"time": [0.0, 1.0], "positions": [[[0.0, 0.0]], [[1.0, 0.0]]], "radii": [0.5]}
    env = gym.make("vo_gym/Replay-v1", replay=rec)
    with pytest.raises(ValueError, match="start"):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match="reset"):  # no half-built episode to step
        env.unwrapped.step(np.zeros(2, np.float32))
    env.reset(seed=0, options={"start": (0.0, 5.0)})  # a per-episode start clear of it
    with pytest.raises(ValueError, match="start"):
        env.reset(seed=0, options={"start": (0.5, 0.0)})
    assert env.unwrapped.config.start == (0.0, 0.0)  # back to the config given at make


@pytest.mark.parametrize("seed", range(5))
def test_d8_crowded_valid_configs_start_clear(seed: int) -> None:
    env = gym.make(
        "vo_gym/Irregular-v1", robot_radius=2.5, n_obstacles_range=(10, 10), radius_range=(1, 1)
    )
    env.reset(seed=seed)
    assert not env.unwrapped._episode.world.overlapping()


# ---------------------------------------------------------------------------- D9


def test_d9_reset_options_apply_to_one_episode() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0, options={"goal_tolerance": 1.0, "reward_weights": {"goal": 3.0}})
    assert env.unwrapped.config.goal_tolerance == 1.0
    assert env.unwrapped.config.reward_weights.goal == 3.0
    env.reset(seed=0)
    assert env.unwrapped.config.goal_tolerance == 0.3
    assert env.unwrapped.config.reward_weights.goal == 10.0


@pytest.mark.parametrize(
    "option",
    ["dt", "robot_radius", "max_speed", "max_accel", "max_steer_rate", "front_offset",
     "rear_offset", "max_yaw_rate", "robot", "action_mode", "max_obstacles"],
)  # fmt: skip
def test_d9_control_spec_fields_are_refused_in_reset_options(option: str) -> None:
    env = gym.make("vo_gym/SCurve-v1")
    spec = env.unwrapped.control_spec
    value = {} if option == "robot" else ("twist" if option == "action_mode" else 0.5)
    with pytest.raises(ValueError, match=f"{option}.*gymnasium.make"):
        env.reset(seed=0, options={option: value})
    assert env.unwrapped.control_spec == spec


def test_d9_a_planner_keeps_the_envs_dt() -> None:
    import planners

    env = gym.make("vo_gym/SCurve-v1")
    policy = planners.make("vo", env)
    env.reset(seed=0)  # gymnasium's PassiveEnvChecker breaks step() if the first reset raised
    with pytest.raises(ValueError, match="dt"):
        env.reset(seed=0, options={"dt": 0.5})
    obs, _ = env.reset(seed=0)
    env.step(policy.act(obs))
    assert env.unwrapped.dt == 0.1


@pytest.mark.parametrize("value", ["no", "yes", 1, 0, None, "True"])
def test_d9_canonical_must_be_a_real_bool(value) -> None:
    for name in ("SCurve", "HighwayRamp"):
        with pytest.raises(ValueError, match="canonical"):
            gym.make(f"vo_gym/{name}-v1").reset(seed=0, options={"canonical": value})


def test_d9_canonical_true_and_false() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    canon, _ = env.reset(seed=0, options={"canonical": True})
    plain, _ = env.reset(seed=0, options={"canonical": np.bool_(False)})
    again, _ = env.reset(seed=0)
    np.testing.assert_array_equal(plain["obstacles"], again["obstacles"])
    assert not np.array_equal(canon["obstacles"], plain["obstacles"])


# ---------------------------------------------------------------------------- D12


class CustomEnv(VoGymEnv):
    """A scenario whose layout is whatever the test gives it."""

    layout: Layout | None = None

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        return self.layout


def custom(**changes) -> Layout:
    base = {
        "start": np.zeros(2),
        "goal": np.array([5.0, 0.0]),
        "bounds": ((-3.0, -3.0), (8.0, 3.0)),
        "motions": [ConstantVelocity(np.array([[3.0, 2.0]]), np.array([[0.0, -0.1]]))],
        "radii": np.array([0.3]),
    }
    base.update(changes)
    return Layout(**base)


@pytest.mark.parametrize(
    "changes,field",
    [
        ({"goal": np.array([math.nan, 0.0])}, "layout.goal"),
        ({"start": np.array([0.0, math.inf])}, "layout.start"),
        ({"start_heading": math.inf}, "layout.start_heading"),
        ({"start_heading": "0"}, "layout.start_heading"),
        ({"static_circles": np.array([[2.0, -2.0, -0.5]])}, "static_circles"),
        ({"static_circles": np.array([[2.0, math.nan, 0.5]])}, "static_circles"),
        ({"static_circles": np.array([2.0, 1.0])}, "static_circles"),
        ({"waypoints": np.zeros((0, 2))}, "waypoints"),
        ({"waypoints": np.array([[1.0, math.nan]])}, "waypoints"),
        ({"goal": np.array([50.0, 0.0])}, "layout.goal"),
        ({"bounds": ((3.0, -3.0), (-8.0, 3.0))}, "layout.bounds"),
        ({"bounds": ((-3e4, -3.0), (8.0, 3.0))}, "layout.bounds"),
        ({"bounds": ((-3.0, -3.0), (8.0, math.inf))}, "layout.bounds"),
        ({"radii": np.array([math.inf])}, "radii"),
    ],
)
def test_d12_custom_layouts_are_validated(changes: dict, field: str) -> None:
    env = CustomEnv()
    env.layout = custom(**changes)
    with pytest.raises(ValueError, match=field):
        env.reset(seed=0)


def test_d12_a_valid_custom_layout_runs() -> None:
    env = CustomEnv()
    env.layout = custom(static_circles=np.array([[2.0, -2.0, 0.5]]), waypoints=[[2.5, 0], [5, 0]])
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    "action,match",
    [
        ([10**400, 0], "real numbers"),
        (["1", "0"], "real numbers"),
        ([True, False], "real numbers"),
        ([math.inf, 0.0], "finite"),
        ([1.0, 0.0, 0.0], "shape"),
    ],
)
def test_d12_bad_actions_are_value_errors(action, match: str) -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    env.step([1, 0])  # plain ints are numbers


def test_d12_obstacles_beyond_the_observation_bound_are_clipped() -> None:
    # an obstacle that drives 20 km away within the episode: clipped to ±1e4 in the obs
    env = CustomEnv(sensor_range=math.inf)
    env.layout = custom(
        motions=[ConstantVelocity(np.array([[3.0, 2.5]]), np.array([[0.0, 9000.0]]))],
        radii=np.array([0.3]),
    )
    env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.zeros(2, np.float32))
    assert env.unwrapped.world_state()["obstacle_positions"][0, 1] > 1e4
    assert obs["obstacles"][1] == 1e4
    assert env.observation_space.contains(obs)


def test_d12_coordinates_beyond_the_bound_are_refused_in_configs() -> None:
    with pytest.raises(ValueError, match="goal"):
        gym.make("vo_gym/Replay-v1", goal=(2e4, 0.0))
    with pytest.raises(ValueError, match="exit"):
        gym.make("vo_gym/HighwayRamp-v1", exit=(3.0, 2e4))
    far = gym.make("vo_gym/Crossing-v1", max_speed=0.01, distance_range=(900, 1000))
    obs, _ = far.reset(seed=0)  # obstacles start far out; the arena stays within the bound
    assert far.observation_space.contains(obs)


def test_d12_physics_substeps_below_the_safe_count_warns(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="envs.base"):
        gym.make("vo_gym/Irregular-v1", robot_radius=0.05, dt=0.5, physics_substeps=1).reset(seed=0)
    assert "physics_substeps = 1 is below" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="envs.base"):
        gym.make("vo_gym/Irregular-v1", physics_substeps=50).reset(seed=0)
    assert "physics_substeps" not in caplog.text


def test_d12_wheel_controller_refuses_non_finite_targets() -> None:
    ctrl = WheelController(GBMSpec())
    with pytest.raises(ValueError, match="finite"):
        ctrl.step_wheels(GBMState(), math.nan, 0.0, 1.0, 1.0, 0.1)


# ---------------------------------------------------------------------------- properties


@settings(max_examples=25, deadline=None)
@example(name="Irregular", radius=0.5, dt=1.0, max_speed=3.0, heading=1.5, seed=2813)
@given(
    name=st.sampled_from(["Crossing", "SCurve", "Irregular", "Replay"]),
    radius=st.floats(0.02, 1.0),
    dt=st.floats(0.05, 2.0),
    max_speed=st.floats(0.5, 5.0),
    heading=st.floats(-math.pi, math.pi),
    seed=st.integers(0, 2**16),
)
def test_property_the_robot_never_leaves_the_arena_without_a_wall_collision(
    name, radius, dt, max_speed, heading, seed
) -> None:
    kwargs = {"robot_radius": radius, "dt": dt, "max_speed": max_speed}
    if name != "Replay":
        kwargs["n_obstacles_range"] = (0, 1)
    try:
        env = gym.make(f"vo_gym/{name}-v1", max_episode_steps=None, **kwargs)
    except ValueError:
        return  # refused, naming the field: nothing can go wrong
    env.reset(seed=seed)
    action = np.array([math.cos(heading), math.sin(heading)], np.float32)
    # enough steps to cross any of these arenas (at most about 60 m) at full speed
    for _ in range(math.ceil(60.0 / (dt * max_speed))):
        _, _, terminated, _, info = env.step(action)
        x, y = env.unwrapped.world_state()["robot_position"].tolist()
        if not inside(env, x, y):
            # the wall is among the step's contacts; the first (collision_with) may be an
            # obstacle the robot met earlier in the same step
            assert terminated and "wall" in env.unwrapped.last_contacts
            assert info["collision_with"] == env.unwrapped.last_contacts[0]
            break
        if terminated:
            break
