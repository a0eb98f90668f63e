"""One episode's scene as a scenario draws it: start, goal, arena, obstacles, map."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from envs.motion import MotionModel

__all__ = ["Layout"]


@dataclass
class Layout:
    """One episode's scene, drawn by a scenario.

    Attributes:
        start: robot start position (2,) [m]. start_heading: [rad].
        goal: goal position (2,) [m].
        bounds: walled arena ((xmin, ymin), (xmax, ymax)) [m].
        motions: motion models of the moving obstacles (together H obstacles).
        radii: (H,) obstacle radii [m].
        static_circles: (S, 3) rows of x, y, radius of fixed round obstacles [m].
        waypoints: optional global path (W, 2) [m] ending at the goal; the observed
            goal is then the first waypoint not yet reached.
    """

    start: np.ndarray
    goal: np.ndarray
    bounds: tuple[tuple[float, float], tuple[float, float]]
    motions: list[MotionModel] = field(default_factory=list)
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_heading: float = 0.0
    static_circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    waypoints: np.ndarray | None = None

    @property
    def n_obstacles(self) -> int:
        """H, the number of moving obstacles."""
        return int(sum(m.n for m in self.motions))
