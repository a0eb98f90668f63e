"""VO-MPC's fast paths of issue #15's round 4, each pinned bit for bit to its plain form:
the SQP's derivative functions with common subexpressions eliminated
(:func:`planners.vo_mpc.solver.derivative_functions`) against the ones CasADi generates,
and whole closed-loop episodes with them against episodes without. Units: m, m/s."""

from __future__ import annotations

import math

import casadi as ca
import gymnasium as gym
import numpy as np
import pytest
from _scenes import default_spec
from hypothesis import given, settings
from hypothesis import strategies as st

import planners
import vo_gym
from planners.vo_mpc import VOMPCConfig, VOMPCPlanner
from planners.vo_mpc.plans import within_limits
from planners.vo_mpc.problem import build_problem
from planners.vo_mpc.solver import _solver_options, casadi_solvers, derivative_functions

gym.register_envs(vo_gym)

SPEC = default_spec()  # 1.5 m/s top speed

CONFIGS = {
    "soft": VOMPCConfig(horizon=5, constraint_slots=3),
    "hard": VOMPCConfig(horizon=5, constraint_slots=3, soft_constraints=False),
    "gbm": VOMPCConfig(horizon=4, constraint_slots=2, robot_model="gbm"),
}


@pytest.fixture(scope="module", params=sorted(CONFIGS))
def generated(request):
    """(problem, CasADi's own nlp_jac_fg, the eliminated functions) of one config."""
    cfg = CONFIGS[request.param]
    problem = build_problem(cfg, SPEC, SPEC.dt)
    plugin, opts = _solver_options(cfg, "convex")
    plain = ca.nlpsol("plain", plugin, problem.nlp, dict(opts, expand=True))
    return problem, plain.get_function("nlp_jac_fg"), derivative_functions(problem)


def _dense(values) -> list[np.ndarray]:
    return [np.asarray(ca.DM(v).full()) for v in values]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-3, 1.0, 30.0]))
def test_eliminated_derivatives_equal_casadis_bit_for_bit(generated, seed, scale):
    problem, own_jacobian, derivatives = generated
    rng = np.random.default_rng(seed)
    x = scale * rng.normal(size=problem.n_x)
    p = scale * rng.normal(size=problem.nlp["p"].numel())
    lam_g = rng.normal(size=len(problem.ubg))
    jacobian, hessian = derivatives["jac_fg"], derivatives["hess_lag"]
    assert jacobian.name_out() == own_jacobian.name_out()
    for mine, theirs in zip(_dense(jacobian(x, p)), _dense(own_jacobian(x, p)), strict=True):
        assert mine.shape == theirs.shape
        assert np.array_equal(mine, theirs, equal_nan=True)
        assert np.array_equal(np.signbit(mine), np.signbit(theirs))
    for lam_f in (0.0, 1.0):
        (mine,) = _dense([hessian(x, p, lam_f, lam_g)])
        (theirs,) = _dense([problem.hess_lag(x, p, lam_f, lam_g)])
        assert np.array_equal(mine, theirs, equal_nan=True)
        assert np.array_equal(np.signbit(mine), np.signbit(theirs))


def test_elimination_shrinks_the_functions(generated):
    problem, own_jacobian, derivatives = generated
    assert derivatives["jac_fg"].n_instructions() < own_jacobian.n_instructions()
    assert derivatives["hess_lag"].n_instructions() < problem.hess_lag.n_instructions()
    for name in ("jac_fg", "hess_lag"):
        for i in range(derivatives[name].n_out()):
            expected = own_jacobian if name == "jac_fg" else problem.hess_lag
            assert derivatives[name].sparsity_out(i) == expected.sparsity_out(i)


def _episode_trace(env_id: str, env_options: dict, calls: int, **options) -> list[bytes]:
    """Every act()'s action, plan, multipliers and status over a closed loop, with the
    solvers built with (default) or without (``eliminate=False``) the eliminated
    derivatives."""
    traces = []
    for eliminate in (True, False):
        env = gym.make(env_id, **env_options)
        policy = planners.make("vo-mpc", env, **options)
        if not eliminate:
            spec = policy.spec
            policy.solvers = casadi_solvers(
                policy.config, policy.problem, spec.max_speed, eliminate=False
            )
        obs, _ = env.reset(seed=4)
        policy.reset(seed=4)
        trace = []
        for _ in range(calls):
            action = policy.act(obs)
            lam = policy._lam_prev
            trace.append(
                action.tobytes()
                + policy.debug.planned_velocities.tobytes()
                + (b"" if lam is None else lam.tobytes())
                + policy.last_status.encode()
            )
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        env.close()
        traces.append(trace)
    return traces


@pytest.mark.parametrize(
    ("env_options", "options"),
    [
        ({"n_obstacles_range": (10, 10), "max_obstacles": 10}, {}),
        ({"n_obstacles_range": (10, 10), "max_obstacles": 10}, {"soft_constraints": False}),
        ({"n_obstacles_range": (6, 6), "dt": 0.25, "max_speed": 1.0}, {"robot_model": "gbm"}),
    ],
)
def test_episodes_with_eliminated_derivatives_are_bit_identical(env_options, options):
    with_cse, without = _episode_trace("vo_gym/Crossing-v1", env_options, 40, **options)
    assert len(with_cse) == len(without) > 10
    assert with_cse == without


def test_the_retry_solver_shares_the_eliminated_jacobian():
    policy = VOMPCPlanner(SPEC, horizon=4, constraint_slots=2)
    first, retry = policy.solvers
    assert retry.hessian == "exact"
    jac_first = first.nlpsol.get_function("nlp_jac_fg")
    jac_retry = retry.nlpsol.get_function("nlp_jac_fg")
    assert jac_first.n_instructions() == jac_retry.n_instructions()
    plain = casadi_solvers(policy.config, policy.problem, SPEC.max_speed, eliminate=False)
    assert jac_first.n_instructions() < plain[0].nlpsol.get_function("nlp_jac_fg").n_instructions()


def _solve_args(problem, rng):
    n = problem.n_steps
    positions = rng.uniform(1.0, 3.0, (problem.n_slots, n, 2))
    velocities = rng.uniform(-1.0, 1.0, (problem.n_slots, n, 2))
    radii = rng.uniform(0.3, 0.8, (problem.n_slots, n))
    params = problem.pack(
        np.zeros(2), np.array([0.5, 0.0]), np.array([4.0, 0.0]),
        positions, velocities, radii, None, np.array([-5.0, -5.0, 5.0, 5.0]),
    )  # fmt: skip
    x0 = problem.decision(np.tile([0.5, 0.0], (n, 1)), params)
    return params, x0


@pytest.mark.parametrize("soft", [True, False])
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), with_duals=st.booleans())
def test_the_in_place_solve_equals_the_keyword_dm_call(soft, seed, with_duals):
    cfg = VOMPCConfig(horizon=4, constraint_slots=2, soft_constraints=soft)
    problem = _problems(cfg)
    solver = casadi_solvers(cfg, problem, 1.5)[0]
    assert solver._in_place
    rng = np.random.default_rng(seed)
    params, x0 = _solve_args(problem, rng)
    lam0 = rng.uniform(0.0, 0.5, len(problem.ubg)) if with_duals else None
    result = solver.solve(params, x0, lam0)
    kwargs = {"x0": ca.DM(x0), "p": ca.DM(params), "lbg": -np.inf, "ubg": problem.ubg}
    kwargs.update({"lbx": problem.lbx, "ubx": problem.ubx} if soft else {"lbx": -1.5, "ubx": 1.5})
    if lam0 is not None:
        kwargs["lam_g0"] = lam0
    if soft:  # the warm start of the bound multipliers, written out independently
        n, k = problem.n_steps, problem.n_slots
        hard = problem.hard_steps  # the leading hard steps' rows have no slack
        vo = np.zeros(k) if lam0 is None else lam0[: n * k].reshape(n, k)[hard:].sum(axis=0)
        walls = 0.0 if lam0 is None else float(np.sum(lam0[n * k : n * k + 4 * n]))
        lam_x0 = np.zeros(problem.n_x)
        lam_x0[2 * n :] = np.minimum(np.append(vo, walls) / problem.slack_weight - 1.0, 0.0)
        assert np.array_equal(solver._slack_bound_duals(lam0), lam_x0)
        kwargs["lam_x0"] = lam_x0
    ref = solver.nlpsol(**kwargs)
    assert np.array_equal(result.x, np.asarray(ref["x"]).ravel())
    assert np.array_equal(result.lam, np.asarray(ref["lam_g"]).ravel())
    assert result.status == solver.nlpsol.stats()["return_status"]
    # a second solve with other numbers leaves nothing of the first in the buffer
    again = solver.solve(params, x0, None)
    ref = solver.nlpsol(
        **{**kwargs, "lam_g0": 0.0, **({"lam_x0": solver._slack_bound_duals(None)} if soft else {})}
    )
    assert np.array_equal(again.x, np.asarray(ref["x"]).ravel())


_PROBLEMS: dict = {}


def _problems(cfg):
    if cfg not in _PROBLEMS:
        _PROBLEMS[cfg] = build_problem(cfg, SPEC, SPEC.dt)
    return _PROBLEMS[cfg]


def _plain_within_limits(plan, v0, v_max, dv_max):
    """within_limits as it was: the plan's rows set one by one, fresh 2-vectors for the
    dot products (``@``)."""
    out = np.array(plan, dtype=np.float64, copy=True)
    px, py = float(v0[0]), float(v0[1])
    for k, (x, y) in enumerate(out.tolist()):
        dx, dy = x - px, y - py
        step = math.hypot(dx, dy)
        if step <= dv_max and math.hypot(x, y) <= v_max:
            px, py = x, y
            continue
        lam = min(1.0, dv_max / step) if step > 0.0 else 1.0
        nx, ny = px + lam * dx, py + lam * dy
        if math.hypot(nx, ny) > v_max:
            prev, d = np.array([px, py]), np.array([dx, dy])
            c = float(prev @ prev) - v_max * v_max
            if c <= 0.0:
                a, b = float(d @ d), 2.0 * float(prev @ d)
                lam = min(lam, (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a))
                nx, ny = px + lam * dx, py + lam * dy
        speed = math.hypot(nx, ny)
        if speed > v_max:
            scale = v_max / speed
            nx, ny = nx * scale, ny * scale
        out[k] = px, py = nx, ny
    return out


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(0, 12),
    seed=st.integers(0, 2**32 - 1),
    excess=st.sampled_from([0.0, 1e-9, 1e-6, 1e-3, 0.3]),
    v_max=st.floats(0.5, 2.0),
    dv_max=st.floats(0.01, 0.5),
)
def test_within_limits_equals_its_plain_form_bit_for_bit(n, seed, excess, v_max, dv_max):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, n)
    speeds = v_max * (1.0 + excess * rng.uniform(-1.0, 1.0, n))
    plan = np.stack([speeds * np.cos(angles), speeds * np.sin(angles)], axis=1).reshape(n, 2)
    if rng.random() < 0.5:  # a smooth plan near the limits, like a solver's
        plan = v_max * (1.0 + excess) * np.tile([np.cos(angles[:1]), np.sin(angles[:1])], n).T
        plan = plan.reshape(n, 2)
    v0 = rng.uniform(-1.2, 1.2, 2) * v_max
    mine = within_limits(plan, v0, v_max, dv_max)
    plain = _plain_within_limits(plan, v0, v_max, dv_max)
    assert mine.shape == plain.shape == (n, 2) and mine.dtype == np.float64
    assert mine.tobytes() == plain.tobytes()
    assert mine is not plan


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4))
def test_np_dot_of_two_vectors_is_the_matmul(values):
    a, b = np.array(values[:2]), np.array(values[2:])
    assert float(np.dot(a, b)) == float(a @ b) and float(np.dot(a, a)) == float(a @ a)
