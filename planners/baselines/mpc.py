"""``"mpc"``: plain model-predictive control with distance constraints on
constant-velocity forecasts (CasADi + IPOPT), no velocity obstacles.

Over ``horizon`` steps of dt the decision variables are the robot's velocities
v_1 … v_N (positions p_k = p_0 + dt Σ v); each obstacle j is forecast at constant
velocity, o_j + k·dt·u_j, and must stay at least r + r_j + ``margin`` away from p_k
(squared form, ‖p_k − o_jk‖² ≥ (r + r_j + margin)²). The distance constraints are soft:
one slack per obstacle and step [m²] with an exact L1 penalty, so the problem is always
feasible and a crowded scene yields the least-penetrating plan instead of an infeasible
one. The speed and the change of velocity per step are bounded by the robot's top speed
and acceleration. The cost is the distance to the goal along the plan and the effort.

The problem is built once with parameters. Each step warm-starts IPOPT from the shifted
previous solution, primal and dual (the multipliers shifted by one step as well), with
the slacks set to the guess's own violations, so the guess is feasible; the guess is
turned ``bias`` radians clockwise: on an exactly head-on course the distance constraints
push only backwards, and the turned guess lets the solver find the pass on the right.
IPOPT stops at ``tol`` (the default 1e-8 of IPOPT would need hundreds of iterations on
these degenerate, slack-touching optima; 1e-4 is far below what a 0.25 s control step
can tell apart).

A solve that does not converge never ends the episode: its iterate is used if it is
finite and within the speed and acceleration limits (pulled inside them), else the
shifted previous plan, else holding the current velocity inside the limits; each case is
counted in :attr:`~planners.base.Planner.fallbacks` and :attr:`MPCPlanner.solver_stats`.
"""

from __future__ import annotations

import logging
import time
from collections import Counter

import numpy as np

from planners.base import Planner
from vo_gym.interface import ControlSpec, Observation
from vo_gym.validation import check_int, check_real

__all__ = ["MPCPlanner"]

logger = logging.getLogger(__name__)

_FAR = 1.0e3  # where empty obstacle slots are put [m]


class MPCPlanner(Planner):
    """Plain MPC with soft distance constraints.

    Args:
        spec: the env's control spec (its ``obstacle_slots`` sizes the problem).
        horizon: N, steps of dt.
        margin: extra clearance in the distance constraints [m].
        w_goal: weight of the distance to the goal per step [1/m].
        w_terminal: extra weight of the last step's distance to the goal [1/m].
        w_effort: weight of the squared velocity change [s²/m²].
        w_slack: weight of the constraint violation (exact penalty) [1/m²].
        max_iter: IPOPT iterations per solve.
        tol: IPOPT's convergence tolerance (scaled NLP error) [-]; 10·tol is its
            "acceptable" level.
        bias: clockwise turn of the initial guess [rad].

    Attributes:
        solver_stats: since the last reset: ``solves``, ``converged`` (IPOPT reported
            success, acceptable level included), ``iterations`` (summed over the
            converged solves and those stopped by ``max_iter``) and one count per IPOPT
            return status (``status:<name>``; ``status:exception`` if casadi raised).
    """

    name = "mpc"

    def __init__(
        self,
        spec: ControlSpec,
        horizon: int = 15,
        margin: float = 0.05,
        w_goal: float = 1.0,
        w_terminal: float = 2.0,
        w_effort: float = 0.1,
        w_slack: float = 100.0,
        max_iter: int = 100,
        tol: float = 1e-4,
        bias: float = 0.1,
    ) -> None:
        super().__init__(spec)
        self.horizon = check_int("horizon", horizon, 1, 100)
        self.margin = check_real("margin", margin, 0.0)
        self.w_goal = check_real("w_goal", w_goal, 0.0)
        self.w_terminal = check_real("w_terminal", w_terminal, 0.0)
        self.w_effort = check_real("w_effort", w_effort, 0.0)
        self.w_slack = check_real("w_slack", w_slack, 0.0, low_open=True)
        self.max_iter = check_int("max_iter", max_iter, 1)
        self.tol = check_real("tol", tol, 0.0, 1.0, low_open=True)
        self.bias = check_real("bias", bias, -np.pi, np.pi)
        self.slots = int(spec.obstacle_slots or 10)
        self._build()
        self._guess: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._lam_x: np.ndarray | None = None
        self.solver_stats: Counter[str] = Counter()

    def _build(self) -> None:
        import casadi as ca

        n, k, dt = self.horizon, self.slots, self.spec.dt
        # --- decision variables: velocities (2, N), slacks (K, N)
        v = ca.SX.sym("v", 2, n)
        s = ca.SX.sym("s", k, n)
        # --- parameters: robot state, goal, obstacles (pos, vel, radius, active)
        p0, v0, goal = ca.SX.sym("p0", 2), ca.SX.sym("v0", 2), ca.SX.sym("goal", 2)
        o_pos, o_vel = ca.SX.sym("o_pos", k, 2), ca.SX.sym("o_vel", k, 2)
        o_rad, active = ca.SX.sym("o_rad", k), ca.SX.sym("active", k)
        # --- dynamics: single integrator
        positions = ca.repmat(p0, 1, n) + dt * ca.cumsum(v, 1)
        dv = v - ca.horzcat(v0, v[:, : n - 1])
        # --- constraints: speed, acceleration, soft distances
        g = [ca.sum1(v**2).T, ca.sum1(dv**2).T]
        violations = []
        for step in range(n):
            future = o_pos + (step + 1) * dt * o_vel
            rel = future - ca.repmat(positions[:, step].T, k, 1)
            dist_sq = ca.sum2(rel**2)
            need = (o_rad + self.spec.radius + self.margin) ** 2
            violations.append(active * (need - dist_sq))
            g.append(violations[-1] - s[:, step])
        # --- objective
        to_goal = positions - ca.repmat(goal, 1, n)
        dist = ca.sqrt(ca.sum1(to_goal**2) + 1e-4)
        cost = self.w_goal * ca.sum2(dist) + self.w_terminal * dist[n - 1]
        cost += self.w_effort * ca.sum2(ca.sum1(dv**2)) + self.w_slack * ca.sum1(ca.vec(s))
        x = ca.vertcat(ca.vec(v), ca.vec(s))
        p = ca.vertcat(p0, v0, goal, ca.vec(o_pos), ca.vec(o_vel), o_rad, active)
        nlp = {"x": x, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts = {
            "print_time": False,
            "error_on_fail": False,
            "show_eval_warnings": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": self.max_iter,
            "ipopt.tol": self.tol,
            "ipopt.acceptable_tol": 10.0 * self.tol,
            "ipopt.acceptable_iter": 3,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.warm_start_bound_push": 1e-6,
            "ipopt.warm_start_mult_bound_push": 1e-6,
            "ipopt.mu_init": 1e-3,
        }
        self._solver = ca.nlpsol("mpc", "ipopt", nlp, opts)
        # the distance violations (K·N,) [m²] of velocities v (2N,) for the slack guess
        self._violation = ca.Function("violation", [ca.vec(v), p], [ca.vertcat(*violations)])
        # the spec's velocity change per control step (the whole speed disc's diameter for
        # a holonomic robot)
        vmax, dvmax = self.spec.max_speed, self.spec.max_velocity_change
        self._vmax, self._dvmax = vmax, dvmax
        self._ubg = np.concatenate((np.full(n, vmax**2), np.full(n, dvmax**2), np.zeros(k * n)))
        self._lbg = np.concatenate((np.zeros(2 * n), np.full(k * n, -np.inf)))
        self._lbx = np.concatenate((np.full(2 * n, -vmax), np.zeros(k * n)))
        self._ubx = np.concatenate((np.full(2 * n, vmax), np.full(k * n, np.inf)))

    def _reset(self, seed: int | None) -> None:
        self._guess = None
        self._lam_g = None
        self._lam_x = None
        self.solver_stats = Counter()

    def _params(self, obs: Observation) -> np.ndarray:
        k = self.slots
        m = min(k, obs.obstacle_positions.shape[0])
        pos = np.full((k, 2), _FAR)
        vel = np.zeros((k, 2))
        rad = np.zeros(k)
        act = np.zeros(k)
        pos[:m] = obs.obstacle_positions[:m]
        vel[:m] = obs.obstacle_velocities[:m]
        rad[:m] = obs.obstacle_radii[:m]
        act[:m] = 1.0
        return np.concatenate(
            (obs.position, obs.velocity, obs.goal, pos.T.ravel(), vel.T.ravel(), rad, act)
        )

    def _shift(self, a: np.ndarray, width: int) -> np.ndarray:
        """``a`` (N blocks of ``width``, step-major) shifted one step, the last repeated."""
        blocks = a.reshape(self.horizon, width)
        return np.vstack((blocks[1:], blocks[-1:])).ravel()

    def _shift_duals(self, lam: np.ndarray) -> np.ndarray:
        """Multipliers of g (speed N, acceleration N, distance K·N) shifted one step."""
        n, k = self.horizon, self.slots
        return np.concatenate(
            (
                self._shift(lam[:n], 1),
                self._shift(lam[n : 2 * n], 1),
                self._shift(lam[2 * n :], k),
            )
        )

    def _within_limits(self, velocities: np.ndarray, v0: np.ndarray) -> np.ndarray:
        """``velocities`` (N, 2) [m/s] pulled inside the speed and acceleration limits, step by
        step from the current velocity ``v0`` [m/s] (a step change is cut to a·dt, then the
        speed to v_max)."""
        out = np.empty_like(velocities)
        prev = np.asarray(v0, dtype=np.float64)
        for i, vel in enumerate(velocities):
            step = vel - prev
            norm = float(np.hypot(*step))
            if norm > self._dvmax:
                vel = prev + step * (self._dvmax / norm)
            speed = float(np.hypot(*vel))
            if speed > self._vmax:
                vel = vel * (self._vmax / speed)
            out[i] = vel
            prev = vel
        return out

    def _initial_guess(self, obs: Observation, params: np.ndarray) -> np.ndarray:
        n = self.horizon
        if self._guess is None:
            v = np.tile(obs.velocity, (n, 1))
        else:
            v = self._shift(self._guess[: 2 * n], 2).reshape(n, 2)
        c, s = np.cos(self.bias), np.sin(self.bias)
        v = v @ np.array(((c, -s), (s, c)))  # row vectors: turned clockwise by bias
        v = self._within_limits(v, obs.velocity)
        # slacks at the guess's own violations: the guess is feasible
        viol = np.asarray(self._violation(v.ravel(), params)).ravel()
        return np.concatenate((v.ravel(), np.maximum(viol, 0.0)))

    def _plan(self, obs: Observation) -> np.ndarray:
        t0 = time.perf_counter()
        n = self.horizon
        params = self._params(obs)
        guess = self._initial_guess(obs, params)
        args = {
            "x0": guess,
            "p": params,
            "lbx": self._lbx,
            "ubx": self._ubx,
            "lbg": self._lbg,
            "ubg": self._ubg,
        }
        if self._lam_g is not None and self._lam_x is not None:
            args["lam_g0"] = self._shift_duals(self._lam_g)
            lam_x = self._lam_x.copy()
            lam_x[: 2 * n] = self._shift(lam_x[: 2 * n], 2)
            lam_x[2 * n :] = self._shift(lam_x[2 * n :], self.slots)
            args["lam_x0"] = lam_x
        self.solver_stats["solves"] += 1
        try:
            sol = self._solver(**args)
            stats = self._solver.stats()
            x = np.asarray(sol["x"], dtype=np.float64).ravel()
            status = str(stats.get("return_status", ""))
            converged = bool(stats.get("success", False))
            if converged or status == "Maximum_Iterations_Exceeded":
                self.solver_stats["iterations"] += int(stats.get("iter_count", 0))
        except RuntimeError as exc:  # casadi raises on an evaluation error
            logger.debug("mpc solve raised: %s", exc)
            x, status, converged = np.full_like(guess, np.nan), "exception", False
        self.solver_stats[f"status:{status}"] += 1
        velocities = self._accepted(x, guess, obs, converged)
        if converged:
            self.solver_stats["converged"] += 1
            self._guess = x
            self._lam_g = np.asarray(sol["lam_g"], dtype=np.float64).ravel()
            self._lam_x = np.asarray(sol["lam_x"], dtype=np.float64).ravel()
        else:
            self._guess = np.concatenate((velocities.ravel(), np.zeros(self.slots * n)))
            self._lam_g = self._lam_x = None
        self.debug.planned_velocities = velocities
        self.debug.planned_positions = obs.position + self.spec.dt * np.vstack(
            (np.zeros(2), np.cumsum(velocities, axis=0))
        )
        viol = np.asarray(self._violation(velocities.ravel(), params)).ravel()
        self.debug.slack = float(max(viol.max(initial=0.0), 0.0))
        self.debug.solve_time = time.perf_counter() - t0
        return velocities[0]

    def _accepted(
        self, x: np.ndarray, guess: np.ndarray, obs: Observation, converged: bool
    ) -> np.ndarray:
        """The plan (N, 2) [m/s] to execute: the solution, or the least bad fallback."""
        n = self.horizon
        if converged:
            return self._within_limits(x[: 2 * n].reshape(n, 2), obs.velocity)
        if np.all(np.isfinite(x[: 2 * n])):
            self._count_fallback("solver_not_converged")  # the iterate is the least bad
            return self._within_limits(x[: 2 * n].reshape(n, 2), obs.velocity)
        self._count_fallback("solver_failed")  # no iterate: the (feasible) guess
        return guess[: 2 * n].reshape(n, 2)
