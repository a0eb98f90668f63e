"""What every figure shares: colours, matplotlib set-up, axes helpers, the scene.

matplotlib is imported inside the functions, never when vo_gym is imported. When no
backend has been chosen and there is no display, the non-interactive ``Agg`` backend is
selected.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from vo_gym.bench.records import EpisodeTrace

__all__ = [
    "GOAL_COLOR",
    "PLAN_COLOR",
    "ROBOT_COLOR",
    "START_COLOR",
    "VO_COLOR",
    "WALL_COLOR",
    "axes_or_new",
    "draw_scene",
    "ellipse_params",
    "finish_xy",
    "obstacle_colors",
    "pyplot",
    "save_figure",
]

ROBOT_COLOR = "#1f5fbf"
GOAL_COLOR = "#e0a000"
START_COLOR = "#2a9d3a"
VO_COLOR = "#d62728"
PLAN_COLOR = "#9b30d9"
WALL_COLOR = "0.15"
_OBSTACLE_CMAP = "tab10"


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


def axes_or_new(ax: Axes | None, figsize: tuple[float, float] = (7.0, 5.0)) -> Axes:
    if ax is not None:
        return ax
    _, new = pyplot().subplots(figsize=figsize, layout="constrained")
    return new


def finish_xy(ax: Axes, legend: bool = True, outside: bool = False) -> None:
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if legend and outside:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small", frameon=False)
    elif legend:
        ax.legend(loc="best", fontsize="small", framealpha=0.85)


def save_figure(ax_or_fig: Any, path: str | os.PathLike[str], dpi: int = 150) -> Path:
    """Save the figure of ``ax_or_fig`` to ``path`` (format from the suffix, tight bounding
    box) and close it."""
    fig = getattr(ax_or_fig, "figure", ax_or_fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)
    return path


def obstacle_colors(n: int) -> list[Any]:
    import matplotlib

    cmap = matplotlib.colormaps[_OBSTACLE_CMAP]
    # skip the blue, which is the robot's
    return [cmap((i + 1) % 10) for i in range(n)]


def draw_scene(ax: Axes, trace: EpisodeTrace) -> None:
    """Walls, fixed obstacles, start and goal (legend entries for start and goal)."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    if trace.walls.size:
        ax.add_collection(LineCollection(trace.walls, colors=WALL_COLOR, linewidths=1.5))
    if trace.static_circles.size:
        discs = [Circle((x, y), r) for x, y, r in trace.static_circles]
        ax.add_collection(PatchCollection(discs, facecolor="0.6", edgecolor=WALL_COLOR))
    ax.plot(*trace.start, "s", color=START_COLOR, ms=8, label="start", zorder=5)
    ax.plot(*trace.goal, "*", color=GOAL_COLOR, mec="k", mew=0.6, ms=15, label="goal", zorder=5)


def ellipse_params(cov: np.ndarray, n_sigma: float) -> tuple[float, float, float]:
    """(width, height [m], angle [deg]) of the n-σ ellipse of a 2×2 covariance [m^2]."""
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    values = np.clip(values, 0.0, None)
    angle = math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))
    return 2 * n_sigma * math.sqrt(values[1]), 2 * n_sigma * math.sqrt(values[0]), angle
