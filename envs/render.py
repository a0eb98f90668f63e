"""pygame drawing of a vo-gym scene: robot with its wheels, obstacles, goal and trail.

pygame is imported here only (the ``[viz]`` extra); ``rgb_array`` works headless.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from envs.config import EnvConfig
from vo_gym.gbm import GBMSpec

__all__ = ["Renderer"]

# colours (RGB, 0-255)
_BACKGROUND = (250, 250, 247)
_WALL = (60, 60, 60)
_ROBOT = (31, 119, 180)
_WHEEL = (20, 20, 20)
_OBSTACLE = (214, 39, 40)
_STATIC = (120, 120, 120)
_GOAL = (44, 160, 44)
_TRAIL = (140, 180, 220)

# geometry of the view, in world units
_VIEW_MARGIN = 0.5  # free border around the world bounds [m]
_GOAL_RADIUS = 0.3  # radius of the goal ring [m]
_GOAL_CROSS_HALF = 0.2  # half-length of the goal cross arms [m]
_WHEEL_HALF_FRACTION = 0.35  # wheel half-length per min(front, rear offset, radius) [-]
_WHEEL_HALF_MIN = 0.05  # added to the wheel half-length [m]
# strokes and minimum sizes on screen, in pixels
_WALL_WIDTH = 3  # wall line width [px]
_GOAL_WIDTH = 2  # goal ring and cross line width [px]
_GOAL_MIN_RADIUS = 3  # smallest drawn goal ring radius [px]
_TRAIL_WIDTH = 2  # robot trail line width [px]
_DISC_MIN_RADIUS = 2  # smallest drawn obstacle / static disc radius [px]
_VELOCITY_WIDTH = 1  # obstacle velocity line (1 s of travel) width [px]
_ROBOT_MIN_RADIUS = 3  # smallest drawn robot outline radius [px]
_ROBOT_OUTLINE_WIDTH = 2  # robot outline width [px]
_ROBOT_AXIS_WIDTH = 3  # body axis (rear to front wheel) width [px]
_HEADING_TIP_RADIUS = 3  # heading marker dot radius [px]
_WHEEL_WIDTH = 5  # wheel line width [px]


class Renderer:
    """Draws world states into a square surface; shows a window in ``human`` mode."""

    def __init__(self, config: EnvConfig, mode: str, fps: int) -> None:
        if mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the extra
            raise ImportError("rendering needs pygame: pip install 'vo-gym[viz]'") from exc
        self._pg = pygame
        self.mode = mode
        self.fps = fps
        self.size = config.render_size
        self.fixed_scale = config.render_scale
        self.surface = pygame.Surface((self.size, self.size))
        self.window = None
        self.clock = None
        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode((self.size, self.size))
            pygame.display.set_caption("vo-gym")
            self.clock = pygame.time.Clock()

    def _transform(self, bounds: tuple[tuple[float, float], tuple[float, float]]):
        (x0, y0), (x1, y1) = bounds
        span = max(x1 - x0, y1 - y0) + 2 * _VIEW_MARGIN
        scale = self.fixed_scale or self.size / span
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        half = 0.5 * self.size

        def to_px(x: float, y: float) -> tuple[int, int]:
            return round(half + (x - cx) * scale), round(half - (y - cy) * scale)

        return to_px, scale

    def draw(
        self, ws: dict[str, Any], robot: GBMSpec, trail: list[tuple[float, float]]
    ) -> np.ndarray | None:
        """Draw world state ``ws``; return the RGB image in ``rgb_array`` mode."""
        pg = self._pg
        surf = self.surface
        surf.fill(_BACKGROUND)
        to_px, scale = self._transform(ws["bounds"])
        for a, b in ws["walls"]:
            pg.draw.line(surf, _WALL, to_px(*a), to_px(*b), _WALL_WIDTH)
        gx, gy = ws["goal"]
        goal_px = max(_GOAL_MIN_RADIUS, int(_GOAL_RADIUS * scale))
        pg.draw.circle(surf, _GOAL, to_px(gx, gy), goal_px, _GOAL_WIDTH)
        arm = _GOAL_CROSS_HALF
        pg.draw.line(surf, _GOAL, to_px(gx - arm, gy), to_px(gx + arm, gy), _GOAL_WIDTH)
        pg.draw.line(surf, _GOAL, to_px(gx, gy - arm), to_px(gx, gy + arm), _GOAL_WIDTH)
        if len(trail) > 1:
            pg.draw.lines(surf, _TRAIL, False, [to_px(x, y) for x, y in trail], _TRAIL_WIDTH)
        for x, y, r in ws["static_circles"]:
            pg.draw.circle(surf, _STATIC, to_px(x, y), max(_DISC_MIN_RADIUS, int(r * scale)))
        for (x, y), (vx, vy), r in zip(
            ws["obstacle_positions"], ws["obstacle_velocities"], ws["obstacle_radii"], strict=True
        ):
            pg.draw.circle(surf, _OBSTACLE, to_px(x, y), max(_DISC_MIN_RADIUS, int(r * scale)))
            pg.draw.line(surf, _WALL, to_px(x, y), to_px(x + vx, y + vy), _VELOCITY_WIDTH)
        self._draw_robot(surf, ws, robot, to_px, scale)
        if self.mode == "human":
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def _draw_robot(
        self, surf: Any, ws: dict[str, Any], robot: GBMSpec, to_px: Any, scale: float
    ) -> None:
        pg = self._pg
        x, y = ws["robot_position"]
        h = ws["robot_heading"]
        robot_px = max(_ROBOT_MIN_RADIUS, int(robot.radius * scale))
        pg.draw.circle(surf, _ROBOT, to_px(x, y), robot_px, _ROBOT_OUTLINE_WIDTH)
        c, s = math.cos(h), math.sin(h)
        front = (x + c * robot.front_offset, y + s * robot.front_offset)
        rear = (x - c * robot.rear_offset, y - s * robot.rear_offset)
        # the body axis, from rear to front wheel, with an arrow head for the heading
        pg.draw.line(surf, _ROBOT, to_px(*rear), to_px(*front), _ROBOT_AXIS_WIDTH)
        tip = (x + c * robot.radius, y + s * robot.radius)
        pg.draw.circle(surf, _ROBOT, to_px(*tip), _HEADING_TIP_RADIUS)
        smallest = min(robot.front_offset, robot.rear_offset, robot.radius)
        wheel_half = _WHEEL_HALF_FRACTION * smallest + _WHEEL_HALF_MIN
        for (wx, wy), steer in ((front, ws["steer"][0]), (rear, ws["steer"][1])):
            ang = h + steer
            dx, dy = math.cos(ang) * wheel_half, math.sin(ang) * wheel_half
            pg.draw.line(
                surf, _WHEEL, to_px(wx - dx, wy - dy), to_px(wx + dx, wy + dy), _WHEEL_WIDTH
            )

    def close(self) -> None:
        """Close the window."""
        if self.window is not None:
            self._pg.display.quit()
            self.window = None
