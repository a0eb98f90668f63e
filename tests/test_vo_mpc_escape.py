"""VO-MPC's escape test (planners/vo_mpc/escape.py) against a brute-force simulation,
and the planner's use of it (``escape_check``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scenes import Obstacle, Scene, default_spec, make_observation
from hypothesis import given, settings
from hypothesis import strategies as st
from test_vo_mpc_crowd import FixedPlan

from planners.vo_mpc import VOMPCConfig, VOMPCPlanner
from planners.vo_mpc.escape import EscapeScene, escape_gaps, escape_targets, has_escape

DT, VMAX, DV = 0.25, 1.0, 0.375  # Crowd's GBM: 0.25 s steps, 1 m/s, 1.5 m/s² wheels


def brute_gaps(first, position, horizon, obstacles, velocities, radii, bounds, fine=200):
    """Each manoeuvre's smallest gap, by stepping it and sampling every step ``fine``
    times (an independent loop in plain floats)."""
    steps = max(1, math.ceil(horizon / DT - 1e-9))
    out = []
    for target in escape_targets(VMAX):
        v = np.array(first, dtype=float)
        p = np.array(position, dtype=float)
        best, inside = math.inf, True
        for k in range(steps):
            if k:
                change = target - v
                size = math.hypot(*change)
                if size > DV:
                    change = change * (DV / size)
                v = v + change
            for j in range(0 if k == 0 else 1, fine + 1):
                t = (k + j / fine) * DT
                q = p + v * (j / fine) * DT
                for o, w, r in zip(obstacles, velocities, radii, strict=True):
                    best = min(best, math.hypot(*(q - (o + w * t))) - r)
            p = p + v * DT
            x0, y0, x1, y1 = bounds
            inside &= x0 <= p[0] <= x1 and y0 <= p[1] <= y1
        out.append(best if inside else -math.inf)
    return np.array(out)


coord = st.floats(-3.0, 3.0, allow_nan=False)
speed = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    first=st.tuples(speed, speed).filter(lambda v: math.hypot(*v) <= VMAX),
    obstacles=st.lists(st.tuples(coord, coord, speed, speed), min_size=1, max_size=3),
    horizon=st.sampled_from([0.25, 0.75, 1.5]),
)
def test_escape_gaps_match_a_brute_force_simulation(first, obstacles, horizon) -> None:
    pos = np.array([o[:2] for o in obstacles])
    vel = np.array([o[2:] for o in obstacles])
    radii = np.full(len(obstacles), 0.6)
    bounds = np.array([-4.0, -4.0, 4.0, 4.0])
    args = (np.zeros(2), DT, VMAX, DV, horizon, pos, vel, radii, bounds)
    gaps = escape_gaps(np.array([first]), EscapeScene(*args))[0]
    brute = brute_gaps(np.array(first), np.zeros(2), horizon, pos, vel, radii, bounds)
    finite = np.isfinite(brute)
    np.testing.assert_array_equal(np.isfinite(gaps), finite)
    # the segments' closest approach is exact; sampling 200 points a step is within 3 mm
    np.testing.assert_allclose(gaps[finite], brute[finite], atol=3e-3)
    assert np.all(gaps[finite] <= brute[finite] + 1e-9)  # never more optimistic
    assert has_escape(np.array([first]), EscapeScene(*args))[0] == bool((gaps > 0.0).any())


def test_a_wall_of_people_closing_in_leaves_no_escape_and_open_space_does() -> None:
    ring = np.array([[math.cos(a), math.sin(a)] for a in np.linspace(0, 2 * math.pi, 13)[:-1]])
    closing = 1.5 * ring, -1.0 * ring  # twelve people 1.5 m away, walking at the robot
    radii = np.full(12, 0.6)
    args = (np.zeros(2), DT, VMAX, DV, 2.0)
    assert not has_escape(np.zeros((1, 2)), EscapeScene(*args, *closing, radii))[0]
    far = 10.0 * ring, np.zeros((12, 2))
    assert has_escape(np.zeros((1, 2)), EscapeScene(*args, *far, radii))[0]
    # a wall 0.4 m ahead at full speed: braking needs 0.47 m (0.25 + 0.16 + 0.06)
    box = np.array([-5.0, -5.0, 0.4, 5.0])
    none = np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
    assert not has_escape(np.array([[1.0, 0.0]]), EscapeScene(*args, *none, box))[0]
    assert has_escape(np.array([[0.0, 0.0]]), EscapeScene(*args, *none, box))[0]


def _fast_at_a_person(escape_check: bool) -> VOMPCPlanner:
    """A GBM VO-MPC whose solver always plans 'on at 1 m/s', the robot at 1 m/s with a
    person 1.4 m ahead walking at it: on, it cannot stop or swerve in time."""
    spec = default_spec(dt=DT, max_speed=VMAX)
    policy = VOMPCPlanner(
        spec, horizon=5, escape_check=escape_check, shield=False, hard_steps=0, vo_warm_start=False
    )
    policy.solvers = (FixedPlan(np.tile([1.0, 0.0], (5, 1)), policy.problem.n_x),)
    return policy


def test_the_planner_swaps_a_first_velocity_without_escape_for_the_nearest_with_one() -> None:
    spec = default_spec(dt=DT, max_speed=VMAX)
    scene = Scene(spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((1.9, 0.0), (-1.0, 0.0), 0.3)])
    pos, vel, rad = scene.obstacle_arrays()
    obs = make_observation(scene, np.zeros(2), np.array([1.0, 0.0]), pos, vel, rad)
    kept = _fast_at_a_person(False)
    kept.act(obs)
    np.testing.assert_allclose(kept.debug.planned_velocities[0], [1.0, 0.0])
    assert kept.counters["escape_steps"] == 0
    policy = _fast_at_a_person(True)
    policy.act(obs)
    first = policy.debug.planned_velocities[0]
    assert policy.counters["escape_steps"] == 1 and policy.debug.escaped
    assert not np.allclose(first, [1.0, 0.0])
    radii = rad + spec.radius + 0.1  # escape_margin
    args = (np.zeros(2), DT, VMAX, spec.max_velocity_change, 2.0, pos, vel, radii)
    assert not has_escape(np.array([[1.0, 0.0]]), EscapeScene(*args))[0]
    assert has_escape(first[None], EscapeScene(*args))[0]
    # and with nobody near, the plan is left alone
    clear = make_observation(scene, np.zeros(2), np.array([1.0, 0.0]), pos + 20.0, vel, rad)
    alone = _fast_at_a_person(True)
    alone.act(clear)
    np.testing.assert_allclose(alone.debug.planned_velocities[0], [1.0, 0.0])
    assert alone.counters["escape_steps"] == 0


def test_escape_options_are_validated() -> None:
    assert VOMPCConfig().escape_check is False
    with pytest.raises(ValueError, match="escape_horizon"):
        VOMPCConfig(escape_horizon=0.0)
    with pytest.raises(ValueError, match="escape_check"):
        VOMPCConfig(escape_check="yes")
