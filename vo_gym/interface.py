"""The contract between environments and policies: observation layout, control spec, actions.

Both ``envs`` and ``planners`` import this module; neither imports the other.

Observation (a ``gymnasium.spaces.Dict``)::

    robot          (10,)  float32  x, y [m], vx, vy [m/s, world], heading [rad],
                                   yaw_rate [rad/s], steer_front, steer_rear [rad, body],
                                   speed_front, speed_rear [m/s, signed]
    goal           (2,)   float32  goal (or current waypoint) position [m, world]
    obstacles      (5K,)  float32  slot i at [5i, 5i+5): x, y [m], vx, vy [m/s], radius [m];
                                   zeros if empty (flat, as stable-baselines3 prefers;
                                   ``.reshape(K, 5)`` gives one row per slot)
    obstacle_mask  (K,)   int8     1 where the slot holds an obstacle in sensor range
    obstacle_id    (K,)   int32    stable identity of the slot's obstacle, -1 if empty
    bounds         (4,)   float32  xmin, ymin, xmax, ymax of the walled arena [m, world]
    static_circles (3S,)  float32  slot j at [3j, 3j+3): x, y, radius [m] of a fixed round
                                   obstacle; zeros if empty (``.reshape(S, 3)``)
    static_mask    (S,)   int8     1 where the static slot holds a circle

An obstacle keeps its slot for as long as it stays in sensor range, and its id for
the whole episode. The walls and static circles are the map, which a policy may
know: they are always observed, exactly (no sensor range, no noise). Nothing about
the future (trajectories, intentions) is observed.
:func:`pack_observation` builds this dict (the env does, and so may tests);
:func:`parse_observation` reads it back (a dict without the map keys, built by older
code, reads as an unbounded arena without static circles).

Actions are symmetric float32 boxes in [-1, 1]; see :func:`action_to_velocity`.

Step ``info`` (every vo_gym env)::

    rewards         dict[str, float]  the named reward terms; the reward is their weighted sum
    is_success      bool              goal reached (stable-baselines3's convention)
    clearance       float             true distance between the robot's and the nearest
                                      obstacle's (or wall's) surfaces [m]
    time            float             simulated time since reset, steps × dt [s]
    outcome         str               only at a terminal step: "success" or "collision"
                                      (a truncation is the timeout: TimeLimit's, named
                                      "timeout" by envs.wrappers.EpisodeOutcome; Crowd
                                      names its own)
    collision_with  str               at the last step: "" or what was hit, e.g.
                                      "obstacle:3", "static:0", "wall"

``env.unwrapped.world_state()`` gives the ground truth (for logging and drawing only,
never for policies): robot position, velocity, heading, wheel state, every obstacle's
position, velocity, radius and id, the goal, the start and the walls.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vo_gym.gbm import GBMSpec

__all__ = [
    "ACTION_MODES",
    "ACTION_SIZES",
    "KINEMATICS",
    "OBSTACLE_FIELDS",
    "ROBOT_FIELDS",
    "STATIC_FIELDS",
    "ControlSpec",
    "Observation",
    "action_to_velocity",
    "pack_observation",
    "parse_observation",
    "unit_to_velocity",
    "velocity_to_action",
]

ROBOT_FIELDS: tuple[str, ...] = (
    "x",
    "y",
    "vx",
    "vy",
    "heading",
    "yaw_rate",
    "steer_front",
    "steer_rear",
    "speed_front",
    "speed_rear",
)
"""Names of the entries of ``obs["robot"]``, in order."""

OBSTACLE_FIELDS: tuple[str, ...] = ("x", "y", "vx", "vy", "radius")
"""Names of the columns of ``obs["obstacles"]``, in order."""

STATIC_FIELDS: tuple[str, ...] = ("x", "y", "radius")
"""Names of the columns of ``obs["static_circles"]``, in order."""

ACTION_MODES: tuple[str, ...] = ("velocity", "twist", "wheels")
"""velocity: (vx, vy) world frame, heading held; twist: (vx, vy, yaw_rate);
wheels: (steer_front, steer_rear, speed_front, speed_rear) targets."""

ACTION_SIZES: dict[str, int] = {"velocity": 2, "twist": 3, "wheels": 4}
"""Length of the action vector in each of :data:`ACTION_MODES`."""

KINEMATICS: tuple[str, ...] = ("gbm", "holonomic")
"""How the driven robot realises a velocity command: ``gbm``, through the GBM's steered
and driven wheels (:class:`vo_gym.gbm.WheelController`, limited steering rate and wheel
acceleration); ``holonomic``, at once, any velocity in the speed disc each step (as
CrowdNav's holonomic robot)."""


@dataclass(frozen=True)
class ControlSpec:
    """What a policy may know about the robot it drives: its model, limits and timing.

    Attributes:
        robot: the GBM geometry and limits.
        dt: control period, the time between two actions [s].
        action_mode: one of :data:`ACTION_MODES`.
        max_yaw_rate: yaw-rate command scale in ``twist`` mode [rad/s].
        obstacle_slots: K, the number of obstacle slots in the observation
            (``obs["obstacles"]`` has 5K entries); None when the spec is built
            without an env.
        position_noise: declared std of the Gaussian noise on measured obstacle
            positions [m] (0 when exact).
        velocity_noise: declared std of the Gaussian noise on measured obstacle
            velocities [m/s] (0 when exact).
        kinematics: how the robot realises a command, one of :data:`KINEMATICS`. With
            ``"holonomic"`` only ``robot``'s radius and top speed describe the robot (its
            wheel limits do not apply), and the action mode is ``"velocity"``.
    """

    robot: GBMSpec
    dt: float
    action_mode: str = "velocity"
    max_yaw_rate: float = 1.0
    obstacle_slots: int | None = None
    position_noise: float = 0.0
    velocity_noise: float = 0.0
    kinematics: str = "gbm"

    def __post_init__(self) -> None:
        if self.kinematics not in KINEMATICS:
            raise ValueError(
                f"ControlSpec.kinematics must be one of {list(KINEMATICS)}, got {self.kinematics!r}"
            )
        if self.kinematics == "holonomic" and self.action_mode != "velocity":
            raise ValueError(
                "ControlSpec.action_mode must be 'velocity' with kinematics='holonomic', got "
                f"{self.action_mode!r}"
            )

    @property
    def holonomic(self) -> bool:
        """True when any velocity of the speed disc is reached in one step."""
        return self.kinematics == "holonomic"

    @property
    def action_size(self) -> int:
        """Length of the action vector in this spec's ``action_mode``."""
        return ACTION_SIZES[self.action_mode]

    @property
    def max_speed(self) -> float:
        """Top body speed [m/s]."""
        return self.robot.max_speed

    @property
    def max_accel(self) -> float:
        """Top body acceleration [m/s^2], as the point model reads it: a velocity changes by
        at most ``max_accel * dt`` [m/s] in one control step.

        GBM: the wheels' acceleration limit (the point model is an approximation of the
        GBM's reachable set, :mod:`vo_gym.reachable`). Holonomic: ``2 * max_speed / dt``,
        the speed disc's diameter per step, so that the point model's disc around any
        velocity of the speed disc holds the whole speed disc, which is exactly what the
        robot can reach (:class:`vo_gym.reachable.HolonomicReach`).
        """
        if self.kinematics == "holonomic":
            return 2.0 * self.robot.max_speed / self.dt
        return self.robot.max_accel

    @property
    def max_velocity_change(self) -> float:
        """The largest velocity change of one control step [m/s]: ``max_accel * dt``."""
        if self.kinematics == "holonomic":
            return 2.0 * self.robot.max_speed
        return self.robot.max_accel * self.dt

    @property
    def radius(self) -> float:
        """Robot body radius [m]."""
        return self.robot.radius


@dataclass(frozen=True)
class Observation:
    """A parsed observation, float64, with only the valid obstacles (M of them).

    Attributes:
        position: robot position (2,) [m].
        velocity: robot velocity (2,) [m/s], world frame.
        heading: [rad]. yaw_rate: [rad/s].
        steer: wheel steering angles (front, rear) [rad]. wheel_speed: (front, rear) [m/s].
        goal: (2,) [m].
        obstacle_ids: (M,) int. obstacle_positions: (M, 2) [m].
        obstacle_velocities: (M, 2) [m/s]. obstacle_radii: (M,) [m].
        bounds: (4,) xmin, ymin, xmax, ymax of the walled arena [m]; ±inf when the
            observation carries no ``bounds``.
        static_circles: (S', 3) x, y, radius [m] of the S' static circles (valid
            slots only; none when the observation carries no static keys).
    """

    position: np.ndarray
    velocity: np.ndarray
    heading: float
    yaw_rate: float
    steer: np.ndarray
    wheel_speed: np.ndarray
    goal: np.ndarray
    obstacle_ids: np.ndarray
    obstacle_positions: np.ndarray
    obstacle_velocities: np.ndarray
    obstacle_radii: np.ndarray
    bounds: np.ndarray = field(default_factory=lambda: _UNBOUNDED.copy())
    static_circles: np.ndarray = field(default_factory=lambda: np.zeros((0, len(STATIC_FIELDS))))


_OBS_KEYS = ("robot", "goal", "obstacles", "obstacle_mask", "obstacle_id")
_STATIC_KEYS = ("static_circles", "static_mask")
_UNBOUNDED = np.array((-math.inf, -math.inf, math.inf, math.inf))
# ``mask.any()``, ``mask.all()``: the same reductions, without ndarray's Python wrappers
_any = functools.partial(np.logical_or.reduce, axis=None)
_all = functools.partial(np.logical_and.reduce, axis=None)


def parse_observation(obs: dict[str, Any]) -> Observation:
    """Turn an env observation dict into an :class:`Observation` (valid obstacles only)."""
    missing = [k for k in _OBS_KEYS if k not in obs]
    if missing:
        raise KeyError(f"observation is missing keys {missing}; expected {list(_OBS_KEYS)}")
    robot = np.asarray(obs["robot"], dtype=np.float64)
    if robot.shape != (len(ROBOT_FIELDS),):
        raise ValueError(f"obs['robot'] must have shape ({len(ROBOT_FIELDS)},), got {robot.shape}")
    mask = np.asarray(obs["obstacle_mask"]).astype(bool)
    table = np.asarray(obs["obstacles"], dtype=np.float64).reshape(-1, len(OBSTACLE_FIELDS))
    ids = np.asarray(obs["obstacle_id"])
    # Every slot full (or none): the rows as they are, without boolean indexing
    if not (mask.shape == ids.shape == table.shape[:1] and _all(mask)):
        table, ids = table[mask], ids[mask]
    if "bounds" in obs:
        bounds = np.array(obs["bounds"], dtype=np.float64)  # a copy
        if bounds.shape != (4,):
            raise ValueError(f"obs['bounds'] must have shape (4,), got {bounds.shape}")
    else:
        bounds = _UNBOUNDED.copy()
    present = [k for k in _STATIC_KEYS if k in obs]
    if not present:
        statics = np.zeros((0, len(STATIC_FIELDS)))
    else:
        if len(present) != len(_STATIC_KEYS):
            missing = sorted(set(_STATIC_KEYS) - set(present))
            raise KeyError(f"observation has {present} but is missing {missing}")
        static_mask = np.asarray(obs["static_mask"]).astype(bool)
        cells = np.asarray(obs["static_circles"], dtype=np.float64)
        if cells.shape != (len(STATIC_FIELDS) * static_mask.size,):
            raise ValueError(
                f"obs['static_circles'] must have shape ({len(STATIC_FIELDS) * static_mask.size},)"
                f" (3 per static_mask slot), got {cells.shape}"
            )
        statics = cells.reshape(-1, len(STATIC_FIELDS))
        if static_mask.ndim == 1 and not _any(static_mask):  # no circle: a fresh (0, 3)
            statics = np.zeros((0, len(STATIC_FIELDS)))
        else:
            statics = statics[static_mask]
    heading, yaw_rate = robot[4:6].tolist()
    return Observation(
        position=robot[0:2].copy(),
        velocity=robot[2:4].copy(),
        heading=heading,
        yaw_rate=yaw_rate,
        steer=robot[6:8].copy(),
        wheel_speed=robot[8:10].copy(),
        goal=np.array(obs["goal"], dtype=np.float64),  # a copy
        obstacle_ids=ids.astype(np.int64),
        obstacle_positions=table[:, 0:2].copy(),
        obstacle_velocities=table[:, 2:4].copy(),
        obstacle_radii=table[:, 4].copy(),
        bounds=bounds,
        static_circles=statics,
    )


def pack_observation(
    robot: ArrayLike,
    goal: ArrayLike,
    obstacles: ArrayLike,
    ids: ArrayLike,
    *,
    obstacle_slots: int,
    slot_index: ArrayLike | None = None,
    bounds: ArrayLike | None = None,
    static_circles: ArrayLike | None = None,
    static_slots: int = 0,
) -> dict[str, np.ndarray]:
    """Build an observation dict in the layout above; the inverse of :func:`parse_observation`.

    Args:
        robot: (10,) robot state in :data:`ROBOT_FIELDS` order [m, m/s, rad, rad/s].
        goal: (2,) goal or current waypoint [m].
        obstacles: (M, 5) rows of :data:`OBSTACLE_FIELDS` (x, y [m], vx, vy [m/s],
            radius [m]) of the M observed obstacles, M ≤ K.
        ids: (M,) their stable ids, ≥ 0.
        obstacle_slots: K, the number of obstacle slots.
        slot_index: (M,) distinct slot of each row in [0, K); rows fill slots 0..M-1
            in order when omitted.
        bounds: the walled arena as ((xmin, ymin), (xmax, ymax)) or (xmin, ymin, xmax,
            ymax) [m]; no ``bounds`` key when omitted.
        static_circles: (N, 3) rows of :data:`STATIC_FIELDS` (x, y, radius [m]),
            N ≤ S; they fill static slots 0..N-1 in order.
        static_slots: S, the number of static slots; no static keys when 0.

    Returns:
        ``robot`` (10,) float32, ``goal`` (2,) float32, ``obstacles`` (5K,) float32
        (zeros in empty slots), ``obstacle_mask`` (K,) int8, ``obstacle_id`` (K,)
        int32 (-1 in empty slots); with ``bounds``, ``bounds`` (4,) float32; with S > 0,
        ``static_circles`` (3S,) float32 (zeros in empty slots) and ``static_mask`` (S,)
        int8. Floats are rounded to float32 once.
    """
    k = int(obstacle_slots)
    robot_arr = np.array(robot, dtype=np.float32)
    if robot_arr.shape != (len(ROBOT_FIELDS),):
        raise ValueError(f"robot must have shape ({len(ROBOT_FIELDS)},), got {robot_arr.shape}")
    goal_arr = np.array(goal, dtype=np.float32)
    if goal_arr.shape != (2,):
        raise ValueError(f"goal must have shape (2,), got {goal_arr.shape}")
    rows = np.asarray(obstacles, dtype=np.float64)
    if rows.size == 0:
        rows = rows.reshape(0, len(OBSTACLE_FIELDS))
    m = rows.shape[0]
    if rows.shape != (m, len(OBSTACLE_FIELDS)) or m > k:
        raise ValueError(
            f"obstacles must have shape (M, {len(OBSTACLE_FIELDS)}) with M <= K = {k}, "
            f"got {rows.shape}"
        )
    id_arr = np.asarray(ids).reshape(-1)
    if id_arr.shape != (m,) or (m and id_arr.min() < 0):
        raise ValueError(f"ids must be {m} ids >= 0 (one per obstacle row), got {id_arr.tolist()}")
    table = np.zeros((k, len(OBSTACLE_FIELDS)), dtype=np.float32)
    mask = np.zeros(k, dtype=np.int8)
    slot_ids = np.full(k, -1, dtype=np.int32)
    if slot_index is None:
        table[:m] = rows
        mask[:m] = 1
        slot_ids[:m] = id_arr
    else:
        where = np.asarray(slot_index, dtype=np.int64).reshape(-1)
        distinct = where.shape == (m,) and len(set(where.tolist())) == m
        if not distinct or (m and (where.min() < 0 or where.max() >= k)):
            raise ValueError(
                f"slot_index must hold {m} distinct slots in [0, {k}), got {where.tolist()}"
            )
        table[where] = rows
        mask[where] = 1
        slot_ids[where] = id_arr
    obs = {
        "robot": robot_arr,
        "goal": goal_arr,
        "obstacles": table.reshape(-1),
        "obstacle_mask": mask,
        "obstacle_id": slot_ids,
    }
    if bounds is not None:
        box = np.array(bounds, dtype=np.float32).reshape(-1)
        if box.shape != (4,) or not (box[0] <= box[2] and box[1] <= box[3]):
            raise ValueError(
                "bounds must be ((xmin, ymin), (xmax, ymax)) with xmin <= xmax and "
                f"ymin <= ymax, got {np.asarray(bounds).tolist()}"
            )
        obs["bounds"] = box
    obs.update(_pack_statics(static_circles, static_slots))
    return obs


def _pack_statics(circles: ArrayLike | None, slots: int) -> dict[str, np.ndarray]:
    """``static_circles`` (3S,) float32 and ``static_mask`` (S,) int8; nothing when S = 0."""
    s = int(slots)
    n_fields = len(STATIC_FIELDS)
    rows = np.zeros((0, n_fields)) if circles is None else np.asarray(circles, dtype=np.float64)
    if rows.size == 0:
        rows = rows.reshape(0, n_fields)
    n = rows.shape[0]
    if s < 0 or rows.shape != (n, n_fields) or n > s:
        raise ValueError(
            f"static_circles must have shape (N, {n_fields}) with N <= static_slots = {s}, "
            f"got {rows.shape}"
        )
    if s == 0:
        return {}
    table = np.zeros((s, n_fields), dtype=np.float32)
    table[:n] = rows
    mask = np.zeros(s, dtype=np.int8)
    mask[:n] = 1
    return {"static_circles": table.reshape(-1), "static_mask": mask}


def velocity_to_action(velocity: np.ndarray, spec: ControlSpec) -> np.ndarray:
    """World-frame velocity [m/s] -> ``velocity``-mode action in [-1, 1]^2 (float32).

    The velocity is first limited to ``spec.max_speed`` in norm.
    """
    v = np.asarray(velocity, dtype=np.float64).reshape(2)
    speed = float(np.hypot(v[0], v[1]))
    vx, vy = v.tolist()
    vmax = spec.max_speed
    if speed > vmax:
        scale = vmax / speed
        vx, vy = vx * scale, vy * scale
    # np.clip's result, in floats, then rounded to float32 once
    ax, ay = vx / vmax, vy / vmax
    ax = -1.0 if ax < -1.0 else (1.0 if ax > 1.0 else ax)
    ay = -1.0 if ay < -1.0 else (1.0 if ay > 1.0 else ay)
    return np.array((ax, ay), dtype=np.float32)


def action_to_velocity(action: np.ndarray, spec: ControlSpec) -> np.ndarray:
    """``velocity``-mode action in [-1, 1]^2 -> world-frame velocity command [m/s].

    The action is clipped to the box, scaled by ``spec.max_speed``, then limited in
    norm to ``spec.max_speed`` (so the box corners do not exceed top speed). This is
    the env's own decoding (the first two entries of a ``twist`` action too), in plain
    float arithmetic so that both give the same bits.
    """
    a = np.asarray(action, dtype=np.float64).reshape(2).tolist()
    return np.array(unit_to_velocity(a[0], a[1], spec.max_speed))


def unit_to_velocity(ax: float, ay: float, max_speed: float) -> tuple[float, float]:
    """:func:`action_to_velocity` in plain floats: the action entries ``ax``, ``ay``
    clipped to [-1, 1] (NaN stays NaN), times ``max_speed`` [m/s], then limited in norm
    to ``max_speed``; returns (vx, vy) [m/s]."""
    ax = -1.0 if ax < -1.0 else (1.0 if ax > 1.0 else ax)
    ay = -1.0 if ay < -1.0 else (1.0 if ay > 1.0 else ay)
    vx, vy = ax * max_speed, ay * max_speed
    speed = math.hypot(vx, vy)
    if speed > max_speed:
        vx, vy = vx * max_speed / speed, vy * max_speed / speed
    return vx, vy
