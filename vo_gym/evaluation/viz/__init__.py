"""Figures and animations of episodes, velocity obstacles, forecasts, plans and benchmarks.

matplotlib (the ``[viz]`` extra) is imported inside the functions, never when this
package is imported. :mod:`~vo_gym.evaluation.viz.plots` holds the episode, comparison and
benchmark figures, :mod:`~vo_gym.evaluation.viz.planning` the planner's VO cones, forecasts
and plans, :mod:`~vo_gym.evaluation.viz.animation` the GIF/MP4 animations and
:mod:`~vo_gym.evaluation.viz.common` the colours (one per planner, :data:`PLANNER_COLORS`) and
helpers they share.
"""

from vo_gym.evaluation.viz.animation import animate_episode, ffmpeg_path
from vo_gym.evaluation.viz.common import (
    GOAL_COLOR,
    PLAN_COLOR,
    PLANNER_COLORS,
    ROBOT_COLOR,
    START_COLOR,
    VO_COLOR,
    WALL_COLOR,
    planner_color,
    pyplot,
    save_figure,
)
from vo_gym.evaluation.viz.planning import plot_forecast, plot_plan, plot_velocity_obstacles
from vo_gym.evaluation.viz.plots import compare_trajectories, plot_bench, plot_episode

__all__ = [
    "GOAL_COLOR",
    "PLANNER_COLORS",
    "PLAN_COLOR",
    "ROBOT_COLOR",
    "START_COLOR",
    "VO_COLOR",
    "WALL_COLOR",
    "animate_episode",
    "compare_trajectories",
    "ffmpeg_path",
    "planner_color",
    "plot_bench",
    "plot_episode",
    "plot_forecast",
    "plot_plan",
    "plot_velocity_obstacles",
    "pyplot",
    "save_figure",
]
