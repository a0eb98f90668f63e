"""The oracle: the global search given the obstacles' true future, and its verdicts."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import planners
import vo_gym  # noqa: F401  (registers the ids)
from vo_gym.evaluation.rollout import run_episode
from vo_gym.experiments.oracle import OraclePolicy, failed_seeds, oracle_verdict, true_future


def _closing_ring() -> dict:
    """12 discs of radius 1 m on a circle of radius 5 m round the start, closing on it at
    2 m/s. Neighbouring centres are 2·5·sin(15°) = 2.59 m apart, less than the 2.8 m a
    robot of radius 0.4 m needs to pass between two of them, and the ring shrinks to
    the start: every motion collides."""
    t = np.linspace(0.0, 4.0, 41)
    angle = np.arange(12) * (2 * np.pi / 12)
    radius = np.maximum(5.0 - 2.0 * t, 0.0)[:, None, None]
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=-1)[None]
    return {"time": t, "positions": radius * ring, "radii": np.full(12, 1.0)}


def test_the_future_is_the_episode_s_obstacle_motion() -> None:
    env = gym.make("vo_gym/SCurve-v1")
    policy = OraclePolicy(env, depth=3)  # 3 levels keep the test short
    record, trace = run_episode(env, policy, 4, record=True)
    future = policy.planner.future
    np.testing.assert_allclose(future.at(trace.time), trace.obstacle_positions, atol=1e-9)
    assert record.outcome == "success"


def test_a_known_unavoidable_collision_is_not_avoidable() -> None:
    verdict = oracle_verdict(
        "vo_gym/Replay-v1",
        0,
        {"replay": _closing_ring(), "start": (0, 0), "goal": (8, 0), "max_obstacles": 12},
    )
    assert not verdict.avoidable and verdict.outcome == "collision"


def test_a_known_avoidable_collision_is_avoided() -> None:
    # driving straight at full speed hits a vehicle on the paper's scene ...
    env = gym.make("vo_gym/HighwayPaper-v0")
    record, _ = run_episode(env, planners.make("straight", env), 0, {"canonical": True})
    assert record.outcome == "collision"
    # ... the oracle finds a way round
    verdict = oracle_verdict("vo_gym/HighwayPaper-v0", 0, reset_options={"canonical": True})
    assert verdict.avoidable and verdict.outcome == "success" and verdict.min_clearance > 0
    assert verdict.decisions >= 3 and verdict.plan_time_mean > 0


def test_a_reactive_crowd_is_refused() -> None:
    env = gym.make("vo_gym/Crowd-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="ignore the robot"):
        true_future(env)
    with pytest.raises(ValueError, match=r"env\.reset"):
        true_future(gym.make("vo_gym/SCurve-v1"))


def test_failed_seeds_reads_episode_records(tmp_path) -> None:
    path = tmp_path / "episodes.jsonl"
    rows = [{"seed": 3, "outcome": "collision"}, {"seed": 1, "outcome": "success"}]
    rows.append({"seed": 2, "outcome": "timeout"})
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    assert failed_seeds(path) == [2, 3]
