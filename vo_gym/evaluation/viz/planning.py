"""Figures of what a planner planned: VO cones in velocity space, obstacle forecasts with
their uncertainty ellipses, VO-MPC's planned trajectory (matplotlib).

Positions are in metres, velocities in m/s; every function draws into ``ax`` (a new
figure's axes when None) and returns the axes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from vo_gym.evaluation.viz.common import (
    GOAL_COLOR,
    LEGEND_ALPHA,
    PLAN_COLOR,
    ROBOT_COLOR,
    VO_COLOR,
    axes_or_new,
    ellipse_params,
    finish_xy,
    obstacle_colors,
)
from vo_gym.validation import check_int, check_real

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["plot_forecast", "plot_plan", "plot_velocity_obstacles"]

# Line widths and marker sizes in points, figure sizes in inches, alphas in [0, 1].
PLAN_WIDTH = 1.2  # [pt]
PLAN_MARK_SIZE = 3.0  # [pt]
FORECAST_WIDTH = 1.0  # [pt]
FORECAST_MARK_SIZE = 3.0  # [pt]
ELLIPSE_WIDTH = 0.8  # [pt]
ELLIPSE_ALPHA = 0.7  # of the innermost ellipse; the k-th is ELLIPSE_ALPHA / k
VO_FIGSIZE = (5.5, 5.0)  # [in]
VO_VIEW_MARGIN = 1.3  # view half-width over the largest velocity drawn
VO_MIN_VIEW = 0.5  # [m/s] smallest view half-width
VO_CONE_REACH = 3.0  # cones drawn this many view half-widths beyond their farthest apex
VO_ALPHA = 0.25
VO_EDGE_WIDTH = 0.8  # [pt]
VO_APEX_SIZE = 5.0  # [pt]
VELOCITY_MARK_SIZE = 6.0  # [pt] ideal and chosen velocity
CURRENT_VELOCITY_SIZE = 4.0  # [pt]
VELOCITY_AXIS_COLOR = "0.8"
VELOCITY_AXIS_WIDTH = 0.5  # [pt]


def plot_plan(
    planned_positions: Any,
    ax: Axes | None = None,
    color: str = PLAN_COLOR,
    label: str = "VO-MPC plan",
) -> Axes:
    """Draw VO-MPC's planned robot positions (N+1, 2) [m] as a dashed line with dots."""
    p = np.asarray(planned_positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"planned_positions must have shape (N, 2), got {p.shape}")
    ax = axes_or_new(ax)
    ax.plot(
        p[:, 0], p[:, 1], "--o", color=color, lw=PLAN_WIDTH, ms=PLAN_MARK_SIZE, label=label,
        zorder=6,
    )  # fmt: skip
    finish_xy(ax)
    return ax


def plot_forecast(
    forecast: Any,
    ax: Axes | None = None,
    sigmas: Sequence[float] = (1.0, 2.0),
    every: int = 1,
    color: str | None = None,
) -> Axes:
    """Draw predicted obstacle positions with their uncertainty ellipses.

    ``forecast`` is a :class:`vo_gym.prediction.Forecast` (or anything with ``positions``
    (H, N+1, 2) [m] and ``position_cov`` (H, N+1, 2, 2) [m^2]). For every track, the mean
    path is a line with dots and, every ``every`` steps, one ellipse per entry of
    ``sigmas`` (the n-σ contour of the position covariance).
    """
    from matplotlib.patches import Ellipse

    every = check_int("every", every, 1)
    positions = np.asarray(forecast.positions, dtype=np.float64)
    cov = np.asarray(forecast.position_cov, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[-1] != 2:
        raise ValueError(f"forecast.positions must have shape (H, N+1, 2), got {positions.shape}")
    if cov.shape != (*positions.shape[:2], 2, 2):
        raise ValueError(
            f"forecast.position_cov must have shape {(*positions.shape[:2], 2, 2)}, got {cov.shape}"
        )
    for s in sigmas:
        check_real("sigmas", s, 0.0, low_open=True)
    ax = axes_or_new(ax)
    colors = obstacle_colors(positions.shape[0]) if color is None else [color] * len(positions)
    for h, c in enumerate(colors):
        path = positions[h]
        if not np.isfinite(path).any():
            continue
        ax.plot(
            path[:, 0],
            path[:, 1],
            ":.",
            color=c,
            lw=FORECAST_WIDTH,
            ms=FORECAST_MARK_SIZE,
            label="forecast" if h == 0 else "_nolegend_",
        )
        for k in range(0, path.shape[0], every):
            if not (np.all(np.isfinite(path[k])) and np.all(np.isfinite(cov[h, k]))):
                continue
            for level, n_sigma in enumerate(sorted(sigmas)):
                width, height, angle = ellipse_params(cov[h, k], n_sigma)
                ax.add_patch(
                    Ellipse(
                        tuple(path[k]),
                        width,
                        height,
                        angle=angle,
                        facecolor="none",
                        edgecolor=c,
                        lw=ELLIPSE_WIDTH,
                        alpha=ELLIPSE_ALPHA / (1 + level),
                        label="_nolegend_",
                    )
                )
    finish_xy(ax)
    return ax


def _as_vos(debug_or_vos: Any) -> tuple[list[Any], Any, Any]:
    """(VelocityObstacle list, chosen velocity, ideal velocity) from a PlanDebug or VOs."""
    vos = debug_or_vos
    chosen = ideal = None
    if hasattr(debug_or_vos, "velocity_obstacles"):
        vos = debug_or_vos.velocity_obstacles
        chosen = getattr(debug_or_vos, "chosen_velocity", None)
        ideal = getattr(debug_or_vos, "ideal_velocity", None)
    if vos is None:
        return [], chosen, ideal
    if hasattr(vos, "polygon"):
        return [vos], chosen, ideal
    return list(vos), chosen, ideal


def plot_velocity_obstacles(
    debug_or_vos: Any,
    chosen_velocity: Any = None,
    ax: Axes | None = None,
    current_velocity: Any = None,
    max_delta_v: float | None = None,
    max_speed: float | None = None,
    ideal_velocity: Any = None,
    length: float | None = None,
) -> Axes:
    """Draw velocity obstacles in velocity space with the reachable set and the choice.

    Args:
        debug_or_vos: a planner's ``PlanDebug`` (its ``velocity_obstacles``, chosen and
            ideal velocities are used), a :class:`vo_gym.geometry.VelocityObstacle`
            (vectorized over obstacles) or a list of them.
        chosen_velocity: the selected velocity (2,) [m/s] (overrides the debug's).
        ax: axes (None: a new figure).
        current_velocity: the robot's velocity v_A (2,) [m/s], centre of the reachable
            velocities RV.
        max_delta_v: radius of RV, Δt·a_max [m/s].
        max_speed: draw the ‖v‖ = v_max circle [m/s].
        ideal_velocity: the preferred velocity (2,) [m/s] (overrides the debug's).
        length: how far from its apex each VO cone is drawn [m/s] (default: from the view).
    """
    from matplotlib.patches import Circle, Polygon

    vos, chosen, ideal = _as_vos(debug_or_vos)
    chosen = chosen if chosen_velocity is None else chosen_velocity
    ideal = ideal if ideal_velocity is None else ideal_velocity
    points = [np.zeros(2)]
    for v in (chosen, ideal, current_velocity):
        if v is not None:
            points.append(np.asarray(v, dtype=np.float64).reshape(2))
    reach = float(max_speed) if max_speed is not None else 0.0
    if current_velocity is not None and max_delta_v is not None:
        reach = max(reach, float(np.linalg.norm(current_velocity)) + float(max_delta_v))
    largest = max(float(np.linalg.norm(p)) for p in points)
    view = VO_VIEW_MARGIN * max(reach, largest, VO_MIN_VIEW)
    ax = axes_or_new(ax, figsize=VO_FIGSIZE)
    first = True
    for vo in vos:
        apex_far = float(np.max(np.linalg.norm(vo.apex, axis=1))) if len(vo.apex) else 0.0
        polys = vo.polygon(length if length is not None else VO_CONE_REACH * view + apex_far)
        for verts in polys:
            ax.add_patch(
                Polygon(
                    verts,
                    closed=True,
                    facecolor=VO_COLOR,
                    edgecolor=VO_COLOR,
                    alpha=VO_ALPHA,
                    lw=VO_EDGE_WIDTH,
                    label="VO" if first else "_nolegend_",
                )
            )
            first = False
        ax.plot(
            vo.apex[:, 0], vo.apex[:, 1], "x", color=VO_COLOR, ms=VO_APEX_SIZE, label="_nolegend_"
        )
    if max_speed is not None:
        ax.add_patch(
            Circle((0.0, 0.0), float(max_speed), fill=False, ls=":", ec="k", label="‖v‖ = v_max")
        )
    if current_velocity is not None and max_delta_v is not None:
        centre = tuple(np.asarray(current_velocity, dtype=np.float64).reshape(2))
        ax.add_patch(
            Circle(centre, float(max_delta_v), fill=False, ls="--", ec=ROBOT_COLOR, label="RV")
        )
        ax.plot(*centre, "o", color=ROBOT_COLOR, ms=CURRENT_VELOCITY_SIZE, label="current v")
    if ideal is not None:
        ax.plot(
            *np.asarray(ideal).reshape(2),
            "D",
            color=GOAL_COLOR,
            mec="k",
            ms=VELOCITY_MARK_SIZE,
            label="ideal v",
        )
    if chosen is not None:
        c = np.asarray(chosen, dtype=np.float64).reshape(2)
        ax.annotate(
            "", xy=tuple(c), xytext=(0.0, 0.0), arrowprops={"arrowstyle": "->", "color": "k"}
        )
        ax.plot(*c, "o", color="k", ms=VELOCITY_MARK_SIZE, label="chosen v")
    ax.set_xlim(-view, view)
    ax.set_ylim(-view, view)
    ax.set_aspect("equal")
    ax.set_xlabel("v_x [m/s]")
    ax.set_ylabel("v_y [m/s]")
    ax.axhline(0.0, color=VELOCITY_AXIS_COLOR, lw=VELOCITY_AXIS_WIDTH, zorder=0)
    ax.axvline(0.0, color=VELOCITY_AXIS_COLOR, lw=VELOCITY_AXIS_WIDTH, zorder=0)
    ax.legend(loc="upper right", fontsize="small", framealpha=LEGEND_ALPHA)
    return ax
