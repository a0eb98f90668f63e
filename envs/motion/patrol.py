"""Waypoint patrol: constant-speed travel along a polyline, once or in a loop.
Units: metres, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from envs.motion.base import (
    AnalyticMotion,
    _per_obstacle,
    _readonly,
    _row_norms,
)
from vo_gym.validation import check_finite_array

# ---------------------------------------------------------------------------
# waypoint patrol
# ---------------------------------------------------------------------------


class WaypointPatrol(AnalyticMotion):
    """Piecewise-linear patrol through waypoints at constant speed.

    Obstacle i starts at arc length ``start_distance[i]`` along its route (0: at its
    first waypoint) and moves at ``speed[i]``, so at time t it has travelled
    s = start_distance + speed·t.

    - ``loop=True``: the route is closed, w_0 → … → w_{m-1} → w_0, and repeats
      (period L/speed, L the closed route's length). If the last waypoint equals the
      first, the route is already closed and no extra segment is added.
    - ``loop=False``: ping-pong, w_0 → … → w_{m-1} → … → w_0 and again (period
      2L/speed, L the open route's length); the velocity reverses at the ends.

    The position is a closed form of t: s modulo the cycle length gives the distance
    along the (for ping-pong: unfolded, out-and-back) route, and the segment is the
    one whose cumulative arc-length interval holds it (a row-wise ``searchsorted``,
    vectorised over obstacles; the current segments are cached and only searched
    again when an obstacle leaves one). The velocity is speed times the segment's
    unit direction; it jumps at the corners, where the motion has no derivative, and
    there the segment being entered is used.

    Args:
        waypoints: one (m_i, 2) array per obstacle [m], m_i >= 2, no two consecutive
            points equal.
        speed: patrol speed, scalar or (n,), in (0, inf) [m/s].
        loop: closed loop (True) or ping-pong (False).
        start_distance: initial arc length along the route, scalar or (n,), in
            [0, inf) [m].
    """

    def __init__(
        self,
        waypoints: Sequence[ArrayLike],
        speed: ArrayLike,
        loop: bool = True,
        start_distance: ArrayLike = 0.0,
    ) -> None:
        self.loop = bool(loop)
        routes = self._routes(waypoints, self.loop)
        n = len(routes)
        self.speed = _per_obstacle("speed", speed, n, 0.0, low_open=True)
        self.start_distance = _per_obstacle("start_distance", start_distance, n, 0.0)
        n_seg = max(len(r) - 1 for r in routes)
        seg_start = np.zeros((n, n_seg, 2))  # first point of each segment [m]
        seg_unit = np.zeros((n, n_seg, 2))  # unit direction of each segment
        seg_s0 = np.full((n, n_seg), math.inf)  # arc length where each segment starts [m]
        seg_s1 = np.full((n, n_seg), math.inf)  # ... and ends; inf for the last one [m]
        cycle = np.empty(n)  # arc length of one full cycle [m]
        for i, pts in enumerate(routes):
            d = np.diff(pts, axis=0)
            seg_len = _row_norms(d)
            k = len(seg_len)
            cum = np.concatenate(([0.0], np.cumsum(seg_len)))
            seg_start[i, :k] = pts[:-1]
            seg_unit[i, :k] = d / seg_len[:, None]
            seg_s0[i, :k] = cum[:-1]
            seg_s1[i, : k - 1] = cum[1:-1]
            cycle[i] = cum[-1]
        self._n_seg = n_seg
        self._seg_start = _readonly(seg_start.reshape(n * n_seg, 2))
        self._seg_unit = _readonly(seg_unit.reshape(n * n_seg, 2))
        self._seg_s0 = _readonly(seg_s0.reshape(n * n_seg))
        self._seg_s1 = _readonly(seg_s1.reshape(n * n_seg))
        self._breaks = _readonly(seg_s0[:, 1:].copy())  # interior breakpoints, inf-padded
        self._row_offset = _readonly(np.arange(n) * n_seg)
        self._cycle = _readonly(cycle)
        self._length = _readonly(cycle if self.loop else 0.5 * cycle)
        # per-obstacle scalars repeated over both columns: no broadcasting when stepping
        self._speed2 = _readonly(np.repeat(self.speed[:, None], 2, axis=1))
        self._s_init2 = _readonly(np.repeat(self.start_distance[:, None], 2, axis=1))
        self._cycle2 = _readonly(np.repeat(cycle[:, None], 2, axis=1))
        self._max_speed = float(self.speed.max())
        self._locate(np.remainder(self.start_distance, cycle))
        self._init_state()

    @staticmethod
    def _routes(waypoints: Sequence[ArrayLike], loop: bool) -> list[np.ndarray]:
        """Per obstacle, the polyline walked in one cycle (closed, or out and back)."""
        if isinstance(waypoints, np.ndarray) and waypoints.ndim == 2:
            raise ValueError(
                "waypoints must be a list of (m_i, 2) arrays, one per obstacle, "
                f"got a single array of shape {waypoints.shape}"
            )
        routes = []
        for i, w in enumerate(waypoints):
            pts = check_finite_array(f"waypoints[{i}]", w, (None, 2))
            if pts.shape[0] < 2:
                raise ValueError(
                    f"waypoints[{i}] must hold at least 2 points, got shape {pts.shape}"
                )
            same = np.all(pts[1:] == pts[:-1], axis=1)
            if same.any():
                j = int(np.flatnonzero(same)[0])
                raise ValueError(
                    f"waypoints[{i}] has a zero-length segment: points {j} and {j + 1} "
                    f"are both {pts[j].tolist()}"
                )
            if loop:
                if np.any(pts[-1] != pts[0]):
                    pts = np.vstack((pts, pts[:1]))
                elif pts.shape[0] == 2:
                    raise ValueError(
                        f"waypoints[{i}] is a closed loop of a single point {pts[0].tolist()}"
                    )
            else:
                pts = np.vstack((pts, pts[-2::-1]))  # out and back
            routes.append(pts)
        if not routes:
            raise ValueError("waypoints must hold at least one route, got an empty sequence")
        return routes

    def _locate(self, s: np.ndarray) -> None:
        """Find each obstacle's segment for arc lengths ``s`` (n,) in [0, cycle) and cache it."""
        seg = np.count_nonzero(self._breaks <= s[:, None], axis=1)
        flat = self._row_offset + seg
        unit = self._seg_unit.take(flat, axis=0)
        self._cur_start = self._seg_start.take(flat, axis=0)
        self._cur_unit = unit
        self._cur_vel = _readonly(unit * self._speed2)
        self._cur_s0 = np.repeat(self._seg_s0.take(flat)[:, None], 2, axis=1)
        self._cur_s1 = np.repeat(self._seg_s1.take(flat)[:, None], 2, axis=1)

    @property
    def route_length(self) -> np.ndarray:
        """Length of each route (n,) [m]: the closed route (loop) or one way (ping-pong)."""
        return self._length

    @property
    def period(self) -> np.ndarray:
        """Time of one full cycle (n,) [s]: L/speed (loop) or 2L/speed (ping-pong)."""
        return self._cycle / self.speed

    @property
    def max_speed(self) -> float:
        """Largest patrol speed [m/s]."""
        return self._max_speed

    def _state_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s = np.remainder(self._s_init2 + self._speed2 * t, self._cycle2)  # both columns equal
        if np.count_nonzero(s < self._cur_s0) or np.count_nonzero(s >= self._cur_s1):
            self._locate(s[:, 0])
        pos = self._cur_start + self._cur_unit * (s - self._cur_s0)
        return pos, self._cur_vel
