"""The VO-MPC planner: tracking, slot filling, warm starts, solving and the fallback."""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from planners.base import PlanDebug, Planner, ideal_velocity
from planners.vo import (
    PENETRATION_TOL,
    VOConfig,
    VOSelection,
    check_robot_model,
    in_any_vo,
    select_velocity,
    vo_penetration,
)
from planners.vo_mpc.config import FEASIBILITY_TOL, VOMPCConfig, default_config
from planners.vo_mpc.escape import EscapeScene, has_escape
from planners.vo_mpc.plans import (
    RADIUS_CAP_SLACK,
    braking_plan,
    combined_radii,
    shifted_duals,
    shifted_plan,
    wall_limits,
    within_limits,
)
from planners.vo_mpc.problem import (
    Problem,
    build_problem,
    declared_noise,
    relevant_tracks,
    trusted_steps,
    velocity_change_limit,
    with_static_circles,
)
from planners.vo_mpc.solver import PlanSolver, SolverError, casadi_solvers
from planners.vo_mpc.wheels import gbm_warm_start, horizon_frames, realised_plan
from vo_gym.geometry import velocity_obstacle
from vo_gym.interface import ControlSpec, Observation
from vo_gym.prediction import Forecast, ObstacleTracker
from vo_gym.reachable import observed_reach

__all__ = [
    "FALLBACK_BRAKE",
    "FALLBACK_HOLD",
    "FALLBACK_SHIFTED",
    "FALLBACK_VO",
    "FALLBACK_VO_LEAST",
    "LIMIT_REPAIR_TOL",
    "NEAR_ACTIVE",
    "RADIUS_CAP_SLACK",
    "SYMMETRY_NUDGE",
    "VOMPCPlanner",
]

logger = logging.getLogger(__name__)

FALLBACK_SHIFTED = "shifted_plan"
"""Fallback name: no plan; the previous plan, shifted by one step, was the least bad."""

FALLBACK_VO = "vo"
"""Fallback name: no plan; classic VO's velocity (its RAV not empty) was the least bad."""

FALLBACK_VO_LEAST = "vo_least_penetrating"
"""Fallback name: no plan; classic VO's least-penetrating velocity (its RAV empty) was the
least bad."""

FALLBACK_HOLD = "hold"
"""Fallback name: no plan; holding the current velocity was the least bad."""

FALLBACK_BRAKE = "brake"
"""Fallback name: no plan; braking at max deceleration was the least bad."""

FALLBACK_ORDER: tuple[str, ...] = (
    FALLBACK_SHIFTED,
    FALLBACK_VO,
    FALLBACK_VO_LEAST,
    FALLBACK_HOLD,
    FALLBACK_BRAKE,
)
"""The fallback candidates in the order that breaks ties of penetration and cost."""

LIMIT_REPAIR_TOL = 0.05
"""[m²/s²] With soft constraints, a solver's plan that exceeds the squared speed or
velocity-change limits by at most this much is pulled inside them instead of rejected."""

HOLD_MIN_SPEED = 1e-6
"""[m/s] Below this speed holding the velocity is braking, and is not a separate candidate."""

NEAR_ACTIVE = 0.05
"""[m] A VO constraint counts as (nearly) active when its value exceeds −NEAR_ACTIVE."""

SYMMETRY_NUDGE = 0.1
"""[-] Lateral warm-start nudge off an exact collision course, as a fraction of v_max."""

SECOND_START_GAP = 0.25
"""With ``vo_warm_start``: the gap between classic VO's velocity and the solved plan's
first one, as a fraction of the max speed, beyond which the second start is solved."""

SIDE_START_ANGLE = math.radians(60.0)
"""[rad] With ``extra_starts``: how far the ``"left"`` and ``"right"`` starts turn the ideal
velocity."""

SHIELD_RINGS = 12
"""Rings of the shield's local search about a shielded first velocity: radii
:data:`SHIELD_FIRST_RADIUS`·1.5^i [m/s], i = 0..SHIELD_RINGS−1, up to the speed disc's
diameter."""

SHIELD_FIRST_RADIUS = 0.01
"""[m/s] The innermost ring of the shield's local search."""

SHIELD_ANGLES = 32
"""Directions per ring of the shield's local search."""


def _nearest(points: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The row of ``points`` (M >= 1, 2) nearest to ``v`` (2,) [m/s]; the first on a tie."""
    gap = np.hypot(points[:, 0] - v[0], points[:, 1] - v[1])
    return points[int(np.argmin(gap))]


def _shield_offsets(max_change: float) -> np.ndarray:
    """Offsets (M, 2) [m/s] of the shield's local search: rings of geometrically growing
    radius (at most ``max_change``) of :data:`SHIELD_ANGLES` directions each."""
    radii = SHIELD_FIRST_RADIUS * 1.5 ** np.arange(SHIELD_RINGS)
    radii = np.unique(np.minimum(radii, max_change))
    theta = np.arange(SHIELD_ANGLES) * (2.0 * math.pi / SHIELD_ANGLES)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return (radii[:, None, None] * ring[None]).reshape(-1, 2)


def _first_vos(
    position: np.ndarray, forecast: Forecast, slots: np.ndarray, combined: np.ndarray, tau: float
) -> Any:
    """The VOs of the first planned step against the slotted obstacles (debug)."""
    return velocity_obstacle(
        position, forecast.positions[slots, 0], forecast.velocities[slots, 0],
        combined[slots, 1], tau,
    )  # fmt: skip


class _Solution(NamedTuple):
    """An accepted solve: the plan (N, 2) [m/s], the multipliers (or None) and the plan's
    worst VO value over slots and steps, at least 0 (its largest needed slack) [m]."""

    plan: np.ndarray
    lam: np.ndarray | None
    slack: float


class VOMPCPlanner(Planner):
    """VO-MPC: receding-horizon velocity planning with VO constraints on Kalman forecasts.

    Build it from the env's :class:`~vo_gym.interface.ControlSpec` and either a
    :class:`VOMPCConfig` or its fields as keyword arguments (or both: the keywords override
    the config). The CasADi problem is built (and with ``jit`` compiled) once, here;
    :attr:`builds` counts the builds.

    **Solvers.** :attr:`solvers` are tried in order, from the same warm start, until one
    returns a plan that passes the check (finite, within :data:`FEASIBILITY_TOL` of every
    constraint of :attr:`problem`); then the fallback chain takes over. By default they are
    the CasADi solvers of the config (:func:`~planners.vo_mpc.solver.casadi_solvers`: the
    configured Hessian, then the exact one with ``retry_exact``). Pass ``solvers`` (any
    objects implementing :class:`~planners.vo_mpc.solver.PlanSolver`) to inject others, or
    assign :attr:`solvers` between steps (e.g. a solver that fails, to exercise the
    fallbacks); every plan they return is checked like the CasADi ones.

    After each :meth:`act`, ``self.debug`` holds the forecast, the VOs of the first step
    (against the slotted obstacles, combined radii with inflation and margin), the planned
    positions (N+1, 2) and velocities (N, 2), the fallback taken, the executed plan's
    worst VO penetration (``slack`` [m]) and the solve time; :attr:`last_status` holds the
    solver's return status and :attr:`retries` counts the episode's re-solves by the
    second and later solvers (by default the exact-Hessian retry; fallbacks are in
    :attr:`fallbacks`). :attr:`soft_steps` counts the episode's steps whose accepted plan
    has non-zero slack (a VO value above :data:`FEASIBILITY_TOL`); :attr:`counters` has
    them all for a benchmark to read at an episode's end.
    """

    name = "vo-mpc"

    def __init__(
        self,
        spec: ControlSpec,
        config: VOMPCConfig | None = None,
        *,
        solvers: Sequence[PlanSolver] | None = None,
        **options: Any,
    ) -> None:
        super().__init__(spec)
        if config is not None and not isinstance(config, VOMPCConfig):
            raise ValueError(f"config must be a VOMPCConfig or None, got {type(config).__name__}")
        base = config if config is not None else default_config(spec.kinematics)
        self.config = VOMPCConfig.from_options(base, **options)
        cfg = self.config
        check_robot_model(spec, cfg.robot_model, "VOMPCConfig")
        self.tracker = ObstacleTracker(declared_noise(cfg.tracker_config(spec.dt), spec))
        self._vo_fallback = VOConfig(
            tau=cfg.tau if cfg.shield_tau is None else cfg.shield_tau,
            safety_margin=cfg.safety_margin,
            robot_model=cfg.robot_model,
        )
        if cfg.robot_model == "gbm" and cfg.step_dt not in (None, spec.dt):
            raise ValueError(
                f"VOMPCConfig.step_dt must be None or the control period {spec.dt!r} s with "
                f"robot_model='gbm' (the wheel state is propagated per control step; the "
                f"GBM's default: pass robot_model='point' for coarser steps), got "
                f"{cfg.step_dt!r}"
            )
        self._waypoints = np.asarray(cfg.waypoints, dtype=np.float64).reshape(-1, 2)
        self.builds = 0
        self.problem: Problem = self._build(spec.dt if cfg.step_dt is None else cfg.step_dt)
        """The parametric NLP: sizes, parameter packing and the constraint function."""
        own = solvers is None
        if solvers is None:
            solvers = casadi_solvers(cfg, self.problem, spec.max_speed)
        self.solvers: tuple[PlanSolver, ...] = tuple(solvers)
        """Tried in order at each step until one's plan passes the check (may be replaced)."""
        # relax_hard_steps re-solves with the planner's own CasADi solvers only: injected
        # (or reassigned) solvers are the whole solve, then the fallbacks
        self._own_solvers = self.solvers if own else None
        self._relaxed: tuple[Problem, tuple[PlanSolver, ...]] | None = None  # all-soft
        self._reset(None)

    # --- construction -------------------------------------------------------------------

    def _build(self, step_dt: float) -> Problem:
        start = time.perf_counter()
        problem = build_problem(self.config, self.spec, step_dt)
        self.builds += 1
        logger.debug(
            "VO-MPC problem built in %.3f s (N=%d, K=%d, %s)",
            time.perf_counter() - start,
            problem.n_steps,
            problem.n_slots,
            self.config.solver,
        )
        return problem

    def _reset(self, seed: int | None) -> None:
        k = self.config.constraint_slots
        self.tracker.reset()
        self._plan_prev: np.ndarray | None = None  # (N, 2) last plan [m/s]
        self._shifts: int | None = None  # shifts of the last solved plan; None: not solved
        self._lam_prev: np.ndarray | None = None  # multipliers of the last solve
        self._slot_ids = np.full(k, -1, dtype=np.int64)
        self._waypoint_index = 0
        self.last_status = ""  # the solver's return status at the last attempt
        self.retries = 0  # re-solves by a later solver in this episode
        self.repairs = 0  # solver plans pulled inside the limits, then accepted
        self.soft_steps = 0  # steps whose accepted plan has non-zero slack in this episode
        self.shielded_steps = 0  # steps whose first velocity the shield replaced
        self.relaxed_steps = 0  # steps solved by the all-soft problem (relax_hard_steps)
        self.escape_steps = 0  # first velocities replaced for one with an escape
        self.second_starts = 0  # solves from classic VO's velocity (vo_warm_start)
        self.second_wins = 0  # ... whose plan was kept
        self.extra_solves = 0  # solves from the extra starts (extra_starts)
        self.extra_wins = 0  # ... whose plan was kept
        self._selection: VOSelection | None = None  # classic VO's step, once per act()

    @property
    def counters(self) -> dict[str, int]:
        """This episode's counts: ``steps``, ``soft_steps`` (accepted plans with non-zero
        slack), ``shielded_steps`` (first velocities the shield replaced), ``retries``,
        ``repairs`` (plans pulled inside the limits and accepted), ``fallbacks`` (all
        kinds) and one ``fallback:<kind>`` each."""
        counts = {
            "steps": self.steps,
            "soft_steps": self.soft_steps,
            "shielded_steps": self.shielded_steps,
            "relaxed_steps": self.relaxed_steps,
            "escape_steps": self.escape_steps,
            "second_starts": self.second_starts,
            "second_wins": self.second_wins,
            "extra_starts": self.extra_solves,
            "extra_wins": self.extra_wins,
            "retries": self.retries,
            "repairs": self.repairs,
            "fallbacks": self.total_fallbacks,
        }
        counts.update({f"fallback:{k}": v for k, v in sorted(self.fallbacks.items())})
        return counts

    # --- one step -----------------------------------------------------------------------

    def _plan(self, obs: Observation) -> np.ndarray:
        start = time.perf_counter()
        cfg, problem = self.config, self.problem
        self.debug = PlanDebug()
        self._selection = None
        self.tracker.observe(obs, self._plan_prev, self.spec.radius)  # (the plan: rollouts')
        forecast = with_static_circles(
            self.tracker.forecast(problem.n_steps, dt=problem.step_dt), obs.static_circles
        )
        waypoint = self._waypoint(obs.position, obs.goal)
        toward = obs if waypoint is obs.goal else dataclasses.replace(obs, goal=waypoint)
        ideal = ideal_velocity(toward, self.spec)
        combined = combined_radii(
            forecast, obs.position, self.spec.radius + self.config.safety_margin, self.spec.radius
        )
        slots = self._select_slots(forecast, obs.position, combined)
        n = problem.n_steps
        positions, velocities = forecast.positions[slots, :n], forecast.velocities[slots, :n]
        active = None
        if cfg.adaptive_horizon:
            trusted = trusted_steps(forecast, n, cfg.trust_inflation, cfg.min_trusted_steps)
            active = (np.arange(n)[None, :] < trusted[slots, None]).astype(np.float64)
        gbm = cfg.robot_model == "gbm"
        if gbm:
            x0 = gbm_warm_start(self.spec.robot, obs, problem.step_dt, self._plan_prev, ideal, n)
        else:
            x0 = self._warm_start(obs.velocity)
        frames = horizon_frames(self.spec.robot, obs, problem.step_dt, x0, ideal) if gbm else None
        params = problem.pack(
            obs.position,
            obs.velocity,
            waypoint,
            positions,
            velocities,
            combined[slots, 1 : n + 1],
            active,
            wall_limits(obs.bounds, obs.position, self.spec.radius + self.config.safety_margin),
            frames,
        )
        lam0 = (
            shifted_duals(self._lam_prev, self._slot_ids, forecast.ids[slots], n)
            if cfg.warm_start_duals
            else None
        )
        self._slot_ids = np.full(problem.n_slots, -1, dtype=np.int64)
        self._slot_ids[: len(slots)] = forecast.ids[slots]

        x0 = self._break_symmetry(x0, params, obs.position, positions, velocities)
        solution = self._solve(params, problem.decision(x0, params), lam0, obs)
        relax = cfg.relax_hard_steps and problem.soft and problem.hard_steps
        if solution is None and relax and self.solvers is self._own_solvers:
            solution = self._solve_relaxed(params, x0, lam0, obs)
        if solution is not None and cfg.vo_warm_start:
            solution = self._second_start(solution, params, obs, ideal)
        if solution is not None and cfg.extra_starts:
            solution = self._extra_starts(solution, params, obs, ideal)
        if solution is None:
            self._lam_prev = None
            plan, self.debug.slack = self._fallback(obs, ideal, params)
        else:
            plan, self._lam_prev, self._shifts = solution.plan, solution.lam, 0
            self.debug.slack = solution.slack
            if solution.slack > FEASIBILITY_TOL:
                self.soft_steps += 1
        plan = self._within_limits(plan, obs)
        if cfg.shield:
            plan = self._shield(plan, obs, ideal)
        if cfg.escape_check:
            plan = self._escape(plan, obs, ideal)
        self._plan_prev = plan

        self.debug.ideal_velocity = ideal
        self.debug.forecast = forecast
        # the step-1 VOs, built when read; forecast and combined are this step's own
        self.debug.defer("velocity_obstacles", _first_vos, obs.position.copy(), forecast,
                         slots, combined, cfg.tau)  # fmt: skip
        self.debug.planned_velocities = plan.copy()
        positions = np.empty((n + 1, 2))  # p_0, then p_0 + step_dt * (v_1 + ... + v_k)
        positions[0] = obs.position
        travelled = np.cumsum(plan, axis=0, out=positions[1:])
        travelled *= problem.step_dt
        travelled += obs.position
        self.debug.planned_positions = positions
        self.debug.solve_time = time.perf_counter() - start
        return plan[0].copy()

    def _vo_selection(self, obs: Observation, ideal: np.ndarray) -> VOSelection:
        """Classic VO's step on ``obs`` (the measured obstacles, VO-MPC's shield_tau and margin,
        its robot model), computed once per :meth:`act` for the shield and the fallback."""
        if self._selection is None:
            gbm = self.config.robot_model == "gbm"
            self._selection = select_velocity(
                self.spec,
                obs.velocity,
                ideal,
                obs.obstacle_positions - obs.position,
                obs.obstacle_velocities,
                obs.obstacle_radii,
                self._vo_fallback,
                position=obs.position,
                bounds=obs.bounds,
                static_circles=obs.static_circles,
                reach=observed_reach(obs, self.spec) if gbm else None,
            )
        return self._selection

    def _shield(self, plan: np.ndarray, obs: Observation, ideal: np.ndarray) -> np.ndarray:
        """``plan`` (N, 2) [m/s] with its first velocity out of the current uninflated VO.

        The first velocity is tested against classic VO's VO^tau of the obstacles as
        measured now (radius + ``safety_margin``, horizon ``shield_tau``, walls and static
        circles). Inside, and classic VO's RAV not empty: it becomes the free reachable
        velocity nearest to it (``shield_target="nearest"``: among classic VO's RAV
        samples and a local search of rings about it, :func:`_shield_offsets`) or
        classic VO's choice (``"vo"``), and the rest of the plan is pulled inside the
        limits from there. When RAV is empty, with ``shield_empty_rav`` the first
        velocity becomes classic VO's empty-RAV choice (least penetrating, or braking) if
        it penetrates deeper than that choice; otherwise the plan is returned as it is."""
        vo_args = (
            obs.obstacle_positions - obs.position,
            obs.obstacle_velocities,
            obs.obstacle_radii,
            self._vo_fallback,
        )
        where = {"position": obs.position, "bounds": obs.bounds}
        where["static_circles"] = obs.static_circles
        if not in_any_vo(self.spec, plan[:1], *vo_args, **where)[0]:
            return plan
        selection = self._vo_selection(obs, ideal)
        if selection.rav_empty:
            if not self.config.shield_empty_rav:
                return plan
            worst = vo_penetration(self.spec, plan[:1], *vo_args, **where)[0]
            if worst <= selection.penetration + PENETRATION_TOL:
                return plan
            safe = selection.velocity
        elif self.config.shield_target == "vo":
            safe = selection.velocity
        else:
            free = selection.candidates[selection.free]
            local = plan[0] + _shield_offsets(self.spec.max_velocity_change)
            local = local[self._reachable(local, obs)]
            local = local[~in_any_vo(self.spec, local, *vo_args, **where)]
            safe = _nearest(np.concatenate([free, local]), plan[0])
        self.shielded_steps += 1
        self.debug.shielded = True
        return self._with_first(plan, safe, obs, "shield")

    def _escape(self, plan: np.ndarray, obs: Observation, ideal: np.ndarray) -> np.ndarray:
        """``plan`` (N, 2) [m/s] with a first velocity that has an escape
        (:attr:`VOMPCConfig.escape_check`): the plan as it is if its own has one, or if
        no candidate does; else its first velocity replaced by the nearest candidate
        with one (classic VO's reachable samples, braking and holding) and the rest
        pulled inside the limits."""
        spec = self.spec
        r = spec.radius
        circles = obs.static_circles.reshape(-1, 3)
        x0, y0, x1, y1 = (float(b) for b in obs.bounds)
        scene = EscapeScene(
            position=obs.position,
            dt=spec.dt,
            max_speed=spec.max_speed,
            max_change=spec.max_velocity_change,
            horizon=self.config.escape_horizon,
            obstacle_positions=np.concatenate(
                [obs.obstacle_positions.reshape(-1, 2), circles[:, :2]]
            ),
            obstacle_velocities=np.concatenate(
                [obs.obstacle_velocities.reshape(-1, 2), np.zeros((circles.shape[0], 2))]
            ),
            combined_radii=np.concatenate([obs.obstacle_radii.reshape(-1), circles[:, 2]])
            + (r + self.config.escape_margin),
            inner_bounds=np.array([x0 + r, y0 + r, x1 - r, y1 - r]),
        )
        if has_escape(plan[:1], scene)[0]:
            return plan
        brake = braking_plan(obs.velocity, spec.max_velocity_change, 1)[0]
        selection = self._vo_selection(obs, ideal)
        candidates = np.concatenate([selection.candidates, brake[None], obs.velocity[None]])
        candidates = candidates[self._reachable(candidates, obs)]
        ok = has_escape(candidates, scene)
        if not ok.any():
            return plan
        self.escape_steps += 1
        self.debug.escaped = True
        return self._with_first(plan, _nearest(candidates[ok], plan[0]), obs, "escape")

    def _with_first(
        self, plan: np.ndarray, first: np.ndarray, obs: Observation, what: str
    ) -> np.ndarray:
        """``plan`` (N, 2) [m/s] with its first velocity replaced by ``first`` and the
        rest pulled inside the limits from there; logged as ``what`` replaced it."""
        logger.debug(
            "VO-MPC %s at step %d: %s -> %s", what, self.steps, plan[0].round(3), first.round(3)
        )
        out = plan.copy()
        out[0] = first
        return self._within_limits(out, obs)

    def _reachable(self, velocities: np.ndarray, obs: Observation) -> np.ndarray:
        """Whether each of ``velocities`` (M, 2) [m/s] is in one control step's reach of the
        planner's robot model: the GBM's set (``robot_model="gbm"``), else the speed disc
        and (the point model) the disc of ``max_velocity_change`` about the measured
        velocity: bool (M,)."""
        if self.config.robot_model == "gbm":
            return np.asarray(observed_reach(obs, self.spec).contains(velocities, 1e-9))
        v = velocities
        fast = np.hypot(v[:, 0], v[:, 1]) <= self.spec.max_speed
        dv = np.hypot(v[:, 0] - obs.velocity[0], v[:, 1] - obs.velocity[1])
        return fast & (dv <= self.spec.max_velocity_change)

    def _waypoint(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """p_w: the first configured waypoint not yet reached, then the goal [m]."""
        wps = self._waypoints
        while self._waypoint_index < len(wps) and (
            math.dist(position, wps[self._waypoint_index]) <= self.config.waypoint_tolerance
        ):
            self._waypoint_index += 1
        return wps[self._waypoint_index].copy() if self._waypoint_index < len(wps) else goal

    def _select_slots(
        self, forecast: Forecast, position: np.ndarray, combined: np.ndarray
    ) -> np.ndarray:
        """Track indices for the slots: the relevant ones, nearest (by clearance) first."""
        if len(forecast.ids) == 0 or self.problem.n_slots == 0:
            return np.zeros(0, dtype=np.int64)
        relevant = relevant_tracks(
            forecast,
            position,
            combined,
            self.spec.max_speed,
            self.problem.step_dt,
            self.config.tau,
        )
        now = forecast.positions[:, 0]
        clearance = np.hypot(now[:, 0] - position[0], now[:, 1] - position[1]) - combined[:, 1]
        order = np.argsort(np.where(relevant, clearance, np.inf), kind="stable")
        return order[: min(int(relevant.sum()), self.problem.n_slots)]

    def _break_symmetry(
        self,
        x0: np.ndarray,
        params: Any,
        position: np.ndarray,
        obstacle_positions: np.ndarray,
        obstacle_velocities: np.ndarray,
    ) -> np.ndarray:
        """Nudge a warm start that heads exactly at an obstacle so it passes on the right.

        When the relative velocity w = v_k − v_B points straight at an obstacle (the ray
        misses its centre by less than ``vo_eps``) and that slot's constraint is (nearly)
        active, the VO value has no lateral gradient: the solver could only brake or back
        off along the line of sight, a symmetric stationary point. Adding
        :data:`SYMMETRY_NUDGE`·v_max to every planned velocity, perpendicular to the line
        of sight and to its right, picks a side. ``obstacle_*``: the filled slots (M, N, 2).
        """
        n, m = self.problem.n_steps, len(obstacle_positions)
        if m == 0:
            return x0
        plan = x0.reshape(n, 2)
        travelled = np.zeros((n, 2))  # p_{k-1} - p_0 over step_dt
        np.cumsum(plan[:-1], axis=0, out=travelled[1:])
        starts = position + self.problem.step_dt * travelled
        rel = obstacle_positions - starts  # (M, N, 2): p_B[k-1] - p_{k-1}
        w = plan - obstacle_velocities
        rx, ry, wx, wy = rel[..., 0], rel[..., 1], w[..., 0], w[..., 1]
        miss = np.abs(rx * wy - ry * wx)  # |w| x distance
        closing = rx * wx + ry * wy > 0.0  # the sum over the 2 coordinates
        head_on = closing & (miss < self.config.vo_eps * np.hypot(wx, wy))
        if not head_on.any():
            return x0
        g = self.problem.hard_rows(x0, params)[: n * self.problem.n_slots]
        head_on &= g.reshape(n, self.problem.n_slots)[:, :m].T > -NEAR_ACTIVE
        if not head_on.any():
            return x0
        j, k = np.argwhere(head_on)[0]
        los = rel[j, k] / math.hypot(rel[j, k, 0], rel[j, k, 1])
        nudge = SYMMETRY_NUDGE * self.spec.max_speed * np.array([los[1], -los[0]])
        logger.debug("VO-MPC: warm start heads straight at slot %d (step %d): nudged", j, k + 1)
        return (plan + nudge).ravel()

    def _within_limits(self, plan: np.ndarray, obs: Observation) -> np.ndarray:
        """``plan`` (N, 2) [m/s] made one the robot model can fly: pulled inside the point
        model's limits (:func:`within_limits`), or for ``robot_model="gbm"`` the velocities
        the wheel controller reaches along it (:func:`realised_plan`)."""
        step_dt = self.problem.step_dt
        if self.config.robot_model == "gbm":
            return realised_plan(self.spec.robot, obs, step_dt, plan)
        dv_max = velocity_change_limit(self.spec, step_dt)
        return within_limits(plan, obs.velocity, self.spec.max_speed, dv_max)

    def _warm_start(self, velocity: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one step, else the measured v_0 held (2N,) [m/s]."""
        if self._plan_prev is None:
            return np.tile(velocity, self.problem.n_steps)
        return shifted_plan(self._plan_prev).ravel()

    def _solve(
        self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None, obs: Observation
    ) -> _Solution | None:
        """The solution of the first solver whose plan passes the check, else None."""
        for attempt, solver in enumerate(self.solvers):
            if attempt:
                self.retries += 1
                logger.debug("VO-MPC: retrying with solver %d at step %d", attempt, self.steps)
            solution = self._attempt(solver, params, x0, lam0, obs)
            if solution is not None:
                return solution
        return None

    def _second_start(
        self, solution: _Solution, params: np.ndarray, obs: Observation, ideal: np.ndarray
    ) -> _Solution:
        """``solution``, or the plan solved from classic VO's velocity held over the
        horizon if that one's objective (cost + slack penalty) is lower
        (:attr:`VOMPCConfig.vo_warm_start`). Solved only when classic VO's RAV is not
        empty and its velocity is more than :data:`SECOND_START_GAP` · v_max from the
        plan's first velocity [m/s]."""
        selection = self._vo_selection(obs, ideal)
        gap = math.dist(selection.velocity, solution.plan[0])
        if selection.rav_empty or gap <= SECOND_START_GAP * self.spec.max_speed:
            return solution
        problem = self.problem
        start = np.tile(selection.velocity, problem.n_steps)
        self.second_starts += 1
        other = self._solve(params, problem.decision(start, params), None, obs)
        if other is None or self._merit(other.plan, params) >= self._merit(solution.plan, params):
            return solution
        self.second_wins += 1
        logger.debug("VO-MPC: the plan from classic VO's velocity wins at step %d", self.steps)
        return other

    def _extra_starts(
        self, solution: _Solution, params: np.ndarray, obs: Observation, ideal: np.ndarray
    ) -> _Solution:
        """The plan of lowest objective (cost + slack penalty) among ``solution`` and the
        plans solved from :attr:`VOMPCConfig.extra_starts`, each a velocity held over the
        horizon; ``solution`` on a tie. With ``robot_model="gbm"`` a start is the
        velocities the wheel controller reaches along it, packed with its own wheel
        frames."""
        problem, n = self.problem, self.problem.n_steps
        gbm = self.config.robot_model == "gbm"
        best, best_merit = solution, self._merit(solution.plan, params)
        for name in self.config.extra_starts:
            velocity = self._start_velocity(name, ideal)
            start, start_params = np.tile(velocity, n), params
            if gbm:  # the velocities reached commanding it, and their own frames
                robot, step_dt = self.spec.robot, problem.step_dt
                start = gbm_warm_start(robot, obs, step_dt, None, velocity, n)
                frames = horizon_frames(robot, obs, step_dt, start, ideal)
                start_params = problem.with_frames(params, frames)
            self.extra_solves += 1
            other = self._solve(start_params, problem.decision(start, start_params), None, obs)
            if other is None:
                continue
            merit = self._merit(other.plan, start_params)
            if merit < best_merit:
                best, best_merit = other, merit
        if best is not solution:
            self.extra_wins += 1
            logger.debug("VO-MPC: a plan from an extra start wins at step %d", self.steps)
        return best

    @staticmethod
    def _start_velocity(name: str, ideal: np.ndarray) -> np.ndarray:
        """The velocity (2,) [m/s] an extra start holds: ``ideal``, it turned by
        :data:`SIDE_START_ANGLE` either way, or 0."""
        if name == "stop":
            return np.zeros(2)
        if name == "goal":
            return np.asarray(ideal, dtype=np.float64).copy()
        turn = SIDE_START_ANGLE if name == "left" else -SIDE_START_ANGLE
        c, s = math.cos(turn), math.sin(turn)
        return np.array([c * ideal[0] - s * ideal[1], s * ideal[0] + c * ideal[1]])

    def _merit(self, plan: np.ndarray, params: np.ndarray) -> float:
        """The problem's objective at ``plan`` (N, 2) [m/s] with its least slacks: the
        cost plus the slacks' exact penalty."""
        x = self.problem.decision(plan, params)
        return self.problem.plan_cost(plan, params) + float(x[2 * self.problem.n_steps :].sum())

    def _solve_relaxed(
        self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None, obs: Observation
    ) -> _Solution | None:
        """The plan of the all-soft problem (``hard_steps=0``, built at the first need and
        kept) from the velocities ``x0`` (2N,) [m/s] and the multipliers ``lam0`` (its
        constraints are the same rows), if one of its solvers returns a plan
        that passes its check, else None; counted in :attr:`relaxed_steps`."""
        if self._relaxed is None:
            relaxed = dataclasses.replace(self.config, hard_steps=0)
            problem = build_problem(relaxed, self.spec, self.problem.step_dt)
            self.builds += 1
            self._relaxed = (problem, casadi_solvers(relaxed, problem, self.spec.max_speed))
        problem, solvers = self._relaxed
        for solver in solvers:
            solution = self._attempt(solver, params, problem.decision(x0, params), lam0, obs,
                                     problem)  # fmt: skip
            if solution is not None:
                self.relaxed_steps += 1
                self.debug.relaxed = True
                logger.debug("VO-MPC: all-soft plan accepted at step %d", self.steps)
                return solution
        return None

    def _attempt(
        self,
        solver: PlanSolver,
        params: np.ndarray,
        x0: np.ndarray,
        lam0: np.ndarray | None,
        obs: Observation,
        problem: Problem | None = None,
    ) -> _Solution | None:
        """One solve; its solution if the plan is finite and feasible, else None (never raises).

        With soft constraints an iterate within :data:`LIMIT_REPAIR_TOL` of the speed and
        velocity-change limits (an SQP stopped by its iteration limit) is pulled inside
        them (:meth:`_within_limits`, as every executed plan is) and checked again: any
        plan within the limits is feasible with its least slacks. Counted in
        :attr:`repairs`. ``problem``: the problem the solver solves (default
        :attr:`problem`)."""
        problem = self.problem if problem is None else problem
        n = problem.n_steps
        try:
            result = solver.solve(params, x0, lam0)
        except SolverError as exc:
            self.last_status = str(exc)
            logger.debug("VO-MPC solver ended without a plan at step %d: %s", self.steps, exc)
            return None
        except Exception as exc:  # casadi raises RuntimeError; never let the solver crash act()
            self.last_status = f"exception: {exc}"
            logger.debug("VO-MPC solver raised at step %d: %s", self.steps, exc)
            return None
        self.last_status = result.status
        x = np.asarray(result.x, dtype=np.float64).ravel()
        if x.shape != (problem.n_x,) or not np.isfinite(x).all():
            logger.debug("VO-MPC solver returned a non-finite plan (%s)", self.last_status)
            return None
        plan = x[: 2 * n].reshape(n, 2)
        # Soft constraints: any plan within the limits is feasible with its least slacks
        # (recomputed from the plan, whatever the solver's); hard: every row is checked.
        violation, penetration = problem.assess(plan, params)
        if problem.soft and FEASIBILITY_TOL < violation <= LIMIT_REPAIR_TOL:
            plan = self._within_limits(plan, obs)
            violation, penetration = problem.assess(plan, params)
            self.repairs += violation <= FEASIBILITY_TOL
        if not violation <= FEASIBILITY_TOL:
            logger.debug(
                "VO-MPC plan rejected (%s): constraint violation %.3g", self.last_status, violation
            )
            return None
        if not result.success:
            logger.debug("VO-MPC: feasible iterate accepted after %s", self.last_status)
        lam = None if result.lam is None else np.asarray(result.lam, dtype=np.float64).ravel()
        finite = lam is not None and lam.shape == problem.ubg.shape and bool(np.isfinite(lam).all())
        return _Solution(plan, lam if finite else None, penetration)

    def _fallback(
        self, obs: Observation, ideal: np.ndarray, params: Any
    ) -> tuple[np.ndarray, float]:
        """The least bad motion when no solver returned a plan, and its penetration [m].

        Candidates (each pulled inside the limits, :func:`within_limits`): the shifted
        previous plan (a solved plan, at most N−1 times in a row), classic VO's velocity
        held over the horizon (its least-penetrating velocity when its RAV is empty),
        the current velocity held (if moving) and the braking plan. Each is scored by its
        worst value of the problem's VO constraints under the current parameters (the
        inflated discs, with margin, the radius cap and any adaptive-horizon switches; at
        least 0) over all N steps; penetrations within :data:`FEASIBILITY_TOL` of the
        least tie, and ties go to the lower cost, then :data:`FALLBACK_ORDER`.
        """
        n = self.problem.n_steps
        dv_max = velocity_change_limit(self.spec, self.problem.step_dt)
        candidates: list[tuple[str, np.ndarray]] = []
        # A solved plan may be shifted N-1 times; beyond, only its last velocity is left.
        if self._plan_prev is not None and self._shifts is not None and self._shifts < n - 1:
            candidates.append((FALLBACK_SHIFTED, shifted_plan(self._plan_prev)))
        selection = self._vo_selection(obs, ideal)
        kind = FALLBACK_VO_LEAST if selection.fallback else FALLBACK_VO
        candidates.append((kind, np.tile(selection.velocity, (n, 1))))
        if math.hypot(obs.velocity[0], obs.velocity[1]) > HOLD_MIN_SPEED:
            candidates.append((FALLBACK_HOLD, np.tile(obs.velocity, (n, 1))))
        candidates.append((FALLBACK_BRAKE, braking_plan(obs.velocity, dv_max, n)))
        scored = []
        for kind, plan in candidates:
            plan = self._within_limits(plan, obs)
            penetration = self.problem.penetration(plan, params)
            cost = self.problem.plan_cost(plan, params)
            scored.append((penetration, cost, kind, plan))
        least = min(item[0] for item in scored)
        ties = [item for item in scored if item[0] <= least + FEASIBILITY_TOL]
        penetration, _, kind, plan = min(ties, key=lambda item: item[1])
        logger.debug(
            "VO-MPC fallback at step %d: %s of (penetration [m], cost) %s",
            self.steps,
            kind,
            {k: (round(pen, 4), round(c, 3)) for pen, c, k, _ in scored},
        )
        self._count_fallback(kind)
        self._shifts = self._shifts + 1 if kind == FALLBACK_SHIFTED else None
        return plan, penetration
