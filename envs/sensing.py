"""What the robot senses: its own state, the obstacles in range, the map, and the true
clearance.

The observation layout is :mod:`vo_gym.interface`'s; :func:`~vo_gym.interface.pack_observation`
builds it. A :class:`Sensor` lives for one episode: it remembers which obstacle holds
which slot (stable identity) and draws the measurement noise from the episode's
generator. Distances that decide what is seen use the true positions [m]. The map
(walls and static circles) is known: always observed, exactly.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from envs.config import EnvConfig
from vo_gym.gbm import GBMState
from vo_gym.interface import OBSTACLE_FIELDS, pack_observation

__all__ = ["Sensor", "clearance", "robot_row"]

# Up to this many obstacles :func:`clearance` and :meth:`Sensor.clearance` loop over
# floats, which is faster than numpy's calls on arrays this small (Sensor.clearance's
# loop: 2.4 against 4.2 µs at 12 obstacles, 3.3 against 4.3 at 20, 4.5 against 4.4 at
# 30; CPU time, round 4); beyond it, numpy. Both give the same bits (IEEE subtraction,
# product, sum and square root, in the same order).
_FLOAT_LOOP_MAX = 24


def _whole(buffer: np.ndarray) -> tuple[np.ndarray]:
    """The one view of a buffer that holds a single key's values: the buffer itself."""
    return (buffer,)


class _TemplateLayout(NamedTuple):
    """How :meth:`Sensor._pack_templates` lays out one observation structure (its keys,
    dtypes and sizes): per buffer (float32 first) its keys and the getter of its views,
    the key order, the getter that puts the views in it, and the float32 buffer's offsets."""

    groups: tuple[tuple[tuple[str, ...], Callable[[np.ndarray], tuple[np.ndarray, ...]]], ...]
    keys: tuple[str, ...]
    in_key_order: Callable[[tuple[np.ndarray, ...]], tuple[np.ndarray, ...]]
    goal_end: int
    obstacles_size: int


def _template_layout(packed: dict[str, np.ndarray]) -> _TemplateLayout:
    """The :class:`_TemplateLayout` of ``packed``'s structure, made once per structure
    (it depends on the keys, dtypes and sizes only, which a config fixes)."""
    signature = tuple((key, value.dtype, value.size) for key, value in packed.items())
    layout = _LAYOUTS.get(signature)
    if layout is not None:
        return layout
    dtypes = list(dict.fromkeys(dtype for _, dtype, _ in signature))
    groups = []
    for dt in dtypes:
        keys = tuple(key for key, dtype, _ in signature if dtype == dt)
        ends = np.cumsum([packed[key].size for key in keys]).tolist()
        parts = [slice(start, end) for start, end in zip([0, *ends], ends, strict=False)]
        views = operator.itemgetter(*parts) if len(parts) > 1 else _whole
        groups.append((keys, views))
    # robot, goal and obstacles lead the float32 buffer, in that order: the work buffer
    floats = dtypes.index(np.dtype(np.float32))
    groups.insert(0, groups.pop(floats))
    if groups[0][0][:3] != ("robot", "goal", "obstacles"):  # pragma: no cover
        raise RuntimeError("pack_observation's float32 keys must start robot, goal, obstacles")
    # the views come grouped by dtype; this puts them in the key order
    by_dtype = [key for keys, _ in groups for key in keys]
    layout = _TemplateLayout(
        groups=tuple(groups),
        keys=tuple(packed),
        in_key_order=operator.itemgetter(*[by_dtype.index(key) for key in packed]),
        goal_end=packed["robot"].size + packed["goal"].size,
        obstacles_size=packed["obstacles"].size,
    )
    if len(_LAYOUTS) >= _MAX_LAYOUTS:
        _LAYOUTS.clear()
    _LAYOUTS[signature] = layout
    return layout


_LAYOUTS: dict[tuple[tuple[str, np.dtype, int], ...], _TemplateLayout] = {}
_MAX_LAYOUTS = 64


def robot_row(state: GBMState, velocity: tuple[float, float], yaw_rate: float) -> tuple[float, ...]:
    """``obs["robot"]`` entries as floats: pose [m, rad] (heading wrapped to [-π, π]),
    world velocity [m/s], yaw rate [rad/s], steering angles [rad], wheel speeds [m/s]."""
    return (
        state.x,
        state.y,
        velocity[0],
        velocity[1],
        math.remainder(state.heading, math.tau),
        yaw_rate,
        state.steer_front,
        state.steer_rear,
        state.speed_front,
        state.speed_rear,
    )


class Sensor:
    """The sensor of one episode: obstacles in range in K slots with stable ids and
    Gaussian noise, and the known map (walls, up to S static circles).

    Args:
        config: the episode's config (``max_obstacles`` K, ``max_static_circles`` S,
            ``sensor_range`` [m], ``position_noise`` [m], ``velocity_noise`` [m/s]).
        radii: (H,) obstacle radii [m]; obstacle i has id i.
        rng: the generator of the measurement noise.
        bounds: the walled arena ((xmin, ymin), (xmax, ymax)) [m].
        static_circles: (N, 3) rows of x, y, radius [m] of the fixed round obstacles.
        bound: what moves (the robot's entries, the obstacles' rows) is clipped to
            ±``bound`` [m, m/s, rad, rad/s] in the observation.

    Raises:
        ValueError: more static circles than ``max_static_circles``.
    """

    def __init__(
        self,
        config: EnvConfig,
        radii: np.ndarray,
        rng: np.random.Generator,
        bounds: tuple[tuple[float, float], tuple[float, float]],
        static_circles: np.ndarray,
        bound: float = math.inf,
    ) -> None:
        circles = np.asarray(static_circles, dtype=np.float64).reshape(-1, 3)
        if circles.shape[0] > config.max_static_circles:
            raise ValueError(
                f"the layout has {circles.shape[0]} static circles, more than "
                f"max_static_circles = {config.max_static_circles}; raise max_static_circles "
                "at gymnasium.make"
            )
        self.static_slots = config.max_static_circles
        self._bounds = bounds
        self._static_circles = circles
        self.slots = config.max_obstacles
        self.sensor_range = config.sensor_range
        self.position_noise = config.position_noise
        self.velocity_noise = config.velocity_noise
        self._radii = radii
        self._rng = rng
        self._all_ids = np.arange(radii.size)
        self._slot_of: dict[int, int] = {}
        # What does not change within the episode, packed (and checked) once: the map
        # keys and, when every obstacle is always seen in its own slot, the slot mask,
        # ids and radii. Each observation gets copies (the caller may keep or change them).
        h = radii.size
        self._all_seen = h <= self.slots and math.isinf(self.sensor_range)
        packed = pack_observation(
            np.zeros(10),
            (0.0, 0.0),
            np.zeros((h, len(OBSTACLE_FIELDS))) if self._all_seen else np.zeros((0, 5)),
            self._all_ids if self._all_seen else self._all_ids[:0],
            obstacle_slots=self.slots,
            bounds=bounds,
            static_circles=circles,
            static_slots=self.static_slots,
        )
        self._bound = float(bound)
        self._noise = self.position_noise > 0.0 or self.velocity_noise > 0.0
        # what clearance() reads, as floats once per episode
        (x0, y0), (x1, y1) = bounds
        self._walls = (float(x0), float(x1), float(y0), float(y1))
        self._robot_radius = float(config.robot.radius)
        self._radii_list = radii.tolist() if 0 < h <= _FLOAT_LOOP_MAX else None
        if self._all_seen:
            self._pack_templates(packed)

    def observe(
        self,
        robot: tuple[float, ...],
        goal: tuple[float, float],
        positions: np.ndarray,
        velocities: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """The observation dict for robot entries ``robot`` (see :func:`robot_row`), goal
        [m] and the true obstacle positions (H, 2) [m] and velocities (H, 2) [m/s]."""
        if self._all_seen:
            return self._observe_all(robot, goal, positions, velocities)
        k = self.slots
        h = self._radii.size
        rows = np.zeros((0, len(OBSTACLE_FIELDS)))
        ids = self._all_ids[:0]
        slot_index = None
        if h:
            pos, vel = self._noisy(positions, velocities)
            if h <= k and math.isinf(self.sensor_range):
                # every obstacle always seen: obstacle i sits in slot i
                ids = self._all_ids
            else:
                ids, slot_index = self._assign_slots(robot[0], robot[1], positions)
                pos, vel = pos[ids], vel[ids]
            rows = np.empty((ids.size, len(OBSTACLE_FIELDS)))
            rows[:, 0:2] = pos
            rows[:, 2:4] = vel
            rows[:, 4] = self._radii[ids]
        obs = pack_observation(
            robot,
            goal,
            rows,
            ids,
            obstacle_slots=k,
            slot_index=slot_index,
            bounds=self._bounds,
            static_circles=self._static_circles,
            static_slots=self.static_slots,
        )
        self._clip(obs["robot"])
        self._clip(obs["obstacles"])
        return obs

    def clearance(self, x: float, y: float, positions: np.ndarray) -> float:
        """:func:`clearance` of the robot at (x, y) [m] among the true obstacle positions
        (H, 2) [m], with this episode's robot radius, radii, arena and static circles
        read once per episode."""
        return _clearance(
            x,
            y,
            self._robot_radius,
            self._walls,
            positions,
            self._radii,
            self._radii_list,
            self._static_circles,
        )

    def _clip(self, values: np.ndarray) -> None:
        """Clip ``values`` to ±bound in place (values within it keep their bits)."""
        np.minimum(values, self._bound, out=values)
        np.maximum(values, -self._bound, out=values)

    def _pack_templates(self, packed: dict[str, np.ndarray]) -> None:
        """Lay the observation out in one buffer per dtype (float32, int8, int32), filled
        with what does not change within the episode: the map, the slot mask and ids
        and the obstacles' radii (in :func:`~vo_gym.interface.pack_observation`'s key
        order within each buffer). :meth:`_observe_all` writes the robot, goal and
        obstacle states into the float32 buffer (the work buffer, kept), clips them
        there, copies each buffer once per step and hands out views of the copies, one
        per key, in ``packed``'s key order."""
        h = self._radii.size
        packed["obstacles"].reshape(self.slots, len(OBSTACLE_FIELDS))[:h, 4] = self._radii
        layout = _template_layout(packed)
        self._groups = [
            (np.concatenate([packed[key] for key in keys]), views) for keys, views in layout.groups
        ]
        self._keys = layout.keys
        self._in_key_order = layout.in_key_order
        work = self._groups[0][0]
        goal_end = layout.goal_end
        self._head = work[:goal_end]
        self._moving = work[: goal_end + layout.obstacles_size]
        table = work[goal_end : goal_end + h * len(OBSTACLE_FIELDS)].reshape(
            h, len(OBSTACLE_FIELDS)
        )
        self._table_pos = table[:, 0:2]
        self._table_vel = table[:, 2:4]
        self._high = np.array(self._bound, dtype=np.float32)  # 0-d: the cheapest operand
        self._low = np.array(-self._bound, dtype=np.float32)

    def _noisy(
        self, positions: np.ndarray, velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The measured obstacle positions [m] and velocities [m/s]: the true ones plus the
        sensor's Gaussian noise (positions drawn first, then velocities; none when zero)."""
        pos, vel = positions, velocities
        if self.position_noise > 0.0:
            pos = pos + self._rng.normal(0.0, self.position_noise, pos.shape)
        if self.velocity_noise > 0.0:
            vel = vel + self._rng.normal(0.0, self.velocity_noise, vel.shape)
        return pos, vel

    def _observe_all(
        self,
        robot: tuple[float, ...],
        goal: tuple[float, float],
        positions: np.ndarray,
        velocities: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """:meth:`observe` when every obstacle is seen, obstacle i in slot i: the
        :func:`~vo_gym.interface.pack_observation` layout and values, written into the
        work buffer of :meth:`_pack_templates`, clipped there and handed out as views
        of one copy per dtype."""
        self._head[...] = (*robot, *goal)
        if self._radii.size:
            if self._noise:
                positions, velocities = self._noisy(positions, velocities)
            self._table_pos[...] = positions
            self._table_vel[...] = velocities
        moving = self._moving  # the goal lies within the bound
        np.minimum(moving, self._high, out=moving)
        np.maximum(moving, self._low, out=moving)
        parts: tuple[np.ndarray, ...] = ()
        for buffer, views in self._groups:
            parts += views(buffer.copy())
        return dict(zip(self._keys, self._in_key_order(parts), strict=True))

    def _assign_slots(
        self, x: float, y: float, positions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Which obstacles are seen from (x, y) [m] (ids, ascending) and the slot of each.

        An obstacle keeps its slot while it stays among the K nearest in range; a newly
        seen one takes the lowest free slot, nearest first.
        """
        k = self.slots
        d = np.hypot(positions[:, 0] - x, positions[:, 1] - y)
        in_range = np.flatnonzero(d <= self.sensor_range)
        seen = in_range[np.argsort(d[in_range], kind="stable")][:k]
        seen_set = set(seen.tolist())
        slot_of = {i: s for i, s in self._slot_of.items() if i in seen_set}
        free = sorted(set(range(k)) - set(slot_of.values()))
        for i in seen.tolist():
            if i not in slot_of:
                slot_of[i] = free.pop(0)
        self._slot_of = slot_of
        visible = np.array(sorted(slot_of), dtype=np.int64)
        slots = np.array([slot_of[i] for i in visible.tolist()], dtype=np.int64)
        return visible, slots


def clearance(
    x: float,
    y: float,
    robot_radius: float,
    bounds: tuple[tuple[float, float], tuple[float, float]],
    obstacle_positions: np.ndarray,
    obstacle_radii: np.ndarray,
    static_circles: np.ndarray,
) -> float:
    """True surface distance from the robot at (x, y) [m] to the nearest obstacle, static
    circle (rows x, y, radius [m]) or wall of ``bounds`` [m]; negative when overlapping."""
    (x0, y0), (x1, y1) = bounds
    n = obstacle_radii.size
    return _clearance(
        x,
        y,
        robot_radius,
        (x0, x1, y0, y1),
        obstacle_positions,
        obstacle_radii,
        obstacle_radii.tolist() if 0 < n <= _FLOAT_LOOP_MAX else None,
        static_circles,
    )


def _clearance(
    x: float,
    y: float,
    robot_radius: float,
    walls: tuple[float, float, float, float],
    positions: np.ndarray,
    radii: np.ndarray,
    radii_list: list[float] | None,
    circles: np.ndarray,
) -> float:
    """:func:`clearance` with the arena as (x0, x1, y0, y1) [m] and, for at most
    ``_FLOAT_LOOP_MAX`` obstacles, their radii as a list: then a loop over floats (the
    first least value, as ``min()`` keeps it, a leading NaN included), else numpy; the
    same bits either way (IEEE operations in the same order)."""
    x0, x1, y0, y1 = walls
    best = min(x - x0, x1 - x, y - y0, y1 - y) - robot_radius
    if radii_list is not None:
        sqrt = math.sqrt
        nearest = None
        flat = iter(positions.ravel().tolist())
        for px, py, r in zip(flat, flat, radii_list, strict=True):
            dx = px - x
            dy = py - y
            d = sqrt(dx * dx + dy * dy) - r
            if nearest is None or d < nearest:
                nearest = d
        best = min(best, nearest - robot_radius)
    elif radii.size:
        rx, ry = positions[:, 0] - x, positions[:, 1] - y
        d = np.sqrt(rx * rx + ry * ry) - radii
        best = min(best, float(d.min()) - robot_radius)
    if circles.size:
        d = np.hypot(circles[:, 0] - x, circles[:, 1] - y) - circles[:, 2]
        best = min(best, float(d.min()) - robot_radius)
    return float(best)
