"""The classic baselines (planners.baselines): closed-loop encounters, registry, contract."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import Obstacle, Scene, default_spec, run_closed_loop, standard_scenes

import planners
from planners.baselines.dwa import dynamic_window
from planners.baselines.orca import ORCAPlanner

pytest.importorskip("pyrvo")

SCENES = standard_scenes(default_spec())
# ORCA deadlocks on an obstacle exactly ahead that does not take its half (RVO2's
# reciprocity); APF reacts too late to a head-on 1.5 m/s obstacle (the field's
# well-known weakness): those encounters are left out of their rows.
HANDLES = {
    "orca": sorted(set(SCENES) - {"head_on_static"}),
    "apf": sorted(set(SCENES) - {"head_on"}),
    "dwa": sorted(SCENES),
    "mpc": sorted(SCENES),
}


@pytest.mark.parametrize(
    ("name", "scene"), [(n, s) for n, scenes in HANDLES.items() for s in scenes]
)
def test_baseline_reaches_goal_without_contact(name: str, scene: str) -> None:
    sc = SCENES[scene]
    rollout = run_closed_loop(planners.make(name, sc.spec), sc)
    assert rollout.reached
    assert rollout.min_clearance > 0.0


def test_straight_is_blind_and_fast() -> None:
    sc = SCENES["head_on_static"]
    rollout = run_closed_loop(planners.make("straight", sc.spec), sc)
    assert rollout.reached
    assert rollout.min_clearance < 0.0  # drives through the obstacle
    speeds = np.hypot(*rollout.commands.T)
    np.testing.assert_allclose(speeds, sc.spec.max_speed, rtol=1e-6)


@pytest.mark.parametrize("name", ["orca", "apf", "dwa", "mpc", "straight"])
def test_registered_and_actions_in_box(name: str) -> None:
    assert name in planners.available()
    sc = SCENES["two_crossing"]
    policy = planners.make(name, sc.spec)
    rollout = run_closed_loop(policy, sc, max_steps=20)
    assert rollout.actions.dtype == np.float32
    assert np.all(np.abs(rollout.actions) <= 1.0)
    assert np.all(np.hypot(*rollout.commands.T) <= sc.spec.max_speed + 1e-6)


def test_orca_matches_a_fresh_simulation_each_step() -> None:
    """Reusing the RVO2 simulation between steps is the same as building it anew."""
    sc = SCENES["two_crossing"]
    reused = ORCAPlanner(sc.spec)
    fresh = ORCAPlanner(sc.spec)

    def check(k: int, obs: dict, action: np.ndarray) -> None:
        fresh.reset()
        np.testing.assert_array_equal(fresh.act(obs), action)

    run_closed_loop(reused, sc, max_steps=40, on_step=check)


def test_dynamic_window_is_reachable() -> None:
    v = np.array((0.9, 0.2))
    window = dynamic_window(v, 1.0, 0.3, 4, 12)
    assert np.all(np.hypot(*window.T) <= 1.0 + 1e-12)
    assert np.all(np.hypot(*(window - v).T) <= 0.3 + 1e-9)
    assert len(window) > 10


def test_dwa_least_bad_when_boxed_in() -> None:
    """Surrounded by obstacles it still returns a velocity (the largest clearance)."""
    spec = default_spec()
    policy = planners.make("dwa", spec)
    ring = [(np.cos(a) * 0.75, np.sin(a) * 0.75) for a in np.linspace(0, 2 * np.pi, 8, False)]
    sc = Scene(spec, (0.0, 0.0), (10.0, 0.0), [Obstacle(p, radius=0.4) for p in ring])
    rollout = run_closed_loop(policy, sc, max_steps=3)
    assert np.all(np.isfinite(rollout.commands))
    assert policy.total_fallbacks >= 1
