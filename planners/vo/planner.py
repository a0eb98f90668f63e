"""The classic Velocity Obstacle planner (Fiorini & Shiller, IJRR 1998).

One step of the method, as in the paper:

1. **Reachable velocities RV**: the disc of radius ``accel_limit_scale * max_accel * dt``
   [m/s] around the measured velocity, intersected with the speed disc
   ``|v| <= max_speed``. It is sampled on a polar grid (``grid_rings`` rings of
   ``grid_angles`` points, odd rings staggered by half a step; grid points beyond top
   speed are pulled radially onto the speed circle, which keeps them reachable), plus
   three points that matter: the current velocity, the braking velocity (the reachable
   velocity closest to zero) and the reachable velocity closest to the ideal velocity.
   With ``robot_model="gbm"`` RV is instead the GBM's exact one-step reachable set from
   the observed wheel state (:mod:`vo_gym.reachable`), with the same three rows first.
   For a holonomic robot (``spec.kinematics == "holonomic"``) RV is the whole speed disc
   (:class:`vo_gym.reachable.HolonomicReach`), sampled on the same polar grid about the
   origin; ``robot_model="gbm"`` is refused there (the robot has no wheels to model).
2. **Reachable avoidance velocities RAV** = RV minus the union of the truncated velocity
   obstacles VO^tau of all observed obstacles, with combined radius robot radius +
   obstacle radius + ``safety_margin``, and of the static geometry the observation
   carries: static circles are obstacles at rest, and each wall of the arena
   (``Observation.bounds``) removes the velocities that bring the robot disc (radius +
   margin) onto it within tau. Membership is exact (:func:`vo_gym.geometry.in_vo`,
   :func:`vo_gym.walls.in_wall_vo`), evaluated for all candidates against all
   obstacles at once (an (M, H) array).
3. **Heuristic** picking one velocity from RAV: ``"opt"`` (closest to the ideal
   velocity), ``"tg"``, ``"mv"``, ``"mv+tg"`` or ``"st"``, described in
   :mod:`planners.vo.heuristics`. Without a goal direction (``v_ideal = 0``, at the goal)
   every heuristic is ``"opt"``.
4. **Empty RAV**: every reachable velocity is in some VO. The least-penetrating velocity
   is taken: minimise the worst :func:`vo_value` over obstacles and walls
   (:func:`vo_gym.walls.wall_vo_value`; about the combined radius minus the
   closest approach within tau [m]), ties (within
   :data:`PENETRATION_TOL`) broken by the sum of the positive values over obstacles, then
   toward the braking velocity. If that does not improve on braking (the braking
   velocity is as good on both keys), brake. The planner counts the first case as the
   fallback ``"empty_rav"`` and the second as ``"empty_rav_brake"``.

:func:`select_velocity` is the whole step as a pure function, for planners (VO-MPC)
that need a VO fallback without building a :class:`VOPlanner`.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.base import PlanDebug, Planner, ideal_velocity
from planners.vo.heuristics import (
    HEURISTICS,
    PENETRATION_TOL,
    SCORE_TOL,
    SPEED_EPS,
    Obstacles,
    least_penetrating,
    norm,
    pick,
)
from vo_gym.geometry import (
    in_vo,
    velocity_obstacle,
    vo_value,
)
from vo_gym.interface import ControlSpec, Observation
from vo_gym.reachable import (
    PLANNING_MODELS,
    HolonomicReach,
    TranslationReach,
    observed_reach,
)
from vo_gym.validation import check_choice, check_int, check_real, replace_fields
from vo_gym.walls import arena_walls, in_wall_vo, wall_vo_value

__all__ = [
    "FALLBACK_EMPTY_RAV",
    "FALLBACK_EMPTY_RAV_BRAKE",
    "HEURISTICS",
    "PENETRATION_TOL",
    "SCORE_TOL",
    "VOConfig",
    "VOPlanner",
    "VOSelection",
    "check_robot_model",
    "in_any_vo",
    "reachable_velocities",
    "select_velocity",
    "vo_penetration",
]

FALLBACK_EMPTY_RAV = "empty_rav"
"""Fallback name: RAV empty, the least-penetrating velocity was taken."""

FALLBACK_EMPTY_RAV_BRAKE = "empty_rav_brake"
"""Fallback name: RAV empty and nothing penetrates less than braking, so the robot brakes."""


@dataclass(frozen=True)
class VOConfig:
    """Options of the VO planner, validated at construction.

    Attributes:
        heuristic: how a velocity is picked from RAV, one of :data:`HEURISTICS`.
        tau: truncation horizon of the velocity obstacles [s], in (0, inf]; ``inf``
            means untruncated VOs.
        grid_rings: number of rings of the polar grid over the reachable disc [-].
        grid_angles: number of points per ring of that grid [-].
        safety_margin: added to robot radius + obstacle radius [m].
        mv_angle: alpha, the half-width of MV's window around the goal direction [rad].
        accel_limit_scale: fraction of ``max_accel`` assumed available in every
            direction [-], in (0, 1]; below 1 is conservative for a GBM that has to steer
            its wheels before accelerating sideways. Used by ``robot_model="point"`` only.
        robot_model: the robot model RV is built from, one of
            :data:`vo_gym.reachable.PLANNING_MODELS`: ``"point"`` (the disc above) or
            ``"gbm"`` (the GBM's exact one-step reachable set from the observed wheel
            state, :class:`vo_gym.reachable.TranslationReach`, sampled on a polar grid of
            ``grid_rings`` signed wheel speeds by ``grid_angles`` wheel angles).
    """

    heuristic: str = "opt"
    tau: float = 3.0
    grid_rings: int = 6
    grid_angles: int = 24
    safety_margin: float = 0.1
    mv_angle: float = math.pi / 6.0
    accel_limit_scale: float = 1.0
    robot_model: str = "point"

    def __post_init__(self) -> None:
        check_choice("VOConfig.heuristic", self.heuristic, HEURISTICS)
        check_choice("VOConfig.robot_model", self.robot_model, PLANNING_MODELS)
        tau = check_real("VOConfig.tau", self.tau, 0.0, math.inf, low_open=True)
        object.__setattr__(self, "tau", tau)
        object.__setattr__(
            self, "grid_rings", check_int("VOConfig.grid_rings", self.grid_rings, 1, 200)
        )
        object.__setattr__(
            self, "grid_angles", check_int("VOConfig.grid_angles", self.grid_angles, 3, 3600)
        )
        margin = check_real(
            "VOConfig.safety_margin", self.safety_margin, 0.0, math.inf, high_open=True
        )
        object.__setattr__(self, "safety_margin", margin)
        object.__setattr__(
            self,
            "mv_angle",
            check_real("VOConfig.mv_angle", self.mv_angle, 0.0, math.pi, low_open=True),
        )
        object.__setattr__(
            self,
            "accel_limit_scale",
            check_real(
                "VOConfig.accel_limit_scale", self.accel_limit_scale, 0.0, 1.0, low_open=True
            ),
        )

    @property
    def horizon(self) -> float | None:
        """``tau`` as :mod:`vo_gym.geometry` takes it: None for an infinite horizon [s]."""
        return None if math.isinf(self.tau) else self.tau

    @classmethod
    def from_options(cls, base: VOConfig | None = None, **options: Any) -> VOConfig:
        """``base`` (default :class:`VOConfig()`) with ``options`` replaced, names checked."""
        return replace_fields(base if base is not None else cls(), options, "VO")


@dataclass(frozen=True)
class VOSelection:
    """The outcome of one VO step.

    Attributes:
        velocity: the chosen world-frame velocity (2,) [m/s].
        rule: what picked it: a heuristic name, ``"least_penetrating"`` or ``"brake"``.
        fallback: ``""``, :data:`FALLBACK_EMPTY_RAV` or :data:`FALLBACK_EMPTY_RAV_BRAKE`.
        candidates: the sampled reachable velocities (M, 2) [m/s]; rows 0, 1, 2 are the
            current (speed-limited) velocity, the braking velocity and the reachable
            velocity closest to the ideal one.
        free: (M,) bool, the candidate is outside every VO^tau (it is in RAV).
        index: row of ``candidates`` that was chosen.
        penetration: the chosen velocity's worst VO value over obstacles [m] if RAV was
            empty, else 0.
    """

    velocity: np.ndarray
    rule: str
    fallback: str
    candidates: np.ndarray
    free: np.ndarray
    index: int
    penetration: float = 0.0

    @property
    def rav_empty(self) -> bool:
        """True when no candidate was outside every VO."""
        return not bool(self.free.any())


# ---------------------------------------------------------------------------------------
# Reachable velocities
# ---------------------------------------------------------------------------------------


def check_robot_model(spec: ControlSpec, robot_model: str, owner: str) -> None:
    """Refuse a planning model the spec's robot does not have: ``robot_model="gbm"`` on a
    holonomic robot would plan for wheel limits that the driven robot does not obey.

    Raises:
        ValueError: naming ``owner``'s ``robot_model`` and the accepted value.
    """
    if spec.kinematics == "holonomic" and robot_model == "gbm":
        raise ValueError(
            f"{owner}.robot_model='gbm' plans for the GBM's wheels, but the spec's robot is "
            "holonomic (spec.kinematics='holonomic': any velocity of the speed disc each "
            "step); use robot_model='point', which reads that from the spec"
        )


@functools.lru_cache(maxsize=16)
def _unit_polar_grid(rings: int, angles: int) -> np.ndarray:
    """Points (rings*angles, 2) of the unit disc on rings at radii k/rings, k = 1..rings.

    Odd rings are rotated by half an angular step so the rays do not line up.
    """
    radius = np.arange(1, rings + 1, dtype=np.float64) / rings
    phase = 0.5 * (np.arange(rings) % 2)
    theta = (np.arange(angles)[None, :] + phase[:, None]) * (2.0 * math.pi / angles)
    grid = radius[:, None, None] * np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    grid = grid.reshape(-1, 2)
    grid.setflags(write=False)
    return grid


# ``mask.any(axis=...)``: the same reductions, without ndarray.any's Python wrapper
_any_row = functools.partial(np.logical_or.reduce, axis=1)
_any_column = functools.partial(np.logical_or.reduce, axis=0)
_any = functools.partial(np.logical_or.reduce, axis=None)


def _any_wall(inside: np.ndarray) -> np.ndarray:
    """``inside.any(axis=1)`` of an (M, W) bool array; with the W = 4 walls of a closed
    arena, each row's four bytes read as one uint32 (non-zero iff a byte is True)."""
    if inside.shape[1:] == (4,) and inside.flags.c_contiguous:
        return inside.view(np.uint32).reshape(-1) != 0
    return _any_row(inside)


_ORIGIN = np.zeros(2)
_ORIGIN.setflags(write=False)


def _limit_speed(v: np.ndarray, v_max: float) -> np.ndarray:
    """Pull velocities (..., 2) beyond ``v_max`` radially onto the speed circle [m/s], in
    place; returns ``v``."""
    scale = np.asarray(norm(v))  # then, in place: min(1, v_max / max(speed, SPEED_EPS))
    np.maximum(scale, SPEED_EPS, out=scale)
    np.divide(v_max, scale, out=scale)
    np.minimum(scale, 1.0, out=scale)
    v *= scale[..., None]
    return v


def _limit_speed_xy(vx: float, vy: float, v_max: float) -> tuple[float, float]:
    """:func:`_limit_speed` of one velocity (vx, vy) [m/s] in plain floats, bit for bit
    (NaN stays NaN, as with numpy's maximum and minimum)."""
    scale = math.sqrt(vx * vx + vy * vy)
    if scale < SPEED_EPS:
        scale = SPEED_EPS
    scale = v_max / scale
    if scale > 1.0:
        scale = 1.0
    return vx * scale, vy * scale


@functools.lru_cache(maxsize=16)
def _polar_grid(rings: int, angles: int, radius: float) -> np.ndarray:
    """:func:`_unit_polar_grid` scaled by ``radius`` [m/s] (cached: the radius is the
    reach, fixed for a planner, unless the robot is slower than it)."""
    grid = radius * _unit_polar_grid(rings, angles)
    grid.setflags(write=False)
    return grid


def _closest_reachable(
    x: tuple[float, float], v0: tuple[float, float], reach: float, v_max: float
) -> tuple[float, float]:
    """The point of {|v - v0| <= reach} ∩ {|v| <= v_max} closest to ``x`` [m/s].

    ``v0`` must lie in the speed disc. Cases: x itself if feasible; else its projection on
    one disc if that lies in the other; else a corner where the two circles cross. Plain
    floats, each step the arithmetic of the 2-vector form it replaced.
    """
    xx, xy = x
    v0x, v0y = v0
    slack = 1e-12 * (1.0 + v_max + reach)
    d0x, d0y = xx - v0x, xy - v0y
    dist0 = math.hypot(d0x, d0y)
    speed = math.hypot(xx, xy)
    in_reach, in_speed = dist0 <= reach + slack, speed <= v_max + slack
    if in_reach and in_speed:
        return xx, xy
    if not in_reach:
        k = reach / dist0
        on_x, on_y = v0x + d0x * k, v0y + d0y * k
        if math.hypot(on_x, on_y) <= v_max + slack:
            return _limit_speed_xy(on_x, on_y, v_max)
    if not in_speed:
        k = v_max / speed
        on_x, on_y = xx * k, xy * k
        if math.hypot(on_x - v0x, on_y - v0y) <= reach + slack:
            return on_x, on_y
    # The closest point is one of the two crossings of |v| = v_max and |v - v0| = reach.
    d = math.hypot(v0x, v0y)
    ux, uy = v0x / d, v0y / d
    a = (v_max * v_max - reach * reach + d * d) / (2.0 * d)
    h = math.sqrt(max(v_max * v_max - a * a, 0.0))
    corners = [(a * ux + sign * -uy, a * uy + sign * ux) for sign in (h, -h)]
    gaps = [math.sqrt((cx - xx) * (cx - xx) + (cy - xy) * (cy - xy)) for cx, cy in corners]
    # np.argmin's choice: the first NaN, else the first minimum
    first = 0 if math.isnan(gaps[0]) else int(math.isnan(gaps[1]) or gaps[1] < gaps[0])
    return _limit_speed_xy(*corners[first], v_max)


def reachable_velocities(
    velocity: np.ndarray,
    ideal: np.ndarray,
    reach: float,
    max_speed: float,
    rings: int = 6,
    angles: int = 24,
) -> np.ndarray:
    """Sampled reachable velocities (3 + rings*angles, 2) [m/s].

    Rows 0, 1, 2: the current velocity (limited to ``max_speed``), the braking velocity
    and the reachable velocity closest to ``ideal``; then the polar grid over the disc
    of radius ``reach`` [m/s] around the current velocity, with points beyond
    ``max_speed`` [m/s] pulled radially onto the speed circle (still within ``reach``).
    """
    vx, vy = np.asarray(velocity, dtype=np.float64).reshape(2).tolist()
    v0 = _limit_speed_xy(vx, vy, max_speed)
    speed0 = math.hypot(*v0)
    out = np.empty((3 + rings * angles, 2))
    out[0] = v0
    if speed0 <= reach:
        out[1] = 0.0
    else:  # braking
        k = 1.0 - reach / speed0
        out[1] = v0[0] * k, v0[1] * k
    x = np.asarray(ideal, dtype=np.float64).reshape(2).tolist()
    out[2] = _closest_reachable((x[0], x[1]), v0, reach, max_speed)
    # Beyond |v0| + max_speed the reachable disc has no point of the speed disc.
    radius = min(reach, speed0 + max_speed)
    _limit_speed(np.add(out[0], _polar_grid(rings, angles, radius), out=out[3:]), max_speed)
    return out


# ---------------------------------------------------------------------------------------
# One VO step
# ---------------------------------------------------------------------------------------


def _obstacle_set(
    spec: ControlSpec,
    rel_positions: np.ndarray,
    obstacle_velocities: np.ndarray,
    obstacle_radii: np.ndarray,
    cfg: VOConfig,
    position: np.ndarray | None,
    bounds: np.ndarray | None,
    static_circles: np.ndarray | None,
) -> tuple[Obstacles, Any, np.ndarray | None]:
    """The obstacles of one VO step (moving ones, then static circles at rest, combined
    radii with ``spec.radius + cfg.safety_margin``), the arena's walls (or None) and the
    robot position (2,) [m] (None when neither walls nor static circles are given)."""
    rel = np.asarray(rel_positions, dtype=np.float64).reshape(-1, 2)
    vel = np.asarray(obstacle_velocities, dtype=np.float64).reshape(-1, 2)
    radii = np.asarray(obstacle_radii, dtype=np.float64).reshape(-1)
    if not rel.shape[0] == vel.shape[0] == radii.shape[0]:
        raise ValueError(
            "rel_positions (H, 2), obstacle_velocities (H, 2) and obstacle_radii (H,) must "
            f"agree on H, got {rel.shape}, {vel.shape}, {radii.shape}"
        )
    if bounds is not None or static_circles is not None:
        if position is None:
            raise ValueError("position (2,) [m] is needed with bounds or static_circles")
        position = np.asarray(position, dtype=np.float64).reshape(2)
    walls = arena_walls(bounds) if bounds is not None else None
    if walls is not None and walls[1].size == 0:
        walls = None
    if static_circles is not None:
        circles = np.asarray(static_circles, dtype=np.float64).reshape(-1, 3)
        if circles.shape[0]:  # static circles: obstacles at rest, after the moving ones
            rel = np.concatenate([rel, circles[:, :2] - position])
            vel = np.concatenate([vel, np.zeros((circles.shape[0], 2))])
            radii = np.concatenate([radii, circles[:, 2]])
    return Obstacles(rel, vel, radii + (spec.radius + cfg.safety_margin)), walls, position


def _queries(
    spec: ControlSpec,
    velocities: np.ndarray,
    rel_positions: np.ndarray,
    obstacle_velocities: np.ndarray,
    obstacle_radii: np.ndarray,
    config: VOConfig | None,
    position: np.ndarray | None,
    bounds: np.ndarray | None,
    static_circles: np.ndarray | None,
) -> tuple[VOConfig, Obstacles, tuple[Any, ...] | None, np.ndarray]:
    """What :func:`in_any_vo` and :func:`vo_penetration` test ``velocities`` against: the
    config, the obstacle set, the walls' arguments of :func:`vo_gym.walls.in_wall_vo`
    (or None) and the velocities as (M, 2) float64."""
    cfg = config if config is not None else VOConfig()
    obstacles, walls, position = _obstacle_set(
        spec,
        rel_positions,
        obstacle_velocities,
        obstacle_radii,
        cfg,
        position,
        bounds,
        static_circles,
    )
    wall_args = None
    if walls is not None:
        wall_args = (position, *walls, spec.radius + cfg.safety_margin, cfg.horizon)
    return cfg, obstacles, wall_args, np.asarray(velocities, dtype=np.float64).reshape(-1, 2)


def in_any_vo(
    spec: ControlSpec,
    velocities: np.ndarray,
    rel_positions: np.ndarray,
    obstacle_velocities: np.ndarray,
    obstacle_radii: np.ndarray,
    config: VOConfig | None = None,
    *,
    position: np.ndarray | None = None,
    bounds: np.ndarray | None = None,
    static_circles: np.ndarray | None = None,
) -> np.ndarray:
    """Whether each of ``velocities`` (M, 2) [m/s] lies in the union of the VO^tau that
    :func:`select_velocity` removes from RV with the same arguments (obstacles, static
    circles and walls; radius + ``safety_margin``, horizon ``config.tau``): bool (M,)."""
    cfg, obstacles, wall_args, v = _queries(
        spec, velocities, rel_positions, obstacle_velocities, obstacle_radii, config,
        position, bounds, static_circles,
    )  # fmt: skip
    inside = np.zeros(v.shape[0], dtype=bool)
    if obstacles.rel_positions.shape[0]:
        hit = in_vo(v, _ORIGIN, *obstacles, cfg.horizon, obstacles_first=True)
        inside |= _any_column(hit)
    if wall_args is not None:
        inside |= _any_wall(in_wall_vo(v, *wall_args))
    return inside


def vo_penetration(
    spec: ControlSpec,
    velocities: np.ndarray,
    rel_positions: np.ndarray,
    obstacle_velocities: np.ndarray,
    obstacle_radii: np.ndarray,
    config: VOConfig | None = None,
    *,
    position: np.ndarray | None = None,
    bounds: np.ndarray | None = None,
    static_circles: np.ndarray | None = None,
) -> np.ndarray:
    """The worst VO value of each of ``velocities`` (M, 2) [m/s] over the obstacles,
    static circles and walls that :func:`select_velocity` sees with the same arguments:
    the number its empty-RAV rule minimises (:func:`vo_gym.geometry.vo_value`, about the
    combined radius minus the closest approach within tau; positive inside a VO) [m],
    (M,). With nothing to avoid it is −inf."""
    cfg, obstacles, wall_args, v = _queries(
        spec, velocities, rel_positions, obstacle_velocities, obstacle_radii, config,
        position, bounds, static_circles,
    )  # fmt: skip
    columns = [np.full((v.shape[0], 1), -np.inf)]
    if obstacles.rel_positions.shape[0]:
        columns.append(vo_value(v, *obstacles, cfg.horizon))
    if wall_args is not None:
        columns.append(wall_vo_value(v, *wall_args))
    return np.concatenate(columns, axis=1).max(axis=1)


def select_velocity(
    spec: ControlSpec,
    velocity: np.ndarray,
    ideal: np.ndarray,
    rel_positions: np.ndarray,
    obstacle_velocities: np.ndarray,
    obstacle_radii: np.ndarray,
    config: VOConfig | None = None,
    *,
    position: np.ndarray | None = None,
    bounds: np.ndarray | None = None,
    static_circles: np.ndarray | None = None,
    reach: TranslationReach | None = None,
) -> VOSelection:
    """One classic-VO step as a pure function: sample RV, remove the VOs, pick a velocity.

    Args:
        spec: the robot's control spec (``max_speed``, ``max_accel``, ``dt``, ``radius``).
        velocity: the measured robot velocity (2,) [m/s], world frame.
        ideal: the preferred velocity (2,) [m/s] (e.g. :func:`planners.base.ideal_velocity`).
        rel_positions: obstacle centres minus the robot centre (H, 2) [m].
        obstacle_velocities: (H, 2) [m/s].
        obstacle_radii: (H,) [m]; ``spec.radius + config.safety_margin`` is added.
        config: options; default :class:`VOConfig()`.
        position: the robot position (2,) [m], world frame; needed with ``bounds`` or
            ``static_circles``.
        bounds: (4,) xmin, ymin, xmax, ymax of the walled arena [m] (±inf: no wall on
            that side), or None. Each wall's static VO (the robot disc, radius
            ``spec.radius + safety_margin``, reaching the wall within tau, see
            :func:`vo_gym.walls.in_wall_vo`) is kept out of RAV and scored by the
            least-penetrating fallback.
        static_circles: (S, 3) x, y, radius [m] of static round obstacles, world frame,
            or None: obstacles at rest (after the moving ones in the VO arrays).
        reach: the GBM's reachable set (:func:`vo_gym.reachable.observed_reach`); needed
            with ``config.robot_model == "gbm"``, which samples RV from it. For a
            holonomic spec RV is the speed disc (``reach`` is not needed).

    Returns:
        The chosen velocity with the candidates and the rule that picked it.
    """
    cfg = config if config is not None else VOConfig()
    ideal = np.asarray(ideal, dtype=np.float64).reshape(2)
    obstacles, walls, position = _obstacle_set(
        spec, rel_positions, obstacle_velocities, obstacle_radii, cfg, position, bounds,
        static_circles,
    )  # fmt: skip
    rel = obstacles.rel_positions
    if spec.kinematics == "holonomic":
        check_robot_model(spec, cfg.robot_model, "VOConfig")
        vx, vy = np.asarray(velocity, dtype=np.float64).reshape(2).tolist()
        disc = HolonomicReach(spec.max_speed, (vx, vy))
        candidates = disc.candidates(ideal, cfg.grid_rings, cfg.grid_angles)
    elif cfg.robot_model == "gbm":
        if reach is None:
            raise ValueError("robot_model='gbm' needs reach, the GBM's reachable set")
        candidates = reach.candidates(ideal, cfg.grid_rings, cfg.grid_angles)
    else:
        radius = cfg.accel_limit_scale * spec.max_accel * spec.dt
        candidates = reachable_velocities(
            velocity, ideal, radius, spec.max_speed, cfg.grid_rings, cfg.grid_angles
        )
    m = candidates.shape[0]
    if rel.shape[0] == 0:
        free, threatening = np.ones(m, dtype=bool), np.zeros(0, dtype=bool)
    else:
        # One membership evaluation for the candidates and (last column) the ideal
        # velocity, obstacles on axis 0: (H, M + 1).
        queries = np.concatenate([candidates, ideal[None]], axis=0)
        inside = in_vo(queries, _ORIGIN, *obstacles, cfg.horizon, obstacles_first=True)
        free, threatening = _any_column(inside[:, :m]), inside[:, m]
        np.logical_not(free, out=free)
    if walls is not None:
        wall_args = (position, *walls, spec.radius + cfg.safety_margin, cfg.horizon)
        free &= ~_any_wall(in_wall_vo(candidates, *wall_args))
    if _any(free):
        row, rule = pick(
            cfg.heuristic, cfg.mv_angle, candidates, free, ideal, obstacles, threatening
        )
        return VOSelection(candidates[row].copy(), rule, "", candidates, free, row)
    values = vo_value(candidates, *obstacles, cfg.horizon)
    if walls is not None:
        values = np.concatenate([values, wall_vo_value(candidates, *wall_args)], axis=1)
    row, rule, worst = least_penetrating(values, candidates)
    fallback = FALLBACK_EMPTY_RAV_BRAKE if rule == "brake" else FALLBACK_EMPTY_RAV
    return VOSelection(candidates[row].copy(), rule, fallback, candidates, free, row, worst)


# ---------------------------------------------------------------------------------------
# The planner
# ---------------------------------------------------------------------------------------


class VOPlanner(Planner):
    """Classic Velocity Obstacle planner: RAV = RV minus the VOs, then a heuristic.

    Build it from the env's :class:`~vo_gym.interface.ControlSpec` and either a
    :class:`VOConfig` or its fields as keyword arguments (or both: the keywords override
    the config). See the module docstring for the method and the fallbacks.

    After each :meth:`act`, ``self.debug`` holds the velocity obstacles used
    (:class:`vo_gym.geometry.VelocityObstacle`, world-frame apexes, combined radii with
    margin), the ideal and the chosen velocity, and ``self.last_selection`` the full
    :class:`VOSelection` (candidates and RAV mask).
    """

    name = "vo"

    def __init__(self, spec: ControlSpec, config: VOConfig | None = None, **options: Any) -> None:
        super().__init__(spec)
        if config is not None and not isinstance(config, VOConfig):
            raise ValueError(f"config must be a VOConfig or None, got {type(config).__name__}")
        self.config = VOConfig.from_options(config, **options)
        check_robot_model(spec, self.config.robot_model, "VOConfig")
        self.last_selection: VOSelection | None = None

    def _reset(self, seed: int | None) -> None:
        self.last_selection = None

    def _plan(self, obs: Observation) -> np.ndarray:
        start = time.perf_counter()
        self.debug = PlanDebug()
        ideal = ideal_velocity(obs, self.spec)
        rel = obs.obstacle_positions - obs.position
        selection = select_velocity(
            self.spec,
            obs.velocity,
            ideal,
            rel,
            obs.obstacle_velocities,
            obs.obstacle_radii,
            self.config,
            position=obs.position,
            bounds=obs.bounds,
            static_circles=obs.static_circles,
            reach=observed_reach(obs, self.spec)
            if self.config.robot_model == "gbm" and not self.spec.holonomic
            else None,
        )
        if selection.fallback:
            self._count_fallback(selection.fallback)
        self.last_selection = selection
        self.debug.ideal_velocity = ideal
        self.debug.defer(
            "velocity_obstacles",
            velocity_obstacle,
            obs.position.copy(),
            obs.obstacle_positions.copy(),
            obs.obstacle_velocities.copy(),
            obs.obstacle_radii + (self.spec.radius + self.config.safety_margin),
            self.config.horizon,
        )
        self.debug.solve_time = time.perf_counter() - start
        return selection.velocity
