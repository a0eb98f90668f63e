"""The benchmark's standstill-brake count: a brake that leaves the robot standing while an
obstacle closes in (the VO-MPC issue's "no benchmark row shows a brake to zero speed")."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

import planners
import vo_gym
from vo_gym.evaluation.compare import compare_cell
from vo_gym.evaluation.records import EpisodeRecord, summarize
from vo_gym.evaluation.rollout import CLOSING_HORIZON, STANDSTILL_SPEED, closing_in, run_episode
from vo_gym.interface import velocity_to_action

gym.register_envs(vo_gym)

coord = st.floats(-8.0, 8.0, allow_nan=False)
speed = st.floats(-2.0, 2.0, allow_nan=False)


def _brute_min_gap(p_r, v_r, p_o, v_o, horizon: float, n: int = 20_001) -> float:
    """Smallest centre distance over [0, horizon], sampled finely, both at constant velocity."""
    t = np.linspace(0.0, horizon, n)[:, None]
    d = (np.asarray(p_o) + t * np.asarray(v_o)) - (np.asarray(p_r) + t * np.asarray(v_r))
    return float(np.min(np.hypot(d[:, 0], d[:, 1])))


@settings(max_examples=300, deadline=None)
@given(coord, coord, speed, speed, coord, coord, speed, speed, st.floats(0.1, 1.5))
@example(3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5)  # both at rest, apart: never
@example(0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3)  # touching already: closing
def test_closing_in_matches_a_brute_force_closest_approach(
    ox, oy, ovx, ovy, rx, ry, rvx, rvy, r_obs
) -> None:
    robot_radius = 0.3
    reach = r_obs + robot_radius
    gap = _brute_min_gap((rx, ry), (rvx, rvy), (ox, oy), (ovx, ovy), CLOSING_HORIZON)
    assume(abs(gap - reach) > 1e-3)  # away from the grazing boundary the sampling blurs
    world = {
        "robot_position": np.array([rx, ry]),
        "robot_velocity": np.array([rvx, rvy]),
        "robot_radius": robot_radius,
        "obstacle_positions": np.array([[ox, oy]]),
        "obstacle_velocities": np.array([[ovx, ovy]]),
        "obstacle_radii": np.array([r_obs]),
    }
    assert closing_in(world) == (gap <= reach)


def test_closing_in_without_obstacles_is_false() -> None:
    world = {"robot_position": np.zeros(2), "robot_velocity": np.zeros(2), "robot_radius": 0.3}
    assert closing_in(world) is False


class BrakingPolicy:
    """Stands still and reports every step as a ``kind`` fallback (VO-MPC's ``"brake"``,
    VO's ``"empty_rav_brake"``, or a kind that is no brake)."""

    name = "braking"

    def __init__(self, env: Any, kind: str = "brake") -> None:
        self.spec = env.unwrapped.control_spec
        self.kind = kind
        self.fallbacks: Counter[str] = Counter()

    @property
    def total_fallbacks(self) -> int:
        return sum(self.fallbacks.values())

    def reset(self, seed: int | None = None) -> None:
        self.fallbacks = Counter()

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.fallbacks[self.kind] += 1
        return velocity_to_action(np.zeros(2), self.spec)


def _expected_standstill(trace) -> int:
    """Count from the trace alone: after each step, the robot below the standstill speed
    and an obstacle's sampled closest approach within the radii sum inside the horizon."""
    count = 0
    for k in range(1, len(trace.time)):
        v = trace.robot_velocity[k]
        if math.hypot(*v) >= STANDSTILL_SPEED:
            continue
        for j in range(trace.obstacle_ids.size):
            p_o = trace.obstacle_positions[k, j]
            if np.isnan(p_o).any():
                continue
            gap = _brute_min_gap(
                trace.robot_position[k], v, p_o, trace.obstacle_velocities[k, j], CLOSING_HORIZON
            )
            if gap <= trace.obstacle_radii[j] + trace.robot_radius:
                count += 1
                break
    return count


@pytest.mark.parametrize("kind", ["brake", "empty_rav_brake"])
def test_a_policy_that_brakes_in_traffic_is_counted_as_the_trace_says(kind: str) -> None:
    env = gym.make("vo_gym/Irregular-v1")
    policy = BrakingPolicy(env, kind)
    record, trace = run_episode(env, policy, seed=4, record=True, max_steps=120)
    expected = _expected_standstill(trace)
    assert expected > 0, "the scene must bring an obstacle at the standing robot"
    assert record.standstill_brakes == expected
    assert summarize([record]).standstill_brakes == expected
    cell = compare_cell("crossing", {"braking": [record]}, "braking", time_limit=30.0)
    assert cell.planners["braking"].standstill_brakes == expected


def test_standing_still_under_another_fallback_kind_is_not_a_brake() -> None:
    env = gym.make("vo_gym/Irregular-v1")
    record, _ = run_episode(env, BrakingPolicy(env, "hold"), seed=4, max_steps=120)
    assert record.fallbacks == record.steps and record.standstill_brakes == 0


def test_a_planner_without_brakes_counts_none_and_old_records_read_back_zero() -> None:
    env = gym.make("vo_gym/Crossing-v1")
    record, _ = run_episode(env, planners.make("vo", env), seed=3)
    assert record.standstill_brakes == 0
    data = record.to_dict()
    del data["standstill_brakes"]  # a record written before the field existed
    assert EpisodeRecord.from_dict(data).standstill_brakes == 0
