"""The native vector env: the same episodes as gymnasium.make, bit for bit, and its API."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from _same import assert_same
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vo_gym
from envs.scenarios.crossing import CrossingEnv
from envs.scenarios.crowd import CrowdEnv
from envs.vector import VECTOR_IDS, CrowdBatchEnv, VoGymVectorEnv, make_vector_env
from vo_gym.encoding import ObservationEncoder

MODES = {"next-step": "NextStep", "same-step": "SameStep"}
NAMES = ("obs", "reward", "term", "trunc", "info")


def chase(obs: dict[str, np.ndarray], rng: np.random.Generator, n_act: int) -> np.ndarray:
    """Actions that drive each robot at its nearest seen obstacle (contacts), else at
    random (walls, goals), as float32 rows."""
    n = obs["robot"].shape[0]
    k = obs["obstacle_mask"].shape[1]
    table = obs["obstacles"].reshape(n, k, 5)
    rel = table[:, :, :2] - obs["robot"][:, None, :2]
    d = np.where(obs["obstacle_mask"] > 0, np.hypot(rel[:, :, 0], rel[:, :, 1]), np.inf)
    j = d.argmin(axis=1)
    aim = rel[np.arange(n), j]
    norm = np.maximum(np.hypot(aim[:, 0], aim[:, 1]), 1e-6)[:, None]
    toward = np.where(np.isfinite(d.min(axis=1))[:, None], aim / norm, 0.0)
    a = rng.uniform(-1.3, 1.3, (n, n_act))
    use = rng.random(n) < 0.7
    a[use, :2] = 1.2 * toward[use]
    return a.astype(np.float32)


def goal_or_chase(obs: dict[str, np.ndarray], rng: np.random.Generator, n_act: int) -> np.ndarray:
    """Copies 0, 3, ... drive straight at their goal (so that some reach it), copies 1,
    4, ... take :func:`chase`'s actions, and copies 2, 5, ... stand still (so that some
    time out)."""
    a = chase(obs, rng, n_act)
    aim = obs["goal"] - obs["robot"][:, :2]
    norm = np.maximum(np.hypot(aim[:, 0], aim[:, 1]), 1e-6)[:, None]
    a[0::3, :2] = (aim / norm)[0::3]
    a[2::3] = 0.0
    return a.astype(np.float32)


def run_both(
    env_id: str,
    n: int,
    mode: str,
    seed: int,
    steps: int,
    limit: int,
    action_seed: int,
    policy: Any = chase,
    options: dict[str, Any] | None = None,
    **overrides: Any,
) -> dict[str, int]:
    """Step the native env and a SyncVectorEnv of gymnasium.make envs side by side
    (``policy(obs, rng, n_act)`` choosing the actions, ``options`` those of the first
    reset), asserting every output equal; return the outcomes seen."""
    native = make_vector_env(env_id, n, limit, autoreset_mode=mode, **overrides)
    reference = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, max_episode_steps=limit, **overrides)] * n,
        autoreset_mode=MODES[mode],
    )
    outcomes: dict[str, int] = {}
    try:
        first = native.reset(seed=seed, options=options)
        assert_same(first, reference.reset(seed=seed, options=options))
        obs = first[0]
        rng = np.random.default_rng(action_seed)
        for t in range(steps):
            actions = policy(obs, rng, native.single_action_space.shape[0])
            got = native.step(actions)
            want = reference.step(actions)
            for name, x, y in zip(NAMES, got, want, strict=True):
                assert_same(x, y, f"step {t} {name}")
            obs = got[0]
            info = got[4].get("final_info", got[4])
            for outcome in info.get("outcome", np.array([])).tolist():
                if outcome is not None:
                    outcomes[outcome] = outcomes.get(outcome, 0) + 1
            timeouts = int(np.sum(got[3] & ~got[2]))
            outcomes["timeout"] = outcomes.get("timeout", 0) + timeouts
    finally:
        native.close()
        reference.close()
    return outcomes


CROWD = "vo_gym/Crowd-v1"

CROWD_SETTINGS = st.fixed_dictionaries(
    {
        "robot_model": st.sampled_from(["gbm", "holonomic"]),
        "rules": st.sampled_from(["vo_gym", "crowdnav"]),
        "people": st.sampled_from(["orca", "social_force"]),
        "robot_visible": st.booleans(),
        "scene": st.sampled_from(["circle_crossing", "square_crossing"]),
        "time_limit": st.sampled_from([3.0, 25.0]),  # 3 s: timeouts within the run
    }
)
"""Crowd-v1's own settings, drawn for its examples (both robot models, both rules)."""


def crowd_overrides(variant: dict[str, Any], crowd: dict[str, Any]) -> dict[str, Any]:
    """The overrides of a Crowd-v1 example: the variant's and the crowd's settings (a
    holonomic robot takes velocity actions only; 3 obstacle slots hold 3 people)."""
    overrides = {**variant, **crowd}
    if crowd["robot_model"] == "holonomic":
        overrides.pop("action_mode", None)
    if overrides.get("max_obstacles") == 3:
        overrides["n_people"] = 3
    return overrides


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    env_id=st.sampled_from(sorted(VECTOR_IDS)),
    n=st.integers(1, 4),
    mode=st.sampled_from(sorted(MODES)),
    seed=st.integers(0, 2**31 - 1),
    action_seed=st.integers(0, 2**31 - 1),
    limit=st.integers(5, 40),
    variant=st.sampled_from(["plain", "noisy", "short-range", "twist", "wheels", "substeps"]),
    crowd=CROWD_SETTINGS,
)
def test_same_episodes_as_gymnasium_make(
    env_id: str,
    n: int,
    mode: str,
    seed: int,
    action_seed: int,
    limit: int,
    variant: str,
    crowd: dict[str, Any],
) -> None:
    overrides: dict[str, Any] = {
        "plain": {},
        "noisy": {"position_noise": 0.05, "velocity_noise": 0.05},
        "short-range": {"sensor_range": 4.0, "max_obstacles": 3},
        "twist": {"action_mode": "twist"},
        "wheels": {"action_mode": "wheels"},
        "substeps": {"physics_substeps": 3},
    }[variant]
    if env_id == CROWD:
        overrides = crowd_overrides(overrides, crowd)
    run_both(env_id, n, mode, seed, 50, limit, action_seed, **overrides)


@pytest.mark.parametrize("env_id", ["vo_gym/Crossing-v1", "vo_gym/SCurve-v1"])
def test_same_episodes_through_collisions_successes_and_timeouts(env_id: str) -> None:
    # the chasing robots hit obstacles and walls; the long limit lets some reach goals
    outcomes = run_both(env_id, 6, "next-step", 11, 300, 60, 3)
    assert outcomes.get("collision", 0) >= 5, outcomes
    assert outcomes.get("timeout", 0) >= 1, outcomes


@pytest.mark.parametrize("rules", ["vo_gym", "crowdnav"])
@pytest.mark.parametrize("robot_model", ["gbm", "holonomic"])
def test_crowd_episodes_through_collisions_successes_and_timeouts(
    robot_model: str, rules: str
) -> None:
    # robots heading home, chasing people or standing still among people who see
    # them: contacts with people (pymunk's or CrowdNav's segment test), goals reached,
    # and the crowd's own 9 s time limit
    kwargs = {"robot_model": robot_model, "rules": rules, "time_limit": 9.0, "robot_visible": True}
    outcomes = run_both(CROWD, 6, "same-step", 2, 250, 100, 5, goal_or_chase, **kwargs)
    assert outcomes.get("collision", 0) >= 3, outcomes
    assert outcomes.get("success", 0) >= 1, outcomes
    assert outcomes.get("timeout", 0) >= 1, outcomes


@pytest.mark.parametrize("mode", sorted(MODES))
def test_crowd_test_cases_and_per_episode_rules_are_the_same(mode: str) -> None:
    # CrowdNav's test case 3 for every copy, and the rules and robot model as reset
    # options for that first episode only (the autoresets return to the make config)
    options = {"case": 3, "rules": "crowdnav", "robot_model": "holonomic"}
    run_both(CROWD, 3, mode, 0, 60, 30, 7, goal_or_chase, options, robot_visible=True)


def test_crowd_vector_env_reports_min_gap_and_danger() -> None:
    # still robots that the people do not see, passed by within 0.5 m
    envs = make_vector_env(CROWD, 4, discomfort_dist=0.5)
    _, info = envs.reset(seed=1)
    assert info["_min_gap"].all() and not info["danger"].any()
    dangers = 0
    for _ in range(60):
        *_, info = envs.step(np.zeros((4, 2), np.float32))
        assert info["_danger"].all() and info["min_gap"].dtype == np.float64
        dangers += int(info["danger"].sum())
    assert dangers >= 1
    envs.close()


def test_goal_reaching_episodes_are_the_same() -> None:
    # goals reached: no obstacles (the worlds without obstacle bodies too), driving
    # straight at the goal
    native = make_vector_env("vo_gym/Crossing-v1", 3, 200, n_obstacles_range=(0, 0))
    reference = gym.vector.SyncVectorEnv(
        [lambda: gym.make("vo_gym/Crossing-v1", n_obstacles_range=(0, 0))] * 3
    )
    obs, _ = native.reset(seed=4)
    reference.reset(seed=4)
    successes = 0
    for t in range(200):
        aim = obs["goal"] - obs["robot"][:, :2]
        actions = (aim / np.linalg.norm(aim, axis=1, keepdims=True)).astype(np.float32)
        got, want = native.step(actions), reference.step(actions)
        for name, x, y in zip(NAMES, got, want, strict=True):
            assert_same(x, y, f"step {t} {name}")
        obs = got[0]
        successes += int(np.sum(got[4].get("outcome", np.array([])) == "success"))
    assert successes >= 3


def assert_bits(a: Any, b: Any, path: str = "") -> None:
    """:func:`assert_same`, and every float array equal bit for bit (-0.0 is not 0.0)."""
    assert_same(a, b, path)
    if isinstance(a, dict):
        for key in a:
            assert_bits(a[key], b[key], f"{path}/{key}")
        return
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == object:
        for x, y in zip(a.tolist(), b.tolist(), strict=True):
            if isinstance(x, (dict, np.ndarray)):
                assert_bits(x, y, f"{path}[]")
        return
    if a.dtype.kind == "f":
        assert a.tobytes() == b.tobytes(), (path, a, b)


def still_or_chase(obs: dict[str, np.ndarray], rng: np.random.Generator, n_act: int) -> np.ndarray:
    """:func:`chase`'s actions, but whole steps of zeros (every robot still), rows of
    0.0 or -0.0 (some robots still), zero entries and tiny ones."""
    n = obs["robot"].shape[0]
    if rng.random() < 0.3:
        return np.zeros((n, n_act), dtype=np.float32)
    a = chase(obs, rng, n_act)
    a[rng.random(n) < 0.3] = 0.0
    a[rng.random(n) < 0.2] = -0.0
    a[rng.random((n, n_act)) < 0.1] = 0.0
    return np.where(rng.random((n, n_act)) < 0.05, np.float32(1e-7), a)


@pytest.mark.parametrize(
    "variant",
    [{}, {"action_mode": "twist"}, {"action_mode": "wheels"}, {"physics_substeps": 3}],
)
@pytest.mark.parametrize("env_id", ["vo_gym/Crossing-v1", "vo_gym/SCurve-v1"])
def test_the_same_bits_with_robots_still_and_zero_commands(
    env_id: str, variant: dict[str, Any]
) -> None:
    # the batch skips work for zero commands, wheels at rest and unchanged angles: the
    # outputs stay the single env's to the bit, signed zeros included
    n, limit = 5, 40
    native = make_vector_env(env_id, n, limit, **variant)
    reference = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_id, max_episode_steps=limit, **variant)] * n
    )
    obs, info = native.reset(seed=21)
    assert_bits((obs, info), reference.reset(seed=21))
    rng = np.random.default_rng(8)
    for t in range(150):
        actions = still_or_chase(obs, rng, native.single_action_space.shape[0])
        got, want = native.step(actions), reference.step(actions)
        for name, x, y in zip(NAMES, got, want, strict=True):
            assert_bits(x, y, f"step {t} {name}")
        obs = got[0]
    native.close()
    reference.close()


@pytest.mark.parametrize("env_id", sorted(VECTOR_IDS))
def test_plain_make_vec_returns_the_native_env(env_id: str) -> None:
    envs = gym.make_vec(
        env_id,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        autoreset_mode="same-step",
        max_speed=1.0,
    )
    try:
        assert isinstance(envs, VoGymVectorEnv) and envs.spec.id == env_id
        assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
        assert envs.max_episode_steps == vo_gym.ENV_IDS[env_id][1]
        assert envs.envs[0].config.robot.max_wheel_speed == 1.0
        obs, info = envs.reset(seed=0)
        assert obs["robot"].shape == (3, 10) and info["_clearance"].all()
    finally:
        envs.close()
    # the default mode is the vector entry point, as for CartPole; "sync" stays sync
    default = gym.make_vec(env_id, num_envs=2, max_episode_steps=7)
    sync = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync")
    try:
        assert isinstance(default, VoGymVectorEnv) and default.max_episode_steps == 7
        assert isinstance(sync, gym.vector.SyncVectorEnv)
    finally:
        default.close()
        sync.close()


def test_make_vec_and_make_vector_env_are_the_same_episodes() -> None:
    a = gym.make_vec("vo_gym/Irregular-v1", 2, vectorization_mode="vector_entry_point")
    b = make_vector_env("vo_gym/Irregular-v1", 2)
    for x, y in zip(a.reset(seed=8), b.reset(seed=8), strict=True):
        assert_same(x, y)
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        for x, y in zip(a.step(actions), b.step(actions), strict=True):
            assert_same(x, y)


NO_VECTOR_ENV = (
    "vo_gym/Replay-v1",
    "vo_gym/HighwayPaper-v0",
    "vo_gym/SharpTurn-v0",
)


@pytest.mark.parametrize("env_id", NO_VECTOR_ENV)
def test_ids_without_a_vector_env_say_so(env_id: str) -> None:
    with pytest.raises(gym.error.Error, match=f"{env_id} because it doesn't have a vector entry"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(
        ValueError, match=f"'{env_id}' has no native vector env; the ids with one"
    ) as err:
        make_vector_env(env_id, 2)
    assert all(repr(native) in str(err.value) for native in vo_gym.VECTOR_IDS)
    # without a mode, make_vec falls back to SyncVectorEnv for them
    envs = gym.make_vec(env_id, num_envs=2)
    assert isinstance(envs, gym.vector.SyncVectorEnv)
    envs.close()


def test_vector_ids_agree() -> None:
    assert sorted(VECTOR_IDS) == sorted(vo_gym.VECTOR_IDS)
    assert all(vo_gym.ENV_IDS[i][0] == VECTOR_IDS[i] for i in VECTOR_IDS)
    for env_id in vo_gym.ENV_IDS:
        assert gym.spec(env_id).vector_entry_point == vo_gym.VECTOR_ENTRY_POINTS.get(env_id)
        assert gym.spec(env_id).additional_wrappers == ()


def test_a_scenario_with_its_own_step_is_refused() -> None:
    with pytest.raises(ValueError, match="CrowdEnv changes VoGymEnv's step"):
        VoGymVectorEnv(CrowdEnv, 2)
    with pytest.raises(ValueError, match=r"env_class must be CrowdEnv .* got CrossingEnv"):
        CrowdBatchEnv(CrossingEnv, 2)

    class OwnGap(CrowdEnv):
        def _people_gap(self) -> float:
            return 0.0

    with pytest.raises(ValueError, match=r"OwnGap changes CrowdEnv's step \(_people_gap\)"):
        CrowdBatchEnv(OwnGap, 2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"robot_model": "wheeled"}, "robot_model"),
        ({"people": "boids"}, "people"),
        ({"robot_model": "holonomic", "action_mode": "twist"}, "action_mode must be 'velocity'"),
        ({"n_people": 30}, r"n_people \(30\) must not exceed max_obstacles"),
    ],
)
def test_crowd_vector_env_refuses_what_the_single_env_refuses(
    kwargs: dict[str, Any], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make(CROWD, **kwargs)
    with pytest.raises(ValueError, match=match):
        gym.make_vec(CROWD, 2, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, r"num_envs must be in \[1, 100000\], got 0"),
        ({"num_envs": True}, "num_envs must be an int"),
        ({"num_envs": 2, "autoreset_mode": "sometimes"}, "autoreset_mode must be one of"),
        ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps must be None or an int"),
        ({"num_envs": 2, "render_mode": "rgb_array"}, "render_mode must be None"),
        ({"num_envs": 2, "dt": -1.0}, "dt"),
    ],
)
def test_bad_arguments_name_the_field(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        VoGymVectorEnv(CrossingEnv, **kwargs)


def test_bad_actions_are_refused_naming_the_copy() -> None:
    envs = make_vector_env("vo_gym/Crossing-v1", 3)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 2\)"):
        envs.step(np.zeros((2, 2)))
    bad = np.zeros((3, 2))
    bad[1, 0] = math.nan
    with pytest.raises(ValueError, match=r"actions\[1\] must be finite"):
        envs.step(bad)
    with pytest.raises(ValueError, match="real numbers"):
        envs.step(np.full((3, 2), "a"))
    with pytest.raises(RuntimeError, match="reset"):
        make_vector_env("vo_gym/Crossing-v1", 2).step(np.zeros((2, 2)))


def test_disabled_autoreset_and_reset_mask() -> None:
    kwargs = {"max_episode_steps": 3, "autoreset_mode": "disabled"}
    envs = make_vector_env("vo_gym/SCurve-v1", 2, **kwargs)
    single = gym.make("vo_gym/SCurve-v1", max_episode_steps=3)
    obs, _ = envs.reset(seed=[5, 9])
    zero = np.zeros((2, 2), np.float32)
    for _ in range(3):
        obs, _, term, trunc, info = envs.step(zero)
    assert trunc.all() and not term.any() and "outcome" not in info  # as gymnasium.make
    with pytest.raises(RuntimeError, match="reset it with reset"):
        envs.step(zero)
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.zeros(2, dtype=bool)})
    obs, info = envs.reset(seed=[None, 9], options={"reset_mask": np.array([False, True])})
    want, want_info = single.reset(seed=9)
    assert_same({k: v[1] for k, v in obs.items()}, want)
    assert info["_clearance"].tolist() == [False, True]
    assert info["clearance"][1] == want_info["clearance"]


def test_encode_batch_is_encode_row_by_row() -> None:
    envs = make_vector_env("vo_gym/Crossing-v1", 5, 30, autoreset_mode="same-step")
    rng = np.random.default_rng(1)
    obs, _ = envs.reset(seed=2)
    for order in ("distance", "slot"):
        encoder = ObservationEncoder.for_env(envs.envs[0], order=order)
        for _ in range(40):
            batch = encoder.encode_batch(obs)
            rows = np.stack([encoder.encode({k: v[i] for k, v in obs.items()}) for i in range(5)])
            assert batch.dtype == np.float32 and np.array_equal(batch, rows)
            obs = envs.step(chase(obs, rng, 2))[0]


def test_reset_options_apply_to_that_episode_only() -> None:
    # a per-episode override (goal tolerance, reward weights) and a scenario option
    options = {"goal_tolerance": 2.5, "reward_weights": {"time": -1.0}, "canonical": True}
    native = make_vector_env("vo_gym/SCurve-v1", 2, 30)
    reference = gym.vector.SyncVectorEnv(
        [lambda: gym.make("vo_gym/SCurve-v1", max_episode_steps=30)] * 2
    )
    assert_same(native.reset(seed=3, options=options), reference.reset(seed=3, options=options))
    rng = np.random.default_rng(2)
    for t in range(80):  # past the first autoreset, which returns to the make config
        actions = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        got, want = native.step(actions), reference.step(actions)
        for name, x, y in zip(NAMES, got, want, strict=True):
            assert_same(x, y, f"step {t} {name}")


# ---------------------------------------------------------------- planners on a batch


def _without_timing(record: Any) -> dict[str, Any]:
    import dataclasses

    from vo_gym.evaluation.records import TIMING_FIELDS

    return {k: v for k, v in dataclasses.asdict(record).items() if k not in TIMING_FIELDS}


def _same_record(a: Any, b: Any) -> bool:
    da, db = _without_timing(a), _without_timing(b)
    return da.keys() == db.keys() and all(
        x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
        for x, y in zip(da.values(), db.values(), strict=True)
    )


@pytest.mark.parametrize("name", ["vo", "straight"])
def test_planners_on_a_batch_give_the_serial_records(name: str) -> None:
    import planners
    from vo_gym.evaluation.rollout import run_batch, run_episode

    # 3 copies for 5 seeds: copies take the next seed when theirs ends, two idle at the end
    venv = make_vector_env("vo_gym/Crossing-v1", 3, autoreset_mode="disabled")
    policies = [planners.make(name, venv.copy_view(j)) for j in range(3)]
    seeds = [4, 0, 7, 1, 2]
    got = run_batch(venv, policies, seeds, max_steps=90, record=True)
    env = gym.make("vo_gym/Crossing-v1")
    policy = planners.make(name, env)
    want = [run_episode(env, policy, s, max_steps=90, record=True) for s in seeds]
    assert [r.seed for r, _ in got] == seeds
    outcomes = set()
    for (rec, trace), (rec_1, trace_1) in zip(got, want, strict=True):
        assert _same_record(rec, rec_1), (_without_timing(rec), _without_timing(rec_1))
        assert np.array_equal(trace.robot_position, trace_1.robot_position)
        assert np.array_equal(trace.obstacle_velocities, trace_1.obstacle_velocities)
        assert np.array_equal(trace.actions, trace_1.actions)
        assert np.array_equal(trace.rewards, trace_1.rewards)
        assert trace.steer.tolist() == trace_1.steer.tolist()
        outcomes.add(rec.outcome)
    assert len(outcomes) >= 1


@pytest.mark.parametrize("env_id", ["vo_gym/SCurve-v1", CROWD])
def test_evaluate_on_the_native_vector_env_gives_the_serial_records(env_id: str) -> None:
    from vo_gym.evaluation.runner import evaluate

    kwargs = {"episodes": 4, "seed": 3, "progress": False, "max_steps": 60}
    batch = evaluate("vo", env_id, vector_envs=3, **kwargs)
    serial = evaluate("vo", env_id, **kwargs)
    assert [r.seed for r in batch.records] == [3, 4, 5, 6]
    assert all(_same_record(a, b) for a, b in zip(batch.records, serial.records, strict=True))
    with pytest.raises(ValueError, match="vector_envs needs an env id"):
        evaluate("vo", env_id, vector_envs=2, n_jobs=2, **kwargs)


@pytest.mark.parametrize("env_id", NO_VECTOR_ENV)
def test_evaluate_names_the_ids_with_a_vector_env(env_id: str, tmp_path: Path) -> None:
    # gymnasium's refusal names the id only; evaluate names the ids that have a native env,
    # before it writes anything
    from vo_gym.evaluation.runner import evaluate

    out = tmp_path / "run"
    with pytest.raises(ValueError, match=f"'{env_id}' has no native vector env") as err:
        evaluate("vo", env_id, episodes=2, vector_envs=2, progress=False, out_dir=out)
    assert all(repr(native) in str(err.value) for native in vo_gym.VECTOR_IDS)
    assert not out.exists()


def test_run_batch_needs_disabled_autoreset_and_a_policy_per_copy() -> None:
    from planners.baselines.straight import StraightPlanner
    from vo_gym.evaluation.rollout import run_batch

    venv = make_vector_env("vo_gym/SCurve-v1", 2)
    policies = [StraightPlanner(venv.envs[0].control_spec) for _ in range(2)]
    with pytest.raises(ValueError, match="autoreset_mode='disabled'"):
        run_batch(venv, policies, [0])
    venv = make_vector_env("vo_gym/SCurve-v1", 2, autoreset_mode="disabled")
    with pytest.raises(ValueError, match="policies must hold num_envs = 2 policies, got 1"):
        run_batch(venv, policies[:1], [0])
