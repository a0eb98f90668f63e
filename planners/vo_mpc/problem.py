"""VO-MPC's parametric NLP, built once: decision variables, dynamics, constraints,
objective, the parameter layout and the numerical constraint check.

Also the two pieces of the method that shape the problem's data: the per-step VO
truncation horizons (:func:`step_taus`) and which tracks can matter at all
(:func:`relevant_tracks`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from planners.vo_mpc.config import VOMPCConfig
from planners.vo_mpc.numeric import NumericFunction
from planners.vo_mpc.wheels import gbm_rows
from vo_gym.geometry import vo_value
from vo_gym.interface import ControlSpec
from vo_gym.prediction import Forecast, TrackerConfig
from vo_gym.validation import check_int, check_real

__all__ = [
    "HESSIAN_REGULARIZATION",
    "OFF_VALUE",
    "STATIC_ID_BASE",
    "Problem",
    "build_problem",
    "declared_noise",
    "relevant_tracks",
    "step_taus",
    "trusted_steps",
    "velocity_change_limit",
    "with_static_circles",
]

OFF_VALUE = 1.0
"""[m] A switched-off slot's constraint reads −OFF_VALUE ≤ 0 (inactive, never binding)."""

STATIC_ID_BASE = -2
"""Static circle j fills a slot under the id ``STATIC_ID_BASE − j``: below the empty-slot
marker −1 and every obstacle id (>= 0), stable while the map is, so the dual warm start
follows it like a tracked obstacle."""

HESSIAN_REGULARIZATION = 1e-6
"""[cost/(m/s)²] Added to the diagonal of the convex Hessian so every QP is strictly convex."""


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
    return (gap <= 0.0).any(axis=1)


def trusted_steps(
    forecast: Forecast, n_steps: int, trust_inflation: float, min_steps: int
) -> np.ndarray:
    """How many leading steps of each track's forecast are trusted: int (H,) in
    [min(min_steps, N), N].

    Step k (k = 1..N) uses the radius at forecast index k; it is trusted while the track's
    inflation there, ``inflated_radii − radii`` [m], is at most ``trust_inflation`` [m].
    The count is the length of the leading run of trusted steps, at least ``min_steps``.
    """
    n = check_int("n_steps", n_steps, 1, forecast.n_steps)
    inflation = forecast.inflated_radii[:, 1 : n + 1] - forecast.radii[:, None]
    ok = inflation <= trust_inflation
    lead = np.where(ok.all(axis=1), n, np.argmin(ok, axis=1)) if ok.size else np.zeros(0)
    return np.clip(lead, min(min_steps, n), n).astype(np.int64)


def velocity_change_limit(spec: ControlSpec, step_dt: float) -> float:
    """The point model's largest velocity change over one planned step of ``step_dt``
    seconds, in m/s: ``max_accel * step_dt`` for the GBM; for a holonomic robot, which
    reaches any velocity of the speed disc in one step, the disc's diameter
    ``2 * max_speed`` (a row that never binds within the speed limit)."""
    if spec.kinematics == "holonomic":
        return spec.max_velocity_change
    return spec.max_accel * step_dt


def declared_noise(tracker: TrackerConfig, spec: ControlSpec) -> TrackerConfig:
    """``tracker`` with the sensor noise the env declares (``spec.position_noise`` [m],
    ``spec.velocity_noise`` [m/s]) where it declares one (> 0); else the tracker's own."""
    changes = {
        name: getattr(spec, name)
        for name in ("position_noise", "velocity_noise")
        if getattr(spec, name) > 0.0
    }
    return dataclasses.replace(tracker, **changes) if changes else tracker


def with_static_circles(forecast: Forecast, circles: np.ndarray) -> Forecast:
    """``forecast`` with the static circles (S, 3) x, y, radius [m] appended as tracks that
    stand still, with no inflation (a map is known exactly) and ids from
    :data:`STATIC_ID_BASE` down; unchanged if there are none."""
    s = len(circles)
    if s == 0:
        return forecast
    n1 = forecast.positions.shape[1]
    positions = np.broadcast_to(circles[:, None, :2], (s, n1, 2))
    radii = circles[:, 2].astype(np.float64)
    return dataclasses.replace(
        forecast,
        ids=np.concatenate([forecast.ids, STATIC_ID_BASE - np.arange(s)]).astype(np.int64),
        radii=np.concatenate([forecast.radii, radii]),
        positions=np.concatenate([forecast.positions, positions]),
        velocities=np.concatenate([forecast.velocities, np.zeros((s, n1, 2))]),
        position_cov=np.concatenate([forecast.position_cov, np.zeros((s, n1, 2, 2))]),
        sigma=np.concatenate([forecast.sigma, np.zeros((s, n1))]),
        inflated_radii=np.concatenate([forecast.inflated_radii, np.repeat(radii[:, None], n1, 1)]),
        calibration=np.concatenate([forecast.calibration, np.ones((s, n1))]),
    )


# ---------------------------------------------------------------------------------------
# The parametric problem
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """The NLP built once, with everything a solver backend and the planner's check need.

    Decision vector ``x``: the velocities v_1..v_N (2N, step-major), then with soft
    constraints one scaled slack σ_j = slack_weight·s_j >= 0 per obstacle slot (K) [cost],
    s_j [m] being the slot's slack, and one for the walls. Constraint order of ``g``:
    VO rows (N·K, step-major: index (k−1)·K + j), the wall rows (4N: x_lo − x_k,
    y_lo − y_k, x_k − x_hi, y_k − y_hi, each for k = 1..N), then the squared speeds (N), then the
    squared velocity changes (N); :attr:`row_steps` holds each row's step k. With soft
    constraints the solver's VO rows read ``value − s_j ≤ 0``; :attr:`constraints` always
    gives the plain values (the hard rows), which the planner checks and scores. The
    parameter vector's layout is :meth:`pack`'s.

    Attributes:
        nlp: the CasADi NLP dict (SX): ``x`` (:attr:`n_x`,), ``p``, ``f`` and ``g``.
        hess_lag: the convex part of the Lagrangian's Hessian, a ``ca.Function``
            (x, p, lam_f, lam_g) -> hess_gamma_x_x, for the ``"convex"`` Hessian option.
        constraints: ``ca.Function`` (plan (2N,), p) -> the hard rows of g (no slack), for
            checking plans outside the solver.
        cost: ``ca.Function`` (plan (2N,), p) -> the objective without the slack penalty.
        ubg: upper bounds of g (lower bounds are −inf) [m, m²/s², m²/s²].
        lbx: lower bounds of x: −v_max [m/s] on velocities, 0 on slacks.
        ubx: upper bounds of x: v_max [m/s] on velocities, +inf on slacks.
        row_steps: the step k = 1..N of each row of g.
        n_steps: N.
        n_slots: K, the obstacle constraint slots.
        step_dt: Δt, the length of a planned step [s].
        soft: whether the VO rows carry slack (:attr:`VOMPCConfig.soft_constraints`).
        slack_weight: the penalty per metre of slack (0 without slack).
        robot_model: :attr:`VOMPCConfig.robot_model`; with ``"gbm"`` the velocity-change
            rows are the 4N rows of :func:`planners.vo_mpc.wheels.gbm_rows` (blocks (A),
            (B), (C+), (C−) of N) [m/s], and the parameters end with the frames e_1..e_N.
        hard_steps: with soft constraints, the leading steps whose VO rows carry no
            slack (:attr:`VOMPCConfig.hard_steps`); their rows are checked like the limits.
        slack_per_step: with soft constraints, one slack per VO row (N·K, step-major like
            the rows) instead of one per slot (:attr:`VOMPCConfig.slack_per_step`).
    """

    nlp: dict[str, Any]
    hess_lag: ca.Function
    constraints: ca.Function
    cost: ca.Function
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    row_steps: np.ndarray
    n_steps: int
    n_slots: int
    step_dt: float
    soft: bool
    slack_weight: float
    robot_model: str = "point"
    hard_steps: int = 0
    slack_per_step: bool = False
    _numeric: dict[str, NumericFunction] = dataclasses.field(
        default_factory=dict, repr=False, compare=False
    )
    """:attr:`constraints` and :attr:`cost` as :class:`NumericFunction`, built on first use."""

    @property
    def n_slacks(self) -> int:
        """Slacks in the decision vector: K (or N·K per step) + 1 with soft constraints."""
        if not self.soft:
            return 0
        return (self.n_vo_rows if self.slack_per_step else self.n_slots) + 1

    @property
    def n_x(self) -> int:
        """Length of the decision vector: 2N, plus :attr:`n_slacks`."""
        return 2 * self.n_steps + self.n_slacks

    @property
    def n_vo_rows(self) -> int:
        """N·K, the VO rows at the head of g."""
        return self.n_steps * self.n_slots

    @property
    def n_position_rows(self) -> int:
        """N·K + 4N: the VO rows, then the wall rows; their values are in metres."""
        return self.n_vo_rows + 4 * self.n_steps

    def pack(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        waypoint: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
        radii: np.ndarray,
        active: np.ndarray | None = None,
        walls: np.ndarray | None = None,
        frames: np.ndarray | None = None,
    ) -> np.ndarray:
        """The parameter vector from p_0 [m], v_0 [m/s], p_w [m] and the M filled slots'
        (M, N, 2) forecast positions [m], (M, N, 2) velocities [m/s] and (M, N) combined
        radii [m].

        Step k of a slot holds forecast index k−1 for position and velocity, k for the
        radius (see :mod:`planners.vo_mpc`); slots M..K−1 are switched off (zeros, flag 0).
        ``active`` (M, N) of 0/1 switches single steps of a filled slot off (default: all
        on; see :attr:`VOMPCConfig.adaptive_horizon`). ``walls`` (4,): x_lo, y_lo, x_hi,
        y_hi [m], the limits of the robot centre's planned positions; ±inf (the default)
        switches a limit off. ``frames`` (N, 2): the unit travel directions e_k of
        ``robot_model="gbm"`` (:func:`planners.vo_mpc.wheels.horizon_frames`), required
        there and refused otherwise.
        """
        if (frames is not None) != (self.robot_model == "gbm"):
            raise ValueError(
                f"frames (N, 2) must be given exactly when robot_model is 'gbm', here "
                f"{self.robot_model!r}"
            )
        limits = np.full(4, np.inf) if walls is None else np.asarray(walls, dtype=np.float64)
        walls_on = np.isfinite(limits).astype(np.float64)
        limits = np.where(walls_on > 0.0, limits, 0.0)
        n, k = self.n_steps, self.n_slots
        m = len(radii)
        # The layout of ``p`` in :func:`_symbolic_problem`: vec() of the K x 2N and K x N
        # matrices is column-major, i.e. step-major, then coordinate, then slot; slots
        # M..K-1 stay 0 (switched off).
        nk = n * k
        end = 6 + 6 * nk
        out = np.zeros(end + 8 + (2 * n if frames is not None else 0))
        out[0:2], out[2:4], out[4:6] = position, velocity, waypoint
        if m:
            slots = out[6:end]
            pos = slots[: 2 * nk].reshape(n, 2, k)
            vel = slots[2 * nk : 4 * nk].reshape(n, 2, k)
            rad = slots[4 * nk : 5 * nk].reshape(n, k)
            pos[:, :, :m] = np.asarray(positions).transpose(1, 2, 0)
            vel[:, :, :m] = np.asarray(velocities).transpose(1, 2, 0)
            rad[:, :m] = np.asarray(radii).T
            flags = slots[5 * nk :].reshape(n, k)
            flags[:, :m] = 1.0 if active is None else np.asarray(active).T
        out[end : end + 4], out[end + 4 : end + 8] = limits, walls_on
        if frames is not None:
            out[end + 8 :] = np.asarray(frames, dtype=np.float64).reshape(n * 2)
        return out

    def with_frames(self, params: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """A copy of ``params`` (the array of :meth:`pack`, ``robot_model="gbm"``) with
        its frames e_1..e_N replaced by ``frames`` (N, 2) [-], the rest unchanged."""
        if self.robot_model != "gbm":
            raise ValueError(
                f"frames exist only when robot_model is 'gbm', here {self.robot_model!r}"
            )
        out = np.array(params, dtype=np.float64, copy=True)
        out[-2 * self.n_steps :] = np.asarray(frames, dtype=np.float64).reshape(self.n_steps * 2)
        return out

    def hard_rows(self, plan: np.ndarray, params: Any) -> np.ndarray:
        """:attr:`constraints` of ``plan`` (N, 2) or (2N,) [m/s] under ``params`` (the
        array of :meth:`pack`, or a DM): the hard rows of g (no slack), 1-D, bit for bit a
        CasADi call's, without converting to DMs and back."""
        numeric = self._numeric_function("constraints")
        if type(plan) is not np.ndarray or type(params) is not np.ndarray:
            return numeric(plan, params)[0]
        plan_in, params_in = numeric.inputs
        plan_in[...] = plan.ravel()
        params_in[...] = params
        numeric.evaluate()
        return numeric.outputs[0].copy()

    def plan_cost(self, plan: np.ndarray, params: Any) -> float:
        """:attr:`cost` of ``plan`` (N, 2) or (2N,) [m/s] under ``params``: the objective
        without the slack penalty [cost], like :meth:`hard_rows`."""
        return float(self._numeric_function("cost")(plan, params)[0][0])

    def _numeric_function(self, name: str) -> NumericFunction:
        numeric = self._numeric.get(name)
        if numeric is None:
            numeric = self._numeric[name] = NumericFunction(getattr(self, name))
        return numeric

    def decision(self, plan: np.ndarray, params: np.ndarray) -> np.ndarray:
        """The decision vector (:attr:`n_x`,) of ``plan`` (N, 2) [m/s]: with soft
        constraints each slot's slack is the least that makes it feasible,
        max(0, max_k value) [m] (:meth:`slacks`), scaled by :attr:`slack_weight`."""
        x = np.asarray(plan, dtype=np.float64).ravel()
        if not self.soft:
            return x
        return np.concatenate([x, self.slack_weight * self.slacks(plan, params)])

    def slacks(self, plan: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Per slot, the largest VO value of ``plan`` over the steps (per row with
        :attr:`slack_per_step`; 0 on the leading :attr:`hard_steps`), then the largest
        wall row's, each at least 0: (:attr:`n_slacks`,) [m] ((K + 1,) for the hard
        problem: what its slacks would be)."""
        g = self.hard_rows(plan, params)
        k, hard = self.n_slots, self.hard_steps * self.n_slots
        out = np.zeros(self.n_slacks if self.soft else k + 1)
        rows = g[: self.n_vo_rows].copy()
        rows[:hard] = 0.0
        if self.slack_per_step:
            out[: self.n_vo_rows] = rows
        elif k:
            out[:k] = rows.reshape(self.n_steps, k).max(axis=0)
        out[-1] = g[self.n_vo_rows : self.n_position_rows].max()
        return np.maximum(out, 0.0, out=out)

    def violation(self, plan: np.ndarray, params: np.ndarray, steps: int | None = None) -> float:
        """Largest violation [m or m²/s²] of the hard constraints of ``plan`` (N, 2) under
        ``params``, over its first ``steps`` steps (default: all N); −inf if no row is
        checked (``steps`` < 1)."""
        excess = self.hard_rows(plan, params)
        excess = excess - self.ubg
        if steps is not None:
            excess = excess[self.row_steps <= steps]
        return float(np.max(excess)) if excess.size else -math.inf

    def limit_violation(self, plan: np.ndarray, params: np.ndarray) -> float:
        """Largest violation of the speed and velocity-change limits alone [m²/s²]."""
        excess = self.hard_rows(plan, params) - self.ubg
        rest = excess[self.n_position_rows :]
        return float(np.max(rest)) if rest.size else -math.inf

    def hard_step_violation(self, plan: np.ndarray, params: np.ndarray) -> float:
        """Largest VO value [m] over the rows of the leading :attr:`hard_steps` steps (with
        soft constraints); −inf when there are none."""
        hard = min(self.hard_steps, self.n_steps) * self.n_slots if self.soft else 0
        if not hard:
            return -math.inf
        return float(self.hard_rows(plan, params)[:hard].max())

    def assess(self, plan: np.ndarray, params: Any) -> tuple[float, float]:
        """(violation, penetration) of ``plan`` (N, 2) [m/s] from one evaluation of the
        hard rows: the violation the planner accepts a solve by (with soft constraints
        :meth:`limit_violation`, else :meth:`violation`) and :meth:`penetration` [m]."""
        g = self.hard_rows(plan, params)
        start = self.n_position_rows if self.soft else 0
        checked = g[start:] - self.ubg[start:]
        violation = float(checked.max()) if checked.size else -math.inf
        hard = min(self.hard_steps, self.n_steps) * self.n_slots if self.soft else 0
        if hard:  # the leading steps' VO rows are hard (their bound is 0)
            violation = max(violation, float(g[:hard].max()))
        position = g[: self.n_position_rows]
        penetration = max(float(position.max()), 0.0) if position.size else 0.0
        return violation, penetration

    def penetration(self, plan: np.ndarray, params: np.ndarray) -> float:
        """Worst VO or wall value of ``plan`` over slots and steps, at least 0 [m]."""
        g = self.hard_rows(plan, params)[: self.n_position_rows]
        return max(float(np.max(g)), 0.0) if g.size else 0.0


def _symbolic_problem(cfg: VOMPCConfig, spec: ControlSpec, step_dt: float) -> dict[str, Any]:
    """The NLP's symbols and expressions: ``x``, ``p``, ``f``, ``g`` (the solver's),
    ``plan`` (the velocities), ``g_hard`` and ``cost`` (without slack), ``hess`` and the
    bounds ``ubg``, ``lbx``, ``ubx``."""
    n, k_slots = cfg.horizon, cfg.constraint_slots
    soft = cfg.soft_constraints and k_slots > 0
    # --- decision variables: v_1..v_N as the columns of a 2 x N matrix; slacks ---
    v = ca.SX.sym("v", 2, n)
    # The slacks enter scaled, σ_j = slack_weight·s_j [cost], so the cost's gradient in
    # them is 1 and their bounds' multipliers are at most 1: unscaled, those multipliers
    # (= slack_weight) would set sqpmethod's merit penalty and make its line search reject
    # the steps of ordinary solves.
    per_step = cfg.slack_per_step
    slack = ca.SX.sym("sigma", k_slots * n if per_step else k_slots) if soft else ca.SX(0, 1)
    wall_slack = ca.SX.sym("sigma_wall") if cfg.soft_constraints else ca.SX(0, 1)
    # --- parameters ---
    p0, v0, waypoint = ca.SX.sym("p0", 2), ca.SX.sym("v0", 2), ca.SX.sym("waypoint", 2)
    obs_pos = ca.SX.sym("obs_pos", k_slots, 2 * n)  # step k: columns 2(k-1), 2(k-1)+1
    obs_vel = ca.SX.sym("obs_vel", k_slots, 2 * n)
    radius = ca.SX.sym("radius", k_slots, n)  # combined radius of slot j at step k
    active = ca.SX.sym("active", k_slots, n)  # slot j's rows at step k on (1) or off (0)
    walls = ca.SX.sym("walls", 4)  # x_lo, y_lo, x_hi, y_hi of the robot centre [m]
    walls_on = ca.SX.sym("walls_on", 4)  # each limit on (1) or off (0)
    gbm = cfg.robot_model == "gbm"
    frames = ca.SX.sym("frames", 2, n) if gbm else None  # e_k, the travel direction at step k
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
    vo_rows, soft_rows = [], []
    for k in range(1, n + 1):
        if k_slots == 0:
            break
        cols = slice(2 * (k - 1), 2 * k)
        rel = obs_pos[:, cols] - ca.repmat(positions[:, k - 1].T, k_slots, 1)
        tau_k = float(taus[k - 1])
        value = vo_value(v[:, k - 1], rel, obs_vel[:, cols], radius[:, k - 1], tau_k, cfg.vo_eps)
        on = active[:, k - 1]
        vo_rows.append(on * value + (on - 1.0) * OFF_VALUE)
        if soft:  # the first hard_steps steps stay hard
            own = slack[(k - 1) * k_slots : k * k_slots] if per_step else slack
            hard = k <= cfg.hard_steps
            soft_rows.append(vo_rows[-1] if hard else vo_rows[-1] - own / cfg.slack_weight)
    # walls: linear position limits on p_1..p_N, rows grouped by limit (4 blocks of N)
    pk = positions[:, 1:]
    excess = [walls[0] - pk[0, :], walls[1] - pk[1, :], pk[0, :] - walls[2], pk[1, :] - walls[3]]
    wall_rows = [(walls_on[i] * excess[i] + (walls_on[i] - 1.0) * OFF_VALUE).T for i in range(4)]
    wall_g = ca.vertcat(*wall_rows)
    speed_sq = ca.sum1(v**2).T
    dv_sq = gbm_rows(v, v0, frames, spec.robot, step_dt) if gbm else ca.sum1(dv**2).T
    g_hard = ca.vertcat(*vo_rows, wall_g, speed_sq, dv_sq)
    wall_soft = wall_g - wall_slack / cfg.slack_weight if cfg.soft_constraints else wall_g
    vo_g = ca.vertcat(*soft_rows) if soft else ca.vertcat(*vo_rows)
    g = ca.vertcat(vo_g, wall_soft, speed_sq, dv_sq)
    ubg = np.concatenate(
        [
            np.zeros(n * k_slots),
            np.zeros(4 * n),
            np.full(n, spec.max_speed**2),
            np.zeros(4 * n) if gbm else np.full(n, velocity_change_limit(spec, step_dt) ** 2),
        ]
    )
    plan = ca.vec(v)
    x = ca.vertcat(plan, slack, wall_slack)
    # --- exact L1 penalty of the slacks ---
    f = cost + ca.sum1(slack) + ca.sum1(wall_slack)
    p = ca.vertcat(
        p0,
        v0,
        waypoint,
        ca.vec(obs_pos),
        ca.vec(obs_vel),
        ca.vec(radius),
        ca.vec(active),
        walls,
        walls_on,
        *([ca.vec(frames)] if gbm else []),
    )
    # --- convex part of the Lagrangian's Hessian: objective + convex constraints only ---
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.shape[0])
    convex = slice(n * k_slots + 4 * n, g.shape[0])
    lagrangian = lam_f * f + ca.dot(ca.fmax(lam_g[convex], 0.0), g[convex])
    n_x = x.shape[0]
    hess = ca.hessian(lagrangian, x)[0] + HESSIAN_REGULARIZATION * ca.SX.eye(n_x)
    if cfg.solver == "ipopt":
        hess = ca.triu(hess)
    hess_fn = ca.Function(
        "nlp_hess_l", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
    )
    n_slack = n_x - 2 * n
    return {
        "x": x,
        "p": p,
        "f": f,
        "g": g,
        "plan": plan,
        "g_hard": g_hard,
        "cost": cost,
        "hess": hess_fn,
        "ubg": ubg,
        "lbx": np.concatenate([np.full(2 * n, -spec.max_speed), np.zeros(n_slack)]),
        "ubx": np.concatenate([np.full(2 * n, spec.max_speed), np.full(n_slack, np.inf)]),
        "soft": cfg.soft_constraints,
    }


def build_problem(cfg: VOMPCConfig, spec: ControlSpec, step_dt: float) -> Problem:
    """Build the parametric NLP of ``cfg`` for ``spec`` with planned steps of ``step_dt`` [s]."""
    sym = _symbolic_problem(cfg, spec, step_dt)
    nlp = {name: sym[name] for name in ("x", "p", "f", "g")}
    constraints = ca.Function("vo_mpc_g", [sym["plan"], sym["p"]], [sym["g_hard"]])
    cost = ca.Function("vo_mpc_cost", [sym["plan"], sym["p"]], [sym["cost"]])
    steps = np.arange(1, cfg.horizon + 1)
    change_steps = np.tile(steps, 4) if cfg.robot_model == "gbm" else steps
    row_steps = np.concatenate(
        [np.repeat(steps, cfg.constraint_slots), np.tile(steps, 4), steps, change_steps]
    )
    return Problem(
        nlp,
        sym["hess"],
        constraints,
        cost,
        sym["ubg"],
        sym["lbx"],
        sym["ubx"],
        row_steps,
        cfg.horizon,
        cfg.constraint_slots,
        step_dt,
        sym["soft"],
        cfg.slack_weight if sym["soft"] else 0.0,
        cfg.robot_model,
        cfg.hard_steps if sym["soft"] else 0,
        bool(cfg.slack_per_step and sym["soft"]),
    )
