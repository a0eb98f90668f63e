"""VO-MPC's CasADi calls without DMs (``planners/vo_mpc/numeric.py``): the buffered
evaluation gives bit for bit the numbers of an ordinary CasADi call, for the problem's
own functions and for a real ``nlpsol`` solve, and an input left out takes CasADi's
default (never the previous call's value). Units: m/s, m."""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np
import pytest
from _scenes import default_spec
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.vo_mpc import VOMPCConfig
from planners.vo_mpc.numeric import NumericFunction
from planners.vo_mpc.problem import build_problem
from planners.vo_mpc.solver import CasadiSolver, casadi_solvers

SPEC = default_spec()  # 1.5 m/s top speed


@pytest.fixture(scope="module")
def problem():
    return build_problem(VOMPCConfig(horizon=4, constraint_slots=2), SPEC, SPEC.dt)


def _params(problem, rng: np.random.Generator, low: float = -2.0) -> np.ndarray:
    """A parameter vector of two filled slots at x, y in [low, 2] [m] (the robot at the
    origin heading +x at 0.5 m/s), walls on (:meth:`pack`)."""
    n = problem.n_steps
    positions = rng.uniform(low, 2.0, (2, n, 2))
    velocities = rng.uniform(-1.0, 1.0, (2, n, 2))
    radii = rng.uniform(0.5, 1.0, (2, n))
    walls = np.array([-5.0, -5.0, 5.0, 5.0])
    return problem.pack(
        np.zeros(2), np.array([0.5, 0.0]), np.array([4.0, 0.0]),
        positions, velocities, radii, None, walls,
    )  # fmt: skip


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_hard_rows_and_cost_equal_a_dm_call_bit_for_bit(problem, seed):
    rng = np.random.default_rng(seed)
    params = _params(problem, rng)
    plan = rng.uniform(-1.5, 1.5, (problem.n_steps, 2))
    g = np.asarray(problem.constraints(ca.DM(plan.ravel()), ca.DM(params))).ravel()
    cost = float(problem.cost(ca.DM(plan.ravel()), ca.DM(params)))
    rows = problem.hard_rows(plan, params)
    assert rows.dtype == np.float64 and rows.shape == problem.ubg.shape
    assert np.array_equal(rows, g)
    assert problem.plan_cost(plan, params) == cost
    # a DM argument is read in CasADi's (column-major) order, like the array
    assert np.array_equal(problem.hard_rows(ca.DM(plan.ravel()), ca.DM(params)), g)


def test_outputs_are_fresh_arrays_and_inputs_are_copied(problem):
    rng = np.random.default_rng(1)
    params = _params(problem, rng)
    plan = np.full((problem.n_steps, 2), 0.3)
    first = problem.hard_rows(plan, params)
    kept = first.copy()
    plan[:] = -0.7  # changing the caller's arrays or calling again leaves `first` alone
    second = problem.hard_rows(plan, params)
    assert np.array_equal(first, kept) and not np.array_equal(first, second)
    assert np.array_equal(second, np.asarray(problem.constraints(plan.ravel(), params)).ravel())


def test_nlpsol_through_the_buffer_equals_the_keyword_dm_call(problem):
    rng = np.random.default_rng(2)
    solver = casadi_solvers(VOMPCConfig(horizon=4, constraint_slots=2), problem, 1.5)[0]
    nlpsol = solver.nlpsol
    numeric = NumericFunction(nlpsol)
    params = _params(problem, rng, low=1.6)  # slots ahead: a solve that converges
    x0 = problem.decision(np.tile([0.5, 0.0], (problem.n_steps, 1)), params)
    lam0 = np.full(len(problem.ubg), 0.01)
    bounds = {"lbx": problem.lbx, "ubx": problem.ubx, "lbg": -np.inf, "ubg": problem.ubg}
    for kwargs in ({"lam_g0": lam0}, {}):  # then lam_g0 left out (see the test below)
        ref = nlpsol(x0=x0, p=ca.DM(params), **bounds, **kwargs)
        ref_stats = nlpsol.stats()
        out = numeric(x0=x0, p=params, **bounds, **kwargs)
        assert set(out) == set(nlpsol.name_out())
        for name, value in out.items():
            assert np.array_equal(value, np.asarray(ref[name]).ravel()), name
        stats = numeric.stats()
        assert stats["return_status"] == ref_stats["return_status"]
        assert stats["iter_count"] == ref_stats["iter_count"] > 0
    # CasadiSolver's result is the buffered call's
    result = CasadiSolver(nlpsol, problem, 1.5, "convex").solve(params, x0, lam0)
    ref = nlpsol(
        x0=x0, p=params, **bounds, lam_g0=lam0,
        lam_x0=solver._slack_bound_duals(lam0),
    )  # fmt: skip
    assert np.array_equal(result.x, np.asarray(ref["x"]).ravel())
    assert np.array_equal(result.lam, np.asarray(ref["lam_g"]).ravel())
    assert result.status == nlpsol.stats()["return_status"] == "Solve_Succeeded"
    assert result.success is True


def test_a_left_out_input_takes_the_default_not_the_last_value():
    x, y = ca.SX.sym("x"), ca.SX.sym("y", 2)
    f = ca.Function("f", [x, y], [x + y, 2 * x], ["x", "y"], ["s", "d"])
    numeric = NumericFunction(f)
    out = numeric(x=1.0, y=[2.0, 3.0])
    assert np.array_equal(out["s"], [3.0, 4.0]) and np.array_equal(out["d"], [2.0])
    out = numeric(y=np.array([2.0, 3.0]))  # x left out: 0, as f(y=...) gives
    assert np.array_equal(out["s"], [2.0, 3.0]) and np.array_equal(out["d"], [0.0])
    s, d = numeric(5.0, np.array([[1.0], [1.0]]))
    assert np.array_equal(s, [6.0, 6.0]) and np.array_equal(d, [10.0])
    with pytest.raises(ValueError, match=r"unknown inputs \['z'\] of f; allowed: \['x', 'y'\]"):
        numeric(z=1.0)
    with pytest.raises(ValueError, match="f takes 2 inputs, got 1"):
        numeric(1.0)
    with pytest.raises(ValueError, match="either all by position or all by name"):
        numeric(1.0, y=[0.0, 0.0])


def test_bad_functions_and_casadi_errors_are_refused_clearly():
    with pytest.raises(ValueError, match=r"function must be a casadi\.Function, got dict"):
        NumericFunction({})
    x = ca.SX.sym("x", 2)
    sparse = ca.Function("sparse", [x], [ca.diag(x)])
    with pytest.raises(ValueError, match="sparse's output 0 must be dense"):
        NumericFunction(sparse)
    m = ca.MX.sym("m")
    checked = NumericFunction(ca.Function("checked", [m], [m.attachAssert(m > 0, "m <= 0")]))
    assert np.array_equal(checked(2.0)[0], [2.0])
    with pytest.raises(RuntimeError, match="m <= 0"):
        checked(-1.0)


def test_a_copy_has_its_own_buffer(problem):
    rng = np.random.default_rng(3)
    params = _params(problem, rng)
    plan = np.full((problem.n_steps, 2), 0.2)
    g = problem.hard_rows(plan, params)
    twin = copy.deepcopy(problem)
    assert np.array_equal(twin.hard_rows(plan, params), g)
    numeric = problem._numeric["constraints"]
    clone = copy.deepcopy(numeric)
    assert clone is not numeric and clone._buffer is not numeric._buffer
    assert np.array_equal(clone(plan, params)[0], g)
