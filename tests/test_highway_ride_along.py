"""docs/diagnostics/highway_ride_along.py: its episodes are the suite's, its split adds up."""

from __future__ import annotations

import numpy as np
import pytest
from _scripts import load_diagnostic

from vo_gym.evaluation.rollout import run_episode


@pytest.fixture(scope="module")
def ride():
    return load_diagnostic("highway_ride_along")


def test_an_episode_is_the_one_the_suite_runs(ride) -> None:
    import gymnasium as gym

    import planners

    got = ride.episode(3, "vo-tau2")
    env = gym.make(ride.ENV_ID)
    record, _ = run_episode(env, planners.make("vo", env, tau=2.0), seed=3)
    assert got["success"] == (record.outcome == "success")
    assert got["time"] == pytest.approx(record.duration, abs=1e-9)
    assert np.isfinite(got["past_goal_x"])


def test_the_summary_splits_the_paired_time_by_riding_along(ride) -> None:
    def ep(success: bool, time: float, past: float) -> dict:
        return {"success": success, "time": time, "past_goal_x": past}

    rows = [
        {"seed": 0, "a": ep(True, 10.0, 5.0), "b": ep(True, 6.0, 0.0)},  # rode: +4
        {"seed": 1, "a": ep(True, 5.0, 1.0), "b": ep(True, 6.0, 3.0)},  # did not: -1
        {"seed": 2, "a": ep(True, 7.0, -1.0), "b": ep(True, 7.0, -1.0)},  # did not: 0
        {"seed": 3, "a": ep(False, 2.0, 9.0), "b": ep(True, 6.0, 0.0)},  # not common
    ]
    s = ride.summary(rows, "a", "b", ride=2.0)
    assert s["success"] == {"a": 0.75, "b": 1.0}
    assert s["rode_along"] == {"a": 2, "b": 1}
    assert s["common_successes"] == {"n": 3, "mean_difference": 1.0, "time_ratio": 22 / 19}
    assert s["first_rode_along"] == {"n": 1, "mean_difference": 4.0, "time_ratio": 10 / 6}
    assert s["first_did_not"] == {"n": 2, "mean_difference": -0.5, "time_ratio": 12 / 13}
