"""What a vo-gym env refuses, and why: reset options, layouts, actions, physics limits.

Every check raises ``ValueError`` naming the field (the config field, the reset
option or ``layout.<attribute>``) and what it must be. Units: metres, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from envs.config import ROBOT_ALIASES, EnvConfig
from envs.world import MAX_SUBSTEPS, substeps_for, wall_substeps
from vo_gym.validation import check_finite_array, check_real

if TYPE_CHECKING:
    from envs.layout import Layout

__all__ = [
    "SPACE_FIELDS",
    "SPEC_FIELDS",
    "action_floats",
    "check_layout",
    "check_substep_cap",
    "flag",
    "pop_overrides",
    "safe_substeps",
]

SPACE_FIELDS = ("max_obstacles", "max_static_circles", "action_mode")
"""Options of reset() that would change the spaces, so they are refused there."""
SPEC_FIELDS = ("robot", *ROBOT_ALIASES, "dt", "max_yaw_rate")
"""Options of reset() that would change the ControlSpec a planner was built from: a
planner must never run with another dt or robot than the env's, so they are refused."""

_FLOAT32 = np.dtype(np.float32)
_FLOAT64 = np.dtype(np.float64)


def pop_overrides(
    config: EnvConfig, options: dict[str, Any], scenario_options: Sequence[str], env_name: str
) -> dict[str, Any]:
    """Pop the config overrides out of ``options`` (leaving the scenario's) and return them.

    Raises:
        ValueError: a space or ControlSpec field, or an unknown option.
    """
    overrides = {k: options.pop(k) for k in list(options) if k in config.field_names()}
    for name in SPACE_FIELDS:
        if name in overrides:
            raise ValueError(
                f"{name} changes the spaces and can only be set at gymnasium.make, "
                "not in reset(options=...)"
            )
    for name in SPEC_FIELDS:
        if name in overrides:
            raise ValueError(
                f"{name} changes the ControlSpec a planner is built from and can only "
                f"be set at gymnasium.make (pass {name}=... to gymnasium.make), not in "
                "reset(options=...)"
            )
    unknown = sorted(set(options) - set(scenario_options))
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {unknown} for {env_name}; accepted: "
            f"{sorted(scenario_options)} and config fields {config.field_names()}"
        )
    return overrides


def flag(options: dict[str, Any], name: str) -> bool:
    """The boolean scenario option ``name`` (False when absent); only a real bool."""
    value = options.get(name, False)
    if not isinstance(value, bool | np.bool_):
        raise ValueError(
            f"reset option {name!r} must be True or False, got {type(value).__name__} {value!r}"
        )
    return bool(value)


def check_substep_cap(config: EnvConfig, speed: float, radius: float, name: str) -> None:
    """Refuse ``config`` if obstacles up to ``speed`` [m/s] and as small as ``radius`` [m]
    (set by the field ``name``) need more than ``MAX_SUBSTEPS`` substeps per step."""
    if speed <= 0.0 or not name:
        return
    robot = config.robot
    need = substeps_for(config.dt, robot.max_speed + speed, robot.radius + radius)
    if need > MAX_SUBSTEPS:
        raise ValueError(
            f"{name}: obstacles up to {speed:g} m/s with dt = {config.dt:g} s, "
            f"max_speed = {robot.max_speed:g} m/s and robot_radius = {robot.radius:g} m "
            f"need {need:.3g} physics substeps per step (at most {MAX_SUBSTEPS}); lower "
            f"{name}, dt or max_speed"
        )


def safe_substeps(
    config: EnvConfig, obstacle_speed: float, min_radius: float, speed_field: Callable[[], str]
) -> int:
    """Substeps per step that keep every contact: no obstacle or static disc (the
    smallest of radius ``min_radius`` [m], inf if none) crosses the robot, nor the robot
    a wall, within one substep. ``obstacle_speed`` is the obstacles' top speed [m/s].

    Raises:
        ValueError: more than ``MAX_SUBSTEPS`` are needed (naming the field that
            ``speed_field()`` returns).
    """
    robot = config.robot
    combined = robot.radius + (min_radius if np.isfinite(min_radius) else robot.radius)
    safe = max(
        substeps_for(config.dt, robot.max_speed + obstacle_speed, combined),
        wall_substeps(config.dt, robot.max_speed, robot.radius),
    )
    if safe > MAX_SUBSTEPS:
        raise ValueError(
            f"{speed_field()}: obstacles up to {obstacle_speed:.3g} m/s with "
            f"dt = {config.dt:g} s need {safe:.3g} physics substeps per step (at most "
            f"{MAX_SUBSTEPS}); slow the obstacles or lower dt"
        )
    return safe


def action_floats(action: Any, shape: tuple[int, ...]) -> list[float]:
    """``action`` as a list of finite floats of ``shape`` (not yet clipped).

    Raises:
        ValueError: non-numeric entries (strings, bools, ints beyond the float range),
            another shape, or NaN/inf.
    """
    if (
        type(action) is np.ndarray
        and ((dtype := action.dtype) is _FLOAT32 or dtype is _FLOAT64)
        and action.shape == shape
    ):
        # a float32 or float64 array of the right shape, what agents pass: tolist() gives
        # the floats that float() of each entry gives (exact: every float32 is a float64)
        values = action.tolist()
        if all(map(math.isfinite, values)):
            return values
        raise ValueError(f"action must be finite (no NaN or inf), got {values}")
    try:
        raw = np.asarray(action)
    except ValueError:  # a ragged nesting
        raw = np.asarray(None)
    if raw.dtype.kind not in "iuf":
        raise ValueError(
            "action must be an array of real numbers (not strings, bools, or numbers "
            f"beyond the float range), got {raw.dtype} {action!r:.60}"
        )
    if raw.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {raw.shape}")
    values = [float(x) for x in raw.tolist()]  # exact: every float32 is a float64
    if not all(map(math.isfinite, values)):
        raise ValueError(f"action must be finite (no NaN or inf), got {values}")
    return values


def check_layout(layout: Layout, bound: float) -> None:
    """Refuse a malformed :class:`~envs.layout.Layout` or one beyond ±``bound`` [m].

    Normalises ``start_heading`` to a float and ``static_circles`` to an (S, 3) array.
    """
    (x0, y0), (x1, y1) = _check_bounds(layout.bounds, bound)
    start = _check_point("layout.start", layout.start, bound)
    goal = _check_point("layout.goal", layout.goal, bound)
    layout.start_heading = check_real(
        "layout.start_heading", layout.start_heading, low_open=True, high_open=True
    )
    for name, (px, py) in (("layout.start", start), ("layout.goal", goal)):
        if not (x0 < px < x1 and y0 < py < y1):
            raise ValueError(
                f"{name} = ({px:g}, {py:g}) must lie inside the arena "
                f"(({x0:g}, {y0:g}), ({x1:g}, {y1:g}))"
            )
    radii = np.asarray(layout.radii, dtype=np.float64)
    if radii.shape != (layout.n_obstacles,):
        raise ValueError(
            f"layout radii must have shape ({layout.n_obstacles},) (one per obstacle), "
            f"got {radii.shape}"
        )
    if radii.size and not ((radii > 0.0) & np.isfinite(radii)).all():
        raise ValueError(f"obstacle radii must be in (0, inf), got {radii.tolist()}")
    statics = check_finite_array("layout.static_circles", layout.static_circles)
    statics = statics.reshape(-1, 3) if statics.size == 0 else statics
    if statics.ndim != 2 or statics.shape[1] != 3:
        raise ValueError(
            f"layout.static_circles must have shape (S, 3) (x, y, radius), got {statics.shape}"
        )
    if not (statics[:, 2] > 0.0).all():
        raise ValueError(
            f"layout.static_circles radii must be in (0, inf), got {statics[:, 2].tolist()}"
        )
    if (np.abs(statics[:, :2]) > bound).any():
        raise ValueError(f"layout.static_circles must lie within ±{bound:g} m")
    layout.static_circles = statics
    if layout.waypoints is not None:
        wps = check_finite_array("layout.waypoints", layout.waypoints)
        if wps.size == 0 or wps.ndim != 2 or wps.shape[1] != 2:
            raise ValueError(
                f"layout.waypoints must have shape (W, 2) with W >= 1, got {wps.shape}"
            )
        if (np.abs(wps) > bound).any():
            raise ValueError(f"layout.waypoints must lie within ±{bound:g} m")


def _check_point(name: str, value: Any, bound: float) -> np.ndarray:
    """A finite (2,) point within ±``bound`` [m], or ``ValueError`` naming it."""
    point = check_finite_array(name, value, (2,))
    if (np.abs(point) > bound).any():
        raise ValueError(f"{name} must lie within ±{bound:g} m, got {point.tolist()}")
    return point


def _check_bounds(bounds: Any, bound: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """A finite arena ((xmin, ymin), (xmax, ymax)) within ±``bound`` [m]."""
    try:
        arr = check_finite_array("layout.bounds", bounds, (2, 2))
    except ValueError as err:
        raise ValueError(f"{err} (layout.bounds is ((xmin, ymin), (xmax, ymax)))") from None
    (x0, y0), (x1, y1) = arr.tolist()
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"layout.bounds must have xmin < xmax and ymin < ymax, got {bounds}")
    if (np.abs(arr) > bound).any():
        raise ValueError(f"layout.bounds must lie within ±{bound:g} m, got {bounds}")
    return (x0, y0), (x1, y1)
