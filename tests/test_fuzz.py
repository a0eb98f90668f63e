"""Property-based fuzz of the configs, reset options and actions of every id (issue #13).

For any drawn config, reset options and actions, either the env refuses them with a
``ValueError``/``TypeError`` naming a field, or it runs with finite observations and
rewards inside the spaces; the robot's centre never leaves the arena without a wall
contact and the robot never moves faster than its top speed. Bounded for CI: one
hundred examples of at most a few dozen steps each per id (``VO_GYM_FUZZ_EXAMPLES``
sets the number per id).
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import vo_gym
from envs.config import ROBOT_ALIASES

gym.register_envs(vo_gym)

IDS = sorted(vo_gym.ENV_IDS)
MAX_STEPS = 40
# ~25 s for all ids on a 2-core machine; VO_GYM_FUZZ_EXAMPLES=5000 for a long hunt
EXAMPLES_PER_ID = int(os.environ.get("VO_GYM_FUZZ_EXAMPLES", "100"))

# values no numeric field should accept
JUNK = st.sampled_from(
    ["x", "0.5", "", True, False, None, math.nan, math.inf, -math.inf, -1.0, 0.0, 1e308,
     10**400, [1.0, 2.0], {}]
)  # fmt: skip


def real(lo: float, hi: float) -> st.SearchStrategy:
    """Mostly in [lo, hi]; sometimes junk."""
    return st.one_of(st.floats(lo, hi), st.floats(lo, hi), st.floats(lo, hi), JUNK)


def span(lo: float, hi: float, integer: bool = False) -> st.SearchStrategy:
    """(min, max) pairs, mostly ordered and in range; sometimes not."""
    one = st.integers(int(lo), int(hi)) if integer else st.floats(lo, hi)
    ordered = st.tuples(one, one).map(lambda ab: (min(ab), max(ab)))
    return st.one_of(ordered, ordered, ordered, st.tuples(one, one), st.tuples(JUNK, one), JUNK)


def point(lim: float) -> st.SearchStrategy:
    p = st.tuples(st.floats(-lim, lim), st.floats(-lim, lim))
    return st.one_of(p, p, p, st.tuples(JUNK, st.floats(-lim, lim)), JUNK)


def recording() -> st.SearchStrategy:
    @st.composite
    def draw(draw: Any) -> dict:
        t = draw(st.integers(2, 5))
        h = draw(st.integers(0, 3))
        dt = draw(st.floats(0.05, 3.0))
        xy = st.floats(-20.0, 20.0)
        positions = draw(
            st.lists(st.lists(st.tuples(xy, xy), min_size=h, max_size=h), min_size=t, max_size=t)
        )
        radii = draw(st.lists(st.floats(0.05, 2.0), min_size=h, max_size=h))
        return {
            "time": [dt * i for i in range(t)],
            "positions": np.asarray(positions, float).reshape(t, h, 2),
            "radii": np.asarray(radii, float),
        }

    return st.one_of(recording_draw := draw(), recording_draw, JUNK)


COMMON: dict[str, st.SearchStrategy] = {
    "dt": real(0.02, 1.0),
    "robot_radius": real(0.03, 2.0),
    "max_speed": real(0.1, 5.0),
    "max_accel": real(0.1, 10.0),
    "max_steer_rate": real(0.5, 10.0),
    "front_offset": real(0.01, 1.0),
    "rear_offset": real(0.01, 1.0),
    "max_obstacles": st.one_of(st.integers(1, 12), JUNK),
    "sensor_range": st.one_of(real(0.5, 30.0), st.just(math.inf)),
    "position_noise": real(0.0, 0.3),
    "velocity_noise": real(0.0, 0.3),
    "goal_tolerance": real(0.05, 2.0),
    "action_mode": st.sampled_from(["velocity", "twist", "wheels", "steer", 3]),
    "max_yaw_rate": real(0.1, 5.0),
    "physics_substeps": st.one_of(st.none(), st.integers(1, 40), JUNK),
    "reward_weights": st.one_of(
        st.fixed_dictionaries({}, optional={"goal": real(-20, 20), "time": real(-1, 1)}),
        st.just({"nonsense": 1.0}),
    ),
}
SCENARIO: dict[str, dict[str, st.SearchStrategy]] = {
    "Crossing": {
        "distance_range": span(1.0, 30.0),
        "n_obstacles_range": span(0, 12, integer=True),
        "obstacle_speed_range": span(0.0, 5.0),
        "angle_range": span(0.0, math.pi),
        "radius_range": span(0.01, 2.0),
    },
    "SCurve": {
        "distance_range": span(1.0, 30.0),
        "n_obstacles_range": span(0, 12, integer=True),
        "obstacle_speed_range": span(0.0, 3.0),
        "amplitude_range": span(0.0, 3.0),
        "period_range": span(0.1, 20.0),
        "radius_range": span(0.01, 2.0),
    },
    "Irregular": {
        "n_obstacles_range": span(0, 12, integer=True),
        "accel_std": real(0.0, 3.0),
        "accel_tau": real(0.05, 5.0),
        "obstacle_max_speed": real(0.05, 5.0),
        "radius_range": span(0.01, 1.0),
    },
    "HighwayRamp": {
        "lane_width": real(0.3, 3.0),
        "lane_speeds": st.one_of(st.lists(st.floats(0.0, 4.0), min_size=0, max_size=4), JUNK),
        "vehicle_radius": real(0.05, 1.0),
        "gap_range": span(0.5, 10.0),
        "start": point(20.0),
        "exit": point(20.0),
    },
    "HighwayPaper": {
        "lane_width": real(0.3, 3.0),
        "vehicle_speeds": st.one_of(st.lists(st.floats(0.0, 4.0), min_size=0, max_size=3), JUNK),
        "vehicle_radius": real(0.05, 1.0),
        "start": point(20.0),
        "exit": point(20.0),
        "lag": real(-3.0, 3.0),
        "jitter": real(0.0, 1.0),
    },
    "Replay": {"replay": recording(), "start": point(15.0), "goal": point(15.0)},
    "SharpTurn": {
        "distance_range": span(1.0, 30.0),
        "wall_distance_range": span(0.5, 20.0),
        "wall_speed_range": span(0.0, 5.0),
        "overhang_range": span(0.0, 5.0),
        "radius_range": span(0.01, 2.0),
        "side_room_range": span(0.05, 5.0),
        "open_width": real(0.05, 10.0),
    },
    "Crowd": {
        "scene": st.sampled_from(["circle_crossing", "square_crossing", "ring", 1]),
        "n_people": st.one_of(st.integers(0, 12), JUNK),
        "person_radius": real(0.05, 1.0),
        "person_v_pref": real(0.1, 3.0),
        "circle_radius": real(1.0, 10.0),
        "square_width": real(2.0, 20.0),
        "discomfort_dist": real(0.0, 1.0),
        "people": st.sampled_from(["orca", "social_force", "boids"]),
        "robot_visible": st.one_of(st.booleans(), JUNK),
        "rules": st.sampled_from(["vo_gym", "crowdnav", "other"]),
        "robot_model": st.sampled_from(["gbm", "holonomic", "tank"]),
        "time_limit": real(1.0, 40.0),
    },
}
# reset options: per-episode fields, plus the refused ControlSpec / space fields
PER_EPISODE = ("goal_tolerance", "sensor_range", "position_noise", "physics_substeps",
               "reward_weights", "dt", "robot_radius", "max_obstacles")  # fmt: skip


def scenario_of(env_id: str) -> str:
    return env_id.split("/")[-1].rsplit("-", 1)[0]


@st.composite
def overrides(draw: Any, env_id: str, fields: tuple[str, ...] | None = None) -> dict[str, Any]:
    pool = {**COMMON, **SCENARIO[scenario_of(env_id)]}
    names = sorted(pool) if fields is None else [f for f in fields if f in pool]
    chosen = draw(st.lists(st.sampled_from(names), max_size=4, unique=True))
    return {name: draw(pool[name]) for name in chosen}


def actions(size: int) -> st.SearchStrategy:
    good = st.lists(st.floats(-1.5, 1.5, width=32), min_size=size, max_size=size)
    bad = st.one_of(
        st.lists(JUNK, min_size=size, max_size=size),
        st.lists(st.floats(-1, 1), min_size=size + 1, max_size=size + 1),
    )
    return st.one_of(good, good, good, good, good, good, good, good, good, bad)


def names_a_field(err: Exception, env: Any, given: dict[str, Any]) -> bool:
    """The message names a field the user gave (a flat robot alias, or its GBMSpec field),
    not just any field of the env (issue 27: a denormal max_speed was refused with an
    error about ``start``, which the user never set)."""
    text = str(err)
    known = set(given) | {ROBOT_ALIASES[k] for k in given if k in ROBOT_ALIASES}
    known |= {"replay", "canonical", "action"}
    return any(name in text for name in known)


def check_episode(env: gym.Env, draw: Any) -> None:
    """Step drawn actions; check spaces, finiteness, containment and top speed."""
    base = env.unwrapped
    cfg = base.config
    top = cfg.robot.max_speed
    (x0, y0), (x1, y1) = base.world_state()["bounds"]
    size = env.action_space.shape[0]
    safe = base.physics_substeps >= base.safe_physics_substeps
    for _ in range(draw(st.integers(1, MAX_STEPS))):
        action = draw(actions(size))
        try:
            obs, reward, terminated, truncated, _ = env.step(action)
        except ValueError as err:
            assert "action" in str(err)
            continue
        assert env.observation_space.contains(obs), {k: v for k, v in obs.items()}
        assert all(np.all(np.isfinite(v)) for v in obs.values())
        assert math.isfinite(reward)
        state = base.world_state()
        assert math.hypot(*state["robot_velocity"].tolist()) <= top * (1 + 1e-9)
        x, y = state["robot_position"].tolist()
        if safe and not (x0 <= x <= x1 and y0 <= y <= y1):
            assert terminated and "wall" in base.last_contacts, (x, y, base.last_contacts)
        if terminated or truncated:
            break


def fuzz(env_id: str, data: Any) -> None:
    config = data.draw(overrides(env_id), label="make")
    try:
        env = gym.make(env_id, disable_env_checker=True, **config)
    except FileNotFoundError as err:  # a replay path that does not exist, named
        assert isinstance(config.get("replay"), str) and repr(config["replay"]) in str(err)
        event("refused at make")
        return
    except (ValueError, TypeError) as err:
        assert names_a_field(err, None, config), err
        event("refused at make")
        return
    cfg = env.unwrapped.config
    seed = data.draw(st.integers(0, 2**16), label="seed")
    try:
        env.reset(seed=seed)
    except (ValueError, TypeError) as err:  # per-episode data (a replay's start) only
        assert names_a_field(err, cfg, config), err
        event("refused at reset")
        return
    event("ran")
    check_episode(env, data.draw)
    options = data.draw(overrides(env_id, PER_EPISODE), label="reset options")
    if scenario_of(env_id) in ("SCurve", "HighwayRamp", "HighwayPaper"):
        flag = data.draw(st.sampled_from([None, True, False, "no", 1]), label="canonical")
        if flag is not None:
            options["canonical"] = flag
    try:
        env.reset(seed=seed, options=options)
    except (ValueError, TypeError) as err:
        assert names_a_field(err, cfg, options), err
        # a refused reset changes nothing: the seed that worked still works (another seed
        # may draw a scene this config cannot place, e.g. a crowd on a tight circle)
        env.reset(seed=seed)
        assert env.unwrapped.config == cfg
        return
    check_episode(env, data.draw)
    env.reset(seed=seed)
    assert env.unwrapped.config == cfg  # options were for one episode


@pytest.mark.parametrize("env_id", IDS)
@settings(
    max_examples=EXAMPLES_PER_ID,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_fuzz_configs_options_and_actions(env_id: str, data: Any) -> None:
    fuzz(env_id, data)


# ------------------------------------------------------------------ edges (issue 27)

TINY = st.floats(0.0, 1e-6, exclude_min=True, exclude_max=True)  # denormals included


@pytest.mark.parametrize("env_id", IDS)
@settings(max_examples=15, deadline=None)
@given(key=st.sampled_from(["max_speed", "max_accel", "max_steer_rate"]), value=TINY)
def test_a_tiny_or_denormal_robot_limit_is_refused_naming_it(env_id, key, value) -> None:
    with pytest.raises(ValueError) as err:
        gym.make(env_id, disable_env_checker=True, **{key: value})
    assert str(err.value).startswith(f"{key} (GBMSpec.{ROBOT_ALIASES[key]}) must be in ")
    assert "[1e-06, inf)" in str(err.value)


@settings(max_examples=20, deadline=None)
@given(key=st.sampled_from(["max_speed", "max_accel"]), value=st.floats(1e-6, 0.05))
def test_a_slow_robot_on_the_paper_highway_runs_or_is_refused_naming_it(key, value) -> None:
    try:
        env = gym.make("vo_gym/HighwayPaper-v0", disable_env_checker=True, **{key: value})
    except ValueError as err:
        assert str(err).startswith("max_speed = ") and "raise max_speed or max_accel" in str(err)
        return
    env.reset(seed=0)  # the vehicles start inside the arena
    env.close()


@pytest.mark.parametrize("env_id", ["vo_gym/HighwayRamp-v1", "vo_gym/HighwayPaper-v0"])
@settings(max_examples=20, deadline=None)
@given(width=st.floats(0.0, 0.8, exclude_min=True, exclude_max=True))
def test_a_lane_too_narrow_for_its_vehicles_names_lane_width(env_id, width) -> None:
    with pytest.raises(ValueError) as err:
        gym.make(env_id, disable_env_checker=True, lane_width=width)
    assert str(err.value).startswith(f"lane_width = {width:g} m and vehicle_radius = 0.4 m")
    assert "2 × vehicle_radius = 0.8 m" in str(err.value)


WEIGHT_NAMES = ("progress", "goal", "collision", "time", "smoothness")
HUGE = st.floats(1e6, 1.8e308, exclude_min=True) | st.floats(-1.8e308, -1e6, exclude_max=True)


@settings(max_examples=30, deadline=None)
@given(name=st.sampled_from(WEIGHT_NAMES), value=HUGE)
def test_a_huge_finite_reward_weight_is_refused_naming_it(name, value) -> None:
    with pytest.raises(ValueError, match=rf"reward_weights\.{name} must be in \[-1e\+06, 1e\+06\]"):
        gym.make("vo_gym/SCurve-v1", disable_env_checker=True, reward_weights={name: value})


@pytest.mark.parametrize("env_id", ["vo_gym/SCurve-v1", "vo_gym/Crowd-v1"])
@settings(max_examples=10, deadline=None)
@given(
    weights=st.fixed_dictionaries({n: st.sampled_from([-1e6, 1e6]) for n in WEIGHT_NAMES}),
    data=st.data(),
)
def test_the_largest_reward_weights_keep_every_reward_finite(env_id, weights, data) -> None:
    env = gym.make(env_id, disable_env_checker=True, reward_weights=weights)
    env.reset(seed=data.draw(st.integers(0, 1000)))
    for _ in range(20):
        size = env.action_space.shape[0]
        action = np.asarray(data.draw(st.lists(st.floats(-1.5, 1.5), min_size=size, max_size=size)))
        _, reward, terminated, truncated, _ = env.step(action)
        assert math.isfinite(reward)
        if terminated or truncated:
            break
    env.close()
