"""SARL's rules in numpy (no torch): the action set, the robot-centric joint state, the
constant-velocity propagation and CrowdNav's reward, all vectorised.

These follow CrowdNav (``crowd_nav/policy/cadrl.py``, ``multi_human_rl.py`` and
``crowd_sim/envs/crowd_sim.py``), rewritten:

* **Action set** (:func:`action_set`): ``speed_samples`` speeds spaced exponentially,
  v_k = (e^{k/S} − 1)/(e − 1)·v_pref for k = 1..S, times ``rotation_samples`` headings
  evenly over [0, 2π), plus stop first: 1 + S·H velocities (81 for S=5, H=16).
* **Joint state** (:func:`rotate`): per person, 13 numbers in the frame whose x axis
  points from the robot to its goal: [d_g, v_pref, θ, r, v_x, v_y, p̃x, p̃y, ṽx, ṽy, r̃,
  d_a, r + r̃] (robot: distance to goal, preferred speed, heading (0 for a holonomic
  robot), radius, velocity; person: position relative to the robot, velocity, radius;
  then their distance and the radius sum). Lengths in m, speeds in m/s.
* **Propagation** (:func:`lookahead`): the robot moves at the candidate velocity, each
  person at its observed velocity, for one step Δt.
* **Reward** (:func:`crowdnav_reward`): CrowdNav's env measure: collision (−0.25) when
  the segment of the relative motion over the step comes closer than r + r̃, else
  success (+1) when the robot's end point is within its radius of the goal, else
  discomfort (d_min − 0.2)·0.5·Δt when the smallest such gap d_min is under 0.2 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vo_gym.validation import check_int, check_real

__all__ = [
    "JOINT_STATE_DIM",
    "SELF_STATE_DIM",
    "RewardConfig",
    "action_set",
    "crowdnav_reward",
    "lookahead",
    "rotate",
    "segment_gaps",
]

SELF_STATE_DIM = 6
"""Robot part of a rotated joint state: d_g, v_pref, θ, r, v_x, v_y."""
JOINT_STATE_DIM = 13
"""Length of one rotated robot–person joint state."""


@dataclass(frozen=True)
class RewardConfig:
    """CrowdNav's ``[reward]`` section (``env.config``).

    Attributes:
        success_reward: reaching the goal [-]. collision_penalty: a collision [-].
        discomfort_dist: a gap under this is uncomfortable [m].
        discomfort_penalty_factor: the discomfort reward is (gap − discomfort_dist)·
            factor·Δt [1/(m·s)].
    """

    success_reward: float = 1.0
    collision_penalty: float = -0.25
    discomfort_dist: float = 0.2
    discomfort_penalty_factor: float = 0.5


def action_set(v_pref: float, speed_samples: int = 5, rotation_samples: int = 16) -> np.ndarray:
    """CrowdNav's holonomic action set: (1 + S·H, 2) world velocities [m/s].

    Row 0 is stop; then, heading by heading (θ_j = 2πj/H, j = 0..H−1), the S speeds
    v_k = (e^{k/S} − 1)/(e − 1)·v_pref, k = 1..S (the last is v_pref).

    Raises:
        ValueError: v_pref not in (0, 100] m/s, or a sample count not in [1, 1000].
    """
    v_pref = check_real("v_pref", v_pref, 0.0, 100.0, low_open=True)
    s = check_int("speed_samples", speed_samples, 1, 1000)
    h = check_int("rotation_samples", rotation_samples, 1, 1000)
    speeds = (np.exp(np.arange(1, s + 1) / s) - 1.0) / (math.e - 1.0) * v_pref
    headings = np.arange(h) * (2.0 * math.pi / h)
    grid = speeds[None, :, None] * np.stack([np.cos(headings), np.sin(headings)], -1)[:, None]
    return np.concatenate([np.zeros((1, 2)), grid.reshape(-1, 2)], axis=0)


def rotate(
    robot: np.ndarray,
    humans: np.ndarray,
) -> np.ndarray:
    """The robot-centric joint states (..., N, 13) of robot and people states.

    Args:
        robot: (..., 9) px, py, vx, vy, radius, gx, gy, v_pref, theta [m, m/s, rad]
            (theta is not used: the heading slot is 0, CrowdNav's holonomic robot).
        humans: (..., N, 5) px, py, vx, vy, radius [m, m/s].

    Returns:
        (..., N, 13) float64: see the module docstring for the order.
    """
    robot = np.asarray(robot, dtype=np.float64)
    humans = np.asarray(humans, dtype=np.float64)
    r = robot[..., None, :]  # broadcast against the N people
    dx, dy = r[..., 5] - r[..., 0], r[..., 6] - r[..., 1]
    rot = np.arctan2(dy, dx)
    c, s = np.cos(rot), np.sin(rot)
    shape = np.broadcast_shapes(r.shape[:-1], humans.shape[:-1])
    dg = np.broadcast_to(np.hypot(dx, dy), shape)
    v_pref = np.broadcast_to(r[..., 7], shape)
    theta = np.zeros(shape)
    radius = np.broadcast_to(r[..., 4], shape)
    vx = r[..., 2] * c + r[..., 3] * s
    vy = r[..., 3] * c - r[..., 2] * s
    ox, oy = humans[..., 0] - r[..., 0], humans[..., 1] - r[..., 1]
    px1 = ox * c + oy * s
    py1 = oy * c - ox * s
    vx1 = humans[..., 2] * c + humans[..., 3] * s
    vy1 = humans[..., 3] * c - humans[..., 2] * s
    radius1 = humans[..., 4]
    da = np.hypot(ox, oy)
    parts = (dg, v_pref, theta, radius, vx, vy, px1, py1, vx1, vy1, radius1, da,
             radius + radius1)  # fmt: skip
    return np.stack([np.broadcast_to(p, shape) for p in parts], axis=-1)


def segment_gaps(
    rel: np.ndarray, rel_velocity: np.ndarray, dt: float, radius_sum: np.ndarray
) -> np.ndarray:
    """The distance from the origin to each segment ``rel`` → ``rel + rel_velocity·dt``
    less ``radius_sum`` [m] (negative: a collision during the step); broadcasts over
    leading axes, the last axis is (x, y)."""
    ex = rel_velocity * dt
    length_sq = np.sum(ex * ex, axis=-1)
    safe = np.where(length_sq > 0.0, length_sq, 1.0)
    u = np.where(length_sq > 0.0, -np.sum(rel * ex, axis=-1) / safe, 0.0)
    u = np.clip(u, 0.0, 1.0)
    closest = rel + u[..., None] * ex
    return np.hypot(closest[..., 0], closest[..., 1]) - radius_sum


def crowdnav_reward(
    gaps: np.ndarray, reaching_goal: np.ndarray, dt: float, cfg: RewardConfig = RewardConfig()
) -> np.ndarray:
    """CrowdNav's reward of each candidate from its people's gaps (K, N) [m] and whether it
    reaches the goal (K,): collision, else success, else discomfort, else 0."""
    gaps = np.asarray(gaps, dtype=np.float64)
    dmin = gaps.min(axis=-1) if gaps.shape[-1] else np.full(gaps.shape[:-1], math.inf)
    discomfort = np.where(
        dmin < cfg.discomfort_dist,
        (dmin - cfg.discomfort_dist) * cfg.discomfort_penalty_factor * dt,
        0.0,
    )
    out = np.where(reaching_goal, cfg.success_reward, discomfort)
    return np.where(dmin < 0.0, cfg.collision_penalty, out)


def lookahead(
    robot: np.ndarray,
    humans: np.ndarray,
    velocities: np.ndarray,
    dt: float,
    cfg: RewardConfig = RewardConfig(),
    next_velocities: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One-step lookahead of K candidate velocities, every person at constant velocity.

    Args:
        robot: (9,) the robot's state (see :func:`rotate`).
        humans: (N, 5) the people's observed states.
        velocities: (K, 2) the robot velocity during the step [m/s] (what moves it).
        dt: the step [s].
        next_velocities: (K, 2) the robot's velocity at the end of the step [m/s]
            (default ``velocities``: a holonomic robot).

    Returns:
        ``(joint, rewards)``: the rotated next joint states (K, N, 13) and CrowdNav's
        reward of each candidate (K,).
    """
    robot = np.asarray(robot, dtype=np.float64)
    humans = np.asarray(humans, dtype=np.float64).reshape(-1, 5)
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    nv = v if next_velocities is None else np.asarray(next_velocities, dtype=np.float64)
    k = v.shape[0]
    next_robot = np.repeat(robot[None], k, axis=0)
    next_robot[:, 0:2] = robot[0:2] + v * dt
    next_robot[:, 2:4] = nv
    next_humans = humans.copy()
    next_humans[:, 0:2] = humans[:, 0:2] + humans[:, 2:4] * dt
    rel = humans[None, :, 0:2] - robot[None, None, 0:2]
    rel_v = humans[None, :, 2:4] - v[:, None, :]
    gaps = segment_gaps(rel, rel_v, dt, humans[None, :, 4] + robot[4])
    reaching = np.hypot(*(next_robot[:, 0:2] - robot[5:7]).T) < robot[4]
    rewards = crowdnav_reward(gaps, reaching, dt, cfg)
    return rotate(next_robot, next_humans[None]), rewards
