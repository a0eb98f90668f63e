"""How classic VO picks one velocity from RAV, and its least-penetrating fallback.

The heuristics of :mod:`planners.vo` (step 3 of its method). ``v_ideal`` points at the
goal at full speed and slows near it (:func:`planners.base.ideal_velocity`), ``g`` is its
direction and ``s_ideal = |v_ideal|``:

- ``"opt"``: the RAV velocity closest to ``v_ideal``, i.e. the sampled solution of
  ``min |v - v_ideal|`` s.t. ``v`` outside every VO^tau and ``|v| <= v_max``.
- ``"tg"`` (to goal): the largest speed component toward the goal, ``v . g``, capped
  at ``s_ideal`` so the robot still stops at the goal; ties go to the velocity
  closest to ``v_ideal``.
- ``"mv"`` (maximum velocity): the largest speed ``|v|`` (capped at ``s_ideal``) among
  RAV velocities within ``mv_angle`` of ``g``; ties go to the velocity closest to
  ``v_ideal``. No RAV velocity in that window: ``"tg"``.
- ``"mv+tg"``: TG's criterion restricted to MV's window: the largest component toward
  the goal among RAV velocities within ``mv_angle`` of ``g``; none there: ``"tg"``
  over all of RAV. It moves as fast toward the goal as MV's window allows, without
  MV's preference for the window's edge.
- ``"st"`` (structure): every obstacle whose VO^tau contains ``v_ideal`` is passed on
  a side fixed by perceived risk. With the robot's path the ray from the robot along
  ``g`` and the obstacle's path the ray along its velocity, the robot passes *behind*
  the obstacle when the obstacle reaches the crossing point first (its time
  ``u/|v_B|`` is at most the robot's ``s/s_ideal``) or has already passed it, and *in
  front* of it otherwise (also when the crossing lies behind the robot). Obstacles
  that are static, move parallel to the robot's path or along the line of sight are
  not constrained. A candidate is on the side "behind B" when the relative velocity
  ``v - v_B`` passes B on the side opposite to ``v_B``,
  ``sign(cross(p_rel, v - v_B)) * cross(p_rel, v_B) < 0``. The RAV velocity closest to
  ``v_ideal`` that is on the decided side of every constrained obstacle wins; if none
  is, ``"opt"``.

Without a goal direction (``v_ideal = 0``, at the goal) every heuristic is ``"opt"``.

The least-penetrating rule (step 4, RAV empty): minimise the worst VO value over
obstacles (about the combined radius minus the closest approach within tau [m]), ties
(within :data:`PENETRATION_TOL`) broken by the sum of the positive values, then toward
the braking velocity; brake if that does not improve on braking.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "BRAKE_ROW",
    "CROSS_EPS",
    "HEURISTICS",
    "PENETRATION_TOL",
    "SCORE_TOL",
    "SPEED_EPS",
    "Obstacles",
    "least_penetrating",
    "norm",
    "pick",
    "structure_mask",
]

HEURISTICS: tuple[str, ...] = ("opt", "tg", "mv", "mv+tg", "st")
"""Names accepted by :attr:`planners.vo.VOConfig.heuristic`."""

SCORE_TOL = 1e-6
"""[m/s] Heuristic scores closer than this are ties (broken toward the ideal velocity)."""

PENETRATION_TOL = 1e-6
"""[m] VO values closer than this are ties in the least-penetrating fallback."""

SPEED_EPS = 1e-9
"""[m/s] Below this speed a velocity has no direction (no goal direction, no MV angle)."""

CROSS_EPS = 1e-9
"""[-] |sin| of the angle between two unit directions below which they count as parallel."""

BRAKE_ROW = 1
"""Row of the braking velocity among the candidates (after the current velocity, before
the reachable velocity closest to the ideal one and the grid)."""


class Obstacles(NamedTuple):
    """Obstacles relative to the robot: positions (H, 2) [m], velocities (H, 2) [m/s],
    combined radii (robot + obstacle + margin) (H,) [m]."""

    rel_positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean norms of 2-vectors (..., 2): sqrt(x*x + y*y), the squares in one pass
    (faster than a sum over the last axis, and than squaring each component)."""
    squares = v * v
    return np.sqrt(squares[..., 0] + squares[..., 1])


# ---------------------------------------------------------------------------------------
# Heuristics (each returns a candidate row, or -1 when it has nothing to offer)
# ---------------------------------------------------------------------------------------


# ``mask.any()``: the same reduction, without ndarray.any's Python wrapper
_any = functools.partial(np.logical_or.reduce, axis=None)


def _closest(mask: np.ndarray, dist_ideal: np.ndarray) -> int:
    """Row in ``mask`` closest to the ideal velocity, -1 if ``mask`` is empty."""
    if not _any(mask):
        return -1
    return int(np.where(mask, dist_ideal, np.inf).argmin())


def _best_score(mask: np.ndarray, score: np.ndarray, dist_ideal: np.ndarray) -> int:
    """Row in ``mask`` with the highest ``score``, ties toward the ideal velocity."""
    if not _any(mask):
        return -1
    top = np.max(np.where(mask, score, -np.inf))
    return _closest(mask & (score >= top - SCORE_TOL), dist_ideal)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of the 2-D cross product, broadcast over leading axes."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def structure_mask(
    candidates: np.ndarray,
    free: np.ndarray,
    ideal: np.ndarray,
    obstacles: Obstacles,
    threatening: np.ndarray,
) -> np.ndarray:
    """RAV rows on the perceived-risk side of every constrained obstacle (see module doc).

    ``threatening`` (H,) marks the obstacles whose VO^tau contains the ideal velocity.
    """
    rel, vel = obstacles.rel_positions, obstacles.velocities
    s_ideal = math.hypot(ideal[0], ideal[1])
    g = ideal / s_ideal
    speed_b = np.maximum(norm(vel), SPEED_EPS)
    heading_b = vel / speed_b[:, None]
    det = -_cross(g, heading_b)  # determinant of the 2x2 system [g, -heading_b]
    lateral = _cross(rel, vel)  # > 0: B crosses the line of sight counter-clockwise
    constrained = (
        threatening
        & (speed_b > SPEED_EPS)
        & (np.abs(det) > CROSS_EPS)
        & (np.abs(lateral) > CROSS_EPS * speed_b)
    )
    if not constrained.any():
        return free
    safe_det = np.where(constrained, det, 1.0)
    s = _cross(rel, -heading_b) / safe_det  # robot's path length to the crossing [m]
    u = _cross(g, rel) / safe_det  # obstacle's path length to the crossing [m]
    behind = (u < 0.0) | ((s >= 0.0) & (u / speed_b <= s / s_ideal))
    # Required sign of cross(p_rel, v - v_B): opposite to v_B's side when passing behind.
    required = np.where(behind, -np.sign(lateral), np.sign(lateral))
    side = np.sign(_cross(rel, candidates[:, None, :] - vel))
    ok = (side == required) | ~constrained
    return free & ok.all(axis=1)


def pick(
    heuristic: str,
    mv_angle: float,
    candidates: np.ndarray,
    free: np.ndarray,
    ideal: np.ndarray,
    obstacles: Obstacles,
    threatening: np.ndarray,
) -> tuple[int, str]:
    """Apply ``heuristic`` (one of :data:`HEURISTICS`; ``mv_angle`` [rad] is MV's window
    half-width) to the RAV rows ``free`` (non-empty) of ``candidates`` (M, 2) [m/s];
    ``threatening`` (H,) marks the obstacles whose VO contains ``ideal``. Returns
    (row, rule)."""
    dist_ideal = norm(candidates - ideal)
    s_ideal = math.hypot(ideal[0], ideal[1])
    if heuristic == "opt" or s_ideal <= SPEED_EPS:
        return _closest(free, dist_ideal), "opt"
    if heuristic == "st":
        mask = structure_mask(candidates, free, ideal, obstacles, threatening)
        row = _closest(mask, dist_ideal)
        return (row, "st") if row >= 0 else (_closest(free, dist_ideal), "opt")
    g = ideal / s_ideal
    toward = candidates @ g  # speed component toward the goal [m/s]
    if heuristic in ("mv", "mv+tg"):
        speed = norm(candidates)
        window = free & (speed > SPEED_EPS) & (toward >= speed * math.cos(mv_angle))
        score = np.minimum(speed if heuristic == "mv" else toward, s_ideal)
        row = _best_score(window, score, dist_ideal)
        if row >= 0:
            return row, heuristic
    return _best_score(free, np.minimum(toward, s_ideal), dist_ideal), "tg"


def least_penetrating(values: np.ndarray, candidates: np.ndarray) -> tuple[int, str, float]:
    """Empty-RAV rule on VO values (M, H): (row, rule, worst value of that row [m])."""
    worst = values.max(axis=1)
    total = np.maximum(values, 0.0).sum(axis=1)
    to_brake = norm(candidates - candidates[BRAKE_ROW])
    # Lexicographic (worst, total, distance to braking), the first two quantised to ties.
    order = np.lexsort(
        (to_brake, np.round(total / PENETRATION_TOL), np.round(worst / PENETRATION_TOL))
    )
    row = int(order[0])
    improves = worst[row] < worst[BRAKE_ROW] - PENETRATION_TOL or (
        worst[row] <= worst[BRAKE_ROW] + PENETRATION_TOL
        and total[row] < total[BRAKE_ROW] - PENETRATION_TOL
    )
    if not improves:
        return BRAKE_ROW, "brake", float(worst[BRAKE_ROW])
    return row, "least_penetrating", float(worst[row])
