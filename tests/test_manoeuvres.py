"""Manoeuvre labels (f/r per vehicle at the closest approach) against a brute-force check."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import planners
import vo_gym  # noqa: F401  (registers the ids)
from vo_gym.evaluation.rollout import run_episode
from vo_gym.experiments.manoeuvres import closest_approaches, manoeuvre, manoeuvre_of_trace

coord = st.floats(-20.0, 20.0, allow_nan=False, width=32)


def _brute(robot, pos, vel):
    """Closest approach by plain loops over the samples: (index, letter) per obstacle."""
    out = []
    for j in range(pos.shape[1]):
        best, k_best = math.inf, -1
        for k in range(robot.shape[0]):
            d = math.hypot(robot[k, 0] - pos[k, j, 0], robot[k, 1] - pos[k, j, 1])
            if d < best:  # strict: the first minimum
                best, k_best = d, k
        vx, vy = vel[k_best, j]
        ax = (robot[k_best, 0] - pos[k_best, j, 0]) * vx + (
            robot[k_best, 1] - pos[k_best, j, 1]
        ) * vy
        letter = "n" if (vx == 0.0 and vy == 0.0) or ax == 0.0 else ("f" if ax > 0.0 else "r")
        out.append((k_best, letter))
    return out


@st.composite
def tracks(draw):
    t = draw(st.integers(1, 30))
    h = draw(st.integers(1, 4))
    robot = draw(arrays(np.float64, (t, 2), elements=coord))
    pos = draw(arrays(np.float64, (t, h, 2), elements=coord))
    vel = draw(arrays(np.float64, (t, h, 2), elements=st.sampled_from([0.0, -1.5, 0.3, 2.0])))
    return robot, pos, vel


@given(tracks())
@settings(max_examples=300, deadline=None)
def test_labels_match_a_brute_force_closest_approach(track) -> None:
    robot, pos, vel = track
    found = closest_approaches(robot, pos, vel)
    assert [(c.index, c.letter) for c in found] == _brute(robot, pos, vel)
    assert manoeuvre(robot, pos, vel) == "S_" + "".join(
        letter for _, letter in _brute(robot, pos, vel)
    )


@given(
    speed=st.floats(0.5, 2.0), lead=st.floats(0.5, 3.0), robot_speed=st.floats(0.5, 1.5),
    ahead=st.booleans(),
)  # fmt: skip
@settings(max_examples=100, deadline=None)
def test_crossing_ahead_is_front_and_after_is_rear(speed, lead, robot_speed, ahead) -> None:
    # a vehicle along +x on y = 0; the robot crosses x = 0 upward, reaching y = 0 at t = 2 s
    # while the vehicle is `lead` metres before (robot ahead: f) or after (r) x = 0
    t = np.linspace(0.0, 4.0, 401)
    robot = np.column_stack([np.zeros_like(t), robot_speed * (t - 2.0)])
    x0 = (-lead if ahead else lead) - 2.0 * speed
    pos = np.column_stack([x0 + speed * t, np.zeros_like(t)])[:, None, :]
    vel = np.broadcast_to(np.array([speed, 0.0]), pos.shape)
    assert manoeuvre(robot, pos, vel) == ("S_f" if ahead else "S_r")


def test_missing_obstacles_and_static_ones() -> None:
    robot = np.zeros((3, 2))
    pos = np.full((3, 2, 2), np.nan)
    pos[:, 1] = [1.0, 0.0]
    vel = np.zeros((3, 2, 2))
    found = closest_approaches(robot, pos, vel)
    assert [c.letter for c in found] == ["n", "n"] and found[0].index == -1
    assert found[1].distance == 1.0


def test_a_recorded_paper_episode_has_one_letter_per_vehicle() -> None:
    env = gym.make("vo_gym/HighwayPaper-v0")
    _, trace = run_episode(env, planners.make("vo", env), 0, {"canonical": True}, record=True)
    label = manoeuvre_of_trace(trace)
    assert len(label) == 4 and set(label[2:]) <= {"f", "r"}
