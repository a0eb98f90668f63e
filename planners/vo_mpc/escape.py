"""Whether a first velocity leaves the robot a way out: VO-MPC's escape test.

A first velocity v₁ takes the robot to p₁ = p₀ + v₁·Δt. It *has an escape* if from
(p₁, v₁) at least one evasive manoeuvre keeps the robot clear of every measured obstacle
(each moving on at its measured velocity), of the static circles and inside the walls,
for a horizon. The manoeuvres head for a constant target velocity — stop, or one of
:data:`ESCAPE_DIRECTIONS` directions at the speeds :data:`ESCAPE_SPEED_FRACTIONS` of the
top speed — changing the velocity by at most ``max_change`` per step (the point model's
acceleration disc). Clearance is tested on every step's straight segment, at its closest
approach, not only at the step's ends.

This is the notion of an inevitable collision state (Fraichard and Asama, 2004) under a
constant-velocity forecast and a finite set of manoeuvres: a first velocity without an
escape commits the robot to a contact unless the obstacles turn away. The point model
stands in for the GBM here: it turns more slowly than the GBM at speed and starts
sideways faster from rest. Units: metres, seconds, m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ESCAPE_DIRECTIONS",
    "ESCAPE_SPEED_FRACTIONS",
    "EscapeScene",
    "escape_gaps",
    "escape_targets",
    "has_escape",
]

ESCAPE_DIRECTIONS = 16
"""Directions of the manoeuvres' target velocities [-]."""
ESCAPE_SPEED_FRACTIONS = (0.5, 1.0)
"""Speeds of the manoeuvres' target velocities, as fractions of the top speed [-]."""


def escape_targets(max_speed: float) -> np.ndarray:
    """The manoeuvres' target velocities (1 + 2·16, 2) [m/s]: stop, then the rings."""
    theta = np.arange(ESCAPE_DIRECTIONS) * (2.0 * math.pi / ESCAPE_DIRECTIONS)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    rings = [f * max_speed * ring for f in ESCAPE_SPEED_FRACTIONS]
    return np.concatenate([np.zeros((1, 2)), *rings])


def _manoeuvres(
    first: np.ndarray, targets: np.ndarray, max_change: float, steps: int
) -> np.ndarray:
    """Velocities (C, U, steps, 2) [m/s] of every candidate first velocity ``first``
    (C, 2) followed by ``steps`` - 1 steps toward each target (U, 2), each step's change
    at most ``max_change``; step 0 is the first velocity itself."""
    c, u = first.shape[0], targets.shape[0]
    out = np.empty((c, u, steps, 2))
    v = np.broadcast_to(first[:, None, :], (c, u, 2)).copy()
    out[:, :, 0] = v
    for k in range(1, steps):
        change = targets[None] - v
        size = np.hypot(change[..., 0], change[..., 1])
        scale = np.minimum(1.0, max_change / np.maximum(size, 1e-12))
        v = v + change * scale[..., None]
        out[:, :, k] = v
    return out


@dataclass(frozen=True)
class EscapeScene:
    """How the robot may move and what an escape must keep clear of.

    Attributes:
        position: (2,) the robot's position now [m].
        dt: the control period [s], > 0.
        max_speed: the top speed [m/s] (the targets' rings).
        max_change: the largest velocity change in one step [m/s].
        horizon: how long an escape must stay clear, from now [s] (at least one step).
        obstacle_positions, obstacle_velocities: (P, 2) measured now [m, m/s]; static
            circles enter with zero velocity.
        combined_radii: (P,) each obstacle's radius plus the robot's (and any margin) [m].
        inner_bounds: (xmin, ymin, xmax, ymax) the box the robot's centre must stay in
            (the walls less its radius) [m], or None.
    """

    position: np.ndarray
    dt: float
    max_speed: float
    max_change: float
    horizon: float
    obstacle_positions: np.ndarray
    obstacle_velocities: np.ndarray
    combined_radii: np.ndarray
    inner_bounds: np.ndarray | None = None


def escape_gaps(first: np.ndarray, scene: EscapeScene) -> np.ndarray:
    """Each manoeuvre's smallest gap to the obstacles after each candidate first velocity
    ``first`` (C, 2) [m/s] in ``scene``: (C, U) [m], the surface gap at the closest
    approach over the horizon (+inf with no obstacle), -inf for a manoeuvre that leaves
    ``scene.inner_bounds``."""
    first = np.asarray(first, dtype=np.float64).reshape(-1, 2)
    dt, position = scene.dt, scene.position
    steps = max(1, math.ceil(scene.horizon / dt - 1e-9))
    targets = escape_targets(scene.max_speed)
    vel = _manoeuvres(first, targets, scene.max_change, steps)  # (C, U, S, 2)
    ends = position + dt * np.cumsum(vel, axis=2)  # robot at the end of each step
    starts = np.concatenate(
        [np.broadcast_to(position, (*ends.shape[:2], 1, 2)), ends[:, :, :-1]], axis=2
    )
    gaps = np.full(ends.shape[:2], np.inf)  # (C, U)
    pos = np.asarray(scene.obstacle_positions, dtype=np.float64).reshape(-1, 2)
    if pos.shape[0]:
        w = np.asarray(scene.obstacle_velocities, dtype=np.float64).reshape(-1, 2)
        radii = np.asarray(scene.combined_radii, dtype=np.float64).reshape(-1)
        k = np.arange(steps + 1)[:, None, None] * dt  # (S+1, 1, 1)
        obstacles = pos[None] + w[None] * k  # (S+1, P, 2) at the step boundaries
        a = starts[:, :, :, None, :] - obstacles[None, None, :-1]  # (C, U, S, P, 2)
        b = ends[:, :, :, None, :] - obstacles[None, None, 1:]
        d = b - a  # the relative motion over the step, a straight segment
        dd = np.einsum("...i,...i->...", d, d)
        t = np.clip(-np.einsum("...i,...i->...", a, d) / np.maximum(dd, 1e-18), 0.0, 1.0)
        closest = a + t[..., None] * d
        gap = np.hypot(closest[..., 0], closest[..., 1]) - radii
        gaps = gap.min(axis=(2, 3))
    if scene.inner_bounds is not None:
        x0, y0, x1, y1 = scene.inner_bounds
        inside = (ends[..., 0] >= x0) & (ends[..., 0] <= x1)
        inside &= (ends[..., 1] >= y0) & (ends[..., 1] <= y1)
        gaps = np.where(inside.all(axis=2), gaps, -np.inf)  # a box is convex: ends suffice
    return gaps


def has_escape(first: np.ndarray, scene: EscapeScene) -> np.ndarray:
    """Whether each candidate first velocity ``first`` (C, 2) [m/s] has an escape in
    ``scene`` (see the module docstring): (C,) bool."""
    return (escape_gaps(first, scene) > 0.0).any(axis=1)
