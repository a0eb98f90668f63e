"""The Policy protocol, the planner base class and the stable-baselines3 adapter.

A policy is anything with ``reset(seed=None)`` and ``act(obs) -> action``, where ``obs``
is exactly what the env returned and ``action`` lies in the env's action space.
Planners are built from the env's :class:`~vo_gym.interface.ControlSpec` (robot
limits, radius, control period), never from the simulator.
"""

from __future__ import annotations

import abc
import logging
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from vo_gym.interface import (
    ROBOT_FIELDS,
    ControlSpec,
    Observation,
    parse_observation,
    velocity_to_action,
)

__all__ = ["PlanDebug", "Planner", "Policy", "control_spec_of"]

logger = logging.getLogger(__name__)


@runtime_checkable
class Policy(Protocol):
    """What the evaluator, the bench and the notebooks rely on."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Map an env observation to an action in the env's action space."""


class _Deferred:
    """A value built on first read: ``build(*args)``, then kept."""

    __slots__ = ("args", "build")

    def __init__(self, build: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self.build, self.args = build, args


class _DeferredField:
    """Descriptor of a :class:`PlanDebug` field whose value may be deferred
    (:meth:`PlanDebug.defer`): reading it builds the value once and stores it."""

    def __set_name__(self, owner: type, name: str) -> None:
        self._slot = f"_{name}_value"

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return None  # the dataclass default
        value = obj.__dict__.get(self._slot)
        if isinstance(value, _Deferred):
            value = obj.__dict__[self._slot] = value.build(*value.args)
        return value

    def __set__(self, obj: Any, value: Any) -> None:
        obj.__dict__[self._slot] = value


@dataclass
class PlanDebug:
    """What a planner planned at its last step, for drawing and notebooks.

    Attributes:
        chosen_velocity: the commanded world-frame velocity (2,) [m/s].
        ideal_velocity: the preferred velocity before avoidance (2,) [m/s].
        velocity_obstacles: the VOs used (a ``vo_gym.geometry.VelocityObstacle``) or None;
            planners defer building it (:meth:`defer`) to its first read, so a step whose
            debug nobody draws does not pay for it.
        forecast: predicted obstacle states with uncertainty (``vo_gym.prediction.Forecast``)
            or None.
        planned_positions: VO-MPC's planned robot positions (N+1, 2) [m], or None.
        planned_velocities: VO-MPC's planned velocities (N, 2) [m/s], or None.
        fallback: the fallback taken at this step ("" if none).
        slack: VO-MPC: the executed plan's worst VO penetration over its horizon [m], i.e.
            its largest slack with soft constraints (0: the plan satisfies every VO
            constraint).
        solve_time: time spent planning at this step [s].
        shielded: VO-MPC: the first planned velocity was inside the current uninflated VO
            and was replaced by a velocity outside it (:attr:`VOMPCConfig.shield`).
        relaxed: VO-MPC: the hard leading rows had no solution and the plan came from the
            all-soft problem (:attr:`VOMPCConfig.relax_hard_steps`).
        escaped: VO-MPC: the first planned velocity left the robot no escape and was
            replaced by the nearest reachable velocity that does
            (:attr:`VOMPCConfig.escape_check`).
    """

    chosen_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    ideal_velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    velocity_obstacles: Any = _DeferredField()
    forecast: Any = None
    planned_positions: np.ndarray | None = None
    planned_velocities: np.ndarray | None = None
    fallback: str = ""
    slack: float = 0.0
    solve_time: float = 0.0
    shielded: bool = False
    relaxed: bool = False
    escaped: bool = False

    def defer(self, name: str, build: Callable[..., Any], *args: Any) -> None:
        """Set the deferred field ``name`` (``"velocity_obstacles"``) to ``build(*args)``,
        computed when first read; ``args`` must not change until then (pass copies)."""
        if not isinstance(type(self).__dict__.get(name), _DeferredField):
            raise ValueError(f"name must be a deferred field of PlanDebug, got {name!r}")
        setattr(self, name, _Deferred(build, args))


def control_spec_of(env_or_spec: Any) -> ControlSpec:
    """The :class:`ControlSpec` of an env (wrapped or not), or the spec itself."""
    if isinstance(env_or_spec, ControlSpec):
        return env_or_spec
    unwrapped = getattr(env_or_spec, "unwrapped", env_or_spec)
    spec = getattr(unwrapped, "control_spec", None)
    if spec is None:
        # Vector envs: ask the first sub-env.
        getter = getattr(env_or_spec, "get_attr", None)
        if getter is not None:
            spec = getter("control_spec")[0]
    if not isinstance(spec, ControlSpec):
        raise TypeError(
            "planners are built from a vo_gym env (with .unwrapped.control_spec) or a "
            f"ControlSpec, got {type(env_or_spec).__name__}"
        )
    return spec


class Planner(abc.ABC):
    """Base class of the model-based planners: parses, plans a velocity, scales to an action.

    Subclasses implement :meth:`_plan`, returning a world-frame velocity [m/s], and may
    fill ``self.debug``. Fallbacks are counted in :attr:`fallbacks` and logged, never raised.
    """

    name: str = "planner"

    def __init__(self, spec: ControlSpec) -> None:
        if spec.action_mode != "velocity":
            raise ValueError(
                f"{type(self).__name__} drives the robot by velocity: the env's action_mode must "
                f"be 'velocity', got {spec.action_mode!r}"
            )
        self.spec = spec
        self.debug = PlanDebug()
        self.fallbacks: Counter[str] = Counter()
        self.steps = 0

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: clear the per-episode state and the fallback counts."""
        self.debug = PlanDebug()
        self.fallbacks = Counter()
        self.steps = 0
        self._reset(seed)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Plan for ``obs`` and return a ``velocity``-mode action in [-1, 1]^2 (float32).

        Raises:
            ValueError: ``obs['robot']`` (position [m], velocity [m/s], ...) or
                ``obs['goal']`` [m] holds NaN or inf, or the goal is not of shape (2,).
        """
        parsed = parse_observation(obs)
        _check_finite(parsed)
        velocity = np.asarray(self._plan(parsed), dtype=np.float64).reshape(2)
        if not (math.isfinite(velocity[0]) and math.isfinite(velocity[1])):
            self._count_fallback("non_finite_plan")
            velocity = np.zeros(2)
        self.debug.chosen_velocity = velocity
        self.steps += 1
        return velocity_to_action(velocity, self.spec)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """stable-baselines3-style ``predict`` so ``evaluate_policy`` can score planners.

        Accepts a single observation or a batch (leading axis, as from a VecEnv);
        for a batch the planner must be used with one env (the planner keeps state).
        """
        robot = np.asarray(observation["robot"])
        if robot.ndim == 1:
            return self.act(observation), state
        if robot.shape[0] != 1:
            raise ValueError(
                f"{type(self).__name__}.predict keeps per-episode state and drives one env; "
                f"got a batch of {robot.shape[0]} observations"
            )
        if episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0]):
            self.reset()
        single = {k: np.asarray(v)[0] for k, v in observation.items()}
        return self.act(single)[None, :], state

    @property
    def total_fallbacks(self) -> int:
        """Number of fallbacks taken since the last reset."""
        return sum(self.fallbacks.values())

    def _count_fallback(self, kind: str) -> None:
        self.fallbacks[kind] += 1
        self.debug.fallback = kind
        logger.debug("%s fallback %r at step %d", self.name, kind, self.steps)

    def _reset(self, seed: int | None) -> None:  # noqa: B027 - optional hook
        """Subclass hook for per-episode state."""

    @abc.abstractmethod
    def _plan(self, obs: Observation) -> np.ndarray:
        """Return the world-frame velocity command [m/s] for this observation."""


def _check_finite(obs: Observation) -> None:
    """Refuse a robot state or a goal with NaN or inf: no plan can be made from them."""
    if obs.goal.shape == (2,):
        # A sum is finite only if every term is (NaN and inf carry through; inf - inf is
        # NaN); a finite state whose sum overflows takes the full check below.
        total = obs.heading + obs.yaw_rate
        for part in (obs.position, obs.velocity, obs.steer, obs.wheel_speed, obs.goal):
            total += sum(part.tolist())
        if math.isfinite(total):
            return
    robot = np.concatenate(
        [obs.position, obs.velocity, [obs.heading, obs.yaw_rate], obs.steer, obs.wheel_speed]
    )
    if np.isfinite(robot).all() and obs.goal.shape == (2,) and np.isfinite(obs.goal).all():
        return
    bad = [name for name, value in zip(ROBOT_FIELDS, robot, strict=True) if not np.isfinite(value)]
    if bad:
        raise ValueError(
            f"obs['robot'] must be finite, got NaN or inf in {', '.join(bad)}: {robot.tolist()}"
        )
    if obs.goal.shape != (2,):
        raise ValueError(f"obs['goal'] must have shape (2,), got {obs.goal.shape}")
    if not np.all(np.isfinite(obs.goal)):
        raise ValueError(f"obs['goal'] must be finite, got {obs.goal.tolist()}")


def ideal_velocity(
    obs: Observation, spec: ControlSpec, slow_radius: float | None = None
) -> np.ndarray:
    """Preferred velocity: toward the goal at full speed, slowing within ``slow_radius`` [m].

    Inside ``slow_radius`` (default: the distance needed to brake at max_accel), the
    speed is reduced so the robot can stop at the goal.
    """
    to_goal = obs.goal - obs.position
    dist = float(np.hypot(to_goal[0], to_goal[1]))
    if dist < 1e-9:
        return np.zeros(2)
    v_max = spec.max_speed
    if slow_radius is None:
        # speed at which braking at max_accel stops at the goal: v = sqrt(2 a d)
        speed = min(v_max, math.sqrt(2.0 * spec.max_accel * dist), dist / spec.dt)
    else:
        speed = v_max * min(1.0, dist / slow_radius)
    return to_goal / dist * speed
