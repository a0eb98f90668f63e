"""docs/diagnostics/gbm_crowd_collisions.py: its geometry against brute force, and its
classes as documented."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scripts import load_diagnostic
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("pyrvo")


@pytest.fixture(scope="module")
def diag():
    return load_diagnostic("gbm_crowd_collisions")


finite = st.floats(-3.0, 3.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(rx=finite, ry=finite, wx=finite, wy=finite, reach=st.floats(0.1, 1.0))
def test_contact_fraction_is_the_first_instant_within_reach(diag, rx, ry, wx, wy, reach):
    rel0, w, dt = np.array([rx, ry]), np.array([wx, wy]), 0.25
    s = diag.contact_fraction(rel0, w, dt, reach)
    assert 0.0 <= s <= 1.0
    grid = np.linspace(0.0, 1.0, 4001)
    gaps = np.hypot(rx + wx * grid * dt, ry + wy * grid * dt)
    inside = np.flatnonzero(gaps <= reach)
    if inside.size:  # the first sampled instant within reach, to the grid's resolution
        assert s <= grid[inside[0]] + 1e-9
        assert np.hypot(*(rel0 + w * s * dt)) <= reach + 1e-6
    else:  # never within reach: the closest approach
        assert np.hypot(*(rel0 + w * s * dt)) <= gaps.min() + 1e-6


@settings(max_examples=100, deadline=None)
@given(speed=st.floats(0.0, 2.0), accel=st.floats(0.5, 3.0))
def test_braking_distance_sums_the_steps_of_the_ramp_down(diag, speed, accel):
    dt = 0.25
    steps = math.ceil(speed / (accel * dt) - 1e-12) if speed > 1e-9 else 0
    brute = sum(max(speed - k * accel * dt, 0.0) * dt for k in range(1, steps + 1))
    assert diag.braking_distance(speed, accel, dt) == pytest.approx(brute, abs=1e-9)
    assert diag.braking_distance(-speed, accel, dt) == diag.braking_distance(speed, accel, dt)


def _step(escape: bool, truth: float, forecast: float, flown: float) -> dict:
    return {
        "escape_any": escape,
        "plan_gap_truth": truth,
        "plan_gap_forecast": forecast,
        "flown_gap_forecast": flown,
    }


def test_each_class_is_read_at_the_first_doomed_step(diag):
    assert set(diag.CLASSES) == {
        "trapped", "forecast-miss", "tracking", "accepted-conflict", "safe-plans"
    }  # fmt: skip
    trapped = {"steps": [_step(False, -1.0, -1.0, -1.0)] * 3}
    assert diag.classify(trapped) == "trapped"
    safe = {"steps": [_step(True, 0.2, 0.1, 0.1), _step(False, -0.1, -0.1, -0.1)]}
    assert diag.classify(safe) == "safe-plans"
    # the first step with an escape whose plan hits on the truth decides
    accepted = {"steps": [_step(True, 0.3, 0.2, 0.2), _step(True, -0.1, -0.05, -0.05),
                          _step(True, -0.2, 0.3, 0.3)]}  # fmt: skip
    assert diag.doom_step(accepted) is accepted["steps"][1]
    assert diag.classify(accepted) == "accepted-conflict"
    tracking = {"steps": [_step(True, -0.1, 0.05, -0.02)]}
    assert diag.classify(tracking) == "tracking"
    miss = {"steps": [_step(True, -0.1, 0.05, 0.04)]}
    assert diag.classify(miss) == "forecast-miss"
