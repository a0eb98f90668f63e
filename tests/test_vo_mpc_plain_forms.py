"""VO-MPC's per-step helpers as written for speed in round 4 of issue #15, each against
its plain form (the code they replaced) bit for bit: the parameter vector, the slacks and
the plan check of :class:`~planners.vo_mpc.problem.Problem`, the shifted dual warm start,
the symmetry breaking's head-on test and the combined radii. Units: m, m/s."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scenes import default_spec
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.vo_mpc import VOMPCConfig, VOMPCPlanner
from planners.vo_mpc.planner import NEAR_ACTIVE, SYMMETRY_NUDGE
from planners.vo_mpc.plans import RADIUS_CAP_SLACK, combined_radii, shifted_duals, shifted_plan
from planners.vo_mpc.problem import build_problem

SPEC = default_spec()

PROBLEMS = {
    "soft": build_problem(VOMPCConfig(horizon=5, constraint_slots=3, hard_steps=0), SPEC, SPEC.dt),
    "soft, first step hard": build_problem(
        VOMPCConfig(horizon=5, constraint_slots=3, hard_steps=1), SPEC, SPEC.dt
    ),
    "hard": build_problem(
        VOMPCConfig(horizon=4, constraint_slots=2, soft_constraints=False), SPEC, SPEC.dt
    ),
    "gbm": build_problem(
        VOMPCConfig(horizon=4, constraint_slots=2, robot_model="gbm"), SPEC, SPEC.dt
    ),
    "no slots": build_problem(VOMPCConfig(horizon=3, constraint_slots=0), SPEC, SPEC.dt),
}


def _plain_pack(problem, position, velocity, waypoint, positions, velocities, radii,
                active=None, walls=None, frames=None) -> np.ndarray:  # fmt: skip
    """Problem.pack as it was: zero-filled slot arrays, transposed and concatenated."""
    limits = np.full(4, np.inf) if walls is None else np.asarray(walls, dtype=np.float64)
    walls_on = np.isfinite(limits).astype(np.float64)
    limits = np.where(walls_on > 0.0, limits, 0.0)
    n, k = problem.n_steps, problem.n_slots
    m = len(radii)
    pos, vel, rad, flags = (
        np.zeros((k, n, 2)),
        np.zeros((k, n, 2)),
        np.zeros((k, n)),
        np.zeros((k, n)),
    )
    pos[:m], vel[:m], rad[:m] = positions, velocities, radii
    flags[:m] = 1.0 if active is None else active
    extra = [np.asarray(frames, dtype=np.float64).reshape(n * 2)] if frames is not None else []
    return np.concatenate([
        position, velocity, waypoint, pos.transpose(1, 2, 0).ravel(),
        vel.transpose(1, 2, 0).ravel(), rad.T.ravel(), flags.T.ravel(), limits, walls_on, *extra,
    ])  # fmt: skip


def _random_pack_args(problem, rng, m):
    n = problem.n_steps
    walls = rng.uniform(-5.0, 5.0, 4)
    walls[rng.random(4) < 0.3] = rng.choice([np.inf, -np.inf])
    return dict(
        position=rng.normal(size=2), velocity=rng.normal(size=2), waypoint=rng.normal(size=2),
        positions=rng.normal(size=(m, n, 2)), velocities=rng.normal(size=(m, n, 2)),
        radii=rng.uniform(0.1, 1.0, (m, n)),
        active=(rng.random((m, n)) < 0.7).astype(float) if rng.random() < 0.5 else None,
        walls=walls if rng.random() < 0.8 else None,
        frames=rng.normal(size=(n, 2)) if problem.robot_model == "gbm" else None,
    )  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(PROBLEMS)), seed=st.integers(0, 2**32 - 1), data=st.data())
def test_pack_slacks_and_assess_equal_their_plain_forms(name, seed, data):
    problem = PROBLEMS[name]
    rng = np.random.default_rng(seed)
    m = data.draw(st.integers(0, problem.n_slots))
    args = _random_pack_args(problem, rng, m)
    params = problem.pack(**args)
    plain = _plain_pack(problem, **args)
    assert params.dtype == np.float64 and params.tobytes() == plain.tobytes()
    plan = rng.uniform(-1.6, 1.6, (problem.n_steps, 2))
    g = problem.hard_rows(plan, params)
    # slacks: per slot the worst VO value, then the walls', at least 0
    vo = g[: problem.n_vo_rows].reshape(problem.n_steps, problem.n_slots).copy()
    hard = min(problem.hard_steps, problem.n_steps) if problem.soft else 0
    vo[:hard] = 0.0  # the leading hard steps' rows carry no slack
    per_slot = vo.max(axis=0) if vo.size else np.zeros(problem.n_slots)
    wall = g[problem.n_vo_rows : problem.n_position_rows].max()
    slacks = np.maximum(np.append(per_slot, wall), 0.0)
    assert problem.slacks(plan, params).tobytes() == slacks.tobytes()
    # assess: the accepted violation and the penetration of one evaluation
    excess = g - problem.ubg
    checked = excess[problem.n_position_rows :] if problem.soft else excess
    violation = float(np.max(checked)) if checked.size else -math.inf
    if hard and problem.n_slots:  # the hard steps' VO rows are checked with bound 0
        violation = max(violation, float(np.max(g[: hard * problem.n_slots])))
    position = g[: problem.n_position_rows]
    penetration = max(float(np.max(position)), 0.0) if position.size else 0.0
    assert problem.assess(plan, params) == (violation, penetration)


def _plain_shifted_duals(lam_prev, slot_ids, ids, n):
    if lam_prev is None:
        return None
    k = len(slot_ids)
    old_slot = {ident: j for j, ident in enumerate(slot_ids.tolist()) if ident >= 0}
    pairs = [(new, old_slot[i]) for new, i in enumerate(ids.tolist()) if i in old_slot]
    vo_prev = lam_prev[: n * k].reshape(n, k)
    vo = np.zeros((n, k))
    if pairs:
        new, old = np.array(pairs).T
        vo[:-1, new], vo[-1, new] = vo_prev[1:, old], vo_prev[-1, old]
    rest = lam_prev[n * k :].reshape(-1, n)
    return np.concatenate([vo.ravel(), np.hstack([rest[:, 1:], rest[:, -1:]]).ravel()])


@settings(max_examples=100, deadline=None)
@given(
    n=st.integers(1, 8), k=st.integers(0, 5), blocks=st.integers(6, 9),
    seed=st.integers(0, 2**32 - 1),
)  # fmt: skip
def test_shifted_duals_equal_their_plain_form(n, k, blocks, seed):
    rng = np.random.default_rng(seed)
    lam_prev = rng.normal(size=n * k + blocks * n)
    pool = rng.permutation(12)
    slot_ids = np.where(rng.random(k) < 0.8, pool[:k], -1).astype(np.int64)
    ids = rng.permutation(np.concatenate([pool[: k // 2 + 1], pool[k : k + 2]]))[:k]
    if rng.random() < 0.5:  # the same obstacles in the same slots, or static circles' ids
        ids = slot_ids[: rng.integers(0, k + 1)].copy()
        if len(ids) and rng.random() < 0.3:
            ids[rng.integers(0, len(ids))] = -2 - rng.integers(0, 3)
    mine = shifted_duals(lam_prev, slot_ids, ids.astype(np.int64), n)
    plain = _plain_shifted_duals(lam_prev, slot_ids, ids.astype(np.int64), n)
    assert mine.shape == plain.shape and mine.tobytes() == plain.tobytes()
    assert shifted_duals(None, slot_ids, ids, n) is None


def _plain_break_symmetry(planner, x0, params, position, obstacle_positions, obstacle_velocities):
    n, m = planner.problem.n_steps, len(obstacle_positions)
    if m == 0:
        return x0
    plan = x0.reshape(n, 2)
    starts = position + planner.problem.step_dt * np.vstack([np.zeros(2), np.cumsum(plan, 0)[:-1]])
    rel = obstacle_positions - starts
    w = plan - obstacle_velocities
    miss = np.abs(rel[..., 0] * w[..., 1] - rel[..., 1] * w[..., 0])
    closing = np.sum(rel * w, axis=-1) > 0.0
    head_on = closing & (miss < planner.config.vo_eps * np.hypot(w[..., 0], w[..., 1]))
    if not head_on.any():
        return x0
    g = planner.problem.hard_rows(x0, params)[: n * planner.problem.n_slots]
    head_on &= g.reshape(n, planner.problem.n_slots)[:, :m].T > -NEAR_ACTIVE
    if not head_on.any():
        return x0
    j, k = np.argwhere(head_on)[0]
    los = rel[j, k] / math.hypot(rel[j, k, 0], rel[j, k, 1])
    nudge = SYMMETRY_NUDGE * planner.spec.max_speed * np.array([los[1], -los[0]])
    return (plan + nudge).ravel()


@pytest.fixture(scope="module")
def planner():
    return VOMPCPlanner(SPEC, horizon=5, constraint_slots=3, robot_model="point")


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(0, 3), head_on=st.booleans())
def test_break_symmetry_equals_its_plain_form(planner, seed, m, head_on):
    rng = np.random.default_rng(seed)
    problem = planner.problem
    n = problem.n_steps
    position = rng.normal(size=2)
    velocity = rng.uniform(-1.0, 1.0, 2)
    x0 = np.tile(velocity, n) + 0.1 * rng.normal(size=2 * n) * (not head_on)
    # obstacles ahead on the line of the velocity (head on) or anywhere
    ahead = position + rng.uniform(0.5, 1.5) * velocity / max(np.hypot(*velocity), 1e-9)
    base = ahead if head_on else rng.uniform(-2, 2, 2)
    positions = np.broadcast_to(base, (m, n, 2)) + 0.0 * rng.normal(size=(m, n, 2))
    velocities = np.zeros((m, n, 2)) if head_on else rng.normal(size=(m, n, 2))
    radii = np.full((m, n), 0.6)
    params = problem.pack(position, velocity, position + 5.0 * velocity, positions,
                          velocities, radii)  # fmt: skip
    mine = planner._break_symmetry(x0, params, position, positions, velocities)
    plain = _plain_break_symmetry(planner, x0, params, position, positions, velocities)
    assert mine.tobytes() == plain.tobytes()


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), h=st.integers(0, 6), close=st.booleans())
def test_combined_radii_equal_their_plain_form(seed, h, close):
    rng = np.random.default_rng(seed)

    class Forecast:
        positions = rng.uniform(-1.0, 1.0, (h, 4, 2)) * (0.3 if close else 5.0)
        radii = rng.uniform(0.1, 0.5, h)
        inflated_radii = radii[:, None] + rng.uniform(0.0, 0.5, (h, 4))

    position = rng.normal(size=2) * 0.2
    mine = combined_radii(Forecast, position, 0.5, 0.4)
    plain = Forecast.inflated_radii + 0.5
    now = Forecast.positions[:, 0]
    dist = np.hypot(now[:, 0] - position[0], now[:, 1] - position[1])
    cap = np.maximum(dist - RADIUS_CAP_SLACK, Forecast.radii + 0.4)
    entered = cap < plain[:, 1]
    plain[entered] = np.minimum(plain[entered], cap[entered, None])
    assert mine.tobytes() == plain.tobytes()


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 12), seed=st.integers(0, 2**32 - 1), fortran=st.booleans())
def test_shifted_plan_equals_its_plain_form(n, seed, fortran):
    plan = np.random.default_rng(seed).normal(size=(n, 2))
    plan = np.asfortranarray(plan) if fortran else plan
    mine = shifted_plan(plan)
    plain = np.vstack([plan[1:], plan[-1:]])
    assert mine.flags.c_contiguous and mine.dtype == plain.dtype
    assert mine.tobytes() == plain.tobytes()


def test_planned_positions_equal_their_plain_form():
    rng = np.random.default_rng(5)
    planner = VOMPCPlanner(SPEC, horizon=6, constraint_slots=2)
    planner.reset(seed=0)
    for _ in range(5):
        obs = {
            "robot": np.concatenate([rng.normal(size=2), rng.uniform(-1, 1, 2), np.zeros(6)]),
            "goal": rng.uniform(3.0, 6.0, 2),
            "obstacles": np.concatenate([rng.uniform(-3, 3, 2), [0.5, 0.0, 0.4], np.zeros(5)]),
            "obstacle_mask": np.array([1, 0], dtype=np.int8),
            "obstacle_id": np.array([0, -1], dtype=np.int32),
        }
        floats = ("robot", "goal", "obstacles")
        planner.act({k: v.astype(np.float32) if k in floats else v for k, v in obs.items()})
        debug = planner.debug
        position = np.asarray(obs["robot"][:2], dtype=np.float32).astype(np.float64)
        step_dt = planner.problem.step_dt
        plain = np.vstack(
            [position, position + step_dt * np.cumsum(debug.planned_velocities, axis=0)]
        )
        assert debug.planned_positions.tobytes() == plain.tobytes()
