"""VO-MPC: model-predictive control with velocity-obstacle constraints on Kalman forecasts.

The method (see ``DESIGN.md``, "VO-MPC"), as built here:

- **Decision variables**: velocities v_1 … v_N (2 each, world frame [m/s]) over N steps of
  length Δt = :attr:`VOMPCConfig.step_dt` (default: the control period).
- **Robot positions** p_k = p_0 + Δt·(v_1 + … + v_k), k = 0..N, functions of the decisions.
- **Objective** w_goal·Σ_k ‖p_k − p_w‖ + w_smooth·Σ_k ‖v_k − v_{k−1}‖, k = 1..N, with v_0 the
  measured velocity and p_w the waypoint (the first configured waypoint not yet reached,
  then the goal). Norms are smoothed, ‖x‖ ≈ sqrt(‖x‖² + ε²), with ε =
  :attr:`VOMPCConfig.goal_smoothing` [m] for positions and
  :attr:`VOMPCConfig.velocity_smoothing` [m/s] for velocity changes (the latter makes the
  smoothness cost quadratic for changes well below ε, which keeps the problem well
  conditioned).
- **Constraints**, for every obstacle slot j and step k = 1..N:

  ``vo_value(v_k, p_Bj[k−1] − p_{k−1}, v_Bj[k−1], r_robot + r̃_j[k] + margin, tau_k) ≤ 0``

  where p_Bj[i], v_Bj[i] and r̃_j[i] are the Kalman forecast's position, velocity and
  uncertainty-inflated radius of obstacle j at forecast index i (i·Δt ahead, index 0 =
  now; :meth:`vo_gym.prediction.ObstacleTracker.forecast`). Step k starts at p_{k−1}, so
  the obstacle is taken at the same instant, index k−1, and moves on at v_Bj[k−1] inside
  the truncated VO's horizon tau_k; the radius is the one at the step's end, index k, the
  larger and so the conservative one. Also ‖v_k‖² ≤ v_max² and
  ‖v_k − v_{k−1}‖² ≤ (a_max·Δt)².
- **Truncation per step** (:func:`step_taus`): step k starts (k−1)·Δt from now, and with
  :attr:`VOMPCConfig.shrink_tau` (default) its VO is truncated at
  tau_k = max(tau − (k−1)·Δt, Δt), so every step certifies freedom from collision up to
  the same instant, tau from now (and each step at least over its own length). With one
  tau at every step, step k would look (k−1)·Δt + tau ahead, and the plan would have to
  commit to velocities that stay clear until (N−1)·Δt + tau: among vehicles streaming by
  (HighwayRamp) that leaves few plans but moving along with the stream, which carries the
  robot past its goal (seeds 0–19 there: 12/20 reached the exit with one tau, 17/20 with
  tau_k). :func:`relevant_tracks` keeps using tau, the largest tau_k (conservative).
  ``shrink_tau=False`` gives tau_k = tau for every k.
- **Receding horizon**: the first velocity v_1 is applied, the next observation re-solves.

The problem is built **once**, at construction, as a parametric CasADi NLP (SX). The
parameters are p_0, v_0, p_w, and per slot and step the forecast positions, velocities and
combined radii, plus one on/off flag per slot. A slot that is switched off (flag 0) turns
its constraints into ``flag·value + (flag − 1)``, i.e. the constant −1 m: always satisfied
and far from active, with a zero gradient, so no rebuild is ever needed when obstacles come
and go. Slots are filled each step with the tracked obstacles that can matter, nearest
first (clearance to the combined radius); an obstacle is left out when no velocity plan
within the speed limit can bring it inside its combined radius within the horizon (see
:func:`relevant_tracks`), or when more than :attr:`VOMPCConfig.max_obstacles` are relevant
(the farthest are dropped).

**Solvers** (:attr:`VOMPCConfig.solver`): ``"sqp"`` is CasADi's ``sqpmethod`` with a QP
solver shipped in the casadi wheel (:attr:`VOMPCConfig.qp_solver`, default ``"daqp"``, a
dense active-set solver); ``"ipopt"`` is interior point. The Hessian
(:attr:`VOMPCConfig.hessian`) is ``"convex"`` by default: the exact Hessian of the
objective and of the convex speed and acceleration constraints, without the curvature of
the VO constraints (which are linearised). It is positive definite, so every SQP
subproblem is a convex QP, and the warm-started iteration usually converges in a few
steps. Where it does not (it can cycle on strongly curved VO boundaries), the same
problem is solved again from the same warm start with the ``"exact"`` Hessian
(eigenvalue-clipped) before any fallback (:attr:`VOMPCConfig.retry_exact`). ``"exact"``
alone is a poor default: its eigensolver can abort at symmetric points such as a robot
at rest. ``"limited-memory"`` (BFGS) is selectable too. The velocity components are
boxed to ±v_max (implied by the speed limit), which bounds every QP step. A solve that
stops at the iteration limit with a feasible iterate is accepted. With
:attr:`VOMPCConfig.jit` the NLP functions are generated as C, compiled once with gcc and
cached in :attr:`VOMPCConfig.cache_dir` under the hash of the generated source. Each
step warm-starts from the previous plan shifted by one step (primal, and duals re-mapped
to the slots' obstacle ids). ``tests/benchmarks/bench_planners.py --solvers`` compares the
options in closed loop.

Two guards keep the problem well posed. A warm start that heads exactly at an obstacle
(no lateral gradient) is nudged to pass it on the right. An obstacle whose inflated
radius the robot is already inside (the problem would be infeasible at step 1) has its
radius capped at the current distance: the plan must not get closer. Returned plans are
pulled exactly inside the speed and velocity-change limits (:func:`within_limits`).

**Failure handling**: every candidate plan is checked numerically against the current
parameters (the same constraint functions, evaluated outside the solver, within
:data:`FEASIBILITY_TOL`). A solver that raises, reports failure without a feasible
iterate, or returns a non-finite or infeasible plan never crashes the planner; it falls
back, in this order, to

1. ``"shifted_plan"``: the previous solved plan shifted by one step (at most N−1 times
   in a row), if its solved steps (not the repeated last velocity) pass the check
   against the current forecast;
2. ``"vo"``: classic VO's safe velocity (:func:`planners.vo.select_velocity`, without
   inflation), if its reachable avoidance set is not empty;
3. ``"brake"``: maximum deceleration toward zero.

Each is counted with :meth:`Planner._count_fallback` and logged at DEBUG level.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import math
import os
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from planners.base import PlanDebug, Planner, ideal_velocity
from planners.vo import VOConfig, select_velocity
from vo_gym.geometry import velocity_obstacle, vo_value
from vo_gym.interface import ControlSpec, Observation
from vo_gym.prediction import Forecast, ObstacleTracker, TrackerConfig
from vo_gym.validation import check_choice, check_finite_array, check_int, check_real

__all__ = [
    "FALLBACK_BRAKE",
    "FALLBACK_SHIFTED",
    "FALLBACK_VO",
    "FEASIBILITY_TOL",
    "HESSIANS",
    "QP_SOLVERS",
    "SOLVERS",
    "VOMPCConfig",
    "VOMPCPlanner",
    "relevant_tracks",
    "step_taus",
    "within_limits",
]

logger = logging.getLogger(__name__)

SOLVERS: tuple[str, ...] = ("sqp", "ipopt")
"""Names accepted by :attr:`VOMPCConfig.solver`."""

QP_SOLVERS: tuple[str, ...] = ("daqp", "qpoases", "osqp", "qrqp")
"""QP solvers of the casadi wheel accepted by :attr:`VOMPCConfig.qp_solver` (for ``"sqp"``)."""

HESSIANS: tuple[str, ...] = ("convex", "exact", "limited-memory")
"""Names accepted by :attr:`VOMPCConfig.hessian`."""

FALLBACK_SHIFTED = "shifted_plan"
"""Fallback name: the solver failed; the previous plan, shifted by one step, was still safe."""

FALLBACK_VO = "vo"
"""Fallback name: the solver failed; classic VO's safe velocity was taken."""

FALLBACK_BRAKE = "brake"
"""Fallback name: the solver failed and nothing else was safe; braking at max deceleration."""

FEASIBILITY_TOL = 1e-4
"""[m] on VO values, [m²/s²] on the squared speed and velocity-change constraints: a plan
violating a constraint by more than this is rejected."""

OFF_VALUE = 1.0
"""[m] A switched-off slot's constraint reads −OFF_VALUE ≤ 0 (inactive, never binding)."""

HESSIAN_REGULARIZATION = 1e-6
"""[cost/(m/s)²] Added to the diagonal of the convex Hessian so every QP is strictly convex."""

RADIUS_CAP_SLACK = 0.01
"""[m] How much closer than now a plan may bring an obstacle whose margin was entered."""

NEAR_ACTIVE = 0.05
"""[m] A VO constraint counts as (nearly) active when its value exceeds −NEAR_ACTIVE."""

SYMMETRY_NUDGE = 0.1
"""[-] Lateral warm-start nudge off an exact collision course, as a fraction of v_max."""

_REAL_RANGES: dict[str, tuple[bool, bool]] = {
    "w_goal": (True, True),
    "w_smooth": (False, True),
    "tau": (True, True),
    "safety_margin": (False, True),
    "goal_smoothing": (True, True),
    "velocity_smoothing": (True, True),
    "vo_eps": (True, True),
    "process_noise": (True, True),
    "position_noise": (True, True),
    "velocity_noise": (True, True),
    "initial_accel_std": (True, True),
    "inflation_k": (False, True),
    "max_inflation": (False, False),
    "tol": (True, True),
    "waypoint_tolerance": (True, True),
}
"""Real-valued fields of :class:`VOMPCConfig`, all >= 0: (0 excluded, inf excluded)."""

_COMPILER_FLAGS: tuple[str, ...] = ("-O1", "-fPIC", "-shared")
"""gcc flags of the JIT build (-O1: most of -O3's speed at a fraction of its compile time)."""


@dataclass(frozen=True)
class VOMPCConfig:
    """Options of the VO-MPC planner, validated at construction.

    Attributes:
        horizon: N, the number of planned steps [-].
        step_dt: Δt, the length of a planned step [s]; None: the control period.
        w_goal: weight of the waypoint-distance cost Σ‖p_k − p_w‖ [1/m].
        w_smooth: weight of the velocity-change cost Σ‖v_k − v_{k−1}‖ [s/m].
        tau: truncation horizon of the velocity obstacles [s] (of step 1's; see shrink_tau).
        shrink_tau: truncate step k's VO at tau − (k−1)·step_dt (at least step_dt), so all
            steps look ahead to the same instant; False: tau at every step (:func:`step_taus`).
        safety_margin: added to robot radius + inflated obstacle radius [m].
        max_obstacles: number of obstacle constraint slots K [-]; the nearest relevant
            obstacles fill them.
        goal_smoothing: ε of the smoothed position norm [m].
        velocity_smoothing: ε of the smoothed velocity-change norm [m/s].
        vo_eps: smoothing of the distance norm inside :func:`vo_gym.geometry.vo_value` [m].
        process_noise: tracker white-jerk spectral density [m²/s⁵].
        position_noise: tracker measurement std of obstacle positions [m].
        velocity_noise: tracker measurement std of obstacle velocities [m/s].
        initial_accel_std: tracker prior std of a new track's acceleration [m/s²].
        inflation_k: radius inflation factor on the forecast position std [-].
        max_inflation: cap on the radius inflation [m].
        solver: one of :data:`SOLVERS`.
        qp_solver: QP solver of ``"sqp"``, one of :data:`QP_SOLVERS`.
        hessian: one of :data:`HESSIANS` (see the module docstring).
        retry_exact: when the solver returns no feasible plan, solve again from the same
            warm start with the exact Hessian before falling back.
        jit: generate, compile (gcc) and cache C code for the NLP functions.
        cache_dir: where compiled problems are cached; None: ``$XDG_CACHE_HOME/vo-gym/casadi``
            (default ``~/.cache/vo-gym/casadi``), or the temp dir if that is not writable.
        max_iter: iteration limit of the NLP solver [-].
        tol: optimality (dual infeasibility) tolerance of the NLP solver [-].
        warm_start_duals: warm-start the multipliers too (shifted, re-mapped by obstacle id).
        waypoints: optional global path (W, 2) [m], followed in order before the goal
            (None or empty: none).
        waypoint_tolerance: a waypoint counts as reached within this distance [m].
    """

    horizon: int = 10
    step_dt: float | None = None
    w_goal: float = 1.0
    w_smooth: float = 0.5
    tau: float = 3.0
    shrink_tau: bool = True
    safety_margin: float = 0.1
    max_obstacles: int = 10
    goal_smoothing: float = 0.05
    velocity_smoothing: float = 0.1
    vo_eps: float = 0.01
    process_noise: float = 1.0
    position_noise: float = 0.05
    velocity_noise: float = 0.1
    initial_accel_std: float = 1.0
    inflation_k: float = 1.0
    max_inflation: float = 1.0
    solver: str = "sqp"
    qp_solver: str = "daqp"
    hessian: str = "convex"
    retry_exact: bool = True
    jit: bool = False
    cache_dir: str | None = None
    max_iter: int = 30
    tol: float = 1e-4
    warm_start_duals: bool = True
    waypoints: tuple[tuple[float, float], ...] = ()
    waypoint_tolerance: float = 0.5

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name, (low_open, high_open) in _REAL_RANGES.items():
            value = check_real(
                f"VOMPCConfig.{name}",
                getattr(self, name),
                0.0,
                math.inf,
                low_open=low_open,
                high_open=high_open,
            )
            put(name, value)
        if self.step_dt is not None:
            put(
                "step_dt",
                check_real("VOMPCConfig.step_dt", self.step_dt, 0.0, math.inf, low_open=True),
            )
        put("horizon", check_int("VOMPCConfig.horizon", self.horizon, 1, 200))
        put("max_obstacles", check_int("VOMPCConfig.max_obstacles", self.max_obstacles, 0, 200))
        put("max_iter", check_int("VOMPCConfig.max_iter", self.max_iter, 1, 10_000))
        check_choice("VOMPCConfig.solver", self.solver, SOLVERS)
        check_choice("VOMPCConfig.qp_solver", self.qp_solver, QP_SOLVERS)
        check_choice("VOMPCConfig.hessian", self.hessian, HESSIANS)
        for name in ("retry_exact", "jit", "warm_start_duals", "shrink_tau"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"VOMPCConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        if self.cache_dir is not None and not isinstance(self.cache_dir, (str, os.PathLike)):
            raise ValueError(
                f"VOMPCConfig.cache_dir must be a path or None, got {self.cache_dir!r}"
            )
        points = np.asarray(() if self.waypoints is None else self.waypoints, dtype=np.float64)
        points = check_finite_array(
            "VOMPCConfig.waypoints", points.reshape(0, 2) if points.size == 0 else points, (None, 2)
        )
        put("waypoints", tuple((float(x), float(y)) for x, y in points))

    @classmethod
    def from_options(cls, base: VOMPCConfig | None = None, **options: Any) -> VOMPCConfig:
        """``base`` (default :class:`VOMPCConfig()`) with ``options`` replaced, names checked."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"unknown VO-MPC option(s) {unknown}; allowed: {sorted(known)}")
        base = base if base is not None else cls()
        return dataclasses.replace(base, **options) if options else base

    def tracker_config(self, dt: float) -> TrackerConfig:
        """The :class:`TrackerConfig` of these settings for control period ``dt`` [s]."""
        return TrackerConfig(
            dt=dt,
            process_noise=self.process_noise,
            position_noise=self.position_noise,
            velocity_noise=self.velocity_noise,
            initial_accel_std=self.initial_accel_std,
            inflation_k=self.inflation_k,
            max_inflation=self.max_inflation,
        )


def step_taus(tau: float, n_steps: int, step_dt: float, shrink: bool = True) -> np.ndarray:
    """The VO truncation horizon tau_k [s] of each step k = 1..N, shape (N,).

    ``shrink``: tau_k = max(tau − (k−1)·step_dt, step_dt), i.e. every step's VO ends at the
    same instant, ``tau`` [s] from now, and covers at least the step itself; else tau_k =
    tau. ``step_dt`` [s] is the length of a planned step.
    """
    tau = check_real("tau", tau, 0.0, math.inf, low_open=True, high_open=True)
    step_dt = check_real("step_dt", step_dt, 0.0, math.inf, low_open=True, high_open=True)
    n_steps = check_int("n_steps", n_steps, 1, 10_000)
    if not shrink:
        return np.full(n_steps, tau)
    return np.maximum(tau - step_dt * np.arange(n_steps), step_dt)


# ---------------------------------------------------------------------------------------
# Slot selection
# ---------------------------------------------------------------------------------------


def relevant_tracks(
    forecast: Forecast,
    position: np.ndarray,
    combined_radii: np.ndarray,
    max_speed: float,
    step_dt: float,
    tau: float,
) -> np.ndarray:
    """Which forecast tracks can constrain a plan at all: bool (H,).

    At step k the robot is at p_{k−1}, at most ``max_speed``·(k−1)·Δt from ``position``
    [m], and the VO looks ``tau`` [s] ahead with both discs moving at most at
    ``max_speed`` and |v_B[k−1]|; an obstacle whose forecast centre stays farther than
    the sum of those reaches plus its combined radius ``combined_radii`` (H, N+1) [m] at
    every step has a negative VO value for every admissible plan, so its slot can be
    switched off without changing the problem.
    """
    n = forecast.n_steps
    pos = forecast.positions[:, :n]
    dist = np.hypot(pos[..., 0] - position[0], pos[..., 1] - position[1])
    vel = forecast.velocities[:, :n]
    speed_b = np.hypot(vel[..., 0], vel[..., 1])
    robot_reach = max_speed * step_dt * np.arange(n)
    gap = dist - robot_reach - (max_speed + speed_b) * tau - combined_radii[:, 1 : n + 1]
    return np.any(gap <= 0.0, axis=1)


# ---------------------------------------------------------------------------------------
# The parametric problem
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Problem:
    """The NLP built once: solvers, constraint check, bounds and sizes.

    ``solver`` uses the configured Hessian; ``retry_solver`` (or None) the exact one, tried
    from the same warm start when the first returns no feasible plan. Constraint order:
    VO values (N·K, step-major: index (k−1)·K + j), then the squared speeds (N), then the
    squared velocity changes (N); ``row_steps`` holds each row's step k.
    """

    solver: Any
    retry_solver: Any | None
    constraints: ca.Function
    ubg: np.ndarray
    row_steps: np.ndarray
    n_steps: int
    n_slots: int
    step_dt: float
    compiled: tuple[Path, ...]


class _Solution(NamedTuple):
    """A feasible solve: the plan (N, 2) [m/s] and the multipliers (or None)."""

    plan: np.ndarray
    lam: np.ndarray | None


def _symbolic_problem(
    cfg: VOMPCConfig, spec: ControlSpec, step_dt: float
) -> tuple[dict[str, Any], ca.Function, np.ndarray]:
    """The NLP dict (SX), its convex-part Hessian function and the constraint upper bounds."""
    n, k_slots = cfg.horizon, cfg.max_obstacles
    # --- decision variables: v_1..v_N as the columns of a 2 x N matrix ---
    v = ca.SX.sym("v", 2, n)
    # --- parameters ---
    p0, v0, waypoint = ca.SX.sym("p0", 2), ca.SX.sym("v0", 2), ca.SX.sym("waypoint", 2)
    obs_pos = ca.SX.sym("obs_pos", k_slots, 2 * n)  # step k: columns 2(k-1), 2(k-1)+1
    obs_vel = ca.SX.sym("obs_vel", k_slots, 2 * n)
    radius = ca.SX.sym("radius", k_slots, n)  # combined radius of slot j at step k
    active = ca.SX.sym("active", k_slots)
    # --- dynamics: p_k = p_0 + dt * (v_1 + ... + v_k) ---
    positions = ca.horzcat(p0, ca.repmat(p0, 1, n) + step_dt * ca.cumsum(v, 1))
    previous = ca.horzcat(v0, v[:, : n - 1])
    dv = v - previous
    # --- objective ---
    to_goal = positions[:, 1:] - ca.repmat(waypoint, 1, n)
    cost = cfg.w_goal * ca.sum2(ca.sqrt(ca.sum1(to_goal**2) + cfg.goal_smoothing**2))
    cost += cfg.w_smooth * ca.sum2(ca.sqrt(ca.sum1(dv**2) + cfg.velocity_smoothing**2))
    # --- constraints ---
    taus = step_taus(cfg.tau, n, step_dt, cfg.shrink_tau)
    vo_rows = []
    for k in range(1, n + 1):
        if k_slots == 0:
            break
        cols = slice(2 * (k - 1), 2 * k)
        rel = obs_pos[:, cols] - ca.repmat(positions[:, k - 1].T, k_slots, 1)
        tau_k = float(taus[k - 1])
        value = vo_value(v[:, k - 1], rel, obs_vel[:, cols], radius[:, k - 1], tau_k, cfg.vo_eps)
        vo_rows.append(active * value + (active - 1.0) * OFF_VALUE)
    speed_sq = ca.sum1(v**2).T
    dv_sq = ca.sum1(dv**2).T
    g = ca.vertcat(*vo_rows, speed_sq, dv_sq)
    ubg = np.concatenate(
        [
            np.zeros(n * k_slots),
            np.full(n, spec.max_speed**2),
            np.full(n, (spec.max_accel * step_dt) ** 2),
        ]
    )
    x = ca.vec(v)
    p = ca.vertcat(p0, v0, waypoint, ca.vec(obs_pos), ca.vec(obs_vel), ca.vec(radius), active)
    # --- convex part of the Lagrangian's Hessian: objective + convex constraints only ---
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.shape[0])
    convex = slice(n * k_slots, g.shape[0])
    lagrangian = lam_f * cost + ca.dot(ca.fmax(lam_g[convex], 0.0), g[convex])
    hess = ca.hessian(lagrangian, x)[0] + HESSIAN_REGULARIZATION * ca.SX.eye(2 * n)
    if cfg.solver == "ipopt":
        hess = ca.triu(hess)
    hess_fn = ca.Function(
        "nlp_hess_l", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
    )
    return {"x": x, "p": p, "f": cost, "g": g}, hess_fn, ubg


def _solver_options(cfg: VOMPCConfig, hessian: str) -> tuple[str, dict[str, Any]]:
    """The nlpsol plugin and its options for ``cfg`` with Hessian ``hessian``."""
    if cfg.solver == "ipopt":
        opts: dict[str, Any] = {
            "print_time": False,
            "error_on_fail": False,
            "show_eval_warnings": False,  # a NaN/Inf evaluation is a failed solve, counted
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": cfg.tol,
            "ipopt.acceptable_tol": 10.0 * cfg.tol,
            "ipopt.constr_viol_tol": 0.1 * FEASIBILITY_TOL,
            "ipopt.max_iter": cfg.max_iter,
            "ipopt.mu_strategy": "adaptive",
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-3,
            "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6,
        }
        if hessian == "limited-memory":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        return "ipopt", opts
    qp_options: dict[str, Any] = {"error_on_fail": False}
    if cfg.qp_solver == "qpoases":
        qp_options.update({"printLevel": "none", "sparse": False})
    elif cfg.qp_solver == "osqp":
        qp_options.update(
            {
                "osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polish": True},
                "warm_start_primal": True,
                "warm_start_dual": True,
            }
        )
    elif cfg.qp_solver == "qrqp":
        # qrqp's default of 1000 active-set iterations can take tens of seconds here; 100
        # were too few for some steps (the SQP then stalls: Search_Direction_Becomes_Too_Small)
        qp_options.update(
            {"print_iter": False, "print_header": False, "print_info": False, "max_iter": 200}
        )
    opts = {
        "print_time": False,
        "error_on_fail": False,
        "show_eval_warnings": False,  # a NaN/Inf evaluation is a failed solve, counted
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": cfg.qp_solver,
        "qpsol_options": qp_options,
        "max_iter": cfg.max_iter,
        "max_iter_ls": 10,  # casadi's default of 3 backtracking steps makes SQP cycle here
        "tol_pr": 0.01 * FEASIBILITY_TOL,
        "tol_du": cfg.tol,
    }
    if hessian == "limited-memory":
        opts["hessian_approximation"] = "limited-memory"
    elif hessian == "exact":
        # Clip the Lagrangian Hessian's negative eigenvalues; casadi's default of 50
        # eigen-iterations often does not converge on these 2N x 2N matrices.
        opts.update({"convexify_strategy": "eigen-clip", "max_iter_eig": 500})
    return "sqpmethod", opts


def _compile(solver: Any, nlp: dict[str, Any], cache_dir: Path) -> Path:
    """C code for the NLP functions of ``solver``, compiled once and cached by source hash.

    The library holds ``nlp`` (x, p) -> (f, g) and every ``nlp_*`` derivative function the
    solver uses (its own Hessian included), so ``nlpsol(name, plugin, path)`` finds them.
    """
    gen = ca.CodeGenerator("vo_mpc_nlp.c")
    gen.add(ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"]))
    for name in solver.get_function():
        if name.startswith("nlp_"):
            gen.add(solver.get_function(name))
    code = gen.dump()
    key = hashlib.sha256(
        "\n".join([ca.__version__, " ".join(_COMPILER_FLAGS), code]).encode()
    ).hexdigest()[:20]
    library = cache_dir / f"vo_mpc_{key}.so"
    if library.exists():
        logger.debug("VO-MPC: using the cached compiled problem %s", library)
        return library
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache_dir) as tmp:
        source = Path(tmp) / f"vo_mpc_{key}.c"
        source.write_text(code)
        partial = Path(tmp) / library.name
        start = time.perf_counter()
        try:
            subprocess.run(
                ["gcc", *_COMPILER_FLAGS, str(source), "-o", str(partial), "-lm"],
                check=True,
                capture_output=True,
                text=True,
            )
        except (OSError, subprocess.CalledProcessError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            raise RuntimeError(f"VO-MPC: compiling the problem with gcc failed: {detail}") from exc
        os.replace(partial, library)  # atomic: parallel workers never see a partial file
    logger.info(
        "VO-MPC: compiled the problem in %.1f s to %s", time.perf_counter() - start, library
    )
    return library


def _cache_dir(cfg: VOMPCConfig) -> Path:
    """``cfg.cache_dir``, else ``$XDG_CACHE_HOME/vo-gym/casadi`` (default ``~/.cache/...``)
    if it can be written, else ``vo-gym-casadi`` in the temp dir."""
    if cfg.cache_dir is not None:
        return Path(cfg.cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = Path(base) / "vo-gym" / "casadi"
    with contextlib.suppress(OSError):
        path.mkdir(parents=True, exist_ok=True)
    return path if os.access(path, os.W_OK) else Path(tempfile.gettempdir()) / "vo-gym-casadi"


def _make_solver(
    cfg: VOMPCConfig, nlp: dict[str, Any], hess_fn: ca.Function, hessian: str, name: str
) -> tuple[Any, Path | None]:
    """One nlpsol for ``nlp`` with ``hessian``; with ``cfg.jit`` compiled (or cached)."""
    plugin, opts = _solver_options(cfg, hessian)
    symbolic_opts = dict(opts, expand=True)
    if hessian == "convex":
        symbolic_opts["hess_lag"] = hess_fn
    solver = ca.nlpsol(name, plugin, nlp, symbolic_opts)
    if not cfg.jit:
        return solver, None
    library = _compile(solver, nlp, _cache_dir(cfg))
    return ca.nlpsol(name, plugin, str(library), opts), library


def _build_problem(cfg: VOMPCConfig, spec: ControlSpec, step_dt: float) -> _Problem:
    """Build (and with ``cfg.jit`` compile or load) the parametric NLP and its solvers."""
    nlp, hess_fn, ubg = _symbolic_problem(cfg, spec, step_dt)
    solver, library = _make_solver(cfg, nlp, hess_fn, cfg.hessian, "vo_mpc")
    compiled = [] if library is None else [library]
    retry = None
    if cfg.retry_exact and cfg.hessian != "exact":
        retry, library = _make_solver(cfg, nlp, hess_fn, "exact", "vo_mpc_exact")
        compiled += [] if library is None else [library]
    constraints = ca.Function("vo_mpc_g", [nlp["x"], nlp["p"]], [nlp["g"]])
    steps = np.arange(1, cfg.horizon + 1)
    row_steps = np.concatenate([np.repeat(steps, cfg.max_obstacles), steps, steps])
    return _Problem(
        solver,
        retry,
        constraints,
        ubg,
        row_steps,
        cfg.horizon,
        cfg.max_obstacles,
        step_dt,
        tuple(compiled),
    )


# ---------------------------------------------------------------------------------------
# The planner
# ---------------------------------------------------------------------------------------


class VOMPCPlanner(Planner):
    """VO-MPC: receding-horizon velocity planning with VO constraints on Kalman forecasts.

    Build it from the env's :class:`~vo_gym.interface.ControlSpec` and either a
    :class:`VOMPCConfig` or its fields as keyword arguments (or both: the keywords override
    the config). The CasADi problem is built (and with ``jit`` compiled) once, here;
    :attr:`builds` counts the builds.

    After each :meth:`act`, ``self.debug`` holds the forecast, the VOs of the first step
    (against the slotted obstacles, combined radii with inflation and margin), the planned
    positions (N+1, 2) and velocities (N, 2), the fallback taken and the solve time;
    :attr:`last_status` holds the solver's return status and :attr:`retries` counts the
    exact-Hessian re-solves of the episode (fallbacks are in :attr:`fallbacks`).
    """

    name = "vo-mpc"

    def __init__(
        self, spec: ControlSpec, config: VOMPCConfig | None = None, **options: Any
    ) -> None:
        super().__init__(spec)
        if config is not None and not isinstance(config, VOMPCConfig):
            raise ValueError(f"config must be a VOMPCConfig or None, got {type(config).__name__}")
        self.config = VOMPCConfig.from_options(config, **options)
        cfg = self.config
        self.tracker = ObstacleTracker(cfg.tracker_config(spec.dt))
        self._vo_fallback = VOConfig(tau=cfg.tau, safety_margin=cfg.safety_margin)
        self._waypoints = np.asarray(cfg.waypoints, dtype=np.float64).reshape(-1, 2)
        self.builds = 0
        self._problem = self._build(spec.dt if cfg.step_dt is None else cfg.step_dt)
        self._reset(None)

    # --- construction -------------------------------------------------------------------

    def _build(self, step_dt: float) -> _Problem:
        start = time.perf_counter()
        problem = _build_problem(self.config, self.spec, step_dt)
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
        k = self.config.max_obstacles
        self.tracker.reset()
        self._plan_prev: np.ndarray | None = None  # (N, 2) last plan [m/s]
        self._shifts: int | None = None  # shifts of the last solved plan; None: not solved
        self._lam_prev: np.ndarray | None = None  # multipliers of the last solve
        self._slot_ids = np.full(k, -1, dtype=np.int64)
        self._waypoint_index = 0
        self.last_status = ""  # the solver's return status at the last attempt
        self.retries = 0  # exact-Hessian re-solves in this episode

    # --- one step -----------------------------------------------------------------------

    def _plan(self, obs: Observation) -> np.ndarray:
        start = time.perf_counter()
        cfg, problem = self.config, self._problem
        self.debug = PlanDebug()
        self.tracker.observe(obs)
        forecast = self.tracker.forecast(problem.n_steps, dt=problem.step_dt)
        waypoint = self._waypoint(obs.position, obs.goal)
        ideal = ideal_velocity(dataclasses.replace(obs, goal=waypoint), self.spec)
        combined = self._combined_radii(forecast, obs.position)
        slots = self._select_slots(forecast, obs.position, combined)
        n = problem.n_steps
        positions, velocities = forecast.positions[slots, :n], forecast.velocities[slots, :n]
        params = self._pack(obs, waypoint, positions, velocities, combined[slots, 1 : n + 1])
        lam0 = self._shifted_duals(forecast.ids[slots]) if cfg.warm_start_duals else None
        self._slot_ids = np.full(problem.n_slots, -1, dtype=np.int64)
        self._slot_ids[: len(slots)] = forecast.ids[slots]

        x0 = self._warm_start(obs.velocity)
        x0 = self._break_symmetry(x0, params, obs.position, positions, velocities)
        solution = self._solve(params, x0, lam0)
        if solution is None:
            self._lam_prev = None
            plan = self._fallback(obs, ideal, params)
        else:
            plan, self._lam_prev, self._shifts = solution.plan, solution.lam, 0
        plan = within_limits(
            plan, obs.velocity, self.spec.max_speed, self.spec.max_accel * problem.step_dt
        )
        self._plan_prev = plan

        self.debug.ideal_velocity = ideal
        self.debug.forecast = forecast
        self.debug.velocity_obstacles = velocity_obstacle(
            obs.position,
            forecast.positions[slots, 0],
            forecast.velocities[slots, 0],
            combined[slots, 1],
            cfg.tau,
        )
        self.debug.planned_velocities = plan.copy()
        self.debug.planned_positions = np.vstack(
            [obs.position, obs.position + problem.step_dt * np.cumsum(plan, axis=0)]
        )
        self.debug.solve_time = time.perf_counter() - start
        return plan[0].copy()

    def _waypoint(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """p_w: the first configured waypoint not yet reached, then the goal [m]."""
        wps = self._waypoints
        while self._waypoint_index < len(wps) and (
            math.dist(position, wps[self._waypoint_index]) <= self.config.waypoint_tolerance
        ):
            self._waypoint_index += 1
        return wps[self._waypoint_index].copy() if self._waypoint_index < len(wps) else goal

    def _combined_radii(self, forecast: Forecast, position: np.ndarray) -> np.ndarray:
        """r_robot + inflated radius + margin (H, N+1) [m], capped where already entered.

        A robot already closer to an obstacle than its step-1 combined radius (the margin
        or the inflation was entered, e.g. when the obstacle turned) cannot get out within
        one step, and the problem would be infeasible. For such an obstacle the radius is
        capped at the current centre distance minus :data:`RADIUS_CAP_SLACK` (never below
        the bodies' radii r_robot + r_B): the plan must not get any closer.
        """
        combined = forecast.inflated_radii + (self.spec.radius + self.config.safety_margin)
        now = forecast.positions[:, 0]
        dist = np.hypot(now[:, 0] - position[0], now[:, 1] - position[1])
        cap = np.maximum(dist - RADIUS_CAP_SLACK, forecast.radii + self.spec.radius)
        entered = cap < combined[:, 1]
        combined[entered] = np.minimum(combined[entered], cap[entered, None])
        return combined

    def _select_slots(
        self, forecast: Forecast, position: np.ndarray, combined: np.ndarray
    ) -> np.ndarray:
        """Track indices for the slots: the relevant ones, nearest (by clearance) first."""
        if len(forecast.ids) == 0 or self._problem.n_slots == 0:
            return np.zeros(0, dtype=np.int64)
        relevant = relevant_tracks(
            forecast,
            position,
            combined,
            self.spec.max_speed,
            self._problem.step_dt,
            self.config.tau,
        )
        now = forecast.positions[:, 0]
        clearance = np.hypot(now[:, 0] - position[0], now[:, 1] - position[1]) - combined[:, 1]
        order = np.argsort(np.where(relevant, clearance, np.inf), kind="stable")
        return order[: min(int(relevant.sum()), self._problem.n_slots)]

    def _pack(
        self,
        obs: Observation,
        waypoint: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
        radii: np.ndarray,
    ) -> np.ndarray:
        """The parameter vector from the M filled slots' (M, N, 2), (M, N, 2), (M, N) arrays.

        Step k of a slot holds forecast index k−1 for position and velocity, k for the
        radius (see the module docstring); slots M..K−1 are switched off (zeros, flag 0).
        """
        n, k = self._problem.n_steps, self._problem.n_slots
        m = len(radii)
        pos, vel, rad, active = (
            np.zeros((k, n, 2)),
            np.zeros((k, n, 2)),
            np.zeros((k, n)),
            np.zeros(k),
        )
        pos[:m], vel[:m], rad[:m], active[:m] = positions, velocities, radii, 1.0
        # The layout of ``p`` in :func:`_symbolic_problem`: vec() of the K x 2N and K x N
        # matrices is column-major, i.e. step-major, then coordinate, then slot.
        return np.concatenate(
            [
                obs.position,
                obs.velocity,
                waypoint,
                pos.transpose(1, 2, 0).ravel(),
                vel.transpose(1, 2, 0).ravel(),
                rad.T.ravel(),
                active,
            ]
        )

    def _break_symmetry(
        self,
        x0: np.ndarray,
        params: np.ndarray,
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
        n, m = self._problem.n_steps, len(obstacle_positions)
        if m == 0:
            return x0
        plan = x0.reshape(n, 2)
        starts = position + self._problem.step_dt * np.vstack(
            [np.zeros(2), np.cumsum(plan, 0)[:-1]]
        )
        rel = obstacle_positions - starts  # (M, N, 2): p_B[k-1] - p_{k-1}
        w = plan - obstacle_velocities
        miss = np.abs(rel[..., 0] * w[..., 1] - rel[..., 1] * w[..., 0])  # |w| x distance
        closing = np.sum(rel * w, axis=-1) > 0.0
        head_on = closing & (miss < self.config.vo_eps * np.hypot(w[..., 0], w[..., 1]))
        if not head_on.any():
            return x0
        g = np.asarray(self._problem.constraints(x0, params)).ravel()[: n * self._problem.n_slots]
        head_on &= g.reshape(n, self._problem.n_slots)[:, :m].T > -NEAR_ACTIVE
        if not head_on.any():
            return x0
        j, k = np.argwhere(head_on)[0]
        los = rel[j, k] / math.hypot(rel[j, k, 0], rel[j, k, 1])
        nudge = SYMMETRY_NUDGE * self.spec.max_speed * np.array([los[1], -los[0]])
        logger.debug("VO-MPC: warm start heads straight at slot %d (step %d): nudged", j, k + 1)
        return (plan + nudge).ravel()

    def _warm_start(self, velocity: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one step, else the measured v_0 held (2N,) [m/s]."""
        if self._plan_prev is None:
            return np.tile(velocity, self._problem.n_steps)
        return _shifted(self._plan_prev).ravel()

    def _shifted_duals(self, ids: np.ndarray) -> np.ndarray | None:
        """Last multipliers shifted by one step, VO rows moved to the slots' new obstacles."""
        if self._lam_prev is None:
            return None
        n, k = self._problem.n_steps, self._problem.n_slots
        old_slot = {ident: j for j, ident in enumerate(self._slot_ids.tolist()) if ident >= 0}
        pairs = [(new, old_slot[i]) for new, i in enumerate(ids.tolist()) if i in old_slot]
        vo_prev = self._lam_prev[: n * k].reshape(n, k)
        vo = np.zeros((n, k))
        if pairs:
            new, old = np.array(pairs).T
            vo[:-1, new], vo[-1, new] = vo_prev[1:, old], vo_prev[-1, old]
        rest = self._lam_prev[n * k :].reshape(2, n)
        return np.concatenate([vo.ravel(), np.hstack([rest[:, 1:], rest[:, -1:]]).ravel()])

    def _violation(self, plan: np.ndarray, params: np.ndarray, steps: int | None = None) -> float:
        """Largest violation [m or m²/s²] of the constraints of ``plan`` (N, 2) under
        ``params``, over its first ``steps`` steps (default: all N)."""
        excess = np.asarray(self._problem.constraints(plan.ravel(), params)).ravel()
        excess = excess - self._problem.ubg
        if steps is not None:
            excess = excess[self._problem.row_steps <= steps]
        return float(np.max(excess)) if excess.size else -math.inf

    def _solve(
        self, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None
    ) -> _Solution | None:
        """The solution of the first solver to return a finite, feasible plan, else None."""
        solvers = (self._problem.solver, self._problem.retry_solver)
        for attempt, solver in enumerate(s for s in solvers if s is not None):
            if attempt:
                self.retries += 1
                logger.debug("VO-MPC: retrying with the exact Hessian at step %d", self.steps)
            solution = self._attempt(solver, params, x0, lam0)
            if solution is not None:
                return solution
        return None

    def _attempt(
        self, solver: Any, params: np.ndarray, x0: np.ndarray, lam0: np.ndarray | None
    ) -> _Solution | None:
        """One solve; its solution if the plan is finite and feasible, else None (never raises)."""
        n = self._problem.n_steps
        v_max = self.spec.max_speed
        # Box bounds |v_x|, |v_y| <= v_max are implied by the speed limit; they bound every
        # QP step, which keeps SQP from diverging where the linearised speed limit does not.
        args: dict[str, Any] = {
            "x0": x0,
            "p": params,
            "lbx": -v_max,
            "ubx": v_max,
            "lbg": -np.inf,
            "ubg": self._problem.ubg,
        }
        if lam0 is not None:
            args["lam_g0"] = lam0
        try:
            sol = solver(**args)
            x = np.asarray(sol["x"], dtype=np.float64).ravel()
            lam = np.asarray(sol["lam_g"], dtype=np.float64).ravel()
        except Exception as exc:  # casadi raises RuntimeError; never let the solver crash act()
            self.last_status = f"exception: {exc}"
            logger.debug("VO-MPC solver raised at step %d: %s", self.steps, exc)
            return None
        try:
            stats = solver.stats()
        except Exception as exc:
            # sqpmethod aborted inside an iteration (e.g. eigen-clip's eigensolver did not
            # converge): x is then just the warm start, feasible or not, and no plan.
            self.last_status = f"aborted: {exc}"
            logger.debug("VO-MPC solver aborted at step %d: %s", self.steps, exc)
            return None
        self.last_status = str(stats.get("return_status", ""))
        if x.shape != (2 * n,) or not np.all(np.isfinite(x)):
            logger.debug("VO-MPC solver returned a non-finite plan (%s)", self.last_status)
            return None
        plan = x.reshape(n, 2)
        violation = self._violation(plan, params)
        if not violation <= FEASIBILITY_TOL:
            logger.debug(
                "VO-MPC plan rejected (%s): constraint violation %.3g", self.last_status, violation
            )
            return None
        if not stats.get("success", False):
            logger.debug("VO-MPC: feasible iterate accepted after %s", self.last_status)
        finite = lam.shape == self._problem.ubg.shape and bool(np.all(np.isfinite(lam)))
        return _Solution(plan, lam if finite else None)

    def _fallback(self, obs: Observation, ideal: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Shifted previous plan if still safe, else classic VO's safe velocity, else brake."""
        n = self._problem.n_steps
        # A solved plan may be shifted N-1 times; beyond, only its last velocity is left.
        if self._plan_prev is not None and self._shifts is not None and self._shifts < n - 1:
            shifted = _shifted(self._plan_prev)
            planned = n - 1 - self._shifts  # the steps that were solved for, not repeated
            if self._violation(shifted, params, planned) <= FEASIBILITY_TOL:
                self._count_fallback(FALLBACK_SHIFTED)
                self._shifts += 1
                return shifted
        self._shifts = None
        selection = select_velocity(
            self.spec,
            obs.velocity,
            ideal,
            obs.obstacle_positions - obs.position,
            obs.obstacle_velocities,
            obs.obstacle_radii,
            self._vo_fallback,
        )
        if not selection.fallback:
            self._count_fallback(FALLBACK_VO)
            return np.tile(selection.velocity, (n, 1))
        self._count_fallback(FALLBACK_BRAKE)
        return _braking_plan(obs.velocity, self.spec.max_accel * self._problem.step_dt, n)


def within_limits(plan: np.ndarray, v0: np.ndarray, v_max: float, dv_max: float) -> np.ndarray:
    """``plan`` (N, 2) [m/s] pulled exactly inside ‖v_k‖ ≤ v_max and ‖v_k − v_{k−1}‖ ≤ dv_max.

    Solvers meet the limits to their tolerance (and a shifted plan to the check's); this
    removes the last 1e-6-sized excess. Each v_k is moved toward v_{k−1} along their
    segment, by the least amount that satisfies both limits (both discs contain v_{k−1}
    once v_{k−1} is within the speed limit), so a feasible plan is returned unchanged.
    """
    out = np.array(plan, dtype=np.float64, copy=True)
    prev = np.asarray(v0, dtype=np.float64)
    for k in range(len(out)):
        d = out[k] - prev
        step = math.hypot(d[0], d[1])
        if step <= dv_max and math.hypot(out[k, 0], out[k, 1]) <= v_max:
            prev = out[k]
            continue
        lam = min(1.0, dv_max / step) if step > 0.0 else 1.0
        nxt = prev + lam * d
        c = float(prev @ prev) - v_max * v_max
        if math.hypot(nxt[0], nxt[1]) > v_max and c <= 0.0:
            # Largest l in [0, lam] with |prev + l d| = v_max: root of a l^2 + b l + c = 0.
            a, b = float(d @ d), 2.0 * float(prev @ d)
            lam = min(lam, (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a))
            nxt = prev + lam * d
        speed = math.hypot(nxt[0], nxt[1])
        if speed > v_max:  # v_{k-1} itself was too fast (a measured v_0): limit the speed
            nxt *= v_max / speed
        out[k] = prev = nxt
    return out


def _shifted(plan: np.ndarray) -> np.ndarray:
    """``plan`` (N, 2) one step on: v_2 … v_N, then v_N again."""
    return np.vstack([plan[1:], plan[-1:]])


def _braking_plan(velocity: np.ndarray, dv_max: float, n: int) -> np.ndarray:
    """Velocities (N, 2) [m/s] decelerating by at most ``dv_max`` per step toward zero."""
    speed = math.hypot(velocity[0], velocity[1])
    if speed <= 0.0:
        return np.zeros((n, 2))
    speeds = np.maximum(speed - dv_max * np.arange(1, n + 1), 0.0)
    return (velocity / speed)[None, :] * speeds[:, None]
