"""Small helpers shared by the scenario generators and their configs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vo_gym.validation import check_real, check_span

__all__ = [
    "MAX_GENERATED_OBSTACLES",
    "check_count_span",
    "check_fits_lane",
    "check_robot_room",
    "clear_of",
    "put",
    "start_clear",
]


def clear_of(points: np.ndarray, radii: np.ndarray, centres: np.ndarray, margin: float) -> bool:
    """True if every disc (points (H,2), radii (H,)) is ``margin`` [m] clear of each centre."""
    if points.size == 0:
        return True
    d = np.linalg.norm(points[:, None, :] - np.asarray(centres, float)[None, :, :], axis=-1)
    return bool(np.all(d - radii[:, None] >= margin))


def start_clear(
    points: np.ndarray, radii: np.ndarray, start: np.ndarray, robot_radius: float
) -> np.ndarray:
    """(H,) mask of the discs (points (H, 2), radii (H,)) that do not touch the robot's
    disc at ``start`` (radius ``robot_radius``) [m]: the obstacles a scenario keeps when
    its sampling could not place them all clear of the start."""
    d = np.linalg.norm(points - np.asarray(start, float)[None, :], axis=-1)
    return d - radii > robot_radius * (1.0 + 1e-9) + 1e-9


def put(obj: Any, name: str, value: Any) -> None:
    """Store a validated, converted ``value`` as field ``name`` of the frozen ``obj``."""
    object.__setattr__(obj, name, value)


MAX_GENERATED_OBSTACLES = 1000
"""Most obstacles a scenario generates per episode (its layout costs O(H²))."""


def check_count_span(cfg: Any) -> None:
    """Check ``cfg.n_obstacles_range`` against ``cfg.max_obstacles`` and store it as ints.

    More obstacles than the K observation slots are allowed only with a finite
    ``sensor_range`` (the sensor then shows the K nearest in range), as for a replay.
    """
    lo, hi = check_span(
        "n_obstacles_range", cfg.n_obstacles_range, 0, MAX_GENERATED_OBSTACLES, integer=True
    )
    if hi > cfg.max_obstacles and math.isinf(cfg.sensor_range):
        raise ValueError(
            f"n_obstacles_range = {cfg.n_obstacles_range!r} allows more obstacles than "
            f"max_obstacles = {cfg.max_obstacles} (the observation's slots) with an infinite "
            "sensor_range; lower n_obstacles_range, raise max_obstacles or pass a finite "
            "sensor_range"
        )
    put(cfg, "n_obstacles_range", (lo, hi))


def check_robot_room(cfg: Any, room: float, scenario: str, set_by: str = "") -> None:
    """Refuse a robot too large to start ``room`` [m] from the nearest wall; ``set_by``
    names the fields that set the room, if any (the message then names them too)."""
    if cfg.robot.radius >= room:
        why = f" ({set_by})" if set_by else ""
        raise ValueError(
            f"robot_radius = {cfg.robot.radius:g} m is too large for {scenario}: its start "
            f"and goal are {room:g} m from a wall{why}; robot_radius must be below {room:g} m"
        )


def check_fits_lane(vehicle_radius: Any, lane_width: float, strict: bool = False) -> float:
    """``vehicle_radius`` [m] as a float, in (0, inf) and at most (``strict``: below) half
    the (checked) ``lane_width`` [m]; the relation's message names both fields, since
    either may be the one set.

    Raises:
        ValueError: naming the field and its range.
    """
    radius = check_real("vehicle_radius", vehicle_radius, 0.0, math.inf, low_open=True)
    half = 0.5 * lane_width
    if radius > half or (strict and radius == half):
        above, below = (">", "<") if strict else ("≥", "≤")
        raise ValueError(
            f"lane_width = {lane_width:g} m and vehicle_radius = {radius:g} m: a vehicle must "
            f"fit its lane, lane_width {above} 2 × vehicle_radius = {2 * radius:g} m (or "
            f"vehicle_radius {below} lane_width / 2 = {half:g} m)"
        )
    return radius
