"""Figures of episodes, velocity obstacles, forecasts, plans and benchmarks (matplotlib).

Every plotting function draws into ``ax`` (a new figure's axes when None) and returns the
axes; positions are in metres, velocities in m/s. Episode figures are drawn from an
:class:`~vo_gym.bench.records.EpisodeTrace` (recorded with ``evaluate(..., record=True)``
or :func:`~vo_gym.bench.rollout.run_episode`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from vo_gym.bench.viz.common import (
    GOAL_COLOR,
    PLAN_COLOR,
    ROBOT_COLOR,
    VO_COLOR,
    axes_or_new,
    draw_scene,
    ellipse_params,
    finish_xy,
    obstacle_colors,
)
from vo_gym.validation import check_int, check_real

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from vo_gym.bench.records import EpisodeTrace, Summary

__all__ = [
    "compare_trajectories",
    "plot_bench",
    "plot_episode",
    "plot_forecast",
    "plot_plan",
    "plot_velocity_obstacles",
]

_MAX_TIME_LABELS = 12  # at most this many time labels along a path
_PLANNER_COLORS = ("#1f5fbf", "#d62728", "#2a9d3a", "#9b30d9", "#e07000", "#17becf", "#8c564b")


def _mark_indices(time: np.ndarray, every: float | None) -> np.ndarray:
    """Indices of the samples nearest to t = 0, every, 2·every, ... [s]."""
    if every is None or time.size == 0:
        return np.zeros(0, dtype=int)
    marks = np.arange(0.0, float(time[-1]) + 1e-9, every)
    return np.unique(np.searchsorted(time, marks - 1e-9).clip(0, time.size - 1))


def _focus(ax: Axes, traces: Sequence[EpisodeTrace], margin: float | None) -> None:
    """Limit the view to the robots' paths, start and goal, plus ``margin`` [m]."""
    if margin is None:
        return
    margin = check_real("focus", margin, 0.0)
    points = np.concatenate([np.vstack([t.robot_position, t.start, t.goal]) for t in traces])
    points = points[np.all(np.isfinite(points), axis=1)]
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def _draw_obstacles(ax: Axes, trace: EpisodeTrace, marks: np.ndarray) -> None:
    """Obstacle paths with dots at the marks and faint discs there (one legend entry)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    colors = obstacle_colors(len(trace.obstacle_ids))
    discs, disc_colors = [], []
    for j, color in enumerate(colors):
        path = trace.obstacle_positions[:, j]
        ax.plot(
            path[:, 0],
            path[:, 1],
            "-o",
            color=color,
            lw=1.0,
            ms=2.5,
            markevery=list(marks),
            alpha=0.9,
            label="obstacles" if j == 0 else "_nolegend_",
        )
        for k in marks:
            if np.all(np.isfinite(path[k])):
                discs.append(Circle(tuple(path[k]), float(trace.obstacle_radii[j])))
                disc_colors.append(color)
    if discs:
        ax.add_collection(
            PatchCollection(discs, facecolor=disc_colors, edgecolor=disc_colors, alpha=0.12, lw=0.5)
        )


def _draw_robot(
    ax: Axes,
    trace: EpisodeTrace,
    marks: np.ndarray,
    color: str,
    label: str,
    annotate: bool,
) -> None:
    """Robot path, dots and discs at the marks, time labels, the final disc."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    p = trace.robot_position
    ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=2.0, label=label, zorder=4)
    if marks.size:
        ax.plot(p[marks, 0], p[marks, 1], "o", color=color, ms=4, zorder=4, label="_nolegend_")
    radius = trace.robot_radius if math.isfinite(trace.robot_radius) else 0.0
    if radius > 0.0 and marks.size:
        discs = [Circle(tuple(p[k]), radius) for k in marks]
        ax.add_collection(
            PatchCollection(discs, facecolor="none", edgecolor=color, alpha=0.35, lw=0.8)
        )
    if radius > 0.0:
        ax.add_patch(Circle(tuple(p[-1]), radius, facecolor=color, edgecolor="k", alpha=0.6))
    if annotate and marks.size > 1:
        step = max(1, math.ceil((marks.size - 1) / _MAX_TIME_LABELS))
        for k in marks[1::step]:
            ax.annotate(
                f"{trace.time[k]:.0f} s",
                tuple(p[k]),
                xytext=(4, 4),
                textcoords="offset points",
                fontsize=7,
                color=color,
            )


def plot_episode(
    trace: EpisodeTrace,
    ax: Axes | None = None,
    time_marks: float | None = 1.0,
    label: str | None = None,
    color: str = ROBOT_COLOR,
    show_obstacles: bool = True,
    annotate: bool = True,
    title: str | None = None,
    focus: float | None = None,
) -> Axes:
    """Draw an episode: robot and obstacle paths with time marks, discs, start and goal.

    Dots (and faint discs of the true radii) mark the positions every ``time_marks``
    seconds; the robot's marks are labelled with their time. The robot's last position is
    drawn as a filled disc. Walls and fixed obstacles are drawn when the trace has them.

    Args:
        trace: the recorded episode.
        ax: axes to draw into (None: a new figure).
        time_marks: interval between marks [s]; None for no marks.
        label: legend label of the robot path (default: "robot (<outcome>)").
        color: robot colour.
        show_obstacles: draw the obstacles' paths and discs.
        annotate: label the robot's marks with their time.
        title: axes title.
        focus: if given, limit the view to the robot's path, start and goal plus this
            margin [m] (for scenes much larger than the path, e.g. HighwayRamp).
    """
    if time_marks is not None:
        time_marks = check_real("time_marks", time_marks, 0.0, low_open=True)
    ax = axes_or_new(ax)
    marks = _mark_indices(trace.time, time_marks)
    draw_scene(ax, trace)
    if show_obstacles and trace.obstacle_ids.size:
        _draw_obstacles(ax, trace, marks)
    _draw_robot(ax, trace, marks, color, label or f"robot ({trace.outcome})", annotate)
    if title:
        ax.set_title(title)
    finish_xy(ax)
    _focus(ax, [trace], focus)
    return ax


def compare_trajectories(
    traces: Mapping[str, EpisodeTrace],
    ax: Axes | None = None,
    time_marks: float | None = 1.0,
    title: str | None = None,
    focus: float | None = None,
) -> Axes:
    """Robot paths of several planners on the same instance, over the first trace's obstacles.

    Each path is labelled ``"<name>: <outcome>, <time> s"``. Obstacles are drawn from the
    first trace (the same seed gives the same obstacle motion when it does not react to
    the robot). ``focus`` [m]: as in :func:`plot_episode`, over all the paths.
    """
    if not traces:
        raise ValueError("traces must hold at least one trace, got none")
    ax = axes_or_new(ax)
    items = list(traces.items())
    first = items[0][1]
    marks = _mark_indices(first.time, time_marks)
    draw_scene(ax, first)
    if first.obstacle_ids.size:
        _draw_obstacles(ax, first, marks)
    for i, (name, trace) in enumerate(items):
        color = _PLANNER_COLORS[i % len(_PLANNER_COLORS)]
        label = f"{name}: {trace.outcome}, {trace.time[-1]:.1f} s"
        _draw_robot(ax, trace, _mark_indices(trace.time, time_marks), color, label, annotate=i == 0)
    if title:
        ax.set_title(title)
    finish_xy(ax, outside=True)
    _focus(ax, [t for _, t in items], focus)
    return ax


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
    ax.plot(p[:, 0], p[:, 1], "--o", color=color, lw=1.2, ms=3, label=label, zorder=6)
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
            lw=1.0,
            ms=3,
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
                        lw=0.8,
                        alpha=0.7 / (1 + level),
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
    view = 1.3 * max(reach, max(float(np.linalg.norm(p)) for p in points), 0.5)
    ax = axes_or_new(ax, figsize=(5.5, 5.0))
    first = True
    for vo in vos:
        apex_far = float(np.max(np.linalg.norm(vo.apex, axis=1))) if len(vo.apex) else 0.0
        polys = vo.polygon(length if length is not None else 3.0 * view + apex_far)
        for verts in polys:
            ax.add_patch(
                Polygon(
                    verts,
                    closed=True,
                    facecolor=VO_COLOR,
                    edgecolor=VO_COLOR,
                    alpha=0.25,
                    lw=0.8,
                    label="VO" if first else "_nolegend_",
                )
            )
            first = False
        ax.plot(vo.apex[:, 0], vo.apex[:, 1], "x", color=VO_COLOR, ms=5, label="_nolegend_")
    if max_speed is not None:
        ax.add_patch(
            Circle((0.0, 0.0), float(max_speed), fill=False, ls=":", ec="k", label="‖v‖ = v_max")
        )
    if current_velocity is not None and max_delta_v is not None:
        centre = tuple(np.asarray(current_velocity, dtype=np.float64).reshape(2))
        ax.add_patch(
            Circle(centre, float(max_delta_v), fill=False, ls="--", ec=ROBOT_COLOR, label="RV")
        )
        ax.plot(*centre, "o", color=ROBOT_COLOR, ms=4, label="current v")
    if ideal is not None:
        ax.plot(
            *np.asarray(ideal).reshape(2), "D", color=GOAL_COLOR, mec="k", ms=6, label="ideal v"
        )
    if chosen is not None:
        c = np.asarray(chosen, dtype=np.float64).reshape(2)
        ax.annotate(
            "", xy=tuple(c), xytext=(0.0, 0.0), arrowprops={"arrowstyle": "->", "color": "k"}
        )
        ax.plot(*c, "o", color="k", ms=6, label="chosen v")
    ax.set_xlim(-view, view)
    ax.set_ylim(-view, view)
    ax.set_aspect("equal")
    ax.set_xlabel("v_x [m/s]")
    ax.set_ylabel("v_y [m/s]")
    ax.axhline(0.0, color="0.8", lw=0.5, zorder=0)
    ax.axvline(0.0, color="0.8", lw=0.5, zorder=0)
    ax.legend(loc="upper right", fontsize="small", framealpha=0.85)
    return ax


def plot_bench(
    summaries: Mapping[tuple[str, str], Summary],
    metric: str = "success",
    ax: Axes | None = None,
) -> Axes:
    """Grouped bars of one summary metric: scenarios on the x axis, a bar per planner.

    ``summaries`` maps (planner, env id) to a :class:`~vo_gym.bench.records.Summary`;
    ``metric`` is "success" (rate, Wilson 95% error bars) or "time_to_goal" (mean [s],
    t 95% error bars).
    """
    if metric not in ("success", "time_to_goal"):
        raise ValueError(f"metric must be one of ['success', 'time_to_goal'], got {metric!r}")
    if not summaries:
        raise ValueError("summaries must not be empty")
    planners = list(dict.fromkeys(p for p, _ in summaries))
    envs = list(dict.fromkeys(e for _, e in summaries))
    ax = axes_or_new(ax, figsize=(max(5.0, 1.6 * len(envs) * max(1, len(planners)) / 2), 4.0))
    width = 0.8 / len(planners)
    x = np.arange(len(envs))
    for i, planner in enumerate(planners):
        values, low, high = [], [], []
        for env in envs:
            s = summaries.get((planner, env))
            if s is None:
                values.append(math.nan)
                low.append(0.0)
                high.append(0.0)
                continue
            stat = s.success if metric == "success" else s.time_to_goal
            centre = stat.rate if metric == "success" else stat.mean
            values.append(centre)
            # clamp: a Wilson bound at k = n can round a hair past the rate
            low.append(max(centre - stat.low, 0.0) if math.isfinite(stat.low) else 0.0)
            high.append(max(stat.high - centre, 0.0) if math.isfinite(stat.high) else 0.0)
        ax.bar(
            x + (i - (len(planners) - 1) / 2) * width,
            values,
            width,
            yerr=[low, high],
            capsize=3,
            label=planner,
            color=_PLANNER_COLORS[i % len(_PLANNER_COLORS)],
        )
    ax.set_xticks(x, [e.split("/")[-1] for e in envs])
    ax.set_ylabel("success rate" if metric == "success" else "time to goal [s]")
    if metric == "success":
        ax.set_ylim(0.0, 1.05)
    ax.legend(fontsize="small")
    return ax
