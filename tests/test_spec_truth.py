"""The ControlSpec tells the truth: for every registered id and robot model, the velocities
the spec declares reachable in one step (:func:`vo_gym.reachable.one_step_reach`) are
reached by commanding them, in the env; for the GBM, velocities outside that set are not.

An independent brute force backs the GBM's set: the wheel controller run over a dense grid
of commands from the same state reaches no velocity outside it, and its sampled boundary
is met by some command of the grid.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import vo_gym
from vo_gym.interface import parse_observation, velocity_to_action
from vo_gym.reachable import (
    HolonomicReach,
    TranslationReach,
    one_step_reach,
    realise,
    translation_reach,
)

REACHED_TOL = 1e-5  # [m/s] float32 observations round the reached velocity by ~1e-7
OUTSIDE_GAP = 1e-3  # [m/s] a commanded velocity this far outside the set

CASES: list[tuple[str, dict]] = [(env_id, {}) for env_id in vo_gym.ENV_IDS]
CASES += [
    ("vo_gym/Crowd-v1", {"robot_model": "holonomic"}),
    ("vo_gym/Crowd-v1", {"robot_model": "holonomic", "rules": "crowdnav"}),
    ("vo_gym/Crowd-v1", {"robot_model": "gbm", "rules": "crowdnav"}),
]
_ENVS: dict[str, gym.Env] = {}


def _env(env_id: str, overrides: dict) -> gym.Env:
    key = f"{env_id} {sorted(overrides.items())}"
    if key not in _ENVS:
        _ENVS[key] = gym.make(env_id, **overrides)
    return _ENVS[key]


def test_every_registered_id_is_covered() -> None:
    assert {env_id for env_id, _ in CASES} == set(vo_gym.ENV_IDS)
    models = {o.get("robot_model", "gbm") for e, o in CASES if e == "vo_gym/Crowd-v1"}
    assert models == {"gbm", "holonomic"}


def _warm_up(env: gym.Env, seed: int, actions: list[tuple[float, float]]) -> dict | None:
    """Reset with ``seed`` and apply ``actions``; None if the episode ended on the way."""
    obs, _ = env.reset(seed=seed)
    for a in actions:
        obs, _, terminated, truncated, _ = env.step(np.array(a, dtype=np.float32))
        if terminated or truncated:
            return None
    return obs


def _inside(reach: TranslationReach | HolonomicReach, u: float, w: float) -> np.ndarray:
    """A point of the set from two uniform numbers u, w in [0, 1]."""
    if isinstance(reach, HolonomicReach):
        r, phi = reach.max_speed * math.sqrt(u), 2.0 * math.pi * w
        return np.array((r * math.cos(phi), r * math.sin(phi)))
    s = reach.speed_lo + u * (reach.speed_hi - reach.speed_lo)
    phi = reach.direction + (2.0 * w - 1.0) * reach.half_angle
    return np.array((s * math.cos(phi), s * math.sin(phi)))


def _command(env: gym.Env, velocity: np.ndarray) -> np.ndarray | None:
    """Step with ``velocity`` [m/s] commanded; the reached velocity, or None on a contact."""
    spec = env.unwrapped.control_spec
    action = velocity_to_action(velocity, spec)
    obs, _, terminated, _, info = env.step(action)
    if terminated and info.get("outcome") == "collision":
        return None
    return parse_observation(obs).velocity


warm_ups = st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), max_size=6)
unit = st.floats(0.0, 1.0)


@pytest.mark.parametrize(("env_id", "overrides"), CASES, ids=[f"{e}{o}" for e, o in CASES])
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(seed=st.integers(0, 2**16), actions=warm_ups, u=unit, w=unit)
def test_every_velocity_the_spec_declares_reachable_is_reached(
    env_id: str, overrides: dict, seed: int, actions: list, u: float, w: float
) -> None:
    env = _env(env_id, overrides)
    obs = _warm_up(env, seed, actions)
    assume(obs is not None)
    spec = env.unwrapped.control_spec
    reach = one_step_reach(parse_observation(obs), spec)
    expected = "holonomic" if overrides.get("robot_model") == "holonomic" else "gbm"
    assert spec.kinematics == expected
    assert isinstance(reach, HolonomicReach if expected == "holonomic" else TranslationReach)
    target = _inside(reach, u, w)
    # the velocity the action encodes (float32), which is what the env is told
    told = np.array(velocity_to_action(target, spec), dtype=np.float64) * spec.max_speed
    reached = _command(env, target)
    assume(reached is not None)
    assert np.abs(reached - told).max() <= REACHED_TOL, (target, reached)


@pytest.mark.parametrize(
    ("env_id", "overrides"),
    [c for c in CASES if c[1].get("robot_model") != "holonomic"],
    ids=[f"{e}{o}" for e, o in CASES if o.get("robot_model") != "holonomic"],
)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(
    seed=st.integers(0, 2**16),
    actions=warm_ups,
    u=unit,
    w=unit,
    beyond=st.sampled_from(["faster", "slower", "wider"]),
    gap=st.floats(OUTSIDE_GAP, 0.5),
)
def test_gbm_velocities_outside_the_spec_set_are_not_reached(
    env_id: str,
    overrides: dict,
    seed: int,
    actions: list,
    u: float,
    w: float,
    beyond: str,
    gap: float,
) -> None:
    env = _env(env_id, overrides)
    obs = _warm_up(env, seed, actions)
    assume(obs is not None)
    spec = env.unwrapped.control_spec
    reach = one_step_reach(parse_observation(obs), spec)
    assert isinstance(reach, TranslationReach)
    vmax = spec.max_speed
    phi = reach.direction + (2.0 * w - 1.0) * reach.half_angle
    if beyond == "faster":  # beyond the wheel's speed gain this step
        assume(reach.speed_hi + gap < vmax)
        s = reach.speed_hi + gap
    elif beyond == "slower":  # beyond its speed loss (and not reversing the drive)
        assume(reach.speed_lo - gap > 0.0)
        s = reach.speed_lo - gap
    else:  # beyond the steering angle this step, at a speed of the set
        s = reach.speed_lo + u * (reach.speed_hi - reach.speed_lo)
        assume(abs(s) > 0.2)
        phi = reach.direction + math.copysign(reach.half_angle + 0.2, w - 0.5)
    target = np.array((s * math.cos(phi), s * math.sin(phi)))
    assume(reach.distance(target) >= OUTSIDE_GAP and np.hypot(*target) <= vmax)
    reached = _command(env, target)
    assume(reached is not None)
    assert np.abs(reached - target).max() > REACHED_TOL
    assert reach.distance(reached) <= REACHED_TOL  # what is reached lies in the set


@pytest.mark.parametrize("speed", [0.0, 0.3, 1.2])
@pytest.mark.parametrize("steer", [0.0, 0.7])
def test_gbm_set_against_a_brute_force_over_commands(speed: float, steer: float) -> None:
    env = _env("vo_gym/SCurve-v1", {})
    spec = env.unwrapped.control_spec
    heading, dt = 0.4, spec.dt
    reach = translation_reach(spec.robot, heading, steer, speed, dt)
    # every command of a dense polar grid over (and beyond) the speed disc, one step each
    r = np.linspace(0.0, spec.max_speed, 31)
    phi = np.linspace(-math.pi, math.pi, 361)
    commands = (r[:, None, None] * np.stack([np.cos(phi), np.sin(phi)], -1)[None]).reshape(-1, 2)
    reached = np.array(
        [
            realise(spec.robot, heading, (steer, steer), (speed, speed), dt, c[None])[0][0]
            for c in commands
        ]
    )
    assert reach.distance(reached).max() <= 1e-9  # nothing outside the set
    # and the set's sampled points (its boundary included) are all met by some command, to
    # within half the command grid's cell diagonal
    grid = reach.grid(5, 7)
    d = np.hypot(*(grid[:, None, :] - reached[None]).transpose(2, 0, 1))
    cell = 0.5 * math.hypot(r[1] - r[0], spec.max_speed * (phi[1] - phi[0]))
    assert d.min(axis=1).max() <= cell


def test_holonomic_spec_declares_the_speed_disc_and_its_point_model_holds_it() -> None:
    env = _env("vo_gym/Crowd-v1", {"robot_model": "holonomic"})
    spec = env.unwrapped.control_spec
    assert spec.holonomic and spec.max_velocity_change == pytest.approx(2.0 * spec.max_speed)
    assert spec.max_accel * spec.dt == pytest.approx(spec.max_velocity_change)
    gbm = _env("vo_gym/Crowd-v1", {}).unwrapped.control_spec
    assert gbm.kinematics == "gbm" and gbm.max_accel == gbm.robot.max_wheel_accel
    disc = HolonomicReach(spec.max_speed, (0.9, 0.0))
    assert disc.contains(np.array([[-1.0, 0.0], [0.0, 1.0]])).all()
    assert not disc.contains(np.array([1.01, 0.0]))
    np.testing.assert_allclose(disc.closest(np.array([3.0, 4.0])), [0.6, 0.8])


def test_spec_refuses_bad_kinematics() -> None:
    from vo_gym.gbm import GBMSpec
    from vo_gym.interface import ControlSpec

    with pytest.raises(ValueError, match="kinematics must be one of"):
        ControlSpec(GBMSpec(), 0.1, kinematics="skid")
    with pytest.raises(ValueError, match="action_mode must be 'velocity'"):
        ControlSpec(GBMSpec(), 0.1, action_mode="wheels", kinematics="holonomic")


def test_planners_refuse_the_gbm_model_on_a_holonomic_robot() -> None:
    import planners

    env = _env("vo_gym/Crowd-v1", {"robot_model": "holonomic"})
    for name in ("vo", "vo-mpc"):
        with pytest.raises(ValueError, match=r"robot_model='gbm'.*holonomic"):
            planners.make(name, env, robot_model="gbm")
