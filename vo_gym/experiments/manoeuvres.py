"""Manoeuvre labels of Fiorini & Shiller (1998): did the robot pass in front of or behind
each vehicle?

Definition (one letter per obstacle, in obstacle order, after ``"S_"``). For obstacle
j, sampled with the robot at the same times t_0 … t_{T−1}:

1. the moment of closest approach k* is the first sample at which the distance
   between the robot's centre and the obstacle's centre is smallest;
2. the robot's offset from the obstacle along the obstacle's direction of motion at
   that moment is a = (p_robot(k*) − p_j(k*)) · v_j(k*) / |v_j(k*)| [m];
3. the letter is ``f`` (passed in front) if a > 0, ``r`` (behind) if a < 0, and ``n``
   if the obstacle stands still at k* (|v_j| = 0) or a = 0 exactly.

Samples where either position is not finite (an obstacle not present) are skipped;
an obstacle never present gets ``n``. The labels compare trajectories that pass an
obstacle on one side at a definite moment; a robot that never comes near an obstacle
still gets a letter, from where it was when it was least far.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ClosestApproach", "closest_approaches", "manoeuvre", "manoeuvre_of_trace"]


@dataclass(frozen=True)
class ClosestApproach:
    """One obstacle's closest approach.

    Attributes:
        index: sample k* [-] (-1 if the obstacle was never present).
        distance: centre-to-centre distance at k* [m] (inf if never present).
        along: the robot's offset along the obstacle's direction of motion at k* [m].
        letter: ``"f"``, ``"r"`` or ``"n"`` (see the module docstring).
    """

    index: int
    distance: float
    along: float
    letter: str


def closest_approaches(
    robot_positions: np.ndarray, obstacle_positions: np.ndarray, obstacle_velocities: np.ndarray
) -> list[ClosestApproach]:
    """Each obstacle's closest approach to the robot.

    Args:
        robot_positions: (T, 2) [m].
        obstacle_positions: (T, H, 2) [m], at the same times.
        obstacle_velocities: (T, H, 2) [m/s], at the same times.
    """
    robot = np.asarray(robot_positions, float).reshape(-1, 2)
    pos = np.asarray(obstacle_positions, float).reshape(robot.shape[0], -1, 2)
    vel = np.asarray(obstacle_velocities, float).reshape(pos.shape)
    rel = robot[:, None, :] - pos  # (T, H, 2)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    dist = np.where(np.isfinite(dist), dist, np.inf)
    out = []
    for j in range(pos.shape[1]):
        if not np.isfinite(dist[:, j]).any():
            out.append(ClosestApproach(-1, np.inf, 0.0, "n"))
            continue
        k = int(np.argmin(dist[:, j]))  # the first minimum
        v = vel[k, j]
        speed = float(np.hypot(v[0], v[1]))
        along = float(rel[k, j] @ v) / speed if speed > 0.0 else 0.0
        letter = "f" if along > 0.0 else ("r" if along < 0.0 else "n")
        out.append(ClosestApproach(k, float(dist[k, j]), along, letter))
    return out


def manoeuvre(
    robot_positions: np.ndarray, obstacle_positions: np.ndarray, obstacle_velocities: np.ndarray
) -> str:
    """The manoeuvre label, e.g. ``"S_fr"`` (see the module docstring; arrays as in
    :func:`closest_approaches`)."""
    found = closest_approaches(robot_positions, obstacle_positions, obstacle_velocities)
    return "S_" + "".join(c.letter for c in found)


def manoeuvre_of_trace(trace: object) -> str:
    """The manoeuvre label of a recorded episode (a
    :class:`vo_gym.evaluation.records.EpisodeTrace`), one letter per obstacle id."""
    return manoeuvre(
        trace.robot_position,  # type: ignore[attr-defined]
        trace.obstacle_positions,  # type: ignore[attr-defined]
        trace.obstacle_velocities,  # type: ignore[attr-defined]
    )
