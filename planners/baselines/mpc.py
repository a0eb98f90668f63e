"""``"mpc"``: plain model-predictive control with distance constraints on
constant-velocity forecasts (CasADi + IPOPT), no velocity obstacles.

Over ``horizon`` steps of dt the decision variables are the robot's velocities
v_1 … v_N (positions p_k = p_0 + dt Σ v); each obstacle j is forecast at constant
velocity, o_j + k·dt·u_j, and must stay at least r + r_j + ``margin`` away from p_k.
The distance constraints are soft (a slack with an exact L1 penalty), so a crowded
scene yields the least-penetrating plan instead of an infeasible one. The speed and
the change of velocity per step are bounded by the robot's top speed and
acceleration. The cost is the distance to the goal along the plan and the effort.
The problem is built once with parameters; each step sets them and warm-starts from
the shifted previous solution, turned ``bias`` radians clockwise: on an exactly head-on
course the distance constraints push only backwards, and the turned guess lets the
solver find the pass on the right.
"""

from __future__ import annotations

import time

import numpy as np

from planners.base import Planner
from vo_gym.interface import ControlSpec, Observation
from vo_gym.validation import check_int, check_real

__all__ = ["MPCPlanner"]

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
        bias: clockwise turn of the initial guess [rad].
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
        max_iter: int = 60,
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
        self.bias = check_real("bias", bias, -np.pi, np.pi)
        self.slots = int(spec.obstacle_slots or 10)
        self._build()
        self._guess: np.ndarray | None = None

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
        for step in range(n):
            future = o_pos + (step + 1) * dt * o_vel
            rel = future - ca.repmat(positions[:, step].T, k, 1)
            dist_sq = ca.sum2(rel**2)
            need = (o_rad + self.spec.radius + self.margin) ** 2
            g.append(active * (need - dist_sq) - s[:, step])
        # --- objective
        to_goal = positions - ca.repmat(goal, 1, n)
        dist = ca.sqrt(ca.sum1(to_goal**2) + 1e-4)
        cost = self.w_goal * ca.sum2(dist) + self.w_terminal * dist[n - 1]
        cost += self.w_effort * ca.sum2(ca.sum1(dv**2)) + self.w_slack * ca.sum1(ca.vec(s))
        x = ca.vertcat(ca.vec(v), ca.vec(s))
        p = ca.vertcat(p0, v0, goal, ca.vec(o_pos), ca.vec(o_vel), o_rad, active)
        nlp = {"x": x, "p": p, "f": cost, "g": ca.vertcat(*g)}
        opts = {
            "ipopt.print_level": 0,
            "ipopt.max_iter": self.max_iter,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.warm_start_init_point": "yes",
        }
        self._solver = ca.nlpsol("mpc", "ipopt", nlp, opts)
        vmax, dvmax = self.spec.max_speed, self.spec.max_accel * dt
        self._ubg = np.concatenate((np.full(n, vmax**2), np.full(n, dvmax**2), np.zeros(k * n)))
        self._lbg = np.concatenate((np.zeros(2 * n), np.full(k * n, -np.inf)))
        self._lbx = np.concatenate((np.full(2 * n, -vmax), np.zeros(k * n)))
        self._ubx = np.concatenate((np.full(2 * n, vmax), np.full(k * n, np.inf)))

    def _reset(self, seed: int | None) -> None:
        self._guess = None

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

    def _plan(self, obs: Observation) -> np.ndarray:
        t0 = time.perf_counter()
        n = self.horizon
        if self._guess is None:
            v = np.tile(obs.velocity, (n, 1))
        else:
            v = self._guess[: 2 * n].reshape(n, 2)
            v = np.vstack((v[1:], v[-1:]))
        c, s = np.cos(self.bias), np.sin(self.bias)
        v = v @ np.array(((c, -s), (s, c)))  # row vectors: turned clockwise by bias
        guess = np.concatenate((v.ravel(), np.zeros(self.slots * n)))
        sol = self._solver(
            x0=guess,
            p=self._params(obs),
            lbx=self._lbx,
            ubx=self._ubx,
            lbg=self._lbg,
            ubg=self._ubg,
        )
        x = np.asarray(sol["x"]).ravel()
        if not self._solver.stats().get("success", False):
            self._count_fallback("solver_not_converged")  # the iterate is still the least bad
        self._guess = x
        velocities = x[: 2 * n].reshape(n, 2)
        self.debug.planned_velocities = velocities
        self.debug.planned_positions = obs.position + self.spec.dt * np.vstack(
            (np.zeros(2), np.cumsum(velocities, axis=0))
        )
        self.debug.solve_time = time.perf_counter() - t0
        return velocities[0]
