"""Hand-built scenes and a tiny kinematic closed-loop simulator for planner tests.

The robot is a point (a disc of ``spec.radius``) that follows the commanded world
velocity under the acceleration limit of its :class:`~vo_gym.interface.ControlSpec`:
each step the velocity moves toward the command by at most ``max_accel * dt`` [m/s] and
is limited to ``max_speed``, then the position advances by ``velocity * dt``. Obstacles
are discs moving at constant velocity. Observations follow the layout of
:mod:`vo_gym.interface` exactly (K slots, mask, stable ids), so any
:class:`~planners.base.Planner` can drive the robot.

Between two steps both robot and obstacles move on straight lines, so the closest
approach within a step is computed exactly (:func:`segment_min_distance`), not sampled.

Shared with the VO-MPC tests: import read-only, do not add planner-specific code here.
Import it as ``from _scenes import ...``: pytest's default (prepend) import mode puts
``tests/`` on ``sys.path`` (there is no ``tests/__init__.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from hypothesis import strategies as st

from vo_gym.gbm import GBMSpec
from vo_gym.interface import (
    OBSTACLE_FIELDS,
    ROBOT_FIELDS,
    ControlSpec,
    action_to_velocity,
    pack_observation,
)

__all__ = [
    "Obstacle",
    "Rollout",
    "Scene",
    "default_spec",
    "make_observation",
    "run_closed_loop",
    "segment_min_distance",
    "step_velocity",
]


def default_spec(
    dt: float = 0.1, max_speed: float = 1.5, max_accel: float = 1.5, radius: float = 0.4
) -> ControlSpec:
    """A velocity-mode ControlSpec with the given limits [s, m/s, m/s^2, m]."""
    robot = GBMSpec(radius=radius, max_wheel_speed=max_speed, max_wheel_accel=max_accel)
    return ControlSpec(robot=robot, dt=dt)


@dataclass(frozen=True)
class Obstacle:
    """A disc moving at constant velocity: start (2,) [m], velocity (2,) [m/s], radius [m]."""

    start: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.4


@dataclass(frozen=True)
class Scene:
    """Robot start/goal, obstacles and the observation format.

    Attributes:
        spec: the robot's control spec.
        start: robot start position (2,) [m].
        goal: goal position (2,) [m].
        obstacles: the moving discs.
        start_velocity: robot velocity at t = 0 (2,) [m/s].
        slots: K, the number of obstacle slots in the observation.
        slot_of: the slot of each obstacle (default: obstacle i in slot i); must be distinct
            and < K. Obstacles beyond the slot count are not observed.
        sensor_range: obstacles farther than this from the robot [m] are masked out.
        id_offset: obstacle i has id ``id_offset + i``.
    """

    spec: ControlSpec
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: Sequence[Obstacle] = ()
    start_velocity: tuple[float, float] = (0.0, 0.0)
    slots: int = 8
    slot_of: Sequence[int] | None = None
    sensor_range: float = np.inf
    id_offset: int = 100

    def obstacle_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start positions (H, 2) [m], velocities (H, 2) [m/s] and radii (H,) [m]."""
        h = len(self.obstacles)
        pos = np.array([o.start for o in self.obstacles], dtype=np.float64).reshape(h, 2)
        vel = np.array([o.velocity for o in self.obstacles], dtype=np.float64).reshape(h, 2)
        rad = np.array([o.radius for o in self.obstacles], dtype=np.float64).reshape(h)
        return pos, vel, rad


def make_observation(
    scene: Scene,
    position: np.ndarray,
    velocity: np.ndarray,
    obstacle_positions: np.ndarray,
    obstacle_velocities: np.ndarray,
    obstacle_radii: np.ndarray,
) -> dict[str, np.ndarray]:
    """An observation dict in the :mod:`vo_gym.interface` layout for the given state."""
    h = len(obstacle_radii)
    slot_of = list(range(h)) if scene.slot_of is None else list(scene.slot_of)
    speed = float(np.hypot(velocity[0], velocity[1]))
    steer = float(np.arctan2(velocity[1], velocity[0])) if speed > 0 else 0.0
    robot = np.zeros(len(ROBOT_FIELDS))
    robot[0:2] = position
    robot[2:4] = velocity
    robot[6:8] = steer
    robot[8:10] = speed
    seen = [
        i
        for i in range(h)
        if i < len(slot_of)
        and slot_of[i] < scene.slots
        and np.hypot(*(obstacle_positions[i] - position)) <= scene.sensor_range
    ]
    rows = np.column_stack(
        (
            np.asarray(obstacle_positions).reshape(h, 2)[seen],
            np.asarray(obstacle_velocities).reshape(h, 2)[seen],
            np.asarray(obstacle_radii).reshape(h)[seen],
        )
    )
    return pack_observation(
        robot,
        scene.goal,
        rows,
        [scene.id_offset + i for i in seen],
        obstacle_slots=scene.slots,
        slot_index=[slot_of[i] for i in seen],
    )


def step_velocity(velocity: np.ndarray, command: np.ndarray, spec: ControlSpec) -> np.ndarray:
    """The robot's next velocity [m/s]: toward ``command`` by at most max_accel*dt, capped."""
    dv = np.asarray(command, dtype=np.float64) - velocity
    step = float(np.hypot(dv[0], dv[1]))
    limit = spec.max_accel * spec.dt
    if step > limit:
        dv = dv * (limit / step)
    v = velocity + dv
    speed = float(np.hypot(v[0], v[1]))
    if speed > spec.max_speed:
        v = v * (spec.max_speed / speed)
    return v


def segment_min_distance(dp: np.ndarray, dv: np.ndarray, duration: float) -> np.ndarray:
    """min over t in [0, duration] of |dp + dv t| [m]; dp, dv (..., 2) [m, m/s]."""
    q = np.sum(dv * dv, axis=-1)
    t = np.clip(-np.sum(dp * dv, axis=-1) / np.where(q > 0, q, 1.0), 0.0, duration)
    t = np.where(q > 0, t, 0.0)
    gap = dp + dv * t[..., None]
    return np.hypot(gap[..., 0], gap[..., 1])


@dataclass
class Rollout:
    """What happened in a closed-loop run.

    Attributes:
        positions: robot positions (T+1, 2) [m]. velocities: robot velocities (T+1, 2) [m/s].
        commands: commanded velocities (T, 2) [m/s] (decoded from the actions).
        actions: the raw actions (T, 2).
        obstacle_positions: (T+1, H, 2) [m].
        clearance: (T, H) closest centre distance within each step minus the combined
            radius (robot + obstacle) [m]; < 0 means a collision.
        observations: the observation dicts given to the policy (T of them).
        reached: the robot came within ``goal_tolerance`` of the goal.
        steps: T, the number of steps taken.
    """

    positions: np.ndarray
    velocities: np.ndarray
    commands: np.ndarray
    actions: np.ndarray
    obstacle_positions: np.ndarray
    clearance: np.ndarray
    observations: list[dict[str, np.ndarray]] = field(default_factory=list)
    reached: bool = False
    steps: int = 0

    @property
    def min_clearance(self) -> float:
        """Smallest clearance over the run and all obstacles [m] (inf without obstacles)."""
        return float(self.clearance.min()) if self.clearance.size else float("inf")


def run_closed_loop(
    policy: object,
    scene: Scene,
    max_steps: int = 400,
    goal_tolerance: float = 0.15,
    on_step: Callable[[int, dict[str, np.ndarray], np.ndarray], None] | None = None,
) -> Rollout:
    """Drive the point robot with ``policy.act(obs)`` until the goal or ``max_steps``.

    The policy is reset first. ``on_step(k, obs, action)`` is called after each ``act``.
    The run stops when the robot is within ``goal_tolerance`` [m] of the goal.
    """
    spec = scene.spec
    policy.reset(seed=0)
    pos = np.asarray(scene.start, dtype=np.float64).copy()
    vel = np.asarray(scene.start_velocity, dtype=np.float64).copy()
    goal = np.asarray(scene.goal, dtype=np.float64)
    obs_pos, obs_vel, obs_rad = scene.obstacle_arrays()
    combined = obs_rad + spec.radius
    positions, velocities, commands, actions = [pos.copy()], [vel.copy()], [], []
    obstacle_track, clearance, observations = [obs_pos.copy()], [], []
    reached = float(np.hypot(*(pos - goal))) <= goal_tolerance
    steps = 0
    while not reached and steps < max_steps:
        obs = make_observation(scene, pos, vel, obs_pos, obs_vel, obs_rad)
        action = policy.act(obs)
        if on_step is not None:
            on_step(steps, obs, action)
        command = action_to_velocity(action, spec)
        new_vel = step_velocity(vel, command, spec)
        dmin = segment_min_distance(obs_pos - pos, obs_vel - new_vel, spec.dt)
        clearance.append(dmin - combined)
        pos = pos + new_vel * spec.dt
        vel = new_vel
        obs_pos = obs_pos + obs_vel * spec.dt
        observations.append(obs)
        actions.append(np.asarray(action))
        commands.append(command)
        positions.append(pos.copy())
        velocities.append(vel.copy())
        obstacle_track.append(obs_pos.copy())
        steps += 1
        reached = float(np.hypot(*(pos - goal))) <= goal_tolerance
    h = len(obs_rad)
    return Rollout(
        positions=np.array(positions),
        velocities=np.array(velocities),
        commands=np.array(commands).reshape(-1, 2),
        actions=np.array(actions).reshape(-1, 2),
        obstacle_positions=np.array(obstacle_track).reshape(len(obstacle_track), h, 2),
        clearance=np.array(clearance).reshape(len(clearance), h),
        observations=observations,
        reached=reached,
        steps=steps,
    )


def standard_scenes(spec: ControlSpec | None = None) -> dict[str, Scene]:
    """The hand-built encounters every planner is tested on: head-on (moving and
    static), 90° crossings from either side, overtaking a slow obstacle, two crossers."""
    spec = default_spec() if spec is None else spec
    return {
        "head_on": Scene(
            spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((12.0, 0.0), (-1.5, 0.0))], (1.5, 0.0)
        ),
        "head_on_static": Scene(spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((5.0, 0.0), radius=0.6)]),
        "crossing_90": Scene(spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((5.0, -3.4), (0.0, 1.0))]),
        "crossing_90_from_left": Scene(
            spec, (0.0, 0.0), (10.0, 0.0), [Obstacle((5.0, 4.0), (0.0, -1.2))]
        ),
        "overtaking": Scene(spec, (0.0, 0.0), (12.0, 0.0), [Obstacle((2.5, 0.0), (0.4, 0.0))]),
        "two_crossing": Scene(
            spec,
            (0.0, 0.0),
            (12.0, 0.0),
            [Obstacle((6.0, -4.0), (0.0, 1.0)), Obstacle((4.0, 3.0), (0.0, -0.8), 0.3)],
        ),
    }


# ------------------------------------------------------------------ hypothesis

finite32 = st.floats(-1.0e3, 1.0e3, width=32)


@st.composite
def packed_scenes(draw: st.DrawFn) -> tuple:
    """(robot, goal, rows, ids, K, slot_index, bounds, static rows, S), float32-exact."""
    k = draw(st.integers(1, 8))
    m = draw(st.integers(0, k))
    robot = draw(st.lists(finite32, min_size=len(ROBOT_FIELDS), max_size=len(ROBOT_FIELDS)))
    goal = draw(st.lists(finite32, min_size=2, max_size=2))
    cells = draw(st.lists(finite32, min_size=5 * m, max_size=5 * m))
    ids = draw(st.lists(st.integers(0, 2**31 - 1), min_size=m, max_size=m, unique=True))
    slots = draw(st.permutations(range(k)))[:m]
    slot_index = draw(st.sampled_from([None, slots]))
    rows = np.array(cells, dtype=np.float64).reshape(m, len(OBSTACLE_FIELDS))
    x = sorted(draw(st.lists(finite32, min_size=2, max_size=2)))
    y = sorted(draw(st.lists(finite32, min_size=2, max_size=2)))
    s = draw(st.integers(1, 4))
    n = draw(st.integers(0, s))
    static = np.array(draw(st.lists(finite32, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    bounds = ((x[0], y[0]), (x[1], y[1]))
    ids_arr = np.array(ids, dtype=np.int64)
    return np.array(robot), np.array(goal), rows, ids_arr, k, slot_index, bounds, static, s
