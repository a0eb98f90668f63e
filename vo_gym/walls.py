"""Static velocity obstacles of walls: the half-planes around an axis-aligned arena.

A wall is a half-plane {x : n . x >= b} (unit normal ``n`` pointing into the wall, offset
``b`` [m]); :func:`arena_walls` gives the four walls of an axis-aligned arena. A robot
disc of radius r at ``p_a`` moving at ``v`` touches the wall at time t when
n . (p_a + v t) + r >= b; the truncated static VO of the wall is the set of velocities
that touch it at some t in [0, tau] (a graze counts): :func:`in_wall_vo`, with the
signed value :func:`wall_vo_value` (the disc's deepest reach past the wall line within
tau [m], > 0 inside, 0 on the boundary). Static circles need nothing of their own: they
are obstacles with zero velocity for :mod:`vo_gym.geometry`.
"""

from __future__ import annotations

import math
from functools import lru_cache, partial
from typing import Any

import numpy as np

from vo_gym.geometry import _check_tau, _point, _velocities

__all__ = ["arena_walls", "in_wall_vo", "wall_vo_value"]

# ``mask.any()``, ``mask.all()``: the same reductions, without ndarray's Python wrappers
_any = partial(np.logical_or.reduce, axis=None)
_all = partial(np.logical_and.reduce, axis=None)


def arena_walls(bounds: Any) -> tuple[np.ndarray, np.ndarray]:
    """The walls of the axis-aligned arena ``bounds`` = (xmin, ymin, xmax, ymax) [m].

    Returns unit normals (W, 2), pointing out of the arena into each wall, and offsets
    (W,) [m]: wall i is {x : normals[i] . x >= offsets[i]}. Order xmax, ymax, xmin, ymin;
    infinite bounds (no wall on that side) are left out, so W <= 4. The arrays are
    read-only (shared between calls with the same bounds).
    """
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (4,) or _any(np.isnan(b)):
        raise ValueError(f"bounds must be (xmin, ymin, xmax, ymax) without NaN, got {b!r}")
    return _arena_walls(b.tobytes())  # bytes: keeps -0.0 apart from 0.0


@lru_cache(maxsize=64)
def _arena_walls(key: bytes) -> tuple[np.ndarray, np.ndarray]:
    """:func:`arena_walls` of the bounds whose float64 bytes are ``key``, cached: an arena
    rarely changes."""
    b = np.frombuffer(key, dtype=np.float64)
    xmin, ymin, xmax, ymax = b
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"bounds must have xmin < xmax and ymin < ymax, got {b.tolist()}")
    normals = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    offsets = np.array([xmax, ymax, -xmin, -ymin])
    finite = np.isfinite(offsets)
    normals, offsets = normals[finite], offsets[finite]
    normals.flags.writeable = offsets.flags.writeable = False
    return normals, offsets


def _walls(normals: Any, offsets: Any) -> tuple[np.ndarray, np.ndarray]:
    n = np.asarray(normals, dtype=np.float64)
    if n.ndim < 2:  # np.atleast_2d
        n = n.reshape(1, -1)
    b = np.asarray(offsets, dtype=np.float64)
    if b.ndim == 0:  # np.atleast_1d
        b = b.reshape(1)
    if n.ndim != 2 or n.shape[1] != 2 or b.shape != (n.shape[0],):
        raise ValueError(f"normals must be (W, 2) and offsets (W,), got {n.shape}, {b.shape}")
    # a finite sum has finite terms; one that overflows takes the element-wise check
    if not math.isfinite(sum(b.tolist())) and not _all(np.isfinite(b)):
        raise ValueError("wall offsets must be finite (leave missing walls out)")
    return n, b


def wall_vo_value(
    v: Any, p_a: Any, normals: Any, offsets: Any, r: float, tau: float | None = None
) -> np.ndarray:
    """Signed static-VO value of walls [m]: how far the robot disc reaches past each wall
    line within [0, tau], shape (W,) or (..., W).

    value = n . p_a + r - b + max(n . v, 0) * tau: > 0 when velocity ``v`` (..., 2) [m/s]
    brings the disc of radius ``r`` [m] at ``p_a`` into the wall within ``tau`` [s], 0 on
    a graze, < 0 (the remaining gap) when it does not. With ``tau=None`` (infinite
    horizon) any velocity toward a wall gives +inf.
    """
    tau = _check_tau(tau)
    n, b = _walls(normals, offsets)
    r = float(r)
    if not r >= 0.0:
        raise ValueError(f"r (robot radius) must be in [0, inf), got {r!r}")
    now = n @ _point("p_a", p_a) + r - b  # (W,): > 0 when already overlapping
    toward = _velocities(v) @ n.T  # (..., W): speed toward each wall [m/s]
    if tau is None:
        return np.where(toward > 0.0, np.inf, now + 0.0 * toward)
    # now + max(toward, 0) * tau, in place (the sum's operands swapped: the same bits)
    value = np.maximum(toward, 0.0, out=toward)
    value *= tau
    value += now
    return value


def in_wall_vo(
    v: Any, p_a: Any, normals: Any, offsets: Any, r: float, tau: float | None = None
) -> np.ndarray:
    """Whether velocity ``v`` (..., 2) [m/s] brings the robot disc (radius ``r`` [m], at
    ``p_a``) onto each wall within [0, tau] [s]: bool (W,) or (..., W).

    Exact (closed set: a graze counts); ``tau=None`` means an infinite horizon. A disc
    already touching a wall is in its VO for every velocity.
    """
    return wall_vo_value(v, p_a, normals, offsets, r, tau) >= 0.0
