"""The convention at a graze, pinned with exact arithmetic (issue 27).

A graze is a relative path that comes exactly r from B's centre and leaves again (the
ray tangent to the combined disc), or a robot disc whose edge just reaches a wall line.
vo-gym counts it as contact, in every test alike: :func:`time_to_collision` returns the
tangent time, :func:`in_vo` and :func:`in_wall_vo` hold it (closed sets), and the signed
values are 0 there. Every number below is exact in binary floating point, so each
assertion is an equality, and flipping a ``>=`` to ``>`` (or ``<=`` to ``<``) in any of
those tests fails one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vo_gym.geometry import in_vo, time_to_collision, vo_value
from vo_gym.walls import in_wall_vo, wall_vo_value

# (v, p_a, p_b, v_b, r, tangent time): |p - w t| = r exactly at one t only
GRAZES = [
    ((1.0, 0.0), (0.0, 0.0), (5.0, 1.0), (0.0, 0.0), 1.0, 5.0),  # the case
    ((1.5, 0.5), (0.0, 0.0), (2.0, -0.5), (0.5, 0.5), 0.5, 2.0),  # B moving, w = (1, 0)
    ((0.0, -2.0), (1.0, 3.0), (1.75, -5.0), (0.0, 0.0), 0.75, 4.0),  # along -y, p = (.75, -8)
]
IDS = ["static", "moving", "downward"]


def _args(case):
    v, p_a, p_b, v_b, r, _ = case
    return np.array(v), np.array(p_a), np.array([p_b]), np.array([v_b]), np.array([r])


@pytest.mark.parametrize("case", GRAZES, ids=IDS)
def test_time_to_collision_of_a_graze_is_the_tangent_time(case) -> None:
    assert time_to_collision(*_args(case))[0] == case[-1]


@pytest.mark.parametrize("case", GRAZES, ids=IDS)
def test_a_hair_narrower_disc_is_missed_and_a_wider_one_is_hit(case) -> None:
    v, p_a, p_b, v_b, r = _args(case)
    assert time_to_collision(v, p_a, p_b, v_b, r * 0.75)[0] == math.inf
    assert time_to_collision(v, p_a, p_b, v_b, r * 1.25)[0] < case[-1]


@pytest.mark.parametrize("case", GRAZES, ids=IDS)
@pytest.mark.parametrize("obstacles_first", [False, True])
def test_in_vo_holds_a_graze_up_to_and_at_the_horizon(case, obstacles_first) -> None:
    args, t = _args(case), case[-1]
    for tau, inside in ((None, True), (2 * t, True), (t, True), (t * 0.75, False)):
        assert bool(in_vo(*args, tau=tau, obstacles_first=obstacles_first)[0]) is inside, tau


@pytest.mark.parametrize("case", GRAZES, ids=IDS)
def test_vo_value_is_zero_at_a_graze(case) -> None:
    v, p_a, p_b, v_b, r = _args(case)
    value = vo_value(v, p_b - p_a, v_b, r, tau=case[-1], eps=0.0, speed_eps=0.0)
    assert value[0] == 0.0


def test_a_graze_is_one_point_of_a_closed_cone() -> None:
    # velocities (1, y) near the tangent direction of the case: y = 0 grazes,
    # y > 0 heads into B, y < 0 passes it by
    p_a, p_b, v_b, r = np.zeros(2), np.array([[5.0, 1.0]]), np.zeros((1, 2)), np.array([1.0])
    v = np.array([[1.0, -0.25], [1.0, 0.0], [1.0, 0.25]])
    assert in_vo(v, p_a, p_b, v_b, r)[:, 0].tolist() == [False, True, True]
    assert np.isinf(time_to_collision(v, p_a, p_b, v_b, r)[:, 0]).tolist() == [True, False, False]


# Walls: x >= 5 (normal (1, 0), offset 5); the robot disc of radius 1 at the origin
# reaches the wall line when its centre is at x = 4.
WALL = (np.array([[1.0, 0.0]]), np.array([5.0]))


def test_a_disc_that_reaches_the_wall_line_at_the_horizon_is_in_its_vo() -> None:
    v = np.array([1.0, 0.0])
    assert wall_vo_value(v, np.zeros(2), *WALL, 1.0, tau=4.0)[0] == 0.0
    assert bool(in_wall_vo(v, np.zeros(2), *WALL, 1.0, tau=4.0)[0])
    assert not bool(in_wall_vo(v, np.zeros(2), *WALL, 1.0, tau=3.75)[0])
    assert bool(in_wall_vo(v, np.zeros(2), *WALL, 1.0)[0])  # infinite horizon


def test_a_disc_touching_the_wall_and_moving_along_it_grazes_it() -> None:
    along = np.array([0.0, 1.0])
    at = np.array([4.0, 0.0])  # the disc's edge on the wall line
    assert wall_vo_value(along, at, *WALL, 1.0, tau=2.0)[0] == 0.0
    for tau in (2.0, None):
        assert bool(in_wall_vo(along, at, *WALL, 1.0, tau=tau)[0])
    assert not bool(in_wall_vo(along, np.array([3.75, 0.0]), *WALL, 1.0)[0])


@pytest.mark.parametrize("v", [(-1.0, 0.0), (0.0, 0.0), (0.6, 0.8)], ids=["away", "still", "in"])
def test_discs_exactly_touching_now_are_in_contact_at_zero(v) -> None:
    # |p| = 5 = r exactly: a graze at t = 0, whatever the velocity
    args = np.array(v), np.zeros(2), np.array([[3.0, 4.0]]), np.zeros((1, 2)), np.array([5.0])
    assert time_to_collision(*args)[0] == 0.0
    for tau in (None, 1.0):
        assert bool(in_vo(*args, tau=tau)[0])
