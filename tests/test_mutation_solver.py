"""VO-MPC's CasADi solver wrapper (``planners/vo_mpc/solver.py``: ``CasadiSolver.solve``
and its slack warm start) pinned for the mutation run (``tests/studies/mutation.py``):
a real problem, a recording stand-in for the ``nlpsol`` so each argument the wrapper
passes and each field it returns is checked exactly. Units: m/s, m."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import default_spec

from planners.vo_mpc import VOMPCConfig
from planners.vo_mpc.problem import build_problem
from planners.vo_mpc.solver import CasadiSolver, SolverError, SolverResult

SPEC = default_spec()  # 1.5 m/s top speed


class _Recording:
    """A stand-in for ``ca.nlpsol``: records its keyword arguments, returns fixed x and
    lam_g (as column lists, like CasADi's DM), and its stats (or raises from stats())."""

    def __init__(self, x, lam, stats=None):
        self.x, self.lam, self._stats, self.calls = x, lam, stats, []

    def __call__(self, **kwargs):
        self.calls.append(kwargs)
        return {"x": [[v] for v in self.x], "lam_g": [[v] for v in self.lam]}

    def stats(self):
        if isinstance(self._stats, Exception):
            raise self._stats
        return self._stats


def _problem(soft: bool, horizon: int = 3, slots: int = 2, weight: float = 4.0):
    """Soft at every step (``hard_steps=0``: the hand-computed warm starts below sum every
    step's VO duals; the leading hard steps are tested in test_vo_mpc_speed)."""
    cfg = VOMPCConfig(
        horizon=horizon, constraint_slots=slots, soft_constraints=soft, slack_weight=weight,
        hard_steps=0,
    )  # fmt: skip
    return build_problem(cfg, SPEC, SPEC.dt)


@pytest.fixture(scope="module")
def soft_problem():
    return _problem(soft=True)


@pytest.fixture(scope="module")
def hard_problem():
    return _problem(soft=False)


def test_slack_warm_start_without_duals_is_minus_one_on_every_slack(soft_problem):
    solver = CasadiSolver(_Recording([], []), soft_problem, SPEC.max_speed, "convex")
    lam_x = solver._slack_bound_duals(None)
    n, k = soft_problem.n_steps, soft_problem.n_slots
    assert lam_x.shape == (soft_problem.n_x,) == (2 * n + k + 1,)
    assert np.array_equal(lam_x, np.r_[np.zeros(2 * n), -np.ones(k + 1)])


def test_slack_warm_start_sums_each_slots_vo_duals_and_the_walls(soft_problem):
    problem = soft_problem
    n, k, w = problem.n_steps, problem.n_slots, problem.slack_weight
    assert (n, k, w) == (3, 2, 4.0)
    n_rows = len(problem.ubg)
    lam0 = np.full(n_rows, 100.0)  # rows beyond the wall rows must not count
    vo = np.array([[1.0, 0.5], [1.0, 0.25], [0.0, 8.0]])  # (N, K), step-major
    lam0[: n * k] = vo.ravel()
    walls = np.zeros(4 * n)
    walls[[0, 5, 11]] = [0.5, 0.25, 1.25]  # sum 2
    lam0[problem.n_vo_rows : problem.n_position_rows] = walls
    solver = CasadiSolver(_Recording([], []), problem, SPEC.max_speed, "convex")
    lam_x = solver._slack_bound_duals(lam0)
    # slot 0: 2/4 - 1; slot 1: 8.75/4 - 1 > 0, clipped to 0; walls: 2/4 - 1
    assert np.array_equal(lam_x, np.r_[np.zeros(2 * n), -0.5, 0.0, -0.5])
    assert np.array_equal(lam0[: n * k], vo.ravel())  # the warm start is left as it was


def test_soft_solve_passes_bounds_warm_starts_and_returns_floats(soft_problem):
    problem = soft_problem
    n_x, n_g = problem.n_x, len(problem.ubg)
    nlpsol = _Recording(range(n_x), [0.5] * n_g, {"return_status": "Solve_Succeeded", "success": 1})
    solver = CasadiSolver(nlpsol, problem, SPEC.max_speed, "convex")
    params = np.zeros(problem.nlp["p"].shape[0])
    x0, lam0 = np.full(n_x, 0.1), np.full(n_g, 0.75)  # slot sums 2.25: duals -0.4375
    result = solver.solve(params, x0, lam0)
    (call,) = nlpsol.calls
    assert set(call) == {"x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_g0", "lam_x0"}
    assert call["x0"] is x0 and call["lam_g0"] is lam0
    assert call["p"] is params  # passed on as it is (a Function is called without DMs)
    assert np.array_equal(np.asarray(call["lbx"]).ravel(), problem.lbx)
    assert np.array_equal(np.asarray(call["ubx"]).ravel(), problem.ubx)
    assert call["lbg"] == -np.inf
    assert np.array_equal(np.asarray(call["ubg"]).ravel(), problem.ubg)
    assert np.array_equal(call["lam_x0"], solver._slack_bound_duals(lam0))
    assert np.array_equal(call["lam_x0"][2 * problem.n_steps : -1], [-0.4375, -0.4375])
    assert isinstance(result, SolverResult)
    assert result.x.dtype == np.float64 and np.array_equal(result.x, np.arange(n_x))
    assert result.lam.dtype == np.float64 and np.array_equal(result.lam, np.full(n_g, 0.5))
    assert result.status == "Solve_Succeeded" and result.success is True
    # without duals: no lam_g0, and the slacks' warm start of no duals
    solver.solve(params, x0, None)
    assert "lam_g0" not in nlpsol.calls[-1]
    assert np.array_equal(nlpsol.calls[-1]["lam_x0"], solver._slack_bound_duals(None))
    assert nlpsol.calls[-1]["p"] is params


def test_hard_solve_bounds_the_velocity_boxes_and_reads_missing_stats(hard_problem):
    problem = hard_problem
    nlpsol = _Recording([0.2] * problem.n_x, [0.0] * len(problem.ubg), {})
    solver = CasadiSolver(nlpsol, problem, SPEC.max_speed, "exact")
    result = solver.solve(np.zeros(problem.nlp["p"].shape[0]), np.zeros(problem.n_x), None)
    (call,) = nlpsol.calls
    assert set(call) == {"x0", "p", "lbx", "ubx", "lbg", "ubg"}
    assert (call["lbx"], call["ubx"]) == (-SPEC.max_speed, SPEC.max_speed) == (-1.5, 1.5)
    assert result.status == "" and result.success is False


def test_an_aborted_solve_raises_solver_error_with_the_cause(hard_problem):
    problem = hard_problem
    cause = RuntimeError("eigen-clip did not converge")
    nlpsol = _Recording([0.0] * problem.n_x, [0.0] * len(problem.ubg), cause)
    solver = CasadiSolver(nlpsol, problem, SPEC.max_speed, "exact")
    with pytest.raises(SolverError, match=r"^aborted: eigen-clip did not converge$") as info:
        solver.solve(np.zeros(problem.nlp["p"].shape[0]), np.zeros(problem.n_x), None)
    assert info.value.__cause__ is cause
