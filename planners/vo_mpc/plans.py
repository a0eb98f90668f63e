"""Plan-level helpers of VO-MPC: the limits every executed plan meets, the shifted and
braking plans of the fallback, and the position limits and combined radii the problem is
packed with. A plan is (N, 2) velocities [m/s], world frame."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "RADIUS_CAP_SLACK",
    "braking_plan",
    "combined_radii",
    "shifted_duals",
    "shifted_plan",
    "wall_limits",
    "within_limits",
]

_dot = np.dot  # numpy's dot of two 2-vectors (BLAS ddot), as ``a @ b``

RADIUS_CAP_SLACK = 0.01
"""[m] How much closer than now a plan may bring an obstacle whose margin was entered."""


def wall_limits(bounds: np.ndarray, position: np.ndarray, shrink: float) -> np.ndarray:
    """x_lo, y_lo, x_hi, y_hi [m] for the robot centre: the arena ``bounds`` shrunk by
    ``shrink`` (robot radius + safety margin; ±inf stays off). A robot already closer to
    a wall than that may not get any closer: that limit moves out to its position."""
    lo = np.minimum(bounds[:2] + shrink, position)
    hi = np.maximum(bounds[2:] - shrink, position)
    return np.concatenate([lo, hi])


def combined_radii(
    forecast: Any, position: np.ndarray, added: float, robot_radius: float
) -> np.ndarray:
    """Inflated radius + ``added`` (robot radius + margin), (H, N+1) [m], capped where
    already entered.

    A robot already closer to an obstacle than its step-1 combined radius (the margin
    or the inflation was entered, e.g. when the obstacle turned) cannot get out within
    one step, and the problem would be infeasible. For such an obstacle the radius is
    capped at the current centre distance minus :data:`RADIUS_CAP_SLACK` (never below
    the bodies' radii r_robot + r_B): the plan must not get any closer. ``forecast`` is a
    :class:`~vo_gym.prediction.Forecast`.
    """
    combined = forecast.inflated_radii + added
    now = forecast.positions[:, 0]
    dist = np.hypot(now[:, 0] - position[0], now[:, 1] - position[1])
    cap = np.maximum(dist - RADIUS_CAP_SLACK, forecast.radii + robot_radius)
    entered = cap < combined[:, 1]
    if entered.any():
        combined[entered] = np.minimum(combined[entered], cap[entered, None])
    return combined


def within_limits(plan: np.ndarray, v0: np.ndarray, v_max: float, dv_max: float) -> np.ndarray:
    """``plan`` (N, 2) [m/s] pulled exactly inside ‖v_k‖ ≤ v_max and ‖v_k − v_{k−1}‖ ≤ dv_max.

    Solvers meet the limits to their tolerance (and a shifted plan to the check's); this
    removes the last 1e-6-sized excess. Each v_k is moved toward v_{k−1} along their
    segment, by the least amount that satisfies both limits (both discs contain v_{k−1}
    once v_{k−1} is within the speed limit), so a feasible plan is returned unchanged.
    """
    out = np.array(plan, dtype=np.float64, copy=True)
    v0 = np.asarray(v0, dtype=np.float64)
    # Python floats: the same IEEE operations as on 2-vectors, without the arrays; the
    # dot products stay numpy's (they round like a fused multiply-add), on two scratch
    # 2-vectors.
    px, py = float(v0[0]), float(v0[1])
    prev, d = np.empty(2), np.empty(2)
    rows = out.tolist()
    changed = False
    for k, (x, y) in enumerate(rows):
        dx, dy = x - px, y - py
        step = math.hypot(dx, dy)
        if step <= dv_max and math.hypot(x, y) <= v_max:
            px, py = x, y
            continue
        lam = min(1.0, dv_max / step) if step > 0.0 else 1.0
        nx, ny = px + lam * dx, py + lam * dy
        if math.hypot(nx, ny) > v_max:
            prev[0], prev[1], d[0], d[1] = px, py, dx, dy
            c = float(_dot(prev, prev)) - v_max * v_max
            if c <= 0.0:
                # Largest l in [0, lam] with |prev + l d| = v_max: root of a l^2 + b l + c.
                a, b = float(_dot(d, d)), 2.0 * float(_dot(prev, d))
                lam = min(lam, (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a))
                nx, ny = px + lam * dx, py + lam * dy
        speed = math.hypot(nx, ny)
        if speed > v_max:  # v_{k-1} itself was too fast (a measured v_0): limit the speed
            scale = v_max / speed
            nx, ny = nx * scale, ny * scale
        rows[k] = px, py = nx, ny
        changed = True
    return np.array(rows, dtype=np.float64) if changed else out


def shifted_plan(plan: np.ndarray) -> np.ndarray:
    """``plan`` (N, 2) one step on: v_2 … v_N, then v_N again."""
    out = np.empty_like(plan, order="C")
    out[:-1], out[-1] = plan[1:], plan[-1]
    return out


def braking_plan(velocity: np.ndarray, dv_max: float, n: int) -> np.ndarray:
    """Velocities (N, 2) [m/s] decelerating by at most ``dv_max`` per step toward zero."""
    speed = math.hypot(velocity[0], velocity[1])
    if speed <= 0.0:
        return np.zeros((n, 2))
    speeds = np.maximum(speed - dv_max * np.arange(1, n + 1), 0.0)
    return (velocity / speed)[None, :] * speeds[:, None]


def shifted_duals(
    lam_prev: np.ndarray | None, slot_ids: np.ndarray, ids: np.ndarray, n: int
) -> np.ndarray | None:
    """The last solve's multipliers ``lam_prev`` shifted by one step, their VO rows moved
    from the slots' old obstacles (``slot_ids``, −1 for empty) to the new ones (``ids``);
    None without a last solve. ``n``: the horizon N (K = ``len(slot_ids)`` slots)."""
    if lam_prev is None:
        return None
    k, m = len(slot_ids), len(ids)
    out = np.zeros(len(lam_prev))
    vo_prev, vo = lam_prev[: n * k].reshape(n, k), out[: n * k].reshape(n, k)
    if 0 < m <= k and (ids >= 0).all() and (slot_ids[:m] == ids).all():
        # the same obstacles in the same slots (the usual step): slot j from slot j
        vo[:-1, :m], vo[-1, :m] = vo_prev[1:, :m], vo_prev[-1, :m]
    else:
        old_slot = {ident: j for j, ident in enumerate(slot_ids.tolist()) if ident >= 0}
        pairs = [(new, old_slot[i]) for new, i in enumerate(ids.tolist()) if i in old_slot]
        if pairs:
            new, old = np.array(pairs).T
            vo[:-1, new], vo[-1, new] = vo_prev[1:, old], vo_prev[-1, old]
    # walls (4), speeds, changes: each block of N rows one step on, its last row kept
    rest_prev, rest = lam_prev[n * k :].reshape(-1, n), out[n * k :].reshape(-1, n)
    rest[:, :-1], rest[:, -1] = rest_prev[:, 1:], rest_prev[:, -1]
    return out
