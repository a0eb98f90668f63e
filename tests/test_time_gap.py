"""docs/diagnostics/time_gap.py: the detour and pace terms, by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scripts import load_diagnostic


@pytest.fixture(scope="module")
def gap():
    return load_diagnostic("time_gap")


def _episodes(rows: list[tuple[str, float, float, float]]) -> dict[int, dict]:
    """(outcome, time to goal [s], path length [m], min clearance [m]) per seed."""
    return {
        s: {
            "seed": s,
            "outcome": o,
            "time_to_goal": t,
            "path_length": length,
            "min_clearance": c,
        }
        for s, (o, t, length, c) in enumerate(rows)
    }


def test_common_successes_are_the_seeds_both_reach(gap) -> None:
    a = _episodes([("success", 1, 1, 1), ("collision", 1, 1, 1), ("success", 1, 1, 1)])
    b = _episodes([("success", 1, 1, 1), ("success", 1, 1, 1), ("timeout", 1, 1, 1)])
    assert gap.common_successes(a, b) == [0]


def test_detour_and_pace_sum_to_the_gap(gap) -> None:
    # seed 0: the same pace (1 m/s), 2 m more path -> all detour (2 s);
    # seed 1: the same path (8 m), 8 m in 10 s against 8 s -> all pace (2 s);
    # seed 2: 10 m in 10 s against 8 m in 10 s: detour 2 m at 1 m/s = 2 s, pace
    #   8 * (1/1 - 1/0.8) = -2 s
    cand = _episodes([("success", 10, 10, 0.3), ("success", 10, 8, 0.3), ("success", 10, 10, 0.3)])
    ref = _episodes([("success", 8, 8, 0.05), ("success", 8, 8, 0.2), ("success", 10, 8, 0.2)])
    parts = gap.split(cand, ref, [0, 1, 2])
    np.testing.assert_allclose(parts["gap"], [2.0, 2.0, 0.0])
    np.testing.assert_allclose(parts["detour"], [2.0, 0.0, 2.0])
    np.testing.assert_allclose(parts["pace"], [0.0, 2.0, -2.0])
    np.testing.assert_allclose(parts["detour"] + parts["pace"], parts["gap"])
    np.testing.assert_allclose(parts["speed_r"], [1.0, 1.0, 0.8])
    near, far = gap.by_clearance(ref, [0, 1, 2], parts["gap"], 0.1)
    assert (near.mean, near.n) == (2.0, 1) and math.isnan(near.low)
    assert (far.mean, far.n) == (1.0, 2)
    count, summed, rest = gap.by_detour(parts, 1.5)  # seeds 0 and 2 drove 2 m farther
    assert (count, summed) == (2, 2.0)
    assert (rest.mean, rest.n) == (2.0, 1)
