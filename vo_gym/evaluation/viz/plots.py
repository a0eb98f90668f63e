"""Figures of episodes, of several planners on one instance, and of benchmarks (matplotlib).

Every plotting function draws into ``ax`` (a new figure's axes when None) and returns the
axes; positions are in metres, velocities in m/s. Episode figures are drawn from an
:class:`~vo_gym.evaluation.records.EpisodeTrace` (recorded with ``evaluate(..., record=True)``
or :func:`~vo_gym.evaluation.rollout.run_episode`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from vo_gym.evaluation.viz.common import (
    LEGEND_ALPHA,
    ROBOT_COLOR,
    axes_or_new,
    draw_scene,
    finish_xy,
    obstacle_colors,
    planner_color,
)
from vo_gym.validation import check_real

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from vo_gym.evaluation.records import EpisodeTrace, Summary

__all__ = ["compare_trajectories", "plot_bench", "plot_episode"]

# Sizes of the figures' artists: line widths, marker and font sizes and offsets in points,
# figure sizes and arrow lengths in inches, alphas in [0, 1].
MAX_TIME_LABELS = 12  # at most this many time labels along a path
_MARK_TOLERANCE = 1e-9  # [s] a sample this much before a mark's time is on the mark
OBSTACLE_PATH_WIDTH = 1.0  # [pt]
OBSTACLE_MARK_SIZE = 2.5  # [pt]
OBSTACLE_PATH_ALPHA = 0.9
OBSTACLE_DISC_ALPHA = 0.12
OBSTACLE_DISC_EDGE_WIDTH = 0.5  # [pt]
OBSTACLE_ARROWS = 3  # direction-of-motion arrows along each obstacle path
OBSTACLE_ARROW_LENGTH = 0.2  # [in] on the page, whatever the zoom
OBSTACLE_ARROW_WIDTH = 0.025  # [in] shaft
ROBOT_PATH_WIDTH = 2.0  # [pt]
ROBOT_MARK_SIZE = 4.0  # [pt]
ROBOT_RING_ALPHA = 0.35  # outlines of the robot's disc at the marks
ROBOT_RING_WIDTH = 0.8  # [pt]
ROBOT_FINAL_ALPHA = 0.6  # the robot's disc at its last position
TIME_LABEL_GAP = 0.3  # [m] between the robot's disc and its time label's centre
TIME_LABEL_SIZE = 7.0  # [pt]
TIME_LABEL_SPACING = 1.0  # [m] of path at least between two labelled marks (no overlap)
TIME_LABEL_BOX_ALPHA = 0.75  # white box behind a label, so lines under it do not hide it
BENCH_GROUP_WIDTH = 0.8  # fraction of a scenario's slot that its bars fill
BENCH_WIDTH_PER_BAR = 0.8  # [in] of figure width per bar
BENCH_MIN_WIDTH = 5.0  # [in]
BENCH_HEIGHT = 4.0  # [in]
BENCH_CAPSIZE = 3.0  # [pt] error bar caps
BENCH_LABEL_ROTATION = 30.0  # [deg] scenario names, so long ones do not overlap
SUCCESS_YMAX = 1.05  # room above a 100% bar for its error bar


def _mark_indices(time: np.ndarray, every: float | None) -> np.ndarray:
    """Indices of the samples nearest to t = 0, every, 2·every, ... [s]."""
    if every is None or time.size == 0:
        return np.zeros(0, dtype=int)
    marks = np.arange(0.0, float(time[-1]) + _MARK_TOLERANCE, every)
    return np.unique(np.searchsorted(time, marks - _MARK_TOLERANCE).clip(0, time.size - 1))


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


def _direction_arrows(path: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(points (m, 2) [m], unit directions (m, 2)) at ``n`` samples spread along ``path``
    (T, 2), where it moves; NaN samples (obstacle absent) are skipped."""
    step = np.diff(path, axis=0)
    length = np.linalg.norm(step, axis=1)
    moving = np.flatnonzero(np.isfinite(length) & (length > 0.0))
    if moving.size == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    picks = moving[np.linspace(0, moving.size - 1, n + 2).round().astype(int)[1:-1]]
    picks = np.unique(picks)
    return path[picks], step[picks] / length[picks, None]


def _draw_obstacles(ax: Axes, trace: EpisodeTrace, marks: np.ndarray) -> None:
    """Obstacle paths with dots at the marks, faint discs there and arrows along the
    direction of motion (one legend entry)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    colors = obstacle_colors(len(trace.obstacle_ids))
    discs, disc_colors = [], []
    arrow_at, arrow_dir, arrow_colors = [], [], []
    for j, color in enumerate(colors):
        path = trace.obstacle_positions[:, j]
        ax.plot(
            path[:, 0],
            path[:, 1],
            "-o",
            color=color,
            lw=OBSTACLE_PATH_WIDTH,
            ms=OBSTACLE_MARK_SIZE,
            markevery=list(marks),
            alpha=OBSTACLE_PATH_ALPHA,
            label="obstacles" if j == 0 else "_nolegend_",
        )
        for k in marks:
            if np.all(np.isfinite(path[k])):
                discs.append(Circle(tuple(path[k]), float(trace.obstacle_radii[j])))
                disc_colors.append(color)
        at, direction = _direction_arrows(path, OBSTACLE_ARROWS)
        arrow_at.append(at)
        arrow_dir.append(direction)
        arrow_colors += [color] * len(at)
    if discs:
        ax.add_collection(
            PatchCollection(
                discs, facecolor=disc_colors, edgecolor=disc_colors, alpha=OBSTACLE_DISC_ALPHA,
                lw=OBSTACLE_DISC_EDGE_WIDTH,
            )
        )  # fmt: skip
    if arrow_colors:
        at, direction = np.concatenate(arrow_at), np.concatenate(arrow_dir)
        ax.quiver(
            at[:, 0], at[:, 1], direction[:, 0], direction[:, 1], color=arrow_colors,
            angles="xy", scale_units="inches", scale=1.0 / OBSTACLE_ARROW_LENGTH,
            units="inches", width=OBSTACLE_ARROW_WIDTH, pivot="mid", zorder=3,
            label="_nolegend_",
        )  # fmt: skip


def _obstacles_at(trace: EpisodeTrace, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(centres (m, 2) [m], radii (m,) [m]) of the obstacles present at sample ``k``."""
    q = trace.obstacle_positions[k] if trace.obstacle_positions.size else np.zeros((0, 2))
    here = np.all(np.isfinite(q), axis=1)
    return q[here], np.asarray(trace.obstacle_radii, dtype=np.float64)[here]


def _label_position(
    trace: EpisodeTrace,
    k: int,
    radius: float,
    avoid: np.ndarray,
    obstacles: EpisodeTrace,
    placed: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """Where the time label of mark ``k`` goes [m]: beside the robot's disc, across its
    path (left or right, or along it), on the side with the most room from the obstacles'
    discs at that time (of ``obstacles``' trace), the ``avoid`` points (other paths), the
    robot's own path and the labels already ``placed``."""
    p = trace.robot_position
    lo, hi = max(k - 1, 0), min(k + 1, p.shape[0] - 1)
    heading = p[hi] - p[lo]
    norm = float(np.hypot(*heading))
    heading = heading / norm if norm > 0 else np.array([1.0, 0.0])
    normal = np.array([-heading[1], heading[0]])
    reach = radius + TIME_LABEL_GAP
    back = -heading
    sides = [
        normal,
        -normal,
        heading,
        back,
        (normal + back) / np.sqrt(2),
        (back - normal) / np.sqrt(2),
    ]
    candidates = p[k] + reach * np.array(sides)
    centres, radii = _obstacles_at(obstacles, min(k, obstacles.time.size - 1))
    own = p[np.all(np.isfinite(p), axis=1)]
    others = avoid[np.all(np.isfinite(avoid), axis=1)] if avoid.size else np.zeros((0, 2))

    def room(c: np.ndarray) -> float:
        gaps = [np.inf]
        if centres.size:
            gaps.append(float(np.min(np.hypot(*(centres - c).T) - radii)))
        labels = np.asarray(placed, dtype=np.float64).reshape(-1, 2)
        for points in (own, others, labels):
            if points.size:
                gaps.append(float(np.min(np.hypot(*(points - c).T))))
        return min(gaps)

    return candidates[int(np.argmax([room(c) for c in candidates]))]


def _draw_robot(
    ax: Axes,
    trace: EpisodeTrace,
    marks: np.ndarray,
    color: str,
    label: str,
    annotate: bool,
    avoid: np.ndarray | None = None,
    obstacles: EpisodeTrace | None = None,
) -> None:
    """Robot path, dots and discs at the marks, time labels, the final disc.

    A time label sits beside its disc on the side with the most room
    (:func:`_label_position`): away from the obstacles at that time (``obstacles``' trace,
    default ``trace``), the ``avoid`` points (the other robots' paths) and the path itself.
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    p = trace.robot_position
    ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=ROBOT_PATH_WIDTH, label=label, zorder=4)
    if marks.size:
        ax.plot(
            p[marks, 0], p[marks, 1], "o", color=color, ms=ROBOT_MARK_SIZE, zorder=4,
            label="_nolegend_",
        )  # fmt: skip
    radius = trace.robot_radius if math.isfinite(trace.robot_radius) else 0.0
    if radius > 0.0 and marks.size:
        discs = [Circle(tuple(p[k]), radius) for k in marks]
        ax.add_collection(
            PatchCollection(
                discs,
                facecolor="none",
                edgecolor=color,
                alpha=ROBOT_RING_ALPHA,
                lw=ROBOT_RING_WIDTH,
            )
        )
    if radius > 0.0:
        ax.add_patch(
            Circle(tuple(p[-1]), radius, facecolor=color, edgecolor="k", alpha=ROBOT_FINAL_ALPHA)
        )
    if annotate and marks.size > 1:
        step = max(1, math.ceil((marks.size - 1) / MAX_TIME_LABELS))
        others = np.zeros((0, 2)) if avoid is None else np.asarray(avoid, dtype=np.float64)
        placed: list[np.ndarray] = []
        travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        last = -np.inf
        for k in marks[1::step]:
            if travelled[k] - last < TIME_LABEL_SPACING:
                continue  # too close to the previous label to be read
            last = travelled[k]
            at = _label_position(trace, int(k), radius, others, obstacles or trace, placed)
            placed.append(at)
            ax.text(
                float(at[0]), float(at[1]), f"{trace.time[k]:.0f} s", fontsize=TIME_LABEL_SIZE,
                color=color, ha="center", va="center", zorder=6,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                      "alpha": TIME_LABEL_BOX_ALPHA},
            )  # fmt: skip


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
    seconds; the robot's marks are labelled with their time, arrows along the obstacles'
    paths show which way they move. The robot's last position is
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
    finish_xy(ax, outside=True)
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

    Each path is labelled ``"<name>: <outcome>, <time> s"`` and drawn in the planner's
    colour (:func:`~vo_gym.evaluation.viz.common.planner_color` of ``name``, the same in every
    figure). Obstacles are drawn from the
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
        color = planner_color(name)
        label = f"{name}: {trace.outcome}, {trace.time[-1]:.1f} s"
        others = [t.robot_position for j, (_, t) in enumerate(items) if j != i]
        avoid = np.concatenate(others) if others else None
        _draw_robot(
            ax, trace, _mark_indices(trace.time, time_marks), color, label, annotate=i == 0,
            avoid=avoid, obstacles=first,
        )  # fmt: skip
    if title:
        ax.set_title(title)
    finish_xy(ax, outside=True)
    _focus(ax, [t for _, t in items], focus)
    return ax


def plot_bench(
    summaries: Mapping[tuple[str, str], Summary],
    metric: str = "success",
    ax: Axes | None = None,
) -> Axes:
    """Grouped bars of one summary metric: scenarios on the x axis, a bar per planner.

    ``summaries`` maps (planner, env id) to a :class:`~vo_gym.evaluation.records.Summary`;
    ``metric`` is "success" (rate, Wilson 95% error bars) or "time_to_goal" (mean [s],
    t 95% error bars). Each planner's bars have its colour
    (:func:`~vo_gym.evaluation.viz.common.planner_color`); scenario names are slanted so long
    ones do not overlap.
    """
    if metric not in ("success", "time_to_goal"):
        raise ValueError(f"metric must be one of ['success', 'time_to_goal'], got {metric!r}")
    if not summaries:
        raise ValueError("summaries must not be empty")
    planners = list(dict.fromkeys(p for p, _ in summaries))
    envs = list(dict.fromkeys(e for _, e in summaries))
    figwidth = max(BENCH_MIN_WIDTH, BENCH_WIDTH_PER_BAR * len(envs) * len(planners))
    ax = axes_or_new(ax, figsize=(figwidth, BENCH_HEIGHT))
    width = BENCH_GROUP_WIDTH / len(planners)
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
            capsize=BENCH_CAPSIZE,
            label=planner,
            color=planner_color(planner),
        )
    ax.set_xticks(
        x,
        [e.split("/")[-1] for e in envs],
        rotation=BENCH_LABEL_ROTATION,
        ha="right",
        rotation_mode="anchor",
    )
    ax.set_ylabel("success rate" if metric == "success" else "time to goal [s]")
    if metric == "success":
        ax.set_ylim(0.0, SUCCESS_YMAX)
    ax.legend(fontsize="small", framealpha=LEGEND_ALPHA)
    return ax
