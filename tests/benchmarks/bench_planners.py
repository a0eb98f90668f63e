"""Planner latency: act() time of VO and VO-MPC over closed-loop episodes.

Run: python tests/benchmarks/bench_planners.py [--quick] [--calls N] [--repeat R]
[--no-baselines] [--solvers]

Each row drives ``vo_gym/Crossing-v1`` (GBM robot, constant-velocity traffic crossing its
path) with ``n`` obstacles in closed loop for ``--calls`` act() calls, resetting on
episode end with the next seed, so obstacles move and warm starts are realistic. Timed:
``policy.act(obs)`` alone (tracker, forecast, solve, fallbacks), not the env step.
Printed per row: median, p95 and max wall-clock latency [ms], median and p95 CPU time of
the calling thread [ms] (what the call costs when other processes share the cores), the
fallback rate and (VO-MPC) the share of steps whose accepted plan has non-zero slack
[% of calls], both read from the planner's per-episode counters at each episode's end,
and the episode outcomes. Rows: VO at 1, 5, 10, 20, 50 obstacles; VO-MPC (default
options: soft constraints, 10 constraint slots) at horizons 5, 10, 20 x obstacles 1, 5,
10, 20, and beside N = 10 with 10 obstacles the hard constraints
(``soft_constraints=False``) in the same run. Then the crowd table (:data:`CROWD`): 5
obstacles at speeds near the robot's own, dt = 0.25 s, robot radius 0.3 m and top speed
1 m/s, for VO and VO-MPC soft and hard, with the latencies also as percentages of the
control period. With ``--solvers``, VO-MPC's solver options at N = 10 with 10 obstacles
instead. ``--repeat R`` runs each row R times (the same seeds) and pools the calls: on a
loaded machine the figures of one run swing from row to row.

One process, one thread for the BLAS and OpenMP pools (set below, before numpy loads).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import planners
import vo_gym

gym.register_envs(vo_gym)

ENV_ID = "vo_gym/Crossing-v1"

CROWD: dict[str, Any] = {
    "dt": 0.25,
    "robot_radius": 0.3,
    "max_speed": 1.0,
    "obstacle_speed_range": (0.8, 1.2),
}
"""The crowd row's env options: 5 obstacles (set by the row) at 0.8-1.2 m/s around a robot
of top speed 1 m/s, radius 0.3 m, control period 0.25 s."""

SOLVER_VARIANTS: tuple[tuple[str, dict[str, Any], int | None], ...] = (
    ("sqp daqp convex+exact retry (default)", {}, None),
    ("sqp daqp convex, no retry", {"retry_exact": False}, None),
    ("sqp daqp, no dual warm start", {"warm_start_duals": False}, None),
    ("sqp daqp jit", {"jit": True}, None),
    ("sqp daqp exact (eigen-clip)", {"hessian": "exact"}, None),
    ("sqp daqp limited-memory", {"hessian": "limited-memory"}, None),
    ("sqp qpoases", {"qp_solver": "qpoases"}, None),
    ("sqp osqp", {"qp_solver": "osqp"}, None),
    ("sqp qrqp", {"qp_solver": "qrqp"}, 40),
    ("ipopt exact", {"solver": "ipopt", "hessian": "exact", "retry_exact": False}, None),
    ("ipopt exact jit", {"solver": "ipopt", "hessian": "exact", "jit": True}, None),
    ("ipopt convex+exact retry", {"solver": "ipopt"}, None),
    ("ipopt limited-memory", {"solver": "ipopt", "hessian": "limited-memory"}, None),
)
"""(label, VO-MPC options, call cap) compared by ``--solvers``; qrqp takes seconds on
some steps, so its row is capped."""


@dataclass
class Row:
    """Latency [ms] and outcomes of one closed-loop run."""

    label: str
    obstacles: int
    times_ms: np.ndarray
    cpu_ms: np.ndarray
    fallbacks: int
    soft_steps: int
    outcomes: Counter[str]
    dt: float

    def cells(self) -> list[str]:
        t, cpu = self.times_ms, self.cpu_ms
        period = 1e3 * self.dt
        ends = " ".join(f"{k}:{v}" for k, v in sorted(self.outcomes.items()))
        numbers = (
            np.median(t),
            np.percentile(t, 95),
            t.max(),
            np.median(cpu),
            np.percentile(cpu, 95),
            100.0 * np.median(t) / period,
            100.0 * np.percentile(t, 95) / period,
            100.0 * self.fallbacks / len(t),
            100.0 * self.soft_steps / len(t),
        )
        return [self.label, str(self.obstacles), str(len(t)), *(f"{x:.2f}" for x in numbers), ends]


COLUMNS = ("planner", "obst", "calls", "median ms", "p95 ms", "max ms", "cpu med", "cpu p95",
           "med % dt", "p95 % dt", "fallback %", "slack %", "episodes")  # fmt: skip


def print_header(title: str, label_width: int) -> None:
    """Print a table title and header; rows follow with :func:`print_row` as they finish."""
    print(f"\n{title}")
    print(_line(list(COLUMNS), label_width))
    print(_line(["-" * len(c) for c in COLUMNS], label_width))


def print_row(row: Row, label_width: int) -> None:
    print(_line(row.cells(), label_width), flush=True)


def _line(cells: list[str], label_width: int) -> str:
    first, *middle, last = cells
    numbers = [c.rjust(len(h)) for c, h in zip(middle, COLUMNS[1:-1], strict=True)]
    return "  ".join([first.ljust(label_width), *numbers, last])


def episode_counts(policy: Any) -> tuple[int, int]:
    """(fallbacks, steps with non-zero slack) of the policy's episode so far."""
    counters = getattr(policy, "counters", None)
    if counters is None:
        return policy.total_fallbacks, 0
    return counters["fallbacks"], counters["soft_steps"]


def run_row(
    label: str,
    make_policy: Callable[[Any], Any],
    n_obstacles: int,
    calls: int,
    seed: int = 0,
    env_options: dict[str, Any] | None = None,
) -> Row:
    """Drive ``ENV_ID`` with ``n_obstacles`` (and ``env_options``) for ``calls`` act()
    calls; time each call."""
    env = gym.make(
        ENV_ID,
        n_obstacles_range=(n_obstacles, n_obstacles),
        max_obstacles=max(n_obstacles, 10),
        **(env_options or {}),
    )
    policy = make_policy(env)
    times, cpu = np.empty(calls), np.empty(calls)
    fallbacks, soft, outcomes, episode = 0, 0, Counter(), 0
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    for i in range(calls):
        start, start_cpu = time.perf_counter(), time.thread_time()
        action = policy.act(obs)
        times[i] = time.perf_counter() - start
        cpu[i] = time.thread_time() - start_cpu
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            outcomes[info.get("outcome", "timeout")] += 1
            fallbacks, soft = np.add((fallbacks, soft), episode_counts(policy))
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
            policy.reset(seed=seed + episode)
    fallbacks, soft = np.add((fallbacks, soft), episode_counts(policy))
    dt = env.unwrapped.dt
    env.close()
    return Row(label, n_obstacles, 1e3 * times, 1e3 * cpu, int(fallbacks), int(soft), outcomes, dt)


def pooled(rows: list[Row]) -> Row:
    """One row from repeated runs of the same row: calls, counts and outcomes pooled."""
    first = rows[0]
    outcomes: Counter[str] = Counter()
    for r in rows:
        outcomes.update(r.outcomes)
    return Row(
        first.label,
        first.obstacles,
        np.concatenate([r.times_ms for r in rows]),
        np.concatenate([r.cpu_ms for r in rows]),
        sum(r.fallbacks for r in rows),
        sum(r.soft_steps for r in rows),
        outcomes,
        first.dt,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls and rows (smoke run)")
    parser.add_argument("--calls", type=int, default=None, help="act() calls per row (default 300)")
    parser.add_argument("--solvers", action="store_true", help="compare VO-MPC solver options")
    parser.add_argument("--repeat", type=int, default=1, help="runs per row, pooled (default 1)")
    parser.add_argument("--no-baselines", action="store_true", help="skip the baselines' rows")
    args = parser.parse_args(argv)
    calls = args.calls or (60 if args.quick else 300)
    repeat = max(1, args.repeat)

    def vo(env: Any) -> Any:
        return planners.make("vo", env)

    def vo_mpc(**options: Any) -> Callable[[Any], Any]:
        return lambda env: planners.make("vo-mpc", env, **options)

    if args.solvers:
        variants = SOLVER_VARIANTS[:3] if args.quick else SOLVER_VARIANTS
        width = max(len(label) for label, _, _ in variants)
        print_header(f"VO-MPC solver options, N = 10, 10 obstacles, {calls} calls", width)
        for label, opts, cap in variants:
            row = closed_loop(label, vo_mpc(**opts), 10, min(calls, cap or calls), repeat=repeat)
            print_row(row, width)
        return
    print_header(f"classic VO, {calls} calls each", 12)
    for n in (1, 10) if args.quick else (1, 5, 10, 20, 50):
        print_row(closed_loop("vo", vo, n, calls, repeat=repeat), 12)
    width = 17
    print_header(f"VO-MPC (default options, 10 slots), {calls} calls each", width)
    for horizon in (10,) if args.quick else (5, 10, 20):
        for n in (1, 10) if args.quick else (1, 5, 10, 20):
            label = f"vo-mpc N={horizon}"
            print_row(closed_loop(label, vo_mpc(horizon=horizon), n, calls, repeat=repeat), width)
            if horizon == 10 and n == 10:
                hard = vo_mpc(horizon=horizon, soft_constraints=False)
                print_row(closed_loop(f"{label} hard", hard, n, calls, repeat=repeat), width)
    print_header(f"crowd: 5 obstacles, {CROWD}, {calls} calls each", width)
    crowd = (
        ("vo", vo),
        ("vo-mpc N=10", vo_mpc()),
        ("vo-mpc N=10 hard", vo_mpc(soft_constraints=False)),
    )
    for label, make in crowd:
        print_row(closed_loop(label, make, 5, calls, env_options=CROWD, repeat=repeat), width)
    if not args.no_baselines:
        baseline_rows(calls, args.quick, width, repeat)


def closed_loop(
    label: str,
    make_policy: Callable[[Any], Any],
    n_obstacles: int,
    calls: int,
    seed: int = 0,
    env_options: dict[str, Any] | None = None,
    repeat: int = 1,
) -> Row:
    """:func:`run_row` ``repeat`` times, :func:`pooled`."""
    runs = [
        run_row(label, make_policy, n_obstacles, calls, seed, env_options)
        for _ in range(max(1, repeat))
    ]
    return pooled(runs)


def baseline_rows(calls: int, quick: bool, width: int, repeat: int = 1) -> None:
    """One latency row per classic baseline (planners.baselines) on ``ENV_ID``."""
    print_header(f"baselines, {calls} calls each", width)
    for name in ("orca", "apf", "dwa", "mpc", "straight"):
        for n in (10,) if quick else (5, 20):
            print_row(
                closed_loop(
                    name, lambda env, name=name: planners.make(name, env), n, calls, repeat=repeat
                ),
                width,
            )


if __name__ == "__main__":
    main()
