"""What every figure shares: colours, matplotlib set-up, axes helpers, the scene.

matplotlib is imported inside the functions, never when vo_gym is imported. When no
backend has been chosen and there is no display, the non-interactive ``Agg`` backend is
selected.
"""

from __future__ import annotations

import math
import os
import sys
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from vo_gym.evaluation.records import EpisodeTrace

__all__ = [
    "GOAL_COLOR",
    "PLANNER_COLORS",
    "PLAN_COLOR",
    "ROBOT_COLOR",
    "START_COLOR",
    "STATIC_COLOR",
    "VO_COLOR",
    "WALL_COLOR",
    "axes_or_new",
    "draw_scene",
    "ellipse_params",
    "finish_xy",
    "obstacle_colors",
    "planner_color",
    "pyplot",
    "save_figure",
]

ROBOT_COLOR = "#1f5fbf"
GOAL_COLOR = "#e0a000"
START_COLOR = "#2a9d3a"
VO_COLOR = "#d62728"
PLAN_COLOR = "#9b30d9"
WALL_COLOR = "0.15"
STATIC_COLOR = "0.6"  # fill of fixed round obstacles
_OBSTACLE_CMAP = "tab10"
_OBSTACLE_SKIP = (0, 3)  # tab10 blue and red

PLANNER_COLORS: dict[str, str] = {
    "vo": "#1f5fbf",
    "vo-mpc": "#d62728",
    "vo tg": "#17becf",
    "vo mv": "#8c564b",
    "vo mv+tg": "#e377c2",
    "vo st": "#7f7f7f",
    "ppo": "#2ca02c",
    "sac": "#9467bd",
    "td3": "#ff7f0e",
}
"""One colour per planner, the same in every figure and notebook. Keys are planner names
as :func:`planner_color` normalizes them (lower case, single spaces): "VO-MPC", "vo-mpc"
and "vo_mpc" all find "vo-mpc"; "VO TG" is classic VO with the TG heuristic."""

_EXTRA_PLANNER_COLORS = ("#bcbd22", "#e07000", "#393b79", "#637939", "#843c39", "#7b4173")

# Sizes shared by the figures. Figure sizes in inches, line widths, marker and font sizes
# in points, alphas in [0, 1].
FIGSIZE = (7.0, 5.0)  # [in] default figure
DPI = 150  # [dots/in] saved figures
WALL_WIDTH = 1.5  # [pt]
START_MARKER_SIZE = 8.0  # [pt]
GOAL_MARKER_SIZE = 15.0  # [pt]
GOAL_EDGE_WIDTH = 0.6  # [pt]
LEGEND_ALPHA = 0.85
LEGEND_OUTSIDE_ANCHOR = (1.02, 1.0)  # axes fraction: a legend to the right of the axes


def planner_color(name: str) -> str:
    """The colour of planner ``name`` in every figure (see :data:`PLANNER_COLORS`).

    Names not in the table get one of a few further colours, chosen from the name alone
    (so the same in every figure too).
    """
    key = " ".join(name.lower().replace("_", "-").split())
    if key in PLANNER_COLORS:
        return PLANNER_COLORS[key]
    return _EXTRA_PLANNER_COLORS[zlib.crc32(key.encode()) % len(_EXTRA_PLANNER_COLORS)]


def _headless() -> bool:
    if sys.platform in ("darwin", "win32"):
        return False
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def pyplot() -> Any:
    """matplotlib.pyplot, selecting ``Agg`` first when no backend is set and no display."""
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        get_backend = getattr(matplotlib.rcParams, "_get_backend_or_none", None)
        unset = get_backend() is None if get_backend is not None else True
        if unset and _headless():
            matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def axes_or_new(ax: Axes | None, figsize: tuple[float, float] = FIGSIZE) -> Axes:
    """``ax``, or the axes of a new figure of ``figsize`` [in]."""
    if ax is not None:
        return ax
    _, new = pyplot().subplots(figsize=figsize, layout="constrained")
    return new


def finish_xy(ax: Axes, legend: bool = True, outside: bool = False) -> None:
    """Equal aspect, x/y labels in metres, and the legend (inside, or right of the axes)."""
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if legend and outside:
        ax.legend(
            loc="upper left", bbox_to_anchor=LEGEND_OUTSIDE_ANCHOR, fontsize="small", frameon=False
        )
    elif legend:
        ax.legend(loc="best", fontsize="small", framealpha=LEGEND_ALPHA)


def save_figure(ax_or_fig: Any, path: str | os.PathLike[str], dpi: int = DPI) -> Path:
    """Save the figure of ``ax_or_fig`` to ``path`` (format from the suffix, tight bounding
    box, ``dpi`` [dots/in]) and close it."""
    fig = getattr(ax_or_fig, "figure", ax_or_fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)
    return path


def obstacle_colors(n: int) -> list[Any]:
    """``n`` colours for obstacles: the tab10 map without its blue and red, which are the
    robot's and the two VO planners' (:data:`PLANNER_COLORS`)."""
    import matplotlib

    cmap = matplotlib.colormaps[_OBSTACLE_CMAP]
    palette = [i for i in range(cmap.N) if i not in _OBSTACLE_SKIP]
    return [cmap(palette[i % len(palette)]) for i in range(n)]


def draw_scene(ax: Axes, trace: EpisodeTrace) -> None:
    """Walls, fixed obstacles, start and goal (legend entries for start and goal)."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    if trace.walls.size:
        ax.add_collection(LineCollection(trace.walls, colors=WALL_COLOR, linewidths=WALL_WIDTH))
    if trace.static_circles.size:
        discs = [Circle((x, y), r) for x, y, r in trace.static_circles]
        ax.add_collection(PatchCollection(discs, facecolor=STATIC_COLOR, edgecolor=WALL_COLOR))
    ax.plot(*trace.start, "s", color=START_COLOR, ms=START_MARKER_SIZE, label="start", zorder=5)
    ax.plot(
        *trace.goal, "*", color=GOAL_COLOR, mec="k", mew=GOAL_EDGE_WIDTH, ms=GOAL_MARKER_SIZE,
        label="goal", zorder=5,
    )  # fmt: skip


def ellipse_params(cov: np.ndarray, n_sigma: float) -> tuple[float, float, float]:
    """(width, height [m], angle [deg]) of the n-σ ellipse of a 2×2 covariance [m^2]."""
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    values = np.clip(values, 0.0, None)
    angle = math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))
    return 2 * n_sigma * math.sqrt(values[1]), 2 * n_sigma * math.sqrt(values[0]), angle
