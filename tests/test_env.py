"""The vo-gym environments: API conformance, determinism, validation, scenarios."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _scenes import packed_scenes
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings

import vo_gym
from envs import Layout, VoGymEnv
from envs.motion import ConstantVelocity
from envs.wrappers import EpisodeOutcome
from vo_gym.interface import (
    action_to_velocity,
    pack_observation,
    parse_observation,
)

ENV_IDS = list(vo_gym.ENV_IDS)


def rollout(env: gym.Env, seed: int, steps: int, options: dict | None = None) -> list:
    """(obs, reward, terminated, truncated) per step, under a seeded random policy."""
    obs, _ = env.reset(seed=seed, options=options)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        out.append((obs, reward, term, trunc, info.get("outcome")))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


def assert_same(a: object, b: object) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k])
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env_passes_without_warnings(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.rl
def test_sb3_check_env_passes_without_warnings(env_id: str) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make(env_id).unwrapped, warn=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_two_seeded_rollouts_are_identical(env_id: str) -> None:
    a = rollout(gym.make(env_id), seed=123, steps=150)
    b = rollout(gym.make(env_id), seed=123, steps=150)
    assert_same(a, b)
    c = rollout(gym.make(env_id), seed=124, steps=150)
    if env_id not in ("vo_gym/Replay-v1", "vo_gym/HighwayRamp-v1"):
        with pytest.raises(AssertionError):
            assert_same(a, c)


_DIGEST = """
import hashlib, sys
import gymnasium as gym
import numpy as np
import vo_gym  # noqa: F401


def digest(env_id):
    env = gym.make(env_id)
    h = hashlib.sha256()
    obs, _ = env.reset(seed=7)
    env.action_space.seed(7)
    for _ in range(200):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        for k in sorted(obs):
            h.update(np.ascontiguousarray(obs[k]).tobytes())
        h.update(np.float64(r).tobytes())
        if term or trunc:
            obs, _ = env.reset()
    return h.hexdigest()


if __name__ == "__main__":
    print(digest(sys.argv[1]))
"""


@pytest.mark.parametrize("env_id", ["vo_gym/SCurve-v1", "vo_gym/Irregular-v1"])
def test_same_seed_same_episode_across_processes(env_id: str) -> None:
    digests = {
        subprocess.run(
            [sys.executable, "-c", _DIGEST, env_id], capture_output=True, text=True, check=True
        ).stdout.strip()
        for _ in range(2)
    }
    assert len(digests) == 1
    namespace: dict = {}
    exec(_DIGEST, namespace)  # and the same in this process
    assert digests == {namespace["digest"](env_id)}


def test_make_with_module_prefix_in_fresh_interpreter() -> None:
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('vo_gym:vo_gym/SCurve-v1')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(env.unwrapped.dt, sorted(obs))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("0.1 ")
    assert "obstacle_mask" in out.stdout


def test_register_envs_and_registry_entries() -> None:
    gym.register_envs(vo_gym)
    for env_id, (_, steps) in vo_gym.ENV_IDS.items():
        assert gym.registry[env_id].max_episode_steps == steps


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode: str) -> None:
    envs = gym.make_vec("vo_gym/SCurve-v1", num_envs=2, vectorization_mode=mode)
    try:
        obs, _ = envs.reset(seed=3)
        assert obs["robot"].shape == (2, 10)
        for _ in range(5):
            obs, r, _term, _trunc, _info = envs.step(envs.action_space.sample())
        assert r.shape == (2,)
    finally:
        envs.close()


_WORKERS_SCRIPT = """
import sys
import gymnasium as gym
import vo_gym  # noqa: F401  (a user script imports the package once, at the top)


def main(context):
    envs = gym.vector.AsyncVectorEnv(
        [lambda: gym.make("vo_gym/Crossing-v1")] * 2, context=context
    )
    obs, _ = envs.reset(seed=0)
    envs.close()
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env("vo_gym/SCurve-v1", n_envs=2, vec_env_cls=SubprocVecEnv,
                        vec_env_kwargs={"start_method": context})
    sb3_obs = venv.reset()
    venv.close()
    print(obs["robot"].shape, sb3_obs["robot"].shape)


if __name__ == "__main__":
    main(sys.argv[1])
"""


@pytest.mark.rl
@pytest.mark.parametrize("context", ["spawn", "forkserver"])
def test_registration_survives_spawn_and_forkserver_workers(context: str, tmp_path) -> None:
    pytest.importorskip("stable_baselines3")
    script = tmp_path / "workers.py"
    script.write_text(_WORKERS_SCRIPT)
    out = subprocess.run(
        [sys.executable, str(script), context], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "(2, 10) (2, 10)"


def test_make_vec_async_with_spawn_needs_no_import_in_workers() -> None:
    # make_vec hands the resolved EnvSpec to the workers: its string entry point
    # imports the scenario (and with it vo_gym) on the way.
    vec = gym.make_vec(
        "vo_gym/SCurve-v1",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
    )
    try:
        obs, _ = vec.reset(seed=0)
        assert obs["robot"].shape == (2, 10)
    finally:
        vec.close()


# ---------------------------------------------------------------- actions


def test_non_finite_action_raises_value_error() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, dtype=np.float32))


def test_out_of_range_action_is_clipped_to_top_speed() -> None:
    a = gym.make("vo_gym/SCurve-v1")
    b = gym.make("vo_gym/SCurve-v1")
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(40):
        oa = a.step(np.array([5.0, 0.0], dtype=np.float32))[0]
        ob = b.step(np.array([1.0, 0.0], dtype=np.float32))[0]
    np.testing.assert_array_equal(oa["robot"], ob["robot"])
    spec = a.unwrapped.control_spec
    assert math.isclose(float(oa["robot"][2]), spec.max_speed, rel_tol=1e-6)


@pytest.mark.parametrize("action", [(1.0, 1.0), (0.3, -0.7), (-2.0, 0.5), (0.0, 0.0)])
def test_env_decodes_velocity_actions_like_action_to_velocity(action: tuple) -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0)
    a = np.array(action, dtype=np.float32)
    info = env.step(a)[-1]
    command = action_to_velocity(a, env.unwrapped.control_spec)
    # from rest, the smoothness term is the norm of the first velocity command
    assert info["rewards"]["smoothness"] == math.hypot(*command.tolist())


def test_diagonal_action_never_exceeds_top_speed() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0)
    vmax = env.unwrapped.control_spec.max_speed
    for _ in range(60):
        obs = env.step(np.array([1.0, 1.0], dtype=np.float32))[0]
        assert math.hypot(obs["robot"][2], obs["robot"][3]) <= vmax + 1e-6


@pytest.mark.parametrize("mode,size", [("twist", 3), ("wheels", 4)])
def test_other_action_modes(mode: str, size: int) -> None:
    env = gym.make("vo_gym/SCurve-v1", action_mode=mode)
    assert env.action_space.shape == (size,)
    env.reset(seed=0)
    action = np.zeros(size, dtype=np.float32)
    action[0] = 1.0
    if mode == "twist":
        action[2] = 1.0  # turn while driving
    else:
        action[2:] = 0.5  # front wheel steered to +π/2, rear straight, both driving
    for _ in range(20):
        obs = env.step(action)[0]
    if mode == "twist":
        assert abs(obs["robot"][4]) > 0.5  # heading changed
    else:
        assert obs["robot"][6] == pytest.approx(math.pi / 2)
        assert obs["robot"][7] == pytest.approx(0.0)
        assert obs["robot"][5] > 0.1  # the steered front wheel turns the body


def test_translation_keeps_heading() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0)
    for k in range(80):
        angle = 0.3 * k
        obs, _r, term, trunc, _info = env.step(
            np.array([math.cos(angle), math.sin(angle)], dtype=np.float32)
        )
        assert obs["robot"][4] == 0.0
        if term or trunc:
            break
    assert k >= 20  # the heading was held for a good part of a turn of commands


# ---------------------------------------------------------------- configuration


def test_make_overrides_robot_and_dt() -> None:
    env = gym.make("vo_gym/Replay-v1", robot_radius=0.3, max_speed=1.0, dt=0.25)
    spec = env.unwrapped.control_spec
    assert (spec.radius, spec.max_speed, spec.dt) == (0.3, 1.0, 0.25)
    assert env.unwrapped.dt == 0.25


@pytest.mark.parametrize(
    "overrides,words",
    [
        ({"robot_radius": -1.0}, ["radius", "(0, inf)"]),
        ({"dt": 0.0}, ["dt", "(0"]),
        ({"max_obstacles": 0}, ["max_obstacles", "[1, 1000]"]),
        ({"goal_tolerance": float("nan")}, ["goal_tolerance"]),
        ({"action_mode": "steer"}, ["action_mode", "velocity"]),
        ({"no_such_option": 1}, ["no_such_option", "accepted"]),
        ({"n_obstacles_range": (3, 1)}, ["n_obstacles_range", "min <= max"]),
    ],
)
def test_bad_config_names_field_and_range(overrides: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        gym.make("vo_gym/SCurve-v1", **overrides)
    for w in words:
        assert w in str(err.value)


def test_reset_options_override_config_but_not_spaces() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0, options={"goal_tolerance": 1.0})
    assert env.unwrapped.config.goal_tolerance == 1.0
    with pytest.raises(ValueError, match="max_obstacles"):
        env.reset(options={"max_obstacles": 3})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"canonicall": True})


# ---------------------------------------------------------------- observation


def test_observation_holds_no_future_and_matches_truth() -> None:
    env = gym.make("vo_gym/Irregular-v1")
    obs, _ = env.reset(seed=5)
    assert set(obs) == {
        "robot",
        "goal",
        "obstacles",
        "obstacle_mask",
        "obstacle_id",
        "bounds",
        "static_circles",
        "static_mask",
    }
    for _ in range(10):
        obs = env.step(env.action_space.sample())[0]
    ws = env.unwrapped.world_state()
    o = parse_observation(obs)
    np.testing.assert_allclose(
        o.obstacle_positions, ws["obstacle_positions"][o.obstacle_ids], atol=1e-5
    )
    np.testing.assert_allclose(o.position, ws["robot_position"], atol=1e-5)


@settings(max_examples=200, deadline=None)
@given(scene=packed_scenes())
def test_parse_observation_inverts_pack_observation(scene: tuple) -> None:
    robot, goal, rows, ids, k, slot_index, bounds, static, s = scene
    obs = pack_observation(
        robot,
        goal,
        rows,
        ids,
        obstacle_slots=k,
        slot_index=slot_index,
        bounds=bounds,
        static_circles=static,
        static_slots=s,
    )
    space = gym.make(
        "vo_gym/Crossing-v1", max_obstacles=k, max_static_circles=s, n_obstacles_range=(0, k)
    ).observation_space
    assert space.contains(obs)
    assert {key: v.dtype for key, v in obs.items()} == {
        key: sub.dtype for key, sub in space.spaces.items()
    }
    o = parse_observation(obs)
    order = np.arange(len(ids)) if slot_index is None else np.argsort(slot_index)
    np.testing.assert_array_equal(o.obstacle_ids, ids[order])
    np.testing.assert_array_equal(o.obstacle_positions, rows[order, 0:2])
    np.testing.assert_array_equal(o.obstacle_velocities, rows[order, 2:4])
    np.testing.assert_array_equal(o.obstacle_radii, rows[order, 4])
    np.testing.assert_array_equal(o.position, robot[0:2])
    np.testing.assert_array_equal(o.velocity, robot[2:4])
    assert (o.heading, o.yaw_rate) == (robot[4], robot[5])
    np.testing.assert_array_equal(o.steer, robot[6:8])
    np.testing.assert_array_equal(o.wheel_speed, robot[8:10])
    np.testing.assert_array_equal(o.goal, goal)
    np.testing.assert_array_equal(o.bounds, np.ravel(bounds))
    np.testing.assert_array_equal(o.static_circles, static)


def test_env_observation_is_pack_of_its_parse() -> None:
    env = gym.make("vo_gym/Crossing-v1", sensor_range=4.0, max_obstacles=3)
    obs, _ = env.reset(seed=2)
    for _ in range(20):
        obs = env.step(env.action_space.sample())[0]
        o = parse_observation(obs)
        rows = np.column_stack((o.obstacle_positions, o.obstacle_velocities, o.obstacle_radii))
        robot = (*o.position, *o.velocity, o.heading, o.yaw_rate, *o.steer, *o.wheel_speed)
        again = pack_observation(
            robot,
            o.goal,
            rows,
            o.obstacle_ids,
            obstacle_slots=3,
            slot_index=np.flatnonzero(obs["obstacle_mask"]),
            bounds=o.bounds,
            static_circles=o.static_circles,
            static_slots=env.unwrapped.config.max_static_circles,
        )
        assert_same(again, obs)
        assert all(again[key].dtype == obs[key].dtype for key in obs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"robot": np.zeros(9)}, "robot must have shape"),
        ({"goal": np.zeros(3)}, "goal must have shape"),
        ({"obstacles": np.zeros((3, 5)), "ids": [0, 1, 2]}, "M <= K"),
        ({"obstacles": np.zeros((1, 4))}, "obstacles must have shape"),
        ({"ids": [-1]}, "ids must be"),
        ({"slot_index": [2]}, "slot_index must hold"),
        ({"obstacles": np.zeros((2, 5)), "ids": [0, 1], "slot_index": [1, 1]}, "distinct"),
    ],
)
def test_pack_observation_rejects_bad_input(kwargs: dict, match: str) -> None:
    args = {"robot": np.zeros(10), "goal": np.zeros(2), "obstacles": np.zeros((1, 5)), "ids": [0]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        pack_observation(**args, obstacle_slots=2)


# ---------------------------------------------------------------- the map: walls, static circles


class Pillars(VoGymEnv):
    """One walker and ``n_pillars`` static circles on the row y = 3 m."""

    scenario_options = ("n_pillars",)

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        n = int(options.get("n_pillars", 3))
        pillars = np.column_stack((2.0 + 1.5 * np.arange(n), np.full(n, 3.0), np.full(n, 0.5)))
        return Layout(
            start=np.zeros(2),
            goal=np.array([12.0, 0.0]),
            bounds=((-3.0, -6.0), (15.0, 6.0)),
            motions=[ConstantVelocity(start=[[8.0, -4.0]], velocity=[[0.0, 0.5]])],
            radii=np.array([0.4]),
            static_circles=pillars,
        )


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces_contain_the_observation_and_bounds_are_the_layouts(env_id: str) -> None:
    env = gym.make(env_id)
    space = env.observation_space
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        assert space.contains(obs)
        assert {key: v.dtype for key, v in obs.items()} == {
            key: sub.dtype for key, sub in space.spaces.items()
        }
        (x0, y0), (x1, y1) = env.unwrapped.world_state()["bounds"]
        np.testing.assert_array_equal(obs["bounds"], np.float32((x0, y0, x1, y1)))
        obs = env.step(env.action_space.sample())[0]
    s = env.unwrapped.config.max_static_circles
    assert obs["static_circles"].shape == (3 * s,) and obs["static_mask"].shape == (s,)


def test_static_circles_are_observed_exactly_without_range_or_noise() -> None:
    env = Pillars(sensor_range=1.0, position_noise=0.5, velocity_noise=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    pillars = env.world_state()["static_circles"]
    for _ in range(3):
        assert env.observation_space.contains(obs)
        np.testing.assert_array_equal(obs["static_mask"], [1, 1, 1, 0, 0, 0, 0, 0])
        np.testing.assert_array_equal(obs["static_circles"][:9], pillars.reshape(-1))
        np.testing.assert_array_equal(obs["static_circles"][9:], 0.0)
        o = parse_observation(obs)
        np.testing.assert_array_equal(o.static_circles, pillars)
        np.testing.assert_array_equal(o.bounds, (-3.0, -6.0, 15.0, 6.0))
        obs = env.step(np.array([0.5, 0.0], dtype=np.float32))[0]
    obs, _ = env.reset(seed=0, options={"n_pillars": 0})
    assert obs["static_mask"].sum() == 0 and parse_observation(obs).static_circles.shape == (0, 3)


def test_more_static_circles_than_slots_is_refused() -> None:
    env = Pillars(max_static_circles=3)
    obs, _ = env.reset(seed=0)
    assert obs["static_mask"].tolist() == [1, 1, 1]
    with pytest.raises(ValueError, match="max_static_circles"):
        env.reset(seed=0, options={"n_pillars": 4})
    with pytest.raises(ValueError, match="max_static_circles"):
        env.reset(options={"max_static_circles": 5})  # changes the spaces
    with pytest.raises(ValueError, match=r"max_static_circles.*\[1, 1000\]"):
        gym.make("vo_gym/SCurve-v1", max_static_circles=0)


def test_control_spec_declares_the_sensor_noise() -> None:
    env = gym.make("vo_gym/Crossing-v1", position_noise=0.05, velocity_noise=0.2)
    spec = env.unwrapped.control_spec
    assert (spec.position_noise, spec.velocity_noise) == (0.05, 0.2)
    spec = gym.make("vo_gym/Crossing-v1").unwrapped.control_spec
    assert (spec.position_noise, spec.velocity_noise) == (0.0, 0.0)


def test_sensor_range_and_stable_identity() -> None:
    env = gym.make(
        "vo_gym/Crossing-v1", sensor_range=4.0, max_obstacles=3, n_obstacles_range=(8, 8)
    )
    obs, _ = env.reset(seed=1)
    slot_of: dict[int, int] = {}
    kept = 0  # steps at which an obstacle still in view was checked to keep its slot
    for _ in range(100):
        obs, _, term, trunc, _ = env.step(np.array([0.5, 0.0], dtype=np.float32))
        table = obs["obstacles"].reshape(3, 5)
        robot = obs["robot"][:2]
        for slot in range(3):
            if obs["obstacle_mask"][slot]:
                assert np.hypot(*(table[slot, :2] - robot)) <= 4.0 + 1e-4
                oid = int(obs["obstacle_id"][slot])
                if oid in slot_of:
                    assert slot_of[oid] == slot, f"obstacle {oid} changed slot while in view"
                    kept += 1
                slot_of[oid] = slot
            else:
                assert obs["obstacle_id"][slot] == -1
                assert np.all(table[slot] == 0)
        seen = {int(i) for i, m in zip(obs["obstacle_id"], obs["obstacle_mask"], strict=True) if m}
        slot_of = {i: s for i, s in slot_of.items() if i in seen}
        if term or trunc:
            break
    assert kept >= 10  # the identity check ran, for more than a glimpse


def test_measurement_noise_has_configured_std() -> None:
    env = gym.make("vo_gym/Crossing-v1", position_noise=0.1, velocity_noise=0.05)
    obs, _ = env.reset(seed=2)
    errs_p, errs_v = [], []
    for _ in range(100):
        obs, _, term, trunc, _ = env.step(np.zeros(2, dtype=np.float32))
        ws = env.unwrapped.world_state()
        o = parse_observation(obs)
        errs_p.append(o.obstacle_positions - ws["obstacle_positions"][o.obstacle_ids])
        errs_v.append(o.obstacle_velocities - ws["obstacle_velocities"][o.obstacle_ids])
        if term or trunc:
            break
    assert np.std(np.concatenate(errs_p)) == pytest.approx(0.1, rel=0.15)
    assert np.std(np.concatenate(errs_v)) == pytest.approx(0.05, rel=0.15)


# ---------------------------------------------------------------- episode end and rewards


def drive_to_goal(env: gym.Env, options: dict | None = None, seed: int = 0) -> dict:
    obs, _ = env.reset(seed=seed, options=options)
    while True:
        o = parse_observation(obs)
        d = o.goal - o.position
        action = (d / max(np.linalg.norm(d), 1e-9) * min(1.0, np.linalg.norm(d))).astype(np.float32)
        obs, _r, term, trunc, info = env.step(action)
        if term or trunc:
            return info


def test_goal_reached_is_success() -> None:
    env = gym.make(
        "vo_gym/Replay-v1",
        replay={"time": [0.0, 1.0], "positions": [[[50.0, 50.0]], [[50.0, 51.0]]], "radii": [0.3]},
        start=(0.0, 0.0),
        goal=(5.0, 0.0),
    )
    info = drive_to_goal(env)
    assert info["outcome"] == "success" and info["is_success"] is True
    assert info["collision_with"] == ""
    assert info["rewards"]["goal"] == 1.0


def test_collision_names_what_was_hit_and_terminates() -> None:
    # an obstacle sitting on the straight path
    rec = {"time": [0.0, 1.0], "positions": [[[3.0, 0.0]], [[3.0, 0.0]]], "radii": [0.5]}
    env = gym.make("vo_gym/Replay-v1", replay=rec, start=(0.0, 0.0), goal=(6.0, 0.0))
    info = drive_to_goal(env)
    assert info["outcome"] == "collision"
    assert info["collision_with"] == "obstacle:0"
    assert info["is_success"] is False and info["rewards"]["collision"] == 1.0


def test_wall_collision() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=0)
    for _ in range(200):
        _, _, term, _, info = env.step(np.array([0.0, -1.0], dtype=np.float32))
        if term:
            break
    assert info["outcome"] == "collision" and info["collision_with"] == "wall"


def test_timeout_outcome_at_max_episode_steps() -> None:
    env = gym.make("vo_gym/SCurve-v1", max_episode_steps=20)
    env.reset(seed=0)
    for k in range(20):
        _, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        assert term is False
        assert trunc == (k == 19)
    assert "outcome" not in info and info["is_success"] is False
    named = EpisodeOutcome(gym.make("vo_gym/SCurve-v1", max_episode_steps=20))
    named.reset(seed=0)
    for _ in range(20):
        _, _, term, trunc, info = named.step(np.zeros(2, dtype=np.float32))
    assert trunc and not term and (info["outcome"], info["collision_with"]) == ("timeout", "")


def test_reward_is_weighted_sum_of_terms_computed_independently() -> None:
    # every weight distinct and non-zero, so a dropped or swapped term shows
    weights = {"progress": 2.0, "goal": 7.0, "collision": -3.0, "time": -1.5, "smoothness": -0.25}
    far = {"time": [0.0, 1.0], "positions": [[[50.0, 50.0]], [[50.0, 51.0]]], "radii": [0.3]}
    env = gym.make(
        "vo_gym/Replay-v1", replay=far, start=(0.0, 0.0), goal=(3.0, 1.0), reward_weights=weights
    )
    obs, _ = env.reset(seed=0)
    cfg = env.unwrapped.config
    vmax, goal = cfg.robot.max_wheel_speed, np.array([3.0, 1.0])
    distance = float(np.linalg.norm(goal))
    last_command = np.zeros(2)
    for k in range(200):
        d = goal - obs["robot"][:2].astype(np.float64)
        a = (d / max(np.linalg.norm(d), 1e-9) * min(1.0, np.linalg.norm(d))).astype(np.float32)
        if k % 7 == 3:
            a = (0.5 * a).astype(np.float32)  # a change of command now and then
        obs, r, term, trunc, info = env.step(a)
        command = np.asarray(a, np.float64) * vmax  # |a| <= 1: no clipping, no shortening
        now = float(np.linalg.norm(goal - env.unwrapped.world_state()["robot_position"]))
        terms = {
            "progress": distance - now,
            "goal": float(now <= cfg.goal_tolerance),
            "collision": 0.0,
            "time": cfg.dt,
            "smoothness": float(np.linalg.norm(command - last_command)),
        }
        expected = sum(weights[name] * value for name, value in terms.items())
        assert r == pytest.approx(expected, rel=1e-6, abs=1e-6), (k, terms, info["rewards"])
        assert info["rewards"] == pytest.approx(terms, rel=1e-6, abs=1e-6)
        distance, last_command = now, command
        if term or trunc:
            break
    assert term and info["outcome"] == "success"
    assert terms["goal"] == 1.0 and r > weights["goal"] - 1.0  # the goal step was checked


def test_collision_inside_the_goal_tolerance_is_a_collision_not_a_success() -> None:
    # the robot rests inside the goal tolerance; an obstacle runs into it in the first step
    env = OnTheGoal()
    env.reset(seed=0)
    _, r, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
    robot = env.world_state()["robot_position"]
    assert np.linalg.norm(robot) <= env.config.goal_tolerance  # the goal was reached...
    assert term and not trunc  # ...and the robot was hit in the same step
    assert info["outcome"] == "collision" and info["collision_with"] == "obstacle:0"
    assert info["is_success"] is False
    assert info["rewards"]["goal"] == 0.0 and info["rewards"]["collision"] == 1.0
    w = env.config.reward_weights
    assert r == pytest.approx(w.collision + w.time * env.config.dt, abs=1e-9)


class OnTheGoal(VoGymEnv):
    """The robot starts 0.1 m from the goal; a disc 0.2 m away closes in at 5 m/s."""

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        gap = 0.4 + 0.3 + 0.2  # robot radius + obstacle radius + 0.2 m
        return Layout(
            start=np.array([0.1, 0.0]),
            goal=np.zeros(2),
            bounds=((-5.0, -5.0), (5.0, 5.0)),
            motions=[ConstantVelocity(start=[[0.1, gap]], velocity=[[0.0, -5.0]])],
            radii=np.array([0.3]),
        )


class Route(VoGymEnv):
    """An empty arena and a route of three waypoints; the last one is the goal."""

    scenario_options = ("start",)

    def _generate(self, rng: np.random.Generator, options: dict) -> Layout:
        return Layout(
            start=np.asarray(options.get("start", (0.0, 0.0)), float),
            goal=np.array([4.0, 3.0]),
            bounds=((-2.0, -2.0), (6.0, 5.0)),
            motions=[ConstantVelocity(start=[[-1.5, -1.5]], velocity=[[0.0, 0.0]])],
            radii=np.array([0.2]),
            waypoints=np.array([[2.0, 0.0], [2.0, 3.0], [4.0, 3.0]]),
        )


def test_observed_goal_advances_along_the_waypoints_and_the_last_ends_in_success() -> None:
    env = Route()
    obs, _ = env.reset(seed=0)
    reach = max(env.config.goal_tolerance, env.config.robot.radius)
    observed = [tuple(obs["goal"].tolist())]
    for _ in range(300):
        d = obs["goal"] - obs["robot"][:2]
        a = (d / max(np.linalg.norm(d), 1e-9) * min(1.0, np.linalg.norm(d))).astype(np.float32)
        before = obs["goal"].copy()
        obs, _r, term, trunc, info = env.step(a)
        robot = env.world_state()["robot_position"]
        if not np.array_equal(obs["goal"], before):
            observed.append(tuple(obs["goal"].tolist()))
            assert np.linalg.norm(robot - before) <= reach + 1e-9  # passed within reach
            assert info["rewards"]["progress"] == 0.0  # no jump in progress at a switch
            np.testing.assert_array_equal(env.world_state()["waypoint"], obs["goal"])
        if term or trunc:
            break
        assert info["rewards"]["goal"] == 0.0 and not info["is_success"]
    assert observed == [(2.0, 0.0), (2.0, 3.0), (4.0, 3.0)]
    assert term and info["outcome"] == "success" and info["is_success"] is True
    assert np.linalg.norm(robot - (4.0, 3.0)) <= env.config.goal_tolerance


def test_passing_a_waypoint_inside_the_goal_tolerance_is_no_success() -> None:
    # the robot starts on the first waypoint: it is skipped, the episode goes on
    env = Route(goal_tolerance=0.5)
    env.reset(seed=0, options={"start": (2.0, 0.0)})
    obs, _r, term, _trunc, info = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(obs["goal"], np.float32((2.0, 3.0)))
    assert not term and not info["is_success"] and info["rewards"]["goal"] == 0.0


def test_canonical_scurve_instance_is_fixed() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    ws = []
    for seed in (0, 1):
        env.reset(seed=seed, options={"canonical": True})
        ws.append(env.unwrapped.world_state())
    np.testing.assert_array_equal(ws[0]["obstacle_positions"], [[4.0, -2.6], [8.0, 4.6]])
    np.testing.assert_array_equal(ws[0]["goal"], ws[1]["goal"])
    np.testing.assert_array_equal(ws[0]["obstacle_positions"], ws[1]["obstacle_positions"])


@pytest.mark.parametrize("seed", range(20))
def test_scurve_layout_matches_its_description(seed: int) -> None:
    env = gym.make("vo_gym/SCurve-v1")
    env.reset(seed=seed)
    ws = env.unwrapped.world_state()
    d = np.linalg.norm(ws["goal"] - ws["start"])
    assert 10.0 <= d <= 15.1
    assert 1 <= len(ws["obstacle_radii"]) <= 3


# ---------------------------------------------------------------- replay


def test_replay_from_npz_and_per_episode_options(tmp_path) -> None:
    t = np.linspace(0.0, 10.0, 26)
    pos = np.stack(
        [
            np.column_stack((np.full_like(t, 4.0), -5.0 + t)),
            np.column_stack((8.0 - 0.5 * t, np.full_like(t, 1.0))),
        ],
        axis=1,
    )
    path = tmp_path / "rec.npz"
    np.savez(path, time=t, positions=pos, radii=np.array([0.3, 0.4]))
    env = gym.make("vo_gym/Replay-v1", replay=str(path), start=(0.0, 0.0), goal=(10.0, 0.0))
    obs, _ = env.reset(seed=0)
    table = obs["obstacles"].reshape(-1, 5)
    np.testing.assert_allclose(table[:2, :2], pos[0], atol=1e-6)
    np.testing.assert_allclose(table[:2, 2:4], [[0.0, 1.0], [-0.5, 0.0]], atol=1e-6)
    np.testing.assert_allclose(table[:2, 4], [0.3, 0.4], atol=1e-6)
    # a new set of obstacles for the next episode
    obs, _ = env.reset(
        options={
            "replay": {"time": t, "positions": pos[:, :1], "radii": [0.5]},
            "start": (0.0, 1.0),
        }
    )
    assert obs["obstacle_mask"].sum() == 1
    assert obs["robot"][1] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "replay,match",
    [
        ({"time": [0, 1], "positions": np.zeros((3, 1, 2)), "radii": [0.3]}, "T = len"),
        ({"time": [0, 1], "positions": np.zeros((2, 2, 2)), "radii": [0.3]}, "radii"),
        ({"time": [0, 1], "positions": np.zeros((2, 1, 2)), "radii": [-0.3]}, r"\(0, inf\)"),
        ({"time": [0, 1], "positions": np.zeros((2, 1, 2))}, "missing"),
        ({"time": [1, 0], "positions": np.zeros((2, 1, 2)), "radii": [0.3]}, "increasing"),
        (
            {
                "time": [0, 1],
                "positions": np.zeros((2, 1, 2)),
                "radii": [0.3],
                "velocities": np.zeros((2, 1)),
            },
            "velocities",
        ),
    ],
)
def test_replay_shape_errors_are_clear(replay: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("vo_gym/Replay-v1", replay=replay)


def test_replay_missing_file() -> None:
    with pytest.raises(FileNotFoundError, match=r"nowhere\.npz"):
        gym.make("vo_gym/Replay-v1", replay="/nowhere.npz")


def test_unknown_env_id_is_clear() -> None:
    with pytest.raises(gym.error.Error, match="SCurv"):
        gym.make("vo_gym/SCurv-v0")


# ---------------------------------------------------------------- rendering


def test_rgb_array_render_shows_robot_wheels_and_obstacles() -> None:
    env = gym.make("vo_gym/SCurve-v1", render_mode="rgb_array", render_size=200)
    env.reset(seed=0, options={"canonical": True})
    img = env.render()
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8
    colours = {tuple(c) for c in img.reshape(-1, 3)[::7]}
    assert (214, 39, 40) in colours  # obstacles
    assert (31, 119, 180) in colours  # robot
    # the wheels rotate with the steering: rendering after a sideways command differs
    for _ in range(5):
        env.step(np.array([0.0, 1.0], dtype=np.float32))
    assert not np.array_equal(img, env.render())
    env.close()


def test_render_fps_follows_dt_per_instance() -> None:
    slow = gym.make("vo_gym/SCurve-v1", dt=0.25, render_mode="rgb_array")
    fast = gym.make("vo_gym/SCurve-v1", render_mode="rgb_array")
    assert slow.metadata["render_fps"] == 1.0 / 0.25  # seen through the wrappers
    assert fast.metadata["render_fps"] == 1.0 / fast.unwrapped.dt
    assert type(slow.unwrapped).metadata["render_fps"] == 10  # the class is untouched
    with pytest.raises(ValueError, match="dt"):  # dt is set at make only
        slow.reset(seed=0, options={"dt": 0.5})
    slow.reset(seed=0)
    assert slow.unwrapped.metadata["render_fps"] == 4.0
    slow.render()
    assert slow.unwrapped._renderer.fps == 4.0
    slow.close()
    fast.close()


def test_info_contract_keys() -> None:
    env = gym.make("vo_gym/Crossing-v1")
    _, info = env.reset(seed=0)
    assert {"rewards", "is_success", "clearance", "time"} <= set(info)
    names = ("progress", "goal", "collision", "time", "smoothness")
    assert info["rewards"] == dict.fromkeys(names, 0.0)
    assert all(type(v) is float for v in info["rewards"].values())
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert set(info["rewards"]) == {"progress", "goal", "collision", "time", "smoothness"}
    json.dumps(info)  # plain Python types only


def test_rejected_action_loses_nothing() -> None:
    a, b = gym.make("vo_gym/SCurve-v1"), gym.make("vo_gym/SCurve-v1")
    a.reset(seed=4)
    b.reset(seed=4)
    act = np.array([0.7, -0.2], dtype=np.float32)
    for _ in range(5):
        a.step(act)
        b.step(act)
    with pytest.raises(ValueError, match="finite"):
        a.step(np.array([np.inf, 0.0], dtype=np.float32))
    for _ in range(5):
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
    assert_same(oa, ob)
    assert ra == rb


def test_human_render_mode_opens_a_window(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # a virtual display
    env = gym.make("vo_gym/SCurve-v1", render_mode="human", render_size=120)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([1.0, 0.0], dtype=np.float32))
    renderer = env.unwrapped._renderer
    assert renderer is not None and renderer.window is not None
    assert renderer.window.get_size() == (120, 120)
    env.close()
    assert env.unwrapped._renderer is None


def test_info_time_is_steps_times_dt_as_written() -> None:
    # issue 27: adding dt 96 times read 9.599999999999982
    for env_id, kwargs in (("vo_gym/SCurve-v1", {}), ("vo_gym/Crowd-v1", {"dt": 0.1})):
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        for k in range(1, 97):
            _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            assert info["time"] == float(f"{k * 0.1:.1f}") == env.unwrapped.world_state()["time"]
            if terminated or truncated:
                break
        assert info["time"] == 9.6 and repr(info["time"]) == "9.6"
        env.close()


def test_step_time_is_exact_in_decimal() -> None:
    from envs.episode import step_time

    assert step_time(0, 0.1) == 0.0 and step_time(3, 0.1) == 0.3 and step_time(96, 0.1) == 9.6
    assert all(step_time(k, 0.25) == k * 0.25 for k in range(200))  # exact in binary too
    assert step_time(7, 1 / 3) == float(7 * __import__("fractions").Fraction(repr(1 / 3)))
