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

An obstacle keeps its slot for as long as it stays in sensor range, and its id for
the whole episode. Nothing about the future (trajectories, intentions) is observed.
:func:`pack_observation` builds this dict (the env does, and so may tests);
:func:`parse_observation` reads it back.

Actions are symmetric float32 boxes in [-1, 1]; see :func:`action_to_velocity`.

Step ``info`` (every vo_gym env)::

    rewards         dict[str, float]  the named reward terms; the reward is their weighted sum
    is_success      bool              goal reached (stable-baselines3's convention)
    clearance       float             true distance between the robot's and the nearest
                                      obstacle's (or wall's) surfaces [m]
    time            float             simulated time since reset [s]
    outcome         str               only at an episode's last step: "success",
                                      "collision" or "timeout"
    collision_with  str               at the last step: "" or what was hit, e.g.
                                      "obstacle:3", "static:0", "wall"

``env.unwrapped.world_state()`` gives the ground truth (for logging and drawing only,
never for policies): robot position, velocity, heading, wheel state, every obstacle's
position, velocity, radius and id, the goal, the start and the walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vo_gym.gbm import GBMSpec

__all__ = [
    "ACTION_MODES",
    "ACTION_SIZES",
    "OBSTACLE_FIELDS",
    "ROBOT_FIELDS",
    "ControlSpec",
    "Observation",
    "action_to_velocity",
    "pack_observation",
    "parse_observation",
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

ACTION_MODES: tuple[str, ...] = ("velocity", "twist", "wheels")
"""velocity: (vx, vy) world frame, heading held; twist: (vx, vy, yaw_rate);
wheels: (steer_front, steer_rear, speed_front, speed_rear) targets."""

ACTION_SIZES: dict[str, int] = {"velocity": 2, "twist": 3, "wheels": 4}
"""Length of the action vector in each of :data:`ACTION_MODES`."""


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
    """

    robot: GBMSpec
    dt: float
    action_mode: str = "velocity"
    max_yaw_rate: float = 1.0
    obstacle_slots: int | None = None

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
        """Top body acceleration [m/s^2]."""
        return self.robot.max_accel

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


_OBS_KEYS = ("robot", "goal", "obstacles", "obstacle_mask", "obstacle_id")


def parse_observation(obs: dict[str, Any]) -> Observation:
    """Turn an env observation dict into an :class:`Observation` (valid obstacles only)."""
    missing = [k for k in _OBS_KEYS if k not in obs]
    if missing:
        raise KeyError(f"observation is missing keys {missing}; expected {list(_OBS_KEYS)}")
    robot = np.asarray(obs["robot"], dtype=np.float64)
    if robot.shape != (len(ROBOT_FIELDS),):
        raise ValueError(f"obs['robot'] must have shape ({len(ROBOT_FIELDS)},), got {robot.shape}")
    mask = np.asarray(obs["obstacle_mask"]).astype(bool)
    table = np.asarray(obs["obstacles"], dtype=np.float64).reshape(-1, len(OBSTACLE_FIELDS))[mask]
    return Observation(
        position=robot[0:2].copy(),
        velocity=robot[2:4].copy(),
        heading=float(robot[4]),
        yaw_rate=float(robot[5]),
        steer=robot[6:8].copy(),
        wheel_speed=robot[8:10].copy(),
        goal=np.asarray(obs["goal"], dtype=np.float64).copy(),
        obstacle_ids=np.asarray(obs["obstacle_id"])[mask].astype(np.int64),
        obstacle_positions=table[:, 0:2].copy(),
        obstacle_velocities=table[:, 2:4].copy(),
        obstacle_radii=table[:, 4].copy(),
    )


def pack_observation(
    robot: ArrayLike,
    goal: ArrayLike,
    obstacles: ArrayLike,
    ids: ArrayLike,
    *,
    obstacle_slots: int,
    slot_index: ArrayLike | None = None,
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

    Returns:
        ``robot`` (10,) float32, ``goal`` (2,) float32, ``obstacles`` (5K,) float32
        (zeros in empty slots), ``obstacle_mask`` (K,) int8, ``obstacle_id`` (K,)
        int32 (-1 in empty slots). Floats are rounded to float32 once.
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
    return {
        "robot": robot_arr,
        "goal": goal_arr,
        "obstacles": table.reshape(-1),
        "obstacle_mask": mask,
        "obstacle_id": slot_ids,
    }


def velocity_to_action(velocity: np.ndarray, spec: ControlSpec) -> np.ndarray:
    """World-frame velocity [m/s] -> ``velocity``-mode action in [-1, 1]^2 (float32).

    The velocity is first limited to ``spec.max_speed`` in norm.
    """
    v = np.asarray(velocity, dtype=np.float64).reshape(2)
    speed = float(np.hypot(v[0], v[1]))
    if speed > spec.max_speed:
        v = v * (spec.max_speed / speed)
    return np.clip(v / spec.max_speed, -1.0, 1.0).astype(np.float32)


def action_to_velocity(action: np.ndarray, spec: ControlSpec) -> np.ndarray:
    """``velocity``-mode action in [-1, 1]^2 -> world-frame velocity command [m/s].

    The action is clipped to the box, scaled by ``spec.max_speed``, then limited in
    norm to ``spec.max_speed`` (so the box corners do not exceed top speed). This is
    the env's own decoding (the first two entries of a ``twist`` action too), in plain
    float arithmetic so that both give the same bits.
    """
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0).tolist()
    vmax = spec.max_speed
    vx, vy = a[0] * vmax, a[1] * vmax
    speed = math.hypot(vx, vy)
    if speed > vmax:
        vx, vy = vx * vmax / speed, vy * vmax / speed
    return np.array((vx, vy))
