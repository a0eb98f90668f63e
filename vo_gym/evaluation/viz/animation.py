"""Animations of recorded episodes: GIF (Pillow) or MP4 (ffmpeg)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vo_gym.evaluation.viz.common import (
    PLAN_COLOR,
    ROBOT_COLOR,
    draw_scene,
    ellipse_params,
    finish_xy,
    obstacle_colors,
)
from vo_gym.validation import check_int, check_real

if TYPE_CHECKING:
    from vo_gym.evaluation.records import EpisodeTrace

__all__ = ["animate_episode", "ffmpeg_path"]

# Line widths and marker and font sizes in points, the frame in inches, alphas in [0, 1].
FRAME_SIZE = (9.0, 6.0)  # [in] the arena on the left, the legend and the clock right of it
FRAME_DPI = 100  # [dots/in] default resolution: 900 × 600 pixels
GIF_COLOURS = 128  # palette size of a GIF frame (fewer bytes; the figures use few colours)
GHOST_PATH_WIDTH = 0.6  # [pt] the whole paths, faint, under the moving artists
GHOST_PATH_ALPHA = 0.3
TRAIL_WIDTH = 2.0  # [pt] the robot's path so far
ROBOT_ALPHA = 0.8
DEFAULT_ROBOT_RADIUS = 0.2  # [m] drawn when the trace has no robot radius
OBSTACLE_ALPHA = 0.6
PLAN_WIDTH = 1.2  # [pt]
PLAN_MARK_SIZE = 2.5  # [pt]
FORECAST_COLOR = "0.3"
FORECAST_RING_WIDTH = 0.6  # [pt]
FORECAST_RING_ALPHA = 0.6
FORECAST_DOT_SIZE = 2.0  # [pt]
FORECAST_SIGMA = 1.0  # the rings are the 1σ contours
CLOCK_POSITION = (1.03, 0.02)  # axes fraction: right of the axes, at the bottom
CLOCK_FONT_SIZE = 12.0  # [pt]
TITLE_FONT_SIZE = 13.0  # [pt]
VIEW_MARGIN = 0.5  # [m] around the walls (or everything that moved)


def ffmpeg_path() -> str | None:
    """Path of the ffmpeg executable, or None.

    matplotlib's ``animation.ffmpeg_path`` setting, else ``ffmpeg`` on PATH, else the
    binary shipped in the ``imageio-ffmpeg`` wheel (the ``[video]`` extra).
    """
    import shutil

    import matplotlib

    configured = matplotlib.rcParams.get("animation.ffmpeg_path", "ffmpeg")
    found = shutil.which(configured) or shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:  # the wheel holds no binary for this platform
        return None


def _write_gif(frames: list[np.ndarray], path: Path, fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f).convert("RGB").quantize(GIF_COLOURS) for f in frames]
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        optimize=True,
        duration=max(1, round(1000.0 / fps)),
        loop=0,
    )


def _write_mp4(frames: list[np.ndarray], path: Path, fps: float, ffmpeg: str) -> None:
    import subprocess

    height, width = frames[0].shape[:2]
    command = [
        ffmpeg, "-y", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{width}x{height}", "-r", f"{fps:g}",
        "-i", "-",
        "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-vcodec", "libx264",
        str(path),
    ]  # fmt: skip
    done = subprocess.run(
        command, input=b"".join(f.tobytes() for f in frames), capture_output=True, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"ffmpeg failed writing {path}: {done.stderr.decode(errors='replace')}")


def animate_episode(
    trace: EpisodeTrace,
    path: str | os.PathLike[str],
    fps: float | None = None,
    max_frames: int = 200,
    dpi: int = FRAME_DPI,
    show_plan: bool = True,
    show_forecast: bool = True,
    title: str | None = None,
) -> Path:
    """Write an animation of an episode: a GIF (Pillow) or an MP4 (ffmpeg).

    Each frame shows the walls, start and goal, the obstacles' discs, the robot's disc and
    trail, and, where the trace has them, the planner's planned positions and the
    forecast obstacle positions with their 1σ ellipses (as planned at that state). Frames
    are taken every ``ceil((T+1) / max_frames)`` states; the last state is always shown.

    Args:
        trace: the recorded episode.
        path: output file, ``.gif`` or ``.mp4``.
        fps: frames per second (default: real time, 1 / (dt · frame stride)).
        max_frames: at most this many frames (about; ≥ 2).
        dpi: resolution [dots/in] of the :data:`FRAME_SIZE` (9 × 6 in) frame.
        show_plan: draw ``trace.planned_positions``.
        show_forecast: draw ``trace.forecast_positions`` with 1σ ellipses.
        title: axes title.

    Returns:
        The written path.

    Raises:
        ValueError: ``path`` is neither .gif nor .mp4.
        RuntimeError: .mp4 requested and ffmpeg is not available.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PatchCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Ellipse

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"path must end in .gif or .mp4, got {str(path)!r}")
    max_frames = check_int("max_frames", max_frames, 2)
    dpi = check_int("dpi", dpi, 10)
    ffmpeg = ffmpeg_path() if suffix == ".mp4" else None
    if suffix == ".mp4" and ffmpeg is None:
        raise RuntimeError(
            "saving an .mp4 needs ffmpeg, which was not found on PATH; install ffmpeg or "
            "save a .gif instead"
        )
    n_states = trace.robot_position.shape[0]
    stride = max(1, math.ceil(n_states / max_frames))
    frame_states = list(range(0, n_states, stride))
    if frame_states[-1] != n_states - 1:
        frame_states.append(n_states - 1)
    if fps is None:
        fps = 1.0 / (trace.dt * stride)
    fps = check_real("fps", fps, 0.0, low_open=True)

    # Static layer: drawn once, then every frame blits the moving artists over it.
    fig = Figure(figsize=FRAME_SIZE, dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_scene(ax, trace)
    colors = obstacle_colors(len(trace.obstacle_ids))
    for j, color in enumerate(colors):
        q = trace.obstacle_positions[:, j]
        ax.plot(
            q[:, 0], q[:, 1], "-", color=color, lw=GHOST_PATH_WIDTH, alpha=GHOST_PATH_ALPHA,
            label="_nolegend_",
        )  # fmt: skip
    p = trace.robot_position
    ax.plot(
        p[:, 0], p[:, 1], "-", color=ROBOT_COLOR, lw=GHOST_PATH_WIDTH, alpha=GHOST_PATH_ALPHA,
        label="_nolegend_",
    )  # fmt: skip
    has_plan = show_plan and trace.planned_positions.size > 0
    has_forecast = show_forecast and trace.forecast_positions.size > 0
    (trail,) = ax.plot([], [], "-", color=ROBOT_COLOR, lw=TRAIL_WIDTH, label="robot", animated=True)
    radius = trace.robot_radius if math.isfinite(trace.robot_radius) else DEFAULT_ROBOT_RADIUS
    robot = Circle(tuple(p[0]), radius, fc=ROBOT_COLOR, ec="k", alpha=ROBOT_ALPHA, animated=True)
    ax.add_patch(robot)
    discs = []
    for j, color in enumerate(colors):
        label = "obstacles" if j == 0 else "_nolegend_"
        disc = Circle(
            (0.0, 0.0), float(trace.obstacle_radii[j]), fc=color, alpha=OBSTACLE_ALPHA, label=label
        )
        disc.set_animated(True)
        ax.add_patch(disc)
        discs.append(disc)
    plan_label = "plan" if has_plan else "_nolegend_"
    (plan_line,) = ax.plot(
        [],
        [],
        "--o",
        color=PLAN_COLOR,
        lw=PLAN_WIDTH,
        ms=PLAN_MARK_SIZE,
        label=plan_label,
        animated=True,
    )
    forecast_rings = PatchCollection(
        [], facecolor="none", edgecolor=FORECAST_COLOR, lw=FORECAST_RING_WIDTH,
        alpha=FORECAST_RING_ALPHA,
    )  # fmt: skip
    forecast_rings.set_animated(True)
    ax.add_collection(forecast_rings)
    forecast_label = "forecast ±1σ" if has_forecast else "_nolegend_"
    (forecast_dots,) = ax.plot(
        [], [], ".", color=FORECAST_COLOR, ms=FORECAST_DOT_SIZE, label=forecast_label,
        animated=True,
    )  # fmt: skip
    clock = ax.text(
        *CLOCK_POSITION, "", transform=ax.transAxes, ha="left", va="bottom",
        fontsize=CLOCK_FONT_SIZE, family="monospace", animated=True,
    )  # fmt: skip
    if title:
        ax.set_title(title, fontsize=TITLE_FONT_SIZE)
    finish_xy(ax, outside=True)  # the legend right of the arena, never over it
    ax.set_aspect("equal", adjustable="box")
    # The view: the arena's walls, else everything that moved.
    extent = (
        trace.walls.reshape(-1, 2)
        if trace.walls.size
        else np.concatenate([p, trace.obstacle_positions.reshape(-1, 2)])
    )
    extent = extent[np.all(np.isfinite(extent), axis=1)]
    lo, hi = extent.min(axis=0) - VIEW_MARGIN, extent.max(axis=0) + VIEW_MARGIN
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    canvas.draw()
    fig.set_layout_engine("none")  # keep the layout of the first draw
    background = canvas.copy_from_bbox(fig.bbox)
    moving = [trail, plan_line, forecast_rings, forecast_dots, *discs, robot, clock]

    def draw(k: int) -> np.ndarray:
        robot.center = tuple(p[k])
        trail.set_data(p[: k + 1, 0], p[: k + 1, 1])
        for j, disc in enumerate(discs):
            q = trace.obstacle_positions[k, j]
            visible = bool(np.all(np.isfinite(q)))
            disc.set_visible(visible)
            if visible:
                disc.center = tuple(q)
        # The plan and forecast made at state k (none at the final state).
        acted = k < trace.steps
        if has_plan and acted:
            plan = trace.planned_positions[k]
            plan_line.set_data(plan[:, 0], plan[:, 1])
        else:
            plan_line.set_data([], [])
        rings, dots = [], []
        if has_forecast and acted:
            fpos, fcov = trace.forecast_positions[k], trace.forecast_cov[k]
            for h in range(fpos.shape[0]):
                for kk in range(fpos.shape[1]):
                    centre = fpos[h, kk]
                    if not np.all(np.isfinite(centre)):
                        continue
                    dots.append(centre)
                    if np.all(np.isfinite(fcov[h, kk])):
                        width, height, angle = ellipse_params(fcov[h, kk], FORECAST_SIGMA)
                        rings.append(Ellipse(tuple(centre), width, height, angle=angle))
        forecast_rings.set_paths(rings)
        dots_arr = np.asarray(dots, dtype=np.float64).reshape(-1, 2)
        forecast_dots.set_data(dots_arr[:, 0], dots_arr[:, 1])
        clock.set_text(f"t = {trace.time[k]:.1f} s")
        canvas.restore_region(background)
        for artist in moving:
            ax.draw_artist(artist)
        return np.array(canvas.buffer_rgba(), copy=True)

    frames = [draw(k) for k in frame_states]
    path.parent.mkdir(parents=True, exist_ok=True)
    if ffmpeg is None:
        _write_gif(frames, path, fps)
    else:
        _write_mp4(frames, path, fps, ffmpeg)
    return path
