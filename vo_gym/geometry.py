"""Velocity obstacles (Fiorini & Shiller, IJRR 1998) as small vectorized functions.

Conventions (units: metres, seconds):

- robot A is a disc at ``p_a`` (2,); obstacles B are discs at ``p_b`` (H, 2), moving at
  ``v_b`` (H, 2) [m/s]; ``r`` (H,) (or a scalar) is the combined radius r_A + r_B [m].
  Obstacles are always on axis 0; a single obstacle given as (2,) is promoted to (1, 2).
- candidate velocities ``v`` of A have shape (2,) or (..., 2) [m/s]; per-obstacle results
  then have shape (H,) or (..., H).
- the relative position is ``p = p_b - p_a`` and the relative velocity ``w = v - v_b``;
  A and B are in contact at time t >= 0 when ``|p - w t| <= r`` (a graze counts).
- the collision cone CC_AB is the set of relative velocities ``w`` whose ray from the
  origin meets the disc of radius r around p; the velocity obstacle VO_B = CC_AB + v_B.
  The truncated VO^tau only counts contacts within ``t in [0, tau]``; ``tau=None`` means
  an infinite horizon. Two discs already overlapping (``|p| <= r``) are in contact at
  t = 0, so every velocity is then in their VO (truncated or not).
- a graze is contact. A relative ray tangent to the disc of radius r (closest distance
  exactly r) meets it at the tangent time: :func:`time_to_collision` returns that time
  (``time_to_collision(v=(1, 0), p_a=(0, 0), p_b=(5, 1), v_b=(0, 0), r=1)`` is 5 s),
  :func:`in_vo` holds the velocity (the VO is a closed set, also when the tangent time
  equals ``tau``), :func:`vo_value` is 0 there; discs exactly touching now (``|p| = r``)
  are in contact at 0. The walls follow the same rule (:mod:`vo_gym.walls`).
  ``tests/test_graze.py`` pins it with exact-arithmetic cases.

:func:`vo_value` also accepts CasADi ``SX``/``MX`` expressions, for use as a constraint
inside an optimal-control problem.

Static geometry:

- a static circle (x, y, radius) is an obstacle with zero velocity: its VO is the
  collision cone itself, and every function above applies with ``v_b = 0``;
- walls of an arena are half-planes: :mod:`vo_gym.walls`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

__all__ = [
    "DIRECTION_EPS",
    "REL_SPEED_SQ_EPS",
    "VALUE_EPS",
    "CollisionCone",
    "VelocityObstacle",
    "collision_cone",
    "in_vo",
    "penetration",
    "time_to_collision",
    "velocity_obstacle",
    "vo_value",
]

DIRECTION_EPS = 1e-12
"""[m] Below this centre distance the direction to B is undefined; +x is used instead."""

VALUE_EPS = 1e-4
"""[m] Smoothing of the distance norm in :func:`vo_value`: sqrt(d^2 + eps^2), C-infinity at d=0."""

REL_SPEED_SQ_EPS = 1e-6
"""[m^2/s^2] Regulariser of |w|^2 in the closest-approach time of :func:`vo_value`; only
relative speeds below ~sqrt(eps) = 1 mm/s feel it (t* stays finite at w = 0)."""


# ---------------------------------------------------------------------------------------
# Input normalisation (numpy)
# ---------------------------------------------------------------------------------------

# ``mask.any()``: the same reduction, without ndarray.any's Python wrapper
_any = functools.partial(np.logical_or.reduce, axis=None)


def _obstacle_arrays(p_b: Any, v_b: Any, r: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Obstacle positions (H,2), velocities (H,2) and combined radii (H,) as float64."""
    p_b = np.asarray(p_b, dtype=np.float64)
    if p_b.ndim < 2:  # np.atleast_2d
        p_b = p_b.reshape(1, -1)
    if p_b.ndim != 2 or p_b.shape[1] != 2:
        raise ValueError(f"p_b must have shape (H, 2) or (2,), got {p_b.shape}")
    h = p_b.shape[0]
    v_b = np.asarray(v_b, dtype=np.float64)
    if v_b.ndim < 2:
        v_b = v_b.reshape(1, -1)
    if v_b.shape not in ((h, 2), (1, 2)):
        raise ValueError(f"v_b must have shape ({h}, 2) or (2,), got {v_b.shape}")
    r = np.asarray(r, dtype=np.float64)
    if r.shape not in ((), (1,), (h,)):
        raise ValueError(f"r must be a scalar or have shape ({h},), got {r.shape}")
    if _any(r < 0.0):
        raise ValueError("r (combined radius) must be in [0, inf), got a negative value")
    if v_b.shape != (h, 2):
        v_b = np.broadcast_to(v_b, (h, 2))
    return p_b, v_b, r if r.shape == (h,) else np.broadcast_to(r, (h,))


def _point(name: str, x: Any) -> np.ndarray:
    """A single 2-D point (2,) as float64."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (2,):
        raise ValueError(f"{name} must have shape (2,), got {x.shape}")
    return x


def _velocities(v: Any) -> np.ndarray:
    """Candidate velocities (..., 2) as float64."""
    v = np.asarray(v, dtype=np.float64)
    if v.ndim == 0 or v.shape[-1] != 2:
        raise ValueError(f"v must have shape (2,) or (..., 2), got {v.shape}")
    return v


def _check_tau(tau: float | None) -> float | None:
    if tau is None:
        return None
    tau = float(tau)
    if not tau > 0.0:
        raise ValueError(f"tau must be in (0, inf] or None, got {tau!r}")
    return None if math.isinf(tau) else tau


def _relative(
    v: Any, p_a: Any, p_b: Any, v_b: Any, r: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relative position p (H,2), relative velocities w (..., H, 2) and radii r (H,)."""
    p_b, v_b, r = _obstacle_arrays(p_b, v_b, r)
    p = p_b - _point("p_a", p_a)
    w = _velocities(v)[..., None, :] - v_b
    return p, w, r


# ---------------------------------------------------------------------------------------
# Cones
# ---------------------------------------------------------------------------------------


class CollisionCone(NamedTuple):
    """Collision cones CC_AB in relative-velocity space, one per obstacle.

    Attributes:
        apex: (H, 2) zeros [m/s] (the cone of relative velocities starts at the origin).
        axis: (H, 2) unit vector from A toward B.
        half_angle: (H,) asin(r/d) [rad]; pi/2 when the discs overlap (d <= r).
        distance: (H,) centre distance d = |p_b - p_a| [m].
    """

    apex: np.ndarray
    axis: np.ndarray
    half_angle: np.ndarray
    distance: np.ndarray


def _unit_and_norm(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (H,2) along p and norms (H,); +x where |p| < DIRECTION_EPS."""
    d = np.hypot(p[:, 0], p[:, 1])
    degenerate = d < DIRECTION_EPS
    unit = p / np.where(degenerate, 1.0, d)[:, None]
    unit[degenerate] = (1.0, 0.0)
    return unit, d


def collision_cone(p_a: Any, p_b: Any, r: Any) -> CollisionCone:
    """Collision cones of A at ``p_a`` (2,) against B at ``p_b`` (H, 2), radii ``r`` [m]."""
    p_b, _, r = _obstacle_arrays(p_b, np.zeros(2), r)
    axis, d = _unit_and_norm(p_b - _point("p_a", p_a))
    overlapping = d <= r
    ratio = np.where(overlapping, 1.0, r / np.where(overlapping, 1.0, d))
    half_angle = np.arcsin(np.clip(ratio, 0.0, 1.0))
    return CollisionCone(np.zeros_like(axis), axis, half_angle, d)


def _rotate(u: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate unit vectors u (H,2) counter-clockwise by angle (H,) [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]], axis=-1)


@dataclass(frozen=True)
class VelocityObstacle:
    """Velocity obstacles VO_B = CC_AB + v_B (optionally truncated at ``tau``), one per obstacle.

    Attributes:
        apex: (H, 2) the obstacle velocity v_B [m/s].
        axis: (H, 2) unit vector from A toward B.
        half_angle: (H,) [rad], pi/2 when overlapping.
        distance: (H,) centre distance [m].
        radius: (H,) combined radius r [m].
        tau: time horizon [s], or None for the untruncated VO.
        disc_center: (H, 2) v_B + (p_b - p_a)/tau [m/s]; None without tau.
        disc_radius: (H,) r/tau [m/s]; None without tau. Velocities nearer the apex than
            this disc (its near side) only reach B after tau and are cut off.
    """

    apex: np.ndarray
    axis: np.ndarray
    half_angle: np.ndarray
    distance: np.ndarray
    radius: np.ndarray
    tau: float | None = None
    disc_center: np.ndarray | None = None
    disc_radius: np.ndarray | None = None

    @property
    def left(self) -> np.ndarray:
        """(H, 2) unit direction of the left (counter-clockwise) boundary ray."""
        return _rotate(self.axis, self.half_angle)

    @property
    def right(self) -> np.ndarray:
        """(H, 2) unit direction of the right (clockwise) boundary ray."""
        return _rotate(self.axis, -self.half_angle)

    @property
    def overlapping(self) -> np.ndarray:
        """(H,) bool, the discs already overlap: the VO is the whole velocity plane."""
        return self.distance <= self.radius

    def contains(self, v: Any) -> np.ndarray:
        """Membership of velocities ``v`` (..., 2) [m/s]: bool (..., H). See :func:`in_vo`."""
        p = self.axis * self.distance[:, None]
        return in_vo(v, np.zeros(2), p, self.apex, self.radius, self.tau)

    def polygon(self, length: float, n_arc: int = 16) -> np.ndarray:
        """Vertices (H, 2*n_arc, 2) [m/s] of each VO clipped at ``length`` from its apex.

        Counter-clockwise: ``n_arc`` points on the far arc (radius ``length`` around the
        apex, right boundary to left), then ``n_arc`` points on the near side: the apex
        (repeated) for an untruncated VO, or the near arc of the truncation disc. The far
        radius is raised to (d + r)/tau where needed so the truncation disc is inside.
        Overlapping discs give a circle of radius ``length`` around the apex (the VO is
        the whole plane). Ready for ``matplotlib.patches.Polygon(vertices[h])``.
        """
        if not length > 0.0:
            raise ValueError(f"length must be in (0, inf), got {length!r}")
        if int(n_arc) != n_arc or n_arc < 2:
            raise ValueError(f"n_arc must be an integer in [2, inf), got {n_arc!r}")
        s = np.linspace(0.0, 1.0, int(n_arc))
        heading = np.arctan2(self.axis[:, 1], self.axis[:, 0])
        far_radius = np.full_like(self.distance, float(length))
        if self.tau is not None:
            far_radius = np.maximum(far_radius, (self.distance + self.radius) / self.tau)
        far_angles = heading[:, None] + self.half_angle[:, None] * (2.0 * s - 1.0)
        far = self.apex[:, None, :] + far_radius[:, None, None] * _polar(far_angles)
        near = self._near_side(heading, s)
        verts = np.concatenate([far, near], axis=1)
        ring = _polar(2.0 * np.pi * np.linspace(0.0, 1.0, 2 * int(n_arc), endpoint=False))
        circle = self.apex[:, None, :] + float(length) * ring[None]
        return np.where(self.overlapping[:, None, None], circle, verts)

    def _near_side(self, heading: np.ndarray, s: np.ndarray) -> np.ndarray:
        """(H, n_arc, 2) near boundary: apex points, or the truncation disc's near arc."""
        if self.tau is None or self.disc_center is None or self.disc_radius is None:
            return np.broadcast_to(self.apex[:, None, :], (len(heading), len(s), 2)).copy()
        # Near arc: from the left tangent point (normal at heading + alpha + pi/2) through
        # the point facing the apex (heading + pi) to the right tangent point.
        start = heading + self.half_angle + 0.5 * np.pi
        span = np.pi - 2.0 * self.half_angle
        angles = start[:, None] + span[:, None] * s[None, :]
        return self.disc_center[:, None, :] + self.disc_radius[:, None, None] * _polar(angles)


def _polar(angles: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 2) at ``angles`` [rad]."""
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def velocity_obstacle(
    p_a: Any, p_b: Any, v_b: Any, r: Any, tau: float | None = None
) -> VelocityObstacle:
    """Velocity obstacles of A at ``p_a`` against B at ``p_b`` moving at ``v_b`` [m/s].

    The collision cone translated by ``v_b`` (apex = v_b); with ``tau`` [s] also the
    truncation disc (centre v_b + (p_b - p_a)/tau, radius r/tau) of VO^tau.
    """
    tau = _check_tau(tau)
    p_b, v_b, r = _obstacle_arrays(p_b, v_b, r)
    cone = collision_cone(p_a, p_b, r)
    apex = v_b.copy()
    if tau is None:
        return VelocityObstacle(apex, cone.axis, cone.half_angle, cone.distance, r.copy())
    center = apex + (p_b - _point("p_a", p_a)) / tau
    return VelocityObstacle(
        apex, cone.axis, cone.half_angle, cone.distance, r.copy(), tau, center, r / tau
    )


# ---------------------------------------------------------------------------------------
# Exact membership
# ---------------------------------------------------------------------------------------


def time_to_collision(v: Any, p_a: Any, p_b: Any, v_b: Any, r: Any) -> np.ndarray:
    """First contact time [s] of A moving at ``v`` with each B, shape (H,) or (..., H).

    Exact root of |p - w t|^2 = r^2: 0 if the discs already overlap, ``inf`` if the relative
    ray never comes within r (moving apart, missing, or w = 0).
    """
    p_b, v_b, r = _obstacle_arrays(p_b, v_b, r)
    p = p_b - _point("p_a", p_a)
    v = _velocities(v)
    # Component-wise (the same sums as over the last axis of length 2, without reductions)
    px, py = p[:, 0], p[:, 1]
    wx, wy = v[..., 0, None] - v_b[:, 0], v[..., 1, None] - v_b[:, 1]  # w = v - v_b
    s = px * wx + py * wy  # p.w: > 0 when closing in
    q = wx * wx + wy * wy  # |w|^2
    c = (px * px + py * py) - r * r  # |p|^2 - r^2: > 0 when apart
    disc = s * s - q * c  # quarter discriminant of q t^2 - 2 s t + c = 0
    hits = (s > 0.0) & (disc >= 0.0)
    # Smaller root c / (s + sqrt(disc)): the stable form of (s - sqrt(disc)) / q.
    # A barely-closing w (s ~ 1e-308) overflows to inf, which is the right answer.
    with np.errstate(over="ignore"):
        root = c / np.where(hits, s + np.sqrt(np.maximum(disc, 0.0)), 1.0)
    return np.where(c <= 0.0, 0.0, np.where(hits, root, np.inf))


def in_vo(
    v: Any,
    p_a: Any,
    p_b: Any,
    v_b: Any,
    r: Any,
    tau: float | None = None,
    *,
    obstacles_first: bool = False,
) -> np.ndarray:
    """Whether velocity ``v`` brings A within ``r`` of each B at some t in [0, tau].

    Exact (closed set: a graze counts). ``tau=None`` means an infinite horizon.
    Returns bool of shape (H,) or (..., H); with ``obstacles_first`` (H,) or (H, ...), the
    same values with the obstacles on axis 0 (faster to reduce over the obstacles).
    """
    tau = _check_tau(tau)
    if tau is None:
        inside = np.isfinite(time_to_collision(v, p_a, p_b, v_b, r))
        return np.moveaxis(inside, -1, 0).copy() if obstacles_first else inside
    p_b, v_b, r = _obstacle_arrays(p_b, v_b, r)
    p = p_b - _point("p_a", p_a)
    v = _velocities(v)
    px, py, bx, by = p[:, 0], p[:, 1], v_b[:, 0], v_b[:, 1]
    c = (px * px + py * py) - r * r
    vx, vy = v[..., 0], v[..., 1]
    if obstacles_first:
        column = (-1,) + (1,) * vx.ndim
        px, py, bx, by = (x.reshape(column) for x in (px, py, bx, by))
        shape, c = (p.shape[0], *vx.shape), c.reshape(column)
    else:
        vx, vy, shape = vx[..., None], vy[..., None], (*vx.shape, p.shape[0])
    return _within(vx, vy, px, py, bx, by, c, tau, shape)


def _within(
    vx: np.ndarray,
    vy: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    bx: np.ndarray,
    by: np.ndarray,
    c: np.ndarray,
    tau: float,
    shape: tuple[int, ...],
) -> np.ndarray:
    """:func:`in_vo`'s test with a finite ``tau`` [s] on arrays broadcast to ``shape``: the
    velocity (vx, vy) [m/s], the relative position (px, py) [m], the obstacle velocity
    (bx, by) [m/s] and c = |p|^2 - r^2 [m^2].

    ttc <= tau, with time_to_collision's arithmetic but without building ttc: inside when
    already overlapping (c <= 0), or when closing in (s > 0) with the smaller root
    c / (s + sqrt(disc)) within tau. A negative discriminant (no contact) gives a NaN
    root, and NaN <= tau is False, so it needs no mask of its own; the root of the other
    cases is the same quotient, bit for bit. The float steps write into four buffers.
    """
    wx = np.subtract(vx, bx, out=np.empty(shape))  # w = v - v_b
    wy = np.subtract(vy, by, out=np.empty(shape))
    s = np.multiply(px, wx, out=np.empty(shape))
    tmp = np.multiply(py, wy, out=np.empty(shape))
    s += tmp  # p.w
    q = np.multiply(wx, wx, out=wx)
    q += np.multiply(wy, wy, out=tmp)  # |w|^2
    disc = np.multiply(s, s, out=wy)
    disc -= np.multiply(q, c, out=tmp)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        np.sqrt(disc, out=disc)
        disc += s
        root = np.divide(c, disc, out=disc)
    inside = root <= tau
    inside &= s > 0.0
    overlapping = c <= 0.0
    if _any(overlapping):
        inside |= overlapping
    return inside


# ---------------------------------------------------------------------------------------
# Signed constraint value (numpy or CasADi)
# ---------------------------------------------------------------------------------------


def _is_casadi(*xs: Any) -> bool:
    return any(isinstance(x, (ca.SX, ca.MX)) for x in xs)


def vo_value(
    v: Any,
    p_rel: Any,
    v_b: Any,
    r: Any,
    tau: Any = None,
    eps: float = VALUE_EPS,
    *,
    speed_eps: float = REL_SPEED_SQ_EPS,
) -> Any:
    """Signed VO constraint value [m]: > 0 inside the (truncated) VO, 0 on it, < 0 outside.

    With w = v - v_b and p = p_rel = p_b - p_a, the closest-approach time within the horizon
    is t* = clip(p.w / (|w|^2 + speed_eps), 0, tau) and

        value = sqrt(r^2 + eps^2) - sqrt(|p - w t*|^2 + eps^2),

    about r minus the closest distance of the centres over [0, tau] (``tau=None``: no upper
    clip), exactly 0 where that distance equals r. Continuous in all arguments, smooth
    except across the clip boundaries of t*, where it is still C1 (envelope theorem: the
    derivative of the distance in t vanishes there). ``speed_eps`` [m^2/s^2] regularises
    w -> 0; it only changes the value for relative speeds near sqrt(speed_eps).

    numpy: ``v`` (2,) or (..., 2), ``p_rel`` and ``v_b`` (H, 2) or (2,), ``r`` scalar or (H,);
    returns (H,) or (..., H).
    CasADi (any argument an ``SX``/``MX``, ``tau`` included): ``v`` one velocity (2x1 or
    1x2), ``p_rel``/``v_b`` Hx2 (or a single 2-vector), ``r`` scalar or H-vector; returns an
    Hx1 expression. Numbers may be mixed with symbols.
    """
    if _is_casadi(v, p_rel, v_b, r, tau):
        return _vo_value_casadi(v, p_rel, v_b, r, tau, eps, speed_eps)
    tau = _check_tau(tau)
    p_rel, v_b, r = _obstacle_arrays(p_rel, v_b, r)
    w = _velocities(v)[..., None, :] - v_b
    s = np.sum(p_rel * w, axis=-1)
    t_star = np.maximum(s / (np.sum(w * w, axis=-1) + speed_eps), 0.0)
    if tau is not None:
        t_star = np.minimum(t_star, tau)
    gap = p_rel - w * t_star[..., None]
    return np.sqrt(r * r + eps * eps) - np.sqrt(np.sum(gap * gap, axis=-1) + eps * eps)


def _ca_rows(name: str, x: Any) -> Any:
    """A CasADi matrix with 2 columns: (n,2) stays, a 2-vector becomes a 1x2 row."""
    if not _is_casadi(x):
        x = ca.DM(np.atleast_2d(np.asarray(x, dtype=np.float64)))
    if x.shape == (2, 1):
        x = x.T
    if x.shape[1] != 2:
        raise ValueError(f"{name} must be n x 2 or a 2-vector, got shape {x.shape}")
    return x


def _ca_column(name: str, x: Any) -> Any:
    """A CasADi column vector (n,1) from a scalar, a vector or a CasADi row/column."""
    if not _is_casadi(x):
        x = ca.DM(np.atleast_1d(np.asarray(x, dtype=np.float64)))
    if x.shape[0] == 1:
        x = x.T
    if x.shape[1] != 1:
        raise ValueError(f"{name} must be a scalar or a vector, got shape {x.shape}")
    return x


def _ca_repeat(name: str, x: Any, n: int) -> Any:
    """Repeat a single row of x to n rows; x must have 1 or n rows."""
    if x.shape[0] == n:
        return x
    if x.shape[0] != 1:
        raise ValueError(f"{name} must have 1 or {n} rows, got shape {x.shape}")
    return ca.repmat(x, n, 1)


def _vo_value_casadi(
    v: Any, p_rel: Any, v_b: Any, r: Any, tau: Any, eps: float, speed_eps: float
) -> Any:
    """CasADi twin of the numpy branch of :func:`vo_value`; returns an Hx1 expression."""
    v, p_rel, v_b, r = (
        _ca_rows("v", v),
        _ca_rows("p_rel", p_rel),
        _ca_rows("v_b", v_b),
        _ca_column("r", r),
    )
    if v.shape[0] != 1:
        raise ValueError(f"v must be a single velocity (2-vector) with CasADi, got {v.shape}")
    h = max(p_rel.shape[0], v_b.shape[0], r.shape[0])
    p_rel, v_b = _ca_repeat("p_rel", p_rel, h), _ca_repeat("v_b", v_b, h)
    r = _ca_repeat("r", r, h)
    w = ca.repmat(v, h, 1) - v_b
    s = ca.sum2(p_rel * w)
    t_star = ca.fmax(s / (ca.sum2(w * w) + speed_eps), 0.0)
    if tau is not None:
        t_star = ca.fmin(t_star, tau)
    gap = p_rel - w * ca.repmat(t_star, 1, 2)
    return ca.sqrt(r * r + eps * eps) - ca.sqrt(ca.sum2(gap * gap) + eps * eps)


def penetration(
    v: Any, p_a: Any, p_b: Any, v_b: Any, r: Any, tau: float | None = None
) -> np.ndarray:
    """How far velocity ``v`` dips into each VO [m]: max(vo_value, 0), shape (H,) or (..., H).

    The combined radius minus the closest centre distance over [0, tau] when that is
    positive, 0 for velocities outside the VO: the score minimised by classic VO's
    least-penetrating fallback when every reachable velocity collides.
    """
    p_rel = np.atleast_2d(np.asarray(p_b, dtype=np.float64)) - _point("p_a", p_a)
    return np.maximum(vo_value(v, p_rel, v_b, r, tau), 0.0)
