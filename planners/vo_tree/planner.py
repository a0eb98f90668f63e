"""``planners.make("vo-tree")``: Fiorini & Shiller's (1998) global search as a policy.

Every ``replan_period`` (default Δ = ``interval`` = 1 s) the planner searches the tree of
avoidance manoeuvres of :mod:`planners.vo_tree.search` from the measured robot state:
a node every Δ, children sampled from the reachable avoidance velocities (about 12 per
node), deepened level by level to ``depth`` (5), minimum motion time (``cost="time"``)
or minimum distance (``cost="distance"``). Between replans it commands the chosen
branch's velocity profile, which ramps linearly from one node's velocity to the next
over each interval, sampled at the env's control period (the GBM tracks it within its
wheel limits; the next search starts from the velocity actually reached).

Obstacle futures:

* **policy** (default): the constant-velocity forecast of the observation, each
  observed obstacle moving on at its measured velocity; static circles stand still.
  This is an ordinary policy: it sees only the observation.
* **oracle** (``future=ObstacleFuture(...)``): the obstacles' true positions over the
  episode, built by the bench wing from a copy of the env's motion
  (:func:`vo_gym.experiments.oracle.true_future`). For offline analysis only (is an episode
  avoidable at all?), never a policy to compare: it knows the future. Its times are
  measured from the episode's start; the planner's clock is its step count times
  ``dt``, so it must be reset with the env.

After each step ``policy.debug`` holds the current branch (node positions and
velocities) and ``solve_time``; ``policy.last_plan`` the :class:`TreePlan` and
``policy.decision_times`` the wall time of every search [s]. A root with no child that
keeps the safety margin (a plan that grazed an obstacle, tracked a few centimetres
off by the GBM) is searched again with the margin at 0 (fallback ``"tree_no_margin"``);
if still no child is collision-free, the child of largest clearance is taken
(``"tree_empty"``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.base import PlanDebug, Planner
from planners.vo_tree.search import TreePlan, TreeProblem, search_tree
from vo_gym.interface import ControlSpec, Observation
from vo_gym.validation import (
    check_choice,
    check_finite_array,
    check_int,
    check_real,
    replace_fields,
)

__all__ = [
    "COSTS",
    "FALLBACK_NO_MARGIN",
    "FALLBACK_TREE_EMPTY",
    "ObstacleFuture",
    "VOTreeConfig",
    "VOTreePlanner",
]

COSTS: tuple[str, ...] = ("time", "distance")
"""Accepted :attr:`VOTreeConfig.cost` values."""

FALLBACK_TREE_EMPTY = "tree_empty"
"""Fallback name: no child of the root was collision-free, even without the margin."""

FALLBACK_NO_MARGIN = "tree_no_margin"
"""Fallback name: no child of the root kept the safety margin; searched again without it."""


@dataclass(frozen=True)
class VOTreeConfig:
    """Options of the global search, validated at construction.

    Attributes:
        interval: Δ, the time between two nodes [s], in (0, 10].
        depth: the depth limit, in intervals [-], 1 to 10.
        grid_rings: rings of the child grid over the reachable disc [-], 1 to 10.
        grid_angles: points per ring [-], 3 to 64 (children per node:
            2 + grid_rings · grid_angles, 12 by default).
        cost: ``"time"`` (minimum motion time) or ``"distance"`` (minimum path length).
        safety_margin: added to robot radius + obstacle radius [m], in [0, 10].
        goal_radius: a branch reaches the goal within this distance [m], in (0, 10].
        substeps: collision checks per interval [-], 1 to 100.
        merge_position: branches ending within the same cell of this size merge [m],
            in [0, 10] (0: no merging).
        merge_velocity: ... and of this velocity cell [m/s], in [0, 10].
        max_nodes: most nodes kept per level (the cheapest by cost-to-go bound) [-],
            1 to 10,000,000.
        replan_period: time between two searches [s], in (0, 10]; None: ``interval``.
    """

    interval: float = 1.0
    depth: int = 5
    grid_rings: int = 2
    grid_angles: int = 5
    cost: str = "time"
    safety_margin: float = 0.1
    goal_radius: float = 0.25
    substeps: int = 10
    merge_position: float = 0.1
    merge_velocity: float = 0.1
    max_nodes: int = 20000
    replan_period: float | None = None

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put(
            "interval", check_real("VOTreeConfig.interval", self.interval, 0.0, 10.0, low_open=True)
        )
        put("depth", check_int("VOTreeConfig.depth", self.depth, 1, 10))
        put("grid_rings", check_int("VOTreeConfig.grid_rings", self.grid_rings, 1, 10))
        put("grid_angles", check_int("VOTreeConfig.grid_angles", self.grid_angles, 3, 64))
        check_choice("VOTreeConfig.cost", self.cost, COSTS)
        put(
            "safety_margin",
            check_real("VOTreeConfig.safety_margin", self.safety_margin, 0.0, 10.0),
        )
        put(
            "goal_radius",
            check_real("VOTreeConfig.goal_radius", self.goal_radius, 0.0, 10.0, low_open=True),
        )
        put("substeps", check_int("VOTreeConfig.substeps", self.substeps, 1, 100))
        for name in ("merge_position", "merge_velocity"):
            put(name, check_real(f"VOTreeConfig.{name}", getattr(self, name), 0.0, 10.0))
        put("max_nodes", check_int("VOTreeConfig.max_nodes", self.max_nodes, 1, 10_000_000))
        if self.replan_period is not None:
            put(
                "replan_period",
                check_real(
                    "VOTreeConfig.replan_period", self.replan_period, 0.0, 10.0, low_open=True
                ),
            )

    @property
    def period(self) -> float:
        """Time between two searches [s]."""
        return self.interval if self.replan_period is None else self.replan_period

    @classmethod
    def from_options(cls, base: VOTreeConfig | None = None, **options: Any) -> VOTreeConfig:
        """``base`` (default :class:`VOTreeConfig()`) with ``options`` replaced, names checked."""
        return replace_fields(base if base is not None else cls(), options, "vo-tree")


@dataclass(frozen=True)
class ObstacleFuture:
    """The obstacles' true positions over an episode, for the oracle mode.

    Attributes:
        times: (T,) increasing times from the episode's start [s], T ≥ 2.
        positions: (T, H, 2) obstacle centres at those times [m].
        radii: (H,) obstacle radii [m], > 0.

    Between samples positions are interpolated linearly; beyond the last sample each
    obstacle continues at its last sampled velocity (before the first: held).
    """

    times: np.ndarray
    positions: np.ndarray
    radii: np.ndarray

    def __post_init__(self) -> None:
        times = check_finite_array("ObstacleFuture.times", self.times, (None,))
        if times.size < 2 or np.any(np.diff(times) <= 0.0):
            raise ValueError(
                "ObstacleFuture.times must hold at least 2 strictly increasing times [s], "
                f"got {times.size} samples"
            )
        pos = check_finite_array("ObstacleFuture.positions", self.positions, (times.size, None, 2))
        radii = check_finite_array("ObstacleFuture.radii", self.radii, (pos.shape[1],))
        if np.any(radii <= 0.0):
            raise ValueError(f"ObstacleFuture.radii must be in (0, inf) [m], got {radii.tolist()}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "radii", radii)

    def at(self, t: np.ndarray) -> np.ndarray:
        """Positions (len(t), H, 2) [m] at times ``t`` (T',) from the episode's start [s]."""
        t = np.asarray(t, float).reshape(-1)
        times, pos = self.times, self.positions
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
        w = np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, None)
        return pos[k] + w[:, None, None] * (pos[k + 1] - pos[k])


class VOTreePlanner(Planner):
    """The global search of Fiorini & Shiller (1998), replanned every ``replan_period``.

    Build it from the env's :class:`~vo_gym.interface.ControlSpec` and a
    :class:`VOTreeConfig` and/or its fields as keywords; ``future`` switches to the
    oracle mode (see the module docstring).
    """

    name = "vo-tree"

    def __init__(
        self,
        spec: ControlSpec,
        config: VOTreeConfig | None = None,
        *,
        future: ObstacleFuture | None = None,
        **options: Any,
    ) -> None:
        super().__init__(spec)
        if config is not None and not isinstance(config, VOTreeConfig):
            raise ValueError(f"config must be a VOTreeConfig or None, got {type(config).__name__}")
        if future is not None and not isinstance(future, ObstacleFuture):
            raise ValueError(
                f"future must be an ObstacleFuture or None, got {type(future).__name__}"
            )
        self.config = VOTreeConfig.from_options(config, **options)
        self.future = future
        self.last_plan: TreePlan | None = None
        self.decision_times: list[float] = []
        self._plan_start = 0.0  # episode time of the last search [s]

    @property
    def oracle(self) -> bool:
        """True in the oracle mode (given the obstacles' true future)."""
        return self.future is not None

    def _reset(self, seed: int | None) -> None:
        self.last_plan = None
        self.decision_times = []
        self._plan_start = 0.0

    def _problem(self, obs: Observation, now: float, margin: float) -> TreeProblem:
        if self.future is not None:
            future = self.future

            def obstacles(t: np.ndarray) -> np.ndarray:
                return future.at(now + np.asarray(t, float))

            radii = future.radii
        else:
            p0, v0 = obs.obstacle_positions.copy(), obs.obstacle_velocities.copy()

            def obstacles(t: np.ndarray) -> np.ndarray:
                t = np.asarray(t, float).reshape(-1, 1, 1)
                return p0[None] + t * v0[None]

            radii = obs.obstacle_radii
        return TreeProblem(
            position=obs.position,
            velocity=obs.velocity,
            goal=obs.goal,
            radius=self.spec.radius + margin,
            max_speed=self.spec.max_speed,
            max_accel=self.spec.max_accel,
            obstacles=obstacles,
            obstacle_radii=np.asarray(radii, float),
            static_circles=obs.static_circles,
            bounds=obs.bounds,
        )

    def _plan(self, obs: Observation) -> np.ndarray:
        cfg = self.config
        dt = self.spec.dt
        now = self.steps * dt
        due = self.last_plan is None or now - self._plan_start >= cfg.period - 1e-9
        if due:
            start = time.perf_counter()
            plan = self._search(obs, now, cfg.safety_margin)
            if plan.empty and cfg.safety_margin > 0.0:
                self._count_fallback(FALLBACK_NO_MARGIN)
                plan = self._search(obs, now, 0.0)
            if plan.empty:
                self._count_fallback(FALLBACK_TREE_EMPTY)
            self.decision_times.append(time.perf_counter() - start)
            self.last_plan, self._plan_start = plan, now
        plan = self.last_plan
        assert plan is not None
        self.debug = PlanDebug(
            planned_positions=plan.positions,
            planned_velocities=plan.velocities,
            solve_time=self.decision_times[-1] if due else 0.0,
        )
        return self._command(plan, now + dt - self._plan_start)

    def _search(self, obs: Observation, now: float, margin: float) -> TreePlan:
        cfg = self.config
        return search_tree(
            self._problem(obs, now, margin),
            cfg.interval,
            cfg.depth,
            cfg.grid_rings,
            cfg.grid_angles,
            cfg.substeps,
            cfg.goal_radius,
            cfg.cost,
            cfg.merge_position,
            cfg.merge_velocity,
            cfg.max_nodes,
        )

    def _command(self, plan: TreePlan, s: float) -> np.ndarray:
        """The branch's velocity ``s`` [s] after its root: the linear ramp between nodes;
        the last node's velocity beyond the branch [m/s]."""
        vels = plan.velocities
        k = min(math.floor(s / self.config.interval), vels.shape[0] - 1)
        if k >= vels.shape[0] - 1:
            return vels[-1].copy()
        w = s / self.config.interval - k
        return vels[k] + w * (vels[k + 1] - vels[k])
