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

_BACKGROUND = (250, 250, 247)
_WALL = (60, 60, 60)
_ROBOT = (31, 119, 180)
_WHEEL = (20, 20, 20)
_OBSTACLE = (214, 39, 40)
_STATIC = (120, 120, 120)
_GOAL = (44, 160, 44)
_TRAIL = (140, 180, 220)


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
        margin = 0.5
        span = max(x1 - x0, y1 - y0) + 2 * margin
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
            pg.draw.line(surf, _WALL, to_px(*a), to_px(*b), 3)
        gx, gy = ws["goal"]
        pg.draw.circle(surf, _GOAL, to_px(gx, gy), max(3, int(0.3 * scale)), 2)
        pg.draw.line(surf, _GOAL, to_px(gx - 0.2, gy), to_px(gx + 0.2, gy), 2)
        pg.draw.line(surf, _GOAL, to_px(gx, gy - 0.2), to_px(gx, gy + 0.2), 2)
        if len(trail) > 1:
            pg.draw.lines(surf, _TRAIL, False, [to_px(x, y) for x, y in trail], 2)
        for x, y, r in ws["static_circles"]:
            pg.draw.circle(surf, _STATIC, to_px(x, y), max(2, int(r * scale)))
        for (x, y), (vx, vy), r in zip(
            ws["obstacle_positions"], ws["obstacle_velocities"], ws["obstacle_radii"], strict=True
        ):
            pg.draw.circle(surf, _OBSTACLE, to_px(x, y), max(2, int(r * scale)))
            pg.draw.line(surf, _WALL, to_px(x, y), to_px(x + vx, y + vy), 1)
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
        pg.draw.circle(surf, _ROBOT, to_px(x, y), max(3, int(robot.radius * scale)), 2)
        c, s = math.cos(h), math.sin(h)
        front = (x + c * robot.front_offset, y + s * robot.front_offset)
        rear = (x - c * robot.rear_offset, y - s * robot.rear_offset)
        # the body axis, from rear to front wheel, with an arrow head for the heading
        pg.draw.line(surf, _ROBOT, to_px(*rear), to_px(*front), 3)
        tip = (x + c * robot.radius, y + s * robot.radius)
        pg.draw.circle(surf, _ROBOT, to_px(*tip), 3)
        wheel_half = 0.35 * min(robot.front_offset, robot.rear_offset, robot.radius) + 0.05
        for (wx, wy), steer in ((front, ws["steer"][0]), (rear, ws["steer"][1])):
            ang = h + steer
            dx, dy = math.cos(ang) * wheel_half, math.sin(ang) * wheel_half
            pg.draw.line(surf, _WHEEL, to_px(wx - dx, wy - dy), to_px(wx + dx, wy + dy), 5)

    def close(self) -> None:
        """Close the window."""
        if self.window is not None:
            self._pg.display.quit()
            self.window = None
