"""VO-MPC: model-predictive control with velocity-obstacle constraints on Kalman forecasts.

The method as built here (this docstring is its design record: the docs' page of the
``vo-mpc`` planner renders it, and ``docs/guide/planners.md`` summarizes it):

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
  now; :meth:`vo_gym.prediction.ObstacleTracker.forecast`; the means by the filter's
  constant acceleration, or for a holonomic robot by default a social-force rollout of
  the tracked people, :data:`HOLONOMIC_DEFAULTS`). Step k starts at p_{k−1}, so
  the obstacle is taken at the same instant, index k−1, and moves on at v_Bj[k−1] inside
  the truncated VO's horizon tau_k; the radius is the one at the step's end, index k, the
  larger and so the conservative one. Also ‖v_k‖² ≤ v_max² and
  ‖v_k − v_{k−1}‖² ≤ (a_max·Δt)².
- **Soft VO constraints** (:attr:`VOMPCConfig.soft_constraints`, default): one slack
  s_j ≥ 0 [m] per obstacle slot, every step's VO row of slot j reading value − s_j ≤ 0, and
  the exact L1 penalty :attr:`VOMPCConfig.slack_weight`·Σ_j s_j in the objective (the
  slacks enter the NLP scaled, as slack_weight·s_j, which keeps sqpmethod's merit function
  and line search as in the hard problem). Where the hard problem is feasible and the
  weight exceeds its VO multipliers the solution is the same; where it is not, the solver
  returns the plan of least (weighted) violation instead of failing. ``False``: the hard
  constraints, the problem exactly as without slack. :attr:`VOMPCPlanner.soft_steps`
  counts the steps whose accepted plan has non-zero slack.
- **Static geometry**: the walls (``obs.bounds``) bound every planned position p_k,
  k = 1..N, inside the arena shrunk by robot radius + safety margin (4 linear rows per
  step, switched off where a bound is infinite, moved out to the robot where it is already
  closer; soft with their own slack). Static circles (``obs.static_circles``) fill obstacle
  slots like tracked obstacles that stand still, uninflated, under ids below −1
  (:data:`~planners.vo_mpc.problem.STATIC_ID_BASE`), so the VO rows handle them.
- **Declared sensor noise**: the tracker takes the env's ``ControlSpec.position_noise`` and
  ``velocity_noise`` where they are > 0 (:func:`declared_noise`),
  else the tracker config's.
- **Adaptive horizon** (:attr:`VOMPCConfig.adaptive_horizon`, off by default): a slot's VO
  rows are switched off at the steps beyond where its forecast is trusted
  (:func:`trusted_steps`: inflation above :attr:`VOMPCConfig.trust_inflation`), keeping at
  least :attr:`VOMPCConfig.min_trusted_steps`; the on/off flags are parameters per
  (slot, step).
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
parameters are p_0, v_0, p_w, and per slot and step the forecast positions, velocities,
combined radii and an on/off flag. A row that is switched off (flag 0) turns
into ``flag·value + (flag − 1)``, i.e. the constant −1 m: always satisfied
and far from active, with a zero gradient, so no rebuild is ever needed when obstacles come
and go. Slots are filled each step with the tracked obstacles that can matter, nearest
first (clearance to the combined radius); an obstacle is left out when no velocity plan
within the speed limit can bring it inside its combined radius within the horizon (see
:func:`relevant_tracks`), or when more than :attr:`VOMPCConfig.constraint_slots` are relevant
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
to the slots' obstacle ids). ``tests/speed/bench_planners.py --solvers`` compares the
options in closed loop.

Two guards keep the problem well posed. A warm start that heads exactly at an obstacle
(no lateral gradient) is nudged to pass it on the right. An obstacle whose inflated
radius the robot is already inside (the problem would be infeasible at step 1) has its
radius capped at the current distance: the plan must not get closer. Returned plans are
pulled exactly inside the speed and velocity-change limits (:func:`within_limits`).

**Failure handling**: the planner calls its solvers through a small protocol
(:class:`PlanSolver`: parameters and warm start in, decision vector, multipliers and
status out, or an exception), tried in order (:attr:`VOMPCPlanner.solvers`; by default
the CasADi ones above, which may be replaced to inject another backend). Every candidate
plan is checked numerically by the planner against the current parameters (the same
constraint functions, evaluated outside the solver, within :data:`FEASIBILITY_TOL`),
whichever solver returned it: with soft constraints the speed and velocity-change limits
(any VO violation is slack, recomputed from the plan), with hard ones every row. A solver
that raises, reports failure without a feasible iterate, or returns a non-finite or
rejected plan never crashes the planner. When no solver's plan is accepted the planner
never freezes: it takes the **least bad motion** among

- ``"shifted_plan"``: the previous solved plan shifted by one step (at most N−1 times in
  a row);
- ``"vo"``: classic VO's velocity (:func:`planners.vo.select_velocity`, on the measured,
  uninflated obstacles), held over the horizon; ``"vo_least_penetrating"`` when VO's
  reachable avoidance set is empty and it returns its least-penetrating velocity;
- ``"hold"``: the current velocity held (when the robot moves);
- ``"brake"``: maximum deceleration toward zero,

each pulled inside the limits and scored by its worst value of the planner's own VO
constraints (the **inflated** discs with margin and radius cap, as the solver saw them)
over all N steps; penetrations within :data:`FEASIBILITY_TOL` of the least tie, ties go to
the lower cost (the objective without slack), then :data:`FALLBACK_ORDER`. So the robot
brakes only where braking is the least bad. Each kind is counted with
:meth:`Planner._count_fallback` and logged at DEBUG level with the scores.

The package: :mod:`~planners.vo_mpc.config` (options), :mod:`~planners.vo_mpc.problem`
(the NLP, built once, and its parameter layout), :mod:`~planners.vo_mpc.solver` (the
solver protocol, the CasADi backends, JIT cache), :mod:`~planners.vo_mpc.planner` (the
planner: warm starts, slots, the check and the least-bad fallback),
:mod:`~planners.vo_mpc.plans` (the limits and the shifted and braking plans).
"""

from __future__ import annotations

from planners.vo_mpc.config import (
    FEASIBILITY_TOL,
    GBM_DEFAULTS,
    HESSIANS,
    HOLONOMIC_DEFAULTS,
    QP_SOLVERS,
    SOLVERS,
    VO_MPC_TRACKER,
    VOMPCConfig,
    default_config,
)
from planners.vo_mpc.planner import (
    FALLBACK_BRAKE,
    FALLBACK_HOLD,
    FALLBACK_ORDER,
    FALLBACK_SHIFTED,
    FALLBACK_VO,
    FALLBACK_VO_LEAST,
    LIMIT_REPAIR_TOL,
    VOMPCPlanner,
)
from planners.vo_mpc.plans import within_limits
from planners.vo_mpc.problem import (
    Problem,
    declared_noise,
    relevant_tracks,
    step_taus,
    trusted_steps,
    with_static_circles,
)
from planners.vo_mpc.solver import CasadiSolver, PlanSolver, SolverError, SolverResult

__all__ = [
    "FALLBACK_BRAKE",
    "FALLBACK_HOLD",
    "FALLBACK_ORDER",
    "FALLBACK_SHIFTED",
    "FALLBACK_VO",
    "FALLBACK_VO_LEAST",
    "FEASIBILITY_TOL",
    "GBM_DEFAULTS",
    "HESSIANS",
    "HOLONOMIC_DEFAULTS",
    "LIMIT_REPAIR_TOL",
    "QP_SOLVERS",
    "SOLVERS",
    "VO_MPC_TRACKER",
    "CasadiSolver",
    "PlanSolver",
    "Problem",
    "SolverError",
    "SolverResult",
    "VOMPCConfig",
    "VOMPCPlanner",
    "declared_noise",
    "default_config",
    "relevant_tracks",
    "step_taus",
    "trusted_steps",
    "with_static_circles",
    "within_limits",
]
